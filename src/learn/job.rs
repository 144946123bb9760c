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
use rayon::prelude::*;

use super::TrainConfig;
use super::evaluate::{Validation, baseline_trials, score, validation};
use super::layout::{row_condition, row_sample, sample_len};
use super::metrics::{Metric, plot, write_metrics};
use super::run::{State, check_meta, checkpoint_dir, prune_checkpoints};
use super::source::ModelSet;
use crate::dataset::{DatasetConfig, Shard, read_rows, rows_file};
use crate::diffusion::Trainer;
use crate::files::{read_text, write_atomic};
use crate::progress;
use crate::robot::{Robot, robot_by_name};
use crate::seed::{derive_seed, rng_for};
use crate::trial::{Arm, Trial};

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
        progress::line(format_args!(
            "building the dataset {} first",
            config.dataset.display()
        ));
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

/// A resumed run whose best epoch was scored on other terms — its validation set changed (the
/// planner defaults, say, after an upgrade; the baseline has been run again on it), or the
/// sampling did (`why` says which): the best epoch's models are scored again, so that later
/// epochs compete with it on the same terms. The earlier epochs' scores in the metrics stay as
/// they were measured.
fn rescore_best(
    state: &mut State,
    run: &Path,
    validation: &Validation,
    baseline: &[Trial],
    robot: Arc<dyn Robot>,
    why: &str,
) -> anyhow::Result<()> {
    let old_baseline = state.baseline_score;
    state.baseline_score = score(baseline, baseline);
    let Some(best) = state.best_epoch else {
        return Ok(());
    };
    let models = ModelSet::load(run, robot)?;
    let n0 = validation.params.primitives;
    let trials = validation.trials(Arm::Model, |problem, seed| {
        Box::new(models.source(problem, n0, seed))
    });
    let rescored = score(&trials, baseline);
    progress::note(format_args!(
        "{}: {why} since this run's best epoch ({best}) was scored: the baseline scores {:.2} (was {old_baseline:.2}); epoch {best} scores {rescored:.2} against it (was {:.2}), and later epochs compete with that",
        run.display(),
        state.baseline_score,
        state.best_score.unwrap_or(f64::NAN),
    ));
    state.best_score = Some(rescored);
    Ok(())
}

/// Trains the run of `config` in the folder `run`, or resumes it there: after an interruption,
/// or to train for more epochs (the only field that may change between the two).
pub fn train(config: &TrainConfig, run: &Path, progress: bool) -> anyhow::Result<TrainSummary> {
    let clock = std::time::Instant::now();
    let run = run.to_path_buf();
    std::fs::create_dir_all(&run).with_context(|| format!("cannot create {}", run.display()))?;
    let state_path = run.join("state.json");
    let resuming = state_path.exists();
    let mut old_cache_factor = None;
    if resuming {
        let mut old = TrainConfig::load(&run.join("config.toml"))?;
        old.training.epochs = config.training.epochs;
        old_cache_factor = Some(old.sampling.cache_factor);
        old.sampling.cache_factor = config.sampling.cache_factor;
        if &old != config {
            anyhow::bail!(
                "{} holds a run with a different config (only training.epochs and sampling.cache_factor may change); choose another name or remove it",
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
        let mut state: State = serde_json::from_str(&read_text(&state_path)?)
            .with_context(|| format!("{}: unreadable progress file", state_path.display()))?;
        if state.epoch >= config.training.epochs {
            if state.best_cache_factor.is_none() {
                // config.toml now names the new factor: keep the one the best was scored with.
                state.best_cache_factor = old_cache_factor;
                write_atomic(&state_path, serde_json::to_string(&state)?.as_bytes())?;
            }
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
    let (baseline, replaced) = baseline_trials(config, &run, &validation, robot.as_ref())?;
    let mut state: State = if resuming {
        serde_json::from_str(&read_text(&state_path)?)
            .with_context(|| format!("{}: unreadable progress file", state_path.display()))?
    } else {
        State {
            baseline_score: score(&baseline, &baseline),
            ..Default::default()
        }
    };
    let scored_cache_factor = state.best_cache_factor.or(old_cache_factor);
    let resampled = scored_cache_factor.is_some_and(|f| f != config.sampling.cache_factor);
    state.best_cache_factor = Some(config.sampling.cache_factor);
    if resuming && (replaced || resampled) {
        let why = if replaced {
            "the validation set changed (the dataset's instance parameters or the planner defaults; the baseline ran again)"
        } else {
            "sampling.cache_factor changed"
        };
        rescore_best(&mut state, &run, &validation, &baseline, robot.clone(), why)?;
        // Committed at once: the new baseline.json would hide the change from a later resume.
        write_atomic(&state_path, serde_json::to_string(&state)?.as_bytes())?;
    }
    let mut evaluation_s = baseline_clock.elapsed().as_secs_f64();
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
                    && !crate::diffusion::has_optimizer_state(&dir)
            })
    });
    if let Some(best) = shipped_best {
        progress::note(format_args!(
            "{} keeps the weights of its best epoch ({best}) only, as shipped: training goes on from them after epoch {} with a fresh optimizer state",
            run.display(),
            state.epoch
        ));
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
            progress::warn(format_args!(
                "length {}: the {:?} schedule with T = {} ends at ᾱ_T = {:.3}, not at noise; sampling starts off-distribution",
                d.length,
                config.model.schedule,
                config.model.steps,
                trainer.schedule().final_alpha_bar()
            ));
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
        let trials = validation.trials(Arm::Model, |problem, seed| {
            Box::new(models.source(problem, n0, seed))
        });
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
