//! One SQP step: the QP linearized around the current trajectory, built as sparse triplets and
//! solved with Clarabel.
//!
//! Variables z = [x₀..x_K, u₀..u_{K−1}, s, p, n, c]: states, controls, time scaling, the positive
//! and negative parts of each dynamics residual, and one slack per active collision constraint.
//! Clarabel's form is A·z + slack = b with slack in a cone: zero cone rows are equalities, the
//! nonnegative cone rows read A·z ≤ b.

use std::time::Instant;

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus, SupportedConeT,
};

use super::{Trajectory, TrajoptParams};
use crate::problem::{Problem, SignedDistance};
use crate::robot::{MAX_NX, MAX_PARTS};

/// Time spent in the optimizer.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct QpStats {
    /// QPs solved.
    pub solves: usize,
    /// Solvers set up from scratch; the other solves updated the previous one in place.
    pub setups: usize,
    /// Time inside Clarabel (s).
    pub solve_s: f64,
    /// Trajectory steps factorized: K per solved linear system (a QP, or a Gauss–Newton step's
    /// banded system), the optimizer's main cost; counted for the work-unit durations.
    pub factored_steps: usize,
    /// Trajectory steps evaluated: K per evaluation of the merit (dynamics residuals and the
    /// clearance of every footprint part), the other main cost; fewer for a line-search trial
    /// of the augmented Lagrangian that stopped once its rejection was certain.
    pub evaluated_steps: usize,
    /// Total time of the optimization (s).
    pub total_s: f64,
}

/// The Clarabel solver of the last QP, kept while the QP's shape stays the same: then only the
/// values of A and b are replaced, which skips the setup (allocation, ordering, symbolic
/// factorization) of a new solver.
#[derive(Default)]
pub(super) struct QpWorkspace {
    solver: Option<DefaultSolver<f64>>,
    /// Steps, free time, and the state index of each collision row: what fixes the pattern.
    shape: (usize, bool, Vec<usize>),
    /// Solves and time so far.
    pub(super) stats: QpStats,
}

/// Rows of the constraint matrix under construction, as triplets.
struct Rows {
    i: Vec<usize>,
    j: Vec<usize>,
    v: Vec<f64>,
    b: Vec<f64>,
}

impl Rows {
    fn new() -> Self {
        Rows {
            i: Vec::new(),
            j: Vec::new(),
            v: Vec::new(),
            b: Vec::new(),
        }
    }
    /// Adds the row Σ coef·z[col] (= or ≤) rhs. Zero coefficients are kept as structural
    /// entries, so the sparsity pattern depends only on the problem's shape.
    fn push(&mut self, terms: &[(usize, f64)], rhs: f64) {
        let row = self.b.len();
        for &(col, coef) in terms {
            self.i.push(row);
            self.j.push(col);
            self.v.push(coef);
        }
        self.b.push(rhs);
    }
    fn len(&self) -> usize {
        self.b.len()
    }
}

/// The QP linearized around a trajectory, in Clarabel's form: min ½zᵀPz + qᵀz subject to
/// A z + slack = b, the first `n_eq` rows equalities, the other `n_le` rows A z ≤ b.
pub(super) struct Qp {
    pub(super) p: CscMatrix<f64>,
    pub(super) q: Vec<f64>,
    pub(super) a: CscMatrix<f64>,
    pub(super) b: Vec<f64>,
    pub(super) n_eq: usize,
    pub(super) n_le: usize,
    /// Steps, free time, and the state index of each collision row: what fixes the pattern.
    shape: (usize, bool, Vec<usize>),
}

