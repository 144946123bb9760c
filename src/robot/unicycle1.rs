//! First-order unicycle: state (x, y, θ), control (v, ω).

use super::{BoxPart, MetricTerm, ModelParams, ModelSpec, Robot, posed_box};

/// dynobench `unicycle1`: `ẋ = v cosθ, ẏ = v sinθ, θ̇ = ω`, one body box.
#[derive(Debug, Clone)]
pub struct Unicycle1 {
    spec: ModelSpec,
    size: [f64; 2],
}

impl Unicycle1 {
    /// Builds the model from its parameter file.
    pub fn new(name: &str, p: &ModelParams) -> Result<Self, String> {
        let w = p.weights(2)?;
        let min_w = p.min_angular_vel.unwrap_or(-p.max_angular_vel);
        Ok(Unicycle1 {
            size: p.size,
            spec: ModelSpec {
                name: name.to_string(),
                dt: p.dt,
                x_lb: vec![f64::NEG_INFINITY; 3],
                x_ub: vec![f64::INFINITY; 3],
                u_lb: vec![p.min_vel, min_w],
                u_ub: vec![p.max_vel, p.max_angular_vel],
                metric: vec![
                    p.position_term(w[0]),
                    MetricTerm::Angle {
                        index: 2,
                        weight: w[1],
                        max_rate: p.max_angular_vel.abs().max(min_w.abs()),
                    },
                ],
            },
        })
    }
}

impl Robot for Unicycle1 {
    fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x [m]", "y [m]", "theta [rad]"]
    }
    fn control_names(&self) -> &'static [&'static str] {
        &["v [m/s]", "omega [rad/s]"]
    }
    fn angle_indices(&self) -> &'static [usize] {
        &[2]
    }
    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        xdot[0] = u[0] * c;
        xdot[1] = u[0] * s;
        xdot[2] = u[1];
    }
    fn velocity_jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        fx.fill(0.0);
        fx[2] = -u[0] * s;
        fx[3 + 2] = u[0] * c;
        fu.fill(0.0);
        fu[0] = c;
        fu[2] = s;
        fu[5] = 1.0;
    }
    fn num_parts(&self) -> usize {
        1
    }
    fn collision_parts(&self, x: &[f64], parts: &mut [BoxPart]) {
        parts[0] = posed_box([x[0], x[1]], x[2], self.size, 2);
    }
}
