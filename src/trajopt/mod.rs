//! Trajectory optimization: repairs a δ-discontinuous search result into a trajectory that follows
//! the Euler dynamics, starts at the start, ends at the goal and keeps every footprint part clear.
//!
//! Two methods solve the same problem over x₀..x_K, u₀..u_{K−1} and the time scaling (dt' = s·dt;
//! the augmented Lagrangian scales each step k by s·τ_k):
//! the augmented Lagrangian on banded normal equations (`al`, the default: one banded Cholesky
//! factorization per Gauss–Newton step, O(K·n³)), and sequential quadratic programming on Clarabel
//! (DESIGN.md, "Trajectory optimization"; `qp`): each iteration linearizes the dynamics and the
//! signed distances around the current trajectory and solves a QP with a trust region, the
//! dynamics and collision constraints made elastic by ℓ1-penalized slacks, keeping a step when it
//! lowers the ℓ1 merit. With free time, the result is resampled to dt and optimized again with
//! s = 1, so the output is plain Euler at the robot's dt. Angles are optimized unwrapped
//! (continuous) and wrapped at the end.

mod al;
mod banded;
mod qp;

use std::time::Instant;

use crate::check::{CheckOptions, check_trajectory};
use crate::problem::{Problem, SignedDistance};
use crate::robot::{MAX_NX, MAX_PARTS, Robot, wrap_angle};

pub use qp::QpStats;

/// A `TrajoptParams::time_scale_smoothing` that holds the steps' time scalings together: one
/// time scaling for the whole trajectory. A failed repair is tried again with it; under a hard
/// bound on the duration (the planner's cap once it has a solution) the steps' own scalings
/// press against the bound and rarely settle within the step budget, so the planner asks for
/// it there.
pub const ONE_TIME_SCALING: f64 = 1e5;

/// Which algorithm repairs a trajectory; both solve the same problem (free final time, exact
/// Euler dynamics at dt in the output, start and goal pinned, bounds, the car's articulation
/// limit, clearance of every footprint part), so they can be compared on the same corpus.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum TrajoptMethod {
    /// Sequential quadratic programming: a general sparse QP per iteration, solved by Clarabel.
    SqpClarabel,
    /// Augmented Lagrangian over multiple shooting: damped Gauss–Newton steps on block-banded
    /// normal equations, one banded Cholesky factorization each. The default: on the corpus it
    /// is 9–13× faster than the SQP was and solves more (`cargo bench --bench trajopt`).
    #[default]
    AugmentedLagrangian,
}

impl TrajoptMethod {
    /// Every method, the reference (today's SQP) first.
    pub const ALL: [TrajoptMethod; 2] = [
        TrajoptMethod::SqpClarabel,
        TrajoptMethod::AugmentedLagrangian,
    ];

    /// The name used in configs and reports.
    pub fn name(self) -> &'static str {
        match self {
            TrajoptMethod::SqpClarabel => "sqp-clarabel",
            TrajoptMethod::AugmentedLagrangian => "augmented-lagrangian",
        }
    }
}

