//! The kMP-db-A* loop as `dbtrain plan` runs it: feasible solutions on every canonical problem,
//! an honest anytime list, and clear results for degenerate inputs.

mod common;

use common::{CANONICAL, SAFETY_NET_S, dbtrain, dbtrain_ok, library_path, problem_path, scratch};
use dbtrain::check::{CheckOptions, check_trajectory};
use dbtrain::planner::{IterationReport, LibrarySource, PlannerParams, default_params, plan};
use dbtrain::primitive::load_library;
use dbtrain::problem::{Problem, Solution};

fn run(
    problem: &Problem,
    robot: &str,
    params: &PlannerParams,
    seed: u64,
) -> dbtrain::planner::PlanOutcome {
    let library = load_library(&library_path(robot), problem.robot.as_ref()).unwrap();
    plan(problem, &mut LibrarySource::new(library), params, seed)
}

/// The robot's defaults with a budget of `iterations` that does not depend on the machine's speed;
/// the wall-time limit is only a safety net that a correct run never reaches.
fn budgeted(robot: &str, iterations: usize) -> PlannerParams {
    let mut params = PlannerParams {
        time_limit_s: SAFETY_NET_S,
        max_iterations: Some(iterations),
        ..default_params(robot).unwrap()
    };
    params.trajopt.time_limit_s = SAFETY_NET_S;
    params
}

/// `budgeted` without the shortening of repairs, for the tests of the loop's own rules (width,
/// δ, restarts), which run faster so.
fn unshortened(robot: &str, iterations: usize) -> PlannerParams {
    let mut params = budgeted(robot, iterations);
    params.trajopt.shorten = false;
    params
}

/// Iterations the loop may take to its first solution on a canonical problem. With the fixture
/// libraries every problem is solved in the first iteration with seeds 0, 1 and 2, except
/// car1_v0/parallelpark_0 with seed 0, which needs 2; the budget leaves room for small changes.
const FIRST_SOLUTION_ITERATIONS: usize = 5;

/// Iterations of the anytime test: unicycle1_v0/parallelpark_0 (seed 0) finds its first solution
/// (3.1 s) in the first and a cheaper one (3.0 s) by the sixth.
const ANYTIME_ITERATIONS: usize = 6;

#[test]
fn every_canonical_problem_is_solved_with_three_seeds_within_an_iteration_budget() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let params = PlannerParams {
            stop_after_first: true,
            ..budgeted(robot, FIRST_SOLUTION_ITERATIONS)
        };
        for seed in 0..3 {
            let outcome = run(&problem, robot, &params, seed);
            assert!(
                !outcome.hit_time_limit,
                "{robot}/{instance}: safety net hit"
            );
            let first = outcome.solutions.first().unwrap_or_else(|| {
                panic!(
                    "{robot}/{instance} seed {seed}: no solution in {} iterations",
                    outcome.iterations.len()
                )
            });
            let report = check_trajectory(
                &problem,
                &first.states,
                &first.actions,
                &CheckOptions::default(),
            );
            assert!(
                report.feasible,
                "{robot}/{instance} seed {seed}: {}",
                report.summary()
            );
            assert!((report.cost - first.cost).abs() < 1e-9);
            // The iteration that found it records the search's trajectory it started from.
            let found = outcome.iterations.last().unwrap();
            assert_eq!(found.cost, Some(first.cost));
            assert!(found.search_cost.is_some_and(|c| c > 0.0), "{found:?}");
        }
    }
}

#[test]
fn the_anytime_list_improves_and_every_entry_is_feasible() {
    let problem = Problem::load(&problem_path("unicycle1_v0", "parallelpark_0")).unwrap();
    let params = budgeted("unicycle1_v0", ANYTIME_ITERATIONS);
    let outcome = run(&problem, "unicycle1_v0", &params, 0);
    assert!(outcome.solutions.len() >= 2, "an improvement was found");
    for pair in outcome.solutions.windows(2) {
        assert!(pair[1].cost < pair[0].cost && pair[1].time_s >= pair[0].time_s);
    }
    for s in &outcome.solutions {
        assert!(
            check_trajectory(&problem, &s.states, &s.actions, &CheckOptions::default()).feasible
        );
    }
    assert_eq!(
        (outcome.iterations.len(), outcome.hit_time_limit),
        (ANYTIME_ITERATIONS, false),
        "stops at its iteration budget"
    );
}

/// Iterations of the tests below: on car1_v0/bugtrap_0 (seed 0) the first solution comes in the
/// first, and the later ones repair 20–22 s search results after an 18.8–18.9 s solution.
const CAPPED_ITERATIONS: usize = 4;

