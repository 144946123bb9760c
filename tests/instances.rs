//! Random instances: the exact union area, generated instances that hit their density target with
//! free, separated starts and goals, files that load back, determinism, and `dbtrain instances`.

mod common;

use std::sync::Arc;

use common::{dbtrain, problem_path, scratch};
use dbtrain::problem::{
    Instance, InstanceParams, Obstacle, Problem, generate_instance, union_area,
};
use dbtrain::robot::{Robot, robot_by_name, robot_names};
use rand::RngExt;

fn robot(name: &str) -> Arc<dyn Robot> {
    Arc::from(robot_by_name(name).expect("a known robot"))
}

/// A box from its corners.
fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Obstacle {
    Obstacle {
        center: [0.5 * (x0 + x1), 0.5 * (y0 + y1)],
        size: [x1 - x0, y1 - y0],
    }
}

fn area(boxes: &[Obstacle]) -> f64 {
    union_area(boxes, [0.0, 0.0], [10.0, 10.0])
}

#[test]
fn union_area_of_hand_made_boxes() {
    let close = |a: f64, b: f64| (a - b).abs() < 1e-12;
    assert_eq!(area(&[]), 0.0);
    // Disjoint: the sum.
    assert!(close(
        area(&[rect(1.0, 1.0, 2.0, 2.0), rect(3.0, 1.0, 5.0, 2.0)]),
        3.0
    ));
    // Overlapping by a 1×1 square: counted once.
    assert!(close(
        area(&[rect(1.0, 1.0, 3.0, 3.0), rect(2.0, 2.0, 4.0, 4.0)]),
        7.0
    ));
    // Three boxes sharing one region, and an exact duplicate.
    let three = [
        rect(0.0, 0.0, 2.0, 2.0),
        rect(1.0, 0.0, 3.0, 2.0),
        rect(0.5, 1.0, 2.5, 3.0),
        rect(0.5, 1.0, 2.5, 3.0),
    ];
    assert!(
        close(area(&three), 6.0 + 4.0 - 1.5 - 0.5),
        "{}",
        area(&three)
    );
    // Nested: the outer box.
    assert!(close(
        area(&[rect(1.0, 1.0, 5.0, 4.0), rect(2.0, 2.0, 3.0, 3.0)]),
        12.0
    ));
    // Touching edges: no overlap, no gap.
    assert!(close(
        area(&[rect(1.0, 1.0, 2.0, 2.0), rect(2.0, 1.0, 3.0, 2.0)]),
        2.0
    ));
    // Clipped to the map: only the part inside counts.
    assert!(close(area(&[rect(-1.0, -1.0, 1.0, 1.0)]), 1.0));
    assert!(close(area(&[rect(9.5, 2.0, 11.0, 4.0)]), 1.0));
    assert!(close(
        area(&[rect(-5.0, -5.0, 15.0, 15.0), rect(1.0, 1.0, 2.0, 2.0)]),
        100.0
    ));
    // Fully outside, or empty.
    assert_eq!(area(&[rect(11.0, 1.0, 12.0, 2.0)]), 0.0);
    assert_eq!(area(&[rect(1.0, -3.0, 2.0, -1.0)]), 0.0);
    assert_eq!(area(&[rect(1.0, 1.0, 1.0, 3.0)]), 0.0);
}

#[test]
fn union_area_matches_counted_unit_cells() {
    // Boxes with integer corners: the union is exactly the number of covered unit cells.
    let mut rng = dbtrain::seed::rng_for(7, 0);
    for _ in 0..50 {
        let n = rng.random_range(1..30);
        let boxes: Vec<Obstacle> = (0..n)
            .map(|_| {
                let x0 = f64::from(rng.random_range(-3..12));
                let y0 = f64::from(rng.random_range(-3..12));
                let (w, h) = (
                    f64::from(rng.random_range(1..6)),
                    f64::from(rng.random_range(1..6)),
                );
                rect(x0, y0, x0 + w, y0 + h)
            })
            .collect();
        let mut cells = 0;
        for cx in 0..10 {
            for cy in 0..10 {
                let (px, py) = (f64::from(cx) + 0.5, f64::from(cy) + 0.5);
                let covered = boxes.iter().any(|o| {
                    (px - o.center[0]).abs() < 0.5 * o.size[0]
                        && (py - o.center[1]).abs() < 0.5 * o.size[1]
                });
                cells += i32::from(covered);
            }
        }
        assert!((area(&boxes) - f64::from(cells)).abs() < 1e-9);
    }
}

