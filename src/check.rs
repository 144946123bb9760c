//! The independent feasibility check of a trajectory against a problem: start, goal, dynamics,
//! collisions and bounds, with dynobench's tolerances. Used by `dbtrain check`, by the tests, and
//! by the planner before it reports a solution.

use serde::Serialize;

use crate::problem::Problem;
use crate::robot::MAX_NX;

/// How much each quantity may deviate and still count as feasible (dynobench's values).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Tolerances {
    /// Largest distance of x₀ from the start.
    pub start: f64,
    /// Largest distance of x_K from the goal.
    pub goal: f64,
    /// Largest dynamics residual ‖step(x_k, u_k) ⊖ x_{k+1}‖ (robot distance).
    pub dynamics: f64,
    /// Deepest allowed penetration (m).
    pub collision: f64,
    /// Largest state or control bound violation.
    pub bounds: f64,
}

impl Default for Tolerances {
    fn default() -> Self {
        Tolerances {
            start: 1e-2,
            goal: 3e-2,
            dynamics: 1e-2,
            collision: 1e-2,
            bounds: 1e-2,
        }
    }
}

/// What the check accepts.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize)]
pub struct CheckOptions {
    /// Tolerances of a continuous trajectory.
    pub tolerances: Tolerances,
    /// Accept a δ-discontinuous trajectory (search output): the dynamics residual, start error and
    /// goal distance may each be up to this jump (robot distance) instead of their tolerances.
    pub max_jump: Option<f64>,
}