/// The repairs of a car1_v0/bugtrap_0 run after its first solution, each with the best cost
/// before it, the planner's parameters and dt.
fn repairs_after_the_first(shorten: bool) -> (Vec<(usize, f64, f64)>, PlannerParams, f64) {
    let problem = Problem::load(&problem_path("car1_v0", "bugtrap_0")).unwrap();
    let mut params = budgeted("car1_v0", CAPPED_ITERATIONS);
    params.trajopt.shorten = shorten;
    let outcome = run(&problem, "car1_v0", &params, 0);
    let mut best = f64::INFINITY;
    let mut repairs = Vec::new();
    for it in &outcome.iterations {
        if let Some(cost) = it.repaired_cost {
            if best.is_finite() {
                repairs.push((it.iteration, cost, best));
            }
            best = best.min(it.shortened_cost.unwrap_or(cost));
        }
    }
    (repairs, params, problem.robot.dt())
}

#[test]
fn a_repair_after_the_first_solution_is_no_longer_than_its_room() {
    // Left free, the car's free-time phase turns search results into longer repairs that can
    // never improve on the best solution (3 s parallel-parking searches became 6–14 s repairs
    // after a 5.7 s solution); only a cheaper repair is of use, so none is longer than one step
    // under the best so far, or than the search's bound c_max·(1 + slack) when the shortening
    // follows (to within the one step that resampling to dt may add).
    for shorten in [false, true] {
        let (repairs, params, dt) = repairs_after_the_first(shorten);
        for &(iteration, cost, best) in &repairs {
            assert!(
                cost <= params.longest_useful_repair(best, dt) + dt + 1e-9,
                "shorten {shorten}, iteration {iteration}: a {cost:.1} s repair after a \
                 {best:.1} s solution"
            );
        }
        assert!(
            repairs.len() >= 2,
            "repairs after the first solution: {repairs:?}"
        );
    }
}

/// Iterations of the test below: on unicycle1_v0/kink_0 (seed 0, no shortening) the searches of
/// iterations 1 and 3 find no path within the cost bound.
const WIDENING_ITERATIONS: usize = 6;

#[test]
fn a_search_that_finds_no_path_makes_the_next_one_wider() {
    // Once the library has stopped growing and δ has settled, a narrow search that found
    // nothing would only be repeated; the next one tries more primitives per expansion, and one
    // that found a path keeps its width.
    let problem = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let params = unshortened("unicycle1_v0", WIDENING_ITERATIONS);
    let outcome = run(&problem, "unicycle1_v0", &params, 0);
    let its = &outcome.iterations;
    assert_eq!(its.len(), WIDENING_ITERATIONS);
    assert_eq!(its[0].candidates, params.max_candidates);
    let mut failed = 0;
    for pair in its.windows(2) {
        let grown = if pair[0].search_cost.is_none() {
            failed += 1;
            let wider = (pair[0].candidates as f64 * params.candidates_growth).round() as usize;
            wider.min(pair[0].primitives)
        } else {
            pair[0].candidates
        };
        assert_eq!(pair[1].candidates, grown, "iteration {}", pair[1].iteration);
    }
    assert!(failed >= 1, "no search failed, so nothing was widened");
    let before = PlannerParams {
        candidates_growth: 1.0,
        ..params
    };
    let unwidened = run(&problem, "unicycle1_v0", &before, 0);
    assert!(
        unwidened
            .iterations
            .iter()
            .all(|it| it.candidates == params.max_candidates),
        "candidates_growth = 1 keeps the width"
    );
}

/// Iterations of the test below: unicycle1_v0/parallelpark_0 (seed 0) stops improving within
/// its first few, so several restarts fall in them.
const RESTART_ITERATIONS: usize = 10;

