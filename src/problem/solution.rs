//! Solution files (dynobench YAML): a trajectory with its cost and an optional anytime list.

use std::fmt::Write as _;
use std::path::Path;

use serde::{Deserialize, Deserializer};

use super::finite_vector;
use crate::error::InputError;
use crate::files::{read_text, write_atomic};
use crate::robot::Robot;

/// One entry of a planner's anytime list: a solution reported `time_s` after the loop started.
#[derive(Debug, Clone, PartialEq, Deserialize)]
pub struct AnytimeSolution {
    /// Wall time since the start of the planning loop (s).
    pub time_s: f64,
    /// Cost (s) = number of actions × dt.
    pub cost: f64,
    /// Discontinuity bound δ of the search that produced it.
    #[serde(default)]
    pub delta: Option<f64>,
    /// States x₀..x_K.
    pub states: Vec<Vec<f64>>,
    /// Controls u₀..u_{K−1}.
    pub actions: Vec<Vec<f64>>,
}

/// A trajectory: `states` x₀..x_K and `actions` u₀..u_{K−1}, plus what the planner knew about it.
#[derive(Debug, Clone, PartialEq, Default, Deserialize)]
pub struct Solution {
    /// Cost (s) as claimed by the writer; `check` recomputes it.
    #[serde(default)]
    pub cost: Option<f64>,
    /// Feasibility as claimed by the writer (dynobench writes 0/1).
    #[serde(default, deserialize_with = "bool_or_int")]
    pub feasible: Option<bool>,
    /// States x₀..x_K.
    #[serde(default)]
    pub states: Vec<Vec<f64>>,
    /// Controls u₀..u_{K−1}.
    #[serde(default)]
    pub actions: Vec<Vec<f64>>,
    /// Discontinuity bound δ of a search result (its jumps are at most this).
    #[serde(default)]
    pub delta: Option<f64>,
    /// Wall time (s) at which this solution was found.
    #[serde(default)]
    pub time_s: Option<f64>,
    /// Anytime list of every reported solution, in the order found.
    #[serde(default)]
    pub solutions: Vec<AnytimeSolution>,
}

fn bool_or_int<'de, D: Deserializer<'de>>(d: D) -> Result<Option<bool>, D::Error> {
    #[derive(Deserialize)]
    #[serde(untagged)]
    enum Flag {
        Bool(bool),
        Int(i64),
    }
    Ok(Option::<Flag>::deserialize(d)?.map(|f| match f {
        Flag::Bool(b) => b,
        Flag::Int(i) => i != 0,
    }))
}

fn write_vectors(out: &mut String, key: &str, rows: &[Vec<f64>], indent: &str) {
    if rows.is_empty() {
        let _ = writeln!(out, "{indent}{key}: []");
        return;
    }
    let _ = writeln!(out, "{indent}{key}:");
    for row in rows {
        let _ = writeln!(out, "{indent}  - {}", super::flow_vector(row));
    }
}

impl Solution {
    /// Reads a solution file and checks its shape against the robot: at least one state, every
    /// state and control of the right length and finite, one action fewer than states.
    pub fn load(path: &Path, robot: &dyn Robot) -> Result<Solution, InputError> {
        Solution::from_yaml(&read_text(path)?, &path.display().to_string(), robot)
    }

    /// Parses solution YAML; `file` names the source in errors.
    pub fn from_yaml(text: &str, file: &str, robot: &dyn Robot) -> Result<Solution, InputError> {
        let solution: Solution = serde_yaml_ng::from_str(text).map_err(|e| InputError::Syntax {
            file: file.to_string(),
            message: e.to_string(),
        })?;
        validate_trajectory(file, "", &solution.states, &solution.actions, robot)?;
        for (i, s) in solution.solutions.iter().enumerate() {
            validate_trajectory(
                file,
                &format!("solutions[{i}]."),
                &s.states,
                &s.actions,
                robot,
            )?;
        }
        Ok(solution)
    }

    /// The solution as YAML, vectors in flow style (one state per line).
    pub fn to_yaml(&self) -> String {
        let mut out = String::new();
        if let Some(cost) = self.cost {
            let _ = writeln!(out, "cost: {cost:?}");
        }
        if let Some(feasible) = self.feasible {
            let _ = writeln!(out, "feasible: {feasible}");
        }
        if let Some(delta) = self.delta {
            let _ = writeln!(out, "delta: {delta:?}");
        }
        if let Some(time_s) = self.time_s {
            let _ = writeln!(out, "time_s: {time_s:?}");
        }
        write_vectors(&mut out, "states", &self.states, "");
        write_vectors(&mut out, "actions", &self.actions, "");
        if !self.solutions.is_empty() {
            let _ = writeln!(out, "solutions:");
            for s in &self.solutions {
                let _ = writeln!(out, "  - time_s: {:?}", s.time_s);
                let _ = writeln!(out, "    cost: {:?}", s.cost);
                if let Some(delta) = s.delta {
                    let _ = writeln!(out, "    delta: {delta:?}");
                }
                write_vectors(&mut out, "states", &s.states, "    ");
                write_vectors(&mut out, "actions", &s.actions, "    ");
            }
        }
        out
    }

    /// Writes the solution atomically.
    pub fn save(&self, path: &Path) -> Result<(), InputError> {
        write_atomic(path, self.to_yaml().as_bytes())
    }
}

fn validate_trajectory(
    file: &str,
    prefix: &str,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    robot: &dyn Robot,
) -> Result<(), InputError> {
    if states.is_empty() {
        return Err(InputError::field(
            file,
            format!("{prefix}states"),
            "empty trajectory: at least one state is needed",
        ));
    }
    for (k, x) in states.iter().enumerate() {
        finite_vector(file, &format!("{prefix}states[{k}]"), x, robot.nx())?;
    }
    for (k, u) in actions.iter().enumerate() {
        finite_vector(file, &format!("{prefix}actions[{k}]"), u, robot.nu())?;
    }
    if actions.len() + 1 != states.len() {
        return Err(InputError::field(
            file,
            format!("{prefix}actions"),
            format!(
                "expected {} actions for {} states, got {}",
                states.len() - 1,
                states.len(),
                actions.len()
            ),
        ));
    }
    Ok(())
}
