//! One trial: the planner run once on one problem with one arm's primitives, every solution it
//! reports judged again by `check`. The bench's tables and the training's validation score are
//! both made of trials, so both plan "an arm on a set of problems" the same way.

use serde::{Deserialize, Serialize};

use crate::check::{CheckOptions, check_trajectory};
use crate::planner::{PlannerParams, PrimitiveSource, plan};
use crate::problem::Problem;

/// Which primitives a trial planned with.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Arm {
    /// A random rollout library (coverage order).
    Baseline,
    /// Primitives sampled from the run's diffusion models for the problem.
    Model,
}

impl Arm {
    /// The arm's name in tables and files.
    pub fn name(self) -> &'static str {
        match self {
            Arm::Baseline => "baseline",
            Arm::Model => "model",
        }
    }
}

/// One planner run, as stored in the bench's part files and `results.parquet` and in a training
/// run's `baseline.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// `random`, `canonical` or `validation`.
    pub table: String,
    /// The setting's label (e.g. `default`, `primitives0=200`, `delta0=0.3`).
    pub setting: String,
    /// n₀ of the trial.
    pub primitives0: usize,
    /// δ₀ of the trial.
    pub delta0: f64,
    /// Random instance index (`0003`) or canonical file stem.
    pub instance: String,
    /// Trial index (the same planner seed for both arms).
    pub trial: usize,
    /// Which primitives.
    pub arm: Arm,
    /// True when a solution that `check` accepts was found in the time limit.
    pub solved: bool,
    /// Time to the first accepted solution (s): the planning loop only, not the inference.
    pub duration_s: Option<f64>,
    /// The same duration in work units (s on the calibration machine, `planner::Work`): what
    /// the loop did until then, counted, so it does not depend on the machine or its load.
    #[serde(default)]
    pub duration_work_s: Option<f64>,
    /// Cost of the first accepted solution (s).
    pub first_cost: Option<f64>,
    /// Cost of the best accepted solution (s).
    pub best_cost: Option<f64>,
    /// Solutions the planner reported.
    pub solutions: usize,
    /// Of those, the ones `check` rejected (they count as not found).
    pub rejected: usize,
    /// Planner iterations.
    pub iterations: usize,
    /// Wall time of the planning loop (s).
    pub loop_s: f64,
    /// Time spent sampling primitives from the models before the loop (s); 0 for the baseline.
    pub inference_s: f64,
    /// That sampling in work units (s on the calibration machine, `planner::Work`).
    #[serde(default)]
    pub inference_work_s: f64,
    /// When each accepted solution was found (s since the loop started), in order: the anytime
    /// curves of `anytime.svg`.
    #[serde(default)]
    pub solution_times_s: Vec<f64>,
    /// The cost of each accepted solution (s), in the same order.
    #[serde(default)]
    pub solution_costs: Vec<f64>,
}

impl Trial {
    /// Time to the first accepted solution with the sampling before the loop added (s): the
    /// end-to-end duration a user waits for.
    pub fn duration_with_sampling_s(&self) -> Option<f64> {
        self.duration_s.map(|d| d + self.inference_s)
    }

    /// The end-to-end duration in work units: the loop's work to the first accepted solution
    /// plus the sampling before it (s on the calibration machine). The same trial gives the
    /// same value on any machine and under any load.
    pub fn duration_work_with_sampling_s(&self) -> Option<f64> {
        self.duration_work_s.map(|d| d + self.inference_work_s)
    }
}

/// What names a trial in the tables: everything but its outcome.
#[derive(Debug, Clone, PartialEq)]
pub struct TrialLabel {
    /// `random`, `canonical` or `validation`.
    pub table: String,
    /// The setting's label.
    pub setting: String,
    /// The instance's name.
    pub instance: String,
    /// Trial index.
    pub trial: usize,
    /// Which primitives.
    pub arm: Arm,
}

/// Plans `problem` once with primitives from `source` (prepared `source.preparation_s()` before
/// the loop) and planner seed `seed`, and judges every reported solution independently with
/// `check`: a rejected one counts as not found.
pub fn run_trial(
    problem: &Problem,
    source: &mut dyn PrimitiveSource,
    params: &PlannerParams,
    seed: u64,
    label: TrialLabel,
) -> Trial {
    let outcome = plan(problem, source, params, seed);
    let accepted: Vec<_> = outcome
        .solutions
        .iter()
        .filter(|s| {
            check_trajectory(problem, &s.states, &s.actions, &CheckOptions::default()).feasible
        })
        .collect();
    Trial {
        table: label.table,
        setting: label.setting,
        primitives0: params.primitives,
        delta0: params.delta,
        instance: label.instance,
        trial: label.trial,
        arm: label.arm,
        solved: !accepted.is_empty(),
        duration_s: accepted.first().map(|s| s.time_s),
        duration_work_s: accepted
            .first()
            .and_then(|s| outcome.work_until(s.cost))
            .map(|w| w.units_s()),
        first_cost: accepted.first().map(|s| s.cost),
        best_cost: accepted.iter().map(|s| s.cost).reduce(f64::min),
        solutions: outcome.solutions.len(),
        rejected: outcome.solutions.len() - accepted.len(),
        iterations: outcome.iterations.len(),
        loop_s: outcome.time_s,
        inference_s: source.preparation_s(),
        inference_work_s: source.preparation_work().units_s(),
        solution_times_s: accepted.iter().map(|s| s.time_s).collect(),
        solution_costs: accepted.iter().map(|s| s.cost).collect(),
    }
}
