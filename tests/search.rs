//! Baseline primitives and db-A*: libraries are exact, the index is exact, and the search solves
//! every canonical problem with a δ-bounded trajectory that `check --max-jump δ` accepts.

mod common;

use common::{CANONICAL, dbtrain, dbtrain_ok, library_path, problem_path, scratch};
use dbtrain::check::{CheckOptions, check_trajectory};
use dbtrain::primitive::{
    BvpConfig, RolloutConfig, bvp_library, load_library, rollout_library, save_library,
};
use dbtrain::problem::Problem;
use dbtrain::robot::{MAX_NX, robot_by_name, robot_names, so2_distance};
use dbtrain::search::{RoadmapHeuristic, SearchParams, StateIndex};
use dbtrain::seed::rng_for;
use rand::RngExt;

/// An angle just below π, for points on both sides of the ±π seam.
const SEAM: f64 = std::f64::consts::PI - 0.0016;

/// δ for the canonical problems: DESIGN.md's default δ₀.
const DELTA: f64 = 0.5;

#[test]
fn generated_primitives_follow_the_dynamics_and_are_canonical_and_deterministic() {
    for name in robot_names() {
        let robot = robot_by_name(name).unwrap();
        let config = RolloutConfig {
            count: 60,
            seed: 3,
            ..Default::default()
        };
        let library = rollout_library(robot.as_ref(), &config, false);
        assert_eq!(library.len(), 60);
        for p in &library.primitives {
            assert!(p.dynamics_error(robot.as_ref()) <= 1e-12, "{name}");
            assert_eq!((p.start()[0], p.start()[1]), (0.0, 0.0));
            assert!((5..=20).contains(&p.len()));
            for k in 0..=p.len() {
                assert_eq!(
                    robot.state_violation(p.state(k)),
                    0.0,
                    "{name}: within bounds"
                );
            }
            for k in 0..p.len() {
                assert_eq!(robot.control_violation(p.action(k)), 0.0);
            }
        }
        assert_eq!(
            library,
            rollout_library(robot.as_ref(), &config, false),
            "same seed, same library"
        );
        let other = rollout_library(robot.as_ref(), &RolloutConfig { seed: 4, ..config }, false);
        assert_ne!(library, other);
    }
}

#[test]
fn bvp_primitives_follow_the_dynamics_reach_their_goals_and_are_deterministic() {
    for name in ["unicycle1_v0", "unicycle2_v0"] {
        let robot: std::sync::Arc<dyn dbtrain::robot::Robot> = robot_by_name(name).unwrap().into();
        let config = BvpConfig {
            count: 12,
            seed: 2,
            time_limit_s: common::SAFETY_NET_S,
            ..Default::default()
        };
        let (library, report) = bvp_library(robot.clone(), &config, false);
        assert_eq!(library.len(), 12, "{name}");
        assert!(report.solved > 0 && report.solved <= report.attempted);
        for p in &library.primitives {
            assert!(p.dynamics_error(robot.as_ref()) <= 1e-12, "{name}");
            assert_eq!((p.start()[0], p.start()[1]), (0.0, 0.0));
            assert!((5..=20).contains(&p.len()));
            for k in 0..=p.len() {
                assert_eq!(robot.state_violation(p.state(k)), 0.0, "{name}");
            }
            for k in 0..p.len() {
                assert_eq!(robot.control_violation(p.action(k)), 0.0, "{name}");
            }
        }
        let (again, _) = bvp_library(robot.clone(), &config, false);
        assert_eq!(library, again, "{name}: same seed, same library");
    }
}

#[test]
fn libraries_round_trip_through_parquet_and_msgpack() {
    let dir = scratch("library-io");
    let robot = robot_by_name("car1_v0").unwrap();
    let library = rollout_library(
        robot.as_ref(),
        &RolloutConfig {
            count: 40,
            seed: 1,
            ..Default::default()
        },
        false,
    );
    for name in ["lib.parquet", "lib.msgpack"] {
        let path = dir.join(name);
        save_library(&library, robot.as_ref(), &path).unwrap();
        assert_eq!(
            load_library(&path, robot.as_ref()).unwrap(),
            library,
            "{name}"
        );
    }
    // A library of another robot is refused, naming the file.
    let unicycle = robot_by_name("unicycle1_v0").unwrap();
    let err = load_library(&dir.join("lib.parquet"), unicycle.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lib.parquet") && err.contains("car1_v0"),
        "{err}"
    );
    let err = load_library(&dir.join("lib.msgpack"), unicycle.as_ref())
        .unwrap_err()
        .to_string();
    assert!(
        err.contains("lib.msgpack") && err.contains("primitive 0"),
        "{err}"
    );
    std::fs::write(dir.join("junk.parquet"), b"not parquet").unwrap();
    assert!(
        load_library(&dir.join("junk.parquet"), robot.as_ref())
            .unwrap_err()
            .to_string()
            .contains("junk.parquet")
    );
}

