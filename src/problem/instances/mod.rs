//! Random problem instances (paper §V.A): a W×H map, axis-aligned boxes added at random positions
//! until the obstacle density (the exact area of their union over the map area) reaches a target,
//! and a start and a goal that are collision-free, far apart and joined by a geometric path.
//!
//! Every random choice comes from `rng_for(seed, index)`, so an instance depends only on its
//! parameters, the seed and its index, not on which thread made it or in which order. Lengths are
//! rounded to millimetres and angles to milliradians, and every check runs on the rounded values,
//! so that the file holds exactly the instance that was checked.
//!
//! This file is the public face (parameters, the generator, instance files); the steps live in
//! `geometry` (union area, clipping, rounding), `obstacles` (boxes up to the density target),
//! `connectivity` (the path test's free components) and `placement` (start and goal).

mod connectivity;
mod geometry;
mod obstacles;
mod placement;

use std::path::Path;
use std::sync::Arc;

use rand::RngExt;
use serde::{Deserialize, Serialize};

pub use geometry::union_area;

use self::connectivity::{PathGrid, half_width};
use self::geometry::round_milli;
use self::obstacles::place_obstacles;
use self::placement::StatePlacer;
use super::{CollisionWorld, Environment, Problem};
use crate::error::InputError;
use crate::files::{read_text, write_atomic};
use crate::robot::Robot;
use crate::seed::rng_for;

/// How random instances are drawn. Ranges are `[min, max]`, sampled uniformly per instance.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct InstanceParams {
    /// Map width W (m); default [5, 10] as in the paper. At most 100 m (the path test's grid).
    pub width_range: [f64; 2],
    /// Map height H (m); default [5, 10].
    pub height_range: [f64; 2],
    /// Target obstacle density, union area / map area; default [0.1, 0.4], below 0.9.
    pub density_range: [f64; 2],
    /// Side length (m) of a box, drawn per side; default [0.3, 1.5]: from a little above the
    /// robots' width (0.25 m) to about three robot lengths, so that maps have both clutter and
    /// walls. At least 0.05 m. Boxes are clipped to the map, and the last box may be shrunk to
    /// land on the density target, so a stored box can be smaller than the minimum.
    pub obstacle_size_range: [f64; 2],
    /// Smallest start–goal distance (m); None: half the smaller side of each map.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub min_separation: Option<f64>,
    /// Smallest signed distance (m) between the robot at the start or goal and any obstacle;
    /// default 0.1.
    pub clearance: f64,
}

impl Default for InstanceParams {
    fn default() -> Self {
        InstanceParams {
            width_range: [5.0, 10.0],
            height_range: [5.0, 10.0],
            density_range: [0.1, 0.4],
            obstacle_size_range: [0.3, 1.5],
            min_separation: None,
            clearance: 0.1,
        }
    }
}

/// Largest map side (m): the path test's grid has `MAX_SIDE / connectivity::GRID_CELL` cells per
/// side at most.
const MAX_SIDE: f64 = 100.0;
/// Smallest map side (m): room for a robot at two separated places.
const MIN_SIDE: f64 = 1.0;
/// Smallest obstacle side (m) that may be asked for.
const MIN_OBSTACLE_SIDE: f64 = 0.05;
/// Density targets must stay below this: denser maps leave no room for a path.
const MAX_DENSITY: f64 = 0.9;

impl InstanceParams {
    /// Checks the ranges (ordered, finite, in their allowed intervals); errors name `file` and
    /// the field.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        self.check(file, "")
    }

    /// `validate` with `prefix` before every field name (for params nested in a file, e.g.
    /// `instances.` in a dataset config).
    pub fn check(&self, file: &str, prefix: &str) -> Result<(), InputError> {
        let bad = |field: &str, message: String| {
            Err(InputError::field(file, format!("{prefix}{field}"), message))
        };
        // (field, range, smallest min, largest max, whether the max itself is allowed)
        let ranges = [
            ("width_range", self.width_range, MIN_SIDE, MAX_SIDE, true),
            ("height_range", self.height_range, MIN_SIDE, MAX_SIDE, true),
            ("density_range", self.density_range, 0.0, MAX_DENSITY, false),
            (
                "obstacle_size_range",
                self.obstacle_size_range,
                MIN_OBSTACLE_SIDE,
                f64::MAX,
                true,
            ),
        ];
        for (field, [lo, hi], min, max, max_allowed) in ranges {
            if !(lo.is_finite() && hi.is_finite() && lo <= hi) {
                return bad(
                    field,
                    format!(
                        "must be two finite numbers [min, max] with min ≤ max, got [{lo}, {hi}]"
                    ),
                );
            }
            if lo < min {
                return bad(field, format!("min must be at least {min}, got {lo}"));
            }
            if hi > max || (hi == max && !max_allowed) {
                let relation = if max_allowed { "at most" } else { "below" };
                return bad(field, format!("max must be {relation} {max}, got {hi}"));
            }
        }
        if let Some(m) = self.min_separation {
            let diagonal = self.width_range[0].hypot(self.height_range[0]);
            if !(m.is_finite() && m >= 0.0) {
                return bad(
                    "min_separation",
                    format!("must be a distance ≥ 0 m, got {m}"),
                );
            }
            if m >= diagonal {
                return bad(
                    "min_separation",
                    format!("{m} m does not fit in the smallest map (diagonal {diagonal:.3} m)"),
                );
            }
        }
        if !(self.clearance.is_finite() && self.clearance >= 0.0) {
            return bad(
                "clearance",
                format!("must be a distance ≥ 0 m, got {}", self.clearance),
            );
        }
        Ok(())
    }
}

