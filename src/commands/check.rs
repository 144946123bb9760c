//! `dbtrain check`: the independent judge of a solution file, as text or JSON.

use std::path::PathBuf;

use anyhow::Context;

use crate::check::{CheckOptions, check_trajectory};
use crate::problem::{Problem, Solution};

/// Options of `dbtrain check`.
#[derive(Debug, Clone, clap::Args)]
pub struct CheckArgs {
    /// Problem file (dynobench YAML).
    #[arg(long)]
    pub problem: PathBuf,
    /// Solution file (YAML with `states` and `actions`).
    #[arg(long)]
    pub solution: PathBuf,
    /// Print the report as one JSON object instead of text.
    #[arg(long)]
    pub json: bool,
    /// Accept a δ-discontinuous trajectory (db-A* output) whose jumps, start error and goal
    /// distance are at most this (robot distance).
    #[arg(long, value_name = "D")]
    pub max_jump: Option<f64>,
}

/// `dbtrain check`: prints the verdict (text or JSON) and returns whether the solution is feasible.
pub fn check(args: &CheckArgs) -> anyhow::Result<bool> {
    let max_jump = args.max_jump;
    if let Some(jump) = max_jump
        && !(jump.is_finite() && jump >= 0.0)
    {
        anyhow::bail!("--max-jump: must be a finite number ≥ 0, got {jump}");
    }
    let problem = Problem::load(&args.problem)?;
    let solution = Solution::load(&args.solution, problem.robot.as_ref())?;
    let options = CheckOptions {
        max_jump,
        ..CheckOptions::default()
    };
    let report = check_trajectory(&problem, &solution.states, &solution.actions, &options);
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&report).context("serializing the report")?
        );
    } else {
        println!("{}", report.summary());
    }
    Ok(report.feasible)
}
