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

/// Arguments of a command that a later release builds; accepted so that it can say so.
#[derive(clap::Args)]
struct Pending {
    #[arg(trailing_var_arg = true, allow_hyphen_values = true, hide = true)]
    args: Vec<String>,
}

#[derive(Subcommand)]
enum Command {
    /// Plan a trajectory for one problem: one db-A* search, then trajectory optimization (SQP on
    /// Clarabel) and the independent check; writes the feasible trajectory, exit 1 when none is
    /// found. --search-only writes the δ-bounded search result instead (check it with
    /// `check --max-jump D`). The anytime kMP-db-A* loop is not built yet.
    Plan {
        /// Problem file (dynobench YAML).
        #[arg(long)]
        problem: PathBuf,
        /// Primitive library (.parquet, or dynoplan .msgpack/.bin).
        #[arg(long)]
        primitives: PathBuf,
        /// Use only the first N primitives of the library (it is in coverage order).
        #[arg(long, value_name = "N")]
        num_primitives: Option<usize>,
        /// Stop after db-A*: write the δ-bounded trajectory, do not optimize it.
        #[arg(long)]
        search_only: bool,
        /// Discontinuity bound δ (robot distance).
        #[arg(long, default_value_t = 0.5)]
        delta: f64,
        /// Wall-time limit (s).
        #[arg(long, default_value_t = 10.0)]
        time_limit: f64,
        /// Most applicable primitives tried per expansion (a random subset).
        #[arg(long, value_name = "N", default_value_t = dbtrain::search::SearchParams::default().max_candidates)]
        max_candidates: usize,
        /// Weight w of the heuristic (f = g + w·h); 1 = plain A*.
        #[arg(long, value_name = "W", default_value_t = dbtrain::search::SearchParams::default().heuristic_weight)]
        weight: f64,
        /// Most new nodes one expansion may add (the branching cap).
        #[arg(long, value_name = "N", default_value_t = dbtrain::search::SearchParams::default().max_new_nodes)]
        branching: usize,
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
    /// Generate a baseline motion primitive library: random rollouts cut into 5–20 step pieces,
    /// canonical, ordered by greedy max-min dispersion so that any prefix covers well.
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
        /// Generation method (rollout; bvp comes with trajectory optimization).
        #[arg(long, default_value = "rollout")]
        method: String,
        /// Seed of every random choice.
        #[arg(long, default_value_t = 0)]
        seed: u64,
    },
    /// Generate random problem instances. [not built yet]
    Instances(Pending),
    /// Solve random instances and cut the solutions into a Parquet training dataset. [not built yet]
    Dataset(Pending),
    /// Train the per-length conditioned diffusion models. [not built yet]
    Train(Pending),
    /// Successive-halving search over training hyperparameters. [not built yet]
    Tune(Pending),
    /// Baseline vs model benchmark: paper-style tables and plots. [not built yet]
    Bench(Pending),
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

fn pending(name: &str, issue: u32) -> anyhow::Result<ExitCode> {
    eprintln!("dbtrain {name}: not implemented yet (tracked in issue #{issue}); nothing was done");
    Ok(ExitCode::from(2))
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
            num_primitives,
            search_only,
            delta,
            time_limit,
            branching,
            weight,
            max_candidates,
            seed,
            out,
        } => {
            let found = dbtrain::commands::plan(&dbtrain::commands::PlanArgs {
                search_only,
                problem: &problem,
                primitives: &primitives,
                num_primitives,
                delta,
                time_limit_s: time_limit,
                max_new_nodes: branching,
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
            if method != "rollout" {
                return pending(&format!("primitives --method {method}"), 4);
            }
            dbtrain::commands::primitives(&robot, count, seed, &out)?;
            Ok(ExitCode::SUCCESS)
        }
        Command::Instances(_) => pending("instances", 5),
        Command::Dataset(_) => pending("dataset", 5),
        Command::Train(_) => pending("train", 6),
        Command::Tune(_) => pending("tune", 7),
        Command::Bench(_) => pending("bench", 4),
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
