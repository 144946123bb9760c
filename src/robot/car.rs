//! Car pulling one trailer: state (x, y, θ0, θ1), control (v, φ).

use super::{
    AngleDifferenceLimit, BoxPart, MetricTerm, ModelParams, ModelSpec, Robot, posed_box, wrap_angle,
};

/// dynobench `car_with_trailers` with one trailer:
/// `ẋ = v cosθ0, ẏ = v sinθ0, θ̇0 = (v/l) tanφ, θ̇1 = (v/d) sin(θ0 − θ1)`,
/// with the articulation constraint `|wrap(θ0 − θ1)| ≤ diff_max_abs` and two boxes (car, trailer).
#[derive(Debug, Clone)]
pub struct CarWithTrailer {
    spec: ModelSpec,
    size: [f64; 2],
    size_trailer: [f64; 2],
    /// Wheel base l (m).
    wheel_base: f64,
    /// Hitch length d (m).
    hitch: f64,
    /// Articulation limit on |θ0 − θ1| (rad): components 2 and 3.
    articulation: AngleDifferenceLimit,
}

impl CarWithTrailer {
    /// Builds the model from its parameter file.
    pub fn new(name: &str, p: &ModelParams) -> Result<Self, String> {
        let w = p.weights(3)?;
        let hitches = p.required(&p.hitch_lengths, "hitch_lengths")?;
        if hitches.len() != 1 {
            return Err(format!(
                "hitch_lengths: only one trailer is supported, got {}",
                hitches.len()
            ));
        }
        let steering = p.required(&p.max_steering_abs, "max_steering_abs")?;
        let angular = p.max_angular_vel;
        Ok(CarWithTrailer {
            size: p.size,
            size_trailer: p.required(&p.size_trailer, "size_trailer")?,
            wheel_base: p.required(&p.l, "l")?,
            hitch: hitches[0],
            articulation: AngleDifferenceLimit {
                a: 2,
                b: 3,
                limit: p.diff_max_abs.unwrap_or(std::f64::consts::FRAC_PI_4),
            },
            spec: ModelSpec {
                name: name.to_string(),
                dt: p.dt,
                x_lb: vec![f64::NEG_INFINITY; 4],
                x_ub: vec![f64::INFINITY; 4],
                u_lb: vec![p.min_vel, -steering],
                u_ub: vec![p.max_vel, steering],
                metric: vec![
                    p.position_term(w[0]),
                    MetricTerm::Angle {
                        index: 2,
                        weight: w[1],
                        max_rate: angular,
                    },
                    MetricTerm::Angle {
                        index: 3,
                        weight: w[2],
                        max_rate: angular,
                    },
                ],
            },
        })
    }
}

impl Robot for CarWithTrailer {
    fn spec(&self) -> &ModelSpec {
        &self.spec
    }
    fn state_names(&self) -> &'static [&'static str] {
        &["x [m]", "y [m]", "theta0 [rad]", "theta1 [rad]"]
    }
    fn control_names(&self) -> &'static [&'static str] {
        &["v [m/s]", "phi [rad]"]
    }
    fn angle_indices(&self) -> &'static [usize] {
        &[2, 3]
    }
    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        xdot[0] = u[0] * c;
        xdot[1] = u[0] * s;
        xdot[2] = u[0] / self.wheel_base * u[1].tan();
        xdot[3] = u[0] / self.hitch * (x[2] - x[3]).sin();
    }
    fn velocity_jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        let (s, c) = x[2].sin_cos();
        let articulation = (x[2] - x[3]).cos();
        fx.fill(0.0);
        fx[2] = -u[0] * s;
        fx[4 + 2] = u[0] * c;
        fx[3 * 4 + 2] = u[0] / self.hitch * articulation;
        fx[3 * 4 + 3] = -u[0] / self.hitch * articulation;
        let tan = u[1].tan();
        fu.fill(0.0);
        fu[0] = c;
        fu[2] = s;
        fu[2 * 2] = tan / self.wheel_base;
        fu[2 * 2 + 1] = u[0] / self.wheel_base * (1.0 + tan * tan);
        fu[3 * 2] = (x[2] - x[3]).sin() / self.hitch;
    }
    fn angle_difference_limit(&self) -> Option<AngleDifferenceLimit> {
        Some(self.articulation)
    }
    fn state_violation(&self, x: &[f64]) -> f64 {
        let (lb, ub) = self.state_bounds();
        let c = self.articulation;
        let articulation = wrap_angle(x[c.a] - x[c.b]).abs() - c.limit;
        super::bound_violation(x, lb, ub).max(articulation)
    }
    fn num_parts(&self) -> usize {
        2
    }
    fn collision_parts(&self, x: &[f64], parts: &mut [BoxPart]) {
        parts[0] = posed_box([x[0], x[1]], x[2], self.size, 2);
        let (s1, c1) = x[3].sin_cos();
        let trailer = [x[0] - self.hitch * c1, x[1] - self.hitch * s1];
        parts[1] = posed_box(trailer, x[3], self.size_trailer, 3);
    }
}
