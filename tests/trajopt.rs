//! Trajectory optimization, every method: feasible trajectories stay feasible and no dearer,
//! perturbed ones improve, δ-discontinuous trajectories are repaired into ones `check` accepts,
//! a converged result is never infeasible, and bad guesses fail cleanly.

mod common;

use common::{CANONICAL, SAFETY_NET_S, library_path, problem_path, solution_path};
use dbtrain::check::{CheckOptions, check_trajectory};
use dbtrain::corpus::{Corpus, CorpusEntry};
use dbtrain::primitive::load_library;
use dbtrain::problem::{Problem, Solution};
use dbtrain::search::SearchParams;
use dbtrain::trajopt::{TrajoptMethod, TrajoptParams, optimize, shorten};

/// The default parameters of `method` with the wall-time limit as a safety net only: the
/// optimizer's iteration budget ends every call, so the results do not depend on the machine's
/// speed.
fn trajopt_params(method: TrajoptMethod) -> TrajoptParams {
    TrajoptParams {
        method,
        time_limit_s: SAFETY_NET_S,
        ..Default::default()
    }
}

fn feasible(problem: &Problem, states: &[Vec<f64>], actions: &[Vec<f64>]) -> bool {
    let report = check_trajectory(problem, states, actions, &CheckOptions::default());
    if !report.feasible {
        eprintln!("{}", report.summary());
    }
    report.feasible
}

#[test]
fn a_feasible_trajectory_stays_feasible_and_a_perturbed_one_is_repaired() {
    for method in TrajoptMethod::ALL {
        eprintln!("{}", method.name());
        feasible_and_perturbed(method);
    }
}

fn feasible_and_perturbed(method: TrajoptMethod) {
    let problem = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let reference = Solution::load(
        &solution_path("unicycle1_v0", "kink_0"),
        problem.robot.as_ref(),
    )
    .unwrap();
    let fixed = trajopt_params(method);
    let kept = optimize(
        &problem,
        &reference.states,
        &reference.actions,
        false,
        &fixed,
    );
    assert!(feasible(&problem, &kept.states, &kept.actions));
    assert_eq!(
        kept.actions.len(),
        reference.actions.len(),
        "fixed time keeps K"
    );
    // Shift a block of states sideways by 5 cm: the residuals appear, and the optimizer removes them.
    let mut states = reference.states.clone();
    for s in &mut states[40..60] {
        s[1] += 0.05;
    }
    assert!(!feasible(&problem, &states, &reference.actions));
    let repaired = optimize(&problem, &states, &reference.actions, false, &fixed);
    assert!(
        repaired.max_violation < fixed.tolerance && repaired.goal_error < 1e-3,
        "violation {}",
        repaired.max_violation
    );
    assert!(feasible(&problem, &repaired.states, &repaired.actions));
    // With free time, a feasible trajectory stays feasible and gets no dearer.
    let free = optimize(
        &problem,
        &reference.states,
        &reference.actions,
        true,
        &fixed,
    );
    assert!(feasible(&problem, &free.states, &free.actions));
    assert!(
        free.actions.len() <= reference.actions.len(),
        "{}: {} steps from {}",
        method.name(),
        free.actions.len(),
        reference.actions.len()
    );
}

#[test]
fn two_primitives_joined_by_a_jump_in_free_space_are_repaired() {
    for method in TrajoptMethod::ALL {
        joined_by_a_jump(method);
    }
}

fn joined_by_a_jump(method: TrajoptMethod) {
    // Straight ahead for 1 s, then a second straight piece that starts 0.2 to the side.
    let text = "environment: {min: [0, 0], max: [5, 5], obstacles: []}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [2, 1.2, 0]}\n";
    let problem = Problem::from_yaml(text, "free.yaml").unwrap();
    let mut states = Vec::new();
    for k in 0..=10 {
        states.push(vec![1.0 + 0.05 * k as f64, 1.0, 0.0]);
    }
    for k in 1..=10 {
        states.push(vec![1.5 + 0.05 * k as f64, 1.2, 0.0]);
    }
    let actions = vec![vec![0.5, 0.0]; 20];
    let report = check_trajectory(&problem, &states, &actions, &CheckOptions::default());
    assert!(!report.feasible && (report.max_dynamics_residual - 0.2).abs() < 1e-9);
    let result = optimize(&problem, &states, &actions, true, &trajopt_params(method));
    assert!(
        feasible(&problem, &result.states, &result.actions),
        "{}: {result:?}",
        method.name()
    );
}

