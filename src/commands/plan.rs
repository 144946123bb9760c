//! `dbtrain plan`: the kMP-db-A* loop on one problem file (or one db-A* search), with a
//! library's or a trained run's primitives, writing the solution file.

use std::path::{Path, PathBuf};

use crate::error::InputError;
use crate::planner::PlannerOverrides;
use crate::problem::{Problem, Solution};

/// Options of `dbtrain plan`.
#[derive(Debug, Clone, clap::Args)]
pub struct PlanArgs {
    /// Problem file (dynobench YAML).
    #[arg(long)]
    pub problem: PathBuf,
    /// Primitive library (.parquet, or dynoplan .msgpack/.bin); default: a 2000-primitive
    /// rollout library generated once into data/primitives/.
    #[arg(long = "primitives", id = "library", value_name = "FILE")]
    pub primitives: Option<PathBuf>,
    /// Planner config (TOML, see configs/planner/); default: the robot's built-in one, whose
    /// values the flags below show.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// A training run (runs/<name>/): its diffusion models sample the primitives for this
    /// problem (instead of --primitives).
    #[arg(long, value_name = "RUN")]
    pub model: Option<PathBuf>,
    /// With --model: network evaluations per sample (strided over each model's T, at least
    /// 2); default: the run's [sampling] steps, else all T.
    #[arg(long, value_name = "S", requires = "model")]
    pub sampling_steps: Option<usize>,
    /// With --model: primitives sampled before the loop, as a multiple of n₀ (at least 1; later
    /// iterations sample what more they need); default: the run's [sampling] cache_factor.
    #[arg(long, value_name = "F", requires = "model")]
    pub cache_factor: Option<usize>,
    /// Run one db-A* search only (no optimization, no loop).
    #[arg(long)]
    pub search_only: bool,
    /// Overrides of the planner config, one flag per field.
    #[command(flatten)]
    pub planner: PlannerOverrides,
    /// Seed of every random choice.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output solution file (YAML).
    #[arg(long)]
    pub out: PathBuf,
}

/// Primitives in the default library generated for `plan` without `--primitives`.
const DEFAULT_LIBRARY_SIZE: usize = 2000;

/// The default library of `robot`: `data/primitives/<robot>_rollout_<N>.parquet`, generated (seed 0)
/// and written on first use.
pub(super) fn default_library(
    robot: &dyn crate::robot::Robot,
) -> anyhow::Result<crate::primitive::PrimitiveLibrary> {
    let path = Path::new("data/primitives").join(format!(
        "{}_rollout_{DEFAULT_LIBRARY_SIZE}.parquet",
        robot.name()
    ));
    if path.exists() {
        return Ok(crate::primitive::load_library(&path, robot)?);
    }
    eprintln!("generating the default library {} (once)", path.display());
    let library = crate::primitive::baseline_library(robot, DEFAULT_LIBRARY_SIZE, 0, true);
    crate::primitive::save_library(&library, robot, &path)?;
    Ok(library)
}

/// `dbtrain plan`: the kMP-db-A* loop (or, with `search_only`, one db-A* search). Writes the best
/// trajectory with the anytime list; returns false ("no solution") when nothing was found.
pub fn plan(args: &PlanArgs) -> anyhow::Result<bool> {
    let problem = Problem::load(&args.problem)?;
    let robot = problem.robot.as_ref();
    let base = match &args.config {
        Some(path) => crate::planner::PlannerParams::load(path)?,
        None => crate::planner::default_params(robot.name())?,
    };
    let params = args.planner.applied_to(&base);
    params
        .validate("command line")
        .map_err(|e| flag_error(e, &args.planner))?;
    let models = match &args.model {
        Some(run) => {
            if args.primitives.is_some() || args.search_only {
                anyhow::bail!("--model: cannot be combined with --primitives or --search-only");
            }
            let mut models = crate::learn::ModelSet::load(run, problem.robot.clone())?;
            if let Some(steps) = args.sampling_steps {
                if steps < 2 {
                    anyhow::bail!("--sampling-steps: must be at least 2, not {steps}");
                }
                models = models.with_sampling_steps(steps);
            }
            if let Some(factor) = args.cache_factor {
                if factor == 0 {
                    anyhow::bail!("--cache-factor: must be at least 1");
                }
                models = models.with_cache_factor(factor);
            }
            Some((run, models))
        }
        None => None,
    };
    let mut source: Box<dyn crate::planner::PrimitiveSource + '_> = match &models {
        Some((run, models)) => {
            let source = models.source(&problem, params.primitives, args.seed);
            eprintln!(
                "sampled {} primitives from {} in {:.2} s before planning (a first solution takes this long more, end to end; later iterations sample what more they need)",
                source.len(),
                run.display(),
                source.inference_s
            );
            Box::new(source)
        }
        None => {
            let library = match &args.primitives {
                Some(path) => crate::primitive::load_library(path, robot)?,
                None => default_library(robot)?,
            };
            if args.search_only {
                return search_only(&problem, &library, &params, args);
            }
            Box::new(crate::planner::LibrarySource::new(library))
        }
    };
    let outcome = crate::planner::plan(&problem, source.as_mut(), &params, args.seed);
    for it in &outcome.iterations {
        let search = format!(
            "iteration {}{}: {} primitives ({} tried per expansion), delta {:.3}: {} expansions in {:.3} s",
            it.iteration,
            if it.restarted { " (started over)" } else { "" },
            it.primitives,
            it.candidates,
            it.delta,
            it.search.expansions,
            it.search.time_s
        );
        let Some(search_cost) = it.search_cost else {
            let limits = if it.search.out_of_expansions {
                "the expansion budget"
            } else {
                "the cost bound and the time left"
            };
            eprintln!("{search} -> no path (within {limits})");
            continue;
        };
        let shortened = match (it.repaired_cost, it.shortened_cost) {
            (Some(repaired), Some(_)) => format!(" (repaired {repaired:.1} s, then shortened)"),
            _ => String::new(),
        };
        let verdict = match (it.cost, it.shortened_cost.or(it.repaired_cost)) {
            (Some(cost), _) => format!("solution, cost {cost:.1} s{shortened}"),
            (None, Some(cost)) => {
                format!("feasible, cost {cost:.1} s{shortened}, not an improvement")
            }
            (None, None) => "not repaired".to_string(),
        };
        eprintln!(
            "{search} (search cost {search_cost:.1} s), optimizer {:.2} s -> {verdict}",
            it.optimizer_s
        );
    }
    eprintln!(
        "{} iterations in {:.2} s",
        outcome.iterations.len(),
        outcome.time_s
    );
    let Some(best) = outcome.solutions.last().cloned() else {
        if outcome.hit_time_limit {
            eprintln!("no solution within {:.1} s", params.time_limit_s);
        } else {
            eprintln!("no solution in {} iterations", outcome.iterations.len());
        }
        return Ok(false);
    };
    let solution = Solution {
        cost: Some(best.cost),
        feasible: Some(true),
        states: best.states.clone(),
        actions: best.actions.clone(),
        delta: best.delta,
        time_s: Some(best.time_s),
        solutions: outcome.solutions.clone(),
    };
    solution.save(&args.out)?;
    let first = &outcome.solutions[0];
    eprintln!(
        "wrote {} (best cost {:.1} s at {:.2} s; first {:.1} s at {:.2} s; {} solutions)",
        args.out.display(),
        best.cost,
        best.time_s,
        first.cost,
        first.time_s,
        outcome.solutions.len()
    );
    Ok(true)
}

