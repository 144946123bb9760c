//! The `dbtrain` command line: parses arguments, dispatches to the library, reports errors.

use std::path::PathBuf;
use std::process::ExitCode;

use clap::{Parser, Subcommand};

/// Kinodynamic motion planning with kMP-db-A*, accelerated by diffusion-generated motion primitives.
#[derive(Parser)]
#[command(name = "dbtrain", version, about, long_about = None)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// The whole pipeline at small scale for unicycle1_v0, in minutes: random instances solved
    /// into a dataset, one diffusion model per primitive length trained with the planner's score
    /// on a validation set, and a bench of the models against the baseline on held-back
    /// instances; prints the bench's table and where its report and plots are. Resumable: a
    /// rerun continues where it stopped.
    Quickstart {
        /// Output folder (dataset/, model/, bench/).
        #[arg(long, default_value = "runs/quickstart")]
        out: PathBuf,
        /// Seed of every random choice: the dataset and training use it, the validation set
        /// and the held-out bench instances seeds derived from it.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Plan a trajectory for one problem with kMP-db-A* (anytime): repeated db-A* searches with
    /// more primitives and a smaller δ, each result repaired by trajectory optimization and
    /// checked; writes the best trajectory and every solution found (`solutions:`), exit 1 when
    /// none is found. --search-only runs one db-A* search and writes its δ-bounded trajectory.
    Plan {
        /// Problem file (dynobench YAML).
        #[arg(long)]
        problem: PathBuf,
        /// Primitive library (.parquet, or dynoplan .msgpack/.bin); default: a 2000-primitive
        /// rollout library generated once into data/primitives/.
        #[arg(long)]
        primitives: Option<PathBuf>,
        /// Planner config (TOML, see configs/planner/); default: the robot's built-in one.
        #[arg(long)]
        config: Option<PathBuf>,
        /// A training run (runs/<name>/): its diffusion models sample the primitives for this
        /// problem before the loop starts (instead of --primitives).
        #[arg(long, value_name = "RUN")]
        model: Option<PathBuf>,
        /// With --model: network evaluations per sample (strided over each model's T, at least
        /// 2); default: the run's [sampling] steps, else all T.
        #[arg(long, value_name = "S", requires = "model")]
        sampling_steps: Option<usize>,
        /// Primitives in the first iteration, n₀ (overrides the config).
        #[arg(long, value_name = "N")]
        num_primitives: Option<usize>,
        /// Run one db-A* search only (no optimization, no loop).
        #[arg(long)]
        search_only: bool,
        /// Discontinuity bound δ₀ (overrides the config; default 0.5).
        #[arg(long, value_name = "D")]
        delta: Option<f64>,
        /// Wall-time limit in seconds (overrides the config; default 10).
        #[arg(long, value_name = "S")]
        time_limit: Option<f64>,
        /// Most iterations of the loop (overrides the config; default: until the time limit).
        /// A budget that does not depend on the machine's speed: the same seed then gives the
        /// same solutions on any machine, as long as the time limit is not reached first.
        #[arg(long, value_name = "N")]
        max_iterations: Option<usize>,
        /// Most applicable primitives tried per expansion (overrides the config; default 10).
        #[arg(long, value_name = "N")]
        max_candidates: Option<usize>,
        /// Weight w of the search heuristic, f = g + w·h (overrides the config; default 1).
        #[arg(long, value_name = "W")]
        weight: Option<f64>,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Output solution file (YAML).
        #[arg(long)]
        out: PathBuf,
    },
    /// Check a solution against a problem: dynamics, goal, collisions, bounds. Exit 0 iff feasible,
    /// 1 if infeasible, 2 on bad input.
    Check {
        /// Problem file (dynobench YAML).
        #[arg(long)]
        problem: PathBuf,
        /// Solution file (YAML with `states` and `actions`).
        #[arg(long)]
        solution: PathBuf,
        /// Print the report as one JSON object instead of text.
        #[arg(long)]
        json: bool,
        /// Accept a δ-discontinuous trajectory (db-A* output) whose jumps, start error and goal
        /// distance are at most this (robot distance).
        #[arg(long, value_name = "D")]
        max_jump: Option<f64>,
    },
    /// Generate a baseline motion primitive library: random rollouts (or solved boundary value
    /// problems) cut into 5–20 step pieces, canonical, ordered by greedy max-min dispersion so
    /// that any prefix covers well.
    Primitives {
        /// Robot type, e.g. unicycle1_v0.
        #[arg(long)]
        robot: String,
        /// Number of primitives.
        #[arg(long, default_value_t = 1000)]
        count: usize,
        /// Output file: .parquet, or .msgpack for dynoplan's format.
        #[arg(long)]
        out: PathBuf,
        /// Generation method: rollout (random piecewise-constant controls) or bvp (random start
        /// to a random state within ±1 m, free final time, solved by trajectory optimization).
        #[arg(long, value_enum, default_value = "rollout")]
        method: dbtrain::commands::PrimitiveMethod,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Generate random problem instances (paper §V.A) as DIR/0000.yaml, DIR/0001.yaml, …: a W×H
    /// map from (0, 0), axis-aligned boxes at random positions until the exact union density
    /// reaches a random target (within +0.01), a start and a goal that are collision-free, at
    /// least --min-separation apart and joined by a path for the robot's width. Each file is a
    /// dynobench problem plus a `generation:` map (seed, index, size, density). Instance i
    /// depends only on --seed, i and the ranges; files already there with the same ones are kept.
    Instances {
        /// Robot type, e.g. unicycle1_v0.
        #[arg(long)]
        robot: String,
        /// Number of instances (indices 0..N).
        #[arg(long, value_name = "N")]
        count: usize,
        /// Output folder (created if missing).
        #[arg(long, value_name = "DIR")]
        out: PathBuf,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
        /// Map width range in m, uniform per instance [default: 5,10].
        #[arg(long, value_name = "A,B", value_parser = range)]
        width_range: Option<[f64; 2]>,
        /// Map height range in m [default: 5,10].
        #[arg(long, value_name = "A,B", value_parser = range)]
        height_range: Option<[f64; 2]>,
        /// Target obstacle density range, union area / map area, below 0.9 [default: 0.1,0.4].
        #[arg(long, value_name = "A,B", value_parser = range)]
        density_range: Option<[f64; 2]>,
        /// Obstacle side length range in m, per side [default: 0.3,1.5].
        #[arg(long, value_name = "A,B", value_parser = range)]
        obstacle_size_range: Option<[f64; 2]>,
        /// Smallest start–goal distance in m [default: half the smaller side of each map].
        #[arg(long, value_name = "M")]
        min_separation: Option<f64>,
    },
    /// Build a training dataset (paper §V.A): random instances solved by kMP-db-A* (several
    /// repeats, each with its own baseline library draw), every solution cut into windows of the
    /// configured lengths, written as one Parquet file per length plus instances.parquet and
    /// manifest.toml. Resumable (finished instances are kept in parts/), --shard i/N for many
    /// machines, `dataset merge` to combine the shards' parts.
    Dataset {
        /// `merge`: only combine the part files (of every shard) into the dataset files.
        #[arg(value_enum)]
        action: Option<dbtrain::commands::DatasetAction>,
        /// Dataset config (TOML, see configs/dataset/).
        #[arg(long)]
        config: PathBuf,
        /// Output folder; default data/datasets/<name>/.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replaces the config's `seed`, from which every random choice of the job flows.
        #[arg(long)]
        seed: Option<u64>,
        /// Process only the instances with index % N == i (i/N, e.g. a Slurm array task id and
        /// count); every shard writes its own part files into the same folder.
        #[arg(long, value_parser = dbtrain::dataset::Shard::parse)]
        shard: Option<dbtrain::dataset::Shard>,
    },
    /// Train one conditioned diffusion model per primitive length on a dataset (building the
    /// dataset first if the config names its config), scoring the models with the planner on a
    /// validation set every few epochs and keeping the best checkpoint; resumes an interrupted
    /// run. Writes runs/<name>/ (checkpoints, metrics.parquet, training.svg).
    Train {
        /// Training config (TOML, see configs/train/).
        #[arg(long)]
        config: PathBuf,
        /// Run folder; default runs/<name>/.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replaces the config's `seed`, from which every random choice of the job flows.
        #[arg(long)]
        seed: Option<u64>,
        /// After training, copy what a repository ships into this new folder: the best epoch's
        /// weights, the config, progress, metrics and plot; no optimizer state, no other epoch.
        /// `train` on the shipped folder goes on from the best epoch's weights.
        #[arg(long, value_name = "DIR")]
        ship_to: Option<PathBuf>,
    },
    /// Search training hyperparameters by successive halving (paper §VI): trial configs drawn
    /// from a space around a base training config, each trained for a few epochs and scored by
    /// the planner on the validation set; the best 1/η go on with η times the epochs. Writes
    /// runs/<name>/tune/ (one training run per trial, report.md, results.parquet, best.toml);
    /// resumable.
    Tune {
        /// Tune config (TOML, see configs/tune/).
        #[arg(long)]
        config: PathBuf,
        /// Output folder; default runs/<name>/tune/.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replaces the config's `seed`, from which every random choice of the job flows.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Benchmark a trained run against the baseline (paper §VI): random instances and canonical
    /// problems × trials, both arms with the same planner seeds, the default planner setting and
    /// each swept one (n₀, δ₀). Writes <model>/bench/<name>/ with report.md (the paper's tables:
    /// success, durations, costs and regrets with their quartiles), results.parquet (one row per
    /// trial) and regret.svg. Resumable: finished setting × instance units are kept in parts/.
    Bench {
        /// Bench config (TOML, see configs/bench/).
        #[arg(long)]
        config: PathBuf,
        /// Output folder; default <model>/bench/<name>/.
        #[arg(long)]
        out: Option<PathBuf>,
        /// Replaces the config's `seed`, from which every random choice of the job flows.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Dump the trajectory optimizer's corpus: the δ-bounded search results kMP-db-A* hands to
    /// the optimizer on a robot's canonical problems (several seeds, the first iterations) and
    /// on random instances drawn like its default dataset's, for `cargo bench --bench trajopt`.
    /// Iteration budgets only, so the same flags give the same corpus on any machine.
    Corpus(dbtrain::commands::CorpusArgs),
    /// Draw a problem and, optionally, a solution as SVG or PNG (by the extension of --out).
    Render {
        /// Problem file (dynobench YAML).
        #[arg(long)]
        problem: PathBuf,
        /// Solution file to draw over the problem.
        #[arg(long)]
        solution: Option<PathBuf>,
        /// Output image: `.svg` or `.png`.
        #[arg(long)]
        out: PathBuf,
        /// Image width in pixels.
        #[arg(long, default_value_t = 800)]
        width: u32,
    },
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

fn run(cli: Cli) -> anyhow::Result<ExitCode> {
    match cli.command {
        Command::Check {
            problem,
            solution,
            json,
            max_jump,
        } => {
            let feasible = dbtrain::commands::check(&problem, &solution, json, max_jump)?;
            Ok(if feasible {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Quickstart { out, seed } => {
            dbtrain::commands::quickstart(&out, seed)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Corpus(args) => {
            dbtrain::commands::corpus(&args)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Render {
            problem,
            solution,
            out,
            width,
        } => {
            dbtrain::commands::render_problem(&problem, solution.as_deref(), &out, width)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Plan {
            problem,
            primitives,
            config,
            model,
            sampling_steps,
            num_primitives,
            search_only,
            delta,
            time_limit,
            max_iterations,
            max_candidates,
            weight,
            seed,
            out,
        } => {
            let found = dbtrain::commands::plan(&dbtrain::commands::PlanArgs {
                search_only,
                problem: &problem,
                primitives: primitives.as_deref(),
                config: config.as_deref(),
                model: model.as_deref(),
                sampling_steps,
                num_primitives,
                delta,
                time_limit_s: time_limit,
                max_iterations,
                heuristic_weight: weight,
                max_candidates,
                seed,
                out: &out,
            })?;
            Ok(if found {
                ExitCode::SUCCESS
            } else {
                ExitCode::from(1)
            })
        }
        Command::Primitives {
            robot,
            count,
            out,
            method,
            seed,
        } => {
            dbtrain::commands::primitives(&robot, method, count, seed, &out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Instances {
            robot,
            count,
            out,
            seed,
            width_range,
            height_range,
            density_range,
            obstacle_size_range,
            min_separation,
        } => {
            dbtrain::cli_instances::run_instances(&dbtrain::cli_instances::InstancesArgs {
                robot,
                count,
                out,
                seed,
                width_range,
                height_range,
                density_range,
                obstacle_size_range,
                min_separation,
            })?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Dataset {
            action,
            config,
            out,
            seed,
            shard,
        } => {
            dbtrain::commands::dataset(action, &config, out.as_deref(), seed, shard)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Train {
            config,
            out,
            seed,
            ship_to,
        } => {
            dbtrain::commands::train(&config, out.as_deref(), seed, ship_to.as_deref())?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Tune { config, out, seed } => {
            dbtrain::commands::tune(&config, out.as_deref(), seed)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Bench { config, out, seed } => {
            dbtrain::commands::bench(&config, out.as_deref(), seed)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}

fn main() -> ExitCode {
    match run(Cli::parse()) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
