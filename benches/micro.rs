//! Micro-benchmarks of the hot primitives of search and optimization: one Euler `step`, one
//! boolean collision check, one signed distance, per robot on its bugtrap instance; and the
//! search's roadmap heuristic, which a plan builds once before its first search.
//!
//! Run with `cargo bench --bench micro`. States are those of the reference solution (realistic
//! positions near walls) cycled; each figure is the median of 15 batches.

use std::hint::black_box;
use std::path::Path;
use std::time::Instant;

use dbtrain::problem::{Problem, Solution};
use dbtrain::robot::MAX_NX;
use dbtrain::search::RoadmapHeuristic;

/// Median nanoseconds per call of `f` over 15 batches of `calls` calls.
fn ns_per_call(calls: usize, mut f: impl FnMut(usize)) -> f64 {
    let mut batches: Vec<f64> = (0..15)
        .map(|_| {
            let start = Instant::now();
            for i in 0..calls {
                f(i);
            }
            start.elapsed().as_nanos() as f64 / calls as f64
        })
        .collect();
    batches.sort_by(f64::total_cmp);
    batches[batches.len() / 2]
}

fn main() {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    println!(
        "| robot | instance | step (ns) | is_free (ns) | signed_distance (ns) | roadmap heuristic (µs) |"
    );
    println!("|---|---|---|---|---|---|");
    for robot in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let instance = "bugtrap_0";
        let problem = Problem::load(&root.join(format!("instances/{robot}/{instance}.yaml")))
            .expect("problem");
        let model = problem.robot.as_ref();
        let solution = Solution::load(
            &root.join(format!("instances/{robot}/{instance}.solution.yaml")),
            model,
        )
        .expect("solution");
        let world = problem.world();
        let (states, actions) = (&solution.states, &solution.actions);
        let nx = model.nx();
        let mut next = [0.0; MAX_NX];
        let step = ns_per_call(200_000, |i| {
            let k = i % actions.len();
            model.step(
                black_box(&states[k]),
                black_box(&actions[k]),
                &mut next[..nx],
            );
            black_box(&next);
        });
        let free = ns_per_call(100_000, |i| {
            black_box(world.is_free(model, black_box(&states[i % states.len()])));
        });
        let sd = ns_per_call(50_000, |i| {
            black_box(world.signed_distance(model, black_box(&states[i % states.len()])));
        });
        let roadmap = ns_per_call(20, |_| {
            black_box(RoadmapHeuristic::for_problem(black_box(&problem)));
        }) / 1e3;
        println!("| {robot} | {instance} | {step:.1} | {free:.1} | {sd:.1} | {roadmap:.0} |");
    }
}
