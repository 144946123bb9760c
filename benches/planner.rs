//! kMP-db-A* benchmark on the nine canonical problems (issue 4's table): per problem, 10 seeds with
//! a 10 s limit each; success rate, and medians [min, max] of the time to the first solution, the
//! first cost, the best cost at the limit, and the optimizer time. A trial without a solution
//! counts as failed (time = limit) and is never dropped.
//!
//! Run with `cargo bench --bench planner [-- NAME...]` (≈ 15 min for all nine; a name such as
//! `car1_v0` or `car1_v0/parallelpark_0` keeps the problems whose `robot/instance` contains it). Library: 2000 rollout primitives, seed 0
//! (what `dbtrain plan` generates by default); planner settings: `configs/planner/<robot>.toml`.

use dbtrain::planner::{LibrarySource, default_params, plan};
use dbtrain::primitive::baseline_library;
use dbtrain::problem::Problem;

#[path = "../tests/common/mod.rs"]
mod common;

/// "median [min, max]" of a sample, or "—" when it is empty.
fn summary(v: Vec<f64>, digits: usize) -> String {
    if v.is_empty() {
        return "—".to_string();
    }
    let (median, lo, hi) = common::median_min_max(v);
    format!("{median:.digits$} [{lo:.digits$}, {hi:.digits$}]")
}

fn main() {
    let filter: Vec<String> = std::env::args()
        .skip(1)
        .filter(|a| !a.starts_with('-'))
        .collect();
    let seeds = 10u64;
    println!(
        "| problem | success | time to first solution (s) | first cost (s) | best cost at limit (s) | optimizer time (s) |"
    );
    println!("|---|---|---|---|---|---|");
    for (robot, instance) in common::CANONICAL {
        let name = format!("{robot}/{instance}");
        if !(filter.is_empty() || filter.iter().any(|f| name.contains(f.as_str()))) {
            continue;
        }
        let problem = Problem::load(&common::problem_path(robot, instance)).expect("problem");
        let library = baseline_library(problem.robot.as_ref(), 2000, 0, false);
        let params = default_params(robot).expect("embedded planner config");
        let (mut first_t, mut first_c, mut best_c, mut opt_t, mut solved) =
            (vec![], vec![], vec![], vec![], 0);
        for seed in 0..seeds {
            let outcome = plan(
                &problem,
                &mut LibrarySource::new(library.clone()),
                &params,
                seed,
            );
            opt_t.push(
                outcome
                    .iterations
                    .iter()
                    .map(|it| it.optimizer_s)
                    .sum::<f64>(),
            );
            match (outcome.solutions.first(), outcome.solutions.last()) {
                (Some(first), Some(best)) => {
                    solved += 1;
                    first_t.push(first.time_s);
                    first_c.push(first.cost);
                    best_c.push(best.cost);
                }
                _ => first_t.push(params.time_limit_s),
            }
        }
        println!(
            "| {name} | {solved}/{seeds} | {} | {} | {} | {} |",
            summary(first_t, 2),
            summary(first_c, 1),
            summary(best_c, 1),
            summary(opt_t, 2)
        );
    }
}
