//! Hyperparameter search by successive halving (DESIGN.md "Tuning", paper §VI): trial configs
//! drawn from a space, each trained for a small budget and scored by the planner on the
//! validation set; the best 1/η go on to η times the epochs, until the last rung.
//!
//! Layout of `<out>/`: `config.toml` (the resolved tune config), `trials/trial_NN/` (one training
//! run per trial, resumable on its own), `baseline.json` (the baseline's validation trials, run
//! once and shared by every trial so that all scores are against the same baseline),
//! `state.json` (every finished trial × rung, written atomically: what a rerun skips), and at the
//! end `results.parquet`, `report.md` and `best.toml` (the winner's training config).

mod config;

use std::path::{Path, PathBuf};

use anyhow::Context;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

pub use config::{Space, TuneConfig};

use crate::bench::Machine;
use crate::error::InputError;
use crate::files::{read_text, write_atomic};
use crate::learn::{Diverged, TrainConfig, train};
use crate::parquet_io::TableWriter;
use crate::progress;
use crate::seed::Fingerprint;

/// The score of one trial at the end of one rung.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RungResult {
    /// Rung index (0 = the smallest budget).
    pub rung: usize,
    /// Trial index.
    pub trial: usize,
    /// Epochs the trial had been trained for.
    pub epochs: usize,
    /// Its best planner score so far (the checkpoint it would deploy); None when its training
    /// diverged (a failed trial, ranked last).
    pub score: Option<f64>,
    /// Wall time of this rung's training and scoring (s).
    pub wall_s: f64,
}

/// Progress of a tune.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
struct State {
    fingerprint: u64,
    /// The baseline's score against itself on the shared validation trials.
    baseline_score: Option<f64>,
    results: Vec<RungResult>,
}

/// What a tune produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneRun {
    /// The output folder.
    pub out: PathBuf,
    /// Every trial's score at every rung it reached.
    pub results: Vec<RungResult>,
    /// The winning trial.
    pub best: usize,
    /// Its run folder (trained for `max_epochs`; usable by `plan --model` and `bench`).
    pub best_run: PathBuf,
    /// Trial × rung trainings done now (the others were done before).
    pub trained: usize,
    /// Wall time of this run (s).
    pub wall_s: f64,
}

fn trial_dir(out: &Path, trial: usize) -> PathBuf {
    out.join("trials").join(format!("trial_{trial:02}"))
}

/// The trials of `rung` ranked best first (failed ones last; ties: lower index first).
fn ranked(results: &[RungResult], rung: usize) -> Vec<usize> {
    let mut scored: Vec<&RungResult> = results.iter().filter(|r| r.rung == rung).collect();
    let key = |r: &RungResult| r.score.unwrap_or(f64::NEG_INFINITY);
    scored.sort_by(|a, b| key(b).total_cmp(&key(a)).then(a.trial.cmp(&b.trial)));
    scored.iter().map(|r| r.trial).collect()
}