/// Builds the QP around `t` with trust-region half width `radius`.
pub(super) fn build(
    problem: &Problem,
    t: &Trajectory,
    free_time: bool,
    radius: f64,
    params: &TrajoptParams,
) -> Qp {
    let robot = problem.robot.as_ref();
    let world = problem.world();
    let (nx, nu, dt) = (robot.nx(), robot.nu(), robot.dt());
    let steps = t.steps();
    let xi = |k: usize, i: usize| k * nx + i;
    let ui = |k: usize, j: usize| (steps + 1) * nx + k * nu + j;
    let si = (steps + 1) * nx + steps * nu;
    let pi = |k: usize, i: usize| si + 1 + 2 * (k * nx + i);

    // Active collision constraints: (state index, signed distance, gradient).
    let mut collisions: Vec<(usize, f64, [f64; MAX_NX])> = Vec::new();
    let mut sds = [SignedDistance::NONE; MAX_PARTS];
    for k in 1..steps {
        let x = t.state(k);
        let n = world.part_signed_distances(robot, x, &mut sds);
        for sd in &sds[..n] {
            if sd.distance < params.collision_activation {
                let mut grad = [0.0; MAX_NX];
                world.signed_distance_gradient(robot, x, sd, &mut grad);
                collisions.push((k, sd.distance, grad));
            }
        }
    }
    let ci = |c: usize| si + 1 + 2 * steps * nx + c;
    let n_vars = si + 1 + 2 * steps * nx + collisions.len();

    // Equalities: start, goal, dynamics, fixed s.
    let mut eq = Rows::new();
    for i in 0..nx {
        eq.push(&[(xi(0, i), 1.0)], t.x[xi(0, i)]);
        eq.push(&[(xi(steps, i), 1.0)], t.x[xi(steps, i)]);
    }
    let (mut f, mut fx, mut fu) = ([0.0; MAX_NX], [0.0; MAX_NX * MAX_NX], [0.0; MAX_NX * 2]);
    let mut terms: Vec<(usize, f64)> = Vec::with_capacity(2 * nx + nu + 3);
    for k in 0..steps {
        let (x, u) = (t.state(k), t.action(k));
        robot.velocity(x, u, &mut f[..nx]);
        robot.velocity_jacobians(x, u, &mut fx[..nx * nx], &mut fu[..nx * nu]);
        for i in 0..nx {
            // x_{k+1,i} − x_{k,i} − dt(s̄ A_i x + s̄ B_i u + f̄_i s) + p − n = −dt s̄ (A_i x̄ + B_i ū)
            terms.clear();
            terms.push((xi(k + 1, i), 1.0));
            let mut constant = 0.0;
            for j in 0..nx {
                let a = fx[i * nx + j];
                let coef = -dt * t.s * a + if i == j { -1.0 } else { 0.0 };
                terms.push((xi(k, j), coef));
                constant += a * x[j];
            }
            for j in 0..nu {
                let bij = fu[i * nu + j];
                terms.push((ui(k, j), -dt * t.s * bij));
                constant += bij * u[j];
            }
            terms.push((si, -dt * f[i]));
            terms.push((pi(k, i), 1.0));
            terms.push((pi(k, i) + 1, -1.0));
            eq.push(&terms, -dt * t.s * constant);
        }
    }
    if !free_time {
        eq.push(&[(si, 1.0)], t.s);
    }

    // Inequalities (A z ≤ b): trust region ∩ bounds, articulation, slacks ≥ 0, collisions.
    let mut le = Rows::new();
    let env = &problem.environment();
    let (x_lb, x_ub) = robot.state_bounds();
    let (u_lb, u_ub) = robot.control_bounds();
    for k in 0..=steps {
        for i in 0..nx {
            let v = t.x[xi(k, i)];
            let (mut lo, mut hi) = (v - radius, v + radius);
            let (lb, ub) = if i < 2 {
                (env.min[i], env.max[i])
            } else {
                (x_lb[i], x_ub[i])
            };
            lo = lo.max(lb.min(v));
            hi = hi.min(ub.max(v));
            le.push(&[(xi(k, i), 1.0)], hi);
            le.push(&[(xi(k, i), -1.0)], -lo);
        }
    }
    for k in 0..steps {
        for j in 0..nu {
            let v = t.u[k * nu + j];
            let lo = (v - radius).max(u_lb[j].min(v));
            let hi = (v + radius).min(u_ub[j].max(v));
            le.push(&[(ui(k, j), 1.0)], hi);
            le.push(&[(ui(k, j), -1.0)], -lo);
        }
    }
    if free_time {
        let (lo, hi) = params.time_scale_bounds;
        le.push(
            &[(si, 1.0)],
            (t.s + params.time_scale_step * radius).min(hi).max(t.s),
        );
        le.push(
            &[(si, -1.0)],
            -((t.s - params.time_scale_step * radius).max(lo).min(t.s)),
        );
    }
    if let Some(c) = robot.angle_difference_limit() {
        for k in 0..=steps {
            let d = t.x[xi(k, c.a)] - t.x[xi(k, c.b)];
            le.push(&[(xi(k, c.a), 1.0), (xi(k, c.b), -1.0)], c.limit.max(d));
            le.push(&[(xi(k, c.a), -1.0), (xi(k, c.b), 1.0)], c.limit.max(-d));
        }
    }
    for col in si + 1..n_vars {
        le.push(&[(col, -1.0)], 0.0);
    }
    for (c, (k, distance, grad)) in collisions.iter().enumerate() {
        // d + g·(x − x̄) + c ≥ margin  ⇔  −g·x − c ≤ d − g·x̄ − margin
        terms.clear();
        let mut gx = 0.0;
        for (i, g) in grad[..nx].iter().enumerate() {
            terms.push((xi(*k, i), -g));
            gx += g * t.x[xi(*k, i)];
        }
        terms.push((ci(c), -1.0));
        le.push(&terms, distance - gx - params.collision_margin);
    }

    // Objective: time_weight·K·dt·s + control_weight·Σu² + ρ·Σ slacks (½ zᵀPz + qᵀz).
    let mut q = vec![0.0; n_vars];
    q[si] = params.time_weight * steps as f64 * dt;
    for v in q.iter_mut().skip(si + 1) {
        *v = params.penalty;
    }
    let p_cols: Vec<usize> = (0..steps * nu).map(|k| (steps + 1) * nx + k).collect();
    let p = CscMatrix::new_from_triplets(
        n_vars,
        n_vars,
        p_cols.clone(),
        p_cols,
        vec![2.0 * params.control_weight; steps * nu],
    );
    let n_eq = eq.len();
    let mut rows_i = eq.i;
    rows_i.extend(le.i.iter().map(|r| r + n_eq));
    let mut rows_j = eq.j;
    rows_j.extend(le.j);
    let mut values = eq.v;
    values.extend(le.v);
    let mut b = eq.b;
    b.extend(le.b);
    let n_le = b.len() - n_eq;
    let a = CscMatrix::new_from_triplets(b.len(), n_vars, rows_i, rows_j, values);
    Qp {
        p,
        q,
        a,
        b,
        n_eq,
        n_le,
        shape: (steps, free_time, collisions.iter().map(|c| c.0).collect()),
    }
}