/// How an instance was made: the `generation:` map of its file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GenerationInfo {
    /// The `--seed` of the run.
    pub seed: u64,
    /// The instance's index: its RNG stream under `seed`.
    pub index: u64,
    /// Map width W (m); the map spans (0, 0) to (W, H).
    pub width: f64,
    /// Map height H (m).
    pub height: f64,
    /// The density that was aimed at.
    pub target_density: f64,
    /// The achieved density: exact union area of the obstacles over W·H.
    pub density: f64,
    /// Number of boxes.
    pub obstacle_count: usize,
    /// Distance (m) between the start and goal positions.
    pub separation: f64,
    /// The parameters the instance was drawn with.
    pub params: InstanceParams,
}

/// A random problem with how it was generated.
#[derive(Debug, Clone)]
pub struct Instance {
    /// The problem, as `Problem::load` reads it back from the file.
    pub problem: Problem,
    /// The generation parameters and achieved features.
    pub generation: GenerationInfo,
}

/// Why no instance could be generated.
#[derive(Debug, thiserror::Error)]
pub enum InstanceError {
    /// The parameters are invalid.
    #[error(transparent)]
    Params(#[from] InputError),
    /// Every map drawn was rejected (see `reason` for the last rejection).
    #[error(
        "seed {seed}, index {index}: no valid instance in {maps} maps; the last one failed because {reason}"
    )]
    Exhausted {
        /// The seed.
        seed: u64,
        /// The instance index.
        index: u64,
        /// How many maps were drawn.
        maps: usize,
        /// Why the last map was rejected.
        reason: String,
    },
}

/// Maps drawn per instance before giving up.
const MAX_MAPS: usize = 20;

/// Generates instance `index` under `seed` for `robot`: the map, obstacles, start and goal.
///
/// A map whose obstacles leave no start–goal pair (free with `params.clearance`, inside the map,
/// `min_separation` apart and connected on the path-test grid) is rejected and the next map is
/// drawn from the same RNG; after `MAX_MAPS` maps the error says why the last one failed.
pub fn generate_instance(
    robot: Arc<dyn Robot>,
    params: &InstanceParams,
    seed: u64,
    index: u64,
) -> Result<Instance, InstanceError> {
    params.validate("instance parameters")?;
    let mut rng = rng_for(seed, index);
    let half_width = half_width(robot.as_ref());
    let mut reason = String::new();
    for _ in 0..MAX_MAPS {
        let width = round_milli(rng.random_range(params.width_range[0]..=params.width_range[1]));
        let height = round_milli(rng.random_range(params.height_range[0]..=params.height_range[1]));
        let drawn = rng.random_range(params.density_range[0]..=params.density_range[1]);
        let target = (drawn * 1e4).round() / 1e4;
        let obstacles = match place_obstacles(
            &mut rng,
            [width, height],
            target,
            params.obstacle_size_range,
        ) {
            Ok(obstacles) => obstacles,
            Err(why) => {
                reason = why;
                continue;
            }
        };
        let environment = Environment {
            min: [0.0, 0.0],
            max: [width, height],
            obstacles,
        };
        let world = Arc::new(CollisionWorld::new(&environment.obstacles));
        let grid = PathGrid::new(&environment, half_width);
        let min_separation = params.min_separation.unwrap_or(0.5 * width.min(height));
        let placer = StatePlacer {
            robot: robot.as_ref(),
            environment: &environment,
            world: &world,
            grid: &grid,
            clearance: params.clearance,
        };
        match placer.start_and_goal(&mut rng, min_separation) {
            Ok((start, goal)) => {
                let density = union_area(&environment.obstacles, [0.0; 2], [width, height])
                    / (width * height);
                let separation = (start[0] - goal[0]).hypot(start[1] - goal[1]);
                let generation = GenerationInfo {
                    seed,
                    index,
                    width,
                    height,
                    target_density: target,
                    density,
                    obstacle_count: environment.obstacles.len(),
                    separation,
                    params: params.clone(),
                };
                let problem = Problem::with_world(
                    Some(format!("random_{}_{seed}_{index:04}", robot.name())),
                    environment,
                    world,
                    robot,
                    start,
                    goal,
                );
                return Ok(Instance {
                    problem,
                    generation,
                });
            }
            Err(why) => reason = why,
        }
    }
    Err(InstanceError::Exhausted {
        seed,
        index,
        maps: MAX_MAPS,
        reason,
    })
}

#[derive(Serialize)]
struct GenerationSection<'a> {
    generation: &'a GenerationInfo,
}

