//! The benchmark (paper §VI, Tables I–III): kMP-db-A* with baseline primitives against
//! kMP-db-A* with the primitives of a trained run, on the same random instances with the same
//! planner seeds, under the default planner settings and under each swept one, plus the
//! canonical instances in a table of their own.
//!
//! Layout of `<out>/`: `config.toml` (the resolved config), `instances/NNNN.yaml` (the random
//! instances), `parts/SS_KIIII.msgpack` (the trials of one setting and instance, written
//! atomically: what a rerun skips), and once every part is there `results.parquet` (one row per
//! trial), `report.md` (the tables), `regret.svg` (the regret distributions) and `anytime.svg`
//! (success and best cost against wall time, per arm).

mod anytime;
mod compare;
mod config;
mod report;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::time::Instant;

use anyhow::Context;
use serde::{Deserialize, Serialize};

pub use crate::trial::{Arm, Trial};
pub use compare::{Compared, run_all};
pub use config::{BenchConfig, Setting, Sweep};
pub use report::{Machine, Summary, random_instances, random_table, regrets, summarize};

use crate::error::InputError;
use crate::files::write_atomic;
use crate::learn::ModelSet;
use crate::parquet_io::TableWriter;
use crate::planner::{LibrarySource, PlannerParams, PrimitiveSource};
use crate::primitive::{PrimitiveLibrary, baseline_set};
use crate::problem::{Problem, generate_instance};
use crate::progress;
use crate::seed::{Fingerprint, derive_seed, stable_hash_bytes};
use crate::trial::{TrialLabel, run_trial};

/// Purposes of derived seeds, so that no two random choices share a stream (1: the baseline
/// libraries, `baseline_set`).
const PLAN_SEED: u64 = 2;
const MODEL_SEED: u64 = 3;

/// A trial of the default setting on random instance `instance` that found `found` (time in
/// the loop, cost) after `inference_s` of sampling: for the report's and plots' tests.
#[cfg(test)]
fn test_trial(instance: &str, arm: Arm, found: &[(f64, f64)], inference_s: f64) -> Trial {
    Trial {
        table: "random".into(),
        setting: "default".into(),
        primitives0: 100,
        delta0: 0.5,
        instance: instance.into(),
        trial: 0,
        arm,
        solved: !found.is_empty(),
        duration_s: found.first().map(|f| f.0),
        duration_work_s: None,
        first_cost: found.first().map(|f| f.1),
        best_cost: found.iter().map(|f| f.1).reduce(f64::min),
        solutions: found.len(),
        rejected: 0,
        iterations: 1,
        loop_s: 1.0,
        inference_s,
        inference_work_s: 0.0,
        solution_times_s: found.iter().map(|f| f.0).collect(),
        solution_costs: found.iter().map(|f| f.1).collect(),
    }
}

/// The trials of one setting on one instance, as stored in a part file.
#[derive(Debug, Clone, Serialize, Deserialize)]
struct Part {
    fingerprint: u64,
    trials: Vec<Trial>,
}

/// One instance of the bench.
struct Instance {
    table: &'static str,
    name: String,
    problem: Problem,
}

/// One work item: all trials (both arms) of one setting on one instance.
#[derive(Debug, Clone, Copy)]
struct Unit {
    setting: usize,
    instance: usize,
}

/// What a bench run did.
#[derive(Debug, Clone, PartialEq)]
pub struct BenchRun {
    /// The output folder.
    pub out: PathBuf,
    /// Units (setting × instance) run now.
    pub processed: usize,
    /// Units already done by an earlier run.
    pub skipped: usize,
    /// Every trial of the bench.
    pub trials: Vec<Trial>,
    /// Wall time of this run (s).
    pub wall_s: f64,
}

/// The label of a setting in tables and files.
fn setting_label(setting: &Setting) -> String {
    match setting {
        Setting::Default => "default".into(),
        Setting::Primitives(n) => format!("primitives0={n}"),
        Setting::Delta(d) => format!("delta0={d}"),
    }
}

fn part_path(out: &Path, unit: &Unit, instances: &[Instance]) -> PathBuf {
    let kind = if instances[unit.instance].table == "random" {
        'r'
    } else {
        'c'
    };
    out.join("parts").join(format!(
        "{:02}_{kind}{:04}.msgpack",
        unit.setting, unit.instance
    ))
}

