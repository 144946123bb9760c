//! The planner's parameters: `PlannerParams` (the loop, the search, the optimizer), the
//! per-robot defaults embedded from `configs/planner/<robot>.toml`, and `PlannerOverrides`, the
//! one set of optional overrides that `plan`'s flags, the `[planner]` tables of the dataset,
//! train and bench configs and the bench's sweeps all use.

use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::error::{InputError, parse_toml};
use crate::files::read_text;
use crate::search::SearchParams;
use crate::trajopt::TrajoptMethod;

/// Whether a heuristic weight is plain A*'s (left out of serialized parameters, so that a
/// config written before the field existed keeps its digest).
fn is_unweighted(weight: &f64) -> bool {
    *weight == 1.0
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
    /// δ_{i+1} = δ_i·delta_factor after a search that found a path; kept when it found none,
    /// unless that search tried every applicable primitive: then δ is drawn anew in [δ_min, δ₀].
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
    /// After a search that finds no path, the next one tries this many times more applicable
    /// primitives per expansion (1: never). A narrow search is fast but misses paths: on a hard
    /// instance the first searches then fail, and once the library has stopped growing and δ
    /// has settled the same failed search would only be repeated.
    pub candidates_growth: f64,
    /// Weight of the search heuristic (1 = A*).
    pub heuristic_weight: f64,
    /// Pieces cut from each solution for reuse: lengths in steps (inclusive).
    pub extracted_steps: (usize, usize),
    /// The search prunes at c_max·(1 + slack): its δ-bounded costs run above what the optimizer
    /// makes of them, so pruning at c_max itself would stop improvement after the first solution.
    pub c_max_slack: f64,
    /// Once the primitive source has no more to give, after this many iterations in a row
    /// without an improvement the loop starts over: one search of the whole library at δ₀ and
    /// `max_candidates` wide, as the first was, without the pieces cut from the solutions and
    /// without a cost bound (0: never). Left alone, the later searches follow the best
    /// solution's pieces back into its neighbourhood: on unicycle1_v0's bugtrap, the same path
    /// with one cusp too many, 1.2 s above the best known, for the last 7 of the 10 s. A narrow
    /// search's random choice of primitives finds the other path about half the time, and one
    /// restart costs about 0.3 s, so a run gets many tries.
    pub restart_after: usize,
    /// Most expansions of a search once there is a solution (None: no budget but the time
    /// limit). A search that must expand more than this to find a path under the best cost
    /// rarely brings an improvement (car1_v0's dataset: none of 18 searches above 50 000
    /// expansions, 5 of 45 above 30 000), and such searches were where its runs spent their time.
    /// The first solution is never cut short. A budget that does not depend on the machine's
    /// speed, as `max_iterations`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub improvement_expansions: Option<usize>,
    /// Weight w of the search heuristic once there is a solution (1 = A*; a restart keeps
    /// `heuristic_weight`, as the first search). A* returns the cheapest δ-bounded path under
    /// the bound, and after the first solution that is mostly one whose jumps make it look
    /// cheaper than the optimizer can make it: on car1_v0's dataset runs 5 of 29 repairs of
    /// paths below 0.9 × the best cost brought an improvement, 9 of 12 above 1.3 ×. A weighted
    /// search finds a dearer path with fewer expansions (README, "Training datasets").
    #[serde(skip_serializing_if = "is_unweighted")]
    pub improvement_weight: f64,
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
    /// Shorten every feasible repair (`trajopt::shorten`) within the same budget: cheaper
    /// solutions at up to 3× the optimizer time per feasible repair.
    pub shorten: bool,
}