#[test]
fn radius_queries_agree_with_brute_force_across_the_wrap() {
    for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let robot = robot_by_name(name).unwrap();
        let nx = robot.nx();
        let mut rng = rng_for(11, 0);
        let sample = |rng: &mut rand_chacha::ChaCha8Rng| {
            let mut s = [0.0; MAX_NX];
            dbtrain::primitive::random_canonical_state(robot.as_ref(), rng, &mut s[..nx]);
            // Crowd points near the seam.
            if rng.random_bool(0.3) {
                s[2] = if rng.random_bool(0.5) {
                    3.1 + rng.random_range(0.0..0.04)
                } else {
                    -SEAM + rng.random_range(0.0..0.04)
                };
            }
            s
        };
        let points: Vec<[f64; MAX_NX]> = (0..2000).map(|_| sample(&mut rng)).collect();
        let index = StateIndex::new(robot.as_ref(), points.iter().copied());
        for _ in 0..200 {
            let q = sample(&mut rng);
            let radius = rng.random_range(0.05..0.6);
            let mut found = Vec::new();
            index.for_each_within(&q[..nx], radius, |i| found.push(i));
            found.sort_unstable();
            let brute: Vec<u32> = (0..points.len() as u32)
                .filter(|&i| robot.distance(&points[i as usize][..nx], &q[..nx]) <= radius)
                .collect();
            assert_eq!(found, brute, "{name} q={q:?} r={radius}");
        }
        // The seam: θ = π − ε and θ = −π + ε are 2ε apart.
        let near = [[0.0, 0.0, SEAM, 0.0, 0.0], [0.0, 0.0, -SEAM, 0.0, 0.0]];
        let index = StateIndex::new(robot.as_ref(), near.iter().copied());
        let mut found = 0;
        index.for_each_within(
            &near[0][..nx],
            0.5 * so2_distance(SEAM, -SEAM) + 1e-9,
            |_| found += 1,
        );
        assert_eq!(found, 2, "{name}");
    }
}

#[test]
fn search_solves_every_canonical_problem_within_delta() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let library = load_library(&library_path(robot), problem.robot.as_ref()).unwrap();
        let delta = DELTA;
        let params = SearchParams {
            delta,
            time_limit_s: common::SAFETY_NET_S,
            ..Default::default()
        };
        let outcome = common::search_once(&problem, &library, &params);
        let solution = outcome
            .solution
            .unwrap_or_else(|| panic!("{robot}/{instance}: no solution ({:?})", outcome.stats));
        let options = CheckOptions {
            max_jump: Some(delta),
            ..Default::default()
        };
        let report = check_trajectory(&problem, &solution.states, &solution.actions, &options);
        assert!(report.feasible, "{robot}/{instance}: {}", report.summary());
        assert!(report.min_collision_distance > 0.0 && report.max_state_violation == 0.0);
        assert!(report.goal_distance <= delta && report.start_error <= delta);
        assert!(outcome.stats.expansions > 0 && outcome.stats.collision_checks > 0);
    }
}

#[test]
fn an_enclosed_goal_returns_no_solution_within_the_limits() {
    // The goal sits in a closed box of walls.
    let text = "environment:\n  min: [0, 0]\n  max: [6, 6]\n  obstacles:\n    - {type: box, center: [4, 2.8], size: [2, 0.2]}\n    - {type: box, center: [4, 5.2], size: [2, 0.2]}\n    - {type: box, center: [2.9, 4], size: [0.2, 2.6]}\n    - {type: box, center: [5.1, 4], size: [0.2, 2.6]}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [4, 4, 0]}\n";
    let problem = Problem::from_yaml(text, "enclosed.yaml").unwrap();
    let library = load_library(&library_path("unicycle1_v0"), problem.robot.as_ref()).unwrap();
    for params in [
        SearchParams {
            delta: 0.3,
            time_limit_s: common::SAFETY_NET_S,
            max_expansions: 20_000,
            ..Default::default()
        },
        SearchParams {
            delta: 0.3,
            time_limit_s: 0.0,
            ..Default::default()
        },
    ] {
        let outcome = common::search_once(&problem, &library, &params);
        assert!(outcome.solution.is_none());
    }
    // With no limit hit, the reachable space is exhausted and the search ends by itself.
    let small = library.prefix(50);
    let params = SearchParams {
        delta: 0.3,
        time_limit_s: common::SAFETY_NET_S,
        max_expansions: usize::MAX,
        ..Default::default()
    };
    let outcome = common::search_once(&problem, &small, &params);
    assert!(outcome.solution.is_none() && outcome.stats.expansions > 10);
}