/// The stamp of this bench's parts: the config, the run's progress record (which names the
/// checkpoints benchmarked, so a run trained further is a new bench) and the canonical files'
/// contents.
fn inputs_fingerprint(config: &BenchConfig) -> Result<u64, InputError> {
    let mut bytes = config.fingerprint().to_le_bytes().to_vec();
    let state = config.model.join("state.json");
    for path in std::iter::once(&state).chain(&config.canonical) {
        let content = std::fs::read(path).map_err(|e| InputError::io(path, e))?;
        bytes.extend(stable_hash_bytes(&content).to_le_bytes());
    }
    Ok(stable_hash_bytes(&bytes))
}

impl crate::parts::Stamped for Part {
    fn fingerprint(&self) -> u64 {
        self.fingerprint
    }
}

/// The random instances (saved under `out/instances/`) and the canonical ones.
fn load_instances(config: &BenchConfig, out: &Path) -> anyhow::Result<Vec<Instance>> {
    let robot = config.robot_model();
    let mut instances = Vec::new();
    for i in 0..config.instances {
        let instance = generate_instance(robot.clone(), &config.instance, config.seed, i as u64)
            .with_context(|| format!("random instance {i}"))?;
        instance.save(&crate::problem::instance_path(
            &out.join("instances"),
            i as u64,
        ))?;
        instances.push(Instance {
            table: "random",
            name: format!("{i:04}"),
            problem: instance.problem,
        });
    }
    for (i, path) in config.canonical.iter().enumerate() {
        let problem = Problem::load(path).with_context(|| format!("canonical[{i}]"))?;
        if problem.robot.name() != config.robot {
            anyhow::bail!(
                "canonical[{i}]: {} is a {} problem, the bench is for {}",
                path.display(),
                problem.robot.name(),
                config.robot
            );
        }
        let name = path
            .file_stem()
            .map_or_else(|| format!("canonical{i}"), |s| s.to_string_lossy().into());
        instances.push(Instance {
            table: "canonical",
            name,
            problem,
        });
    }
    Ok(instances)
}

