//! Robot models: the `Robot` trait and the dynobench models, looked up by their type name.
//!
//! Every model is explicit Euler, `x⁺ = x + dt·f(x, u)` with SO(2) components wrapped to [−π, π),
//! translation invariant in its first two state components (x, y in m), and described by one model
//! YAML file (`instances/models/<type>.yaml`, embedded in the binary at build time).

mod car;
mod model;
mod unicycle1;
mod unicycle2;

use std::f64::consts::PI;

pub use car::CarWithTrailer;
pub use model::ModelParams;
pub use unicycle1::Unicycle1;
pub use unicycle2::Unicycle2;

include!(concat!(env!("OUT_DIR"), "/embedded_models.rs"));

/// Largest state dimension of any model: lets hot paths keep states on the stack.
pub const MAX_NX: usize = 5;
/// Largest control dimension of any model.
pub const MAX_NU: usize = 2;
/// Largest number of collision boxes of any model (car body + trailer).
pub const MAX_PARTS: usize = 2;

/// Wraps an angle (rad) into [−π, π) exactly as dynobench does (`fmod(a + π, 2π)`, shifted).
pub fn wrap_angle(a: f64) -> f64 {
    let mut r = (a + PI) % (2.0 * PI);
    if r < 0.0 {
        r += 2.0 * PI;
    }
    r - PI
}

/// Geodesic distance on SO(2) (rad): `min(|Δ|, 2π − |Δ|)`, for any two angles.
pub fn so2_distance(a: f64, b: f64) -> f64 {
    let mut d = (a - b).abs();
    if d > 2.0 * PI {
        d %= 2.0 * PI; // rare: only for angles outside [−π, π)
    }
    if d > PI { 2.0 * PI - d } else { d }
}

/// A box of a robot's collision footprint, posed in the world.
///
/// Each part rotates about the robot's position `(x[0], x[1])` with state component
/// `angle_index`, which is what the gradient of a signed distance with respect to the state needs.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BoxPart {
    /// Centre of the box in the world (m).
    pub center: [f64; 2],
    /// Heading of the box (rad).
    pub angle: f64,
    /// Half side lengths along the box's own axes (m).
    pub half_extents: [f64; 2],
    /// The state component whose change rotates this part about the robot position.
    pub angle_index: usize,
}

impl Default for BoxPart {
    fn default() -> Self {
        BoxPart {
            center: [0.0; 2],
            angle: 0.0,
            half_extents: [0.0; 2],
            angle_index: 2,
        }
    }
}

/// What every model has, read from its model file.
#[derive(Debug, Clone, PartialEq)]
pub struct ModelSpec {
    /// dynobench type name.
    pub name: String,
    /// Euler time step (s).
    pub dt: f64,
    /// Lower state bounds (±∞ where unbounded).
    pub x_lb: Vec<f64>,
    /// Upper state bounds.
    pub x_ub: Vec<f64>,
    /// Lower control bounds.
    pub u_lb: Vec<f64>,
    /// Upper control bounds.
    pub u_ub: Vec<f64>,
    /// Terms of the distance and of `lower_bound_time`.
    pub metric: Vec<MetricTerm>,
}

/// One term of a robot's weighted distance and of its `lower_bound_time`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum MetricTerm {
    /// Euclidean distance of the position (components 0 and 1), in m; `max_rate` in m/s.
    Position {
        /// Weight of this term in the distance.
        weight: f64,
        /// Largest rate of change (unit per second), for the time lower bound.
        max_rate: f64,
    },
    /// SO(2) distance of one angle component (rad); `max_rate` in rad/s.
    Angle {
        /// The state component.
        index: usize,
        /// Weight of this term in the distance.
        weight: f64,
        /// Largest rate of change (unit per second), for the time lower bound.
        max_rate: f64,
    },
    /// Absolute difference of one real component; `max_rate` in its unit per second.
    Linear {
        /// The state component.
        index: usize,
        /// Weight of this term in the distance.
        weight: f64,
        /// Largest rate of change (unit per second), for the time lower bound.
        max_rate: f64,
    },
}