/// Solves the QP around `t` with trust-region half width `radius`: the candidate trajectory and
/// the merit the linearized model predicts for it (the QP objective). None if Clarabel fails.
pub(super) fn step(
    workspace: &mut QpWorkspace,
    problem: &Problem,
    t: &Trajectory,
    free_time: bool,
    radius: f64,
    params: &TrajoptParams,
) -> Option<(Trajectory, f64)> {
    let Qp {
        p,
        q,
        a,
        b,
        n_eq,
        n_le,
        shape,
    } = build(problem, t, free_time, radius, params);
    let cones = [
        SupportedConeT::ZeroConeT(n_eq),
        SupportedConeT::NonnegativeConeT(n_le),
    ];
    let clock = Instant::now();
    let reused = match workspace.solver.as_mut() {
        Some(solver) if workspace.shape == shape => {
            solver.update_A(&a).is_ok() && solver.update_b(&b).is_ok()
        }
        _ => false,
    };
    if !reused {
        let settings = DefaultSettingsBuilder::default()
            .verbose(false)
            .max_iter(100)
            .tol_gap_abs(1e-6)
            .tol_gap_rel(1e-6)
            .tol_feas(1e-6)
            .presolve_enable(false)
            .build()
            .ok()?;
        workspace.solver = Some(DefaultSolver::new(&p, &q, &a, &b, &cones, settings).ok()?);
        workspace.shape = shape;
        workspace.stats.setups += 1;
    }
    let solver = workspace.solver.as_mut()?;
    solver.solve();
    workspace.stats.solves += 1;
    workspace.stats.factored_steps += t.steps();
    workspace.stats.solve_s += clock.elapsed().as_secs_f64();
    if !matches!(
        solver.solution.status,
        SolverStatus::Solved | SolverStatus::AlmostSolved
    ) {
        return None;
    }
    let z = &solver.solution.x;
    let (nx, nu, states) = (t.nx, t.nu, t.x.len());
    let si = states + t.u.len();
    let candidate = Trajectory {
        nx,
        nu,
        x: z[..states].to_vec(),
        u: z[states..si].to_vec(),
        s: z[si],
        scales: Vec::new(),
    };
    Some((candidate, solver.solution.obj_val))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::Solution;
    use crate::trajopt::{merit, unwrap};

    fn kink() -> (Problem, Trajectory) {
        let root = env!("CARGO_MANIFEST_DIR");
        let problem =
            Problem::load(format!("{root}/instances/unicycle1_v0/kink_0.yaml").as_ref()).unwrap();
        let solution = Solution::load(
            format!("{root}/instances/unicycle1_v0/kink_0.solution.yaml").as_ref(),
            problem.robot.as_ref(),
        )
        .unwrap();
        // The reference actions rolled out: exact Euler, as the optimizer sees dynamics.
        let mut states = vec![problem.start.clone()];
        for u in &solution.actions {
            let mut next = vec![0.0; 3];
            problem.robot.step(&states[states.len() - 1], u, &mut next);
            states.push(next);
        }
        let t = Trajectory {
            nx: 3,
            nu: 2,
            x: unwrap(problem.robot.as_ref(), &states),
            u: solution.actions.concat(),
            s: 1.0,
            scales: Vec::new(),
        };
        (problem, t)
    }

    /// A·z̄ − b at the current trajectory (time scaling and slacks at their values there: s, 0).
    fn residuals(qp: &Qp, t: &Trajectory) -> Vec<f64> {
        let mut z = vec![0.0; qp.q.len()];
        z[..t.x.len()].copy_from_slice(&t.x);
        z[t.x.len()..t.x.len() + t.u.len()].copy_from_slice(&t.u);
        z[t.x.len() + t.u.len()] = t.s;
        let mut r: Vec<f64> = qp.b.iter().map(|b| -b).collect();
        for (col, zc) in z.iter().enumerate() {
            for idx in qp.a.colptr[col]..qp.a.colptr[col + 1] {
                r[qp.a.rowval[idx]] += qp.a.nzval[idx] * zc;
            }
        }
        r
    }

    #[test]
    fn the_qp_at_a_feasible_trajectory_has_zero_residual() {
        let (problem, t) = kink();
        let params = TrajoptParams::default();
        for free_time in [false, true] {
            let qp = build(&problem, &t, free_time, 0.5, &params);
            let r = residuals(&qp, &t);
            let equality = r[..qp.n_eq].iter().fold(0.0_f64, |m, v| m.max(v.abs()));
            // Only collision rows can be violated without slack, by at most the margin.
            let inequality = r[qp.n_eq..].iter().fold(0.0_f64, |m, &v| m.max(v));
            assert!(equality < 1e-9, "equality residual {equality}");
            assert!(
                inequality <= params.collision_margin,
                "inequality residual {inequality}"
            );
        }
    }

    #[test]
    fn one_sqp_step_on_a_perturbed_trajectory_reduces_the_merit() {
        let (problem, mut t) = kink();
        let params = TrajoptParams::default();
        for k in 40..60 {
            t.x[k * 3 + 1] += 0.05;
        }
        let (before, violation) = merit(&problem, &t, &params);
        assert!(violation > 1e-3, "the perturbation must show");
        let mut workspace = QpWorkspace::default();
        let (candidate, predicted) =
            step(&mut workspace, &problem, &t, false, 0.5, &params).unwrap();
        let (after, _) = merit(&problem, &candidate, &params);
        assert!(after < before, "merit {before} -> {after}");
        assert!(predicted < before, "the model predicts a decrease");
        // A second solve at the same point reuses the solver and gives the same step.
        let (again, _) = step(&mut workspace, &problem, &t, false, 0.5, &params).unwrap();
        assert_eq!(workspace.stats.setups, 1);
        let gap = again
            .x
            .iter()
            .zip(&candidate.x)
            .fold(0.0_f64, |m, (a, b)| m.max((a - b).abs()));
        assert!(gap < 1e-6, "reused solver differs by {gap}");
    }
}