/// Parameters of the optimizer.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajoptParams {
    /// The algorithm.
    pub method: TrajoptMethod,
    /// Most SQP iterations per phase (free time, then fixed time).
    pub max_iterations: usize,
    /// Most Gauss–Newton steps per phase of the augmented-Lagrangian method (each one banded
    /// factorization, far cheaper than an SQP iteration).
    pub max_newton_steps: usize,
    /// Initial trust-region half width on every state and control component.
    pub trust_region: f64,
    /// ℓ1 penalty weight ρ on dynamics residuals and collision violations.
    pub penalty: f64,
    /// Weight of the duration s·K·dt (s) in the objective.
    pub time_weight: f64,
    /// Weight of Σ‖u_k‖² in the objective.
    pub control_weight: f64,
    /// Clearance (m) the optimizer asks of every footprint part.
    pub collision_margin: f64,
    /// Obstacles farther than this (m) from a part are left out of the SQP's QP (the augmented
    /// Lagrangian needs no such distance: its multipliers say how far a clearance matters).
    pub collision_activation: f64,
    /// Range of the time scaling s (of every step's, s·τ_k, in the augmented Lagrangian); the
    /// upper bound is hard (no output is longer than ⌈hi·K⌉
    /// steps for a K-step guess), so a caller can rule out repairs too long to be of use.
    pub time_scale_bounds: (f64, f64),
    /// Trust-region half width of the time scaling s, relative to the one on states and controls.
    pub time_scale_step: f64,
    /// Weight of Σ (τ_{k+1} − τ_k)² in the augmented Lagrangian's free-time objective: the
    /// steps' time scalings vary smoothly along the trajectory (left free they swing between
    /// their bounds and the phase stalls; on the optimizer's corpus 10–1000 solve alike, less
    /// fails more entries), and a very large weight makes them one.
    pub time_scale_smoothing: f64,
    /// Time scaling the free-time phase starts from (the search result's duration times this).
    pub initial_time_scale: f64,
    /// Stop when the largest constraint violation is below this and the merit has settled. The
    /// output is rolled out from the start with the optimized controls (exact Euler), so this
    /// bounds how far the rolled-out end drifts from the goal, not the dynamics residual.
    pub tolerance: f64,
    /// The same for the free-time phase, which the fixed-time phase refines.
    pub free_time_tolerance: f64,
    /// Outer iterations of the augmented Lagrangian at its largest penalty that may pass without
    /// halving the lowest violation seen there before the phase gives up (None: it runs to
    /// `max_newton_steps`). A repair that cannot close its jumps stalls at a violation of
    /// 1e-3–1e-2 and wanders for the rest of its steps: where many repairs compete (the
    /// planner's after its first solution, under the cost cap), ending it frees the time for
    /// the next search; where one must succeed, persistence sometimes pays.
    pub stall_limit: Option<usize>,
    /// Wall-time limit for one call (s).
    pub time_limit_s: f64,
}

impl Default for TrajoptParams {
    fn default() -> Self {
        TrajoptParams {
            method: TrajoptMethod::default(),
            max_iterations: 40,
            max_newton_steps: 300,
            trust_region: 0.5,
            penalty: 100.0,
            time_weight: 1.0,
            control_weight: 1e-2,
            collision_margin: 0.01,
            collision_activation: 0.3,
            time_scale_bounds: (0.3, 4.0),
            time_scale_step: 0.2,
            time_scale_smoothing: 100.0,
            initial_time_scale: 1.0,
            tolerance: 1e-4,
            free_time_tolerance: 1e-3,
            stall_limit: None,
            time_limit_s: 5.0,
        }
    }
}

impl TrajoptParams {
    /// The violation tolerance of a phase: the free-time phase only has to get close, since the
    /// fixed-time phase that follows (after resampling) makes the dynamics exact.
    pub fn phase_tolerance(&self, free_time: bool) -> f64 {
        if free_time {
            self.free_time_tolerance
        } else {
            self.tolerance
        }
    }
}

/// What the optimizer returns.
#[derive(Debug, Clone, PartialEq)]
pub struct TrajoptResult {
    /// States x₀..x_K: the controls rolled out from the start with the robot's `step` (exact
    /// Euler at dt, angles wrapped).
    pub states: Vec<Vec<f64>>,
    /// Controls u₀..u_{K−1}.
    pub actions: Vec<Vec<f64>>,
    /// True when every phase ended within its tolerance (`free_time_tolerance` for the
    /// free-time phase, `tolerance` for the fixed-time one).
    pub converged: bool,
    /// SQP iterations over both phases.
    pub iterations: usize,
    /// Largest dynamics residual / collision violation of the optimizer's last iterate (before
    /// the rollout).
    pub max_violation: f64,
    /// Distance (robot metric) of the rolled-out final state from the goal.
    pub goal_error: f64,
    /// Time scaling found by the free-time phase (1 = the initial duration; the mean over the
    /// steps where each step has its own).
    pub time_scale: f64,
    /// True when the output passes `check` with its default options: the planner's acceptance
    /// test, run once here, where the candidates are compared by it.
    pub feasible: bool,
    /// Time inside the QP solver and in total (s).
    pub qp: QpStats,
}

/// A trajectory in the optimizer's coordinates: flattened, angles continuous.
#[derive(Debug, Clone)]
pub(crate) struct Trajectory {
    pub(crate) nx: usize,
    pub(crate) nu: usize,
    pub(crate) x: Vec<f64>,
    pub(crate) u: Vec<f64>,
    pub(crate) s: f64,
    /// Per-step factors on s (empty: all 1): step k lasts s·scales[k]·dt. The augmented
    /// Lagrangian's free-time phase optimizes them, so a jump can buy time where it is
    /// rather than by slowing the whole trajectory.
    pub(crate) scales: Vec<f64>,
}