#[test]
fn generated_instances_hit_their_density_with_free_separated_ends() {
    let params = InstanceParams::default();
    for name in robot_names() {
        for index in 0..50 {
            let instance = generate_instance(robot(name), &params, 3, index).unwrap();
            let g = &instance.generation;
            let what = format!("{name} #{index}");
            assert!(
                (g.density - g.target_density).abs() <= 0.02,
                "{what}: density {} for target {}",
                g.density,
                g.target_density
            );
            assert!((0.1..=0.4).contains(&g.target_density), "{what}");
            assert!((5.0..=10.0).contains(&g.width) && (5.0..=10.0).contains(&g.height));

            // The file is a plain problem that loads, with the same map, start and goal.
            let yaml = instance.to_yaml();
            let problem = Problem::from_yaml(&yaml, &what).unwrap();
            let env = &problem.environment();
            assert_eq!(env.min, [0.0, 0.0]);
            assert_eq!(env.max, [g.width, g.height]);
            assert_eq!(env.obstacles, instance.problem.environment().obstacles);
            assert_eq!(env.obstacles.len(), g.obstacle_count);
            assert_eq!(problem.start, instance.problem.start);
            assert_eq!(problem.goal, instance.problem.goal);
            let density = union_area(&env.obstacles, env.min, env.max) / (g.width * g.height);
            assert!((density - g.density).abs() < 1e-9, "{what}");

            let world = problem.world();
            let r = problem.robot.as_ref();
            for state in [&problem.start, &problem.goal] {
                assert!(world.signed_distance(r, state).distance >= params.clearance);
                assert_eq!(problem.state_violation(state), 0.0, "{what}: {state:?}");
            }
            let separation =
                (problem.start[0] - problem.goal[0]).hypot(problem.start[1] - problem.goal[1]);
            assert!(separation >= 0.5 * g.width.min(g.height), "{what}");
            assert!((separation - g.separation).abs() < 1e-12);
            // Velocities start at rest; a trailer starts aligned with its car.
            for (i, label) in r.state_names().iter().enumerate().skip(2) {
                if label.starts_with("theta1") {
                    assert_eq!(problem.start[i], problem.start[2], "{what}");
                } else if !r.angle_indices().contains(&i) {
                    assert_eq!(problem.start[i], 0.0, "{what}: {label}");
                }
            }
        }
    }
}

#[test]
fn the_density_range_is_respected_at_its_ends() {
    let empty = InstanceParams {
        density_range: [0.0, 0.0],
        ..InstanceParams::default()
    };
    let instance = generate_instance(robot("unicycle1_v0"), &empty, 0, 0).unwrap();
    assert!(instance.problem.environment().obstacles.is_empty());
    let dense = InstanceParams {
        density_range: [0.5, 0.5],
        ..InstanceParams::default()
    };
    for index in 0..10 {
        let g = generate_instance(robot("unicycle1_v0"), &dense, 0, index)
            .unwrap()
            .generation;
        assert!((g.density - 0.5).abs() <= 0.02, "{}", g.density);
    }
    // Small boxes this dense leave no path: a clear error, after a bounded number of maps.
    let blocked = InstanceParams {
        density_range: [0.8, 0.8],
        obstacle_size_range: [0.3, 0.5],
        ..InstanceParams::default()
    };
    let err = generate_instance(robot("unicycle1_v0"), &blocked, 0, 0).unwrap_err();
    assert!(
        err.to_string()
            .starts_with("seed 0, index 0: no valid instance in 20 maps"),
        "{err}"
    );
}

