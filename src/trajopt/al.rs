//! The augmented-Lagrangian method: multiple shooting (the states stay variables, so the search
//! result's δ-jumps close gradually, as in FDDP), the dynamics as equalities and the bounds,
//! the articulation limit and every footprint part's clearance as inequalities of a
//! Powell–Hestenes–Rockafellar augmented Lagrangian (ALTRO's outer loop). With free time, each
//! step has a time scaling τ_k of its own (step k lasts s·τ_k·dt, as in Crocoddyl's and
//! dynoplan's free-time problems), so closing a jump buys time where the jump is instead of
//! slowing the whole trajectory. Each inner step is a damped Gauss–Newton step whose normal
//! equations are block-banded (a step couples only its neighbours): one banded Cholesky
//! factorization, O(K·n³), instead of a general sparse QP.

use std::time::Instant;

use super::banded::Band;
use super::{Phase, QpStats, Trajectory, TrajoptParams};
use crate::problem::{CollisionWorld, Problem, SignedDistance};
use crate::robot::{MAX_NU, MAX_NX, MAX_PARTS, Robot};

/// First penalty weight μ on the constraints (a larger one holds the duration near the search
/// result's, giving longer trajectories; a larger one in the fixed-time phase alone made the
/// car's repairs slower and a smaller one failed more of them, on the corpus).
const INITIAL_PENALTY: f64 = 1e3;
/// μ never grows past this (the system stays well conditioned).
const MAX_PENALTY: f64 = 1e8;
/// μ grows by this factor when an outer iteration did not reduce the violation enough.
const PENALTY_GROWTH: f64 = 10.0;
/// Most Gauss–Newton steps between two multiplier updates.
const INNER_STEPS: usize = 15;
/// A Gauss–Newton step that lowers the merit by less than this share has settled.
const SETTLED: f64 = 1e-4;
/// The `(cap, floor)` of an evaluation that walks every constraint (`Setup::evaluate`).
const UNCAPPED: (f64, f64) = (f64::INFINITY, 0.0);
/// Inequalities per state x₁..x_{K−1}: upper and lower bound per component, the articulation
/// limit both ways, one clearance row per footprint part.
const STATE_ROWS: usize = 2 * MAX_NX + 2 + MAX_PARTS;

/// Where each unknown lives in the step vector: block k = (u_k, τ_k, x_{k+1}) for k < K−1 and
/// the last block (u_{K−1}, τ_{K−1}), where τ_k, step k's time scaling, is there only with free
/// time (`timed`); x₀ and x_K are pinned to the start and goal.
#[derive(Clone, Copy)]
struct Layout {
    nx: usize,
    nu: usize,
    steps: usize,
    timed: bool,
}

impl Layout {
    /// Unknowns of a step other than its state: the controls and, with free time, τ_k.
    fn inputs(&self) -> usize {
        self.nu + usize::from(self.timed)
    }
    fn block(&self) -> usize {
        self.nx + self.inputs()
    }
    fn len(&self) -> usize {
        (self.steps - 1) * self.block() + self.inputs()
    }
    fn u(&self, k: usize, j: usize) -> usize {
        k * self.block() + j
    }
    /// Step k's time scaling τ_k (free time only).
    fn scale(&self, k: usize) -> usize {
        debug_assert!(self.timed);
        k * self.block() + self.nu
    }
    /// x_k's component i; None for the pinned x₀ and x_K.
    fn x(&self, k: usize, i: usize) -> Option<usize> {
        (k >= 1 && k < self.steps).then(|| (k - 1) * self.block() + self.inputs() + i)
    }
    /// Sub-diagonals of the normal matrix: a dynamics row couples x_k (the tail of block k−1)
    /// with block k = (u_k, x_{k+1}), whose last entry is block + nx − 1 after x_k's first.
    fn bandwidth(&self) -> usize {
        self.block() + self.nx - 1
    }
}

/// The multipliers and penalty of the augmented Lagrangian.
struct Multipliers {
    /// One per dynamics residual component, K·nx.
    dynamics: Vec<f64>,
    /// Controls' bounds, 2·nu per step, then STATE_ROWS per interior state, then the bounds
    /// of each step's time scaling s·τ_k (free time).
    inequalities: Vec<f64>,
    penalty: f64,
}