/// `dbtrain plan --search-only`: one db-A* search with the first iteration's settings.
fn search_only(
    problem: &Problem,
    library: &crate::primitive::PrimitiveLibrary,
    params: &crate::planner::PlannerParams,
    args: &PlanArgs,
) -> anyhow::Result<bool> {
    let robot = problem.robot.as_ref();
    let library = library.prefix(params.primitives);
    let index = crate::search::primitive_index(problem, &library);
    let search_params = crate::search::SearchParams {
        delta: params.delta,
        time_limit_s: params.time_limit_s,
        heuristic_weight: params.heuristic_weight,
        max_candidates: params.max_candidates,
        ..Default::default()
    };
    let mut rng = crate::seed::rng_for(args.seed, 0);
    // Timed with the heuristic's grid, which a search of the planner also waits for.
    let clock = std::time::Instant::now();
    let roadmap = crate::search::RoadmapHeuristic::for_problem(problem);
    let outcome = crate::search::search(
        problem,
        &library,
        &index,
        &roadmap,
        &search_params,
        &mut rng,
    );
    let time_s = clock.elapsed().as_secs_f64();
    let s = &outcome.stats;
    eprintln!(
        "{} primitives, delta {}: {} expansions ({:.0}/s), {} nodes, {} collision checks, {} NN queries, {:.3} s",
        library.len(),
        params.delta,
        s.expansions,
        s.expansions_per_s(),
        s.nodes,
        s.collision_checks,
        s.nn_queries,
        time_s
    );
    let Some(found) = outcome.solution else {
        eprintln!("no solution within the limits");
        return Ok(false);
    };
    let solution = Solution {
        cost: Some(found.actions.len() as f64 * robot.dt()),
        feasible: Some(false),
        states: found.states,
        actions: found.actions,
        delta: Some(params.delta),
        time_s: Some(time_s),
        solutions: Vec::new(),
    };
    solution.save(&args.out)?;
    eprintln!(
        "wrote a delta-bounded trajectory of {} actions (cost {:.1} s) to {}",
        solution.actions.len(),
        solution.cost.unwrap_or(0.0),
        args.out.display()
    );
    Ok(true)
}

/// A planner parameter error from the flags, as one about the flag that caused it: the
/// config was valid when loaded, so a flag made it invalid.
fn flag_error(e: InputError, overrides: &PlannerOverrides) -> anyhow::Error {
    let InputError::Field { field, message, .. } = e else {
        return e.into();
    };
    let given = toml::Table::try_from(overrides).unwrap_or_default();
    let command = <PlannerOverrides as clap::Args>::augment_args(clap::Command::new("plan"));
    let long = |id: &str| {
        command
            .get_arguments()
            .find(|a| a.get_id() == id)
            .and_then(|a| a.get_long().map(|l| format!("--{l}")))
    };
    match long(&field) {
        Some(flag) if given.contains_key(&field) => anyhow::anyhow!("{flag}: {field}: {message}"),
        _ => {
            let flags: Vec<String> = given.keys().filter_map(|k| long(k)).collect();
            anyhow::anyhow!(
                "{}: the planner's {field} (from the config) then {message}",
                flags.join(", ")
            )
        }
    }
}
