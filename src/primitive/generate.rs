//! Baseline primitive generation by random rollouts, and coverage ordering.

use indicatif::ProgressBar;
use rand::RngExt;
use rayon::prelude::*;

use super::{Primitive, PrimitiveLibrary, cut_into_pieces};
use crate::robot::{MAX_NX, Robot};
use crate::seed::{derive_seed, rng_for};
use rand_chacha::ChaCha8Rng;

/// Parameters of the rollout method (`dbtrain primitives --method rollout`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RolloutConfig {
    /// Primitives in the library.
    pub count: usize,
    /// Seed of every random choice.
    pub seed: u64,
    /// Rollout lengths, in steps (inclusive).
    pub rollout_steps: (usize, usize),
    /// Piece lengths, in steps (inclusive).
    pub piece_steps: (usize, usize),
    /// Longest time a random control is held, in steps.
    pub max_hold_steps: usize,
    /// Candidates generated per primitive kept; the dispersion ordering picks among them.
    pub oversample: usize,
}

impl Default for RolloutConfig {
    fn default() -> Self {
        RolloutConfig {
            count: 1000,
            seed: 0,
            rollout_steps: (25, 100),
            piece_steps: (5, 20),
            max_hold_steps: 10,
            oversample: 3,
        }
    }
}

/// A random canonical state: position 0, angles uniform in [−π, π), bounded components uniform
/// within their bounds, redrawn until the state constraints hold (the car's articulation limit).
pub fn random_canonical_state(robot: &dyn Robot, rng: &mut impl rand::Rng, out: &mut [f64]) {
    let (lb, ub) = robot.state_bounds();
    loop {
        out[0] = 0.0;
        out[1] = 0.0;
        for i in 2..robot.nx() {
            out[i] = if robot.angle_indices().contains(&i) {
                rng.random_range(-std::f64::consts::PI..std::f64::consts::PI)
            } else if lb[i].is_finite() && ub[i].is_finite() {
                rng.random_range(lb[i]..=ub[i])
            } else {
                0.0
            };
        }
        if robot.state_violation(out) <= 0.0 {
            return;
        }
    }
}

/// One rollout from a random canonical start with piecewise-constant random controls, or None if
/// it left the state bounds (the caller draws again).
fn try_rollout(
    robot: &dyn Robot,
    config: &RolloutConfig,
    rng: &mut impl rand::Rng,
) -> Option<(Vec<f64>, Vec<f64>)> {
    let (nx, nu) = (robot.nx(), robot.nu());
    let steps = rng.random_range(config.rollout_steps.0..=config.rollout_steps.1);
    let (lb, ub) = robot.control_bounds();
    let mut states = vec![0.0; (steps + 1) * nx];
    random_canonical_state(robot, rng, &mut states[..nx]);
    let mut actions = vec![0.0; steps * nu];
    let mut u = [0.0; crate::robot::MAX_NU];
    let mut hold = 0;
    for k in 0..steps {
        if hold == 0 {
            for j in 0..nu {
                u[j] = rng.random_range(lb[j]..=ub[j]);
            }
            hold = rng.random_range(1..=config.max_hold_steps);
        }
        hold -= 1;
        actions[k * nu..(k + 1) * nu].copy_from_slice(&u[..nu]);
        let (done, rest) = states.split_at_mut((k + 1) * nx);
        robot.step(&done[k * nx..], &u[..nu], &mut rest[..nx]);
        if robot.state_violation(&rest[..nx]) > 0.0 {
            return None;
        }
    }
    Some((states, actions))
}

/// The baseline library: rollouts cut into pieces, ordered by greedy max-min dispersion. Parallel
/// over rollouts; the result depends only on `config` (each rollout has its own RNG stream).
pub fn rollout_library(
    robot: &dyn Robot,
    config: &RolloutConfig,
    progress: bool,
) -> PrimitiveLibrary {
    let wanted = config.count * config.oversample.max(1);
    let bar = candidate_bar(progress, wanted, "rollouts");
    let (candidates, _) = collect_candidates(config.seed, wanted, usize::MAX, &bar, |rng| {
        let (states, actions) = loop {
            if let Some(rollout) = try_rollout(robot, config, rng) {
                break rollout;
            }
        };
        let (lo, hi) = config.piece_steps;
        cut_into_pieces(robot, &states, &actions, lo, hi, rng)
    });
    bar.set_message("dispersion");
    let primitives = order_by_dispersion(robot, candidates, config.count);
    bar.finish_and_clear();
    PrimitiveLibrary {
        robot: robot.name().to_string(),
        primitives,
    }
}

/// The baseline library of `count` primitives from `seed`: `rollout_library` with the default
/// rollout settings. Every baseline dbtrain plans with (the dataset's repeats, the bench's trials,
/// training's validation baseline, `plan`'s default library) is one of these, so that they
/// differ only in size and seed.
pub fn baseline_library(
    robot: &dyn Robot,
    count: usize,
    seed: u64,
    progress: bool,
) -> PrimitiveLibrary {
    let config = RolloutConfig {
        count,
        seed,
        ..Default::default()
    };
    rollout_library(robot, &config, progress)
}