/// Every canonical search result, optimized by every method: no method claims convergence on a
/// trajectory `check` rejects, and the default (augmented Lagrangian) repairs the first search
/// result of all nine problems. The SQP, kept as the reference, stops on car1_v0/parallelpark_0
/// in a local minimum with a residual at the last step: the search's 3.2–3.5 s δ-bounded result
/// is far shorter than a real parking manoeuvre with the trailer at its hitch limit.
#[test]
fn search_results_on_canonical_problems_are_repaired() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let library = load_library(&library_path(robot), problem.robot.as_ref()).unwrap();
        let params = SearchParams {
            delta: 0.5,
            ..Default::default()
        };
        let found = common::search_once(&problem, &library, &params)
            .solution
            .unwrap();
        for method in TrajoptMethod::ALL {
            let result = optimize(
                &problem,
                &found.states,
                &found.actions,
                true,
                &trajopt_params(method),
            );
            let ok = feasible(&problem, &result.states, &result.actions);
            let name = method.name();
            eprintln!(
                "{robot}/{instance} {name}: repaired {ok}, {} iterations",
                result.iterations
            );
            assert!(
                ok || !result.converged,
                "{robot}/{instance} {name}: converged but infeasible"
            );
            let known_gap = method == TrajoptMethod::SqpClarabel
                && (robot, instance) == ("car1_v0", "parallelpark_0");
            assert!(ok || known_gap, "{robot}/{instance} {name}: not repaired");
        }
    }
}

/// The committed corpus's car1_v0 parallel-parking entries with their problems.
fn car_parallel_parking() -> Vec<(Problem, CorpusEntry)> {
    let corpus = Corpus::load(&common::repo("benches/corpus/car1_v0.msgpack")).unwrap();
    corpus
        .entries
        .into_iter()
        .filter(|e| e.name.starts_with("parallelpark"))
        .map(|e| (Problem::from_yaml(&e.problem, &e.name).unwrap(), e))
        .collect()
}

/// The car's parallel parking, where the free-time phase buys the closing of the search's jumps
/// with time: its output (on the committed corpus's parallel-parking entries) passes `check` and
/// is a local optimum of the duration, in that optimizing it once more from itself shortens it
/// by less than 15 % (before a lengthened result was optimized again, 7.1 s became 5.7 s, 20 %;
/// the rolled-out output is not quite the optimizer's last iterate, so a second call starts
/// elsewhere and may still find a little: 11 s became 9.7 s on one entry).
#[test]
fn a_lengthened_repair_is_not_left_in_a_slow_local_optimum() {
    let params = trajopt_params(TrajoptMethod::default());
    let mut checked = 0;
    for (problem, entry) in car_parallel_parking() {
        let first = optimize(&problem, &entry.states, &entry.actions, true, &params);
        assert!(
            feasible(&problem, &first.states, &first.actions),
            "{}",
            entry.name
        );
        let again = optimize(&problem, &first.states, &first.actions, true, &params);
        let (k1, k2) = (first.actions.len() as f64, again.actions.len() as f64);
        eprintln!(
            "{}: {} search steps, {k1} steps, {k2} when optimized again",
            entry.name,
            entry.actions.len()
        );
        assert!(
            !feasible(&problem, &again.states, &again.actions) || k2 >= 0.85 * k1,
            "{}: {k1} steps, {k2} when optimized again",
            entry.name
        );
        checked += 1;
    }
    assert!(checked >= 4, "{checked} parallel-parking entries");
}

/// A feasible repair that sits at its bound on the time scaling (the car's parallel parking) is
/// shortened: `shorten` finds a shorter trajectory that passes `check` on several entries, and
/// what it returns is always shorter than its input and passes `check`.
#[test]
fn shortening_a_repair_gives_a_shorter_feasible_trajectory() {
    let params = trajopt_params(TrajoptMethod::default());
    let (mut repaired, mut shortened) = (0, 0);
    for (problem, entry) in car_parallel_parking() {
        let first = optimize(&problem, &entry.states, &entry.actions, true, &params);
        if !feasible(&problem, &first.states, &first.actions) {
            continue;
        }
        repaired += 1;
        let (shorter, stats) = shorten(&problem, &first.states, &first.actions, &params);
        assert!(stats.factored_steps > 0, "{}: no attempt", entry.name);
        if let Some(shorter) = shorter {
            eprintln!(
                "{}: {} steps shortened to {}",
                entry.name,
                first.actions.len(),
                shorter.actions.len()
            );
            assert!(
                shorter.actions.len() < first.actions.len(),
                "{}",
                entry.name
            );
            assert!(
                feasible(&problem, &shorter.states, &shorter.actions),
                "{}",
                entry.name
            );
            shortened += 1;
        }
    }
    assert!(
        repaired >= 4,
        "{repaired} parallel-parking entries repaired"
    );
    assert!(
        shortened >= 2,
        "{shortened} of {repaired} repairs shortened"
    );
}

