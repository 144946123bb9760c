//! The default models committed in `runs/<robot>/` (the best epoch of each default training run,
//! shipped with `train --ship-to`): each loads and plans a canonical problem with primitives it
//! samples, and `check` accepts the solution — what a fresh clone's `plan --model` does.

mod common;

use common::{dbtrain, repo};

/// The shipped runs and a canonical problem of their robot.
const SHIPPED: [(&str, &str); 3] = [
    ("unicycle1_v0", "bugtrap_0"),
    ("unicycle2_v0", "kink_0"),
    ("car1_v0", "bugtrap_0"),
];

#[test]
fn every_shipped_model_plans_a_canonical_problem_feasibly() {
    let dir = common::scratch("shipped_models");
    for (robot, problem) in SHIPPED {
        let run = repo(&format!("runs/{robot}"));
        let problem = repo(&format!("instances/{robot}/{problem}.yaml"));
        let out = dir.join(format!("{robot}.yaml"));
        let (run, problem, out) = (
            run.to_str().unwrap(),
            problem.to_str().unwrap(),
            out.to_str().unwrap(),
        );
        let plan = dbtrain(&[
            "plan",
            "--model",
            run,
            "--problem",
            problem,
            "--max-iterations",
            "3",
            "--time-limit",
            "600",
            "--out",
            out,
        ]);
        assert!(
            plan.status.success(),
            "{robot}: {}",
            String::from_utf8_lossy(&plan.stderr)
        );
        let check = dbtrain(&["check", "--problem", problem, "--solution", out]);
        assert!(
            check.status.success(),
            "{robot}: {}",
            String::from_utf8_lossy(&check.stdout)
        );
    }
}