impl MetricTerm {
    /// The term's (unweighted) difference between two states and its weight and rate.
    #[inline(always)]
    fn parts(&self, a: &[f64], b: &[f64]) -> (f64, f64, f64) {
        match *self {
            MetricTerm::Position { weight, max_rate } => {
                let (dx, dy) = (a[0] - b[0], a[1] - b[1]);
                ((dx * dx + dy * dy).sqrt(), weight, max_rate)
            }
            MetricTerm::Angle {
                index,
                weight,
                max_rate,
            } => (so2_distance(a[index], b[index]), weight, max_rate),
            MetricTerm::Linear {
                index,
                weight,
                max_rate,
            } => ((a[index] - b[index]).abs(), weight, max_rate),
        }
    }
}

/// A lower bound (s) on the time to move from `a` to `b` under `metric`
/// (`Robot::lower_bound_time`): the slowest component at its max rate. A free function so that
/// the search, which asks it for every successor, can have it inlined.
#[inline]
pub fn lower_bound_time(metric: &[MetricTerm], a: &[f64], b: &[f64]) -> f64 {
    metric
        .iter()
        .map(|term| {
            let (diff, _, rate) = term.parts(a, b);
            diff / rate
        })
        .fold(0.0, f64::max)
}

/// Whether the weighted distance `Σ wᵢ·|Δᵢ|` of `metric` (`Robot::distance`) between `a` and `b`
/// is at most `radius`: the same verdict as comparing the full sum (the partial sums of
/// non-negative terms only grow), given up at the first partial sum beyond it. For the search's
/// duplicate and goal tests, which ask it for hundreds of pairs per expansion and must not pay a
/// virtual call and the whole sum for each.
#[inline]
pub fn within_distance(metric: &[MetricTerm], a: &[f64], b: &[f64], radius: f64) -> bool {
    let mut sum = 0.0;
    for term in metric {
        let (diff, weight, _) = term.parts(a, b);
        sum += weight * diff;
        if sum > radius {
            return false;
        }
    }
    true
}

/// |wrap(x[a] − x[b])| ≤ `limit` (rad): a limit on how far two angle components of the state
/// may differ, such as a car's articulation θ0 − θ1.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleDifferenceLimit {
    /// The first angle's component.
    pub a: usize,
    /// The second angle's component.
    pub b: usize,
    /// The largest difference (rad).
    pub limit: f64,
}

