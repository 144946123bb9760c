//! kMP-db-A* (Algorithm 1 of the paper): repeated db-A* searches with a growing primitive set and a
//! shrinking δ, each result repaired by trajectory optimization, every feasible improvement
//! reported (anytime) and mined for new primitives.
//!
//! The planner sees primitives only through `PrimitiveSource` — the baseline library or the
//! diffusion models' samples — so it never knows where they come from.

use std::path::Path;
use std::time::Instant;

use serde::{Deserialize, Serialize};

use crate::check::{CheckOptions, check_trajectory};
use crate::error::{InputError, parse_toml, read_text};
use crate::primitive::{Primitive, PrimitiveLibrary, cut_into_pieces};
use crate::problem::{AnytimeSolution, Problem};
use crate::search::{SearchParams, SearchStats, primitive_index, search};
use crate::seed::rng_for;
use crate::trajopt::{TrajoptMethod, TrajoptParams, optimize};

/// Where the planner's primitives come from: "give me the primitives for iteration i".
pub trait PrimitiveSource {
    /// The primitives to search with in iteration `iteration`: at most `count` of them.
    fn primitives(&mut self, iteration: usize, count: usize) -> Vec<Primitive>;

    /// Time (s) the source took to get ready before the planning loop (a model's sampling; 0 for
    /// a library): a user waits for it too, so end-to-end durations add it.
    fn preparation_s(&self) -> f64 {
        0.0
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
    fn primitives(&mut self, _iteration: usize, count: usize) -> Vec<Primitive> {
        self.library.prefix(count).primitives
    }
}

/// Parameters of the loop; per-robot defaults live in `configs/planner/<robot>.toml`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerParams {
    /// Primitives in the first iteration, n₀.
    pub primitives: usize,
    /// Growth of the primitive count per iteration: n_i = n₀·rate^i.
    pub primitives_rate: f64,
    /// Discontinuity bound of the first iteration, δ₀.
    pub delta: f64,
    /// δ_{i+1} = δ_i·delta_factor after a search that found a path (kept when it found none).
    pub delta_factor: f64,
    /// δ never drops below this.
    pub delta_min: f64,
    /// Wall-time limit of the whole loop (s).
    pub time_limit_s: f64,
    /// Most iterations of the loop; None: until the time limit. A budget that does not depend
    /// on the machine's speed, which reproducible datasets need.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_iterations: Option<usize>,
    /// Stop at the first feasible solution.
    pub stop_after_first: bool,
    /// Most applicable primitives tried per expansion.
    pub max_candidates: usize,
    /// Weight of the search heuristic (1 = A*).
    pub heuristic_weight: f64,
    /// Pieces cut from each solution for reuse: lengths in steps (inclusive).
    pub extracted_steps: (usize, usize),
    /// The search prunes at c_max·(1 + slack): its δ-bounded costs run above what the optimizer
    /// makes of them, so pruning at c_max itself would stop improvement after the first solution.
    pub c_max_slack: f64,
    /// The trajectory optimizer (the `[trajopt]` table).
    pub trajopt: TrajoptSettings,
}

/// The trajectory optimizer's settings in a planner config.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajoptSettings {
    /// The algorithm: `augmented-lagrangian` or `sqp-clarabel` (both kept, so they can be
    /// compared on the optimizer's corpus at any time).
    pub method: TrajoptMethod,
    /// Wall-time budget of one optimizer call (s), at most what is left of the run: one
    /// hopeless repair cannot eat the whole run. The optimizer's iteration budget normally
    /// ends a call long before.
    pub time_limit_s: f64,
}

impl Default for TrajoptSettings {
    fn default() -> Self {
        TrajoptSettings {
            method: TrajoptMethod::default(),
            time_limit_s: 2.0,
        }
    }
}

