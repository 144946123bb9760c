//! One function per CLI command: load the inputs, do the work in the library, report.

use std::path::Path;

use anyhow::Context;

use crate::check::{CheckOptions, check_trajectory};
use crate::problem::{Problem, Solution};
use crate::render::{Overlay, render};

/// `dbtrain check`: prints the verdict (text or JSON) and returns whether the solution is feasible.
pub fn check(
    problem: &Path,
    solution: &Path,
    json: bool,
    max_jump: Option<f64>,
) -> anyhow::Result<bool> {
    if let Some(jump) = max_jump
        && !(jump.is_finite() && jump >= 0.0)
    {
        anyhow::bail!("--max-jump: must be a finite number ≥ 0, got {jump}");
    }
    let problem = Problem::load(problem)?;
    let solution = Solution::load(solution, problem.robot.as_ref())?;
    let options = CheckOptions {
        max_jump,
        ..CheckOptions::default()
    };
    let report = check_trajectory(
        &problem,
        &problem.world(),
        &solution.states,
        &solution.actions,
        &options,
    );
    if json {
        println!(
            "{}",
            serde_json::to_string(&report).context("serializing the report")?
        );
    } else {
        println!("{}", report.summary());
    }
    Ok(report.feasible)
}

/// `dbtrain render`: draws the problem and, if given, the solution's trajectory.
pub fn render_problem(
    problem: &Path,
    solution: Option<&Path>,
    out: &Path,
    width: u32,
) -> anyhow::Result<()> {
    let problem = Problem::load(problem)?;
    let solution = solution
        .map(|path| Solution::load(path, problem.robot.as_ref()))
        .transpose()?;
    let overlay = solution.as_ref().map(|s| Overlay {
        states: &s.states,
        label: format!("cost {:.1} s", s.actions.len() as f64 * problem.robot.dt()),
    });
    render(&problem, overlay.as_ref(), out, width)?;
    eprintln!("wrote {}", out.display());
    Ok(())
}

/// How `dbtrain primitives` generates a library.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum PrimitiveMethod {
    /// Random piecewise-constant control rollouts.
    Rollout,
    /// Two-point boundary value problems solved by trajectory optimization.
    Bvp,
}

/// `dbtrain primitives`: generates and writes a baseline library.
pub fn primitives(
    robot: &str,
    method: PrimitiveMethod,
    count: usize,
    seed: u64,
    out: &Path,
) -> anyhow::Result<()> {
    if count == 0 {
        anyhow::bail!("--count: must be at least 1");
    }
    let model: std::sync::Arc<dyn crate::robot::Robot> = crate::robot::robot_by_name(robot)
        .map_err(|e| anyhow::anyhow!("--robot: {e}"))?
        .into();
    let clock = std::time::Instant::now();
    let library = match method {
        PrimitiveMethod::Rollout => {
            let config = crate::primitive::RolloutConfig {
                count,
                seed,
                ..Default::default()
            };
            crate::primitive::rollout_library(model.as_ref(), &config, true)
        }
        PrimitiveMethod::Bvp => {
            let config = crate::primitive::BvpConfig {
                count,
                seed,
                ..Default::default()
            };
            let (library, report) = crate::primitive::bvp_library(model.clone(), &config, true);
            eprintln!(
                "solved {} of {} boundary value problems",
                report.solved, report.attempted
            );
            if library.len() < count {
                anyhow::bail!(
                    "only {} of {count} primitives: too many boundary value problems failed",
                    library.len()
                );
            }
            library
        }
    };
    crate::primitive::save_library(&library, model.as_ref(), out)?;
    eprintln!(
        "wrote {} primitives for {robot} to {} in {:.2} s",
        library.len(),
        out.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}

/// Options of `dbtrain plan`.
pub struct PlanArgs<'a> {
    /// One db-A* search, writing the δ-bounded trajectory, instead of the full loop.
    pub search_only: bool,
    /// Problem file.
    pub problem: &'a Path,
    /// Primitive library file; None: the default library, generated once under `data/`.
    pub primitives: Option<&'a Path>,
    /// Planner config (TOML); None: the robot's embedded default.
    pub config: Option<&'a Path>,
    /// A training run (`runs/<name>/`) whose diffusion models supply the primitives.
    pub model: Option<&'a Path>,
    /// Overrides the run's network evaluations per sample.
    pub sampling_steps: Option<usize>,
    /// Overrides the config's first-iteration primitive count.
    pub num_primitives: Option<usize>,
    /// Overrides the config's δ₀.
    pub delta: Option<f64>,
    /// Overrides the config's time limit (s).
    pub time_limit_s: Option<f64>,
    /// Overrides the config's iteration budget.
    pub max_iterations: Option<usize>,
    /// Overrides the config's heuristic weight.
    pub heuristic_weight: Option<f64>,
    /// Overrides the config's cap on primitives tried per expansion.
    pub max_candidates: Option<usize>,
    /// Seed of every random choice.
    pub seed: u64,
    /// Output solution file.
    pub out: &'a Path,
}

