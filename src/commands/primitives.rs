//! `dbtrain primitives`: a baseline motion primitive library, generated and written.

use std::path::PathBuf;

/// Options of `dbtrain primitives`.
#[derive(Debug, Clone, clap::Args)]
pub struct PrimitivesArgs {
    /// Robot type, e.g. unicycle1_v0.
    #[arg(long)]
    pub robot: String,
    /// Number of primitives.
    #[arg(long, default_value_t = 1000)]
    pub count: usize,
    /// Output file: .parquet, or .msgpack for dynoplan's format.
    #[arg(long)]
    pub out: PathBuf,
    /// Generation method: rollout (random piecewise-constant controls) or bvp (random start
    /// to a random state within ±1 m, free final time, solved by trajectory optimization).
    #[arg(long, value_enum, default_value = "rollout")]
    pub method: PrimitiveMethod,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
}

/// How `dbtrain primitives` generates a library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PrimitiveMethod {
    /// Random piecewise-constant control rollouts.
    Rollout,
    /// Two-point boundary value problems solved by trajectory optimization.
    Bvp,
}

/// `dbtrain primitives`: generates and writes a baseline library.
pub fn primitives(args: &PrimitivesArgs) -> anyhow::Result<()> {
    let (robot, count, seed, out) = (args.robot.as_str(), args.count, args.seed, &args.out);
    if count == 0 {
        anyhow::bail!("--count: must be at least 1");
    }
    let model: std::sync::Arc<dyn crate::robot::Robot> = crate::robot::robot_by_name(robot)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?
        .into();
    let clock = std::time::Instant::now();
    let library = match args.method {
        PrimitiveMethod::Rollout => {
            crate::primitive::baseline_library(model.as_ref(), count, seed, true)
        }
        PrimitiveMethod::Bvp => {
            let config = crate::primitive::BvpConfig {
                count,
                seed,
                ..Default::default()
            };
            let (library, report) = crate::primitive::bvp_library(model.clone(), &config, true);
            eprintln!(
                "solved {} of {} boundary value problems",
                report.solved, report.attempted
            );
            if library.len() < count {
                anyhow::bail!(
                    "only {} of {count} primitives: too many boundary value problems failed",
                    library.len()
                );
            }
            library
        }
    };
    crate::primitive::save_library(&library, model.as_ref(), out)?;
    eprintln!(
        "wrote {} primitives for {robot} to {} in {:.2} s",
        library.len(),
        out.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}
