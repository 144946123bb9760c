//! `dbtrain train`: one conditioned DDPM per primitive length, trained on a dataset, scored by
//! running the planner with the current models on a fixed validation set, checkpointed so that
//! an interrupted run resumes, and summarized in `metrics.parquet` and `training.svg`.
//!
//! Run folder `runs/<name>/`: `config.toml` (the config, which `ModelSet::load` reads back),
//! `length_LL/epoch_EEEEE/` (checkpoints: the last and the best-scoring epoch's), `baseline.json`
//! (the baseline's trials on the validation set), `state.json` (progress: the record that names
//! those two epochs), `metrics.parquet`, `training.svg`.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use anyhow::Context;
use polars::prelude::*;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use super::layout::{
    Condition, PAPER_CONDITIONS, condition_len, row_condition, row_sample, sample_len,
};
use super::source::ModelSet;
use super::{DenoiserConfig, ScheduleKind, Trainer};
use crate::dataset::{DatasetConfig, Shard, read_rows, rows_file};
use crate::error::{InputError, check_name, check_robot, parse_toml, read_text, write_atomic};
use crate::planner::{LibrarySource, PlannerParams, PrimitiveSource, default_params, plan};
use crate::primitive::{RolloutConfig, rollout_library};
use crate::problem::{Problem, generate_instance};
use crate::progress;
use crate::robot::{Robot, robot_by_name};
use crate::seed::{derive_seed, rng_for};
use crate::stats::{median, medians_by_key};

/// The network's shape (the dimensions come from the robot and the length).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct ModelConfig {
    /// Hidden layer width.
    pub hidden: usize,
    /// Hidden layers.
    pub depth: usize,
    /// Length of the timestep embedding.
    pub time_embedding: usize,
    /// Diffusion steps T.
    pub steps: usize,
    /// Noise schedule.
    pub schedule: ScheduleKind,
}

impl Default for ModelConfig {
    fn default() -> Self {
        let d = DenoiserConfig::new(1, 0);
        ModelConfig {
            hidden: d.hidden,
            depth: d.depth,
            time_embedding: d.time_embedding,
            steps: d.steps,
            schedule: d.schedule,
        }
    }
}

/// The optimization.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct TrainingConfig {
    /// Passes over each length's rows.
    pub epochs: usize,
    /// Samples per Adam step.
    pub batch_size: usize,
    /// Adam's learning rate.
    pub learning_rate: f64,
    /// Weight each row's loss by its rel_cost (cheaper solutions count more).
    pub rel_cost_weighting: bool,
    /// Use at most this many rows per length (a seeded subset); None: all.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub max_rows: Option<usize>,
}

impl Default for TrainingConfig {
    fn default() -> Self {
        TrainingConfig {
            epochs: 100,
            batch_size: 256,
            learning_rate: 1e-3,
            rel_cost_weighting: false,
            max_rows: None,
        }
    }
}

/// The planner-in-the-loop score.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EvaluationConfig {
    /// Score (and maybe keep the best checkpoint) every this many epochs.
    pub every: usize,
    /// Validation instances, drawn like the dataset's but from `seed`.
    pub instances: usize,
    /// Planner seeds per instance.
    pub seeds: usize,
    /// Seed of the validation instances; must differ from the dataset's.
    pub seed: u64,
    /// Planner time limit per trial (s).
    pub time_limit_s: f64,
    /// Planner iterations per trial (the machine-independent budget).
    pub max_iterations: usize,
    /// Rollout primitives in the baseline library.
    pub library_size: usize,
}

impl Default for EvaluationConfig {
    fn default() -> Self {
        EvaluationConfig {
            every: 10,
            instances: 10,
            seeds: 2,
            seed: 1_000_003,
            time_limit_s: 5.0,
            max_iterations: 4,
            library_size: 2000,
        }
    }
}

/// How the planner uses the models.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SamplingConfig {
    /// Fraction p_n of the primitives from each length's model (same order as `lengths`);
    /// empty: equal shares.
    pub fractions: Vec<f64>,
    /// Primitives sampled before the loop, as a multiple of n₀ (the paper's 5); an iteration
    /// that needs more than there are samples the rest when it starts.
    pub cache_factor: usize,
    /// Network evaluations per sample (strided sampling over the model's T steps, at least 2);
    /// None: all T, the paper's ancestral sampling. Fewer is proportionally faster; what it
    /// costs in planning is for the bench to say.
    pub steps: Option<usize>,
}

impl Default for SamplingConfig {
    fn default() -> Self {
        SamplingConfig {
            fractions: Vec::new(),
            cache_factor: 5,
            steps: None,
        }
    }
}

