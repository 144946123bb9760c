//! The feasibility check: the reference solutions pass, corrupted copies fail for the right reason.

mod common;

use common::{CANONICAL, problem_path, repo, solution_path};
use dbtrain::check::{CheckOptions, CheckReport, Violation, check_trajectory};
use dbtrain::problem::{Problem, Solution};

fn load(robot: &str, instance: &str) -> (Problem, Solution) {
    let problem = Problem::load(&problem_path(robot, instance)).unwrap();
    let solution = Solution::load(&solution_path(robot, instance), problem.robot.as_ref()).unwrap();
    (problem, solution)
}

fn check(
    problem: &Problem,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    options: CheckOptions,
) -> CheckReport {
    check_trajectory(problem, states, actions, &options)
}

#[test]
fn reference_solutions_are_feasible() {
    for (robot, instance) in CANONICAL {
        let (problem, solution) = load(robot, instance);
        let report = check(
            &problem,
            &solution.states,
            &solution.actions,
            CheckOptions::default(),
        );
        assert!(report.feasible, "{robot}/{instance}: {}", report.summary());
        let claimed = solution.cost.unwrap();
        assert!(
            (report.cost - claimed).abs() < 1e-9,
            "{robot}/{instance}: cost {} vs {claimed}",
            report.cost
        );
        assert!(report.max_dynamics_residual < 1e-4 && report.num_jumps == 0);
        assert!(report.goal_distance < 3e-2);
    }
}

#[test]
fn the_hitch_limit_is_enforced_within_its_tolerance() {
    // car1_v0/kink_0's reference exceeds π/4 by 0.0044 rad: inside the 1e-2 bound tolerance.
    let (problem, solution) = load("car1_v0", "kink_0");
    let report = check(
        &problem,
        &solution.states,
        &solution.actions,
        CheckOptions::default(),
    );
    assert!(report.max_state_violation > 4e-3 && report.max_state_violation < 5e-3);
    // Twisting the trailer by 0.3 rad breaks it.
    let mut states = solution.states.clone();
    states[50][3] = dbtrain::robot::wrap_angle(states[50][2] + std::f64::consts::FRAC_PI_4 + 0.3);
    let report = check(
        &problem,
        &states,
        &solution.actions,
        CheckOptions::default(),
    );
    assert!(
        report
            .violations
            .iter()
            .any(|v| matches!(v, Violation::StateBounds { step: 50, .. }))
    );
}

#[test]
fn dynobench_s_own_parallel_parking_solution_breaks_the_hitch_limit() {
    // dynobench's check leaves the hitch limit out: its iDb-A* solution of car1_v0/parallelpark_0
    // (4.1 s, "feasible: 1" in the file) exceeds π/4 by 0.031 rad and passes everything else.
    let problem = Problem::load(&problem_path("car1_v0", "parallelpark_0")).unwrap();
    let path = repo("tests/fixtures/dynobench_car1_v0_parallelpark_0_idbastar.yaml");
    let solution = Solution::load(&path, problem.robot.as_ref()).unwrap();
    let report = check(
        &problem,
        &solution.states,
        &solution.actions,
        CheckOptions::default(),
    );
    assert_eq!(kinds(&report), ["state_bounds"], "{}", report.summary());
    assert!((report.max_state_violation - 0.0306).abs() < 5e-4);
    assert!((report.cost - 4.1).abs() < 1e-9);
}

fn kinds(report: &CheckReport) -> Vec<&'static str> {
    report
        .violations
        .iter()
        .map(|v| match v {
            Violation::Start { .. } => "start",
            Violation::Goal { .. } => "goal",
            Violation::Dynamics { .. } => "dynamics",
            Violation::Collision { .. } => "collision",
            Violation::StateBounds { .. } => "state_bounds",
            Violation::ControlBounds { .. } => "control_bounds",
        })
        .collect()
}