impl Multipliers {
    /// A lower bound on the constraints' share of the merit, whatever the trajectory: a
    /// dynamics term λc + μc²/2 is at least −λ²/(2μ), an inequality term
    /// (max(0, ν + μg)² − ν²)/(2μ) at least −ν²/(2μ). With it, an evaluation can stop as soon
    /// as what it has summed already exceeds what the line search would accept.
    fn merit_floor(&self) -> f64 {
        let squares: f64 = self
            .dynamics
            .iter()
            .chain(&self.inequalities)
            .map(|v| v * v)
            .sum();
        -squares / (2.0 * self.penalty)
    }
}

/// What one evaluation of the augmented Lagrangian found.
struct Evaluation {
    /// The augmented Lagrangian's value; +∞ when the evaluation stopped early because the
    /// value was sure to exceed its cap (the violations are then those of the part walked).
    merit: f64,
    /// Largest dynamics residual.
    dynamics: f64,
    /// Largest inequality violation (bounds, articulation, clearance below the margin).
    inequality: f64,
}

/// Per-robot constants of the problem, gathered once per phase.
struct Setup<'a> {
    world: &'a CollisionWorld,
    robot: &'a dyn Robot,
    layout: Layout,
    free_time: bool,
    params: &'a TrajoptParams,
    x_lb: [f64; MAX_NX],
    x_ub: [f64; MAX_NX],
}

impl<'a> Setup<'a> {
    /// The constants of a phase over `steps` steps.
    fn new(problem: &'a Problem, params: &'a TrajoptParams, free_time: bool, steps: usize) -> Self {
        let robot = problem.robot.as_ref();
        let (nx, nu) = (robot.nx(), robot.nu());
        let (lb, ub) = robot.state_bounds();
        let (mut x_lb, mut x_ub) = ([f64::NEG_INFINITY; MAX_NX], [f64::INFINITY; MAX_NX]);
        for i in 0..nx {
            (x_lb[i], x_ub[i]) = if i < 2 {
                (problem.environment().min[i], problem.environment().max[i])
            } else {
                (lb[i], ub[i])
            };
        }
        Setup {
            world: problem.world(),
            robot,
            layout: Layout {
                nx,
                nu,
                steps,
                timed: free_time,
            },
            free_time,
            params,
            x_lb,
            x_ub,
        }
    }
}

/// Where the constraint walk gets each state's signed distances (MAX_PARTS per state x₁..): it
/// computes and stores them when evaluating a trajectory, and reuses them when assembling the
/// step at the same trajectory, which halves the collision queries.
enum Distances<'d> {
    /// Computed into the store, each part only as far as the multipliers make it matter
    /// (`clearance_cutoff`).
    Compute(&'d mut [SignedDistance], &'d Multipliers),
    Stored(&'d [SignedDistance]),
}

/// How far a query must look for state x_k's parts (k ≥ 1; `row` its first clearance row): a
/// clearance row g = margin − d with multiplier ν enters the augmented Lagrangian, its gradient
/// and its multiplier update only while ν + μ·g > 0, i.e. d < margin + ν/μ, so a part beyond
/// that is exactly as if it met no obstacle. A fixed activation distance (the SQP's, which must
/// see constraints before they bind) would make most queries search a window for nothing.
fn clearance_cutoff(margin: f64, m: &Multipliers, row: usize, parts: usize) -> f64 {
    let largest = m.inequalities[row..row + parts]
        .iter()
        .fold(0.0, |a: f64, &nu| a.max(nu));
    margin + largest / m.penalty
}

/// Collects each inequality g ≤ 0 of the trajectory as (row, value, gradient entries), and the
/// dynamics residuals with their Jacobians: the one place that defines the constraints, used
/// both to evaluate the merit and to assemble the normal equations.
trait Sink {
    /// A dynamics residual component (row) with its derivatives: (unknown, coefficient) pairs.
    fn dynamics(&mut self, row: usize, value: f64, terms: &[(usize, f64)]);
    /// An inequality g ≤ 0 (row) with its derivatives.
    fn inequality(&mut self, row: usize, value: f64, terms: &[(usize, f64)]);
    /// Whether the sink needs derivatives (signed-distance gradients cost a query each).
    fn wants_derivatives(&self) -> bool;
    /// Whether the walk may stop here: what the sink computes is already known.
    fn finished(&self) -> bool {
        false
    }
}