/// A training config (`configs/train/<name>.toml`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrainConfig {
    /// Run name: the folder `runs/<name>/` (default: the file's stem).
    #[serde(default)]
    pub name: String,
    /// Robot type name (must match the dataset's).
    pub robot: String,
    /// Dataset folder (made by `dbtrain dataset`).
    pub dataset: PathBuf,
    /// Dataset config that builds `dataset` first when its rows files are not there yet.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub dataset_config: Option<PathBuf>,
    /// Primitive lengths, one model each (each must be in the dataset).
    pub lengths: Vec<usize>,
    /// Condition features (default: the paper's set).
    #[serde(default = "paper_conditions")]
    pub conditions: Vec<Condition>,
    /// Seed of every random choice.
    #[serde(default)]
    pub seed: u64,
    /// Network shape.
    #[serde(default)]
    pub model: ModelConfig,
    /// Optimization.
    #[serde(default)]
    pub training: TrainingConfig,
    /// Planner-in-the-loop score.
    #[serde(default)]
    pub evaluation: EvaluationConfig,
    /// How the planner uses the models.
    #[serde(default)]
    pub sampling: SamplingConfig,
}

fn paper_conditions() -> Vec<Condition> {
    PAPER_CONDITIONS.to_vec()
}

impl TrainConfig {
    /// Reads and validates a config; errors name the file and the field.
    pub fn load(path: &Path) -> Result<TrainConfig, InputError> {
        TrainConfig::from_toml(&read_text(path)?, &path.display().to_string())
    }

    /// Parses and validates config TOML from the file `file` (named in errors; its stem is the
    /// default name).
    pub fn from_toml(text: &str, file: &str) -> Result<TrainConfig, InputError> {
        let mut config: TrainConfig = parse_toml(text, file)?;
        if config.name.is_empty() {
            config.name = Path::new(file)
                .file_stem()
                .and_then(|s| s.to_str())
                .unwrap_or("run")
                .to_string();
        }
        config.validate(file)?;
        Ok(config)
    }

    /// Checks every field's range; errors name `file` and the field.
    pub fn validate(&self, file: &str) -> Result<(), InputError> {
        let bad = |field: &str, message: String| Err(InputError::field(file, field, message));
        check_robot(file, &self.robot)?;
        check_name(file, &self.name)?;
        if self.lengths.is_empty() || self.lengths.contains(&0) {
            return bad("lengths", "must list at least one length ≥ 1".into());
        }
        let mut distinct = self.lengths.clone();
        distinct.sort_unstable();
        distinct.dedup();
        if distinct.len() != self.lengths.len() {
            return bad("lengths", "lists a length twice".into());
        }
        if self.conditions.is_empty() {
            return bad("conditions", "must list at least one condition".into());
        }
        let m = &self.model;
        if m.hidden == 0 || m.steps == 0 || m.time_embedding == 0 || m.time_embedding % 2 == 1 {
            return bad(
                "model",
                "hidden and steps must be ≥ 1, time_embedding even and ≥ 2".into(),
            );
        }
        let t = &self.training;
        if t.epochs == 0 || t.batch_size == 0 {
            return bad(
                "training",
                "epochs and batch_size must be at least 1".into(),
            );
        }
        if !(t.learning_rate > 0.0 && t.learning_rate.is_finite()) {
            return bad("training.learning_rate", "must be a positive number".into());
        }
        if t.max_rows == Some(0) {
            return bad(
                "training.max_rows",
                "must be at least 1 (or left out)".into(),
            );
        }
        let e = &self.evaluation;
        if e.every == 0
            || e.instances == 0
            || e.seeds == 0
            || e.max_iterations == 0
            || e.library_size == 0
        {
            return bad(
                "evaluation",
                "every, instances, seeds, max_iterations and library_size must be at least 1"
                    .into(),
            );
        }
        if !(e.time_limit_s > 0.0 && e.time_limit_s.is_finite()) {
            return bad("evaluation.time_limit_s", "must be positive".into());
        }
        let f = &self.sampling.fractions;
        if !f.is_empty()
            && (f.len() != self.lengths.len()
                || f.iter().any(|&p| !(p >= 0.0 && p.is_finite()))
                || f.iter().sum::<f64>() <= 0.0)
        {
            return bad(
                "sampling.fractions",
                "one non-negative fraction per length, not all zero".into(),
            );
        }
        if self.sampling.cache_factor == 0 {
            return bad("sampling.cache_factor", "must be at least 1".into());
        }
        if let Some(steps) = self.sampling.steps
            && !(2..=self.model.steps).contains(&steps)
        {
            return bad(
                "sampling.steps",
                format!(
                    "must be 2 to model.steps ({}), not {steps}",
                    self.model.steps
                ),
            );
        }
        Ok(())
    }