impl Trajectory {
    pub(crate) fn steps(&self) -> usize {
        self.u.len() / self.nu
    }
    pub(crate) fn state(&self, k: usize) -> &[f64] {
        &self.x[k * self.nx..(k + 1) * self.nx]
    }
    pub(crate) fn action(&self, k: usize) -> &[f64] {
        &self.u[k * self.nu..(k + 1) * self.nu]
    }
    /// Step k's duration in units of dt.
    pub(crate) fn step_scale(&self, k: usize) -> f64 {
        self.s * self.scales.get(k).copied().unwrap_or(1.0)
    }
    /// The whole duration in units of dt.
    pub(crate) fn duration_steps(&self) -> f64 {
        (0..self.steps()).map(|k| self.step_scale(k)).sum()
    }
}

/// Makes the angle components continuous along the trajectory (and the car's trailer angle
/// continuous relative to the car's heading, so the angle-difference limit stays linear).
fn unwrap(robot: &dyn Robot, states: &[Vec<f64>]) -> Vec<f64> {
    let nx = robot.nx();
    let mut out: Vec<f64> = Vec::with_capacity(states.len() * nx);
    for (k, x) in states.iter().enumerate() {
        for i in 0..nx {
            let v = if k > 0 && robot.angle_indices().contains(&i) {
                let prev = out[(k - 1) * nx + i];
                prev + wrap_angle(x[i] - prev)
            } else {
                x[i]
            };
            out.push(v);
        }
        if let Some(c) = robot.angle_difference_limit() {
            let first = out[k * nx + c.a];
            out[k * nx + c.b] = first + wrap_angle(x[c.b] - first);
        }
    }
    out
}

/// The representative of `target` whose angles are nearest to `near`'s.
fn nearest_representative(robot: &dyn Robot, target: &[f64], near: &[f64]) -> Vec<f64> {
    let mut out = target.to_vec();
    for &i in robot.angle_indices() {
        out[i] = near[i] + wrap_angle(target[i] - near[i]);
    }
    if let Some(c) = robot.angle_difference_limit() {
        out[c.b] = out[c.a] + wrap_angle(target[c.b] - target[c.a]);
    }
    out
}

/// Per step: the dynamics residual x_{k+1} − x_k − s·dt·f(x_k, u_k) (ℓ1 norm) and, per state and
/// part, how far it is inside the margin; their sums weighted by ρ plus the objective make the merit.
pub(crate) fn merit(problem: &Problem, t: &Trajectory, params: &TrajoptParams) -> (f64, f64) {
    let world = problem.world();
    let robot = problem.robot.as_ref();
    let (nx, dt) = (robot.nx(), robot.dt());
    let mut f = [0.0; MAX_NX];
    let mut violation_sum = 0.0;
    let mut violation_max: f64 = 0.0;
    for k in 0..t.steps() {
        robot.velocity(t.state(k), t.action(k), &mut f[..nx]);
        for (i, fi) in f[..nx].iter().enumerate() {
            let r = (t.x[(k + 1) * nx + i] - t.x[k * nx + i] - t.step_scale(k) * dt * fi).abs();
            violation_sum += r;
            violation_max = violation_max.max(r);
        }
    }
    let mut sds = [SignedDistance::NONE; MAX_PARTS];
    for k in 0..=t.steps() {
        let n = world.part_signed_distances(robot, t.state(k), &mut sds);
        for sd in &sds[..n] {
            let inside = (params.collision_margin - sd.distance).max(0.0);
            violation_sum += inside;
            violation_max = violation_max.max(inside);
        }
    }
    let objective = params.time_weight * t.duration_steps() * dt
        + params.control_weight * t.u.iter().map(|v| v * v).sum::<f64>();
    (objective + params.penalty * violation_sum, violation_max)
}

/// What every phase of either method works on: the problem (with its collision world), whether
/// the time is free, the parameters and the call's deadline.
#[derive(Clone, Copy)]
struct Phase<'a> {
    problem: &'a Problem,
    free_time: bool,
    params: &'a TrajoptParams,
    deadline: Instant,
}

