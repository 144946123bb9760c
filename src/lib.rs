//! dbtrain: kinodynamic motion planning with kMP-db-A* (discontinuity-bounded A* over motion
//! primitives plus trajectory optimization), accelerated by primitives that conditioned diffusion
//! models generate for each problem.
//!
//! Modules follow the pipeline of DESIGN.md: `robot` (models), `problem` (problem and solution
//! files, collision world, random instances), `check` (the feasibility judge), `primitive`
//! (libraries: rollouts, boundary value problems, files), `search` (db-A*), `trajopt` (the
//! repair of search results), `planner` (the kMP-db-A* loop), `dataset` (solved random
//! instances cut into training rows), `diffusion` (the robot-free core of the conditioned
//! DDPMs), `learn` (what ties them to planning: the training job, its evaluation, the diffusion
//! `PrimitiveSource`), `trial` (one planner run of an arm, judged by `check`), `bench` (baseline vs model), `tune` (successive halving),
//! `quickstart` (the pipeline at small scale), `render` (pictures); `seed`,
//! `stats`, `progress`, `parquet_io`, `files` and `error` are shared plumbing, and `commands` holds
//! the work of the CLI commands, one file each.
#![warn(missing_docs)]

pub mod bench;
pub mod check;
pub mod commands;
pub mod corpus;
pub mod dataset;
pub mod diffusion;
pub mod error;
pub mod files;
pub mod learn;
pub mod parquet_io;
pub mod parts;
pub mod planner;
pub mod primitive;
pub mod problem;
pub mod progress;
pub mod quickstart;
pub mod render;
pub mod robot;
pub mod search;
pub mod seed;
pub mod stats;
pub mod trajopt;
pub mod trial;
pub mod tune;
