//! What the models see of a robot and a problem: the sample vector (the window's start-state
//! features and its actions), the condition vector (a configurable subset of the dataset's
//! conditions), and the decoding of a sample into a primitive that satisfies the dynamics.

use serde::{Deserialize, Serialize};

use crate::dataset::{DatasetRow, decode_features, feature_len, state_features};
use crate::primitive::Primitive;
use crate::problem::{Problem, union_area};
use crate::robot::{MAX_NX, Robot};

/// One group of condition features. Which groups a model uses is part of its config, so an
/// ablation is a config change.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// Best cost on the instance / the solution's cost (1 when sampling: ask for the best).
    RelCost,
    /// Position of the window in its solution, in [0, 1] (spread over [0, 1] when sampling).
    RelLoc,
    /// Map width (m).
    Width,
    /// Map height (m).
    Height,
    /// Obstacle density.
    Density,
    /// Features of the problem's start state.
    Start,
    /// Features of the problem's goal state.
    Goal,
}

/// The paper's condition set: all of them.
pub const PAPER_CONDITIONS: [Condition; 7] = [
    Condition::RelCost,
    Condition::RelLoc,
    Condition::Width,
    Condition::Height,
    Condition::Density,
    Condition::Start,
    Condition::Goal,
];

impl Condition {
    /// The name configs use for it (`rel_cost`, `start`, …).
    pub fn name(self) -> &'static str {
        match self {
            Condition::RelCost => "rel_cost",
            Condition::RelLoc => "rel_loc",
            Condition::Width => "width",
            Condition::Height => "height",
            Condition::Density => "density",
            Condition::Start => "start",
            Condition::Goal => "goal",
        }
    }

    /// A condition set for tables: the names joined by `+`, or `none` (unconditional models).
    pub fn set_name(conditions: &[Condition]) -> String {
        if conditions.is_empty() {
            return "none".to_string();
        }
        let names: Vec<&str> = conditions.iter().map(|c| c.name()).collect();
        names.join("+")
    }
}

/// Length of the condition vector for `robot` and `conditions`.
pub fn condition_len(robot: &dyn Robot, conditions: &[Condition]) -> usize {
    conditions
        .iter()
        .map(|c| match c {
            Condition::Start | Condition::Goal => feature_len(robot),
            _ => 1,
        })
        .sum()
}

/// Length of the sample vector of a window of `length` actions.
pub fn sample_len(robot: &dyn Robot, length: usize) -> usize {
    feature_len(robot) + length * robot.nu()
}

/// The problem-level values a condition vector is built from.
#[derive(Debug, Clone, PartialEq)]
pub struct ConditionValues<'a> {
    /// rel_cost.
    pub rel_cost: f64,
    /// rel_loc.
    pub rel_loc: f64,
    /// Map width (m).
    pub width: f64,
    /// Map height (m).
    pub height: f64,
    /// Obstacle density.
    pub density: f64,
    /// Start-state features.
    pub start: &'a [f64],
    /// Goal-state features.
    pub goal: &'a [f64],
}

impl ConditionValues<'_> {
    /// The condition vector of these values.
    pub fn vector(&self, conditions: &[Condition]) -> Vec<f32> {
        let mut out = Vec::new();
        for c in conditions {
            match c {
                Condition::RelCost => out.push(self.rel_cost as f32),
                Condition::RelLoc => out.push(self.rel_loc as f32),
                Condition::Width => out.push(self.width as f32),
                Condition::Height => out.push(self.height as f32),
                Condition::Density => out.push(self.density as f32),
                Condition::Start => out.extend(self.start.iter().map(|&v| v as f32)),
                Condition::Goal => out.extend(self.goal.iter().map(|&v| v as f32)),
            }
        }
        out
    }
}

/// The conditions of a dataset row.
pub fn row_condition(row: &DatasetRow, conditions: &[Condition]) -> Vec<f32> {
    ConditionValues {
        rel_cost: row.rel_cost,
        rel_loc: row.rel_loc,
        width: row.width,
        height: row.height,
        density: row.density,
        start: &row.instance_start,
        goal: &row.instance_goal,
    }
    .vector(conditions)
}

/// The sample vector of a dataset row: start features, then the actions.
pub fn row_sample(row: &DatasetRow) -> Vec<f32> {
    row.start
        .iter()
        .chain(&row.actions)
        .map(|&v| v as f32)
        .collect()
}

/// Features of a problem for conditioning: (width, height, density, start, goal features).
pub struct ProblemFeatures {
    /// Map width (m).
    pub width: f64,
    /// Map height (m).
    pub height: f64,
    /// Obstacle density: union area of the boxes in the map / map area.
    pub density: f64,
    /// Start-state features.
    pub start: Vec<f64>,
    /// Goal-state features.
    pub goal: Vec<f64>,
}

