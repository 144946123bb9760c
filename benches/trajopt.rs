//! The trajectory optimizer alone, on its corpus (`benches/corpus/<robot>.msgpack`, written by
//! `dbtrain corpus`): every method on every entry, free final time as the planner calls it. Per
//! robot and method: success (the output passes `check`), median and p90 time per call, median
//! SQP iterations, the share of the time inside the QP solver, the trajectory steps evaluated
//! per step factorized (the merit evaluations per linear solve: counted, so it does not depend
//! on the machine's load), and the median cost ratio against the first method on the entries
//! both solved. Then what `shorten` (which the planner runs after
//! every feasible repair) adds: how many solved entries it shortened, the median ratio of the
//! cost after it to the repair's, the median cost ratio after it against the first method's
//! (each shortened as the planner does: what the planner's outputs cost), and the time per call
//! with it. A failed call counts as failed, never dropped.
//!
//! Run with `cargo bench --bench trajopt [-- ROBOT... METHOD...]` (one thread, every method in
//! the same run, so the ratios are side by side; names filter robots and methods).

use std::time::Instant;

use dbtrain::check::{CheckOptions, check_trajectory};
use dbtrain::corpus::Corpus;
use dbtrain::problem::Problem;
use dbtrain::trajopt::{TrajoptMethod, TrajoptParams, optimize, shorten};

#[path = "../tests/common/mod.rs"]
mod common;

/// What one call gave.
struct Call {
    solved: bool,
    time_s: f64,
    solver_s: f64,
    iterations: usize,
    /// The optimizer's counted work: trajectory steps evaluated and factorized.
    evaluated_steps: usize,
    factored_steps: usize,
    cost: f64,
    /// Time of the call to `shorten` that follows a feasible repair in the planner (s).
    shortening_s: f64,
    /// The cost after shortening (the repair's when nothing shorter was found; NaN if unsolved).
    shortened_cost: f64,
}

fn quantile(v: &[f64], q: f64) -> f64 {
    dbtrain::stats::quantile(v, q).unwrap_or(f64::NAN)
}

fn main() {
    let args: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let is_method = |a: &String| TrajoptMethod::ALL.iter().any(|m| m.name() == a);
    let (method_filter, filter): (Vec<String>, Vec<String>) = args.into_iter().partition(is_method);
    let methods: Vec<TrajoptMethod> = TrajoptMethod::ALL
        .into_iter()
        .filter(|m| method_filter.is_empty() || method_filter.iter().any(|f| f == m.name()))
        .collect();
    println!(
        "| robot | method | entries | success | median time (s) | p90 time (s) | median iterations | solver share | steps evaluated per step factored | median cost ratio vs {} | shortened | median cost shortened / repaired | median cost ratio after shortening vs {} | median time with shortening (s) | p90 |",
        methods[0].name(),
        methods[0].name()
    );
    println!("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for robot in dbtrain::robot::robot_names() {
        let path = common::repo(&format!("benches/corpus/{robot}.msgpack"));
        if !path.exists() || !(filter.is_empty() || filter.iter().any(|f| f == robot)) {
            continue;
        }
        let corpus = Corpus::load(&path).expect("a corpus written by dbtrain corpus");
        let problems: Vec<Problem> = corpus
            .entries
            .iter()
            .map(|e| Problem::from_yaml(&e.problem, &e.name).expect("a valid problem"))
            .collect();
        let mut first_costs: Vec<f64> = Vec::new();
        let mut first_shortened_costs: Vec<f64> = Vec::new();
        for (m, method) in methods.iter().enumerate() {
            let params = TrajoptParams {
                method: *method,
                time_limit_s: common::SAFETY_NET_S,
                ..Default::default()
            };
            let calls: Vec<Call> = corpus
                .entries
                .iter()
                .zip(&problems)
                .map(|(entry, problem)| {
                    let clock = Instant::now();
                    let result = optimize(problem, &entry.states, &entry.actions, true, &params);
                    let time_s = clock.elapsed().as_secs_f64();
                    let report = check_trajectory(
                        problem,
                        &result.states,
                        &result.actions,
                        &CheckOptions::default(),
                    );
                    let (shortening_s, shortened_cost) = if report.feasible {
                        let clock = Instant::now();
                        let (shorter, _) =
                            shorten(problem, &result.states, &result.actions, &params);
                        let cost = shorter
                            .map_or(report.cost, |s| s.actions.len() as f64 * problem.robot.dt());
                        (clock.elapsed().as_secs_f64(), cost)
                    } else {
                        (0.0, f64::NAN)
                    };
                    Call {
                        shortening_s,
                        shortened_cost,
                        solved: report.feasible,
                        time_s,
                        solver_s: result.qp.solve_s,
                        iterations: result.iterations,
                        evaluated_steps: result.qp.evaluated_steps,
                        factored_steps: result.qp.factored_steps,
                        cost: if report.feasible {
                            report.cost
                        } else {
                            f64::NAN
                        },
                    }
                })
                .collect();
            let times: Vec<f64> = calls.iter().map(|c| c.time_s).collect();
            let iterations: Vec<f64> = calls.iter().map(|c| c.iterations as f64).collect();
            let solver: f64 = calls.iter().map(|c| c.solver_s).sum();
            let evaluated: usize = calls.iter().map(|c| c.evaluated_steps).sum();
            let factored: usize = calls.iter().map(|c| c.factored_steps).sum();
            let costs: Vec<f64> = calls.iter().map(|c| c.cost).collect();
            let shortened_costs: Vec<f64> = calls.iter().map(|c| c.shortened_cost).collect();
            let (ratio, shortened_ratio) = if m == 0 {
                first_costs = costs;
                first_shortened_costs = shortened_costs;
                ("1".to_string(), "1".to_string())
            } else {
                (
                    median_ratio(&costs, &first_costs),
                    median_ratio(&shortened_costs, &first_shortened_costs),
                )
            };
            let shortened: Vec<f64> = calls
                .iter()
                .filter(|c| c.solved)
                .map(|c| c.shortened_cost / c.cost)
                .collect();
            let with_shortening: Vec<f64> =
                calls.iter().map(|c| c.time_s + c.shortening_s).collect();
            println!(
                "| {robot} | {} | {} | {}/{} | {:.3} | {:.3} | {:.0} | {:.0} % | {:.2} | {ratio} | {}/{} | {:.3} | {shortened_ratio} | {:.3} | {:.3} |",
                method.name(),
                calls.len(),
                calls.iter().filter(|c| c.solved).count(),
                calls.len(),
                quantile(&times, 0.5),
                quantile(&times, 0.9),
                quantile(&iterations, 0.5),
                100.0 * solver / times.iter().sum::<f64>(),
                evaluated as f64 / factored.max(1) as f64,
                shortened.iter().filter(|r| **r < 1.0).count(),
                shortened.len(),
                quantile(&shortened, 0.5),
                quantile(&with_shortening, 0.5),
                quantile(&with_shortening, 0.9),
            );
        }
    }
}

/// The median of `costs[i] / first[i]` over the entries both solved, and how many there are.
fn median_ratio(costs: &[f64], first: &[f64]) -> String {
    let ratios: Vec<f64> = costs
        .iter()
        .zip(first)
        .filter(|(a, b)| a.is_finite() && b.is_finite())
        .map(|(a, b)| a / b)
        .collect();
    format!(
        "{:.3} ({} both solved)",
        quantile(&ratios, 0.5),
        ratios.len()
    )
}