/// Primitives in the default library generated for `plan` without `--primitives`.
const DEFAULT_LIBRARY_SIZE: usize = 2000;

/// The default library of `robot`: `data/primitives/<robot>_rollout_<N>.parquet`, generated (seed 0)
/// and written on first use.
fn default_library(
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
    let problem = Problem::load(args.problem)?;
    let robot = problem.robot.as_ref();
    let mut params = match args.config {
        Some(path) => crate::planner::PlannerParams::load(path)?,
        None => crate::planner::default_params(robot.name()),
    };
    if let Some(n) = args.num_primitives {
        params.primitives = n;
    }
    if let Some(delta) = args.delta {
        params.delta = delta;
    }
    if let Some(limit) = args.time_limit_s {
        params.time_limit_s = limit;
    }
    if args.max_iterations.is_some() {
        params.max_iterations = args.max_iterations;
    }
    if let Some(w) = args.heuristic_weight {
        params.heuristic_weight = w;
    }
    if let Some(c) = args.max_candidates {
        params.max_candidates = c;
    }
    params.validate("command line").map_err(|e| match e {
        // The config was valid when loaded, so a bad value came from a flag: name it.
        crate::error::InputError::Field { field, message, .. } => {
            let flag = match field.as_str() {
                "primitives" => "--num-primitives",
                "time_limit_s" => "--time-limit",
                "heuristic_weight" => "--weight",
                "delta_min" => "--delta (below the config's delta_min)",
                "max_candidates" => "--max-candidates",
                "max_iterations" => "--max-iterations",
                "delta" => "--delta",
                _ => "a flag",
            };
            anyhow::anyhow!("{flag}: {field}: {message}")
        }
        other => other.into(),
    })?;
    let models = match args.model {
        Some(run) => {
            if args.primitives.is_some() || args.search_only {
                anyhow::bail!("--model: cannot be combined with --primitives or --search-only");
            }
            let mut models = crate::diffusion::ModelSet::load(run, problem.robot.clone())?;
            if let Some(steps) = args.sampling_steps {
                if steps < 2 {
                    anyhow::bail!("--sampling-steps: must be at least 2, not {steps}");
                }
                models = models.with_sampling_steps(steps);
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
            let library = match args.primitives {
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
        let Some(cost) = it.cost else { continue };
        eprintln!(
            "iteration {}: {} primitives, delta {:.3}: {} expansions in {:.3} s, optimizer {:.2} s -> solution, cost {cost:.1} s",
            it.iteration,
            it.primitives,
            it.delta,
            it.search.expansions,
            it.search.time_s,
            it.optimizer_s,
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
    solution.save(args.out)?;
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
    let world = problem.world();
    let index = crate::search::primitive_index(problem, &library);
    let search_params = crate::search::SearchParams {
        delta: params.delta,
        time_limit_s: params.time_limit_s,
        heuristic_weight: params.heuristic_weight,
        max_candidates: params.max_candidates,
        ..Default::default()
    };
    let mut rng = crate::seed::rng_for(args.seed, 0);
    let outcome =
        crate::search::search(problem, &world, &library, &index, &search_params, &mut rng);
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
        s.time_s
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
        time_s: Some(s.time_s),
        solutions: Vec::new(),
    };
    solution.save(args.out)?;
    eprintln!(
        "wrote a delta-bounded trajectory of {} actions (cost {:.1} s) to {}",
        solution.actions.len(),
        solution.cost.unwrap_or(0.0),
        args.out.display()
    );
    Ok(true)
}

/// What `dbtrain dataset` does besides building.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum DatasetAction {
    /// Combine the part files of every shard into the dataset files.
    Merge,
}

/// `dbtrain dataset`: builds or resumes a dataset (this shard's instances), or merges the parts.
pub fn dataset(
    action: Option<DatasetAction>,
    config: &Path,
    out: Option<&Path>,
    seed: Option<u64>,
    shard: Option<crate::dataset::Shard>,
) -> anyhow::Result<()> {
    let mut config = crate::dataset::DatasetConfig::load(config)?;
    config.seed = seed.unwrap_or(config.seed);
    let out = out.map_or_else(|| config.default_out(), Path::to_path_buf);
    if action == Some(DatasetAction::Merge) {
        crate::dataset::merge(&config, &out)?;
        eprintln!(
            "merged {} instances into {}",
            config.instances,
            out.display()
        );
        return Ok(());
    }
    let shard = shard.unwrap_or(crate::dataset::Shard::ALL);
    let summary = crate::dataset::run(&config, &out, shard, true)?;
    eprintln!("{}", summary.describe(&config.name, &out));
    Ok(())
}

/// `dbtrain train`: trains (or resumes) the models of a training config in `out` (default
/// `runs/<name>/`), and copies its shipped part to `ship_to` when given.
pub fn train(
    config: &Path,
    out: Option<&Path>,
    seed: Option<u64>,
    ship_to: Option<&Path>,
) -> anyhow::Result<()> {
    let mut config = crate::diffusion::TrainConfig::load(config)?;
    config.seed = seed.unwrap_or(config.seed);
    let run = out.map_or_else(|| config.run_dir(), Path::to_path_buf);
    if let Some(to) = ship_to
        && to.exists()
    {
        anyhow::bail!("--ship-to: {} exists; ship into a new folder", to.display());
    }
    let summary = crate::diffusion::train(&config, &run, true)?;
    eprintln!("{}", summary.describe());
    if let Some(to) = ship_to {
        let bytes = crate::diffusion::ship(&run, to)?;
        eprintln!(
            "shipped the best epoch of {} to {} ({:.1} MB)",
            run.display(),
            to.display(),
            bytes as f64 / 1e6
        );
    }
    Ok(())
}

/// `dbtrain bench`: runs (or resumes) the bench of a config in `out` (default
/// `<model>/bench/<name>/`) and prints its tables.
pub fn bench(config: &Path, out: Option<&Path>, seed: Option<u64>) -> anyhow::Result<()> {
    let mut config = crate::bench::BenchConfig::load(config)?;
    config.seed = seed.unwrap_or(config.seed);
    let out = out.map_or_else(|| config.default_out(), Path::to_path_buf);
    let run = crate::bench::run(&config, &out, true)?;
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap_or_default();
    println!("{report}");
    eprintln!(
        "bench: {} trials ({} setting×instance units run now, {} done before) in {:.1} s; wrote {}",
        run.trials.len(),
        run.processed,
        run.skipped,
        run.wall_s,
        run.out.display()
    );
    Ok(())
}

/// `dbtrain quickstart`: runs (or resumes) the pipeline at small scale in `out` and prints the
/// bench's table, the validation verdict, the stages' times and the files.
pub fn quickstart(out: &Path, seed: u64) -> anyhow::Result<()> {
    let run = crate::quickstart::run(out, seed, true)?;
    println!("{}", crate::quickstart::summary(&run, out));
    Ok(())
}

/// `dbtrain tune`: runs (or resumes) the successive-halving search of a tune config in `out`
/// (default `runs/<name>/tune/`) and prints its report.
pub fn tune(config: &Path, out: Option<&Path>, seed: Option<u64>) -> anyhow::Result<()> {
    let mut config = crate::tune::TuneConfig::load(config)?;
    config.seed = seed.unwrap_or(config.seed);
    let out = out.map_or_else(
        || Path::new("runs").join(&config.name).join("tune"),
        Path::to_path_buf,
    );
    let run = crate::tune::run(&config, &out, true)?;
    let report = std::fs::read_to_string(run.out.join("report.md")).unwrap_or_default();
    println!("{report}");
    eprintln!(
        "tune: {} trial×rung trainings now ({} results in all) in {:.1} s; best trial {} ({}); its config: {}",
        run.trained,
        run.results.len(),
        run.wall_s,
        run.best,
        run.best_run.display(),
        run.out.join("best.toml").display()
    );
    Ok(())
}

/// Options of `dbtrain corpus`.
#[derive(Debug, Clone, clap::Args)]
pub struct CorpusArgs {
    /// Robot type, e.g. car1_v0.
    #[arg(long)]
    pub robot: String,
    /// Folder of canonical problems: every `*.yaml` in it but solutions [default:
    /// instances/<robot>].
    #[arg(long, value_name = "DIR")]
    pub problems: Option<std::path::PathBuf>,
    /// Dataset config whose `[instance]` table draws the random instances [default:
    /// configs/dataset/<robot>.toml].
    #[arg(long, value_name = "FILE")]
    pub dataset_config: Option<std::path::PathBuf>,
    /// Planner seeds per canonical problem.
    #[arg(long, default_value_t = 3)]
    pub seeds: u64,
    /// Planner iterations per run; each search that finds a path gives an entry.
    #[arg(long, default_value_t = 2)]
    pub iterations: usize,
    /// Random instances (each with at least one search result).
    #[arg(long, default_value_t = 20)]
    pub random: usize,
    /// Seed of the random instances and their planner runs.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Output file (MessagePack) [default: benches/corpus/<robot>.msgpack].
    #[arg(long)]
    pub out: Option<std::path::PathBuf>,
}

/// `dbtrain corpus`: plans on the canonical problems and random instances with the default
/// library and writes every search result the optimizer would get.
pub fn corpus(args: &CorpusArgs) -> anyhow::Result<()> {
    let model = crate::robot::robot_by_name(&args.robot)?;
    if args.iterations == 0 {
        anyhow::bail!("--iterations: must be at least 1");
    }
    let folder = args
        .problems
        .clone()
        .unwrap_or_else(|| Path::new("instances").join(&args.robot));
    let mut files: Vec<_> = std::fs::read_dir(&folder)
        .with_context(|| format!("--problems: cannot read {}", folder.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| {
            let name = p.to_string_lossy();
            name.ends_with(".yaml") && !name.ends_with(".solution.yaml")
        })
        .collect();
    files.sort();
    let mut problems = Vec::new();
    for file in &files {
        let name = file
            .file_stem()
            .map(|s| s.to_string_lossy().into_owned())
            .unwrap_or_default();
        problems.push((name, crate::error::read_text(file)?));
    }
    let dataset = args
        .dataset_config
        .clone()
        .unwrap_or_else(|| Path::new("configs/dataset").join(format!("{}.toml", args.robot)));
    let instance = crate::dataset::DatasetConfig::load(&dataset)?.instance;
    let spec = crate::corpus::CorpusSpec {
        problems,
        seeds: args.seeds,
        iterations: args.iterations,
        random: args.random,
        instance,
        seed: args.seed,
    };
    let library = default_library(model.as_ref())?;
    let clock = std::time::Instant::now();
    let corpus = crate::corpus::build_corpus(&args.robot, &library, &spec, &mut |line| {
        eprintln!("{line}")
    })?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| Path::new("benches/corpus").join(format!("{}.msgpack", args.robot)));
    if let Some(parent) = out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("--out: cannot create {}", parent.display()))?;
    }
    corpus.save(&out)?;
    eprintln!(
        "wrote {} entries ({} canonical) to {} in {:.1} s",
        corpus.entries.len(),
        corpus.entries.iter().filter(|e| e.canonical).count(),
        out.display(),
        clock.elapsed().as_secs_f64()
    );
    Ok(())
}
