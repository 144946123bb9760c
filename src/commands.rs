//! One function per CLI command: load the inputs, do the work in the library, report.

use std::path::Path;

use anyhow::Context;

use crate::check::{CheckOptions, check_trajectory};
use crate::problem::{Problem, Solution};
use crate::render::{Overlay, render};

/// `dbtrain check`: prints the verdict (text or JSON) and returns whether the solution is feasible.
pub fn check(
    problem: &Path,
    solution: &Path,
    json: bool,
    max_jump: Option<f64>,
) -> anyhow::Result<bool> {
    if let Some(jump) = max_jump
        && !(jump.is_finite() && jump >= 0.0)
    {
        anyhow::bail!("--max-jump: must be a finite number ≥ 0, got {jump}");
    }
    let problem = Problem::load(problem)?;
    let solution = Solution::load(solution, problem.robot.as_ref())?;
    let options = CheckOptions {
        max_jump,
        ..CheckOptions::default()
    };
    let report = check_trajectory(
        &problem,
        &problem.world(),
        &solution.states,
        &solution.actions,
        &options,
    );
    if json {
        println!(
            "{}",
            serde_json::to_string(&report).context("serializing the report")?
        );
    } else {
        println!("{}", report.summary());
    }
    Ok(report.feasible)
}

/// `dbtrain render`: draws the problem and, if given, the solution's trajectory.
pub fn render_problem(
    problem: &Path,
    solution: Option<&Path>,
    out: &Path,
    width: u32,
) -> anyhow::Result<()> {
    let problem = Problem::load(problem)?;
    let solution = solution
        .map(|path| Solution::load(path, problem.robot.as_ref()))
        .transpose()?;
    let overlay = solution.as_ref().map(|s| Overlay {
        states: &s.states,
        label: format!("cost {:.1} s", s.actions.len() as f64 * problem.robot.dt()),
    });
    render(&problem, overlay.as_ref(), out, width)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}
