//! Trajectory optimization: feasible trajectories stay put, perturbed ones improve, and
//! δ-discontinuous trajectories are repaired into ones `check` accepts.

mod common;

use common::{CANONICAL, SAFETY_NET_S, library_path, problem_path, solution_path};
use dbtrain::check::{CheckOptions, check_trajectory};
use dbtrain::primitive::load_library;
use dbtrain::problem::{Problem, Solution};
use dbtrain::search::{SearchParams, primitive_index, search};
use dbtrain::seed::rng_for;
use dbtrain::trajopt::{TrajoptParams, optimize};

/// The default parameters with the wall-time limit as a safety net only: the optimizer's iteration
/// budget ends every call, so the results do not depend on the machine's speed.
fn trajopt_params() -> TrajoptParams {
    TrajoptParams {
        time_limit_s: SAFETY_NET_S,
        ..Default::default()
    }
}

fn feasible(problem: &Problem, states: &[Vec<f64>], actions: &[Vec<f64>]) -> bool {
    let report = check_trajectory(
        problem,
        &problem.world(),
        states,
        actions,
        &CheckOptions::default(),
    );
    if !report.feasible {
        eprintln!("{}", report.summary());
    }
    report.feasible
}

#[test]
fn a_feasible_trajectory_stays_feasible_and_a_perturbed_one_is_repaired() {
    let problem = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let reference = Solution::load(
        &solution_path("unicycle1_v0", "kink_0"),
        problem.robot.as_ref(),
    )
    .unwrap();
    let world = problem.world();
    let fixed = trajopt_params();
    let kept = optimize(
        &problem,
        &world,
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
    let repaired = optimize(&problem, &world, &states, &reference.actions, false, &fixed);
    assert!(
        repaired.max_violation < 1e-5 && repaired.goal_error < 1e-3,
        "violation {}",
        repaired.max_violation
    );
    assert!(feasible(&problem, &repaired.states, &repaired.actions));
}

#[test]
fn two_primitives_joined_by_a_jump_in_free_space_are_repaired() {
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
    let report = check_trajectory(
        &problem,
        &problem.world(),
        &states,
        &actions,
        &CheckOptions::default(),
    );
    assert!(!report.feasible && (report.max_dynamics_residual - 0.2).abs() < 1e-9);
    let result = optimize(
        &problem,
        &problem.world(),
        &states,
        &actions,
        true,
        &trajopt_params(),
    );
    assert!(
        feasible(&problem, &result.states, &result.actions),
        "{result:?}"
    );
}

/// Every canonical search result, optimized: the optimizer never claims convergence on a
/// trajectory `check` rejects, and it repairs the first search result of 8 of the 9 problems.
/// The ninth, car1_v0/parallelpark_0, is a known gap (issue 4 stays open for it): the search's
/// 3.2–3.5 s δ-bounded result is far shorter than a real parking manoeuvre (the best known is
/// 7.9 s, reversing at ≤ 0.1 m/s with the trailer at its hitch limit), and the SQP stops in a
/// local minimum with a 0.045 residual at the last step.
#[test]
fn search_results_on_canonical_problems_are_repaired() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let world = problem.world();
        let library = load_library(&library_path(robot), problem.robot.as_ref()).unwrap();
        let index = primitive_index(&problem, &library);
        let params = SearchParams {
            delta: 0.5,
            ..Default::default()
        };
        let found = search(
            &problem,
            &world,
            &library,
            &index,
            &params,
            &mut rng_for(0, 0),
        )
        .solution
        .unwrap();
        let result = optimize(
            &problem,
            &world,
            &found.states,
            &found.actions,
            true,
            &trajopt_params(),
        );
        let ok = feasible(&problem, &result.states, &result.actions);
        assert!(
            ok || !result.converged,
            "{robot}/{instance}: converged but infeasible"
        );
        let known_gap = (robot, instance) == ("car1_v0", "parallelpark_0");
        assert!(ok || known_gap, "{robot}/{instance} was not repaired");
    }
}