/// Purpose of the derived seeds of `baseline_set`; the jobs that use it (dataset, bench) number
/// their other purposes from 2.
const SET_SEED: u64 = 1;

/// One baseline library of `count` primitives per trial (or repeat) `t` in `0..n` of a job
/// seeded `seed`: `baseline_library` from `derive_seed(seed, &[1, t])`, so that every trial plans
/// with its own draw. Built in parallel; each library depends only on its seed.
pub fn baseline_set(robot: &dyn Robot, count: usize, seed: u64, n: usize) -> Vec<PrimitiveLibrary> {
    (0..n)
        .into_par_iter()
        .map(|t| {
            baseline_library(
                robot,
                count,
                derive_seed(seed, &[SET_SEED, t as u64]),
                false,
            )
        })
        .collect()
}

/// A progress bar over candidate primitives (hidden unless `progress`).
pub(super) fn candidate_bar(progress: bool, wanted: usize, message: &'static str) -> ProgressBar {
    let bar = crate::progress::bar(
        wanted as u64,
        progress,
        "{msg} [{bar:30}] {pos}/{len} candidates ({elapsed})",
    );
    bar.set_message(message);
    bar
}

/// Runs `make` on RNG streams 0, 1, 2, … of `seed` (in parallel batches, so the result does
/// not depend on the thread count) until `wanted` candidates are collected or `max_streams`
/// streams are used; returns the candidates and the number of streams that yielded none.
pub(super) fn collect_candidates(
    seed: u64,
    wanted: usize,
    max_streams: usize,
    bar: &ProgressBar,
    make: impl Fn(&mut ChaCha8Rng) -> Vec<Primitive> + Sync,
) -> (Vec<Primitive>, usize) {
    let mut candidates: Vec<Primitive> = Vec::with_capacity(wanted + 64);
    let (mut next_stream, mut empty) = (0u64, 0);
    while candidates.len() < wanted && (next_stream as usize) < max_streams {
        // About as many streams as pieces are still missing (a stream yields one or more), so
        // that an expensive `make` is not run far beyond need; which streams are used, and in
        // which order, does not depend on the batching.
        let missing = (wanted - candidates.len()) as u64;
        let batch = missing
            .clamp(8, 256)
            .min((max_streams as u64).saturating_sub(next_stream));
        let pieces: Vec<Vec<Primitive>> = (next_stream..next_stream + batch)
            .into_par_iter()
            .map(|stream| make(&mut rng_for(seed, stream)))
            .collect();
        next_stream += batch;
        for p in pieces {
            empty += usize::from(p.is_empty());
            for piece in p {
                if candidates.len() < wanted {
                    candidates.push(piece);
                }
            }
        }
        bar.set_position(candidates.len() as u64);
    }
    (candidates, empty)
}

/// Greedy max-min dispersion: starting from the first candidate, repeatedly keeps the candidate
/// farthest from those already kept, where the distance between two primitives is the distance
/// of their starts plus that of their ends (both canonical). Any prefix then covers well.
pub fn order_by_dispersion(
    robot: &dyn Robot,
    candidates: Vec<Primitive>,
    count: usize,
) -> Vec<Primitive> {
    let n = candidates.len();
    let count = count.min(n);
    if count == 0 {
        return Vec::new();
    }
    let nx = robot.nx();
    let key = |p: &Primitive| -> ([f64; MAX_NX], [f64; MAX_NX]) {
        let (mut s, mut e) = ([0.0; MAX_NX], [0.0; MAX_NX]);
        s[..nx].copy_from_slice(p.start());
        e[..nx].copy_from_slice(p.end());
        (s, e)
    };
    let keys: Vec<_> = candidates.iter().map(key).collect();
    let pair = |a: usize, b: usize| {
        robot.distance(&keys[a].0[..nx], &keys[b].0[..nx])
            + robot.distance(&keys[a].1[..nx], &keys[b].1[..nx])
    };
    let mut nearest = vec![f64::INFINITY; n];
    let mut chosen = Vec::with_capacity(count);
    let mut taken = vec![false; n];
    let mut current = 0;
    for _ in 0..count {
        chosen.push(current);
        taken[current] = true;
        nearest.par_iter_mut().enumerate().for_each(|(i, d)| {
            if !taken[i] {
                *d = d.min(pair(current, i));
            }
        });
        current = (0..n)
            .filter(|&i| !taken[i])
            .max_by(|&a, &b| nearest[a].total_cmp(&nearest[b]).then(b.cmp(&a)))
            .unwrap_or(0);
    }
    let mut slots: Vec<Option<Primitive>> = candidates.into_iter().map(Some).collect();
    chosen.into_iter().filter_map(|i| slots[i].take()).collect()
}
