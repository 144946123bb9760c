//! Robot models against dynobench's C++ reference values, and analytic Jacobians against finite
//! differences.

mod common;

use common::{fixture, vector};
use dbtrain::robot::{
    MAX_NX, Robot, finite_difference_jacobians, robot_by_name, robot_names, within_distance,
    wrap_angle,
};
use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

fn angle_aware_error(robot: &dyn Robot, a: &[f64], b: &[f64]) -> f64 {
    (0..robot.nx())
        .map(|i| {
            if robot.angle_indices().contains(&i) {
                wrap_angle(a[i] - b[i]).abs()
            } else {
                (a[i] - b[i]).abs()
            }
        })
        .fold(0.0, f64::max)
}

#[test]
fn step_matches_dynobench_within_1e9() {
    for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let data = fixture(&format!("dynamics_{name}.json"));
        let robot = robot_by_name(name).unwrap();
        assert_eq!(robot.nx() as u64, data["nx"].as_u64().unwrap());
        assert_eq!(robot.nu() as u64, data["nu"].as_u64().unwrap());
        assert_eq!(robot.dt(), data["dt"].as_f64().unwrap());
        let (u_lb, u_ub) = robot.control_bounds();
        assert_eq!(u_lb, vector(&data["u_lb"]).as_slice(), "{name} u_lb");
        assert_eq!(u_ub, vector(&data["u_ub"]).as_slice(), "{name} u_ub");
        let cases = data["cases"].as_array().unwrap();
        assert_eq!(cases.len(), 200);
        let mut next = [0.0; MAX_NX];
        for (k, case) in cases.iter().enumerate() {
            let (x, u, expected) = (
                vector(&case["x"]),
                vector(&case["u"]),
                vector(&case["x_next"]),
            );
            robot.step(&x, &u, &mut next[..robot.nx()]);
            let error = angle_aware_error(robot.as_ref(), &next[..robot.nx()], &expected);
            assert!(
                error <= 1e-9,
                "{name} case {k} ({}): error {error:e}",
                case["tag"]
            );
            for &i in robot.angle_indices() {
                assert!((-std::f64::consts::PI..std::f64::consts::PI).contains(&next[i]));
            }
        }
    }
}

#[test]
fn distance_and_lower_bound_time_match_dynobench() {
    for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
        let data = fixture(&format!("dynamics_{name}.json"));
        let robot = robot_by_name(name).unwrap();
        for (k, case) in data["distance_cases"]
            .as_array()
            .unwrap()
            .iter()
            .enumerate()
        {
            let (a, b) = (vector(&case["a"]), vector(&case["b"]));
            let d = robot.distance(&a, &b);
            let t = robot.lower_bound_time(&a, &b);
            assert!(
                (d - case["distance"].as_f64().unwrap()).abs() <= 1e-9,
                "{name} distance case {k}"
            );
            assert!(
                (t - case["lower_bound_time"].as_f64().unwrap()).abs() <= 1e-9,
                "{name} lower_bound_time case {k}"
            );
            assert!((robot.distance(&b, &a) - d).abs() <= 1e-12, "symmetric");
        }
    }
}

/// The search's early-exit test gives the verdict of the full distance for every radius,
/// at the distance itself (the boundary) and around it.
#[test]
fn within_distance_agrees_with_the_distance() {
    let mut rng = ChaCha8Rng::seed_from_u64(3);
    for name in robot_names() {
        let robot = robot_by_name(name).unwrap();
        for _ in 0..2000 {
            let (a, _) = random_state(robot.as_ref(), &mut rng);
            let (b, _) = random_state(robot.as_ref(), &mut rng);
            let d = robot.distance(&a, &b);
            let radii = [
                0.0,
                d,
                d * (1.0 - 1e-12),
                d * (1.0 + 1e-12),
                rng.random_range(0.0..2.0 * d),
            ];
            for radius in radii {
                assert_eq!(
                    within_distance(robot.metric(), &a, &b, radius),
                    d <= radius,
                    "{name}: distance {d}, radius {radius}"
                );
            }
        }
    }
}

fn random_state(robot: &dyn Robot, rng: &mut ChaCha8Rng) -> (Vec<f64>, Vec<f64>) {
    let (x_lb, x_ub) = robot.state_bounds();
    let x: Vec<f64> = (0..robot.nx())
        .map(|i| {
            if robot.angle_indices().contains(&i) {
                rng.random_range(-3.1..3.1)
            } else if x_lb[i].is_finite() {
                rng.random_range(x_lb[i]..x_ub[i])
            } else {
                rng.random_range(-5.0..5.0)
            }
        })
        .collect();
    let (u_lb, u_ub) = robot.control_bounds();
    let u = (0..robot.nu())
        .map(|i| rng.random_range(u_lb[i]..u_ub[i]))
        .collect();
    (x, u)
}