#[test]
fn a_loop_that_stalls_once_its_primitives_stop_growing_starts_over() {
    // Every iteration after the first asks for more primitives than the library has; one of
    // those that brings no improvement ends the cycle (restart_after = 1): the next searches
    // the whole library without the extracted pieces, at δ₀ and the first search's width.
    // Without restarts the extracted pieces stay and δ₀ does not come back.
    let problem = Problem::load(&problem_path("unicycle1_v0", "parallelpark_0")).unwrap();
    let library_len = load_library(&library_path("unicycle1_v0"), problem.robot.as_ref())
        .unwrap()
        .len();
    let mut params = unshortened("unicycle1_v0", RESTART_ITERATIONS);
    (params.primitives, params.primitives_rate) = (100, 100.0);
    params.restart_after = 1;
    let outcome = run(&problem, "unicycle1_v0", &params, 0);
    let its = &outcome.iterations;
    assert_eq!(its.len(), RESTART_ITERATIONS);
    let restarted = |it: &IterationReport| {
        let fresh = it.primitives == library_len
            && it.delta == params.delta
            && it.candidates == params.max_candidates;
        assert_eq!(it.restarted, fresh, "iteration {}: {it:?}", it.iteration);
        fresh
    };
    let mut restarts = 0;
    for pair in its.windows(2) {
        // The first iteration's n₀ primitives are not yet the whole library.
        if pair[0].iteration >= 1 && pair[0].cost.is_none() {
            assert!(
                restarted(&pair[1]),
                "iteration {}: {:?}",
                pair[1].iteration,
                pair[1]
            );
            restarts += 1;
        } else {
            assert!(!restarted(&pair[1]), "iteration {}", pair[1].iteration);
        }
    }
    assert!(restarts >= 2, "too few restarts to test: {its:?}");
    // Later searches are pruned at the best cost × (1 + slack); a restart's is not, and here
    // one finds a path above that bound (the others stay within it).
    let mut best = f64::INFINITY;
    let mut above_bound = false;
    for it in its {
        let bound = best * (1.0 + params.c_max_slack);
        if let Some(found) = it.search_cost {
            assert!(it.restarted || found <= bound + 1e-9, "{it:?}");
            above_bound |= found > bound;
        }
        best = it.cost.unwrap_or(best);
    }
    assert!(
        above_bound,
        "no restart's search went above the bound: {its:?}"
    );
    let never = PlannerParams {
        restart_after: 0,
        ..params
    };
    let unrestarted = run(&problem, "unicycle1_v0", &never, 0);
    assert!(
        unrestarted.iterations[1..].iter().all(|it| !restarted(it)),
        "restart_after = 0 never starts over"
    );
}

/// A budget of expansions for the searches after the first solution far below what
/// unicycle1_v0's bugtrap searches expand: the first search is never cut short, every later
/// one stops at the budget (and says so), and without it the same searches expand more.
const IMPROVEMENT_BUDGET: usize = 200;

#[test]
fn searches_after_the_first_solution_stop_at_their_expansion_budget() {
    let problem = Problem::load(&problem_path("unicycle1_v0", "bugtrap_0")).unwrap();
    let free = unshortened("unicycle1_v0", 4);
    let budgeted = PlannerParams {
        improvement_expansions: Some(IMPROVEMENT_BUDGET),
        ..free
    };
    let (with, without) = (
        run(&problem, "unicycle1_v0", &budgeted, 0),
        run(&problem, "unicycle1_v0", &free, 0),
    );
    let first = with.iterations.iter().position(|it| it.cost.is_some());
    assert_eq!(
        first,
        Some(0),
        "bugtrap is solved in its first iteration: {:?}",
        with.iterations
    );
    assert!(with.iterations[0].search.expansions > IMPROVEMENT_BUDGET);
    assert!(!with.iterations[0].search.out_of_expansions);
    assert_eq!(with.iterations.len(), 4);
    for it in &with.iterations[1..] {
        assert!(it.search.expansions <= IMPROVEMENT_BUDGET, "{it:?}");
        if it.search.out_of_expansions {
            assert!(
                it.search_cost.is_none(),
                "a search cut short has no path: {it:?}"
            );
        }
    }
    assert!(with.iterations[1].search.out_of_expansions);
    assert!(
        without.iterations[1..]
            .iter()
            .any(|it| it.search.expansions > IMPROVEMENT_BUDGET && !it.search.out_of_expansions),
        "without the budget the later searches expand more: {:?}",
        without.iterations
    );
    assert_eq!(with.solutions[0].cost, without.solutions[0].cost);
}

#[test]
fn searches_after_the_first_solution_are_weighted_by_the_improvement_weight() {
    // The first search is A* either way, so the first solution and what the second search is
    // given (library, δ, the pieces cut from the solution, the seeded draws) are the same; the
    // weighted second search finds a path with fewer expansions.
    let problem = Problem::load(&problem_path("unicycle1_v0", "bugtrap_0")).unwrap();
    let plain = budgeted("unicycle1_v0", 2);
    let weighted = PlannerParams {
        improvement_weight: 3.0,
        ..plain
    };
    let (a, b) = (
        run(&problem, "unicycle1_v0", &plain, 0),
        run(&problem, "unicycle1_v0", &weighted, 0),
    );
    assert!(a.iterations[0].cost.is_some(), "{:?}", a.iterations);
    let (x, y) = (&a.iterations[0], &b.iterations[0]);
    assert_eq!(
        (x.search.expansions, x.search_cost, x.cost),
        (y.search.expansions, y.search_cost, y.cost)
    );
    let (first, second) = (&a.iterations[1], &b.iterations[1]);
    assert!(first.search_cost.is_some() && second.search_cost.is_some());
    assert!(
        second.search.expansions < first.search.expansions,
        "weighted {second:?}, A* {first:?}"
    );
}