impl Setup<'_> {
    /// Walks every constraint of `t` into `sink`, until the sink is `finished`; returns the
    /// states x₁.. whose constraints it walked (all K − 1 unless it stopped early).
    fn constraints(&self, t: &Trajectory, sink: &mut impl Sink, distances: Distances) -> usize {
        let robot = self.robot;
        let Layout { nx, nu, steps, .. } = self.layout;
        let dt = robot.dt();
        let derivatives = sink.wants_derivatives();
        let (mut f, mut fx, mut fu) = (
            [0.0; MAX_NX],
            [0.0; MAX_NX * MAX_NX],
            [0.0; MAX_NX * MAX_NU],
        );
        let mut terms: Vec<(usize, f64)> = Vec::with_capacity(2 * MAX_NX + MAX_NU);
        for k in 0..steps {
            if sink.finished() {
                return 0;
            }
            let (x, u) = (t.state(k), t.action(k));
            robot.velocity(x, u, &mut f[..nx]);
            if derivatives {
                robot.velocity_jacobians(x, u, &mut fx[..nx * nx], &mut fu[..nx * nu]);
            }
            let h = t.step_scale(k) * dt;
            for i in 0..nx {
                let value = t.x[(k + 1) * nx + i] - x[i] - h * f[i];
                terms.clear();
                if derivatives {
                    for j in 0..nx {
                        if let Some(col) = self.layout.x(k, j) {
                            let identity = if i == j { 1.0 } else { 0.0 };
                            terms.push((col, -identity - h * fx[i * nx + j]));
                        }
                    }
                    for j in 0..nu {
                        terms.push((self.layout.u(k, j), -h * fu[i * nu + j]));
                    }
                    if self.free_time {
                        terms.push((self.layout.scale(k), -t.s * dt * f[i]));
                    }
                    if let Some(col) = self.layout.x(k + 1, i) {
                        terms.push((col, 1.0));
                    }
                }
                sink.dynamics(k * nx + i, value, &terms);
            }
        }
        let (u_lb, u_ub) = robot.control_bounds();
        for k in 0..steps {
            for j in 0..nu {
                let (v, col) = (t.u[k * nu + j], self.layout.u(k, j));
                let row = k * 2 * nu + 2 * j;
                sink.inequality(row, v - u_ub[j], &[(col, 1.0)]);
                sink.inequality(row + 1, u_lb[j] - v, &[(col, -1.0)]);
            }
        }
        let base = steps * 2 * nu;
        let mut distances = distances;
        let mut grad = [0.0; MAX_NX];
        for k in 1..steps {
            let row = base + (k - 1) * STATE_ROWS;
            let x = t.state(k);
            let col = |i: usize| self.layout.x(k, i).unwrap_or(usize::MAX);
            for (i, &xi) in x.iter().enumerate() {
                if self.x_ub[i].is_finite() {
                    sink.inequality(row + 2 * i, xi - self.x_ub[i], &[(col(i), 1.0)]);
                }
                if self.x_lb[i].is_finite() {
                    sink.inequality(row + 2 * i + 1, self.x_lb[i] - xi, &[(col(i), -1.0)]);
                }
            }
            if let Some(c) = robot.angle_difference_limit() {
                let d = x[c.a] - x[c.b];
                let r = row + 2 * MAX_NX;
                sink.inequality(r, d - c.limit, &[(col(c.a), 1.0), (col(c.b), -1.0)]);
                sink.inequality(r + 1, -d - c.limit, &[(col(c.a), -1.0), (col(c.b), 1.0)]);
            }
            // Before the clearance queries, the walk's costly part.
            if sink.finished() {
                return k - 1;
            }
            let parts = (k - 1) * MAX_PARTS..k * MAX_PARTS;
            let sds = match &mut distances {
                Distances::Compute(store, m) => {
                    let first = row + 2 * MAX_NX + 2;
                    let margin = self.params.collision_margin;
                    let cutoff = clearance_cutoff(margin, m, first, robot.num_parts());
                    let sds = &mut store[parts];
                    self.world
                        .part_signed_distances_within(robot, x, cutoff, sds);
                    &store[(k - 1) * MAX_PARTS..k * MAX_PARTS]
                }
                Distances::Stored(stored) => &stored[parts],
            };
            for (p, sd) in sds[..robot.num_parts()].iter().enumerate() {
                let value = self.params.collision_margin - sd.distance;
                terms.clear();
                if derivatives && sd.obstacle.is_some() {
                    self.world.signed_distance_gradient(robot, x, sd, &mut grad);
                    terms.extend((0..nx).map(|i| (col(i), -grad[i])));
                }
                sink.inequality(row + 2 * MAX_NX + 2 + p, value, &terms);
            }
        }
        if self.free_time {
            let base = base + (steps - 1) * STATE_ROWS;
            let (lo, hi) = self.params.time_scale_bounds;
            for k in 0..steps {
                let (h, col) = (t.step_scale(k), self.layout.scale(k));
                sink.inequality(base + 2 * k, h - hi, &[(col, t.s)]);
                sink.inequality(base + 2 * k + 1, lo - h, &[(col, -t.s)]);
            }
        }
        steps - 1
    }

    fn inequality_rows(&self) -> usize {
        let steps = self.layout.steps;
        steps * 2 * self.layout.nu + (steps - 1) * STATE_ROWS + 2 * steps
    }

    /// The objective: the duration (free time) and the control effort.
    fn objective(&self, t: &Trajectory) -> f64 {
        let duration = t.duration_steps() * self.robot.dt();
        let roughness: f64 = t.scales.windows(2).map(|p| (p[1] - p[0]).powi(2)).sum();
        self.params.time_scale_smoothing * roughness
            + self.params.time_weight * duration
            + self.params.control_weight * t.u.iter().map(|v| v * v).sum::<f64>()
    }

    /// The augmented Lagrangian at `t` and its largest violations, and the steps evaluated
    /// (K, fewer when it stopped early: the evaluation's work). `cap` (with `m`'s `merit_floor`):
    /// stop as soon as the merit is sure to exceed it, as the line search rejects such a
    /// trial whatever its exact value; +∞ evaluates everything.
    fn evaluate(
        &self,
        t: &Trajectory,
        m: &Multipliers,
        (cap, floor): (f64, f64),
        distances: &mut Vec<SignedDistance>,
    ) -> (Evaluation, usize) {
        struct Value<'m> {
            m: &'m Multipliers,
            /// 1 / (2μ).
            half_inverse_penalty: f64,
            merit: f64,
            dynamics: f64,
            inequality: f64,
            /// The merit beyond which the walk may stop, less the floor of what is left
            /// (with a margin for the sum's rounding).
            stop_above: f64,
        }
        impl Sink for Value<'_> {
            fn dynamics(&mut self, row: usize, c: f64, _: &[(usize, f64)]) {
                self.merit += self.m.dynamics[row] * c + 0.5 * self.m.penalty * c * c;
                self.dynamics = self.dynamics.max(c.abs());
            }
            fn inequality(&mut self, row: usize, g: f64, _: &[(usize, f64)]) {
                let (nu, mu) = (self.m.inequalities[row], self.m.penalty);
                let shifted = (nu + mu * g).max(0.0);
                self.merit += (shifted * shifted - nu * nu) * self.half_inverse_penalty;
                self.inequality = self.inequality.max(g);
            }
            fn wants_derivatives(&self) -> bool {
                false
            }
            fn finished(&self) -> bool {
                self.merit > self.stop_above
            }
        }
        let margin = 1e-9 * (cap.abs() + floor.abs());
        let mut value = Value {
            m,
            half_inverse_penalty: 0.5 / m.penalty,
            merit: self.objective(t),
            dynamics: 0.0,
            inequality: 0.0,
            stop_above: cap - floor + margin,
        };
        distances.resize(self.layout.steps * MAX_PARTS, SignedDistance::NONE);
        let walked = self.constraints(t, &mut value, Distances::Compute(distances, m));
        let evaluation = Evaluation {
            merit: if value.finished() {
                f64::INFINITY
            } else {
                value.merit
            },
            dynamics: value.dynamics,
            inequality: value.inequality,
        };
        (evaluation, walked + 1)
    }

    /// Assembles the Gauss–Newton normal equations of the augmented Lagrangian at `t` into
    /// `system`: the matrix and the negative gradient.
    fn assemble(
        &self,
        t: &Trajectory,
        m: &Multipliers,
        distances: &[SignedDistance],
        system: &mut Band,
    ) {
        struct Normal<'a> {
            m: &'a Multipliers,
            system: &'a mut Band,
        }
        impl Normal<'_> {
            /// Adds weight·∇r∇rᵀ to the matrix and −multiplier·∇r to the right-hand side.
            fn add(&mut self, terms: &[(usize, f64)], weight: f64, multiplier: f64) {
                for &(i, a) in terms {
                    if i == usize::MAX {
                        continue;
                    }
                    self.system.rhs[i] -= multiplier * a;
                    for &(j, b) in terms {
                        if j != usize::MAX && j <= i {
                            self.system.add(i, j, weight * a * b);
                        }
                    }
                }
            }
        }
        impl Sink for Normal<'_> {
            fn dynamics(&mut self, row: usize, c: f64, terms: &[(usize, f64)]) {
                let mu = self.m.penalty;
                self.add(terms, mu, self.m.dynamics[row] + mu * c);
            }
            fn inequality(&mut self, row: usize, g: f64, terms: &[(usize, f64)]) {
                let mu = self.m.penalty;
                let shifted = self.m.inequalities[row] + mu * g;
                if shifted > 0.0 {
                    self.add(terms, mu, shifted);
                }
            }
            fn wants_derivatives(&self) -> bool {
                true
            }
        }
        system.clear();
        let Layout { nu, steps, .. } = self.layout;
        let weight = self.params.control_weight;
        for k in 0..steps {
            for j in 0..nu {
                let col = self.layout.u(k, j);
                system.add(col, col, 2.0 * weight);
                system.rhs[col] -= 2.0 * weight * t.u[k * nu + j];
            }
        }
        if self.free_time {
            let weight = self.params.time_weight * t.s * self.robot.dt();
            for k in 0..steps {
                system.rhs[self.layout.scale(k)] -= weight;
            }
            let w = self.params.time_scale_smoothing;
            for k in 0..steps - 1 {
                let (a, b) = (self.layout.scale(k), self.layout.scale(k + 1));
                let d = t.scales[k + 1] - t.scales[k];
                system.rhs[a] += 2.0 * w * d;
                system.rhs[b] -= 2.0 * w * d;
                system.add(a, a, 2.0 * w);
                system.add(b, b, 2.0 * w);
                system.add(b, a, -2.0 * w);
            }
        }
        let mut normal = Normal { m, system };
        self.constraints(t, &mut normal, Distances::Stored(distances));
    }

    /// `t` moved by `alpha` times the step in `system`'s solution.
    fn moved(&self, t: &Trajectory, system: &Band, alpha: f64) -> Trajectory {
        let Layout { nx, nu, steps, .. } = self.layout;
        let mut next = t.clone();
        for k in 0..steps {
            for j in 0..nu {
                next.u[k * nu + j] += alpha * system.rhs[self.layout.u(k, j)];
            }
            for i in 0..nx {
                if let Some(col) = self.layout.x(k, i) {
                    next.x[k * nx + i] += alpha * system.rhs[col];
                }
            }
        }
        if self.free_time {
            // The upper bound is hard (`TrajoptParams::time_scale_bounds`); below the lower one
            // its inequality pulls τ_k back.
            let (lo, hi) = self.params.time_scale_bounds;
            for k in 0..steps {
                let moved = t.scales[k] + alpha * system.rhs[self.layout.scale(k)];
                next.scales[k] = moved.clamp(0.5 * lo / t.s, hi / t.s);
            }
        }
        next
    }
}