/// One SQP phase from `t`; returns the iterations used and whether it converged.
fn sqp(phase: Phase, t: &mut Trajectory, workspace: &mut qp::QpWorkspace) -> (usize, bool) {
    let Phase {
        problem,
        free_time,
        params,
        deadline,
    } = phase;
    let tolerance = params.phase_tolerance(free_time);
    let mut radius = params.trust_region;
    let (mut current, _) = merit(problem, t, params);
    workspace.stats.evaluated_steps += t.steps();
    let mut iterations = 0;
    while iterations < params.max_iterations && Instant::now() < deadline {
        iterations += 1;
        let Some((candidate, predicted)) =
            qp::step(workspace, problem, t, free_time, radius, params)
        else {
            radius *= 0.5;
            if radius < 1e-6 {
                break;
            }
            continue;
        };
        let (value, violation) = merit(problem, &candidate, params);
        workspace.stats.evaluated_steps += candidate.steps();
        let step = candidate
            .x
            .iter()
            .zip(&t.x)
            .chain(candidate.u.iter().zip(&t.u))
            .map(|(a, b)| (a - b).abs())
            .fold((candidate.s - t.s).abs(), f64::max);
        // Trust-region update from the ratio of the actual to the predicted merit decrease: grow
        // only when the model was good and the step was held back by the region, shrink below
        // the step actually taken when the model was poor (a radius larger than the step would
        // reproduce the same rejected step).
        let ratio = (current - value) / (current - predicted).max(1e-12);
        if value <= current + 1e-12 {
            let settled = current - value <= 1e-3 * current.abs().max(1.0) || step <= 1e-4;
            *t = candidate;
            current = value;
            if violation <= tolerance && settled {
                return (iterations, true);
            }
            if ratio > 0.75 && step >= 0.9 * radius {
                radius = (radius * 2.0).min(params.trust_region * 4.0);
            } else if ratio < 0.25 {
                radius = 0.5 * radius.min(step.max(1e-6));
            }
        } else {
            radius = 0.3 * radius.min(step);
            if radius < 1e-7 {
                let (_, violation) = merit(problem, t, params);
                return (iterations, violation <= tolerance);
            }
        }
    }
    let (_, violation) = merit(problem, t, params);
    (iterations, violation <= tolerance)
}

/// One phase (free or fixed time) by the chosen method: iterations used and convergence.
fn run_phase(phase: Phase, t: &mut Trajectory, workspace: &mut qp::QpWorkspace) -> (usize, bool) {
    match phase.params.method {
        TrajoptMethod::SqpClarabel => sqp(phase, t, workspace),
        TrajoptMethod::AugmentedLagrangian => al::solve(phase, t, &mut workspace.stats),
    }
}

/// Resamples a time-scaled trajectory to the robot's dt: K' = ⌈duration⌉ steps (rounding up
/// keeps the time that a result at its control limits needs), states interpolated linearly in
/// time, each new step's control the time-weighted mean of the old ones it spans.
fn resample(t: &Trajectory) -> Trajectory {
    let (nx, nu, steps) = (t.nx, t.nu, t.steps());
    let duration = t.duration_steps(); // in units of dt
    let new_steps = ((duration - 1e-6).ceil() as usize).max(1);
    let width = duration / new_steps as f64;
    // Old step k spans [begins[k], begins[k + 1]) of the duration.
    let mut begins = Vec::with_capacity(steps + 1);
    begins.push(0.0);
    for k in 0..steps {
        begins.push(begins[k] + t.step_scale(k));
    }
    let at = |time: f64, k: &mut usize| {
        while *k + 1 < steps && time >= begins[*k + 1] {
            *k += 1;
        }
    };
    let mut x = Vec::with_capacity((new_steps + 1) * nx);
    let mut u = vec![0.0; new_steps * nu];
    let mut k = 0;
    for j in 0..=new_steps {
        let time = j as f64 * width;
        at(time, &mut k);
        let w = ((time - begins[k]) / t.step_scale(k)).clamp(0.0, 1.0);
        for i in 0..nx {
            x.push((1.0 - w) * t.x[k * nx + i] + w * t.x[(k + 1) * nx + i]);
        }
    }
    let mut k = 0;
    for j in 0..new_steps {
        let (from, to) = (j as f64 * width, (j + 1) as f64 * width);
        at(from, &mut k);
        let mut old = k;
        while old < steps && begins[old] < to {
            let overlap = to.min(begins[old + 1]) - from.max(begins[old]);
            for (v, a) in u[j * nu..(j + 1) * nu].iter_mut().zip(t.action(old)) {
                *v += overlap.max(0.0) / width * a;
            }
            old += 1;
        }
    }
    Trajectory {
        nx,
        nu,
        x,
        u,
        s: 1.0,
        scales: Vec::new(),
    }
}

