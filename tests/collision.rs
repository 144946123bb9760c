//! The collision world against exact planar signed distances and dynobench's FCL values.

mod common;

use common::{CANONICAL, fixture, problem_path, vector};
use dbtrain::problem::Problem;
use dbtrain::robot::MAX_NX;

/// Signed distances match the exact planar value within 1e-9 everywhere — separated or
/// penetrating — and dynobench's FCL value within 1e-6 where FCL is reliable.
///
/// Penetration depth: parry's support-map contact (GJK, then EPA inside) converges on a polygon's
/// exact minimum translation distance, so it matches `exact_sd` to 1e-9 as well. FCL
/// (single precision, stops at the first colliding pair, saturates at −1 m, sometimes hangs or
/// misses shallow penetrations; see tests/fixtures/README.md) is compared only where the state
/// is collision-free, where it agrees to < 1e-6 (its float32 precision).
#[test]
fn signed_distance_matches_fixtures() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let world = problem.world();
        let data = fixture(&format!("collision_{robot}_{instance}.json"));
        let samples = data["samples"].as_array().unwrap();
        assert_eq!(samples.len(), 300);
        let (mut checked_fcl, mut penetrating) = (0, 0);
        for (k, sample) in samples.iter().enumerate() {
            let x = vector(&sample["x"]);
            let sd = world.signed_distance(problem.robot.as_ref(), &x);
            let exact = sample["exact_sd"].as_f64().unwrap();
            assert!(
                (sd.distance - exact).abs() <= 1e-9,
                "{robot}/{instance} sample {k}: {} vs exact {exact}",
                sd.distance
            );
            let in_collision = sample["in_collision"].as_bool().unwrap();
            assert_eq!(
                !world.is_free(problem.robot.as_ref(), &x),
                in_collision,
                "{robot}/{instance} sample {k}"
            );
            penetrating += usize::from(in_collision);
            if !in_collision && sample["dynobench_status"] == "ok" {
                let fcl = sample["distance"].as_f64().unwrap();
                assert!(
                    (sd.distance - fcl).abs() <= 1e-6,
                    "{robot}/{instance} sample {k}: {} vs FCL {fcl}",
                    sd.distance
                );
                checked_fcl += 1;
            }
        }
        assert!(
            checked_fcl > 50 && penetrating > 50,
            "{robot}/{instance}: both kinds are exercised"
        );
    }
}

/// The gradient of the signed distance with respect to the state matches central differences
/// where the distance is smooth (a unique closest feature, not at a face switch).
#[test]
fn signed_distance_gradient_matches_central_differences() {
    for (robot, instance) in CANONICAL {
        let problem = Problem::load(&problem_path(robot, instance)).unwrap();
        let world = problem.world();
        let model = problem.robot.as_ref();
        let nx = model.nx();
        let data = fixture(&format!("collision_{robot}_{instance}.json"));
        let mut compared = 0;
        for sample in data["samples"].as_array().unwrap() {
            let x = vector(&sample["x"]);
            let sd = world.signed_distance(model, &x);
            if sd.distance.abs() < 1e-3 {
                continue;
            }
            let mut grad = [0.0; MAX_NX];
            world.signed_distance_gradient(model, &x, &sd, &mut grad);
            let h = 1e-7;
            let numeric: Vec<f64> = (0..nx)
                .map(|i| {
                    let (mut plus, mut minus) = (x.clone(), x.clone());
                    plus[i] += h;
                    minus[i] -= h;
                    (world.signed_distance(model, &plus).distance
                        - world.signed_distance(model, &minus).distance)
                        / (2.0 * h)
                })
                .collect();
            // Skip non-smooth points: the one-sided slopes disagree there.
            let smooth = (0..nx).all(|i| {
                let mut plus = x.clone();
                plus[i] += h;
                let forward = (world.signed_distance(model, &plus).distance - sd.distance) / h;
                (forward - numeric[i]).abs() < 1e-4
            });
            if !smooth {
                continue;
            }
            for i in 0..nx {
                assert!(
                    (grad[i] - numeric[i]).abs() < 1e-5,
                    "{robot}/{instance} x={x:?} component {i}: {} vs {}",
                    grad[i],
                    numeric[i]
                );
            }
            compared += 1;
        }
        assert!(
            compared > 150,
            "{robot}/{instance}: only {compared} smooth samples"
        );
    }
}