impl Default for PlannerParams {
    fn default() -> Self {
        PlannerParams {
            primitives: 200,
            primitives_rate: 1.5,
            delta: 0.5,
            delta_factor: 0.9,
            delta_min: 0.1,
            time_limit_s: 10.0,
            max_iterations: None,
            stop_after_first: false,
            max_candidates: SearchParams::default().max_candidates,
            heuristic_weight: 1.0,
            extracted_steps: (5, 20),
            c_max_slack: 0.5,
            trajopt: TrajoptSettings::default(),
        }
    }
}

impl PlannerParams {
    /// Reads a planner config (TOML); missing fields take the defaults.
    pub fn load(path: &Path) -> Result<PlannerParams, InputError> {
        let file = path.display().to_string();
        let params: PlannerParams = parse_toml(&read_text(path)?, &file)?;
        params.validate(&file)?;
        Ok(params)
    }

    /// Checks the ranges; the error names `file` and the field.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        let bad = |field: &str, message: &str| Err(InputError::field(file, field, message));
        if self.primitives == 0 {
            return bad("primitives", "must be at least 1");
        }
        if !(self.primitives_rate >= 1.0 && self.primitives_rate.is_finite()) {
            return bad("primitives_rate", "must be a number ≥ 1");
        }
        if !(self.delta > 0.0 && self.delta.is_finite()) {
            return bad("delta", "must be a positive number");
        }
        if !(self.delta_min > 0.0 && self.delta_min <= self.delta) {
            return bad("delta_min", "must be in (0, delta]");
        }
        if self.max_candidates == 0 {
            return bad("max_candidates", "must be at least 1");
        }
        if !(self.delta_factor > 0.0 && self.delta_factor <= 1.0) {
            return bad("delta_factor", "must be in (0, 1]");
        }
        if !(self.time_limit_s >= 0.0 && self.time_limit_s.is_finite()) {
            return bad("time_limit_s", "must be a number of seconds ≥ 0");
        }
        if !(self.heuristic_weight >= 1.0 && self.heuristic_weight.is_finite()) {
            return bad("heuristic_weight", "must be a number ≥ 1");
        }
        if !(self.c_max_slack >= 0.0 && self.c_max_slack.is_finite()) {
            return bad("c_max_slack", "must be a number ≥ 0");
        }
        if self.max_iterations == Some(0) {
            return bad("max_iterations", "must be at least 1 (or left out)");
        }
        if self.extracted_steps.0 == 0 || self.extracted_steps.0 > self.extracted_steps.1 {
            return bad("extracted_steps", "must be [min, max] with 1 ≤ min ≤ max");
        }
        if !(self.trajopt.time_limit_s > 0.0 && self.trajopt.time_limit_s.is_finite()) {
            return bad(
                "trajopt.time_limit_s",
                "must be a positive number of seconds",
            );
        }
        Ok(())
    }
}

