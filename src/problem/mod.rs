//! Problems (dynobench YAML): the environment, the robot with its start and goal, validation, and
//! the collision world built from the obstacles.

mod box_distance;
mod collision;
pub(crate) mod grid;
mod instances;
mod solution;

use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use serde::Deserialize;

pub use collision::{CollisionWorld, SignedDistance};
pub use instances::{
    GenerationInfo, Instance, InstanceError, InstanceParams, generate_instance, union_area,
};
pub use solution::{AnytimeSolution, Solution};

use crate::error::InputError;
use crate::files::read_text;
use crate::robot::{Robot, robot_by_name};

/// An axis-aligned box obstacle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre (m).
    pub center: [f64; 2],
    /// FULL side lengths (m), as dynobench stores them.
    pub size: [f64; 2],
}

/// The map: position bounds and box obstacles. The bounds are not obstacles.
#[derive(Debug, Clone, PartialEq)]
pub struct Environment {
    /// Lower position bound (m).
    pub min: [f64; 2],
    /// Upper position bound (m).
    pub max: [f64; 2],
    /// Axis-aligned box obstacles.
    pub obstacles: Vec<Obstacle>,
}

/// A single-robot motion planning problem, and the space it is planned in (OMPL's
/// `SpaceInformation`): the robot, the map and the map's collision world, built once when the
/// problem is made and shared by search, optimizer and `check`.
#[derive(Debug, Clone)]
pub struct Problem {
    /// Optional name from the file.
    pub name: Option<String>,
    /// The map (fixed once the problem is made: the collision world is built from it).
    environment: Environment,
    /// The collision world of the map's obstacles.
    world: Arc<CollisionWorld>,
    /// The robot model named by `robots[0].type`.
    pub robot: Arc<dyn Robot>,
    /// Start state.
    pub start: Vec<f64>,
    /// Goal state.
    pub goal: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(rename = "obstacle", deny_unknown_fields)]
struct RawObstacle {
    #[serde(rename = "type")]
    kind: String,
    center: Vec<f64>,
    size: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(rename = "environment", deny_unknown_fields)]
struct RawEnvironment {
    min: Vec<f64>,
    max: Vec<f64>,
    #[serde(default)]
    obstacles: Vec<RawObstacle>,
}

#[derive(Debug, Deserialize)]
#[serde(rename = "robot", deny_unknown_fields)]
struct RawRobot {
    #[serde(rename = "type")]
    kind: String,
    start: Vec<f64>,
    goal: Vec<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(rename = "problem")]
struct RawProblem {
    #[serde(default)]
    name: Option<String>,
    environment: RawEnvironment,
    robots: Vec<RawRobot>,
}

/// Checks that `values` has `len` finite numbers; the error names `field` of `file`.
pub fn finite_vector(
    file: &str,
    field: &str,
    values: &[f64],
    len: usize,
) -> Result<(), InputError> {
    if values.len() != len {
        return Err(InputError::field(
            file,
            field,
            format!("expected {len} values, got {}", values.len()),
        ));
    }
    if let Some(i) = values.iter().position(|v| !v.is_finite()) {
        return Err(InputError::field(
            file,
            format!("{field}[{i}]"),
            format!("must be a finite number, got {}", values[i]),
        ));
    }
    Ok(())
}

fn pair(file: &str, field: &str, values: &[f64]) -> Result<[f64; 2], InputError> {
    finite_vector(file, field, values, 2)?;
    Ok([values[0], values[1]])
}

impl Problem {
    /// The problem of `robot` from `start` to `goal` on the map `environment`, with its
    /// collision world built (not validated: `from_yaml` checks a file's problem).
    pub fn new(
        name: Option<String>,
        environment: Environment,
        robot: Arc<dyn Robot>,
        start: Vec<f64>,
        goal: Vec<f64>,
    ) -> Problem {
        let world = Arc::new(CollisionWorld::new(&environment.obstacles));
        Problem::with_world(name, environment, world, robot, start, goal)
    }

    /// `new` with the collision world of `environment` already built (random instances build
    /// it to place the start and goal).
    pub(crate) fn with_world(
        name: Option<String>,
        environment: Environment,
        world: Arc<CollisionWorld>,
        robot: Arc<dyn Robot>,
        start: Vec<f64>,
        goal: Vec<f64>,
    ) -> Problem {
        Problem {
            name,
            environment,
            world,
            robot,
            start,
            goal,
        }
    }

    /// Reads and validates a problem file.
    pub fn load(path: &Path) -> Result<Problem, InputError> {
        Problem::from_yaml(&read_text(path)?, &path.display().to_string())
    }

