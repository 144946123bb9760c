//! The ends of a random instance: a start and a goal drawn on a finished map, each inside the map
//! with a margin (`clearance`) from every obstacle, at least a given distance apart, and in the
//! same free component of the path test, so that the instance can be solved at least by a disc.
//! Draws are bounded: a map that keeps failing is rejected with the reason, and a new map drawn.

use rand::RngExt;
use rand_chacha::ChaCha8Rng;

use super::connectivity::PathGrid;
use super::geometry::round_milli;
use crate::problem::{CollisionWorld, Environment};
use crate::robot::{BoxPart, MAX_PARTS, Robot};

/// Starts tried per map before drawing a new map.
const MAX_PAIRS: usize = 20;
/// Random states drawn per start, and per goal for one start.
const MAX_STATE_DRAWS: usize = 100;

/// Draws start and goal states on one map.
pub(super) struct StatePlacer<'a> {
    /// The robot whose states are drawn.
    pub(super) robot: &'a dyn Robot,
    /// The map; it spans `[0, environment.max]`.
    pub(super) environment: &'a Environment,
    /// The map's collision world.
    pub(super) world: &'a CollisionWorld,
    /// The map's free components for the robot's half-width.
    pub(super) grid: &'a PathGrid,
    /// Smallest signed distance (m) of a start or goal to the obstacles.
    pub(super) clearance: f64,
}

impl StatePlacer<'_> {
    /// A start and a goal at least `min_separation` apart in the same free component.
    pub(super) fn start_and_goal(
        &self,
        rng: &mut ChaCha8Rng,
        min_separation: f64,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let mut reason = "no collision-free start was found".to_string();
        for _ in 0..MAX_PAIRS {
            let Some((start, component)) = (0..MAX_STATE_DRAWS).find_map(|_| self.free_state(rng))
            else {
                continue;
            };
            reason = format!(
                "no goal at least {min_separation:.3} m from a start was reachable from it"
            );
            for _ in 0..MAX_STATE_DRAWS {
                let Some((goal, goal_component)) = self.free_state(rng) else {
                    continue;
                };
                let separation = (start[0] - goal[0]).hypot(start[1] - goal[1]);
                if separation >= min_separation && goal_component == component {
                    return Ok((start, goal));
                }
            }
        }
        Err(reason)
    }

    /// One random state, with the component of its position when it is valid as a start or goal:
    /// the position uniform in the map, a uniform heading, every other angle (the trailer) equal
    /// to the heading, every other component (velocities) 0 clamped into its bounds; valid when
    /// the whole footprint is inside the map, `clearance` from the obstacles and its grid cell free.
    fn free_state(&self, rng: &mut ChaCha8Rng) -> Option<(Vec<f64>, u32)> {
        let robot = self.robot;
        let [w, h] = self.environment.max;
        let angles = robot.angle_indices();
        let (lb, ub) = robot.state_bounds();
        let mut x = vec![0.0; robot.nx()];
        x[0] = round_milli(rng.random_range(0.0..=w));
        x[1] = round_milli(rng.random_range(0.0..=h));
        // Milliradians in [−π, π).
        let heading = f64::from(rng.random_range(-3141..=3141)) / 1e3;
        for (i, xi) in x.iter_mut().enumerate().skip(2) {
            *xi = if angles.contains(&i) {
                heading
            } else {
                0.0_f64.clamp(lb[i], ub[i])
            };
        }
        if robot.state_violation(&x) > 0.0 || !self.footprint_inside(&x) {
            return None;
        }
        let component = self.grid.component([x[0], x[1]])?;
        (self.world.signed_distance(robot, &x).distance >= self.clearance).then_some((x, component))
    }

    /// True when every footprint box at `x` lies inside the map.
    fn footprint_inside(&self, x: &[f64]) -> bool {
        let mut parts = [BoxPart::default(); MAX_PARTS];
        let n = self.robot.num_parts();
        self.robot.collision_parts(x, &mut parts[..n]);
        let (min, max) = (self.environment.min, self.environment.max);
        parts[..n].iter().all(|p| {
            let (s, c) = p.angle.sin_cos();
            let [hx, hy] = p.half_extents;
            let extent = [
                (c * hx).abs() + (s * hy).abs(),
                (s * hx).abs() + (c * hy).abs(),
            ];
            (0..2).all(|k| p.center[k] - extent[k] >= min[k] && p.center[k] + extent[k] <= max[k])
        })
    }
}

