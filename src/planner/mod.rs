//! kMP-db-A* (Algorithm 1 of the paper): repeated db-A* searches with a growing primitive set and a
//! shrinking δ, each result repaired by trajectory optimization, every feasible improvement
//! reported (anytime) and mined for new primitives.
//!
//! The planner sees primitives only through `PrimitiveSource` — the baseline library or the
//! diffusion models' samples — so it never knows where they come from.

use std::time::Instant;

use rand::RngExt;
use serde::Serialize;

use crate::primitive::{Primitive, PrimitiveLibrary, cut_into_pieces};
use crate::problem::{AnytimeSolution, Problem};
use crate::search::{RoadmapHeuristic, SearchParams, SearchStats, primitive_index, search};

mod params;
mod work;

use crate::seed::rng_for;
use crate::trajopt::{ONE_TIME_SCALING, TrajoptParams, TrajoptResult, optimize, shorten};
pub use params::{
    PlannerOverrides, PlannerParams, TrajoptOverrides, TrajoptSettings, default_params,
};
pub use work::{WORK_WEIGHTS_S, Work};

/// Where the planner's primitives come from: "give me the primitives for iteration i".
pub trait PrimitiveSource {
    /// The primitives to search with in iteration `iteration`: at most `count` of them, and only
    /// as many more as a source that makes them (a model's sampling) can make in about half of
    /// `time_left_s`, so that making them cannot carry the loop past its time limit.
    fn primitives(&mut self, iteration: usize, count: usize, time_left_s: f64) -> Vec<Primitive>;

    /// Time (s) the source took to get ready before the planning loop (a model's sampling; 0 for
    /// a library): a user waits for it too, so end-to-end durations add it.
    fn preparation_s(&self) -> f64 {
        0.0
    }

    /// The work of that preparation, counted (`Work::network_macs` for a model's sampling;
    /// nothing for a library).
    fn preparation_work(&self) -> Work {
        Work::default()
    }
}

/// The baseline: a prefix of a library in coverage order (n_i primitives in iteration i).
pub struct LibrarySource {
    library: PrimitiveLibrary,
}

impl LibrarySource {
    /// A source over `library`.
    pub fn new(library: PrimitiveLibrary) -> Self {
        LibrarySource { library }
    }
}

impl PrimitiveSource for LibrarySource {
    fn primitives(&mut self, _iteration: usize, count: usize, _: f64) -> Vec<Primitive> {
        self.library.prefix(count).primitives
    }
}

/// One iteration of the loop, for the log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationReport {
    /// Iteration index i.
    pub iteration: usize,
    /// Whether the loop started over at this iteration (`PlannerParams::restart_after`).
    pub restarted: bool,
    /// Primitives searched with (source plus extracted).
    pub primitives: usize,
    /// δ_i.
    pub delta: f64,
    /// Most applicable primitives the search tried per expansion (it widens after a search
    /// that found no path: `PlannerParams::candidates_growth`).
    pub candidates: usize,
    /// Search counters.
    pub search: SearchStats,
    /// Optimizer time (s), 0 when the search found nothing.
    pub optimizer_s: f64,
    /// What the iteration did: its search, optimization and check, counted.
    pub work: Work,
    /// The part of `work` done by the time the repair was reported: all of it but the
    /// shortening that followed.
    pub repair_work: Work,
    /// Cost of the δ-bounded trajectory the search handed to the optimizer (s, actions·dt), if
    /// it found one: set beside `cost`, it shows how much of a solution's cost the optimizer
    /// decides rather than the primitives.
    pub search_cost: Option<f64>,
    /// Cost of the optimizer's output when it passed `check`, an improvement or not (None: no
    /// path, or a repair that failed).
    pub repaired_cost: Option<f64>,
    /// Cost of the shorter trajectory that `shorten` made of the repair, if it found one.
    pub shortened_cost: Option<f64>,
    /// Cost of the solution this iteration reported: a repair cheaper than every earlier one,
    /// found within the time limit.
    pub cost: Option<f64>,
}

