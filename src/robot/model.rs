//! The parameters of a dynobench model YAML file.

use serde::Deserialize;

use super::MetricTerm;

/// Parameters of a dynobench model file; which ones a model needs depends on `dynamics`.
#[derive(Debug, Clone, Deserialize)]
pub struct ModelParams {
    /// Dynamics family: `unicycle1`, `unicycle2` or `car_with_trailers`.
    pub dynamics: String,
    /// Euler time step (s).
    pub dt: f64,
    /// Full side lengths of the body box (m).
    pub size: [f64; 2],
    /// Weights of the distance terms.
    pub distance_weights: Vec<f64>,
    /// Upper bound of the forward velocity (m/s).
    pub max_vel: f64,
    /// Lower bound of the forward velocity (m/s).
    pub min_vel: f64,
    /// Upper bound of the angular velocity (rad/s).
    pub max_angular_vel: f64,
    /// Lower bound of the angular velocity (rad/s); defaults to `-max_angular_vel`.
    pub min_angular_vel: Option<f64>,
    /// Bound of |linear acceleration| (m/s², unicycle2).
    pub max_acc_abs: Option<f64>,
    /// Bound of |angular acceleration| (rad/s², unicycle2).
    pub max_angular_acc: Option<f64>,
    /// Bound of |steering angle| (rad, car).
    pub max_steering_abs: Option<f64>,
    /// Wheel base (m, car).
    pub l: Option<f64>,
    /// Hitch lengths, one per trailer (m, car).
    pub hitch_lengths: Option<Vec<f64>>,
    /// Full side lengths of the trailer box (m, car).
    pub size_trailer: Option<[f64; 2]>,
    /// Bound of |θ0 − θ1| (rad, car); dynobench's `diff_max_abs`, π/4 when absent.
    pub diff_max_abs: Option<f64>,
}

impl ModelParams {
    /// The value of an optional parameter that this dynamics family requires.
    pub fn required<T: Clone>(&self, value: &Option<T>, field: &str) -> Result<T, String> {
        value
            .clone()
            .ok_or_else(|| format!("{} model needs '{field}'", self.dynamics))
    }

    /// Checks that the distance weights have the length the model needs.
    pub fn weights(&self, count: usize) -> Result<&[f64], String> {
        if self.distance_weights.len() == count {
            Ok(&self.distance_weights)
        } else {
            Err(format!(
                "distance_weights: expected {count} values, got {}",
                self.distance_weights.len()
            ))
        }
    }

    /// The position term of the metric: weight `weight`, top speed max(|min_vel|, |max_vel|).
    pub fn position_term(&self, weight: f64) -> MetricTerm {
        MetricTerm::Position {
            weight,
            max_rate: self.max_vel.abs().max(self.min_vel.abs()),
        }
    }
}