#[test]
fn a_shifted_state_breaks_the_dynamics() {
    let (problem, solution) = load("unicycle1_v0", "kink_0");
    // Shift the state that is farthest from the obstacles, so only the dynamics break.
    let world = problem.world();
    let k = (1..solution.states.len() - 1)
        .max_by(|&a, &b| {
            let sd = |k: usize| {
                world
                    .signed_distance(problem.robot.as_ref(), &solution.states[k])
                    .distance
            };
            sd(a).total_cmp(&sd(b))
        })
        .unwrap();
    let mut states = solution.states.clone();
    states[k][1] += 0.05;
    let report = check(
        &problem,
        &states,
        &solution.actions,
        CheckOptions::default(),
    );
    assert_eq!(kinds(&report), ["dynamics"], "{}", report.summary());
    let Violation::Dynamics { step, .. } = report.violations[0] else {
        unreachable!()
    };
    assert!(
        step == k - 1 || step == k,
        "worst step {step} next to the shifted state {k}"
    );
    assert_eq!(report.num_jumps, 2);
    // The same trajectory is accepted as a δ-discontinuous one with δ = 0.1 but not 0.01.
    let loose = CheckOptions {
        max_jump: Some(0.1),
        ..CheckOptions::default()
    };
    assert!(check(&problem, &states, &solution.actions, loose).feasible);
    let tight = CheckOptions {
        max_jump: Some(0.01),
        ..CheckOptions::default()
    };
    assert!(!check(&problem, &states, &solution.actions, tight).feasible);
}

#[test]
fn a_control_out_of_bounds_is_reported() {
    let (problem, solution) = load("unicycle2_v0", "bugtrap_0");
    let mut actions = solution.actions.clone();
    actions[10][0] = 0.4; // |a| ≤ 0.25
    let report = check(
        &problem,
        &solution.states,
        &actions,
        CheckOptions::default(),
    );
    assert!(
        kinds(&report).contains(&"control_bounds"),
        "{}",
        report.summary()
    );
    assert!(matches!(
        report
            .violations
            .iter()
            .find(|v| matches!(v, Violation::ControlBounds { .. })),
        Some(Violation::ControlBounds { step: 10, .. })
    ));
}

#[test]
fn a_value_that_is_not_a_number_is_never_feasible() {
    let (problem, solution) = load("car1_v0", "kink_0");
    for (k, i, is_state) in [(7, 0, true), (7, 3, true), (12, 1, false)] {
        let (mut states, mut actions) = (solution.states.clone(), solution.actions.clone());
        if is_state {
            states[k][i] = f64::NAN;
        } else {
            actions[k][i] = f64::NAN;
        }
        let report = check(&problem, &states, &actions, CheckOptions::default());
        assert!(!report.feasible, "NaN at {k}/{i}: {}", report.summary());
    }
}

#[test]
fn a_state_inside_an_obstacle_is_a_collision() {
    let (problem, solution) = load("car1_v0", "bugtrap_0");
    let mut states = solution.states.clone();
    let wall = problem.environment().obstacles[0].center; // the right wall of the trap
    states[60] = vec![wall[0], wall[1], 0.0, 0.0];
    let report = check(
        &problem,
        &states,
        &solution.actions,
        CheckOptions::default(),
    );
    assert!(
        kinds(&report).contains(&"collision"),
        "{}",
        report.summary()
    );
    assert_eq!(report.min_collision_step, 60);
    assert!(report.min_collision_distance < -0.1);
}

#[test]
fn a_trajectory_that_stops_short_misses_the_goal() {
    let (problem, solution) = load("unicycle1_v0", "parallelpark_0");
    let n = solution.states.len();
    let report = check(
        &problem,
        &solution.states[..n - 5],
        &solution.actions[..n - 6],
        CheckOptions::default(),
    );
    assert_eq!(kinds(&report), ["goal"], "{}", report.summary());
    assert!(!report.feasible);
}

#[test]
fn a_wrong_start_is_reported_and_a_state_outside_the_map_too() {
    let (problem, solution) = load("unicycle1_v0", "bugtrap_0");
    let mut states = solution.states.clone();
    states[0][0] += 0.2;
    states[100][0] = problem.environment().max[0] + 0.5;
    let report = check(
        &problem,
        &states,
        &solution.actions,
        CheckOptions::default(),
    );
    let found = kinds(&report);
    assert!(
        found.contains(&"start") && found.contains(&"state_bounds"),
        "{found:?}"
    );
}

#[test]
fn a_single_state_at_the_goal_is_feasible_only_if_start_is_goal() {
    let (problem, _) = load("unicycle1_v0", "bugtrap_0");
    let report = check(
        &problem,
        std::slice::from_ref(&problem.start),
        &[],
        CheckOptions::default(),
    );
    assert_eq!(kinds(&report), ["goal"]);
    assert_eq!(report.cost, 0.0);
}