    /// The fraction of each length, normalized to sum to 1.
    pub fn fractions(&self) -> Vec<f64> {
        let f = if self.sampling.fractions.is_empty() {
            vec![1.0; self.lengths.len()]
        } else {
            self.sampling.fractions.clone()
        };
        let sum: f64 = f.iter().sum();
        f.iter().map(|p| p / sum).collect()
    }

    /// The run folder `runs/<name>/`.
    pub fn run_dir(&self) -> PathBuf {
        Path::new("runs").join(&self.name)
    }

    /// The network and chain of the model for primitives of `length` steps.
    pub fn denoiser(&self, robot: &dyn Robot, length: usize) -> DenoiserConfig {
        DenoiserConfig {
            sample_dim: sample_len(robot, length),
            condition_dim: condition_len(robot, &self.conditions),
            hidden: self.model.hidden,
            depth: self.model.depth,
            time_embedding: self.model.time_embedding,
            steps: self.model.steps,
            schedule: self.model.schedule,
        }
    }
}

/// The checkpoint folder of `length` after `epoch` epochs.
pub fn checkpoint_dir(run: &Path, length: usize, epoch: usize) -> PathBuf {
    run.join(format!("length_{length:02}"))
        .join(format!("epoch_{epoch:05}"))
}

/// The epochs of a run's last and best checkpoints, from its progress file (the one record a
/// training block commits atomically; checkpoints it does not name are leftovers).
pub fn checkpoint_epochs(run: &Path) -> anyhow::Result<(usize, Option<usize>)> {
    let path = run.join("state.json");
    let state: State = serde_json::from_str(&read_text(&path)?)
        .with_context(|| format!("{}: unreadable progress file", path.display()))?;
    Ok((state.epoch, state.best_epoch))
}

/// Removes the checkpoint folders of `lengths` that are neither epoch in `keep`: those of
/// superseded blocks, and those of a block interrupted before its progress file was written.
fn prune_checkpoints(run: &Path, lengths: &[usize], keep: &[usize]) -> anyhow::Result<()> {
    for &length in lengths {
        let dir = run.join(format!("length_{length:02}"));
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let name = entry.file_name().to_string_lossy().into_owned();
            let epoch = name
                .trim_start_matches('.')
                .strip_prefix("epoch_")
                .and_then(|rest| rest.split('.').next())
                .and_then(|n| n.parse::<usize>().ok());
            if epoch.is_some_and(|e| !keep.contains(&e)) {
                std::fs::remove_dir_all(entry.path())
                    .with_context(|| format!("cannot remove {}", entry.path().display()))?;
            }
        }
    }
    Ok(())
}

/// Checks a checkpoint's metadata against the expected robot and length.
pub fn check_meta(
    meta: &serde_json::Value,
    robot: &str,
    length: usize,
    dir: &Path,
) -> anyhow::Result<()> {
    let found_robot = meta.get("robot").and_then(|v| v.as_str()).unwrap_or("?");
    let found_length = meta.get("length").and_then(|v| v.as_u64()).unwrap_or(0);
    if found_robot != robot || found_length != length as u64 {
        anyhow::bail!(
            "{}: checkpoint is for {found_robot} length {found_length}, expected {robot} length {length}",
            dir.display()
        );
    }
    Ok(())
}

/// One planner trial on the validation set.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Trial {
    /// Validation instance index.
    pub instance: usize,
    /// Whether a solution was found.
    pub solved: bool,
    /// Time to the first solution (s), the source's sampling before the loop included (what a
    /// user waits for); None when unsolved.
    pub duration_s: Option<f64>,
    /// Cost of the best solution (s); None when unsolved.
    pub best_cost: Option<f64>,
}

/// The validation set: problems and the planner settings every trial uses.
struct Validation {
    problems: Vec<Problem>,
    params: PlannerParams,
    seeds: usize,
    /// A hash of everything the set depends on, so that a cached baseline is only reused for
    /// the same set.
    key: u64,
}

impl Validation {
    fn trials<'a>(
        &self,
        mut source: impl FnMut(&Problem, u64) -> Box<dyn PrimitiveSource + 'a>,
    ) -> Vec<Trial> {
        let mut trials = Vec::new();
        for (instance, problem) in self.problems.iter().enumerate() {
            for seed in 0..self.seeds as u64 {
                let mut primitives = source(problem, seed);
                let outcome = plan(problem, primitives.as_mut(), &self.params, seed);
                trials.push(Trial {
                    instance,
                    solved: !outcome.solutions.is_empty(),
                    duration_s: outcome
                        .solutions
                        .first()
                        .map(|s| s.time_s + primitives.preparation_s()),
                    best_cost: outcome.solutions.last().map(|s| s.cost),
                });
            }
        }
        trials
    }
}