/// Runs (or resumes) the tune of `config` in `out`.
pub fn run(config: &TuneConfig, out: &Path, progress: bool) -> anyhow::Result<TuneRun> {
    let clock = std::time::Instant::now();
    std::fs::create_dir_all(out.join("trials"))
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let state_path = out.join("state.json");
    let state = if state_path.exists() {
        let state: State = serde_json::from_str(&read_text(&state_path)?)
            .with_context(|| format!("{}: unreadable progress file", state_path.display()))?;
        if state.fingerprint != config.fingerprint() {
            anyhow::bail!(
                "{} holds a tune with a different config; use another name or --out, or remove it",
                out.display()
            );
        }
        state
    } else {
        State {
            fingerprint: config.fingerprint(),
            ..Default::default()
        }
    };
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let rungs = config.rungs();
    let mut sizes = vec![config.trials];
    for _ in 1..rungs.len() {
        let last = sizes[sizes.len() - 1];
        sizes.push(last.div_ceil(config.eta).max(1));
    }
    let bar = progress::bar(
        sizes.iter().sum::<usize>() as u64,
        progress,
        "{prefix} [{bar:30}] {pos}/{len} trial×rung trainings {msg} (ETA {eta})",
    );
    bar.set_prefix(format!("tune {}", config.name));
    let shared_baseline = out.join("baseline.json");
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(config.jobs)
        .build()
        .context("cannot start the trials' threads")?;
    let state = std::sync::Mutex::new(state);
    let mut survivors: Vec<usize> = (0..config.trials).collect();
    let mut trained = 0;
    for (rung, &epochs) in rungs.iter().enumerate() {
        let pending: Vec<usize> = {
            let state = state
                .lock()
                .map_err(|_| anyhow::anyhow!("a trial panicked"))?;
            survivors
                .iter()
                .copied()
                .filter(|&t| !state.results.iter().any(|r| r.rung == rung && r.trial == t))
                .collect()
        };
        bar.inc((survivors.len() - pending.len()) as u64);
        // The first training runs the baseline that every other trial copies, so it runs alone.
        let alone = usize::from(!shared_baseline.exists()).min(pending.len());
        let (first, rest) = pending.split_at(alone);
        for group in [first, rest] {
            let one = |&trial: &usize| -> anyhow::Result<()> {
                let result = train_trial(config, out, &shared_baseline, trial, rung, epochs)?;
                let mut state = state
                    .lock()
                    .map_err(|_| anyhow::anyhow!("a trial panicked"))?;
                if let Some(score) = result.baseline_score {
                    state.baseline_score = Some(score);
                }
                bar.set_message(format!(
                    "rung {rung} ({epochs} epochs), last score {}",
                    result
                        .result
                        .score
                        .map_or("— (diverged)".to_string(), |s| format!("{s:.2}"))
                ));
                state.results.push(result.result);
                write_atomic(&state_path, serde_json::to_string(&*state)?.as_bytes())?;
                bar.inc(1);
                Ok(())
            };
            if config.jobs == 1 {
                group.iter().try_for_each(one)?;
            } else {
                pool.install(|| group.par_iter().try_for_each(one))?;
            }
            trained += group.len();
        }
        let state = state
            .lock()
            .map_err(|_| anyhow::anyhow!("a trial panicked"))?;
        if rung + 1 < rungs.len() {
            survivors = ranked(&state.results, rung);
            survivors.truncate(sizes[rung + 1]);
            survivors.sort_unstable();
        }
    }
    bar.finish_and_clear();
    let mut state = state
        .into_inner()
        .map_err(|_| anyhow::anyhow!("a trial panicked"))?;
    // Finished in whatever order the workers ended: list them by rung and trial.
    state.results.sort_by_key(|r| (r.rung, r.trial));
    let last = rungs.len() - 1;
    let best = *ranked(&state.results, last)
        .first()
        .context("no trial reached the last rung")?;
    if state
        .results
        .iter()
        .any(|r| r.rung == last && r.trial == best && r.score.is_none())
    {
        anyhow::bail!(
            "every trial of the last rung diverged; lower the learning rates of {}",
            out.join("config.toml").display()
        );
    }
    let mut winner = config.trial(best, config.max_epochs);
    winner.name = format!("{}_best", config.name);
    write_atomic(&out.join("best.toml"), toml::to_string(&winner)?.as_bytes())?;
    write_results(config, &state.results, &out.join("results.parquet"))?;
    write_atomic(
        &out.join("report.md"),
        report(
            config,
            &state.results,
            best,
            state.baseline_score,
            &Machine::this(pool.current_num_threads()),
        )
        .as_bytes(),
    )?;
    Ok(TuneRun {
        out: out.to_path_buf(),
        results: state.results,
        best,
        best_run: trial_dir(out, best),
        trained,
        wall_s: clock.elapsed().as_secs_f64(),
    })
}

/// A trial × rung training's result, and the baseline's score it was measured against.
struct Trained {
    result: RungResult,
    baseline_score: Option<f64>,
}

/// Trains `trial` to `epochs` (resuming its run folder) against the tune's shared baseline, which
/// the first training writes; a diverging loss makes a failed result, not an error.
fn train_trial(
    config: &TuneConfig,
    out: &Path,
    shared_baseline: &Path,
    trial: usize,
    rung: usize,
    epochs: usize,
) -> anyhow::Result<Trained> {
    let dir = trial_dir(out, trial);
    std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
    if shared_baseline.exists() && !dir.join("baseline.json").exists() {
        let bytes = std::fs::read(shared_baseline)
            .with_context(|| format!("cannot read {}", shared_baseline.display()))?;
        write_atomic(&dir.join("baseline.json"), &bytes)?;
    }
    let started = std::time::Instant::now();
    let (score, baseline_score) = match train(&config.trial(trial, epochs), &dir, false) {
        Ok(summary) => (
            summary.best.map(|(score, _)| score),
            Some(summary.baseline_score),
        ),
        Err(e) if e.downcast_ref::<Diverged>().is_some() => {
            progress::line(format_args!(
                "trial {trial}, rung {rung}: {e:#}; it counts as failed"
            ));
            (None, None)
        }
        Err(e) => return Err(e.context(format!("trial {trial}, rung {rung} ({epochs} epochs)"))),
    };
    if !shared_baseline.exists() {
        let bytes =
            std::fs::read(dir.join("baseline.json")).context("the first trial's baseline")?;
        write_atomic(shared_baseline, &bytes)?;
    }
    Ok(Trained {
        result: RungResult {
            rung,
            trial,
            epochs,
            score,
            wall_s: started.elapsed().as_secs_f64(),
        },
        baseline_score,
    })
}

