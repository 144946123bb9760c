//! `dbtrain instances`: random problem instances written as `DIR/0000.yaml`, `DIR/0001.yaml`, …,
//! in parallel, resumable (a file already there with the same robot, seed, index and parameters is
//! kept), with a progress bar and a one-line summary.

use std::path::PathBuf;
use std::sync::Arc;

use anyhow::Context;
use rayon::prelude::*;

use crate::error::InputError;
use crate::problem::{Instance, InstanceError, InstanceParams, generate_instance, instance_path};
use crate::robot::{Robot, robot_by_name};

/// Options of `dbtrain instances`; a range left out keeps the `InstanceParams` default (its
/// value is in `--help`).
#[derive(Debug, Clone, clap::Args)]
pub struct InstancesArgs {
    /// Robot type, e.g. unicycle1_v0.
    #[arg(long)]
    pub robot: String,
    /// Number of instances (indices 0..N).
    #[arg(long, value_name = "N")]
    pub count: usize,
    /// Output folder (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Map width range in m, uniform per instance.
    #[arg(long, value_name = "A,B", value_parser = range)]
    pub width_range: Option<[f64; 2]>,
    /// Map height range in m.
    #[arg(long, value_name = "A,B", value_parser = range)]
    pub height_range: Option<[f64; 2]>,
    /// Target obstacle density range, union area / map area, below 0.9.
    #[arg(long, value_name = "A,B", value_parser = range)]
    pub density_range: Option<[f64; 2]>,
    /// Obstacle side length range in m, per side.
    #[arg(long, value_name = "A,B", value_parser = range)]
    pub obstacle_size_range: Option<[f64; 2]>,
    /// Smallest start–goal distance in m [default: half the smaller side of each map].
    #[arg(long, value_name = "M")]
    pub min_separation: Option<f64>,
}

/// Parses a range `A,B` of two numbers.
fn range(text: &str) -> Result<[f64; 2], String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [a, b] = parts.as_slice() else {
        return Err(format!("expected two numbers A,B, got '{text}'"));
    };
    let number = |s: &str| {
        s.parse::<f64>()
            .map_err(|_| format!("'{s}' is not a number (expected A,B)"))
    };
    Ok([number(a)?, number(b)?])
}

/// Rewrites a parameter error as one about its command-line flag (`width_range` → `--width-range`).
fn as_flag_error(e: InputError) -> anyhow::Error {
    match e {
        InputError::Field { field, message, .. } => {
            anyhow::anyhow!("--{}: {message}", field.replace('_', "-"))
        }
        other => other.into(),
    }
}

/// What happened to one index.
enum Outcome {
    Written(f64),
    Kept(f64),
}

/// `dbtrain instances`: generates instances `0..count` into `out`, skipping files that already
/// hold the same instance, and prints how many were written and their mean density.
pub fn instances(args: &InstancesArgs) -> anyhow::Result<()> {
    if args.count == 0 {
        anyhow::bail!("--count: must be at least 1");
    }
    let robot: Arc<dyn Robot> =
        Arc::from(robot_by_name(&args.robot).map_err(|e| anyhow::anyhow!("--robot: {e}"))?);
    let defaults = InstanceParams::default();
    let params = InstanceParams {
        width_range: args.width_range.unwrap_or(defaults.width_range),
        height_range: args.height_range.unwrap_or(defaults.height_range),
        density_range: args.density_range.unwrap_or(defaults.density_range),
        obstacle_size_range: args
            .obstacle_size_range
            .unwrap_or(defaults.obstacle_size_range),
        min_separation: args.min_separation,
        clearance: defaults.clearance,
    };
    params.validate("command line").map_err(as_flag_error)?;
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("--out: cannot create the folder {}", args.out.display()))?;

    let clock = std::time::Instant::now();
    let bar = crate::progress::bar(
        args.count as u64,
        true,
        "{msg} [{bar:30}] {pos}/{len} ({elapsed}, eta {eta})",
    );
    bar.set_message("instances");
    let outcomes: Vec<Outcome> = (0..args.count as u64)
        .into_par_iter()
        .map(|index| {
            let outcome = one_instance(&robot, &params, args, index);
            bar.inc(1);
            outcome
        })
        .collect::<anyhow::Result<_>>()?;
    bar.finish_and_clear();

    let written = outcomes
        .iter()
        .filter(|o| matches!(o, Outcome::Written(_)))
        .count();
    let mean_density = outcomes
        .iter()
        .map(|o| match o {
            Outcome::Written(d) | Outcome::Kept(d) => d,
        })
        .sum::<f64>()
        / outcomes.len() as f64;
    eprintln!(
        "wrote {written} {} instances to {} ({} already there) in {:.2} s; mean density {mean_density:.3}",
        robot.name(),
        args.out.display(),
        outcomes.len() - written,
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Keeps the file of `index` when it holds this instance, else generates and writes it.
fn one_instance(
    robot: &Arc<dyn Robot>,
    params: &InstanceParams,
    args: &InstancesArgs,
    index: u64,
) -> anyhow::Result<Outcome> {
    let path = instance_path(&args.out, index);
    if path.exists() {
        let existing = Instance::load(&path)?;
        let g = &existing.generation;
        if existing.problem.robot.name() == robot.name()
            && g.seed == args.seed
            && g.index == index
            && g.params == *params
        {
            return Ok(Outcome::Kept(g.density));
        }
        anyhow::bail!(
            "{} already holds another instance (robot {}, seed {}, index {}, or other parameters); \
             choose another --out or remove the file",
            path.display(),
            existing.problem.robot.name(),
            g.seed,
            g.index
        );
    }
    let instance =
        generate_instance(Arc::clone(robot), params, args.seed, index).map_err(|e| match e {
            InstanceError::Params(e) => as_flag_error(e),
            other => other.into(),
        })?;
    instance
        .save(&path)
        .with_context(|| format!("--out: cannot write {}", path.display()))?;
    Ok(Outcome::Written(instance.generation.density))
}