impl ProblemFeatures {
    /// The features of `problem`, computed as the dataset computes them.
    pub fn of(problem: &Problem) -> ProblemFeatures {
        let env = &problem.environment();
        let (width, height) = (env.max[0] - env.min[0], env.max[1] - env.min[1]);
        let density = union_area(&env.obstacles, env.min, env.max) / (width * height);
        let robot = problem.robot.as_ref();
        let (mut start, mut goal) = (Vec::new(), Vec::new());
        state_features(robot, &problem.start, &mut start);
        state_features(robot, &problem.goal, &mut goal);
        ProblemFeatures {
            width,
            height,
            density,
            start,
            goal,
        }
    }

    /// The condition values asking for a window at `rel_loc` of a best-cost solution.
    pub fn values(&self, rel_loc: f64) -> ConditionValues<'_> {
        ConditionValues {
            rel_cost: 1.0,
            rel_loc,
            width: self.width,
            height: self.height,
            density: self.density,
            start: &self.start,
            goal: &self.goal,
        }
    }
}

/// Decodes a sample into a primitive: the start from its features (angles by atan2, other
/// components clamped to their bounds, position 0), the actions clipped to the control bounds,
/// the states rolled out with `step` — so the dynamics and control bounds hold by construction.
/// None when the rollout leaves the state bounds (e.g. the car's articulation limit).
pub fn decode_sample(robot: &dyn Robot, sample: &[f32], length: usize) -> Option<Primitive> {
    let (nx, nu) = (robot.nx(), robot.nu());
    let features: Vec<f64> = sample[..feature_len(robot)]
        .iter()
        .map(|&v| f64::from(v))
        .collect();
    let mut start = [0.0; MAX_NX];
    decode_features(robot, &features, &mut start[..nx]);
    let (x_lb, x_ub) = robot.state_bounds();
    for i in 2..nx {
        if !robot.angle_indices().contains(&i) {
            start[i] = start[i].clamp(x_lb[i], x_ub[i]);
        }
    }
    let (u_lb, u_ub) = robot.control_bounds();
    let actions: Vec<f64> = sample[feature_len(robot)..feature_len(robot) + length * nu]
        .iter()
        .enumerate()
        .map(|(i, &v)| f64::from(v).clamp(u_lb[i % nu], u_ub[i % nu]))
        .collect();
    let mut states = vec![0.0; (length + 1) * nx];
    states[..nx].copy_from_slice(&start[..nx]);
    let primitive = Primitive::new(nx, nu, states, actions).rolled_out(robot);
    let inside = (0..=length).all(|k| robot.state_violation(primitive.state(k)) <= 0.0);
    let finite = features.iter().all(|v| v.is_finite()) && sample.iter().all(|v| v.is_finite());
    (inside && finite).then_some(primitive)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::robot::robot_by_name;
    use crate::seed::rng_for;
    use rand::RngExt;

    #[test]
    fn condition_names_are_the_config_names() {
        for c in PAPER_CONDITIONS {
            assert_eq!(serde_json::to_value(c).unwrap(), c.name());
        }
        assert_eq!(Condition::set_name(&[]), "none");
        assert_eq!(
            Condition::set_name(&[Condition::RelCost, Condition::Goal]),
            "rel_cost+goal"
        );
    }

    #[test]
    fn any_sample_decodes_to_an_exact_canonical_primitive_within_bounds() {
        let mut rng = rng_for(5, 0);
        for name in crate::robot::robot_names() {
            let robot = robot_by_name(name).unwrap();
            let mut decoded = 0;
            for _ in 0..200 {
                let length = rng.random_range(1..=20);
                let sample: Vec<f32> = (0..sample_len(robot.as_ref(), length))
                    .map(|_| rng.random_range(-2.0..2.0))
                    .collect();
                let Some(p) = decode_sample(robot.as_ref(), &sample, length) else {
                    continue;
                };
                decoded += 1;
                assert_eq!(p.len(), length);
                assert_eq!((p.start()[0], p.start()[1]), (0.0, 0.0));
                assert!(p.dynamics_error(robot.as_ref()) <= 1e-12);
                for k in 0..length {
                    assert_eq!(robot.control_violation(p.action(k)), 0.0);
                }
                for k in 0..=length {
                    assert_eq!(robot.state_violation(p.state(k)), 0.0);
                }
            }
            assert!(
                decoded > 20,
                "{name}: most random samples decode ({decoded})"
            );
        }
    }
}
