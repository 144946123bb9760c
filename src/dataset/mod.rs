//! The training dataset (paper §V.A): random instances solved by kMP-db-A* with baseline
//! primitives, every reported solution cut into windows of the configured lengths, with the
//! conditions the diffusion models learn from.
//!
//! Layout of `data/datasets/<name>/`: `instances/NNNN.yaml` (the problems), `parts/NNNNNN.msgpack`
//! (one per solved-or-not instance, written atomically: what a rerun skips), and after the merge
//! `length_LL.parquet` (one per length), `instances.parquet` and `manifest.toml`. `--shard i/N`
//! processes the instances with `index % N == i` only, so that N machines can share one dataset.

mod config;
mod features;
mod table;
mod windows;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

pub use config::DatasetConfig;
pub use features::{decode_features, feature_len, feature_names, state_features};
pub use table::{DatasetRow, InstanceStats, read_rows, write_rows, write_stats};
pub use windows::window_starts;

use crate::error::InputError;
use crate::files::write_atomic;
use crate::planner::{LibrarySource, plan};
use crate::primitive::{PrimitiveLibrary, baseline_set};
use crate::problem::{AnytimeSolution, generate_instance};
use crate::progress;
use crate::robot::Robot;
use crate::seed::{Fingerprint, derive_seed, rng_for};

/// Purposes of derived seeds, so that no two random choices share a stream (1: the baseline
/// libraries, `baseline_set`).
const PLAN_SEED: u64 = 2;
const WINDOW_SEED: u64 = 3;

/// Which instances this process handles: those with `index % count == index_of_shard`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Shard {
    /// This shard, in 0..count.
    pub index: usize,
    /// Number of shards.
    pub count: usize,
}

impl Shard {
    /// Every instance.
    pub const ALL: Shard = Shard { index: 0, count: 1 };

    /// Parses `i/N` with 0 ≤ i < N.
    pub fn parse(text: &str) -> Result<Shard, String> {
        let (i, n) = text
            .split_once('/')
            .ok_or_else(|| format!("'{text}' is not of the form i/N"))?;
        let (index, count) = (i.trim().parse::<usize>(), n.trim().parse::<usize>());
        match (index, count) {
            (Ok(index), Ok(count)) if count > 0 && index < count => Ok(Shard { index, count }),
            _ => Err(format!("'{text}': need integers 0 ≤ i < N")),
        }
    }

    fn owns(&self, instance: usize) -> bool {
        instance % self.count == self.index
    }
}

/// The result of one instance, as stored in its part file.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Part {
    fingerprint: u64,
    stats: InstanceStats,
    rows: Vec<DatasetRow>,
}

/// What a run did.
#[derive(Debug, Clone, PartialEq)]
pub struct RunSummary {
    /// Instances of this shard planned on in this run (not counting skipped ones).
    pub processed: usize,
    /// Of those, the ones with at least one solution.
    pub solved: usize,
    /// Instances of this shard already done by an earlier run.
    pub skipped: usize,
    /// Whether every instance (all shards) is done and the dataset files were written.
    pub merged: bool,
    /// Wall time (s).
    pub wall_s: f64,
}

impl RunSummary {
    /// One line for the log about the dataset `name` in `out`.
    pub fn describe(&self, name: &str, out: &Path) -> String {
        format!(
            "dataset {name}: planned on {} instances ({} solved) in {:.1} s, {} already done{}",
            self.processed,
            self.solved,
            self.wall_s,
            self.skipped,
            if self.merged {
                format!("; wrote {}", out.display())
            } else {
                "; other shards still pending: run `dbtrain dataset merge` when all are done".into()
            }
        )
    }
}

fn part_path(out: &Path, index: usize) -> PathBuf {
    out.join("parts").join(format!("{index:06}.msgpack"))
}

/// The rows file of `length` in the dataset folder `dir`.
pub fn rows_file(dir: &Path, length: usize) -> PathBuf {
    dir.join(format!("length_{length:02}.parquet"))
}