/// What the loop returns.
#[derive(Debug, Clone, PartialEq)]
pub struct PlanOutcome {
    /// Every reported solution, in the order found (costs strictly decreasing); all pass `check`
    /// and were found within the time limit.
    pub solutions: Vec<AnytimeSolution>,
    /// One entry per iteration.
    pub iterations: Vec<IterationReport>,
    /// Wall time of the loop (s).
    pub time_s: f64,
    /// True when the loop ran into its time limit: whatever ran then (a search, an
    /// optimization, the next iteration) was cut short, so the outcome depends on the
    /// machine's speed; false when it ended on its own (iteration budget, stop after first).
    pub hit_time_limit: bool,
}

impl PlanOutcome {
    /// The work of the iterations up to the one that found the solution of cost `cost` (a
    /// reported one), inclusive: the work a run took to reach it.
    pub fn work_until(&self, cost: f64) -> Option<Work> {
        let last = self
            .iterations
            .iter()
            .position(|it| it.cost == Some(cost) || it.repaired_cost == Some(cost))?;
        let found = &self.iterations[last];
        // A repaired solution was reported before its shortening was tried.
        let at_the_end = if found.repaired_cost == Some(cost) {
            found.repair_work
        } else {
            found.work
        };
        Some(
            self.iterations[..last]
                .iter()
                .fold(at_the_end, |sum, it| sum.plus(&it.work)),
        )
    }
}

/// Runs kMP-db-A* on `problem` with primitives from `source`, seeded by `seed`.
pub fn plan(
    problem: &Problem,
    source: &mut dyn PrimitiveSource,
    params: &PlannerParams,
    seed: u64,
) -> PlanOutcome {
    plan_observed(problem, source, params, seed, &mut |_| {})
}

/// A db-A* result on its way to the optimizer: what the optimizer's corpus records, so that
/// optimizers can be compared on exactly what the planner hands them.
#[derive(Debug, Clone, Copy)]
pub struct SearchResult<'a> {
    /// Iteration i of the loop.
    pub iteration: usize,
    /// δ_i of the search.
    pub delta: f64,
    /// The δ-bounded trajectory's states.
    pub states: &'a [Vec<f64>],
    /// Its actions.
    pub actions: &'a [Vec<f64>],
}