/// Iterations of the test below: on car1_v0/parallelpark_0 (seed 0, searches pruned at the best
/// cost itself) the searches after the first solution find no path now and then.
const REDRAWN_DELTA_ITERATIONS: usize = 8;

#[test]
fn a_search_over_every_primitive_that_finds_no_path_draws_delta_anew() {
    // With every applicable primitive tried and δ kept, the next search would fail the same
    // way; it gets a δ drawn from [δ_min, δ₀] instead (every search here is as wide as the
    // library; a narrower one that fails is widened, see the test above).
    let problem = Problem::load(&problem_path("car1_v0", "parallelpark_0")).unwrap();
    let mut params = unshortened("car1_v0", REDRAWN_DELTA_ITERATIONS);
    params.max_candidates = usize::MAX / 4;
    (params.delta, params.delta_factor, params.delta_min) = (0.5, 0.5, 0.05);
    params.c_max_slack = 0.0;
    params.restart_after = 0; // a restart sets δ₀ (tested above)
    let outcome = run(&problem, "car1_v0", &params, 0);
    let its = &outcome.iterations;
    let mut redrawn = 0;
    for pair in its.windows(2) {
        let (before, after) = (&pair[0], &pair[1]);
        if before.search_cost.is_some() {
            let shrunk = (before.delta * params.delta_factor).max(params.delta_min);
            assert_eq!(after.delta, shrunk, "iteration {}", after.iteration);
        } else {
            assert!(
                before.candidates >= before.primitives,
                "every primitive was tried"
            );
            assert!(
                (params.delta_min..=params.delta).contains(&after.delta),
                "iteration {}: δ = {}",
                after.iteration,
                after.delta
            );
            redrawn += 1;
        }
    }
    assert!(redrawn >= 1, "no search failed: {its:?}");
    let again = run(&problem, "car1_v0", &params, 0);
    let deltas = |its: &[IterationReport]| its.iter().map(|it| it.delta).collect::<Vec<_>>();
    assert_eq!(
        deltas(its),
        deltas(&again.iterations),
        "the seed fixes the draws"
    );
}

#[test]
fn no_solution_is_reported_after_the_time_limit() {
    // Limits around the time the first optimization ends: the optimizer checks its deadline only
    // between SQP iterations, so runs that end just past the limit are the case that matters.
    for (robot, instance, limits) in [
        ("unicycle1_v0", "kink_0", [0.05, 0.2, 0.4]),
        ("car1_v0", "bugtrap_0", [0.5, 0.8, 1.0]),
    ] {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        for limit in limits {
            for seed in 0..2 {
                let params = PlannerParams {
                    time_limit_s: limit,
                    ..default_params(robot).unwrap()
                };
                let outcome = run(&problem, robot, &params, seed);
                for s in &outcome.solutions {
                    assert!(
                        s.time_s <= limit,
                        "{robot}/{instance}, limit {limit} s, seed {seed}: a solution at {} s",
                        s.time_s
                    );
                }
            }
        }
    }
}

#[test]
fn start_equal_to_goal_is_solved_at_once() {
    let text = "environment: {min: [0, 0], max: [3, 3], obstacles: []}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [1, 1, 0]}\n";
    let problem = Problem::from_yaml(text, "same.yaml").unwrap();
    let params = PlannerParams {
        stop_after_first: true,
        ..budgeted("unicycle1_v0", 1)
    };
    let outcome = run(&problem, "unicycle1_v0", &params, 0);
    let first = &outcome.solutions[0];
    assert_eq!(first.cost, 0.0);
    assert_eq!(first.states.len(), 1);
}