/// A kinodynamic robot model: dimensions, Euler dynamics, bounds, metric and collision footprint.
///
/// Search, optimization and checking see only this trait, never a concrete model. States and
/// controls are slices of length `nx()` and `nu()`; outputs are written into caller buffers so that
/// the search's inner loop does not allocate. Jacobians are row-major.
pub trait Robot: Send + Sync + std::fmt::Debug {
    /// The parameters every model has: name, time step, bounds, metric.
    fn spec(&self) -> &ModelSpec;
    /// Names (with units) of the state components.
    fn state_names(&self) -> &'static [&'static str];
    /// Names (with units) of the control components.
    fn control_names(&self) -> &'static [&'static str];
    /// Indices of the SO(2) state components (wrapped to [−π, π) by `step`).
    fn angle_indices(&self) -> &'static [usize];
    /// Continuous dynamics `ẋ = f(x, u)`.
    fn velocity(&self, x: &[f64], u: &[f64], xdot: &mut [f64]);
    /// Number of boxes in the collision footprint.
    fn num_parts(&self) -> usize;
    /// Writes the collision boxes at state `x` into `parts[..num_parts()]`.
    fn collision_parts(&self, x: &[f64], parts: &mut [BoxPart]);

    /// dynobench type name, e.g. `unicycle1_v0`.
    fn name(&self) -> &str {
        &self.spec().name
    }

    /// Time step of the Euler integration (s).
    fn dt(&self) -> f64 {
        self.spec().dt
    }

    /// Lower and upper state bounds; ±∞ where unbounded (position bounds come from the problem).
    fn state_bounds(&self) -> (&[f64], &[f64]) {
        (&self.spec().x_lb, &self.spec().x_ub)
    }

    /// Lower and upper control bounds.
    fn control_bounds(&self) -> (&[f64], &[f64]) {
        (&self.spec().u_lb, &self.spec().u_ub)
    }

    /// The terms of the weighted distance and of `lower_bound_time`.
    fn metric(&self) -> &[MetricTerm] {
        &self.spec().metric
    }

    /// State dimension.
    fn nx(&self) -> usize {
        self.state_names().len()
    }

    /// Control dimension.
    fn nu(&self) -> usize {
        self.control_names().len()
    }

    /// One explicit Euler step `x + dt·f(x, u)`, angles wrapped, written into `next`.
    fn step(&self, x: &[f64], u: &[f64], next: &mut [f64]) {
        self.velocity(x, u, next);
        let dt = self.dt();
        for (n, xi) in next.iter_mut().zip(x) {
            *n = xi + dt * *n;
        }
        for &i in self.angle_indices() {
            next[i] = wrap_angle(next[i]);
        }
    }

    /// Jacobians of `f` with respect to x (`nx×nx`) and u (`nx×nu`).
    ///
    /// The default is central finite differences; models override it with analytic derivatives,
    /// which the tests compare against this default.
    fn velocity_jacobians(&self, x: &[f64], u: &[f64], fx: &mut [f64], fu: &mut [f64]) {
        finite_difference_jacobians(self, x, u, fx, fu);
    }

    /// Jacobians of `step` with respect to x and u: `I + dt·∂f/∂x` and `dt·∂f/∂u`.
    fn step_jacobians(&self, x: &[f64], u: &[f64], jx: &mut [f64], ju: &mut [f64]) {
        let (nx, dt) = (self.nx(), self.dt());
        self.velocity_jacobians(x, u, jx, ju);
        jx.iter_mut().for_each(|v| *v *= dt);
        ju.iter_mut().for_each(|v| *v *= dt);
        for i in 0..nx {
            jx[i * nx + i] += 1.0;
        }
    }

    /// How far `x` is outside its non-positional bounds and state constraints (0 when inside).
    fn state_violation(&self, x: &[f64]) -> f64 {
        let (lb, ub) = self.state_bounds();
        bound_violation(x, lb, ub)
    }

    /// A limit on the difference of two of the state's angles (the car's articulation between
    /// its heading and its trailer's), a state constraint beside the bounds; None for most.
    fn angle_difference_limit(&self) -> Option<AngleDifferenceLimit> {
        None
    }

    /// How far `u` is outside the control bounds (0 when inside).
    fn control_violation(&self, u: &[f64]) -> f64 {
        let (lb, ub) = self.control_bounds();
        bound_violation(u, lb, ub)
    }

    /// Weighted distance `Σ wᵢ·|Δᵢ|` with SO(2) components measured on the circle.
    fn distance(&self, a: &[f64], b: &[f64]) -> f64 {
        self.metric()
            .iter()
            .map(|term| {
                let (diff, weight, _) = term.parts(a, b);
                weight * diff
            })
            .sum()
    }

    /// A lower bound (s) on the time to move from `a` to `b`: the slowest component at its max rate.
    fn lower_bound_time(&self, a: &[f64], b: &[f64]) -> f64 {
        lower_bound_time(self.metric(), a, b)
    }

    /// Canonical form: the same state with its position set to the origin.
    fn canonicalize(&self, x: &mut [f64]) {
        x[0] = 0.0;
        x[1] = 0.0;
    }

    /// Moves a state by `offset` (m) in the plane.
    fn translate(&self, x: &mut [f64], offset: [f64; 2]) {
        x[0] += offset[0];
        x[1] += offset[1];
    }
}