#[test]
fn the_same_seed_and_index_give_the_same_file() {
    let params = InstanceParams::default();
    let yaml = |seed, index| {
        generate_instance(robot("car1_v0"), &params, seed, index)
            .unwrap()
            .to_yaml()
    };
    assert_eq!(yaml(5, 2).as_bytes(), yaml(5, 2).as_bytes());
    assert_ne!(yaml(5, 2), yaml(5, 3));
    assert_ne!(yaml(5, 2), yaml(6, 2));
}

#[test]
fn instance_files_round_trip_with_their_generation() {
    let dir = scratch("instance-roundtrip");
    let params = InstanceParams {
        min_separation: Some(2.5),
        width_range: [6.0, 7.0],
        ..InstanceParams::default()
    };
    let instance = generate_instance(robot("unicycle2_v0"), &params, 1, 4).unwrap();
    let path = dir.join("i.yaml");
    instance.save(&path).unwrap();
    let loaded = Instance::load(&path).unwrap();
    assert_eq!(loaded.generation, instance.generation);
    assert_eq!(
        loaded.problem.name.as_deref(),
        Some("random_unicycle2_v0_1_0004")
    );
    assert_eq!(loaded.to_yaml(), instance.to_yaml());
    assert!(loaded.generation.separation >= 2.5);
    assert!(Problem::load(&path).is_ok());

    // A plain problem has no generation; a broken one is named.
    let err = Instance::load(&problem_path("unicycle1_v0", "kink_0")).unwrap_err();
    assert!(
        err.to_string().contains("kink_0.yaml: generation: missing"),
        "{err}"
    );
    let broken = dir.join("broken.yaml");
    let text = instance.to_yaml().replace("  seed: 1\n", "  seed: many\n");
    std::fs::write(&broken, text).unwrap();
    let err = Instance::load(&broken).unwrap_err().to_string();
    assert!(err.contains("broken.yaml: generation:"), "{err}");
    let bad_params = dir.join("bad_params.yaml");
    let text = instance
        .to_yaml()
        .replace("  clearance: 0.1\n", "  clearance: -1.0\n");
    std::fs::write(&bad_params, text).unwrap();
    let err = Instance::load(&bad_params).unwrap_err().to_string();
    assert!(err.contains("generation.params.clearance"), "{err}");
}

#[test]
fn invalid_parameters_name_their_field() {
    let cases = [
        (
            InstanceParams {
                width_range: [10.0, 5.0],
                ..Default::default()
            },
            "width_range",
        ),
        (
            InstanceParams {
                height_range: [f64::NAN, 5.0],
                ..Default::default()
            },
            "height_range",
        ),
        (
            InstanceParams {
                height_range: [5.0, 1000.0],
                ..Default::default()
            },
            "height_range",
        ),
        (
            InstanceParams {
                density_range: [0.2, 0.9],
                ..Default::default()
            },
            "density_range",
        ),
        (
            InstanceParams {
                density_range: [-0.1, 0.2],
                ..Default::default()
            },
            "density_range",
        ),
        (
            InstanceParams {
                obstacle_size_range: [0.0, 1.0],
                ..Default::default()
            },
            "obstacle_size_range",
        ),
        (
            InstanceParams {
                min_separation: Some(-1.0),
                ..Default::default()
            },
            "min_separation",
        ),
        (
            InstanceParams {
                min_separation: Some(20.0),
                ..Default::default()
            },
            "min_separation",
        ),
        (
            InstanceParams {
                clearance: f64::INFINITY,
                ..Default::default()
            },
            "clearance",
        ),
    ];
    for (params, field) in cases {
        let err = params.validate("test").unwrap_err().to_string();
        assert!(err.starts_with(&format!("test: {field}: ")), "{err}");
        let err = generate_instance(robot("unicycle1_v0"), &params, 0, 0).unwrap_err();
        assert!(err.to_string().contains(field), "{err}");
    }
    assert!(InstanceParams::default().validate("test").is_ok());
}

