//! Primitives from two-point boundary value problems (`dbtrain primitives --method bvp`): from a
//! random canonical start to a random nearby state, solved with free final time by trajectory
//! optimization in free space, checked, then cut and ordered like the rollout primitives.

use std::sync::Arc;

use rand::RngExt;

use super::generate::{candidate_bar, collect_candidates};
use super::{PrimitiveLibrary, cut_into_pieces, order_by_dispersion, random_canonical_state};
use crate::check::{CheckOptions, check_trajectory};
use crate::problem::{Environment, Problem};
use crate::robot::{Robot, wrap_angle};
use crate::trajopt::{TrajoptParams, optimize};

/// Parameters of the boundary-value method.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvpConfig {
    /// Primitives in the library.
    pub count: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// The goal's position is uniform in [−reach, reach]² around the (canonical) start (m).
    pub reach: f64,
    /// Every goal angle is within ± this of the start's (rad): larger turns within `reach` are
    /// rarely feasible for a car in a primitive's few seconds.
    pub max_turn: f64,
    /// Steps of the initial guess, per second of the start–goal lower-bound time, clamped to
    /// `guess_steps`.
    pub guess_steps_per_s: f64,
    /// Range of the initial guess's step count.
    pub guess_steps: (usize, usize),
    /// Piece lengths, in steps (inclusive).
    pub piece_steps: (usize, usize),
    /// Candidates generated per primitive kept; the dispersion ordering picks among them.
    pub oversample: usize,
    /// Wall-time limit of one boundary value problem (s).
    pub time_limit_s: f64,
}

impl Default for BvpConfig {
    fn default() -> Self {
        BvpConfig {
            count: 1000,
            seed: 0,
            reach: 1.0,
            max_turn: std::f64::consts::FRAC_PI_2,
            guess_steps_per_s: 20.0,
            guess_steps: (10, 60),
            piece_steps: (5, 20),
            oversample: 2,
            time_limit_s: 1.0,
        }
    }
}

/// What the method produced besides the library.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct BvpReport {
    /// Boundary value problems attempted.
    pub attempted: usize,
    /// Those whose optimized trajectory passed `check`.
    pub solved: usize,
}

/// Builds a library by solving boundary value problems, in parallel. Which problems are drawn
/// depends only on `config`; which of them are solved can also depend on the machine's speed,
/// since each optimization has a wall-time limit (`time_limit_s`) besides its iteration budget.
/// Fewer than `count` primitives come back only if nearly every problem fails.
pub fn bvp_library(
    robot: Arc<dyn Robot>,
    config: &BvpConfig,
    progress: bool,
) -> (PrimitiveLibrary, BvpReport) {
    let wanted = config.count * config.oversample.max(1);
    let bar = candidate_bar(progress, wanted, "boundary value problems");
    let max_streams = wanted.saturating_mul(20).max(256);
    let attempts = std::sync::atomic::AtomicUsize::new(0);
    let (candidates, failed) = collect_candidates(config.seed, wanted, max_streams, &bar, |rng| {
        attempts.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
        let problem = random_bvp(robot.clone(), config, rng);
        let Some((states, actions)) = solve_bvp(&problem, config) else {
            return Vec::new();
        };
        let (lo, hi) = config.piece_steps;
        cut_into_pieces(robot.as_ref(), &states, &actions, lo, hi, rng)
    });
    bar.set_message("dispersion");
    let primitives = order_by_dispersion(robot.as_ref(), candidates, config.count);
    bar.finish_and_clear();
    let attempted = attempts.into_inner();
    let library = PrimitiveLibrary {
        robot: robot.name().to_string(),
        primitives,
    };
    let report = BvpReport {
        attempted,
        solved: attempted - failed,
    };
    (library, report)
}

/// A random boundary value problem: canonical start, goal position within ±reach, goal angles
/// within ±max_turn of the start's, other goal components random within their bounds, in an obstacle-free map large enough to manoeuvre.
fn random_bvp(robot: Arc<dyn Robot>, config: &BvpConfig, rng: &mut impl rand::Rng) -> Problem {
    let nx = robot.nx();
    let mut start = vec![0.0; nx];
    random_canonical_state(robot.as_ref(), rng, &mut start);
    let mut goal = vec![0.0; nx];
    loop {
        random_canonical_state(robot.as_ref(), rng, &mut goal);
        for &i in robot.angle_indices() {
            goal[i] = wrap_angle(start[i] + rng.random_range(-config.max_turn..=config.max_turn));
        }
        if robot.state_violation(&goal) <= 0.0 {
            break;
        }
    }
    goal[0] = rng.random_range(-config.reach..=config.reach);
    goal[1] = rng.random_range(-config.reach..=config.reach);
    let half = 3.0 * config.reach.max(0.5);
    let environment = Environment {
        min: [-half, -half],
        max: [half, half],
        obstacles: Vec::new(),
    };
    Problem::new(None, environment, robot, start, goal)
}

/// Solves one boundary value problem from a straight-line guess (angles along the shorter
/// arc, zero controls); the flattened states and actions if the result passes `check` and keeps
/// every state exactly within the bounds.
fn solve_bvp(problem: &Problem, config: &BvpConfig) -> Option<(Vec<f64>, Vec<f64>)> {
    let robot = problem.robot.as_ref();
    let (start, goal) = (&problem.start, &problem.goal);
    let seconds = robot.lower_bound_time(start, goal);
    let (lo, hi) = config.guess_steps;
    let steps = ((seconds * config.guess_steps_per_s).ceil() as usize).clamp(lo, hi.max(lo));
    let guess: Vec<Vec<f64>> = (0..=steps)
        .map(|k| {
            let w = k as f64 / steps as f64;
            (0..robot.nx())
                .map(|i| {
                    if robot.angle_indices().contains(&i) {
                        wrap_angle(start[i] + w * wrap_angle(goal[i] - start[i]))
                    } else {
                        start[i] + w * (goal[i] - start[i])
                    }
                })
                .collect()
        })
        .collect();
    let actions = vec![vec![0.0; robot.nu()]; steps];
    let params = TrajoptParams {
        time_limit_s: config.time_limit_s,
        ..Default::default()
    };
    let result = optimize(problem, &guess, &actions, true, &params);
    let report = check_trajectory(
        problem,
        &result.states,
        &result.actions,
        &CheckOptions::default(),
    );
    // Exactly within the bounds, as a rollout primitive must be (`check` allows 1e-2, and the
    // optimizer meets state bounds only to its tolerance).
    let within = |x: &Vec<f64>| robot.state_violation(x) <= 0.0;
    if !report.feasible || result.actions.is_empty() || !result.states.iter().all(within) {
        return None;
    }
    Some((result.states.concat(), result.actions.concat()))
}