#[cfg(test)]
mod tests {
    use super::super::connectivity::half_width;
    use super::super::test_maps::map;
    use super::*;
    use crate::robot::robot_by_name;
    use crate::seed::rng_for;

    /// `start_and_goal` for `robot` on `environment` under `seed`.
    fn place(
        robot: &dyn Robot,
        environment: &Environment,
        min_separation: f64,
        seed: u64,
    ) -> Result<(Vec<f64>, Vec<f64>), String> {
        let world = CollisionWorld::new(&environment.obstacles);
        let grid = PathGrid::new(environment, half_width(robot));
        let placer = StatePlacer {
            robot,
            environment,
            world: &world,
            grid: &grid,
            clearance: 0.1,
        };
        placer.start_and_goal(&mut rng_for(seed, 0), min_separation)
    }

    #[test]
    fn starts_and_goals_are_free_separated_and_connected() {
        let environment = map(&[
            [1.5, 0.0, 1.8, 2.0],
            [3.5, 1.0, 4.2, 3.0],
            [2.5, 1.2, 3.0, 1.6],
        ]);
        let world = CollisionWorld::new(&environment.obstacles);
        for name in ["unicycle1_v0", "unicycle2_v0", "car1_v0"] {
            let robot = robot_by_name(name).unwrap();
            let robot = robot.as_ref();
            let grid = PathGrid::new(&environment, half_width(robot));
            let placer = StatePlacer {
                robot,
                environment: &environment,
                world: &world,
                grid: &grid,
                clearance: 0.1,
            };
            for seed in 0..10 {
                let (start, goal) = place(robot, &environment, 2.5, seed).expect("a pair");
                assert!((start[0] - goal[0]).hypot(start[1] - goal[1]) >= 2.5);
                for x in [&start, &goal] {
                    let what = format!("{name} seed {seed}: {x:?}");
                    assert!(world.signed_distance(robot, x).distance >= 0.1, "{what}");
                    assert!(placer.footprint_inside(x), "{what}");
                    assert_eq!(robot.state_violation(x), 0.0, "{what}");
                    for v in &x[..2] {
                        assert_eq!(*v, (v * 1e3).round() / 1e3, "{what}: millimetres");
                    }
                    // Every angle is the heading, every other component 0.
                    let heading = x[2];
                    assert!(heading.abs() < std::f64::consts::PI, "{what}");
                    assert_eq!(
                        heading,
                        (heading * 1e3).round() / 1e3,
                        "{what}: milliradians"
                    );
                    for (i, &v) in x.iter().enumerate().skip(2) {
                        let want = if robot.angle_indices().contains(&i) {
                            heading
                        } else {
                            0.0
                        };
                        assert_eq!(v, want, "{what}: component {i}");
                    }
                }
                assert_eq!(
                    grid.component([start[0], start[1]]),
                    grid.component([goal[0], goal[1]]),
                    "{name} seed {seed}"
                );
                assert_eq!(
                    place(robot, &environment, 2.5, seed).unwrap(),
                    (start, goal),
                    "deterministic"
                );
            }
        }
    }

    #[test]
    fn a_wall_between_the_only_far_pairs_rejects_the_map() {
        let robot = robot_by_name("unicycle1_v0").unwrap();
        // 4.5 m apart does not fit in either 2.9 m × 3 m half, only across the wall.
        let walled = map(&[[2.9, 0.0, 3.1, 3.0]]);
        let err = place(robot.as_ref(), &walled, 4.5, 1).unwrap_err();
        assert_eq!(
            err,
            "no goal at least 4.500 m from a start was reachable from it"
        );
        // Without the wall the same distance is found.
        assert!(place(robot.as_ref(), &map(&[]), 4.5, 1).is_ok());
        // A map without room for the robot: no start at all.
        let full = map(&[[0.0, 0.0, 6.0, 3.0]]);
        let err = place(robot.as_ref(), &full, 1.0, 1).unwrap_err();
        assert_eq!(err, "no collision-free start was found");
    }
}
