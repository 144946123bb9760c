//! Second-order unicycle: state (x, y, θ, v, ω), control (a, α).

use super::{BoxPart, MetricTerm, ModelParams, ModelSpec, Robot, posed_box};

/// dynobench `unicycle2`: `ẋ = v cosθ, ẏ = v sinθ, θ̇ = ω, v̇ = a, ω̇ = α`, one body box.
#[derive(Debug, Clone)]
pub struct Unicycle2 {
    spec: ModelSpec,
    size: [f64; 2],
}

impl Unicycle2 {
    /// Builds the model from its parameter file.
    pub fn new(name: &str, p: &ModelParams) -> Result<Self, String> {
        let w = p.weights(4)?;
        let acc = p.required(&p.max_acc_abs, "max_acc_abs")?;
        let angular_acc = p.required(&p.max_angular_acc, "max_angular_acc")?;
        let min_w = p.min_angular_vel.unwrap_or(-p.max_angular_vel);
        let inf = f64::INFINITY;
        Ok(Unicycle2 {
            size: p.size,
            spec: ModelSpec {
                name: name.to_string(),
                dt: p.dt,
                x_lb: vec![-inf, -inf, -inf, p.min_vel, min_w],
                x_ub: vec![inf, inf, inf, p.max_vel, p.max_angular_vel],
                u_lb: vec![-acc, -angular_acc],
                u_ub: vec![acc, angular_acc],
                metric: vec![
                    p.position_term(w[0]),
                    MetricTerm::Angle {
                        index: 2,
                        weight: w[1],
                        max_rate: p.max_angular_vel.abs().max(min_w.abs()),
                    },
                    MetricTerm::Linear {
                        index: 3,
                        weight: w[2],
                        max_rate: acc,
                    },
                    MetricTerm::Linear {
                        index: 4,
                        weight: w[3],
                        max_rate: angular_acc,
                    },
                ],
            },
        })
    }
}

impl Robot for Unicycle2 {
    fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x [m]", "y [m]", "theta [rad]", "v [m/s]", "omega [rad/s]"]
    }
    fn control_names(&self) -> &'static [&'static str] {
        &["a [m/s^2]", "alpha [rad/s^2]"]
    }
    fn angle_indices(&self) -> &'static [usize] {
        &[2]
    }
    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        xdot[0] = x[3] * c;
        xdot[1] = x[3] * s;
        xdot[2] = x[4];
        xdot[3] = u[0];
        xdot[4] = u[1];
    }
    fn velocity_jacobians(&self, x: &[f64], _u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        fx.fill(0.0);
        fx[2] = -x[3] * s;
        fx[3] = c;
        fx[5 + 2] = x[3] * c;
        fx[5 + 3] = s;
        fx[10 + 4] = 1.0;
        fu.fill(0.0);
        fu[3 * 2] = 1.0;
        fu[4 * 2 + 1] = 1.0;
    }
    fn num_parts(&self) -> usize {
        1
    }
    fn collision_parts(&self, x: &[f64], parts: &mut [BoxPart]) {
        parts[0] = posed_box([x[0], x[1]], x[2], self.size, 2);
    }
}