/// One iteration of the loop, for the log.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct IterationReport {
    /// Iteration index i.
    pub iteration: usize,
    /// Primitives searched with (source plus extracted).
    pub primitives: usize,
    /// δ_i.
    pub delta: f64,
    /// Search counters.
    pub search: SearchStats,
    /// Optimizer time (s), 0 when the search found nothing.
    pub optimizer_s: f64,
    /// Cost of the feasible solution this iteration produced, if any.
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
    let world = problem.world();
    let mut outcome = PlanOutcome {
        solutions: Vec::new(),
        iterations: Vec::new(),
        time_s: 0.0,
        hit_time_limit: false,
    };
    let mut extracted: Vec<Primitive> = Vec::new();
    let mut rng = rng_for(seed, 0);
    let (mut delta, mut c_max) = (params.delta, f64::INFINITY);
    let mut iteration = 0;
    loop {
        let left = params.time_limit_s - clock.elapsed().as_secs_f64();
        if left <= 0.0 {
            break;
        }
        let count = (params.primitives as f64 * params.primitives_rate.powi(iteration as i32))
            .min(1e9) as usize;
        let mut primitives = source.primitives(iteration, count);
        primitives.extend(extracted.iter().cloned());
        let library = PrimitiveLibrary {
            robot: robot.name().to_string(),
            primitives,
        };
        let index = primitive_index(problem, &library);
        let search_params = SearchParams {
            delta,
            c_max: c_max * (1.0 + params.c_max_slack),
            time_limit_s: left,
            max_candidates: params.max_candidates,
            heuristic_weight: params.heuristic_weight,
            ..Default::default()
        };
        let found = search(problem, &world, &library, &index, &search_params, &mut rng);
        let mut report = IterationReport {
            iteration,
            primitives: library.len(),
            delta,
            search: found.stats,
            optimizer_s: 0.0,
            cost: None,
        };
        if let Some(path) = found.solution {
            on_search(SearchResult {
                iteration,
                delta,
                states: &path.states,
                actions: &path.actions,
            });
            let left = (params.time_limit_s - clock.elapsed().as_secs_f64()).max(0.0);
            let trajopt = TrajoptParams {
                method: params.trajopt.method,
                time_limit_s: params.trajopt.time_limit_s.min(left),
                ..Default::default()
            };
            let result = optimize(problem, &world, &path.states, &path.actions, true, &trajopt);
            report.optimizer_s = result.qp.total_s;
            let check = check_trajectory(
                problem,
                &world,
                &result.states,
                &result.actions,
                &CheckOptions::default(),
            );
            // A solution finished after the limit is a failure (paper §VI): the optimizer checks
            // its deadline only between SQP iterations, so it can end a little late.
            let found_s = clock.elapsed().as_secs_f64();
            if check.feasible && check.cost < c_max && found_s <= params.time_limit_s {
                c_max = check.cost;
                report.cost = Some(check.cost);
                outcome.solutions.push(AnytimeSolution {
                    time_s: found_s,
                    cost: check.cost,
                    delta: Some(delta),
                    states: result.states.clone(),
                    actions: result.actions.clone(),
                });
            }
            // The search succeeded: the next one asks for smaller jumps, which the optimizer finds
            // easier to repair (and, after a repair, cheaper to improve on).
            delta = (delta * params.delta_factor).max(params.delta_min);
            if check.feasible {
                extracted.extend(extract_primitives(
                    problem,
                    &result.states,
                    &result.actions,
                    params,
                    &mut rng,
                ));
            }
        }
        outcome.iterations.push(report);
        iteration += 1;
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

include!(concat!(env!("OUT_DIR"), "/embedded_planner_configs.rs"));

/// The planner defaults of `robot` from its embedded `configs/planner/<robot>.toml`; the
/// built-in `PlannerParams::default()` for a robot without one. (Every embedded config is
/// tested to parse, validate and exist for every robot model.)
pub fn default_params(robot: &str) -> PlannerParams {
    EMBEDDED_PLANNER_CONFIGS
        .iter()
        .find(|(name, _)| *name == robot)
        .and_then(|(_, text)| toml::from_str(text).ok())
        .unwrap_or_default()
}

/// The robot's planner defaults with `overrides` (a config's `[planner]` table) applied and
/// validated; errors name `file` and the `planner.` field.
pub fn params_with_overrides(
    robot: &str,
    overrides: &toml::Table,
    file: &str,
) -> Result<PlannerParams, InputError> {
    let defaults = default_params(robot);
    let mut table = toml::Table::try_from(defaults).unwrap_or_default();
    merge_tables(&mut table, overrides);
    let params: PlannerParams =
        toml::Value::Table(table)
            .try_into()
            .map_err(|e: toml::de::Error| InputError::Syntax {
                file: file.to_string(),
                message: format!("[planner]: {e}"),
            })?;
    params
        .validate(file)
        .map_err(|e| e.in_section("planner."))?;
    Ok(params)
}

/// Writes `overrides` over `table`, key by key inside nested tables (so `[planner.trajopt]`
/// with one key keeps the robot's other optimizer settings).
fn merge_tables(table: &mut toml::Table, overrides: &toml::Table) {
    for (key, value) in overrides {
        match (table.get_mut(key), value) {
            (Some(toml::Value::Table(inner)), toml::Value::Table(more)) => {
                merge_tables(inner, more)
            }
            _ => {
                table.insert(key.clone(), value.clone());
            }
        }
    }
}