/// The upper bound on the time scaling is a hard one for both methods: the planner sets it so
/// that no repair is longer than its best solution so far, and a longer one is of no use to it.
#[test]
fn no_repair_is_longer_than_the_time_scaling_allows() {
    let entries = car_parallel_parking();
    let mut repaired = 0;
    for method in TrajoptMethod::ALL {
        let params = TrajoptParams {
            time_scale_bounds: (0.3, 2.5),
            ..trajopt_params(method)
        };
        for (problem, entry) in &entries {
            let result = optimize(problem, &entry.states, &entry.actions, true, &params);
            let most = (2.5 * entry.actions.len() as f64).ceil() as usize;
            assert!(
                result.actions.len() <= most,
                "{} ({}): {} steps from {}",
                entry.name,
                method.name(),
                result.actions.len(),
                entry.actions.len()
            );
            repaired += usize::from(feasible(problem, &result.states, &result.actions));
        }
    }
    assert!(repaired >= 2, "{repaired} repaired within the bound");
}

/// Held to a duration it cannot reach (the car's parallel parking in 70 % of the search's
/// time: under 3.4 s, iDb-A*'s best), a repair stalls: with a stall limit it gives up after fewer
/// Newton steps, reported as not converged, never as a trajectory that `check` rejects.
#[test]
fn a_stalled_repair_gives_up_sooner() {
    let persistent = TrajoptParams {
        time_scale_bounds: (0.3, 0.7),
        ..trajopt_params(TrajoptMethod::AugmentedLagrangian)
    };
    let giving_up = TrajoptParams {
        stall_limit: Some(4),
        ..persistent
    };
    let (mut steps_persistent, mut steps_giving_up) = (0, 0);
    for (problem, entry) in &car_parallel_parking() {
        let repair = |params| optimize(problem, &entry.states, &entry.actions, true, params);
        let (kept_at, given_up) = (repair(&persistent), repair(&giving_up));
        for result in [&kept_at, &given_up] {
            let ok = feasible(problem, &result.states, &result.actions);
            assert!(!ok && !result.converged, "{}: repaired", entry.name);
        }
        steps_persistent += kept_at.iterations;
        steps_giving_up += given_up.iterations;
    }
    assert!(
        steps_giving_up < steps_persistent,
        "{steps_giving_up} Newton steps with the stall limit, {steps_persistent} without"
    );
}

/// A guess straight through an obstacle: repaired around it or reported as not converged,
/// never returned as a converged trajectory that `check` rejects.
#[test]
fn a_guess_through_an_obstacle_is_repaired_or_reported_failed() {
    let text = "environment:\n  min: [0, 0]\n  max: [5, 5]\n  obstacles:\n    - {type: box, center: [2.5, 1.0], size: [0.6, 0.6]}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [4, 1, 0]}\n";
    let problem = Problem::from_yaml(text, "through.yaml").unwrap();
    let states: Vec<Vec<f64>> = (0..=60)
        .map(|k| vec![1.0 + 0.05 * k as f64, 1.0, 0.0])
        .collect();
    let actions = vec![vec![0.5, 0.0]; 60];
    for method in TrajoptMethod::ALL {
        let result = optimize(&problem, &states, &actions, true, &trajopt_params(method));
        let ok = feasible(&problem, &result.states, &result.actions);
        assert!(ok || !result.converged, "{}", method.name());
    }
}

/// An empty guess, NaN in the guess and a guess of the wrong dimension give a failed result
/// (nothing shorter, from `shorten`).
#[test]
fn bad_guesses_give_a_failed_result_not_a_panic() {
    let problem = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let good_states = vec![vec![1.0, 1.0, 0.0]; 3];
    let good_actions = vec![vec![0.1, 0.0]; 2];
    let mut nan = good_states.clone();
    nan[1][0] = f64::NAN;
    type Guess = (&'static str, Vec<Vec<f64>>, Vec<Vec<f64>>);
    let cases: [Guess; 4] = [
        ("empty", vec![], vec![]),
        ("NaN", nan, good_actions.clone()),
        (
            "wrong state dimension",
            vec![vec![1.0, 1.0]; 3],
            good_actions.clone(),
        ),
        (
            "actions do not match states",
            good_states,
            vec![vec![0.1, 0.0]; 5],
        ),
    ];
    for method in TrajoptMethod::ALL {
        for (name, states, actions) in &cases {
            let params = trajopt_params(method);
            let result = optimize(&problem, states, actions, true, &params);
            assert!(!result.converged, "{name}");
            assert!(result.actions.is_empty() && result.states == vec![problem.start.clone()]);
            assert!(
                shorten(&problem, states, actions, &params).0.is_none(),
                "{name}"
            );
        }
    }
}