#[test]
fn world_without_obstacles_is_free_everywhere() {
    let text = "environment: {min: [0, 0], max: [4, 4], obstacles: []}\nrobots:\n  - {type: unicycle1_v0, start: [1, 1, 0], goal: [3, 3, 0]}\n";
    let problem = Problem::from_yaml(text, "empty.yaml").unwrap();
    let world = problem.world();
    assert!(world.is_empty());
    assert!(world.is_free(problem.robot.as_ref(), &[2.0, 2.0, 0.0]));
    assert_eq!(
        world
            .signed_distance(problem.robot.as_ref(), &[2.0, 2.0, 0.0])
            .distance,
        f64::INFINITY
    );
}

/// The grid finds far obstacles too: the distance equals a brute-force minimum over single-obstacle
/// worlds, for many scattered obstacles; the cut-off query agrees with it within its cutoff.
#[test]
fn grid_search_agrees_with_brute_force() {
    let mut obstacles = String::new();
    for i in 0..60 {
        let (cx, cy) = ((i * 37 % 97) as f64 * 0.5, (i * 53 % 89) as f64 * 0.5);
        obstacles.push_str(&format!(
            "    - {{type: box, center: [{cx}, {cy}], size: [0.3, 0.6]}}\n"
        ));
    }
    let text = format!(
        "environment:\n  min: [-5, -5]\n  max: [60, 60]\n  obstacles:\n{obstacles}robots:\n  - {{type: car1_v0, start: [-4, -4, 0, 0], goal: [-3, -4, 0, 0]}}\n"
    );
    let problem = Problem::from_yaml(&text, "many.yaml").unwrap();
    let world = problem.world();
    let single: Vec<_> = problem
        .environment()
        .obstacles
        .iter()
        .map(|o| dbtrain::problem::CollisionWorld::new(std::slice::from_ref(o)))
        .collect();
    for k in 0..400 {
        let x = [
            (k * 7919 % 650) as f64 * 0.1 - 5.0,
            (k * 104729 % 650) as f64 * 0.1 - 5.0,
            k as f64 * 0.1,
            k as f64 * 0.1 + 0.2,
        ];
        let grid = world.signed_distance(problem.robot.as_ref(), &x).distance;
        let brute = single
            .iter()
            .map(|w| w.signed_distance(problem.robot.as_ref(), &x).distance)
            .fold(f64::INFINITY, f64::min);
        assert!(
            (grid - brute).abs() < 1e-12,
            "x={x:?}: grid {grid} vs brute {brute}"
        );
        assert_eq!(
            world.is_free(problem.robot.as_ref(), &x),
            brute > 0.0,
            "x={x:?}"
        );
        // Within a cutoff: the exact distance of each part whose nearest obstacle is that near,
        // no obstacle for the others.
        let robot = problem.robot.as_ref();
        let mut exact = [dbtrain::problem::SignedDistance::NONE; dbtrain::robot::MAX_PARTS];
        let mut near = exact;
        let n = world.part_signed_distances(robot, &x, &mut exact);
        for cutoff in [0.3, 1.0] {
            world.part_signed_distances_within(robot, &x, cutoff, &mut near);
            for (e, c) in exact[..n].iter().zip(&near) {
                if e.distance <= cutoff {
                    assert!((e.distance - c.distance).abs() < 1e-12, "x={x:?}");
                } else {
                    assert!(c.obstacle.is_none() && c.distance.is_infinite(), "x={x:?}");
                }
            }
        }
    }
}