fn stderr(output: &std::process::Output) -> String {
    String::from_utf8_lossy(&output.stderr).into_owned()
}

#[test]
fn cli_writes_numbered_instances_and_resumes() {
    let dir = scratch("instances-cli");
    let out = dir.join("unicycle1");
    let args = [
        "instances",
        "--robot",
        "unicycle1_v0",
        "--count",
        "5",
        "--seed",
        "9",
        "--density-range",
        "0.2,0.3",
        "--out",
        out.to_str().unwrap(),
    ];
    let output = dbtrain(&args);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("wrote 5 unicycle1_v0 instances"),
        "{}",
        stderr(&output)
    );
    let mut names: Vec<String> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    names.sort();
    assert_eq!(
        names,
        [
            "0000.yaml",
            "0001.yaml",
            "0002.yaml",
            "0003.yaml",
            "0004.yaml"
        ]
    );
    let params = InstanceParams {
        density_range: [0.2, 0.3],
        ..Default::default()
    };
    for (i, name) in names.iter().enumerate() {
        let path = out.join(name);
        assert!(Problem::load(&path).is_ok());
        let loaded = Instance::load(&path).unwrap();
        assert_eq!(loaded.generation.index, i as u64);
        assert_eq!(loaded.generation.seed, 9);
        // The command writes what the library generates.
        let expected = generate_instance(robot("unicycle1_v0"), &params, 9, i as u64).unwrap();
        assert_eq!(std::fs::read_to_string(&path).unwrap(), expected.to_yaml());
    }

    // A rerun keeps the files; a different seed in the same folder is refused.
    let output = dbtrain(&args);
    assert_eq!(output.status.code(), Some(0), "{}", stderr(&output));
    assert!(
        stderr(&output).contains("wrote 0 unicycle1_v0 instances"),
        "{}",
        stderr(&output)
    );
    assert!(stderr(&output).contains("(5 already there)"));
    let mut other_seed = args;
    other_seed[6] = "10";
    let output = dbtrain(&other_seed);
    assert_eq!(output.status.code(), Some(2));
    assert!(
        stderr(&output).contains("already holds another instance"),
        "{}",
        stderr(&output)
    );
}

#[test]
fn cli_rejects_bad_arguments_with_exit_2() {
    let dir = scratch("instances-cli-bad");
    let out = dir.join("out");
    let out = out.to_str().unwrap();
    let blocker = dir.join("file");
    std::fs::write(&blocker, "not a folder").unwrap();
    let under_file = blocker.join("out");
    let cases: [(&[&str], &str); 7] = [
        (&["--density-range", "0.5,0.2"], "--density-range"),
        (&["--density-range", "0.2,0.95"], "--density-range"),
        (&["--width-range", "5"], "--width-range"),
        (&["--obstacle-size-range", "a,1"], "--obstacle-size-range"),
        (&["--min-separation=-2"], "--min-separation"),
        (&["--count", "0"], "--count"),
        (&["--robot", "tricycle"], "unicycle1_v0"),
    ];
    for (extra, expected) in cases {
        let mut args = vec!["instances", "--out", out];
        for (flag, default) in [("--robot", "car1_v0"), ("--count", "2")] {
            if !extra.contains(&flag) {
                args.extend([flag, default]);
            }
        }
        args.extend_from_slice(extra);
        let output = dbtrain(&args);
        assert_eq!(output.status.code(), Some(2), "{extra:?}");
        assert!(
            stderr(&output).contains(expected),
            "{extra:?}: {}",
            stderr(&output)
        );
        assert!(!stderr(&output).contains("panicked"));
    }
    let output = dbtrain(&[
        "instances",
        "--robot",
        "car1_v0",
        "--count",
        "2",
        "--out",
        under_file.to_str().unwrap(),
    ]);
    assert_eq!(output.status.code(), Some(2));
    assert!(stderr(&output).contains("--out"), "{}", stderr(&output));
}