/// The largest amount by which any component of `v` lies outside `[lb, ub]`; infinite for a
/// component that is not a number, so that NaN never passes as "within the bounds".
pub fn bound_violation(v: &[f64], lb: &[f64], ub: &[f64]) -> f64 {
    v.iter()
        .zip(lb.iter().zip(ub))
        .map(|(&vi, (&l, &u))| {
            if vi.is_nan() {
                f64::INFINITY
            } else {
                (l - vi).max(vi - u).max(0.0)
            }
        })
        .fold(0.0, f64::max)
}

/// Central finite-difference Jacobians of `f`: the reference that analytic Jacobians are tested against.
pub fn finite_difference_jacobians<R: Robot + ?Sized>(
    robot: &R,
    x: &[f64],
    u: &[f64],
    fx: &mut [f64],
    fu: &mut [f64],
) {
    let (nx, nu) = (robot.nx(), robot.nu());
    let mut xp = [0.0; MAX_NX];
    let mut up = [0.0; MAX_NU];
    let (mut plus, mut minus) = ([0.0; MAX_NX], [0.0; MAX_NX]);
    for j in 0..nx + nu {
        xp[..nx].copy_from_slice(x);
        up[..nu].copy_from_slice(u);
        let value = if j < nx { &mut xp[j] } else { &mut up[j - nx] };
        let h = 1e-6 * value.abs().max(1.0);
        let original = *value;
        *value = original + h;
        robot.velocity(&xp[..nx], &up[..nu], &mut plus[..nx]);
        let value = if j < nx { &mut xp[j] } else { &mut up[j - nx] };
        *value = original - h;
        robot.velocity(&xp[..nx], &up[..nu], &mut minus[..nx]);
        for i in 0..nx {
            let derivative = (plus[i] - minus[i]) / (2.0 * h);
            if j < nx {
                fx[i * nx + j] = derivative;
            } else {
                fu[i * nu + (j - nx)] = derivative;
            }
        }
    }
}

/// Why a robot could not be built.
#[derive(Debug, thiserror::Error)]
pub enum RobotError {
    /// No embedded model has this type name.
    #[error("unknown robot type '{name}' (known: {known})")]
    Unknown {
        /// The type name.
        name: String,
        /// The type names that exist.
        known: String,
    },
    /// The model file is not valid YAML or misses a parameter.
    #[error("model '{name}': {message}")]
    Model {
        /// The type name.
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// Type names of all embedded robot models, sorted.
pub fn robot_names() -> Vec<&'static str> {
    EMBEDDED_MODELS.iter().map(|(name, _)| *name).collect()
}

/// The robot with dynobench type name `name`, built from its embedded model file.
pub fn robot_by_name(name: &str) -> Result<Box<dyn Robot>, RobotError> {
    let (_, yaml) = EMBEDDED_MODELS
        .iter()
        .find(|(known, _)| *known == name)
        .ok_or_else(|| RobotError::Unknown {
            name: name.to_string(),
            known: robot_names().join(", "),
        })?;
    robot_from_model(name, yaml)
}

/// Builds a robot named `name` from the text of a dynobench model YAML file.
pub fn robot_from_model(name: &str, yaml: &str) -> Result<Box<dyn Robot>, RobotError> {
    let model_error = |message: String| RobotError::Model {
        name: name.to_string(),
        message,
    };
    let params: ModelParams =
        serde_yaml_ng::from_str(yaml).map_err(|e| model_error(e.to_string()))?;
    let robot: Box<dyn Robot> = match params.dynamics.as_str() {
        "unicycle1" => Box::new(Unicycle1::new(name, &params).map_err(model_error)?),
        "unicycle2" => Box::new(Unicycle2::new(name, &params).map_err(model_error)?),
        "car_with_trailers" => Box::new(CarWithTrailer::new(name, &params).map_err(model_error)?),
        other => return Err(model_error(format!("unsupported dynamics '{other}'"))),
    };
    Ok(robot)
}

/// The box of size `size` (full side lengths, m) centred at `center` with heading `angle`.
fn posed_box(center: [f64; 2], angle: f64, size: [f64; 2], angle_index: usize) -> BoxPart {
    BoxPart {
        center,
        angle,
        half_extents: [0.5 * size[0], 0.5 * size[1]],
        angle_index,
    }
}