#[test]
fn analytic_jacobians_match_central_differences() {
    let mut rng = ChaCha8Rng::seed_from_u64(7);
    for name in robot_names() {
        let robot = robot_by_name(name).unwrap();
        let (nx, nu) = (robot.nx(), robot.nu());
        for _ in 0..200 {
            let (x, u) = random_state(robot.as_ref(), &mut rng);
            let (mut fx, mut fu) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
            let (mut gx, mut gu) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
            robot.velocity_jacobians(&x, &u, &mut fx, &mut fu);
            finite_difference_jacobians(robot.as_ref(), &x, &u, &mut gx, &mut gu);
            for (analytic, numeric) in fx.iter().zip(&gx).chain(fu.iter().zip(&gu)) {
                let relative = (analytic - numeric).abs() / numeric.abs().max(1.0);
                assert!(
                    relative < 1e-6,
                    "{name} at x={x:?} u={u:?}: {analytic} vs {numeric}"
                );
            }
            // step Jacobians are I + dt·fx and dt·fu.
            let (mut jx, mut ju) = (vec![0.0; nx * nx], vec![0.0; nx * nu]);
            robot.step_jacobians(&x, &u, &mut jx, &mut ju);
            for i in 0..nx {
                for j in 0..nx {
                    let expected = f64::from(u8::from(i == j)) + robot.dt() * fx[i * nx + j];
                    assert!((jx[i * nx + j] - expected).abs() < 1e-15);
                }
            }
        }
    }
}

#[test]
fn every_model_file_builds_a_robot_with_consistent_dimensions() {
    let names = robot_names();
    for expected in [
        "car1_v0",
        "unicycle1_v0",
        "unicycle1_v1",
        "unicycle1_v2",
        "unicycle2_v0",
    ] {
        assert!(names.contains(&expected), "{expected} is embedded");
    }
    for name in names {
        let robot = robot_by_name(name).unwrap();
        assert_eq!(robot.name(), name);
        let (x_lb, x_ub) = robot.state_bounds();
        assert_eq!((x_lb.len(), x_ub.len()), (robot.nx(), robot.nx()));
        let (u_lb, u_ub) = robot.control_bounds();
        assert_eq!((u_lb.len(), u_ub.len()), (robot.nu(), robot.nu()));
        assert!(u_lb.iter().zip(u_ub).all(|(l, u)| l < u));
    }
    let v1 = robot_by_name("unicycle1_v1").unwrap();
    assert_eq!(v1.control_bounds().0, &[0.25, -0.5]);
    let v2 = robot_by_name("unicycle1_v2").unwrap();
    assert_eq!(v2.control_bounds().0, &[0.25, -0.25]);
    let err = robot_by_name("quadrotor_v9").unwrap_err().to_string();
    assert!(
        err.contains("quadrotor_v9") && err.contains("unicycle1_v0"),
        "{err}"
    );
}

#[test]
fn canonical_form_and_translation_preserve_everything_but_position() {
    let robot = robot_by_name("car1_v0").unwrap();
    let x = vec![1.5, -2.0, 0.3, 0.1];
    let mut canonical = x.clone();
    robot.canonicalize(&mut canonical);
    assert_eq!(canonical, vec![0.0, 0.0, 0.3, 0.1]);
    robot.translate(&mut canonical, [1.5, -2.0]);
    assert_eq!(canonical, x);
    // Dynamics are translation invariant.
    let u = [0.4, 0.5];
    let (mut a, mut b) = ([0.0; 4], [0.0; 4]);
    robot.step(&x, &u, &mut a);
    let mut moved = x.clone();
    robot.translate(&mut moved, [10.0, 3.0]);
    robot.step(&moved, &u, &mut b);
    assert!((a[0] + 10.0 - b[0]).abs() < 1e-12 && (a[1] + 3.0 - b[1]).abs() < 1e-12);
    assert_eq!(a[2..], b[2..]);
}

#[test]
fn car_articulation_limit_is_a_state_constraint() {
    let robot = robot_by_name("car1_v0").unwrap();
    let limit = std::f64::consts::FRAC_PI_4;
    assert_eq!(
        robot.state_violation(&[0.0, 0.0, 0.2, 0.2 + limit - 1e-9]),
        0.0
    );
    let over = robot.state_violation(&[0.0, 0.0, 0.0, limit + 0.1]);
    assert!((over - 0.1).abs() < 1e-12, "{over}");
    // Across the ±π seam the articulation is small.
    assert_eq!(robot.state_violation(&[0.0, 0.0, 3.1, -3.1]), 0.0);
}