/// One phase of the augmented-Lagrangian method from `t` (free or fixed time): the Gauss–Newton
/// steps used and whether the violations ended below the phase's tolerance.
pub(super) fn solve(phase: Phase, t: &mut Trajectory, stats: &mut QpStats) -> (usize, bool) {
    let Phase {
        problem,
        free_time,
        params,
        deadline,
    } = phase;
    if free_time && t.scales.len() != t.steps() {
        // From a uniform scaling s to one per step (s stays as their unit).
        t.scales = vec![1.0; t.steps()];
    }
    let setup = Setup::new(problem, params, free_time, t.steps());
    let (layout, nx) = (setup.layout, setup.layout.nx);
    let tolerance = params.phase_tolerance(free_time);
    let mut m = Multipliers {
        dynamics: vec![0.0; layout.steps * nx],
        inequalities: vec![0.0; setup.inequality_rows()],
        penalty: INITIAL_PENALTY,
    };
    let mut system = Band::new(layout.len(), layout.bandwidth());
    let mut gradient = Vec::with_capacity(layout.len());
    // The signed distances of `t`'s states (from its last evaluation) and of a candidate's.
    let (mut distances, mut candidate_distances) = (Vec::new(), Vec::new());
    let (mut current, walked) = setup.evaluate(t, &m, UNCAPPED, &mut distances);
    stats.evaluated_steps += walked;
    let mut floor = m.merit_floor();
    let mut damping = 1e-6;
    let mut steps = 0;
    let violation = |e: &Evaluation| e.dynamics.max(e.inequality);
    let mut last_violation = violation(&current);
    // The lowest violation at the largest penalty, and the outer iterations since it halved.
    let (mut lowest_at_max, mut stalled) = (f64::INFINITY, 0);
    while steps < params.max_newton_steps && Instant::now() < deadline {
        // Inner loop: damped Gauss–Newton on the augmented Lagrangian with fixed multipliers,
        // until the merit settles (then the iterate is near a minimizer, not only feasible).
        let mut settled = false;
        for _ in 0..INNER_STEPS {
            if steps >= params.max_newton_steps {
                break;
            }
            steps += 1;
            setup.assemble(t, &m, &distances, &mut system);
            let gradient_norm = system.rhs.iter().fold(0.0, |a: f64, v| a.max(v.abs()));
            for i in 0..layout.len() {
                system.add(i, i, damping * (1.0 + system.diagonal(i)));
            }
            // The gradient, kept for the slope: solving overwrites it with the step.
            gradient.clone_from(&system.rhs);
            let clock = Instant::now();
            let solved = system.solve();
            stats.solves += 1;
            stats.factored_steps += layout.steps;
            stats.solve_s += clock.elapsed().as_secs_f64();
            if !solved {
                damping = (damping * 100.0).min(1e6);
                continue;
            }
            // Directional derivative of the merit along the step: −rhsᵀ·step.
            let slope = -gradient
                .iter()
                .zip(&system.rhs)
                .map(|(a, b)| a * b)
                .sum::<f64>();
            let mut alpha: f64 = 1.0;
            let mut accepted = None;
            for _ in 0..10 {
                let candidate = setup.moved(t, &system, alpha);
                let accept_below = current.merit + 1e-4 * alpha * slope;
                let cap = (accept_below, floor);
                let (e, walked) = setup.evaluate(&candidate, &m, cap, &mut candidate_distances);
                stats.evaluated_steps += walked;
                if e.merit <= accept_below {
                    accepted = Some((candidate, e));
                    break;
                }
                alpha *= 0.5;
            }
            let Some((candidate, e)) = accepted else {
                damping = (damping * 10.0).min(1e6);
                if gradient_norm <= 1e-9 {
                    settled = true;
                    break;
                }
                continue;
            };
            let decrease = current.merit - e.merit;
            *t = candidate;
            current = e;
            std::mem::swap(&mut distances, &mut candidate_distances);
            damping = if alpha == 1.0 {
                (damping / 10.0).max(1e-9)
            } else {
                damping
            };
            if decrease <= SETTLED * current.merit.abs().max(1.0) {
                settled = true;
                break;
            }
        }
        let v = violation(&current);
        if v <= tolerance && settled {
            return (steps, true);
        }
        if let Some(limit) = params.stall_limit
            && m.penalty >= MAX_PENALTY
        {
            if v < 0.5 * lowest_at_max {
                (lowest_at_max, stalled) = (v, 0);
            } else {
                stalled += 1;
                if stalled >= limit {
                    return (steps, false);
                }
            }
        }
        // Outer update: first-order multiplier estimates; a larger penalty where progress stalled.
        update_multipliers(&setup, t, &distances, &mut m);
        if v > 0.25 * last_violation {
            m.penalty = (m.penalty * PENALTY_GROWTH).min(MAX_PENALTY);
        }
        last_violation = v;
        let walked;
        (current, walked) = setup.evaluate(t, &m, UNCAPPED, &mut distances);
        stats.evaluated_steps += walked;
        floor = m.merit_floor();
    }
    (steps, violation(&current) <= tolerance)
}

