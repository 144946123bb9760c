//! Calibrates the work units of `planner::Work`: runs kMP-db-A* to its first solution on the
//! canonical problems and on random instances of all three robots, and fits the seconds per
//! unit of each planner count by least squares of the relative error (weights kept ≥ 0), so
//! that `Work::units_s` estimates the time to the first solution on this machine; and times the
//! shipped models (`runs/<robot>/`) sampling for those instances, for the seconds per network
//! multiply-add (the median). Prints the fitted `WORK_WEIGHTS_S`, and how well the current
//! weights and the fitted ones track wall time (rank correlation, ratio quartiles), per robot.
//!
//! Run with `cargo bench --bench work_units` (≈ 1 min) on one quiet core of the machine kind the
//! weights are for; paste the printed constant into `src/planner/work.rs`.

use dbtrain::dataset::DatasetConfig;
use dbtrain::learn::ModelSet;
use dbtrain::planner::{LibrarySource, Work, default_params, plan};
use dbtrain::primitive::baseline_library;
use dbtrain::problem::{Problem, generate_instance};
use dbtrain::stats::{quantile, rank_correlation};
use nalgebra::{DMatrix, DVector};

#[path = "../tests/common/mod.rs"]
mod common;

/// One run: its robot, time to the first solution (s) and the work until then.
struct Run {
    robot: &'static str,
    time_s: f64,
    work: Work,
}

/// Runs the planner on `problem` with each seed in `seeds` and keeps the solved runs.
fn runs(robot: &'static str, problem: &Problem, seeds: u64, out: &mut Vec<Run>) {
    let library = baseline_library(problem.robot.as_ref(), 2000, 0, false);
    let mut params = default_params(robot).expect("embedded planner config");
    params.stop_after_first = true;
    for seed in 0..seeds {
        let outcome = plan(
            problem,
            &mut LibrarySource::new(library.clone()),
            &params,
            seed,
        );
        if let Some(first) = outcome.solutions.first()
            && let Some(work) = outcome.work_until(first.cost)
        {
            out.push(Run {
                robot,
                time_s: first.time_s,
                work,
            });
        }
    }
}

/// The planner's weights (the first five counts) by non-negative least squares of `rows · w ≈ 1`
/// (each row a run's counts over its time): the weights with the smallest relative errors, by
/// dropping the most negative weight until none is.
fn fit(runs: &[Run]) -> [f64; 6] {
    let mut active: Vec<usize> = (0..5).collect();
    loop {
        let a = DMatrix::from_fn(runs.len(), active.len(), |i, j| {
            runs[i].work.counts()[active[j]] as f64 / runs[i].time_s
        });
        let b = DVector::from_element(runs.len(), 1.0);
        let w = a
            .clone()
            .svd(true, true)
            .solve(&b, 1e-12)
            .expect("least squares");
        match (0..active.len()).min_by(|&i, &j| w[i].total_cmp(&w[j])) {
            Some(worst) if w[worst] < 0.0 => {
                active.remove(worst);
            }
            _ => {
                let mut weights = [0.0; 6];
                for (j, &k) in active.iter().enumerate() {
                    weights[k] = w[j];
                }
                return weights;
            }
        }
    }
}

/// Rank correlation and the quartiles of predicted / measured time of `runs` under `weights`.
fn agreement(runs: &[&Run], weights: &[f64; 6]) -> String {
    let predicted: Vec<f64> = runs
        .iter()
        .map(|r| {
            r.work
                .counts()
                .iter()
                .zip(weights)
                .map(|(&n, w)| n as f64 * w)
                .sum()
        })
        .collect();
    let measured: Vec<f64> = runs.iter().map(|r| r.time_s).collect();
    let ratios: Vec<f64> = predicted
        .iter()
        .zip(&measured)
        .map(|(p, m)| p / m)
        .collect();
    let q = |x| quantile(&ratios, x).unwrap_or(f64::NAN);
    format!(
        "{} runs, rank correlation {:.3}, predicted/measured {:.2} [{:.2}, {:.2}]",
        runs.len(),
        rank_correlation(&predicted, &measured).unwrap_or(f64::NAN),
        q(0.5),
        q(0.25),
        q(0.75)
    )
}

fn main() {
    let (mut all, mut problems) = (Vec::new(), Vec::new());
    for (robot, instance) in common::CANONICAL {
        let problem = Problem::load(&common::problem_path(robot, instance)).expect("problem");
        runs(robot, &problem, 3, &mut all);
    }
    for robot in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let config = DatasetConfig::load(&common::repo(&format!("configs/dataset/{robot}.toml")))
            .expect("dataset config");
        let model: std::sync::Arc<dyn dbtrain::robot::Robot> =
            dbtrain::robot::robot_by_name(robot).expect("robot").into();
        for index in 0..8 {
            let instance =
                generate_instance(model.clone(), &config.instance, 4242, index).expect("instance");
            runs(robot, &instance.problem, 2, &mut all);
            problems.push(instance.problem);
        }
    }
    let mut weights = fit(&all);
    // The networks' weight: sampling time per multiply-add of the shipped models.
    let mut sampling = Vec::new();
    for robot in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let model: std::sync::Arc<dyn dbtrain::robot::Robot> =
            dbtrain::robot::robot_by_name(robot).expect("robot").into();
        let Ok(models) = ModelSet::load(&common::repo(&format!("runs/{robot}")), model.clone())
        else {
            continue;
        };
        let n0 = default_params(robot)
            .expect("embedded planner config")
            .primitives;
        for problem in problems.iter().filter(|p| p.robot.name() == robot) {
            for seed in 0..2 {
                let source = models.source(problem, n0, seed);
                sampling.push(Run {
                    robot,
                    time_s: source.inference_s,
                    work: Work {
                        network_macs: source.inference_macs,
                        ..Work::default()
                    },
                });
            }
        }
    }
    let per_mac: Vec<f64> = sampling
        .iter()
        .map(|r| r.time_s / r.work.network_macs.max(1) as f64)
        .collect();
    weights[5] = quantile(&per_mac, 0.5).unwrap_or(0.0);
    let listed: Vec<String> = weights.iter().map(|w| format!("{w:.3e}")).collect();
    println!(
        "pub const WORK_WEIGHTS_S: [f64; 6] = [{}];",
        listed.join(", ")
    );
    for (name, w) in [
        ("current", dbtrain::planner::WORK_WEIGHTS_S),
        ("fitted", weights),
    ] {
        println!("{name} weights:");
        for robot in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
            let of: Vec<&Run> = all.iter().filter(|r| r.robot == robot).collect();
            println!("  {robot}: {}", agreement(&of, &w));
        }
        println!("  all: {}", agreement(&all.iter().collect::<Vec<_>>(), &w));
        let sampled: Vec<&Run> = sampling.iter().collect();
        println!("  sampling (shipped models): {}", agreement(&sampled, &w));
    }
}