/// Reads a part, checking that it was made with this config; None when the file is absent.
fn read_part(path: &Path, config: &DatasetConfig) -> Result<Option<Part>, InputError> {
    crate::parts::read_part(path, config.fingerprint(), "dataset")
}

impl crate::parts::Stamped for Part {
    fn fingerprint(&self) -> u64 {
        self.fingerprint
    }
}

/// Builds (or resumes) the dataset of `config` in `out` for the instances of `shard`; merges the
/// parts into the dataset files once every instance is done.
pub fn run(
    config: &DatasetConfig,
    out: &Path,
    shard: Shard,
    progress: bool,
) -> anyhow::Result<RunSummary> {
    let clock = Instant::now();
    crate::parts::check_folder::<Part>(&out.join("parts"), config.fingerprint(), "dataset")?;
    for dir in [out.join("parts"), out.join("instances")] {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let mine: Vec<usize> = (0..config.instances).filter(|&i| shard.owns(i)).collect();
    let job = crate::parts::Job {
        kind: "dataset",
        fingerprint: config.fingerprint(),
        part_path: |&index: &usize| part_path(out, index),
    };
    let pending = job.pending::<usize, Part>(&mine)?;
    let robot = config.robot_model();
    let libraries = pending.setup(|| {
        baseline_set(
            robot.as_ref(),
            config.library_size,
            config.seed,
            config.repeats,
        )
    });
    let bar = progress::bar(
        pending.units.len() as u64,
        progress,
        "{prefix} [{bar:30}] {pos}/{len} instances {msg} (ETA {eta})",
    );
    bar.set_prefix(format!("dataset {}", config.name));
    let solved = AtomicUsize::new(0);
    job.run(
        &pending,
        &bar,
        || (),
        |(), &index| solve_instance(config, robot.as_ref(), &libraries, index, out),
        |part, n| {
            let s = solved.fetch_add(usize::from(part.stats.solved), Ordering::Relaxed)
                + usize::from(part.stats.solved);
            let minutes = clock.elapsed().as_secs_f64() / 60.0;
            format!("{:.1}/min, solved {s}/{n}", n as f64 / minutes.max(1e-9))
        },
    )?;
    let complete = (0..config.instances).all(|i| part_path(out, i).exists());
    if complete {
        merge(config, out)?;
    }
    Ok(RunSummary {
        processed: pending.units.len(),
        solved: solved.into_inner(),
        skipped: pending.skipped,
        merged: complete,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// Plans on instance `index` `repeats` times and cuts every reported solution into rows.
fn solve_instance(
    config: &DatasetConfig,
    robot: &dyn Robot,
    libraries: &[PrimitiveLibrary],
    index: usize,
    out: &Path,
) -> anyhow::Result<Part> {
    let clock = Instant::now();
    let instance = generate_instance(
        config.robot_model(),
        &config.instance,
        config.seed,
        index as u64,
    )
    .with_context(|| format!("instance {index}"))?;
    instance.save(&crate::problem::instance_path(
        &out.join("instances"),
        index as u64,
    ))?;
    let problem = &instance.problem;
    let generation = &instance.generation;
    let mut solutions: Vec<AnytimeSolution> = Vec::new();
    let (mut firsts, mut repeats_solved, mut hit_time_limit) = (Vec::new(), 0, false);
    for (repeat, library) in libraries.iter().enumerate() {
        let seed = derive_seed(config.seed, &[PLAN_SEED, index as u64, repeat as u64]);
        let outcome = plan(
            problem,
            &mut LibrarySource::new(library.clone()),
            &config.planner,
            seed,
        );
        hit_time_limit |= outcome.hit_time_limit;
        if let Some(first) = outcome.solutions.first() {
            firsts.push(first.time_s);
            repeats_solved += 1;
        }
        solutions.extend(outcome.solutions);
    }
    let best = solutions
        .iter()
        .map(|s| s.cost)
        .fold(f64::INFINITY, f64::min);
    let mut start_features = Vec::new();
    state_features(robot, &problem.start, &mut start_features);
    let mut goal_features = Vec::new();
    state_features(robot, &problem.goal, &mut goal_features);
    let mut rng = rng_for(derive_seed(config.seed, &[WINDOW_SEED]), index as u64);
    let mut rows = Vec::new();
    for (id, solution) in solutions.iter().enumerate() {
        let steps = solution.actions.len();
        for &length in &config.lengths {
            for start in window_starts(steps, length, &mut rng) {
                let mut features = Vec::with_capacity(feature_len(robot));
                state_features(robot, &solution.states[start], &mut features);
                rows.push(DatasetRow {
                    instance: index as u32,
                    solution: id as u32,
                    length: length as u32,
                    start: features,
                    actions: solution.actions[start..start + length].concat(),
                    cost: solution.cost,
                    rel_cost: (best / solution.cost).min(1.0),
                    rel_loc: start as f64 / steps as f64,
                    width: generation.width,
                    height: generation.height,
                    density: generation.density,
                    instance_start: start_features.clone(),
                    instance_goal: goal_features.clone(),
                });
            }
        }
    }
    let stats = InstanceStats {
        instance: index as u32,
        solved: repeats_solved > 0,
        repeats_solved,
        repeats: config.repeats as u32,
        best_cost: best.is_finite().then_some(best),
        time_to_first_s: crate::stats::median(&firsts),
        solutions: solutions.len() as u32,
        rows: rows.len() as u32,
        width: generation.width,
        height: generation.height,
        density: generation.density,
        obstacles: generation.obstacle_count as u32,
        hit_time_limit,
        wall_s: clock.elapsed().as_secs_f64(),
    };
    Ok(Part {
        fingerprint: config.fingerprint(),
        stats,
        rows,
    })
}

/// The manifest: what the dataset holds and how it was made.
#[derive(Debug, Serialize)]
struct Manifest<'a> {
    name: &'a str,
    robot: &'a str,
    dbtrain_version: &'a str,
    instances: usize,
    instances_solved: usize,
    rows_per_length: toml::Table,
    start_features: Vec<String>,
    actions_per_step: usize,
    fingerprint: String,
    config: &'a DatasetConfig,
}

/// Combines every part into `length_LL.parquet`, `instances.parquet` and `manifest.toml`; an
/// error names the missing parts when some shard has not finished.
pub fn merge(config: &DatasetConfig, out: &Path) -> anyhow::Result<()> {
    let mut stats = Vec::with_capacity(config.instances);
    let mut by_length: Vec<Vec<DatasetRow>> = vec![Vec::new(); config.lengths.len()];
    let mut missing = Vec::new();
    for index in 0..config.instances {
        match read_part(&part_path(out, index), config)? {
            Some(part) => {
                for row in part.rows {
                    if let Some(slot) = config
                        .lengths
                        .iter()
                        .position(|&l| l == row.length as usize)
                    {
                        by_length[slot].push(row);
                    }
                }
                stats.push(part.stats);
            }
            None => missing.push(index),
        }
    }
    if !missing.is_empty() {
        anyhow::bail!(
            "{} of {} instances are not done yet (first missing: {}); finish every shard, then merge",
            missing.len(),
            config.instances,
            missing[0]
        );
    }
    let mut rows_per_length = toml::Table::new();
    for (rows, &length) in by_length.iter().zip(&config.lengths) {
        write_rows(rows, &rows_file(out, length))?;
        rows_per_length.insert(
            format!("length_{length:02}"),
            toml::Value::Integer(rows.len() as i64),
        );
    }
    write_stats(&stats, &out.join("instances.parquet"))?;
    let robot = config.robot_model();
    let manifest = Manifest {
        name: &config.name,
        robot: &config.robot,
        dbtrain_version: env!("CARGO_PKG_VERSION"),
        instances: config.instances,
        instances_solved: stats.iter().filter(|s| s.solved).count(),
        rows_per_length,
        start_features: feature_names(robot.as_ref()),
        actions_per_step: robot.nu(),
        fingerprint: format!("{:016x}", config.fingerprint()),
        config,
    };
    let text = toml::to_string(&manifest).context("encoding the manifest")?;
    write_atomic(&out.join("manifest.toml"), text.as_bytes())?;
    Ok(())
}
