//! `dbtrain render`: a picture of a problem and, optionally, a solution.

use std::path::PathBuf;

use crate::problem::{Problem, Solution};
use crate::render::{Overlay, render};

/// Options of `dbtrain render`.
#[derive(Debug, Clone, clap::Args)]
pub struct RenderArgs {
    /// Problem file (dynobench YAML).
    #[arg(long)]
    pub problem: PathBuf,
    /// Solution file to draw over the problem.
    #[arg(long)]
    pub solution: Option<PathBuf>,
    /// Output image: `.svg` or `.png`.
    #[arg(long)]
    pub out: PathBuf,
    /// Image width in pixels.
    #[arg(long, default_value_t = 800)]
    pub width: u32,
}

/// `dbtrain render`: draws the problem and, if given, the solution's trajectory.
pub fn render_problem(args: &RenderArgs) -> anyhow::Result<()> {
    let problem = Problem::load(&args.problem)?;
    let solution = args
        .solution
        .as_ref()
        .map(|path| Solution::load(path, problem.robot.as_ref()))
        .transpose()?;
    let overlay = solution.as_ref().map(|s| Overlay {
        states: &s.states,
        label: format!("cost {:.1} s", s.actions.len() as f64 * problem.robot.dt()),
    });
    render(&problem, overlay.as_ref(), &args.out, args.width)?;
    eprintln!("wrote {}", args.out.display());
    Ok(())
}
