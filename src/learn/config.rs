//! The training config (`configs/train/*.toml`): the dataset, the lengths and conditions, the
//! network, the optimizer, the planner-in-the-loop evaluation and the sampling, one typed and
//! validated struct saved beside the checkpoints so that a run is reproducible from its folder.

use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::layout::{Condition, PAPER_CONDITIONS, condition_len, sample_len};
use crate::diffusion::{DenoiserConfig, ScheduleKind};
use crate::error::{InputError, check_name, check_robot, parse_toml};
use crate::files::read_text;
use crate::robot::Robot;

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
    /// Condition features (default: the paper's set; empty: unconditional models, the
    /// conditioning ablation's "no condition").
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