/// The score of `trials` against the baseline's on the same set: 10 × success rate, minus the
/// median over solved trials of duration (end to end: sampling included) / baseline median
/// duration on that instance, minus the
/// same for the best cost (a ratio of 2 where nothing is comparable). Higher is better; the
/// baseline scores about 10·p − 2 against itself.
pub fn score(trials: &[Trial], baseline: &[Trial]) -> f64 {
    let ratios = |f: fn(&Trial) -> Option<f64>| {
        let per_instance = medians_by_key(
            baseline
                .iter()
                .filter(|t| t.solved)
                .filter_map(|t| Some((t.instance, f(t)?))),
        );
        median(
            &trials
                .iter()
                .filter(|t| t.solved)
                .filter_map(|t| Some(f(t)? / per_instance.get(&t.instance)?.max(1e-9)))
                .collect::<Vec<_>>(),
        )
        .unwrap_or(2.0)
    };
    let success = trials.iter().filter(|t| t.solved).count() as f64 / trials.len().max(1) as f64;
    10.0 * success - ratios(|t| t.duration_s) - ratios(|t| t.best_cost)
}

/// One line of the metrics table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metric {
    /// Epochs done.
    pub epoch: usize,
    /// Primitive length of the model.
    pub length: usize,
    /// Mean training loss of that epoch.
    pub loss: f64,
    /// Planner score of all models after that epoch, where one was taken.
    pub score: Option<f64>,
}

/// Progress saved after every evaluation block.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct State {
    epoch: usize,
    best_score: Option<f64>,
    best_epoch: Option<usize>,
    baseline_score: f64,
    metrics: Vec<Metric>,
}

/// What a training run produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TrainSummary {
    /// The run folder.
    pub run: PathBuf,
    /// Epochs done.
    pub epochs: usize,
    /// Best planner score and its epoch.
    pub best: Option<(f64, usize)>,
    /// The baseline's score on the validation set.
    pub baseline_score: f64,
    /// Training samples per second of gradient-step time (all lengths together, this run's
    /// epochs only; the planner evaluations are not counted).
    pub samples_per_s: f64,
    /// Time spent in the planner evaluations of this run: the baseline (when not cached) and
    /// every scoring round (s).
    pub evaluation_s: f64,
    /// Wall time of this run (s).
    pub wall_s: f64,
}

impl TrainSummary {
    /// One line for the log: epochs, time, throughput, the best score against the baseline's.
    pub fn describe(&self) -> String {
        if self.samples_per_s == 0.0 && self.evaluation_s == 0.0 {
            return format!(
                "nothing to train: {} holds {} epochs{}",
                self.run.display(),
                self.epochs,
                self.best
                    .map(|(score, epoch)| format!(
                        ", best score {score:.2} at epoch {epoch} (baseline {:.2})",
                        self.baseline_score
                    ))
                    .unwrap_or_default()
            );
        }
        let best = self
            .best
            .map(|(score, epoch)| format!("best score {score:.2} at epoch {epoch}"))
            .unwrap_or_else(|| "no score yet".into());
        format!(
            "trained {} epochs in {:.1} s ({:.0} samples/s in gradient steps, {:.1} s in planner evaluations); {best}, baseline {:.2}; wrote {}",
            self.epochs,
            self.wall_s,
            self.samples_per_s,
            self.evaluation_s,
            self.baseline_score,
            self.run.display()
        )
    }
}

/// A training stopped because a model's loss stopped being a number: a setting to change (the
/// learning rate, say), not a failure of the machine; `tune` counts such a trial as failed.
#[derive(Debug, Clone, PartialEq)]
pub struct Diverged {
    /// The model's primitive length.
    pub length: usize,
    /// The epoch whose mean loss was not finite.
    pub epoch: usize,
    /// That loss.
    pub loss: f64,
}

impl std::fmt::Display for Diverged {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "length {}: the loss diverged at epoch {} ({}); lower training.learning_rate (the last good checkpoints are kept)",
            self.length, self.epoch, self.loss
        )
    }
}

impl std::error::Error for Diverged {}

/// Training data of one length.
struct LengthData {
    length: usize,
    samples: Vec<Vec<f32>>,
    conditions: Vec<Vec<f32>>,
    weights: Option<Vec<f32>>,
}

