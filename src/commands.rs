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

/// `dbtrain primitives --method rollout`: generates and writes a baseline library.
pub fn primitives(robot: &str, count: usize, seed: u64, out: &Path) -> anyhow::Result<()> {
    if count == 0 {
        anyhow::bail!("--count: must be at least 1");
    }
    let model = crate::robot::robot_by_name(robot).map_err(|e| anyhow::anyhow!("--robot: {e}"))?;
    let config = crate::primitive::RolloutConfig {
        count,
        seed,
        ..Default::default()
    };
    let clock = std::time::Instant::now();
    let library = crate::primitive::rollout_library(model.as_ref(), &config, true);
    crate::primitive::save_library(&library, model.as_ref(), out)?;
    eprintln!(
        "wrote {} primitives for {robot} to {} in {:.2} s",
        library.len(),
        out.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Options of `dbtrain plan`.
pub struct PlanArgs<'a> {
    /// Stop after the search (write the δ-bounded trajectory) instead of optimizing it.
    pub search_only: bool,
    /// Problem file.
    pub problem: &'a Path,
    /// Primitive library file.
    pub primitives: &'a Path,
    /// Use only the first N primitives of the library.
    pub num_primitives: Option<usize>,
    /// Discontinuity bound δ.
    pub delta: f64,
    /// Wall-time limit (s).
    pub time_limit_s: f64,
    /// Most new nodes per expansion.
    pub max_new_nodes: usize,
    /// Weight of the heuristic (≥ 1).
    pub heuristic_weight: f64,
    /// Most applicable primitives tried per expansion.
    pub max_candidates: usize,
    /// Seed of the primitive shuffle.
    pub seed: u64,
    /// Output solution file.
    pub out: &'a Path,
}

/// `dbtrain plan`: one db-A* search, then (unless `search_only`) trajectory optimization and the
/// independent check. Writes the δ-bounded or the feasible trajectory; returns false ("no
/// solution") when the search finds nothing within the limits or the optimizer cannot repair it.
pub fn plan(args: &PlanArgs) -> anyhow::Result<bool> {
    if !(args.delta.is_finite() && args.delta > 0.0) {
        anyhow::bail!("--delta: must be a positive number, got {}", args.delta);
    }
    if !(args.time_limit_s.is_finite() && args.time_limit_s >= 0.0) {
        anyhow::bail!(
            "--time-limit: must be a number of seconds ≥ 0, got {}",
            args.time_limit_s
        );
    }
    if !(args.heuristic_weight.is_finite() && args.heuristic_weight >= 1.0) {
        anyhow::bail!(
            "--weight: must be a number ≥ 1, got {}",
            args.heuristic_weight
        );
    }
    let problem = Problem::load(args.problem)?;
    let robot = problem.robot.as_ref();
    let mut library = crate::primitive::load_library(args.primitives, robot)?;
    if let Some(n) = args.num_primitives {
        library = library.prefix(n);
    }
    let world = problem.world();
    let index = crate::search::primitive_index(&problem, &library);
    let params = crate::search::SearchParams {
        delta: args.delta,
        time_limit_s: args.time_limit_s,
        max_new_nodes: args.max_new_nodes.max(1),
        heuristic_weight: args.heuristic_weight,
        max_candidates: args.max_candidates.max(1),
        ..Default::default()
    };
    let mut rng = crate::seed::rng_for(args.seed, 0);
    let outcome = crate::search::search(&problem, &world, &library, &index, &params, &mut rng);
    let s = &outcome.stats;
    eprintln!(
        "{} primitives, delta {}: {} expansions ({:.0}/s), {} nodes, {} collision checks, {} NN queries, {:.3} s",
        library.len(),
        args.delta,
        s.expansions,
        s.expansions_per_s(),
        s.nodes,
        s.collision_checks,
        s.nn_queries,
        s.time_s
    );
    let Some(found) = outcome.solution else {
        eprintln!("no solution within the limits");
        return Ok(false);
    };
    if args.search_only {
        let solution = Solution {
            cost: Some(found.actions.len() as f64 * robot.dt()),
            feasible: Some(false),
            states: found.states,
            actions: found.actions,
            delta: Some(args.delta),
            time_s: Some(s.time_s),
            solutions: Vec::new(),
        };
        solution.save(args.out)?;
        eprintln!(
            "wrote a delta-bounded trajectory of {} actions (cost {:.1} s) to {}",
            solution.actions.len(),
            solution.cost.unwrap_or(0.0),
            args.out.display()
        );
        return Ok(true);
    }
    let params = crate::trajopt::TrajoptParams::default();
    let result = crate::trajopt::optimize(
        &problem,
        &world,
        &found.states,
        &found.actions,
        true,
        &params,
    );
    let report = check_trajectory(
        &problem,
        &world,
        &result.states,
        &result.actions,
        &CheckOptions::default(),
    );
    eprintln!(
        "optimized in {} SQP iterations ({} QPs, {:.2} s in Clarabel, {:.2} s total): {}",
        result.iterations,
        result.qp.solves,
        result.qp.solve_s,
        result.qp.total_s,
        report.summary()
    );
    if !report.feasible {
        eprintln!(
            "no solution: the optimizer could not repair the search result (try another --seed or a smaller --delta)"
        );
        return Ok(false);
    }
    let time_s = s.time_s + result.qp.total_s;
    let solution = Solution {
        cost: Some(report.cost),
        feasible: Some(true),
        states: result.states,
        actions: result.actions,
        delta: Some(args.delta),
        time_s: Some(time_s),
        solutions: Vec::new(),
    };
    solution.save(args.out)?;
    eprintln!(
        "wrote a feasible trajectory (cost {:.1} s) to {}",
        report.cost,
        args.out.display()
    );
    Ok(true)
}