/// Repairs `states`/`actions` (e.g. a db-A* result) into a trajectory from the problem's start to
/// its goal. With `free_time`, the duration is optimized too, then resampled to dt; a result that
/// got longer than its guess is optimized again from itself while that shortens it, and the
/// shortest output that passes `check` is returned. A guess that is empty, of the wrong
/// dimensions or not finite gives a failed result (the start alone, `converged` false), never a
/// panic.
pub fn optimize(
    problem: &Problem,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    free_time: bool,
    params: &TrajoptParams,
) -> TrajoptResult {
    let clock = Instant::now();
    let deadline = clock + std::time::Duration::from_secs_f64(params.time_limit_s.max(0.0));
    let robot = problem.robot.as_ref();
    if !valid_guess(robot, states, actions) {
        // Nothing to repair: the start alone, marked as failed.
        return TrajoptResult {
            states: vec![problem.start.clone()],
            actions: Vec::new(),
            converged: false,
            iterations: 0,
            max_violation: f64::INFINITY,
            goal_error: robot.distance(&problem.start, &problem.goal),
            time_scale: 1.0,
            feasible: false,
            qp: QpStats {
                total_s: clock.elapsed().as_secs_f64(),
                ..QpStats::default()
            },
        };
    }
    let guess = pinned_guess(problem, states, actions);
    let mut workspace = qp::QpWorkspace::default();
    let mut iterations = 0;
    let mut attempt = |guess: &Trajectory, params: &TrajoptParams| {
        let repaired = repair(problem, guess, free_time, params, deadline, &mut workspace);
        iterations += repaired.iterations;
        Candidate::new(problem, repaired, params)
    };
    let mut best = attempt(&guess, params);
    if free_time
        && !best.result.feasible
        && params.method == TrajoptMethod::AugmentedLagrangian
        && params.time_scale_smoothing < ONE_TIME_SCALING
        && Instant::now() < deadline
    {
        // Time where the jumps are can settle too short to close them; one time scaling for
        // the whole trajectory (the steps' held together) buys it everywhere.
        let uniform = TrajoptParams {
            time_scale_smoothing: ONE_TIME_SCALING,
            ..*params
        };
        best = best.or_shorter(attempt(&guess, &uniform));
    }
    // Given room, the free-time phase may buy the closing of a jump with time (a longer step is
    // more control authority) and settle in a slow local optimum: 2–4× the search's duration on
    // the car's parallel parking. Such a result is optimized again from itself, where fresh
    // multipliers let the duration's gradient act, for as long as that shortens it; the
    // shortest output that passes `check` wins. Bounded by passes and Newton steps, not by wall
    // time, so the result does not depend on the machine's speed (unless the call's own time
    // limit is reached).
    if free_time && best.repair.time_scale > LENGTHENED {
        // The bound on s holds for the output: a pass may scale its own guess by up to the
        // bound (s often grows before it shrinks), but an output longer than the original
        // guess allowed is not taken.
        let most = (params.time_scale_bounds.1 * actions.len() as f64 - 1e-6).ceil() as usize;
        for _ in 0..MAX_REOPTIMIZATIONS {
            if Instant::now() >= deadline {
                break;
            }
            let (steps, time_scale) = (best.result.actions.len(), best.result.time_scale);
            let mut again = attempt(&best.repair.trajectory, params);
            again.result.time_scale *= time_scale;
            if again.result.actions.len() <= most {
                best = best.or_shorter(again);
            }
            if best.result.actions.len() >= steps {
                break;
            }
        }
    }
    let mut result = best.result;
    result.iterations = iterations;
    result.qp = workspace.stats;
    result.qp.total_s = clock.elapsed().as_secs_f64();
    result
}

