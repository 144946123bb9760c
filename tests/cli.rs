//! The command line as a user runs it: `check`, `render`, `--help`, and clear errors on bad input.

mod common;

use common::{CANONICAL, dbtrain, problem_path, scratch, solution_path};
use dbtrain::problem::{Problem, Solution};

fn stderr(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn help_lists_every_command() {
    let output = dbtrain(&["--help"]);
    assert!(output.status.success());
    let text = String::from_utf8_lossy(&output.stdout);
    for command in [
        "plan",
        "check",
        "primitives",
        "instances",
        "dataset",
        "train",
        "tune",
        "bench",
        "render",
    ] {
        assert!(text.contains(command), "--help mentions {command}");
    }
}

#[test]
fn check_accepts_every_reference_solution() {
    for (robot, instance) in CANONICAL {
        let (p, s) = (
            problem_path(robot, instance),
            solution_path(robot, instance),
        );
        let output = dbtrain(&[
            "check",
            "--problem",
            p.to_str().unwrap(),
            "--solution",
            s.to_str().unwrap(),
        ]);
        assert_eq!(
            output.status.code(),
            Some(0),
            "{robot}/{instance}: {}",
            String::from_utf8_lossy(&output.stdout)
        );
        assert!(String::from_utf8_lossy(&output.stdout).starts_with("FEASIBLE"));
    }
}

#[test]
fn check_json_reports_the_measurements_and_exit_code_1_when_infeasible() {
    let dir = scratch("json");
    let problem = Problem::load(&problem_path("unicycle1_v0", "kink_0")).unwrap();
    let mut solution = Solution::load(
        &solution_path("unicycle1_v0", "kink_0"),
        problem.robot.as_ref(),
    )
    .unwrap();
    solution.actions[5][0] = 0.9;
    let bad = dir.join("bad.yaml");
    solution.save(&bad).unwrap();
    let p = problem_path("unicycle1_v0", "kink_0");
    let output = dbtrain(&[
        "check",
        "--json",
        "--problem",
        p.to_str().unwrap(),
        "--solution",
        bad.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(1));
    let report: serde_json::Value =
        serde_json::from_slice(&output.stdout).expect("one JSON object");
    assert_eq!(report["feasible"], false);
    let violations = report["violations"].as_array().unwrap();
    let control = violations
        .iter()
        .find(|v| v["kind"] == "control_bounds")
        .expect("a control violation");
    assert_eq!(control["step"], 5);
    assert!(report["max_control_violation"].as_f64().unwrap() > 0.39);
}

#[test]
fn solution_yaml_round_trips() {
    let dir = scratch("roundtrip");
    let problem = Problem::load(&problem_path("car1_v0", "parallelpark_0")).unwrap();
    let mut solution = Solution::load(
        &solution_path("car1_v0", "parallelpark_0"),
        problem.robot.as_ref(),
    )
    .unwrap();
    solution.delta = Some(0.3);
    solution.time_s = Some(1.25);
    solution.feasible = Some(true);
    solution.solutions.push(dbtrain::problem::AnytimeSolution {
        time_s: 0.5,
        cost: 7.9,
        delta: Some(0.5),
        states: solution.states.clone(),
        actions: solution.actions.clone(),
    });
    let path = dir.join("s.yaml");
    solution.save(&path).unwrap();
    let again = Solution::load(&path, problem.robot.as_ref()).unwrap();
    assert_eq!(again, solution);
    // Problems round trip too.
    let text = problem.to_yaml();
    let reread = Problem::from_yaml(&text, "roundtrip.yaml").unwrap();
    assert_eq!(reread.environment(), problem.environment());
    assert_eq!(
        (reread.start.clone(), reread.goal.clone()),
        (problem.start.clone(), problem.goal.clone())
    );
    assert_eq!(reread.robot.name(), "car1_v0");
}

const GOOD_PROBLEM: &str = "environment:\n  min: [0, 0]\n  max: [5, 5]\n  obstacles:\n    - type: box\n      center: [2.5, 2.5]\n      size: [1, 1]\nrobots:\n  - type: unicycle1_v0\n    start: [0.5, 0.5, 0]\n    goal: [4.5, 4.5, 0]\n";
const GOOD_SOLUTION: &str =
    "states:\n  - [0.5, 0.5, 0]\n  - [0.55, 0.5, 0]\nactions:\n  - [0.5, 0]\n";

/// Runs `check` on a problem and a solution text and returns (exit code, stderr).
fn check_texts(name: &str, problem: &str, solution: &str) -> (Option<i32>, String) {
    let dir = scratch(name);
    let (p, s) = (dir.join("problem.yaml"), dir.join("solution.yaml"));
    std::fs::write(&p, problem).unwrap();
    std::fs::write(&s, solution).unwrap();
    let output = dbtrain(&[
        "check",
        "--problem",
        p.to_str().unwrap(),
        "--solution",
        s.to_str().unwrap(),
    ]);
    let text = stderr(&output);
    assert!(!text.contains("panicked"), "{name}: {text}");
    (output.status.code(), text)
}

#[test]
fn bad_input_gets_a_clear_error_naming_file_and_field() {
    let problem_cases: &[(&str, &str, &str)] = &[
        ("malformed", "environment: [unclosed\n", "problem.yaml"),
        (
            "unknown_robot",
            &GOOD_PROBLEM.replace("unicycle1_v0", "hovercraft_v3"),
            "robots[0].type",
        ),
        (
            "short_start",
            &GOOD_PROBLEM.replace("start: [0.5, 0.5, 0]", "start: [0.5, 0.5]"),
            "robots[0].start",
        ),
        (
            "nan_goal",
            &GOOD_PROBLEM.replace("goal: [4.5, 4.5, 0]", "goal: [4.5, .nan, 0]"),
            "robots[0].goal[1]",
        ),
        (
            "inf_center",
            &GOOD_PROBLEM.replace("center: [2.5, 2.5]", "center: [.inf, 2.5]"),
            "environment.obstacles[0].center[0]",
        ),
        (
            "negative_size",
            &GOOD_PROBLEM.replace("size: [1, 1]", "size: [1, -1]"),
            "environment.obstacles[0].size",
        ),
        (
            "start_in_collision",
            &GOOD_PROBLEM.replace("start: [0.5, 0.5, 0]", "start: [2.5, 2.2, 0]"),
            "robots[0].start",
        ),
        (
            "goal_out_of_bounds",
            &GOOD_PROBLEM.replace("goal: [4.5, 4.5, 0]", "goal: [5.5, 4.5, 0]"),
            "robots[0].goal",
        ),
        (
            "no_robot",
            &format!(
                "{}robots: []\n",
                &GOOD_PROBLEM[..GOOD_PROBLEM.find("robots:").unwrap()]
            ),
            "robots",
        ),
        (
            "bad_min",
            &GOOD_PROBLEM.replace("min: [0, 0]", "min: [0, 0, 0]"),
            "environment.min",
        ),
        (
            "misspelled_obstacles",
            &GOOD_PROBLEM.replace("obstacles:", "obstacle:"),
            "obstacle",
        ),
    ];
    for (name, problem, field) in problem_cases {
        let (code, text) = check_texts(name, problem, GOOD_SOLUTION);
        assert_eq!(code, Some(2), "{name}: {text}");
        assert!(
            text.contains("problem.yaml") && text.contains(field),
            "{name}: '{text}' should name {field}"
        );
    }
    let solution_cases: &[(&str, &str, &str)] = &[
        ("empty_trajectory", "states: []\nactions: []\n", "states"),
        (
            "short_state",
            &GOOD_SOLUTION.replace("[0.55, 0.5, 0]", "[0.55, 0.5]"),
            "states[1]",
        ),
        (
            "nan_action",
            &GOOD_SOLUTION.replace("[0.5, 0]", "[.nan, 0]"),
            "actions[0][0]",
        ),
        (
            "missing_action",
            "states:\n  - [0.5, 0.5, 0]\n  - [0.55, 0.5, 0]\nactions: []\n",
            "actions",
        ),
        ("malformed_solution", "states: {oops\n", "solution.yaml"),
    ];
    for (name, solution, field) in solution_cases {
        let (code, text) = check_texts(name, GOOD_PROBLEM, solution);
        assert_eq!(code, Some(2), "{name}: {text}");
        assert!(
            text.contains("solution.yaml") && text.contains(field),
            "{name}: '{text}' should name {field}"
        );
    }
    // A missing file names the path.
    let output = dbtrain(&[
        "check",
        "--problem",
        "/nonexistent/p.yaml",
        "--solution",
        "/nonexistent/s.yaml",
    ]);
    assert_eq!(output.status.code(), Some(2));
    let text = stderr(&output);
    assert!(text.contains("/nonexistent/p.yaml"), "{text}");
    // The reason is said once, not once per link of the error chain.
    assert_eq!(text.matches("os error").count(), 1, "{text}");
    // A negative --max-jump is refused.
    let (p, s) = (
        problem_path("unicycle1_v0", "kink_0"),
        solution_path("unicycle1_v0", "kink_0"),
    );
    let output = dbtrain(&[
        "check",
        "--problem",
        p.to_str().unwrap(),
        "--solution",
        s.to_str().unwrap(),
        "--max-jump=-1",
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("--max-jump"));
}

#[test]
fn render_writes_svg_and_png() {
    let dir = scratch("render");
    let (p, s) = (
        problem_path("car1_v0", "bugtrap_0"),
        solution_path("car1_v0", "bugtrap_0"),
    );
    for name in ["car.svg", "car.png"] {
        let out = dir.join(name);
        let output = dbtrain(&[
            "render",
            "--problem",
            p.to_str().unwrap(),
            "--solution",
            s.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(output.status.success(), "{}", stderr(&output));
        let bytes = std::fs::read(&out).unwrap();
        assert!(bytes.len() > 1000, "{name} has content");
        if name.ends_with(".png") {
            assert_eq!(&bytes[1..4], b"PNG");
        } else {
            let svg = String::from_utf8(bytes).unwrap();
            // 5 obstacles + the footprints along the path are drawn.
            assert!(svg.matches("<rect").count() >= 5 && svg.matches("<polyline").count() > 40);
        }
    }
    let output = dbtrain(&[
        "render",
        "--problem",
        p.to_str().unwrap(),
        "--out",
        dir.join("x.gif").to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("x.gif"));
}
