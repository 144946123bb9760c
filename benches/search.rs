//! db-A* benchmark on the nine canonical problems: per problem, the median over 10 seeds of the
//! time to the first δ-bounded solution, expansions per second and cost, with the success rate.
//! A trial that finds nothing within the limit counts as failed (its time is the limit).
//!
//! Run with `cargo bench --bench search`. Libraries: 1000 rollout primitives per robot, seed 0
//! (`dbtrain primitives --count 1000 --seed 0`); δ = 0.5; limit 10 s; one core; plain A* (w = 1)
//! with at most 10 applicable primitives tried per expansion (the default), A* trying all of them,
//! and weighted A* (w = 2) trying all of them.

use dbtrain::primitive::{RolloutConfig, rollout_library};
use dbtrain::problem::Problem;
use dbtrain::search::{SearchParams, primitive_index, search};
use dbtrain::seed::rng_for;

#[path = "../tests/common/mod.rs"]
mod common;

/// Median and (min, max) of a non-empty sample.
fn median_spread(mut v: Vec<f64>) -> (f64, f64, f64) {
    v.sort_by(f64::total_cmp);
    let n = v.len();
    let median = if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    };
    (median, v[0], v[n - 1])
}

fn main() {
    let seeds = 10;
    let limit = 10.0;
    println!(
        "| problem | δ | w | candidates | success | time to first solution (s), median [min, max] | expansions/s, median | cost (s), median [min, max] |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    for (robot, instance) in common::CANONICAL {
        let problem = Problem::load(&common::problem_path(robot, instance)).expect("problem");
        let config = RolloutConfig {
            count: 1000,
            seed: 0,
            ..Default::default()
        };
        let library = rollout_library(problem.robot.as_ref(), &config, false);
        let index = primitive_index(&problem, &library);
        let world = problem.world();
        let delta = 0.5;
        for (weight, max_candidates) in [(1.0, 10), (1.0, usize::MAX), (2.0, usize::MAX)] {
            let params = SearchParams {
                delta,
                heuristic_weight: weight,
                max_candidates,
                time_limit_s: limit,
                ..Default::default()
            };
            let (mut times, mut rates, mut costs, mut solved) =
                (Vec::new(), Vec::new(), Vec::new(), 0);
            for seed in 0..seeds {
                let outcome = search(
                    &problem,
                    &world,
                    &library,
                    &index,
                    &params,
                    &mut rng_for(seed, 0),
                );
                rates.push(outcome.stats.expansions_per_s());
                match outcome.solution {
                    Some(s) => {
                        solved += 1;
                        times.push(outcome.stats.time_s);
                        costs.push(s.actions.len() as f64 * problem.robot.dt());
                    }
                    None => times.push(limit),
                }
            }
            let (t, t_lo, t_hi) = median_spread(times);
            let (r, _, _) = median_spread(rates);
            let cost = if costs.is_empty() {
                "—".to_string()
            } else {
                let (c, c_lo, c_hi) = median_spread(costs);
                format!("{c:.1} [{c_lo:.1}, {c_hi:.1}]")
            };
            let tried = if max_candidates == usize::MAX {
                "all".to_string()
            } else {
                max_candidates.to_string()
            };
            println!(
                "| {robot}/{instance} | {delta} | {weight} | {tried} | {solved}/{seeds} | {t:.3} [{t_lo:.3}, {t_hi:.3}] | {r:.0} | {cost} |"
            );
        }
    }
}