/// Runs (or resumes) the bench of `config` in `out`; once every unit is done writes
/// `results.parquet`, `report.md` and `regret.svg` and returns every trial.
pub fn run(config: &BenchConfig, out: &Path, progress: bool) -> anyhow::Result<BenchRun> {
    let clock = Instant::now();
    let robot = config.robot_model();
    // Fail early (before any planning or writing) when the run cannot be loaded or the folder
    // holds another bench.
    ModelSet::load(&config.model, robot.clone()).context("model")?;
    let fingerprint = inputs_fingerprint(config)?;
    crate::parts::check_folder::<Part>(&out.join("parts"), fingerprint, "bench")?;
    for dir in [out.join("parts"), out.join("instances")] {
        std::fs::create_dir_all(&dir)
            .with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    }
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let instances = load_instances(config, out)?;
    let settings = config.settings();
    let units: Vec<Unit> = settings
        .iter()
        .enumerate()
        .flat_map(|(s, setting)| {
            instances
                .iter()
                .enumerate()
                .filter(move |(_, instance)| {
                    *setting == Setting::Default || instance.table == "random"
                })
                .map(move |(i, _)| Unit {
                    setting: s,
                    instance: i,
                })
        })
        .collect();
    let job = crate::parts::Job {
        kind: "bench",
        fingerprint,
        part_path: |unit: &Unit| part_path(out, unit, &instances),
    };
    let pending = job.pending::<Unit, Part>(&units)?;
    let libraries = pending.setup(|| {
        baseline_set(
            robot.as_ref(),
            config.library_size,
            config.seed,
            config.trials,
        )
    });
    let jobs = if config.jobs == 0 {
        std::thread::available_parallelism().map_or(1, usize::from)
    } else {
        config.jobs
    };
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(jobs)
        .build()
        .context("cannot start the bench's worker threads")?;
    let bar = progress::bar(
        pending.units.len() as u64,
        progress,
        "{prefix} [{bar:30}] {pos}/{len} setting×instance units {msg} (ETA {eta})",
    );
    bar.set_prefix(format!("bench {}", config.name));
    let solved = [AtomicUsize::new(0), AtomicUsize::new(0)];
    let context = UnitContext {
        config,
        settings: &settings,
        instances: &instances,
        libraries: &libraries,
    };
    pool.install(|| {
        job.run(
            &pending,
            &bar,
            || {
                let mut models = ModelSet::load(&config.model, robot.clone())?;
                if let Some(steps) = config.sampling_steps {
                    models = models.with_sampling_steps(steps);
                }
                if let Some(factor) = config.cache_factor {
                    models = models.with_cache_factor(factor);
                }
                Ok::<_, anyhow::Error>(models)
            },
            |models, unit| {
                let models = models
                    .as_ref()
                    .map_err(|e| anyhow::anyhow!("model: {e:#}"))?;
                let trials = context.run_unit(unit, models);
                for t in &trials {
                    let arm = usize::from(t.arm == Arm::Model);
                    solved[arm].fetch_add(usize::from(t.solved), Ordering::Relaxed);
                }
                Ok(Part {
                    fingerprint,
                    trials,
                })
            },
            |_, done| {
                let n = done * config.trials;
                format!(
                    "solved: baseline {}/{n}, model {}/{n}",
                    solved[0].load(Ordering::Relaxed),
                    solved[1].load(Ordering::Relaxed)
                )
            },
        )
    })?;
    let trials: Vec<Trial> = job
        .collect::<Unit, Part>(&units)?
        .into_iter()
        .flat_map(|part| part.trials)
        .collect();
    write_results(&trials, &out.join("results.parquet"))?;
    let machine = Machine::this(jobs);
    let summaries = summarize(&trials);
    write_atomic(
        &out.join("report.md"),
        report::markdown(config, &summaries, &trials, &machine).as_bytes(),
    )?;
    write_atomic(
        &out.join("regret.svg"),
        report::regret_svg(&trials)?.as_bytes(),
    )?;
    write_atomic(
        &out.join("anytime.svg"),
        anytime::anytime_svg(&trials, config.planner.time_limit_s)?.as_bytes(),
    )?;
    Ok(BenchRun {
        out: out.to_path_buf(),
        processed: pending.units.len(),
        skipped: pending.skipped,
        trials,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// What every unit needs.
struct UnitContext<'a> {
    config: &'a BenchConfig,
    settings: &'a [Setting],
    instances: &'a [Instance],
    libraries: &'a [PrimitiveLibrary],
}

impl UnitContext<'_> {
    /// Both arms' trials of one setting on one instance, the arms alternating so that both see
    /// the same machine conditions.
    fn run_unit(&self, unit: &Unit, models: &ModelSet) -> Vec<Trial> {
        let setting = &self.settings[unit.setting];
        let params = setting.apply(&self.config.planner);
        let instance = &self.instances[unit.instance];
        let mut trials = Vec::with_capacity(2 * self.config.trials);
        for t in 0..self.config.trials {
            let mut baseline = LibrarySource::new(self.libraries[t].clone());
            trials.push(self.trial(instance, setting, &params, t, Arm::Baseline, &mut baseline));
            let mut sampled = models.source(
                &instance.problem,
                params.primitives,
                derive_seed(self.config.seed, &[MODEL_SEED, t as u64]),
            );
            trials.push(self.trial(instance, setting, &params, t, Arm::Model, &mut sampled));
        }
        trials
    }

    /// One trial of `arm` with primitives from `source`.
    fn trial(
        &self,
        instance: &Instance,
        setting: &Setting,
        params: &PlannerParams,
        t: usize,
        arm: Arm,
        source: &mut dyn PrimitiveSource,
    ) -> Trial {
        let label = TrialLabel {
            table: instance.table.to_string(),
            setting: setting_label(setting),
            instance: instance.name.clone(),
            trial: t,
            arm,
        };
        let seed = derive_seed(self.config.seed, &[PLAN_SEED, t as u64]);
        run_trial(&instance.problem, source, params, seed, label)
    }
}

/// One row per trial.
fn write_results(trials: &[Trial], path: &Path) -> Result<(), InputError> {
    TableWriter::new(trials)
        .text("table", |t| t.table.clone())
        .text("setting", |t| t.setting.clone())
        .u32("primitives0", |t| t.primitives0 as u32)
        .f64("delta0", |t| t.delta0)
        .text("instance", |t| t.instance.clone())
        .u32("trial", |t| t.trial as u32)
        .text("arm", |t| t.arm.name().to_string())
        .bool("solved", |t| t.solved)
        .opt_f64("duration_s", |t| t.duration_s)
        .opt_f64("duration_work_s", |t| t.duration_work_s)
        .opt_f64("first_cost", |t| t.first_cost)
        .opt_f64("best_cost", |t| t.best_cost)
        .u32("solutions", |t| t.solutions as u32)
        .u32("rejected", |t| t.rejected as u32)
        .u32("iterations", |t| t.iterations as u32)
        .f64("loop_s", |t| t.loop_s)
        .f64("inference_s", |t| t.inference_s)
        .f64("inference_work_s", |t| t.inference_work_s)
        .opt_f64("duration_with_sampling_s", Trial::duration_with_sampling_s)
        .list_f64("solution_times_s", |t| &t.solution_times_s)
        .list_f64("solution_costs", |t| &t.solution_costs)
        .write(path)
}