    /// Parses and validates problem YAML; `file` names the source in errors.
    pub fn from_yaml(text: &str, file: &str) -> Result<Problem, InputError> {
        let raw: RawProblem = serde_yaml_ng::from_str(text).map_err(|e| InputError::Syntax {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        let env = &raw.environment;
        let min = pair(file, "environment.min", &env.min)?;
        let max = pair(file, "environment.max", &env.max)?;
        if max[0] <= min[0] || max[1] <= min[1] {
            return Err(InputError::field(
                file,
                "environment.max",
                format!("must exceed environment.min {min:?} in both axes, got {max:?}"),
            ));
        }
        let mut obstacles = Vec::with_capacity(env.obstacles.len());
        for (i, o) in env.obstacles.iter().enumerate() {
            let field = format!("environment.obstacles[{i}]");
            if o.kind != "box" {
                return Err(InputError::field(
                    file,
                    format!("{field}.type"),
                    format!("only 'box' obstacles are supported, got '{}'", o.kind),
                ));
            }
            let center = pair(file, &format!("{field}.center"), &o.center)?;
            let size = pair(file, &format!("{field}.size"), &o.size)?;
            if size.iter().any(|&s| s <= 0.0) {
                return Err(InputError::field(
                    file,
                    format!("{field}.size"),
                    format!("side lengths must be positive, got {size:?}"),
                ));
            }
            obstacles.push(Obstacle { center, size });
        }
        let robot = match raw.robots.as_slice() {
            [robot] => robot,
            [] => return Err(InputError::field(file, "robots", "no robot given")),
            _ => {
                return Err(InputError::field(
                    file,
                    "robots",
                    format!(
                        "only single-robot problems are supported, got {}",
                        raw.robots.len()
                    ),
                ));
            }
        };
        let model = robot_by_name(&robot.kind)
            .map_err(|e| InputError::field(file, "robots[0].type", e.to_string()))?;
        let problem = Problem::new(
            raw.name.clone(),
            Environment {
                min,
                max,
                obstacles,
            },
            Arc::from(model),
            robot.start.clone(),
            robot.goal.clone(),
        );
        for (field, state) in [
            ("robots[0].start", &problem.start),
            ("robots[0].goal", &problem.goal),
        ] {
            problem.validate_state(file, field, state)?;
        }
        Ok(problem)
    }

    /// Checks that a start or goal state has the right length, is finite, in bounds and free.
    fn validate_state(&self, file: &str, field: &str, state: &[f64]) -> Result<(), InputError> {
        let robot = self.robot.as_ref();
        finite_vector(file, field, state, robot.nx()).map_err(|e| {
            e.map_field(|field, message| {
                let names = robot.state_names().join(", ");
                (field, format!("{message} ({}: {names})", robot.name()))
            })
        })?;
        let outside = self.state_violation(state);
        if outside > 0.0 {
            return Err(InputError::field(
                file,
                field,
                format!("state {state:?} is outside the bounds by {outside:.3}"),
            ));
        }
        let sd = self.world.signed_distance(robot, state);
        if sd.distance < 0.0 {
            return Err(InputError::field(
                file,
                field,
                format!(
                    "state {state:?} is in collision with obstacle {} (penetration {:.3} m)",
                    sd.obstacle.unwrap_or(0),
                    -sd.distance
                ),
            ));
        }
        Ok(())
    }

    /// The map.
    pub fn environment(&self) -> &Environment {
        &self.environment
    }

    /// The collision world of the map's obstacles.
    pub fn world(&self) -> &CollisionWorld {
        &self.world
    }

    /// How far `x` is outside the map (position) or the robot's own state bounds (0 inside).
    pub fn state_violation(&self, x: &[f64]) -> f64 {
        let env = &self.environment;
        let position = crate::robot::bound_violation(&x[..2], &env.min, &env.max);
        position.max(self.robot.state_violation(x))
    }

    /// The problem as dynobench YAML.
    pub fn to_yaml(&self) -> String {
        let mut out = String::new();
        if let Some(name) = &self.name {
            let _ = writeln!(out, "name: {name}");
        }
        let env = &self.environment;
        let _ = writeln!(out, "environment:");
        let _ = writeln!(out, "  min: {}", flow_vector(&env.min));
        let _ = writeln!(out, "  max: {}", flow_vector(&env.max));
        if env.obstacles.is_empty() {
            let _ = writeln!(out, "  obstacles: []");
        } else {
            let _ = writeln!(out, "  obstacles:");
        }
        for o in &env.obstacles {
            let _ = writeln!(out, "    - type: box");
            let _ = writeln!(out, "      center: {}", flow_vector(&o.center));
            let _ = writeln!(out, "      size: {}", flow_vector(&o.size));
        }
        let _ = writeln!(out, "robots:");
        let _ = writeln!(out, "  - type: {}", self.robot.name());
        let _ = writeln!(out, "    start: {}", flow_vector(&self.start));
        let _ = writeln!(out, "    goal: {}", flow_vector(&self.goal));
        out
    }
}

/// A vector in YAML flow style, `[1.0, 2.5]`, with every digit Rust needs to read it back exactly.
pub(crate) fn flow_vector(v: &[f64]) -> String {
    let items: Vec<String> = v.iter().map(|x| format!("{x:?}")).collect();
    format!("[{}]", items.join(", "))
}

/// The file of random instance `index` in the folder `out`: four digits at least, so that
/// listings sort (`instances` and `dataset` write them, `bench` too).
pub fn instance_path(out: &Path, index: u64) -> std::path::PathBuf {
    out.join(format!("{index:04}.yaml"))
}