/// Looks for a shorter trajectory than a feasible one (`states`/`actions`, as `optimize`
/// returns them): a free-time repair often ends at its bound on the time scaling, since closing
/// the jumps is easier with more time and the duration's gradient is weak against the
/// constraints'. The trajectory is compressed in time and repaired with the time fixed, which
/// comes out shorter or fails: a line search on the duration, from the first of `SHORTENINGS`
/// of the steps, moving to the next after each failure. Returns the shortest result that passes
/// `check` if one is shorter than the input, and the work done either way.
pub fn shorten(
    problem: &Problem,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    params: &TrajoptParams,
) -> (Option<TrajoptResult>, QpStats) {
    let clock = Instant::now();
    let deadline = clock + std::time::Duration::from_secs_f64(params.time_limit_s.max(0.0));
    let mut workspace = qp::QpWorkspace::default();
    let mut shortest: Option<Candidate> = None;
    let mut iterations = 0;
    if !actions.is_empty() && valid_guess(problem.robot.as_ref(), states, actions) {
        let attempt = TrajoptParams {
            max_newton_steps: SHORTENING_NEWTON_STEPS,
            max_iterations: SHORTENING_SQP_ITERATIONS,
            ..*params
        };
        let mut current = pinned_guess(problem, states, actions);
        let (mut level, mut attempts) = (0, 0);
        while level < SHORTENINGS.len() && attempts < MAX_SHORTENING_ATTEMPTS {
            let mut compressed = current.clone();
            compressed.s = SHORTENINGS[level];
            let guess = resample(&compressed);
            if guess.steps() >= current.steps() || Instant::now() >= deadline {
                break;
            }
            attempts += 1;
            let repaired = repair(problem, &guess, false, &attempt, deadline, &mut workspace);
            iterations += repaired.iterations;
            let candidate = Candidate::new(problem, repaired, params);
            workspace.stats.evaluated_steps += candidate.result.actions.len();
            if candidate.result.feasible {
                current = candidate.repair.trajectory.clone();
                shortest = Some(candidate);
            } else {
                level += 1;
            }
        }
    }
    workspace.stats.total_s = clock.elapsed().as_secs_f64();
    let shorter = shortest.map(|c| TrajoptResult {
        time_scale: c.result.actions.len() as f64 / actions.len() as f64,
        iterations,
        qp: workspace.stats,
        ..c.result
    });
    (shorter, workspace.stats)
}

/// Whether `states`/`actions` can be a guess: one more state than actions, each of the robot's
/// dimension and finite.
fn valid_guess(robot: &dyn Robot, states: &[Vec<f64>], actions: &[Vec<f64>]) -> bool {
    let finite = |v: &Vec<f64>, n: usize| v.len() == n && v.iter().all(|c| c.is_finite());
    states.len() == actions.len() + 1
        && states.iter().all(|x| finite(x, robot.nx()))
        && actions.iter().all(|u| finite(u, robot.nu()))
}

/// The optimizer's start from `states`/`actions`: angles unwrapped, the start pinned exactly and
/// the last state moved to the goal's representative nearest it.
fn pinned_guess(problem: &Problem, states: &[Vec<f64>], actions: &[Vec<f64>]) -> Trajectory {
    let robot = problem.robot.as_ref();
    let (nx, nu) = (robot.nx(), robot.nu());
    let mut x = unwrap(robot, states);
    let first = nearest_representative(robot, &problem.start, &x[..nx]);
    x[..nx].copy_from_slice(&first);
    let last = x.len() - nx;
    let goal = nearest_representative(robot, &problem.goal, &x[last..]);
    x[last..].copy_from_slice(&goal);
    Trajectory {
        nx,
        nu,
        x,
        u: actions.concat(),
        s: 1.0,
        scales: Vec::new(),
    }
}

/// One repair of a guess: with free time, a free-time phase, the result resampled to dt and a
/// fixed-time phase; else the fixed-time phase alone.
struct Repair {
    trajectory: Trajectory,
    iterations: usize,
    converged: bool,
    time_scale: f64,
}