fn load_data(config: &TrainConfig, robot: &dyn Robot) -> anyhow::Result<Vec<LengthData>> {
    let mut data = Vec::new();
    for &length in &config.lengths {
        let path = rows_file(&config.dataset, length);
        let mut rows = read_rows(&path).with_context(|| {
            format!(
                "lengths: no rows of length {length} in the dataset {}",
                config.dataset.display()
            )
        })?;
        if rows.is_empty() {
            anyhow::bail!("{}: no rows", path.display());
        }
        if let Some(most) = config.training.max_rows.filter(|&m| m < rows.len()) {
            use rand::seq::SliceRandom;
            rows.shuffle(&mut rng_for(
                derive_seed(config.seed, &[7, length as u64]),
                0,
            ));
            rows.truncate(most);
        }
        let expected = sample_len(robot, length);
        if let Some(bad) = rows.iter().position(|r| row_sample(r).len() != expected) {
            anyhow::bail!(
                "{}: row {bad} does not fit {} windows of length {length}",
                path.display(),
                robot.name()
            );
        }
        data.push(LengthData {
            length,
            samples: rows.iter().map(row_sample).collect(),
            conditions: rows
                .iter()
                .map(|r| row_condition(r, &config.conditions))
                .collect(),
            weights: config
                .training
                .rel_cost_weighting
                .then(|| rows.iter().map(|r| r.rel_cost as f32).collect()),
        });
    }
    Ok(data)
}

/// Builds the dataset first when the config names its config and it is not there yet.
fn ensure_dataset(config: &TrainConfig) -> anyhow::Result<DatasetConfig> {
    let manifest = config.dataset.join("config.toml");
    let complete = config
        .lengths
        .iter()
        .all(|&l| rows_file(&config.dataset, l).exists());
    if !complete {
        let Some(dataset_config) = &config.dataset_config else {
            anyhow::bail!(
                "dataset: {} has no rows yet; build it with `dbtrain dataset` or set dataset_config",
                config.dataset.display()
            );
        };
        let dataset = DatasetConfig::load(dataset_config)?;
        eprintln!("building the dataset {} first", config.dataset.display());
        crate::dataset::run(&dataset, &config.dataset, Shard::ALL, true)?;
    }
    let text = read_text(&manifest)?;
    let dataset = DatasetConfig::from_toml(&text, &manifest.display().to_string(), "dataset")?;
    if dataset.robot != config.robot {
        anyhow::bail!(
            "robot: the config says {}, the dataset {} is for {}",
            config.robot,
            config.dataset.display(),
            dataset.robot
        );
    }
    if dataset.seed == config.evaluation.seed {
        anyhow::bail!(
            "evaluation.seed: must differ from the dataset's seed ({}), or the validation instances are training instances",
            dataset.seed
        );
    }
    Ok(dataset)
}

