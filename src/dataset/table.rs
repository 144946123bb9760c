//! The dataset's rows and per-instance statistics, and their Parquet files.

use std::path::Path;

use polars::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::InputError;
use crate::parquet_io::{Table, list_column, read_parquet, write_parquet};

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

fn syntax(path: &Path, e: PolarsError) -> InputError {
    InputError::Syntax {
        file: path.display().to_string(),
        message: e.to_string(),
    }
}

fn u32s(name: &str, rows: &[DatasetRow], f: impl Fn(&DatasetRow) -> u32) -> Column {
    Column::new(name.into(), rows.iter().map(f).collect::<Vec<u32>>())
}

fn f64s(name: &str, rows: &[DatasetRow], f: impl Fn(&DatasetRow) -> f64) -> Column {
    Column::new(name.into(), rows.iter().map(f).collect::<Vec<f64>>())
}

/// Writes rows (of one length) as Parquet, atomically.
pub fn write_rows(rows: &[DatasetRow], path: &Path) -> Result<(), InputError> {
    let frame = DataFrame::new(
        rows.len(),
        vec![
            u32s("instance", rows, |r| r.instance),
            u32s("solution", rows, |r| r.solution),
            u32s("length", rows, |r| r.length),
            list_column("start", rows, |r| &r.start),
            list_column("actions", rows, |r| &r.actions),
            f64s("cost", rows, |r| r.cost),
            f64s("rel_cost", rows, |r| r.rel_cost),
            f64s("rel_loc", rows, |r| r.rel_loc),
            f64s("width", rows, |r| r.width),
            f64s("height", rows, |r| r.height),
            f64s("density", rows, |r| r.density),
            list_column("instance_start", rows, |r| &r.instance_start),
            list_column("instance_goal", rows, |r| &r.instance_goal),
        ],
    )
    .map_err(|e| syntax(path, e))?;
    write_parquet(frame, path)
}

/// Writes the per-instance statistics as Parquet, atomically.
pub fn write_stats(stats: &[InstanceStats], path: &Path) -> Result<(), InputError> {
    let col = |name: &str, v: Vec<f64>| Column::new(name.into(), v);
    let int = |name: &str, v: Vec<u32>| Column::new(name.into(), v);
    let opt = |name: &str, v: Vec<Option<f64>>| Column::new(name.into(), v);
    let flag = |name: &str, v: Vec<bool>| Column::new(name.into(), v);
    let frame = DataFrame::new(
        stats.len(),
        vec![
            int("instance", stats.iter().map(|s| s.instance).collect()),
            flag("solved", stats.iter().map(|s| s.solved).collect()),
            int(
                "repeats_solved",
                stats.iter().map(|s| s.repeats_solved).collect(),
            ),
            int("repeats", stats.iter().map(|s| s.repeats).collect()),
            opt("best_cost", stats.iter().map(|s| s.best_cost).collect()),
            opt(
                "time_to_first_s",
                stats.iter().map(|s| s.time_to_first_s).collect(),
            ),
            int("solutions", stats.iter().map(|s| s.solutions).collect()),
            int("rows", stats.iter().map(|s| s.rows).collect()),
            col("width", stats.iter().map(|s| s.width).collect()),
            col("height", stats.iter().map(|s| s.height).collect()),
            col("density", stats.iter().map(|s| s.density).collect()),
            int("obstacles", stats.iter().map(|s| s.obstacles).collect()),
            flag(
                "hit_time_limit",
                stats.iter().map(|s| s.hit_time_limit).collect(),
            ),
            col("wall_s", stats.iter().map(|s| s.wall_s).collect()),
        ],
    )
    .map_err(|e| syntax(path, e))?;
    write_parquet(frame, path)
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
