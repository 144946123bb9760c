//! The dataset's rows and per-instance statistics, and their Parquet files.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::parquet_io::{Table, TableWriter, read_parquet};

/// One training sample: a window of a solution, with its conditions.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DatasetRow {
    /// Instance index.
    pub instance: u32,
    /// Solution id within the instance (repeats and anytime lists numbered in order).
    pub solution: u32,
    /// Window length L (actions).
    pub length: u32,
    /// Features of the window's start state (angles as sin/cos; see `feature_names`).
    pub start: Vec<f64>,
    /// The window's actions u₀..u_{L−1}, flattened (L·nu values).
    pub actions: Vec<f64>,
    /// Cost of the solution the window was cut from (s).
    pub cost: f64,
    /// Best cost on this instance / this solution's cost, in (0, 1].
    pub rel_cost: f64,
    /// Window start / solution length, in [0, 1].
    pub rel_loc: f64,
    /// Map width (m).
    pub width: f64,
    /// Map height (m).
    pub height: f64,
    /// Obstacle density (union area / map area).
    pub density: f64,
    /// Features of the instance's start state.
    pub instance_start: Vec<f64>,
    /// Features of the instance's goal state.
    pub instance_goal: Vec<f64>,
}

/// How the planner did on one instance, over all repeats.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InstanceStats {
    /// Instance index.
    pub instance: u32,
    /// Whether any repeat found a solution.
    pub solved: bool,
    /// Repeats that found a solution.
    pub repeats_solved: u32,
    /// Repeats run.
    pub repeats: u32,
    /// Best cost over all repeats (s).
    pub best_cost: Option<f64>,
    /// Median over the solved repeats of the time to the first solution (s); wall time, so it
    /// varies between runs.
    pub time_to_first_s: Option<f64>,
    /// Solutions reported over all repeats.
    pub solutions: u32,
    /// Rows cut from them, all lengths.
    pub rows: u32,
    /// Map width (m).
    pub width: f64,
    /// Map height (m).
    pub height: f64,
    /// Obstacle density.
    pub density: f64,
    /// Number of boxes.
    pub obstacles: u32,
    /// Whether a repeat ran into the time limit (its result then depends on the machine's
    /// speed) rather than ending on its iteration budget.
    pub hit_time_limit: bool,
    /// Wall time of all repeats (s).
    pub wall_s: f64,
}

/// Writes rows (of one length) as Parquet, atomically.
pub fn write_rows(rows: &[DatasetRow], path: &Path) -> Result<(), InputError> {
    TableWriter::new(rows)
        .u32("instance", |r| r.instance)
        .u32("solution", |r| r.solution)
        .u32("length", |r| r.length)
        .list_f64("start", |r| &r.start)
        .list_f64("actions", |r| &r.actions)
        .f64("cost", |r| r.cost)
        .f64("rel_cost", |r| r.rel_cost)
        .f64("rel_loc", |r| r.rel_loc)
        .f64("width", |r| r.width)
        .f64("height", |r| r.height)
        .f64("density", |r| r.density)
        .list_f64("instance_start", |r| &r.instance_start)
        .list_f64("instance_goal", |r| &r.instance_goal)
        .write(path)
}

/// Writes the per-instance statistics as Parquet, atomically.
pub fn write_stats(stats: &[InstanceStats], path: &Path) -> Result<(), InputError> {
    TableWriter::new(stats)
        .u32("instance", |s| s.instance)
        .bool("solved", |s| s.solved)
        .u32("repeats_solved", |s| s.repeats_solved)
        .u32("repeats", |s| s.repeats)
        .opt_f64("best_cost", |s| s.best_cost)
        .opt_f64("time_to_first_s", |s| s.time_to_first_s)
        .u32("solutions", |s| s.solutions)
        .u32("rows", |s| s.rows)
        .f64("width", |s| s.width)
        .f64("height", |s| s.height)
        .f64("density", |s| s.density)
        .u32("obstacles", |s| s.obstacles)
        .bool("hit_time_limit", |s| s.hit_time_limit)
        .f64("wall_s", |s| s.wall_s)
        .write(path)
}

/// Reads a rows file written by `write_rows`; errors name the file and the column.
pub fn read_rows(path: &Path) -> Result<Vec<DatasetRow>, InputError> {
    let file = path.display().to_string();
    let frame = read_parquet(path)?;
    let table = Table {
        frame: &frame,
        file: &file,
    };
    let ints = |name: &str| table.u32s(name);
    let floats = |name: &str| table.f64s(name);
    let lists = |name: &str| table.lists(name);
    let (instance, solution, length) = (ints("instance")?, ints("solution")?, ints("length")?);
    let (start, actions) = (lists("start")?, lists("actions")?);
    let (cost, rel_cost, rel_loc) = (floats("cost")?, floats("rel_cost")?, floats("rel_loc")?);
    let (width, height, density) = (floats("width")?, floats("height")?, floats("density")?);
    let (instance_start, instance_goal) = (lists("instance_start")?, lists("instance_goal")?);
    Ok((0..frame.height())
        .map(|i| DatasetRow {
            instance: instance[i],
            solution: solution[i],
            length: length[i],
            start: start[i].clone(),
            actions: actions[i].clone(),
            cost: cost[i],
            rel_cost: rel_cost[i],
            rel_loc: rel_loc[i],
            width: width[i],
            height: height[i],
            density: density[i],
            instance_start: instance_start[i].clone(),
            instance_goal: instance_goal[i].clone(),
        })
        .collect())
}
