//! The `dbtrain` command line: parses arguments, dispatches to the library, reports errors.
//! Every command's options are one `clap::Args` struct in `dbtrain::commands`; the defaults
//! that live in the library (the robots' planner configs, the instance ranges) are written
//! into `--help` from there, so the help never repeats a number by hand.

use std::process::ExitCode;

use clap::{CommandFactory, FromArgMatches, Parser, Subcommand};
use dbtrain::commands;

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
    Quickstart(commands::QuickstartArgs),
    /// Plan a trajectory for one problem with kMP-db-A* (anytime): repeated db-A* searches with
    /// more primitives and a smaller δ, each result repaired by trajectory optimization and
    /// checked; writes the best trajectory and every solution found (`solutions:`), exit 1 when
    /// none is found. --search-only runs one db-A* search and writes its δ-bounded trajectory.
    Plan(Box<commands::PlanArgs>),
    /// Check a solution against a problem: dynamics, goal, collisions, bounds. Exit 0 iff feasible,
    /// 1 if infeasible, 2 on bad input.
    Check(commands::CheckArgs),
    /// Generate a baseline motion primitive library: random rollouts (or solved boundary value
    /// problems) cut into 5–20 step pieces, canonical, ordered by greedy max-min dispersion so
    /// that any prefix covers well.
    Primitives(commands::PrimitivesArgs),
    /// Generate random problem instances (paper §V.A) as DIR/0000.yaml, DIR/0001.yaml, …: a W×H
    /// map from (0, 0), axis-aligned boxes at random positions until the exact union density
    /// reaches a random target (within +0.01), a start and a goal that are collision-free, at
    /// least --min-separation apart and joined by a path for the robot's width. Each file is a
    /// dynobench problem plus a `generation:` map (seed, index, size, density). Instance i
    /// depends only on --seed, i and the ranges; files already there with the same ones are kept.
    Instances(commands::InstancesArgs),
    /// Build a training dataset (paper §V.A): random instances solved by kMP-db-A* (several
    /// repeats, each with its own baseline library draw), every solution cut into windows of the
    /// configured lengths, written as one Parquet file per length plus instances.parquet and
    /// manifest.toml, into data/datasets/<name>/ by default. Resumable (finished instances are kept in parts/), --shard i/N for many
    /// machines, `dataset merge` to combine the shards' parts.
    Dataset(commands::DatasetArgs),
    /// Train one conditioned diffusion model per primitive length on a dataset (building the
    /// dataset first if the config names its config), scoring the models with the planner on a
    /// validation set every few epochs and keeping the best checkpoint; resumes an interrupted
    /// run. Writes runs/<name>/ (checkpoints, metrics.parquet, training.svg).
    Train(commands::TrainArgs),
    /// Search training hyperparameters by asynchronous successive halving (ASHA, paper §VI):
    /// trial configs drawn from a space around a base training config, each trained for a few
    /// epochs and scored by the planner on the validation set; a trial in the top 1/η of its
    /// rung goes on with η times the epochs. Writes runs/<name>/tune/ (the study journal, one
    /// training run per trial, report.md, results.parquet, best.toml); resumable. Running the
    /// same command again while one runs — here or on a machine sharing the folder — adds a
    /// worker to the same study; `jobs` in the config sets the trainings each worker runs at a
    /// time.
    Tune(commands::JobArgs),
    /// Benchmark a trained run against the baseline (paper §VI): random instances and canonical
    /// problems × trials, both arms with the same planner seeds, the default planner setting and
    /// each swept one (n₀, δ₀). Writes <model>/bench/<name>/ with report.md (the paper's tables:
    /// success, durations, costs and regrets with their quartiles), results.parquet (one row per
    /// trial) and regret.svg. Resumable: finished setting × instance units are kept in parts/.
    Bench(commands::JobArgs),
    /// Dump the trajectory optimizer's corpus: the δ-bounded search results kMP-db-A* hands to
    /// the optimizer on a robot's canonical problems (several seeds, the first iterations) and
    /// on random instances drawn like its default dataset's, for `cargo bench --bench trajopt`.
    /// Iteration budgets only, so the same flags give the same corpus on any machine.
    Corpus(commands::CorpusArgs),
    /// Draw a problem and, optionally, a solution as SVG or PNG (by the extension of --out).
    Render(commands::RenderArgs),
}

/// The command line with the library's defaults written into the help of the flags that
/// leave them to the library.
fn command() -> clap::Command {
    let planner = commands::planner_defaults();
    let instances = commands::field_defaults(&dbtrain::problem::InstanceParams::default());
    Cli::command()
        .mut_subcommand("plan", |plan| with_defaults(plan, &planner))
        .mut_subcommand("instances", |cmd| with_defaults(cmd, &instances))
}

/// `cmd` with `[default: …]` added to the help of every argument named in `defaults`.
fn with_defaults(mut cmd: clap::Command, defaults: &[(String, String)]) -> clap::Command {
    for (id, text) in defaults {
        if cmd.get_arguments().any(|a| a.get_id() == id.as_str()) {
            cmd = cmd.mut_arg(id, |arg| {
                let help = arg.get_help().map(|h| h.to_string()).unwrap_or_default();
                arg.help(format!("{help} [default: {text}]"))
            });
        }
    }
    cmd
}

fn run(command: Command) -> anyhow::Result<ExitCode> {
    let success = |done: bool| {
        if done {
            ExitCode::SUCCESS
        } else {
            ExitCode::from(1)
        }
    };
    match command {
        Command::Quickstart(args) => commands::quickstart(&args)?,
        Command::Plan(args) => return Ok(success(commands::plan(&args)?)),
        Command::Check(args) => return Ok(success(commands::check(&args)?)),
        Command::Primitives(args) => commands::primitives(&args)?,
        Command::Instances(args) => commands::instances(&args)?,
        Command::Dataset(args) => commands::dataset(&args)?,
        Command::Train(args) => commands::train(&args)?,
        Command::Tune(args) => commands::tune(&args)?,
        Command::Bench(args) => commands::bench(&args)?,
        Command::Corpus(args) => commands::corpus(&args)?,
        Command::Render(args) => commands::render_problem(&args)?,
    }
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    let cli = Cli::from_arg_matches(&command().get_matches()).unwrap_or_else(|e| e.exit());
    match run(cli.command) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