/// The searched values of a trial, for tables.
fn describe(c: &TrainConfig) -> [String; 8] {
    let conditions: Vec<String> = c
        .conditions
        .iter()
        .map(|k| {
            serde_json::to_value(k)
                .map_or_else(|_| "?".into(), |v| v.as_str().unwrap_or("?").to_string())
        })
        .collect();
    [
        c.model.hidden.to_string(),
        c.model.depth.to_string(),
        format!("{:e}", c.training.learning_rate),
        c.model.steps.to_string(),
        format!("{:?}", c.model.schedule).to_lowercase(),
        conditions.join("+"),
        format!("{:?}", c.fractions()),
        c.training.rel_cost_weighting.to_string(),
    ]
}

/// `report.md`: the schedule, where it ran, and every trial's values and scores per rung.
fn report(
    config: &TuneConfig,
    results: &[RungResult],
    best: usize,
    baseline: Option<f64>,
    machine: &Machine,
) -> String {
    let rungs = config.rungs();
    let mut out = format!(
        "# Tune `{}`: {} — successive halving over {} trials\n\n",
        config.name, config.base.robot, config.trials
    );
    out.push_str(&format!(
        "On {} ({} logical cores), dbtrain {}. Rungs of {:?} epochs, the best 1/{} of each rung go on. Score: the trainer's planner score on its validation set (10 × success rate − median duration ratio − median best-cost ratio against the baseline's trials, shared by every trial; the baseline scores {} against itself), the best over the trial's evaluations so far. Durations are in work units (the planner's and the networks' counted work), so a rerun on another machine ranks the trials the same unless a time limit cut a planner run short.\n\n",
        machine.cpu,
        machine.cores,
        env!("CARGO_PKG_VERSION"),
        rungs,
        config.eta,
        baseline.map_or("—".to_string(), |b| format!("{b:.2}"))
    ));
    out.push_str(&format!(
        "Winner: trial {best} (`trials/trial_{best:02}/`, trained for {} epochs; its config is `best.toml`).\n\n",
        config.max_epochs
    ));
    out.push_str("| trial | hidden | depth | learning rate | T | schedule | conditions | fractions | rel_cost weighting |");
    for &e in &rungs {
        out.push_str(&format!(" score @ {e} |"));
    }
    out.push_str("\n|---|---|---|---|---|---|---|---|---|");
    out.push_str(&"---|".repeat(rungs.len()));
    out.push('\n');
    for trial in 0..config.trials {
        let marker = if trial == best { " (best)" } else { "" };
        out.push_str(&format!("| {trial}{marker} |"));
        for value in describe(&config.trial(trial, 1)) {
            out.push_str(&format!(" {value} |"));
        }
        for rung in 0..rungs.len() {
            let cell = results
                .iter()
                .find(|r| r.rung == rung && r.trial == trial)
                .map_or("—".to_string(), |r| {
                    r.score
                        .map_or("diverged".to_string(), |s| format!("{s:.2}"))
                });
            out.push_str(&format!(" {cell} |"));
        }
        out.push('\n');
    }
    out
}

/// One row per trial × rung, with the trial's searched values.
fn write_results(
    config: &TuneConfig,
    results: &[RungResult],
    path: &Path,
) -> Result<(), InputError> {
    /// A result with its trial's config, that config described (`describe`) and its fractions.
    struct Row<'a> {
        result: &'a RungResult,
        trial: TrainConfig,
        text: [String; 8],
        fractions: Vec<f64>,
    }
    let rows: Vec<Row> = results
        .iter()
        .map(|result| {
            let trial = config.trial(result.trial, result.epochs);
            Row {
                result,
                text: describe(&trial),
                fractions: trial.fractions(),
                trial,
            }
        })
        .collect();
    TableWriter::new(&rows)
        .u32("trial", |r| r.result.trial as u32)
        .u32("rung", |r| r.result.rung as u32)
        .u32("epochs", |r| r.result.epochs as u32)
        .opt_f64("score", |r| r.result.score)
        .u32("hidden", |r| r.trial.model.hidden as u32)
        .u32("depth", |r| r.trial.model.depth as u32)
        .f64("learning_rate", |r| r.trial.training.learning_rate)
        .u32("steps", |r| r.trial.model.steps as u32)
        .text("schedule", |r| r.text[4].clone())
        .text("conditions", |r| r.text[5].clone())
        .list_f64("fractions", |r| &r.fractions)
        .bool("rel_cost_weighting", |r| {
            r.trial.training.rel_cost_weighting
        })
        .f64("wall_s", |r| r.result.wall_s)
        .write(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranking_is_by_score_then_index_with_diverged_trials_last() {
        let r = |rung, trial, score| RungResult {
            rung,
            trial,
            epochs: 1,
            score,
            wall_s: 0.0,
        };
        let results = [
            r(0, 0, Some(7.0)),
            r(0, 4, None),
            r(0, 1, Some(8.5)),
            r(0, 2, Some(8.5)),
            r(0, 3, Some(-20.0)),
            r(1, 1, Some(9.0)),
        ];
        assert_eq!(ranked(&results, 0), vec![1, 2, 0, 3, 4]);
        assert_eq!(ranked(&results, 1), vec![1]);
    }
}
