//! What a planner run did, counted rather than timed: search expansions, collision and
//! nearest-neighbour queries, the optimizer's factorized and evaluated trajectory steps, and
//! the diffusion networks' multiply-adds when a model samples the primitives.
//! The same run gives the same counts on any machine and under any load, so a duration in work
//! units (the counts weighted by their cost in seconds, calibrated once on the CI machine kind
//! with `cargo bench --bench work_units`) ranks runs without the noise of wall time.

use serde::{Deserialize, Serialize};

use crate::trajopt::QpStats;

/// Counts of the planner's units of work.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct Work {
    /// Search nodes expanded.
    pub expansions: u64,
    /// States the search checked against the obstacles.
    pub collision_checks: u64,
    /// The search's radius queries (primitive index and duplicate detection).
    pub nn_queries: u64,
    /// Trajectory steps the optimizer factorized (K per linear system solved).
    pub factored_steps: u64,
    /// Trajectory steps the optimizer and the check evaluated (K per merit evaluation or check).
    pub evaluated_steps: u64,
    /// Multiply-adds of the diffusion networks that sampled the primitives (a model's
    /// preparation; 0 for the search loop).
    #[serde(default)]
    pub network_macs: u64,
}

/// Seconds per unit of each count, in the order of `Work::counts`: fitted by
/// `cargo bench --bench work_units` (the planner's five by least squares of the time to the
/// first solution on the canonical problems and random instances of all three robots; the
/// networks' by the median sampling time per multiply-add of the shipped models), on one core
/// of the CI machine kind, an AMD EPYC 2-core VM, 2026-12-17, machine speed 0.042 s by the
/// README's `--search-only` example.
pub const WORK_WEIGHTS_S: [f64; 6] = [6.686e-6, 3.557e-7, 0.0, 2.636e-6, 0.0, 5.678e-11];

impl Work {
    /// The counts in a fixed order (that of `WORK_WEIGHTS_S`).
    pub fn counts(&self) -> [u64; 6] {
        [
            self.expansions,
            self.collision_checks,
            self.nn_queries,
            self.factored_steps,
            self.evaluated_steps,
            self.network_macs,
        ]
    }

    /// The sum of two runs' work.
    pub fn plus(&self, other: &Work) -> Work {
        Work {
            expansions: self.expansions + other.expansions,
            collision_checks: self.collision_checks + other.collision_checks,
            nn_queries: self.nn_queries + other.nn_queries,
            factored_steps: self.factored_steps + other.factored_steps,
            evaluated_steps: self.evaluated_steps + other.evaluated_steps,
            network_macs: self.network_macs + other.network_macs,
        }
    }

    /// Adds an optimizer call's work, and that of checking `checked_steps` steps of its output.
    pub fn add_optimizer(&mut self, stats: &QpStats, checked_steps: usize) {
        self.factored_steps += stats.factored_steps as u64;
        self.evaluated_steps += (stats.evaluated_steps + checked_steps) as u64;
    }

    /// The work as a duration (s) on the calibration machine: each count times its weight.
    pub fn units_s(&self) -> f64 {
        self.counts()
            .iter()
            .zip(WORK_WEIGHTS_S)
            .map(|(&n, w)| n as f64 * w)
            .sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn units_weight_each_count_and_sums_add_up() {
        let a = Work {
            expansions: 1,
            collision_checks: 2,
            nn_queries: 3,
            factored_steps: 4,
            evaluated_steps: 5,
            network_macs: 6,
        };
        let expected: f64 = [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
            .iter()
            .zip(WORK_WEIGHTS_S)
            .map(|(n, w)| n * w)
            .sum();
        assert_eq!(a.units_s(), expected);
        assert_eq!(a.plus(&a).counts(), [2, 4, 6, 8, 10, 12]);
        assert_eq!(Work::default().units_s(), 0.0);
    }
}