/// `plan`, calling `on_search` with every search result before it is optimized.
pub fn plan_observed(
    problem: &Problem,
    source: &mut dyn PrimitiveSource,
    params: &PlannerParams,
    seed: u64,
    on_search: &mut dyn FnMut(SearchResult),
) -> PlanOutcome {
    let clock = Instant::now();
    let robot = problem.robot.as_ref();
    let mut outcome = PlanOutcome {
        solutions: Vec::new(),
        iterations: Vec::new(),
        time_s: 0.0,
        hit_time_limit: false,
    };
    let mut extracted: Vec<Primitive> = Vec::new();
    let roadmap = RoadmapHeuristic::for_problem(problem);
    let mut rng = rng_for(seed, 0);
    let (mut delta, mut c_max) = (params.delta, f64::INFINITY);
    let mut candidates = params.max_candidates as f64;
    let mut iteration = 0;
    // Whether this iteration starts over, and the iterations in a row since the source stopped
    // growing that brought no improvement (`PlannerParams::restart_after`).
    let (mut starting_over, mut stalled) = (false, 0);
    let time_left = || params.time_limit_s - clock.elapsed().as_secs_f64();
    loop {
        if time_left() <= 0.0 {
            break;
        }
        let growth = params.primitives_rate.powi(iteration as i32);
        let count = (params.primitives as f64 * growth).min(1e9) as usize;
        let mut primitives = source.primitives(iteration, count, time_left());
        let exhausted = primitives.len() < count;
        let left = time_left();
        if left <= 0.0 {
            break;
        }
        primitives.extend(extracted.iter().cloned());
        let library = PrimitiveLibrary {
            robot: robot.name().to_string(),
            primitives,
        };
        let index = primitive_index(problem, &library);
        // A search that improves on a solution is bounded by it and weighted by
        // `improvement_weight`. One that starts over is searched as the first one was: its plain
        // library finds paths that cost more than the best repair's bound (unicycle1_v0's
        // bugtrap: 34–36 s against 21.6 · 1.5) and that the optimizer still shortens below it.
        let improving = c_max.is_finite() && !starting_over;
        let search_params = SearchParams {
            delta,
            c_max: if improving {
                c_max * (1.0 + params.c_max_slack)
            } else {
                f64::INFINITY
            },
            time_limit_s: left,
            max_candidates: search_width(candidates, library.len()),
            heuristic_weight: if improving {
                params.improvement_weight
            } else {
                params.heuristic_weight
            },
            max_expansions: match params.improvement_expansions {
                Some(budget) if c_max.is_finite() => budget,
                _ => SearchParams::default().max_expansions,
            },
            ..Default::default()
        };
        let found = search(
            problem,
            &library,
            &index,
            &roadmap,
            &search_params,
            &mut rng,
        );
        let mut report = IterationReport {
            iteration,
            restarted: starting_over,
            primitives: library.len(),
            delta,
            candidates: search_params.max_candidates,
            search: found.stats,
            optimizer_s: 0.0,
            work: Work {
                expansions: found.stats.expansions as u64,
                collision_checks: found.stats.collision_checks as u64,
                nn_queries: found.stats.nn_queries as u64,
                ..Work::default()
            },
            repair_work: Work::default(),
            search_cost: None,
            repaired_cost: None,
            shortened_cost: None,
            cost: None,
        };
        if found.solution.is_none() {
            if search_params.max_candidates >= library.len() {
                // Every applicable primitive was tried: with the same δ the next search would
                // fail the same way. A δ drawn anew from [δ_min, δ₀] gives it other paths to
                // find and the optimizer other guesses to repair (the car's parallel parking
                // otherwise spends 8 of its 10 s repeating one failed search).
                delta = rng.random_range(params.delta_min..=params.delta);
            }
            // No further than the whole library (which may still grow).
            candidates = (candidates * params.candidates_growth).min(library.len() as f64);
        }
        if let Some(path) = found.solution {
            let dt = robot.dt();
            report.search_cost = Some(path.actions.len() as f64 * dt);
            on_search(SearchResult {
                iteration,
                delta,
                states: &path.states,
                actions: &path.actions,
            });
            let mut trajopt = TrajoptParams {
                method: params.trajopt.method,
                time_limit_s: params.trajopt.time_limit_s.min(time_left().max(0.0)),
                ..Default::default()
            };
            // Only a repair cheaper than the best so far is of use, so the free-time phase may
            // not lengthen the path beyond c_max: left the room, it settles in slow local
            // optima 2–4× the search's duration (the car's parallel parking). A repair that is
            // shortened afterwards may come out as long as the search's own bound,
            // c_max·(1 + slack): the shortening brings many of those under c_max.
            let search_cost = path.actions.len() as f64 * dt;
            let (lowest, highest) = trajopt.time_scale_bounds;
            let longest = params.longest_useful_repair(c_max, dt);
            let cap = (longest / search_cost).clamp(lowest, highest);
            trajopt.time_scale_bounds.1 = cap;
            trajopt.initial_time_scale = trajopt.initial_time_scale.min(cap);
            if c_max.is_finite() {
                // Under the cap, per-step time scalings press against it and rarely settle.
                trajopt.time_scale_smoothing = ONE_TIME_SCALING;
                if !params.shortens() {
                    // Held under the best so far, most of these repairs fail (the car's
                    // dataset runs: 6 in 10), and a failing one stalls after a few dozen of its
                    // Newton steps: given up then, its time goes to the next search instead.
                    trajopt.stall_limit = Some(IMPROVEMENT_STALL_LIMIT);
                }
            }
            let result = optimize(problem, &path.states, &path.actions, true, &trajopt);
            report.optimizer_s = result.qp.total_s;
            report.work.add_optimizer(&result.qp, result.actions.len());
            // `optimize` ran `check` on its output (default options, as `dbtrain check`).
            report.repaired_cost = result.feasible.then_some(result.actions.len() as f64 * dt);
            // A repair cheaper than every earlier one, found within the time limit, is a
            // solution. The optimizer checks its deadline only between iterations, so it can end
            // a little late, and a solution after the limit is a failure (paper §VI).
            let mut accept = |result: &TrajoptResult, report: &mut IterationReport| {
                let (cost, found_s) = (
                    result.actions.len() as f64 * dt,
                    clock.elapsed().as_secs_f64(),
                );
                if cost < c_max && found_s <= params.time_limit_s {
                    c_max = cost;
                    report.cost = Some(cost);
                    outcome.solutions.push(AnytimeSolution {
                        time_s: found_s,
                        cost,
                        delta: Some(delta),
                        states: result.states.clone(),
                        actions: result.actions.clone(),
                    });
                }
            };
            report.repair_work = report.work;
            let mut best = result.feasible.then_some(result);
            if let Some(repaired) = &best {
                // Reported before it is shortened, so the first solution comes no later.
                accept(repaired, &mut report);
            }
            // A run that stops at its first solution delivers the repair as it is.
            if params.shortens()
                && let Some(repaired) = &best
            {
                // Within the same per-call budget as the repair.
                let budget = params.trajopt.time_limit_s - repaired.qp.total_s;
                trajopt.time_limit_s = budget.min(time_left()).max(0.0);
                let (shorter, stats) =
                    shorten(problem, &repaired.states, &repaired.actions, &trajopt);
                report.optimizer_s += stats.total_s;
                report.work.add_optimizer(&stats, 0);
                if let Some(shorter) = shorter {
                    report.shortened_cost = Some(shorter.actions.len() as f64 * dt);
                    accept(&shorter, &mut report);
                    best = Some(shorter);
                }
            }
            // The search succeeded: the next one asks for smaller jumps, which the optimizer finds
            // easier to repair (and, after a repair, cheaper to improve on).
            delta = (delta * params.delta_factor).max(params.delta_min);
            if let Some(best) = &best {
                extracted.extend(extract_primitives(
                    problem,
                    &best.states,
                    &best.actions,
                    params,
                    &mut rng,
                ));
            }
        }
        stalled = if exhausted && report.cost.is_none() {
            stalled + 1
        } else {
            0
        };
        outcome.iterations.push(report);
        iteration += 1;
        starting_over = params.restart_after > 0 && stalled >= params.restart_after;
        if starting_over {
            stalled = 0;
            delta = params.delta;
            candidates = params.max_candidates as f64;
            extracted.clear();
        }
        if params.stop_after_first && !outcome.solutions.is_empty()
            || params.max_iterations.is_some_and(|most| iteration >= most)
        {
            break;
        }
    }
    outcome.time_s = clock.elapsed().as_secs_f64();
    outcome.hit_time_limit = outcome.time_s >= params.time_limit_s;
    outcome
}

/// `TrajoptParams::stall_limit` of the repairs after the first solution that no shortening
/// follows.
const IMPROVEMENT_STALL_LIMIT: usize = 4;

/// The search's width for `candidates` (grown by a real factor): whole, and at most every
/// primitive of the library (`library_len`, at least 1).
fn search_width(candidates: f64, library_len: usize) -> usize {
    (candidates.round() as usize).clamp(1, library_len.max(1))
}

/// Cuts a feasible trajectory into canonical pieces whose states are re-rolled from their actions,
/// so each satisfies `step` exactly.
fn extract_primitives(
    problem: &Problem,
    states: &[Vec<f64>],
    actions: &[Vec<f64>],
    params: &PlannerParams,
    rng: &mut impl rand::Rng,
) -> Vec<Primitive> {
    let robot = problem.robot.as_ref();
    let (lo, hi) = params.extracted_steps;
    cut_into_pieces(robot, &states.concat(), &actions.concat(), lo, hi, rng)
        .into_iter()
        .map(|p| p.rolled_out(robot))
        .collect()
}