#[test]
fn plan_search_only_writes_what_check_max_jump_accepts() {
    let dir = scratch("plan-search-only");
    let (p, lib) = (
        problem_path("car1_v0", "parallelpark_0"),
        library_path("car1_v0"),
    );
    let out = dir.join("sol.yaml");
    dbtrain_ok(&[
        "plan",
        "--problem",
        p.to_str().unwrap(),
        "--primitives",
        lib.to_str().unwrap(),
        "--search-only",
        "--delta",
        "0.5",
        "--time-limit",
        "600",
        "--out",
        out.to_str().unwrap(),
    ]);
    let check = |jump: &str| {
        dbtrain(&[
            "check",
            "--problem",
            p.to_str().unwrap(),
            "--solution",
            out.to_str().unwrap(),
            "--max-jump",
            jump,
        ])
        .status
        .code()
    };
    assert_eq!(check("0.5"), Some(0));
    // Wrong-robot library: a clear error.
    let other = library_path("unicycle1_v0");
    let output = dbtrain(&[
        "plan",
        "--problem",
        p.to_str().unwrap(),
        "--primitives",
        other.to_str().unwrap(),
        "--search-only",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    let text = String::from_utf8_lossy(&output.stderr);
    assert!(
        text.contains("unicycle1_v0") && !text.contains("panicked"),
        "{text}"
    );
}

#[test]
fn primitives_command_writes_a_library() {
    let dir = scratch("primitives-cmd");
    let out = dir.join("u2.parquet");
    dbtrain_ok(&[
        "primitives",
        "--robot",
        "unicycle2_v0",
        "--count",
        "30",
        "--seed",
        "5",
        "--out",
        out.to_str().unwrap(),
    ]);
    let robot = robot_by_name("unicycle2_v0").unwrap();
    assert_eq!(load_library(&out, robot.as_ref()).unwrap().len(), 30);
    let output = dbtrain(&[
        "primitives",
        "--robot",
        "rocket",
        "--out",
        out.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("rocket"));
    let bvp = dir.join("u1-bvp.parquet");
    dbtrain_ok(&[
        "primitives",
        "--method",
        "bvp",
        "--robot",
        "unicycle1_v0",
        "--count",
        "8",
        "--out",
        bvp.to_str().unwrap(),
    ]);
    let robot = robot_by_name("unicycle1_v0").unwrap();
    assert_eq!(load_library(&bvp, robot.as_ref()).unwrap().len(), 8);
    let output = dbtrain(&[
        "primitives",
        "--method",
        "spline",
        "--robot",
        "unicycle1_v0",
        "--out",
        bvp.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&output.stderr).contains("spline"));
}

#[test]
fn roadmap_heuristic_never_exceeds_the_time_left_along_reference_solutions() {
    use dbtrain::problem::Solution;
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let solution = Solution::load(
            &common::solution_path(robot, instance),
            problem.robot.as_ref(),
        )
        .unwrap();
        let heuristic = RoadmapHeuristic::for_problem(&problem);
        let dt = problem.robot.dt();
        let k_last = solution.states.len() - 1;
        // The reference ends within 0.03 of the goal: at most 0.03 / 0.5 s short of it.
        let slack = 0.03 / 0.5 + 1e-9;
        let mut informative = 0;
        for (k, x) in solution.states.iter().enumerate() {
            let left = (k_last - k) as f64 * dt;
            let h = heuristic.time_to_goal(x);
            assert!(
                h <= left + slack,
                "{robot}/{instance} state {k}: h {h} > time left {left}"
            );
            let euclidean = problem.robot.lower_bound_time(x, &problem.goal);
            informative += usize::from(h > euclidean + 0.5);
        }
        if instance == "bugtrap_0" {
            assert!(
                informative > 20,
                "{robot}/{instance}: the walls make the bound tighter ({informative} states)"
            );
        }
    }
}

#[test]
fn a_weighted_heuristic_finds_a_solution_with_fewer_expansions() {
    let problem = Problem::load(&problem_path("unicycle1_v0", "bugtrap_0")).unwrap();
    let library = load_library(&library_path("unicycle1_v0"), problem.robot.as_ref()).unwrap();
    let run = |w: f64| {
        let params = SearchParams {
            delta: 0.5,
            heuristic_weight: w,
            time_limit_s: common::SAFETY_NET_S,
            ..Default::default()
        };
        common::search_once(&problem, &library, &params)
    };
    let (exact, weighted) = (run(1.0), run(2.0));
    let (a, b) = (exact.solution.unwrap(), weighted.solution.unwrap());
    assert!(weighted.stats.expansions < exact.stats.expansions);
    // Weighted A* pays for its speed with at most w times the cost (up to the merges and the cap).
    assert!(b.cost <= 2.0 * a.cost + 1e-9, "{} vs {}", a.cost, b.cost);
}