/// One reason why a trajectory is infeasible, at its worst step.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Violation {
    /// x₀ is too far from the start.
    Start {
        /// Distance of x₀ from the start.
        error: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// x_K is too far from the goal.
    Goal {
        /// Distance of x_K from the goal.
        distance: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// A step does not follow the dynamics.
    Dynamics {
        /// Index of the worst state or action.
        step: usize,
        /// The dynamics residual there (robot distance).
        residual: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// A state overlaps an obstacle.
    Collision {
        /// Index of the worst state or action.
        step: usize,
        /// Signed distance there (m; negative inside an obstacle).
        distance: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// A state is outside the map or the robot's state bounds (car: articulation).
    StateBounds {
        /// Index of the worst state or action.
        step: usize,
        /// How far outside the bounds.
        amount: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
    /// A control is outside its bounds.
    ControlBounds {
        /// Index of the worst state or action.
        step: usize,
        /// How far outside the bounds.
        amount: f64,
        /// The tolerance it exceeds.
        limit: f64,
    },
}

impl std::fmt::Display for Violation {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Violation::Start { error, limit } => {
                write!(
                    f,
                    "start: x0 is {error:.3e} from the start (limit {limit:.1e})"
                )
            }
            Violation::Goal { distance, limit } => {
                write!(
                    f,
                    "goal: last state is {distance:.3e} from the goal (limit {limit:.1e})"
                )
            }
            Violation::Dynamics {
                step,
                residual,
                limit,
            } => write!(
                f,
                "dynamics: residual {residual:.3e} at step {step} (limit {limit:.1e})"
            ),
            Violation::Collision {
                step,
                distance,
                limit,
            } => write!(
                f,
                "collision: signed distance {distance:.3e} m at state {step} (limit -{limit:.1e})"
            ),
            Violation::StateBounds {
                step,
                amount,
                limit,
            } => write!(
                f,
                "state bounds: state {step} is {amount:.3e} outside (limit {limit:.1e})"
            ),
            Violation::ControlBounds {
                step,
                amount,
                limit,
            } => write!(
                f,
                "control bounds: action {step} is {amount:.3e} outside (limit {limit:.1e})"
            ),
        }
    }
}

/// The measurements of a check and its verdict.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CheckReport {
    /// True when every measurement is within its tolerance.
    pub feasible: bool,
    /// Cost (s) = number of actions × dt.
    pub cost: f64,
    /// Number of actions.
    pub num_actions: usize,
    /// Distance of x₀ from the start.
    pub start_error: f64,
    /// Distance of x_K from the goal.
    pub goal_distance: f64,
    /// Largest dynamics residual (its step is `max_dynamics_step`).
    pub max_dynamics_residual: f64,
    /// Step index of the largest dynamics residual.
    pub max_dynamics_step: usize,
    /// Number of steps whose residual exceeds the dynamics tolerance (jumps of a search result).
    pub num_jumps: usize,
    /// Smallest signed distance to the obstacles over all states (m).
    pub min_collision_distance: f64,
    /// State index of the smallest signed distance.
    pub min_collision_step: usize,
    /// Largest state bound violation (map, state bounds, articulation).
    pub max_state_violation: f64,
    /// Largest control bound violation.
    pub max_control_violation: f64,
    /// Why it is infeasible (empty when feasible).
    pub violations: Vec<Violation>,
}

/// Checks a trajectory (`states` x₀..x_K, `actions` u₀..u_{K−1}, already shape-validated) against
/// `problem`, using its collision world.
pub fn check_trajectory(
    problem: &Problem,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    options: &CheckOptions,
) -> CheckReport {
    let world = problem.world();
    let robot = problem.robot.as_ref();
    let tol = options.tolerances;
    let jump = options.max_jump.unwrap_or(0.0);
    let nx = robot.nx();
    let mut next = [0.0; MAX_NX];

    let start_error = robot.distance(&states[0], &problem.start);
    let goal_distance = robot.distance(&states[states.len() - 1], &problem.goal);

    let (mut max_residual, mut max_residual_step, mut num_jumps) = (0.0, 0, 0);
    let (mut max_control, mut max_control_step) = (0.0, 0);
    for (k, u) in actions.iter().enumerate() {
        robot.step(&states[k], u, &mut next[..nx]);
        let residual = robot.distance(&next[..nx], &states[k + 1]);
        if residual > tol.dynamics {
            num_jumps += 1;
        }
        if residual > max_residual {
            (max_residual, max_residual_step) = (residual, k);
        }
        let outside = robot.control_violation(u);
        if outside > max_control {
            (max_control, max_control_step) = (outside, k);
        }
    }

    let (mut min_sd, mut min_sd_step) = (f64::INFINITY, 0);
    let (mut max_state, mut max_state_step) = (0.0, 0);
    for (k, x) in states.iter().enumerate() {
        let sd = world.signed_distance(robot, x).distance;
        if sd < min_sd {
            (min_sd, min_sd_step) = (sd, k);
        }
        let outside = problem.state_violation(x);
        if outside > max_state {
            (max_state, max_state_step) = (outside, k);
        }
    }

    let mut violations = Vec::new();
    let start_limit = tol.start.max(jump);
    if start_error > start_limit {
        violations.push(Violation::Start {
            error: start_error,
            limit: start_limit,
        });
    }
    let goal_limit = tol.goal.max(jump);
    if goal_distance > goal_limit {
        violations.push(Violation::Goal {
            distance: goal_distance,
            limit: goal_limit,
        });
    }
    let dynamics_limit = tol.dynamics.max(jump);
    if max_residual > dynamics_limit {
        violations.push(Violation::Dynamics {
            step: max_residual_step,
            residual: max_residual,
            limit: dynamics_limit,
        });
    }
    if min_sd < -tol.collision {
        violations.push(Violation::Collision {
            step: min_sd_step,
            distance: min_sd,
            limit: tol.collision,
        });
    }
    if max_state > tol.bounds {
        violations.push(Violation::StateBounds {
            step: max_state_step,
            amount: max_state,
            limit: tol.bounds,
        });
    }
    if max_control > tol.bounds {
        violations.push(Violation::ControlBounds {
            step: max_control_step,
            amount: max_control,
            limit: tol.bounds,
        });
    }

    CheckReport {
        feasible: violations.is_empty(),
        cost: actions.len() as f64 * robot.dt(),
        num_actions: actions.len(),
        start_error,
        goal_distance,
        max_dynamics_residual: max_residual,
        max_dynamics_step: max_residual_step,
        num_jumps,
        min_collision_distance: min_sd,
        min_collision_step: min_sd_step,
        max_state_violation: max_state,
        max_control_violation: max_control,
        violations,
    }
}

impl CheckReport {
    /// The one-line verdict `dbtrain check` prints, followed by one line per violation.
    pub fn summary(&self) -> String {
        let verdict = if self.feasible {
            "FEASIBLE"
        } else {
            "INFEASIBLE"
        };
        let mut text = format!(
            "{verdict}: cost {:.2} s ({} actions), start error {:.2e}, goal distance {:.2e}, \
             max dynamics residual {:.2e} ({} jumps), min signed distance {:.3} m, \
             state bound violation {:.2e}, control bound violation {:.2e}",
            self.cost,
            self.num_actions,
            self.start_error,
            self.goal_distance,
            self.max_dynamics_residual,
            self.num_jumps,
            self.min_collision_distance,
            self.max_state_violation,
            self.max_control_violation,
        );
        for v in &self.violations {
            text.push_str(&format!("\n  - {v}"));
        }
        text
    }
}