fn validation(
    config: &TrainConfig,
    dataset: &DatasetConfig,
    robot: Arc<dyn Robot>,
) -> anyhow::Result<Validation> {
    let problems = (0..config.evaluation.instances)
        .map(|i| {
            generate_instance(
                robot.clone(),
                &dataset.instance,
                config.evaluation.seed,
                i as u64,
            )
            .map(|instance| instance.problem)
            .with_context(|| format!("validation instance {i}"))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut params = default_params(robot.name());
    params.time_limit_s = config.evaluation.time_limit_s;
    params.max_iterations = Some(config.evaluation.max_iterations);
    let key = crate::seed::stable_hash(&format!(
        "{}\n{}\n{}\n{}",
        config.robot,
        toml::to_string(&config.evaluation)?,
        toml::to_string(&dataset.instance)?,
        toml::to_string(&params)?
    ));
    Ok(Validation {
        problems,
        params,
        seeds: config.evaluation.seeds,
        key,
    })
}

/// The baseline's trials on the validation set, computed once per run and cached. A resumed run
/// whose validation set changed (the dataset's instance parameters, the planner defaults) is an
/// error: its best checkpoint was chosen against the old baseline.
fn baseline_trials(
    config: &TrainConfig,
    run: &Path,
    validation: &Validation,
    robot: &dyn Robot,
    resuming: bool,
) -> anyhow::Result<Vec<Trial>> {
    let path = run.join("baseline.json");
    if let Ok(text) = std::fs::read_to_string(&path) {
        match serde_json::from_str::<BaselineFile>(&text) {
            Ok(file) if file.key == validation.key => return Ok(file.trials),
            Ok(_) if resuming => anyhow::bail!(
                "{}: the validation set changed since this run started (the dataset's instance parameters or the planner defaults), so its scores are no longer comparable; train under another name",
                path.display()
            ),
            Ok(_) => {}
            Err(e) => eprintln!(
                "note: {}: unreadable ({e}); running the baseline again",
                path.display()
            ),
        }
    }
    let library = rollout_library(
        robot,
        &RolloutConfig {
            count: config.evaluation.library_size,
            seed: derive_seed(config.evaluation.seed, &[1]),
            ..Default::default()
        },
        false,
    );
    let file = BaselineFile {
        key: validation.key,
        trials: validation.trials(|_, _| Box::new(LibrarySource::new(library.clone()))),
    };
    write_atomic(&path, serde_json::to_string(&file)?.as_bytes())?;
    Ok(file.trials)
}

/// `baseline.json`: the baseline's validation trials and the key of the validation set they
/// were run on.
#[derive(Debug, Serialize, Deserialize)]
struct BaselineFile {
    key: u64,
    trials: Vec<Trial>,
}

/// Trains the run of `config` in the folder `run`, or resumes it there: after an interruption,
/// or to train for more epochs (the only field that may change between the two).
pub fn train(config: &TrainConfig, run: &Path, progress: bool) -> anyhow::Result<TrainSummary> {
    let clock = std::time::Instant::now();
    let run = run.to_path_buf();
    std::fs::create_dir_all(&run).with_context(|| format!("cannot create {}", run.display()))?;
    let state_path = run.join("state.json");
    let resuming = state_path.exists();
    if resuming {
        let mut old = TrainConfig::load(&run.join("config.toml"))?;
        old.training.epochs = config.training.epochs;
        if &old != config {
            anyhow::bail!(
                "{} holds a run with a different config (only training.epochs may change); choose another name or remove it",
                run.display()
            );
        }
    }
    write_atomic(
        &run.join("config.toml"),
        toml::to_string(config)?.as_bytes(),
    )?;
    if resuming {
        // Nothing to train: done without the dataset (which a shipped run does not carry).
        let state: State = serde_json::from_str(&read_text(&state_path)?)
            .with_context(|| format!("{}: unreadable progress file", state_path.display()))?;
        if state.epoch >= config.training.epochs {
            return Ok(TrainSummary {
                run,
                epochs: state.epoch,
                best: state.best_score.zip(state.best_epoch),
                baseline_score: state.baseline_score,
                samples_per_s: 0.0,
                evaluation_s: 0.0,
                wall_s: clock.elapsed().as_secs_f64(),
            });
        }
    }
    let robot: Arc<dyn Robot> = robot_by_name(&config.robot)?.into();
    let dataset = ensure_dataset(config)?;
    let data = load_data(config, robot.as_ref())?;
    let validation = validation(config, &dataset, robot.clone())?;
    let baseline_clock = std::time::Instant::now();
    let baseline = baseline_trials(config, &run, &validation, robot.as_ref(), resuming)?;
    let mut evaluation_s = baseline_clock.elapsed().as_secs_f64();
    let mut state: State = if resuming {
        serde_json::from_str(&read_text(&state_path)?)
            .with_context(|| format!("{}: unreadable progress file", state_path.display()))?
    } else {
        State {
            baseline_score: score(&baseline, &baseline),
            ..Default::default()
        }
    };
    if resuming {
        let keep: Vec<usize> = std::iter::once(state.epoch)
            .chain(state.best_epoch)
            .collect();
        prune_checkpoints(&run, &config.lengths, &keep)?;
    }
    // A shipped run keeps its best epoch's weights only: it goes on from them with a fresh
    // optimizer state.
    // (The best epoch may be the last one.)
    let shipped_best = state.best_epoch.filter(|&best| {
        resuming
            && config.lengths.iter().all(|&length| {
                let dir = checkpoint_dir(&run, length, best);
                (best == state.epoch || !checkpoint_dir(&run, length, state.epoch).exists())
                    && dir.is_dir()
                    && !super::checkpoint::has_optimizer_state(&dir)
            })
    });
    if let Some(best) = shipped_best {
        eprintln!(
            "note: {} keeps the weights of its best epoch ({best}) only, as shipped: training goes on from them after epoch {} with a fresh optimizer state",
            run.display(),
            state.epoch
        );
    }
    let mut trainers: Vec<Trainer> = Vec::with_capacity(data.len());
    for d in &data {
        let trainer = if resuming {
            let dir = checkpoint_dir(&run, d.length, shipped_best.unwrap_or(state.epoch));
            let (trainer, meta) = match shipped_best {
                Some(_) => Trainer::load_weights(&dir, state.epoch)?,
                None => Trainer::load(&dir)?,
            };
            check_meta(&meta, robot.name(), d.length, &dir)?;
            trainer
        } else {
            let denoiser = config.denoiser(robot.as_ref(), d.length);
            let seed = derive_seed(config.seed, &[d.length as u64]);
            Trainer::new(denoiser, &d.samples, &d.conditions, seed)
                .with_context(|| format!("{}", rows_file(&config.dataset, d.length).display()))?
        };
        if !trainer.schedule().reaches_noise() {
            eprintln!(
                "warning: length {}: the {:?} schedule with T = {} ends at ᾱ_T = {:.3}, not at noise; sampling starts off-distribution",
                d.length,
                config.model.schedule,
                config.model.steps,
                trainer.schedule().final_alpha_bar()
            );
        }
        trainers.push(trainer);
    }
    if trainers.iter().any(|t| t.epoch() != state.epoch) {
        anyhow::bail!(
            "{}: the checkpoints and the progress file disagree (interrupted while saving); remove the run to start over",
            run.display()
        );
    }
    let total = config.training.epochs;
    let bar = progress::bar(
        total as u64,
        progress,
        "train {prefix} [{bar:30}] epoch {pos}/{len} {msg} (ETA {eta})",
    );
    bar.set_prefix(config.name.clone());
    bar.set_position(state.epoch as u64);
    let mut samples_done = 0usize;
    let mut train_s = 0.0;
    while state.epoch < total {
        let block = config.evaluation.every.min(total - state.epoch);
        let start = state.epoch;
        let block_clock = std::time::Instant::now();
        let losses: Vec<Vec<f32>> = trainers
            .par_iter_mut()
            .zip(&data)
            .map(|(trainer, d)| {
                (0..block)
                    .map(|e| {
                        let mut rng = rng_for(
                            derive_seed(config.seed, &[d.length as u64, 1]),
                            (start + e) as u64,
                        );
                        trainer.train_epoch(
                            &d.samples,
                            &d.conditions,
                            d.weights.as_deref(),
                            config.training.batch_size,
                            config.training.learning_rate,
                            &mut rng,
                        )
                    })
                    .collect::<Result<Vec<f32>, _>>()
                    .with_context(|| format!("{}", rows_file(&config.dataset, d.length).display()))
            })
            .collect::<anyhow::Result<_>>()?;
        train_s += block_clock.elapsed().as_secs_f64();
        for (d, l) in data.iter().zip(&losses) {
            if let Some(e) = l.iter().position(|v| !v.is_finite()) {
                return Err(Diverged {
                    length: d.length,
                    epoch: start + e + 1,
                    loss: f64::from(l[e]),
                }
                .into());
            }
        }
        samples_done += block * data.iter().map(|d| d.samples.len()).sum::<usize>();
        state.epoch += block;
        let models = ModelSet::new(
            robot.clone(),
            trainers
                .iter()
                .zip(&data)
                .zip(config.fractions())
                .map(|((t, d), p)| (d.length, t.inference(), p))
                .collect(),
            config.conditions.clone(),
            config.sampling.cache_factor,
            config.sampling.steps,
        );
        let n0 = validation.params.primitives;
        let evaluation_clock = std::time::Instant::now();
        let trials = validation.trials(|problem, seed| Box::new(models.source(problem, n0, seed)));
        evaluation_s += evaluation_clock.elapsed().as_secs_f64();
        let value = score(&trials, &baseline);
        for (e, _) in (0..block).enumerate() {
            for (d, l) in data.iter().zip(&losses) {
                state.metrics.push(Metric {
                    epoch: start + e + 1,
                    length: d.length,
                    loss: f64::from(l[e]),
                    score: (e + 1 == block).then_some(value),
                });
            }
        }
        // Self-describing checkpoints (DESIGN.md): what made them and how they scored.
        let config_json = serde_json::to_value(config)?;
        let meta = |length: usize| {
            serde_json::json!({
                "robot": config.robot,
                "length": length,
                "epoch": state.epoch,
                "score": value,
                "baseline_score": state.baseline_score,
                "config": config_json,
            })
        };
        for (t, d) in trainers.iter().zip(&data) {
            t.save(
                &checkpoint_dir(&run, d.length, state.epoch),
                &meta(d.length),
            )?;
        }
        if state.best_score.is_none_or(|best| value > best) {
            state.best_score = Some(value);
            state.best_epoch = Some(state.epoch);
        }
        // The commit: the block counts once the progress file names its checkpoints.
        write_atomic(&state_path, serde_json::to_string(&state)?.as_bytes())?;
        let keep: Vec<usize> = std::iter::once(state.epoch)
            .chain(state.best_epoch)
            .collect();
        prune_checkpoints(&run, &config.lengths, &keep)?;
        write_metrics(&state.metrics, &run.join("metrics.parquet"))?;
        plot(&state, &run.join("training.svg"))?;
        let mean_loss = losses
            .iter()
            .filter_map(|l| l.last())
            .map(|&v| f64::from(v))
            .sum::<f64>()
            / losses.len().max(1) as f64;
        bar.set_message(format!(
            "loss {mean_loss:.4}, score {value:.2} (baseline {:.2})",
            state.baseline_score
        ));
        bar.set_position(state.epoch as u64);
    }
    bar.finish_and_clear();
    let wall_s = clock.elapsed().as_secs_f64();
    Ok(TrainSummary {
        run,
        epochs: state.epoch,
        best: state.best_score.zip(state.best_epoch),
        baseline_score: state.baseline_score,
        samples_per_s: samples_done as f64 / train_s.max(1e-9),
        evaluation_s,
        wall_s,
    })
}

fn write_metrics(metrics: &[Metric], path: &Path) -> anyhow::Result<()> {
    let frame = DataFrame::new(
        metrics.len(),
        vec![
            Column::new(
                "epoch".into(),
                metrics.iter().map(|m| m.epoch as u32).collect::<Vec<_>>(),
            ),
            Column::new(
                "length".into(),
                metrics.iter().map(|m| m.length as u32).collect::<Vec<_>>(),
            ),
            Column::new(
                "loss".into(),
                metrics.iter().map(|m| m.loss).collect::<Vec<_>>(),
            ),
            Column::new(
                "score".into(),
                metrics.iter().map(|m| m.score).collect::<Vec<_>>(),
            ),
        ],
    )?;
    crate::parquet_io::write_parquet(frame, path)?;
    Ok(())
}

/// A chart builder for one panel of the training plot, with its title and axis label room when
/// a font is available.
fn panel<'a, 'b, DB: plotters::prelude::DrawingBackend>(
    area: &'a plotters::prelude::DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    text: bool,
) -> plotters::prelude::ChartBuilder<'a, 'b, DB> {
    let mut chart = plotters::prelude::ChartBuilder::on(area);
    chart.margin(15);
    if text {
        chart
            .caption(title, ("sans-serif", 18))
            .x_label_area_size(30)
            .y_label_area_size(50);
    }
    chart
}

/// The loss of every length and the planner score over the epochs, as SVG.
fn plot(state: &State, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(crate::render::plot_error)?;
        let (top, bottom) = root.split_vertically(350);
        let text = crate::render::font_available();
        let last = state
            .metrics
            .iter()
            .map(|m| m.epoch)
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let losses: Vec<f64> = state.metrics.iter().map(|m| m.loss.max(1e-6)).collect();
        let (lo, hi) = losses
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        let mut chart = panel(&top, "training loss (ε MSE) per length", text)
            .build_cartesian_2d(0.0..last, (lo.min(hi) * 0.9..hi.max(lo) * 1.1).log_scale())
            .map_err(crate::render::plot_error)?;
        if text {
            chart
                .configure_mesh()
                .x_desc("epoch")
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        let mut lengths: Vec<usize> = state.metrics.iter().map(|m| m.length).collect();
        lengths.sort_unstable();
        lengths.dedup();
        for (i, &length) in lengths.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let points: Vec<(f64, f64)> = state
                .metrics
                .iter()
                .filter(|m| m.length == length)
                .map(|m| (m.epoch as f64, m.loss.max(1e-6)))
                .collect();
            let series = chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(crate::render::plot_error)?;
            if text {
                series
                    .label(format!("L = {length}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        if text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        let scores: Vec<(f64, f64)> = state
            .metrics
            .iter()
            .filter_map(|m| m.score.map(|s| (m.epoch as f64, s)))
            .collect();
        let values = scores.iter().map(|p| p.1).chain([state.baseline_score]);
        let (slo, shi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let mut chart = panel(
            &bottom,
            "planner score on the validation set (baseline dashed)",
            text,
        )
        .build_cartesian_2d(0.0..last, (slo - 0.5)..(shi + 0.5))
        .map_err(crate::render::plot_error)?;
        if text {
            chart
                .configure_mesh()
                .x_desc("epoch")
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        chart
            .draw_series(LineSeries::new(scores.clone(), BLUE.stroke_width(2)))
            .map_err(crate::render::plot_error)?;
        chart
            .draw_series(scores.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))
            .map_err(crate::render::plot_error)?;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, state.baseline_score), (last, state.baseline_score)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(crate::render::plot_error)?;
        root.present().map_err(crate::render::plot_error)?;
    }
    write_atomic(path, svg.as_bytes())?;
    Ok(())
}
