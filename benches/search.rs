//! db-A* benchmark on the nine canonical problems: per problem and configuration, over 10 seeds,
//! the success rate and the median [min, max] of the time to the first δ-bounded solution, of the
//! expansions per second and of the cost. A trial that finds nothing within the limit counts as
//! failed (its time is the limit) and stays in the medians.
//!
//! Run with `cargo bench --bench search`. Libraries: rollout primitives, seed 0 (as
//! `dbtrain primitives --count 1000 --seed 0`), used as a prefix of n primitives; δ = 0.5; plain A*
//! (w = 1); 10 s limit; one core. Configurations: DESIGN.md's n₀ per robot (100 / 200 / 400) and
//! 1000 primitives, each with the default cap of 10 primitives tried per expansion; and 1000
//! primitives trying every applicable one.

use dbtrain::primitive::{RolloutConfig, rollout_library};
use dbtrain::problem::Problem;
use dbtrain::search::{RoadmapHeuristic, SearchParams, primitive_index, search};
use dbtrain::seed::rng_for;
use std::time::Instant;

#[path = "../tests/common/mod.rs"]
mod common;

/// DESIGN.md's initial library size n₀ per robot.
fn design_n0(robot: &str) -> usize {
    match robot {
        "unicycle1_v0" => 100,
        "unicycle2_v0" => 200,
        _ => 400,
    }
}

fn main() {
    let (seeds, limit, delta) = (10u64, 10.0, 0.5);
    println!(
        "| problem | primitives | tried per expansion | success | time to first solution (s) | expansions/s | cost (s) |"
    );
    println!("|---|---|---|---|---|---|---|");
    for (robot, instance) in common::CANONICAL {
        let problem = Problem::load(&common::problem_path(robot, instance)).expect("problem");
        let config = RolloutConfig {
            count: 1000,
            seed: 0,
            ..Default::default()
        };
        let full = rollout_library(problem.robot.as_ref(), &config, false);
        for (count, max_candidates) in [(design_n0(robot), 10), (1000, 10), (1000, usize::MAX)] {
            let library = full.prefix(count);
            let index = primitive_index(&problem, &library);
            let params = SearchParams {
                delta,
                max_candidates,
                time_limit_s: limit,
                ..Default::default()
            };
            let (mut times, mut rates, mut costs, mut solved) =
                (Vec::new(), Vec::new(), Vec::new(), 0);
            for seed in 0..seeds {
                // Timed with the heuristic's grid, which the planner builds before its searches.
                let clock = Instant::now();
                let roadmap = RoadmapHeuristic::for_problem(&problem);
                let outcome = search(
                    &problem,
                    &library,
                    &index,
                    &roadmap,
                    &params,
                    &mut rng_for(seed, 0),
                );
                let time_s = clock.elapsed().as_secs_f64();
                rates.push(outcome.stats.expansions_per_s());
                match outcome.solution {
                    Some(s) => {
                        solved += 1;
                        times.push(time_s);
                        costs.push(s.actions.len() as f64 * problem.robot.dt());
                    }
                    None => times.push(limit),
                }
            }
            let (t, t_lo, t_hi) = common::median_min_max(times);
            let (r, r_lo, r_hi) = common::median_min_max(rates);
            let cost = if costs.is_empty() {
                "—".to_string()
            } else {
                let (c, c_lo, c_hi) = common::median_min_max(costs);
                format!("{c:.1} [{c_lo:.1}, {c_hi:.1}]")
            };
            let tried = if max_candidates == usize::MAX {
                "all".to_string()
            } else {
                max_candidates.to_string()
            };
            println!(
                "| {robot}/{instance} | {count} | {tried} | {solved}/{seeds} | {t:.3} [{t_lo:.3}, {t_hi:.3}] | {r:.0} [{r_lo:.0}, {r_hi:.0}] | {cost} |"
            );
        }
    }
}