/// λ ← λ + μ·c, ν ← max(0, ν + μ·g).
fn update_multipliers(
    setup: &Setup,
    t: &Trajectory,
    distances: &[SignedDistance],
    m: &mut Multipliers,
) {
    struct Update<'a> {
        m: &'a mut Multipliers,
    }
    impl Sink for Update<'_> {
        fn dynamics(&mut self, row: usize, c: f64, _: &[(usize, f64)]) {
            self.m.dynamics[row] += self.m.penalty * c;
        }
        fn inequality(&mut self, row: usize, g: f64, _: &[(usize, f64)]) {
            let nu = &mut self.m.inequalities[row];
            *nu = (*nu + self.m.penalty * g).max(0.0);
        }
        fn wants_derivatives(&self) -> bool {
            false
        }
    }
    setup.constraints(t, &mut Update { m }, Distances::Stored(distances));
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A robot's short trajectory past a box obstacle, some footprint parts inside the margin,
    /// off the dynamics and with uneven time scalings: every kind of term is active.
    fn near_an_obstacle(name: &str) -> (Problem, Trajectory) {
        let robot = crate::robot::robot_by_name(name).unwrap();
        let (nx, nu) = (robot.nx(), robot.nu());
        let zeros = |n: usize| vec!["0"; n].join(", ");
        let text = format!(
            "environment:\n  min: [0, 0]\n  max: [6, 6]\n  obstacles:\n    - {{type: box, center: [2.0, 1.3], size: [0.6, 0.4]}}\nrobots:\n  - {{type: {name}, start: [1, 1, {}], goal: [3, 1, {}]}}\n",
            zeros(nx - 2),
            zeros(nx - 2)
        );
        let problem = Problem::from_yaml(&text, "gradient.yaml").unwrap();
        let steps = 12;
        let mut t = Trajectory {
            nx,
            nu,
            x: Vec::new(),
            u: Vec::new(),
            s: 0.9,
            scales: (0..steps).map(|k| 1.0 + 0.1 * (k as f64).cos()).collect(),
        };
        for k in 0..=steps {
            let mut x = vec![0.0; nx];
            x[0] = 1.0 + 0.17 * k as f64;
            x[1] = 1.0 + 0.02 * (k as f64).sin();
            for (i, v) in x.iter_mut().enumerate().skip(2) {
                *v = 0.05 * ((k + i) as f64).cos();
            }
            t.x.extend(x);
        }
        for k in 0..steps {
            t.u.extend((0..nu).map(|j| 0.3 * ((k * 3 + j) as f64).sin()));
        }
        (problem, t)
    }

    /// Nonzero multipliers on every row, some of them on inactive inequalities.
    fn active_multipliers(setup: &Setup) -> Multipliers {
        let rows = setup.inequality_rows();
        Multipliers {
            dynamics: (0..setup.layout.steps * setup.layout.nx)
                .map(|i| (i as f64 * 0.7).sin())
                .collect(),
            inequalities: (0..rows).map(|i| 0.1 * (i % 3) as f64).collect(),
            penalty: 10.0,
        }
    }

    /// An evaluation capped at a value stops early only when the merit exceeds it, and otherwise
    /// gives the full evaluation's merit to the last bit (so the line search decides as
    /// without the cap); a cap far below stops it before the clearance queries of most states.
    #[test]
    fn a_capped_evaluation_stops_only_above_its_cap() {
        for name in crate::robot::robot_names() {
            let (problem, mut t) = near_an_obstacle(name);
            let params = TrajoptParams::default();
            let setup = Setup::new(&problem, &params, true, t.steps());
            let m = active_multipliers(&setup);
            let floor = m.merit_floor();
            // A large step off the trajectory: its bounds' and dynamics' terms dominate.
            t.u.iter_mut().for_each(|v| *v += 10.0);
            let (full, all) = setup.evaluate(&t, &m, UNCAPPED, &mut Vec::new());
            assert_eq!(all, t.steps(), "{name}");
            assert!(full.merit.is_finite() && floor < 0.0, "{name}");
            for cap in [-1e9, 0.0, 0.5, 0.99, 1.0, 1.01, 2.0].map(|f| f * full.merit) {
                let (capped, walked) = setup.evaluate(&t, &m, (cap, floor), &mut Vec::new());
                if capped.merit.is_finite() {
                    assert_eq!(capped.merit.to_bits(), full.merit.to_bits(), "{name} {cap}");
                    assert_eq!(walked, all, "{name} {cap}");
                } else {
                    assert!(full.merit > cap, "{name}: stopped below its cap {cap}");
                }
            }
            let (_, walked) = setup.evaluate(&t, &m, (-1e9, floor), &mut Vec::new());
            assert!(walked < all / 2, "{name}: walked {walked} of {all} states");
        }
    }

    /// The normal equations' right-hand side is −∇ of the augmented Lagrangian: checked against
    /// central differences of the merit, per robot, near an obstacle, with active multipliers.
    #[test]
    fn the_assembled_gradient_matches_central_differences() {
        for name in crate::robot::robot_names() {
            let (problem, t) = near_an_obstacle(name);
            let (nx, nu, steps) = (t.nx, t.nu, t.steps());
            let params = TrajoptParams::default();
            let setup = Setup::new(&problem, &params, true, steps);
            let m = active_multipliers(&setup);
            let mut system = Band::new(setup.layout.len(), setup.layout.bandwidth());
            let mut distances = Vec::new();
            setup.evaluate(&t, &m, UNCAPPED, &mut distances);
            setup.assemble(&t, &m, &distances, &mut system);
            let inside = distances
                .iter()
                .filter(|d| d.distance < params.collision_margin);
            assert!(inside.count() > 0, "{name}: no clearance row is active");
            let merit = |t: &Trajectory| setup.evaluate(t, &m, UNCAPPED, &mut Vec::new()).0.merit;
            let h = 1e-6;
            let mut checked = 0;
            let mut check = |analytic: f64, plus: Trajectory, minus: Trajectory, what: String| {
                let numeric = (merit(&plus) - merit(&minus)) / (2.0 * h);
                let scale = 1.0 + numeric.abs();
                assert!(
                    (-analytic - numeric).abs() <= 1e-4 * scale,
                    "{name} {what}: analytic {} numeric {numeric}",
                    -analytic
                );
                checked += 1;
            };
            for k in 0..steps {
                for j in 0..nu {
                    let (mut plus, mut minus) = (t.clone(), t.clone());
                    plus.u[k * nu + j] += h;
                    minus.u[k * nu + j] -= h;
                    let analytic = system.rhs[setup.layout.u(k, j)];
                    check(analytic, plus, minus, format!("u[{k}][{j}]"));
                }
                for i in 0..nx {
                    let Some(col) = setup.layout.x(k, i) else {
                        continue;
                    };
                    let (mut plus, mut minus) = (t.clone(), t.clone());
                    plus.x[k * nx + i] += h;
                    minus.x[k * nx + i] -= h;
                    check(system.rhs[col], plus, minus, format!("x[{k}][{i}]"));
                }
            }
            for k in 0..steps {
                let (mut plus, mut minus) = (t.clone(), t.clone());
                plus.scales[k] += h;
                minus.scales[k] -= h;
                let analytic = system.rhs[setup.layout.scale(k)];
                check(analytic, plus, minus, format!("tau[{k}]"));
            }
            assert!(checked > steps * (nu + 1));
        }
    }
}