impl Instance {
    /// The instance file: dynobench problem YAML (vectors in flow style) followed by the
    /// top-level `generation:` map, which `Problem::load` ignores.
    pub fn to_yaml(&self) -> String {
        let mut out = self.problem.to_yaml();
        let section = GenerationSection {
            generation: &self.generation,
        };
        out.push_str(
            &serde_yaml_ng::to_string(&section).expect("plain numbers and ranges always serialize"),
        );
        out
    }

    /// Writes the instance file atomically.
    pub fn save(&self, path: &Path) -> Result<(), InputError> {
        write_atomic(path, self.to_yaml().as_bytes())
    }

    /// Reads an instance file: the problem (validated as by `Problem::load`) and its
    /// `generation:` map, which must be present and well-formed.
    pub fn load(path: &Path) -> Result<Instance, InputError> {
        let file = path.display().to_string();
        let text = read_text(path)?;
        let problem = Problem::from_yaml(&text, &file)?;
        let value: serde_yaml_ng::Value =
            serde_yaml_ng::from_str(&text).map_err(|e| InputError::Syntax {
                file: file.clone(),
                message: e.to_string(),
            })?;
        let section = value.get("generation").cloned().ok_or_else(|| {
            InputError::field(
                &file,
                "generation",
                "missing: not a generated instance (see `dbtrain instances`)",
            )
        })?;
        let generation: GenerationInfo = serde_yaml_ng::from_value(section)
            .map_err(|e| InputError::field(&file, "generation", e.to_string()))?;
        generation.params.check(&file, "generation.params.")?;
        Ok(Instance {
            problem,
            generation,
        })
    }
}

/// Hand-made boxes and maps for the unit tests of the generator's steps.
#[cfg(test)]
mod test_maps {
    use crate::problem::{Environment, Obstacle};

    /// The box with corners (x0, y0) and (x1, y1).
    pub(super) fn rect(x0: f64, y0: f64, x1: f64, y1: f64) -> Obstacle {
        Obstacle {
            center: [0.5 * (x0 + x1), 0.5 * (y0 + y1)],
            size: [x1 - x0, y1 - y0],
        }
    }

    /// A 6 m × 3 m map with boxes given by their corners `[x0, y0, x1, y1]`.
    pub(super) fn map(boxes: &[[f64; 4]]) -> Environment {
        Environment {
            min: [0.0; 2],
            max: [6.0, 3.0],
            obstacles: boxes
                .iter()
                .map(|&[x0, y0, x1, y1]| rect(x0, y0, x1, y1))
                .collect(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::robot_by_name;

    #[test]
    fn validation_names_the_field_under_its_prefix() {
        let message = |params: InstanceParams| params.check("f.toml", "instances.").unwrap_err();
        let reversed = InstanceParams {
            width_range: [6.0, 5.0],
            ..Default::default()
        };
        assert_eq!(
            message(reversed).to_string(),
            "f.toml: instances.width_range: must be two finite numbers [min, max] with min ≤ max, \
             got [6, 5]"
        );
        // The density's maximum is excluded, the side's included.
        let dense = InstanceParams {
            density_range: [0.5, MAX_DENSITY],
            ..Default::default()
        };
        assert!(
            message(dense)
                .to_string()
                .contains("density_range: max must be below")
        );
        let widest = InstanceParams {
            width_range: [MAX_SIDE, MAX_SIDE],
            ..Default::default()
        };
        assert!(widest.validate("f.toml").is_ok());
        let far = InstanceParams {
            min_separation: Some(7.1),
            ..Default::default()
        };
        assert!(
            message(far)
                .to_string()
                .contains("does not fit in the smallest map")
        );
        let negative = InstanceParams {
            clearance: -0.1,
            ..Default::default()
        };
        assert!(
            message(negative)
                .to_string()
                .contains("instances.clearance")
        );
    }

    #[test]
    fn the_generation_info_describes_the_instance() {
        let robot: Arc<dyn Robot> = Arc::from(robot_by_name("unicycle1_v0").unwrap());
        let params = InstanceParams::default();
        let instance = generate_instance(robot.clone(), &params, 2, 3).unwrap();
        let (p, g) = (&instance.problem, &instance.generation);
        assert_eq!((g.seed, g.index), (2, 3));
        assert_eq!(p.name.as_deref(), Some("random_unicycle1_v0_2_0003"));
        assert_eq!(p.environment().min, [0.0, 0.0]);
        assert_eq!(p.environment().max, [g.width, g.height]);
        assert_eq!(g.obstacle_count, p.environment().obstacles.len());
        let area = union_area(&p.environment().obstacles, [0.0; 2], [g.width, g.height]);
        assert_eq!(g.density, area / (g.width * g.height));
        assert_eq!(g.target_density, (g.target_density * 1e4).round() / 1e4);
        assert_eq!(
            g.separation,
            (p.start[0] - p.goal[0]).hypot(p.start[1] - p.goal[1])
        );
        assert!(g.separation >= 0.5 * g.width.min(g.height));
        assert_eq!(g.params, params);
        // The same parameters, seed and index give the same file.
        let again = generate_instance(robot, &params, 2, 3).unwrap();
        assert_eq!(again.to_yaml(), instance.to_yaml());
    }
}