impl Default for TrajoptSettings {
    fn default() -> Self {
        TrajoptSettings {
            method: TrajoptMethod::default(),
            time_limit_s: 2.0,
            shorten: true,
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
            candidates_growth: 2.0,
            heuristic_weight: 1.0,
            extracted_steps: (5, 20),
            c_max_slack: 0.5,
            restart_after: 0,
            improvement_expansions: None,
            improvement_weight: 1.0,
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

    /// Whether every feasible repair is shortened afterwards (`[trajopt] shorten`, unless the
    /// run stops at its first solution).
    pub fn shortens(&self) -> bool {
        self.trajopt.shorten && !self.stop_after_first
    }

    /// The longest a repair after the first solution may come out (s), given the best cost so
    /// far `c_max` and the robot's `dt`: c_max·(1 + c_max_slack), the search's own bound, when
    /// the shortening follows, which brings many such repairs under the best; else one step
    /// less than c_max, since a repair as long as the best is no improvement.
    pub fn longest_useful_repair(&self, c_max: f64, dt: f64) -> f64 {
        if self.shortens() {
            (1.0 + self.c_max_slack) * c_max
        } else {
            c_max - dt
        }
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
        if !(self.candidates_growth >= 1.0 && self.candidates_growth.is_finite()) {
            return bad("candidates_growth", "must be a number ≥ 1");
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
        if !(self.improvement_weight >= 1.0 && self.improvement_weight.is_finite()) {
            return bad("improvement_weight", "must be a number ≥ 1");
        }
        if !(self.c_max_slack >= 0.0 && self.c_max_slack.is_finite()) {
            return bad("c_max_slack", "must be a number ≥ 0");
        }
        if self.max_iterations == Some(0) {
            return bad("max_iterations", "must be at least 1 (or left out)");
        }
        if self.improvement_expansions == Some(0) {
            return bad("improvement_expansions", "must be at least 1 (or left out)");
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

/// Overrides of a robot's planner defaults, every field optional: the flags of `dbtrain plan`
/// (each flag's name is in its `--help`) and the `[planner]` table of a dataset, train or bench
/// config (the field names of `PlannerParams`), and each value a bench sweeps.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize, clap::Args)]
#[serde(default, deny_unknown_fields)]
pub struct PlannerOverrides {
    /// Primitives in the first iteration, n₀.
    #[arg(long = "num-primitives", value_name = "N")]
    pub primitives: Option<usize>,
    /// Growth of the primitive count per iteration: n_i = n₀·rate^i.
    #[arg(long, value_name = "R")]
    pub primitives_rate: Option<f64>,
    /// Discontinuity bound of the first iteration, δ₀.
    #[arg(long, value_name = "D")]
    pub delta: Option<f64>,
    /// δ shrinks by this factor after each search that finds a path (after one over every
    /// applicable primitive that finds none, δ is drawn anew in [δ_min, δ₀]).
    #[arg(long, value_name = "F")]
    pub delta_factor: Option<f64>,
    /// δ never drops below this.
    #[arg(long, value_name = "D")]
    pub delta_min: Option<f64>,
    /// Wall-time limit of the whole loop in seconds.
    #[arg(long = "time-limit", value_name = "S")]
    pub time_limit_s: Option<f64>,
    /// Most iterations of the loop (none: until the time limit). A budget that does not depend
    /// on the machine's speed: the same seed then gives the same solutions on any machine, as
    /// long as the time limit is not reached first.
    #[arg(long, value_name = "N")]
    pub max_iterations: Option<usize>,
    /// Stop at the first feasible solution.
    #[arg(long, value_name = "BOOL", num_args = 0..=1, default_missing_value = "true")]
    pub stop_after_first: Option<bool>,
    /// Most applicable primitives tried per expansion.
    #[arg(long, value_name = "N")]
    pub max_candidates: Option<usize>,
    /// After a search that finds no path, the next tries this many times more primitives per
    /// expansion (1: never).
    #[arg(long, value_name = "X")]
    pub candidates_growth: Option<f64>,
    /// Weight w of the search heuristic, f = g + w·h (1 = A*).
    #[arg(long = "weight", value_name = "W")]
    pub heuristic_weight: Option<f64>,
    /// Pieces cut from each solution for reuse: lengths in steps [min, max] (configs only).
    #[arg(skip)]
    pub extracted_steps: Option<(usize, usize)>,
    /// The search prunes at c_max·(1 + slack).
    #[arg(long, value_name = "X")]
    pub c_max_slack: Option<f64>,
    /// Once the primitives have stopped growing, after this many iterations in a row without an
    /// improvement the loop starts over: an unbounded search of the whole library at δ₀ and the
    /// first search's width, without the extracted pieces; its repair must still beat the best
    /// (0: never).
    #[arg(long, value_name = "N")]
    pub restart_after: Option<usize>,
    /// Most expansions of a search once there is a solution (none: no budget but the time
    /// limit); the first solution's searches are never cut short.
    #[arg(long, value_name = "N")]
    pub improvement_expansions: Option<usize>,
    /// Weight w of the search heuristic once there is a solution (1, plain A*, unless a config
    /// sets it; restarts keep --weight): a dearer path, found sooner, that the optimizer more
    /// often brings under the best cost.
    #[arg(long, value_name = "W")]
    pub improvement_weight: Option<f64>,
    /// The trajectory optimizer's settings (the `[planner.trajopt]` table; configs only).
    #[arg(skip)]
    pub trajopt: TrajoptOverrides,
}

/// Overrides of the optimizer's settings (`[planner.trajopt]`).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrajoptOverrides {
    /// The algorithm.
    pub method: Option<TrajoptMethod>,
    /// Wall-time budget of one optimizer call (s).
    pub time_limit_s: Option<f64>,
    /// Shorten every feasible repair.
    pub shorten: Option<bool>,
}

impl PlannerOverrides {
    /// `base` with every given field replaced (not validated: see `resolve`).
    pub fn applied_to(&self, base: &PlannerParams) -> PlannerParams {
        fn set<T: Copy>(value: Option<T>, field: &mut T) {
            if let Some(v) = value {
                *field = v;
            }
        }
        let mut p = *base;
        set(self.primitives, &mut p.primitives);
        set(self.primitives_rate, &mut p.primitives_rate);
        set(self.delta, &mut p.delta);
        set(self.delta_factor, &mut p.delta_factor);
        set(self.delta_min, &mut p.delta_min);
        set(self.time_limit_s, &mut p.time_limit_s);
        set(self.max_iterations.map(Some), &mut p.max_iterations);
        set(self.stop_after_first, &mut p.stop_after_first);
        set(self.max_candidates, &mut p.max_candidates);
        set(self.candidates_growth, &mut p.candidates_growth);
        set(self.heuristic_weight, &mut p.heuristic_weight);
        set(self.extracted_steps, &mut p.extracted_steps);
        set(self.c_max_slack, &mut p.c_max_slack);
        set(self.restart_after, &mut p.restart_after);
        set(
            self.improvement_expansions.map(Some),
            &mut p.improvement_expansions,
        );
        set(self.improvement_weight, &mut p.improvement_weight);
        set(self.trajopt.method, &mut p.trajopt.method);
        set(self.trajopt.time_limit_s, &mut p.trajopt.time_limit_s);
        set(self.trajopt.shorten, &mut p.trajopt.shorten);
        p
    }

    /// The planner defaults of `robot` with these overrides, validated; errors name `file`
    /// and the `planner.` field.
    pub fn resolve(&self, robot: &str, file: &str) -> Result<PlannerParams, InputError> {
        let params = self.applied_to(&default_params(robot)?);
        params
            .validate(file)
            .map_err(|e| e.in_section("planner."))?;
        Ok(params)
    }
}

include!(concat!(env!("OUT_DIR"), "/embedded_planner_configs.rs"));

/// The planner defaults of `robot` from its embedded `configs/planner/<robot>.toml`; the
/// built-in `PlannerParams::default()` for a robot without one. (Every embedded config is
/// tested to parse, validate and exist for every robot model; an error names the file.)
pub fn default_params(robot: &str) -> Result<PlannerParams, InputError> {
    match EMBEDDED_PLANNER_CONFIGS
        .iter()
        .find(|(name, _)| *name == robot)
    {
        Some((name, text)) => parse_toml(text, &format!("configs/planner/{name}.toml (embedded)")),
        None => Ok(PlannerParams::default()),
    }
}
