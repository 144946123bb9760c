//! dbtrain: kinodynamic motion planning with kMP-db-A* (discontinuity-bounded A* over motion
//! primitives plus trajectory optimization), accelerated by primitives that conditioned diffusion
//! models generate for each problem.
//!
//! Modules follow the pipeline of DESIGN.md: `robot` (models), `problem` (problem and solution
//! files, collision world, random instances), `check` (the feasibility judge), `render`
//! (pictures), `dataset` (solved random instances cut into training rows), `diffusion` (the
//! conditioned DDPMs, their training and the diffusion `PrimitiveSource`); `commands` and
//! `cli_instances` hold the work of the CLI commands.

pub mod bench;
pub mod check;
pub mod cli_instances;
pub mod commands;
pub mod dataset;
pub mod diffusion;
pub mod error;
pub mod parquet_io;
pub mod planner;
pub mod primitive;
pub mod problem;
pub mod progress;
pub mod render;
pub mod robot;
pub mod search;
pub mod seed;
pub mod stats;
pub mod trajopt;