#[test]
fn an_unreachable_goal_and_a_zero_time_limit_give_no_solution() {
    let text = "environment:\n  min: [0, 0]\n  max: [6, 6]\n  obstacles:\n    - {type: box, center: [4, 2.8], size: [2, 0.2]}\n    - {type: box, center: [4, 5.2], size: [2, 0.2]}\n    - {type: box, center: [2.9, 4], size: [0.2, 2.6]}\n    - {type: box, center: [5.1, 4], size: [0.2, 2.6]}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [4, 4, 0]}\n";
    let problem = Problem::from_yaml(text, "enclosed.yaml").unwrap();
    let outcome = run(&problem, "unicycle1_v0", &budgeted("unicycle1_v0", 2), 0);
    assert!(outcome.solutions.is_empty() && !outcome.hit_time_limit);
    assert_eq!(outcome.iterations.len(), 2);
    assert!(outcome.iterations.iter().all(|it| it.search_cost.is_none()));
    let kink = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let zero = PlannerParams {
        time_limit_s: 0.0,
        ..default_params("unicycle1_v0").unwrap()
    };
    let outcome = run(&kink, "unicycle1_v0", &zero, 0);
    assert!(outcome.solutions.is_empty() && outcome.iterations.is_empty());
}

#[test]
fn plan_command_writes_the_anytime_list_and_refuses_bad_configs() {
    let dir = scratch("plan-loop");
    let p = problem_path("unicycle1_v0", "parallelpark_0");
    let lib = library_path("unicycle1_v0");
    let out = dir.join("sol.yaml");
    let (p, lib, out_s) = (
        p.to_str().unwrap(),
        lib.to_str().unwrap(),
        out.to_str().unwrap(),
    );
    dbtrain_ok(&[
        "plan",
        "--problem",
        p,
        "--primitives",
        lib,
        "--max-iterations",
        "3",
        "--time-limit",
        "600",
        "--out",
        out_s,
    ]);
    let problem = Problem::load(std::path::Path::new(p)).unwrap();
    let solution = Solution::load(&out, problem.robot.as_ref()).unwrap();
    assert!(!solution.solutions.is_empty());
    assert_eq!(solution.cost, solution.solutions.last().map(|s| s.cost));
    assert_eq!(
        dbtrain(&["check", "--problem", p, "--solution", out_s])
            .status
            .code(),
        Some(0)
    );
    // A config with a bad field is refused with its name; so is a negative time limit.
    let config = dir.join("bad.toml");
    std::fs::write(&config, "delta = -1.0\n").unwrap();
    let output = dbtrain(&[
        "plan",
        "--problem",
        p,
        "--primitives",
        lib,
        "--config",
        config.to_str().unwrap(),
        "--out",
        out_s,
    ]);
    let text = String::from_utf8_lossy(&output.stderr);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        text.contains("bad.toml") && text.contains("delta") && !text.contains("panicked"),
        "{text}"
    );
    let output = dbtrain(&[
        "plan",
        "--problem",
        p,
        "--primitives",
        lib,
        "--time-limit=-1",
        "--out",
        out_s,
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("time_limit_s"));
}

#[test]
fn the_embedded_per_robot_configs_parse_and_differ_by_robot() {
    assert_eq!(default_params("unicycle1_v0").unwrap().primitives, 100);
    assert_eq!(default_params("unicycle2_v0").unwrap().primitives, 200);
    assert_eq!(default_params("car1_v0").unwrap().primitives, 400);
    for robot in dbtrain::robot::robot_names() {
        let file = common::repo(&format!("configs/planner/{robot}.toml"));
        assert_eq!(
            PlannerParams::load(&file).unwrap(),
            default_params(robot).unwrap(),
            "{robot}"
        );
    }
}

#[test]
fn the_work_to_a_solution_is_counted_and_the_same_on_every_run() {
    // The work-unit duration exists to rank runs without wall-time noise: the same run must
    // give the same counts, and they must hold the search's and the optimizer's work.
    let (robot, instance) = ("unicycle1_v0", "kink_0");
    let problem = Problem::load(&problem_path(robot, instance)).unwrap();
    let params = budgeted(robot, 2);
    let works: Vec<_> = (0..2)
        .map(|_| {
            let outcome = run(&problem, robot, &params, 1);
            let first = outcome.solutions.first().expect("a solution").cost;
            let work = outcome.work_until(first).expect("the work to it");
            let searched: usize = outcome
                .iterations
                .iter()
                .map(|it| it.search.expansions)
                .sum();
            assert!(work.expansions > 0 && work.expansions as usize <= searched);
            assert!(
                work.collision_checks > 0 && work.factored_steps > 0 && work.evaluated_steps > 0
            );
            assert!(work.units_s() > 0.0);
            work
        })
        .collect();
    assert_eq!(works[0], works[1]);
    assert!(run(&problem, robot, &params, 1).work_until(-1.0).is_none());
}