/// Repairs `guess` by the chosen method (see `Repair`).
fn repair(
    problem: &Problem,
    guess: &Trajectory,
    free_time: bool,
    params: &TrajoptParams,
    deadline: Instant,
    workspace: &mut qp::QpWorkspace,
) -> Repair {
    let robot = problem.robot.as_ref();
    let nx = robot.nx();
    let phase = |free_time| Phase {
        problem,
        free_time,
        params,
        deadline,
    };
    let mut t = guess.clone();
    let (mut iterations, mut converged, mut time_scale) = (0, true, 1.0);
    if t.steps() > 0 {
        if free_time {
            t.s = params.initial_time_scale;
            let (n, ok) = run_phase(phase(true), &mut t, workspace);
            iterations += n;
            time_scale = t.duration_steps() / t.steps() as f64;
            converged &= ok;
            t = resample(&t);
            let last = t.x.len() - nx;
            let goal = nearest_representative(robot, &problem.goal, &t.x[last..]);
            t.x[last..].copy_from_slice(&goal);
        }
        let (n, ok) = run_phase(phase(false), &mut t, workspace);
        iterations += n;
        converged &= ok;
    }
    Repair {
        trajectory: t,
        iterations,
        converged,
        time_scale,
    }
}

/// A repair, its output and whether `check` accepts that output: candidates are compared by
/// the planner's own acceptance test.
struct Candidate {
    repair: Repair,
    result: TrajoptResult,
}

impl Candidate {
    fn new(problem: &Problem, repair: Repair, params: &TrajoptParams) -> Self {
        let mut result = output(problem, &repair, params);
        result.feasible = check_trajectory(
            problem,
            &result.states,
            &result.actions,
            &CheckOptions::default(),
        )
        .feasible;
        Candidate { repair, result }
    }

    /// `other` if it passes `check` and is shorter (or this one fails), else this one.
    fn or_shorter(self, other: Candidate) -> Candidate {
        let shorter = other.result.actions.len() < self.result.actions.len();
        if other.result.feasible && (shorter || !self.result.feasible) {
            other
        } else {
            self
        }
    }
}

/// A free-time result this much longer than its guess (time scaling s above this) is optimized
/// again from itself.
const LENGTHENED: f64 = 1.1;
/// Most re-optimizations of a lengthened result.
const MAX_REOPTIMIZATIONS: usize = 3;
/// The shares of its steps that `shorten` compresses a feasible result to, in turn: the next
/// after each failed attempt.
const SHORTENINGS: [f64; 4] = [0.85, 0.95, 0.98, 0.99];
/// Most shortening attempts on one trajectory.
const MAX_SHORTENING_ATTEMPTS: usize = 7;
/// Gauss–Newton steps (augmented Lagrangian) of one shortening attempt: a compressed guess that
/// is repairable is repaired within them on the corpus; the rest are given up.
const SHORTENING_NEWTON_STEPS: usize = 100;
/// The same for the SQP's iterations.
const SHORTENING_SQP_ITERATIONS: usize = 15;

/// The output of a repair: controls clamped to their box (the augmented Lagrangian meets the
/// bounds only to its tolerance, and the output, training data among others, must meet them
/// exactly) and rolled out from the start with the robot's `step`. The caller fills in the
/// verdict of `check`, the call's iterations and statistics.
fn output(problem: &Problem, repair: &Repair, params: &TrajoptParams) -> TrajoptResult {
    let robot = problem.robot.as_ref();
    let t = &repair.trajectory;
    let (_, max_violation) = merit(problem, t, params);
    let (u_lb, u_ub) = robot.control_bounds();
    let actions: Vec<Vec<f64>> = (0..t.steps())
        .map(|k| {
            let u = t.action(k).iter().zip(u_lb.iter().zip(u_ub));
            u.map(|(v, (lo, hi))| v.clamp(*lo, *hi)).collect()
        })
        .collect();
    let mut states = Vec::with_capacity(actions.len() + 1);
    states.push(problem.start.clone());
    for u in &actions {
        let mut next = vec![0.0; robot.nx()];
        robot.step(&states[states.len() - 1], u, &mut next);
        states.push(next);
    }
    let goal_error = robot.distance(&states[states.len() - 1], &problem.goal);
    TrajoptResult {
        states,
        actions,
        converged: repair.converged,
        iterations: repair.iterations,
        max_violation,
        goal_error,
        time_scale: repair.time_scale,
        feasible: false,
        qp: QpStats::default(),
    }
}
