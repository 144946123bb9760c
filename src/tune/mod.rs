//! Hyperparameter search by asynchronous successive halving (DESIGN.md "Tuning", paper §VI):
//! trial configs drawn from a space, each trained for a small budget and scored by the planner on
//! the validation set; a trial in the top 1/η of its rung goes on to η times the epochs, until the
//! last rung (`asha`: promotions decided in a fixed order, so the outcome depends on the scores
//! alone).
//!
//! Any number of workers share one study: the `jobs` threads of one process, and every further
//! `dbtrain tune` on the same folder, on this machine or another that shares it. They coordinate
//! through the study's journal (`journal`): each claims the next training there, under a lock.
//!
//! Layout of `<out>/`: `config.toml` (the resolved tune config), `study.jsonl` (the journal: every
//! claim and finished trial × rung; what a rerun or another worker reads), `trials/trial_NN/` (one
//! training run per trial, resumable on its own), `baseline.json` (the baseline's validation
//! trials, run once and shared by every trial so that all scores are against the same baseline),
//! and at the end `results.parquet`, `report.md`, `scores.svg` (each trial's score against its
//! epochs) and `best.toml` (the winner's training config).

mod asha;
mod config;
mod journal;
mod plot;

use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use anyhow::Context;
use serde::{Deserialize, Serialize};

pub use config::{Space, TuneConfig};

use crate::bench::Machine;
use crate::error::InputError;
use crate::files::write_atomic;
use crate::learn::{Diverged, TrainConfig, train};
use crate::parquet_io::TableWriter;
use crate::progress;
use crate::seed::Fingerprint;
use asha::{Finished, Ladder};
use journal::{BEAT_S, Entry, Journal, Process, Snapshot, now};

/// How often a worker with nothing to claim looks at the journal again.
const POLL: Duration = Duration::from_millis(500);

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

/// What a tune produced.
#[derive(Debug, Clone, PartialEq)]
pub struct TuneRun {
    /// The output folder.
    pub out: PathBuf,
    /// Every trial's score at every rung it reached, by rung and trial.
    pub results: Vec<RungResult>,
    /// The winning trial.
    pub best: usize,
    /// Its run folder (trained for `max_epochs`; usable by `plan --model` and `bench`).
    pub best_run: PathBuf,
    /// Trial × rung trainings done by this process (the others were done before or elsewhere).
    pub trained: usize,
    /// Worker processes that took part in the study so far.
    pub workers: usize,
    /// Wall time of this run (s).
    pub wall_s: f64,
}

fn trial_dir(out: &Path, trial: usize) -> PathBuf {
    out.join("trials").join(format!("trial_{trial:02}"))
}

/// The scores of the finished trainings, for the promotions.
fn scores(snapshot: &Snapshot) -> Finished {
    snapshot
        .finished
        .iter()
        .map(|(&key, r)| (key, r.score))
        .collect()
}

/// What a worker does next.
enum Next {
    /// Train this trial × rung (claimed).
    Train { trial: usize, rung: usize },
    /// Nothing to claim now: the trainings under way decide what comes next.
    Wait,
    /// The study is done.
    Finished,
}

/// One process's share of a study: what its workers need.
struct Worker<'a> {
    config: &'a TuneConfig,
    out: &'a Path,
    journal: &'a Journal,
    here: &'a Process,
    bar: &'a indicatif::ProgressBar,
    /// Set when a worker of this process failed: the others stop after their training.
    stop: &'a AtomicBool,
}

impl Worker<'_> {
    /// Claims and trains one trial × rung after another until the study is done; returns the
    /// number it trained.
    fn work(&self) -> anyhow::Result<usize> {
        let shared_baseline = self.out.join("baseline.json");
        let rungs = self.config.rungs();
        let mut trained = 0;
        while !self.stop.load(Ordering::Relaxed) {
            let baseline_ready = shared_baseline.exists();
            let next = self.journal.update(|entries| {
                let snapshot = Snapshot::replay(entries, now(), self.here);
                let scores = scores(&snapshot);
                let ladder = Ladder::new(self.config.trials, rungs.len(), self.config.eta, &scores);
                let pending: Vec<(usize, usize)> = ladder
                    .pending(&scores)
                    .into_iter()
                    .filter(|key| !snapshot.running.contains(key))
                    .collect();
                let known =
                    (snapshot.finished.len() + snapshot.running.len() + pending.len()) as u64;
                self.bar
                    .set_length(self.bar.length().unwrap_or(0).max(known));
                self.bar.set_position(snapshot.finished.len() as u64);
                // The first training computes the baseline that every trial is scored against:
                // it runs alone.
                match pending.first() {
                    Some(&(trial, rung)) if baseline_ready || snapshot.running.is_empty() => (
                        Some(Entry::Claim {
                            trial,
                            rung,
                            process: self.here.clone(),
                            at: now(),
                        }),
                        Next::Train { trial, rung },
                    ),
                    None if snapshot.running.is_empty() => (None, Next::Finished),
                    _ => (None, Next::Wait),
                }
            })?;
            match next {
                Next::Finished => break,
                Next::Wait => std::thread::sleep(POLL),
                Next::Train { trial, rung } => {
                    let epochs = rungs[rung];
                    match train_trial(self.config, self.out, &shared_baseline, trial, rung, epochs)
                    {
                        Ok(done) => {
                            self.bar.set_message(format!(
                                "rung {rung} ({epochs} epochs), last score {}",
                                done.result
                                    .score
                                    .map_or("— (diverged)".to_string(), |s| format!("{s:.2}"))
                            ));
                            self.journal.append(Entry::Done {
                                result: done.result,
                                baseline_score: done.baseline_score,
                            })?;
                            self.bar.inc(1);
                            trained += 1;
                        }
                        Err(e) => {
                            self.stop.store(true, Ordering::Relaxed);
                            self.journal.append(Entry::Release { trial, rung })?;
                            return Err(e);
                        }
                    }
                }
            }
        }
        Ok(trained)
    }
}

/// Appends this process's heartbeat to the journal every `BEAT_S` until `stop` closes, so that
/// workers on other machines keep its claims valid.
fn heartbeat(journal: &Journal, here: &Process, stop: std::sync::mpsc::Receiver<()>) {
    while let Err(std::sync::mpsc::RecvTimeoutError::Timeout) =
        stop.recv_timeout(Duration::from_secs_f64(BEAT_S))
    {
        let beat = Entry::Beat {
            process: here.clone(),
            at: now(),
        };
        if let Err(e) = journal.append(beat) {
            progress::warn(format_args!("heartbeat: {e:#}"));
        }
    }
}

/// Runs (or resumes, or joins as one more worker) the tune of `config` in `out`.
pub fn run(config: &TuneConfig, out: &Path, progress: bool) -> anyhow::Result<TuneRun> {
    let clock = std::time::Instant::now();
    std::fs::create_dir_all(out.join("trials"))
        .with_context(|| format!("cannot create the output folder {}", out.display()))?;
    let journal_path = out.join("study.jsonl");
    if out.join("state.json").exists() && !journal_path.exists() {
        anyhow::bail!(
            "{} holds a tune of an older dbtrain (state.json, without a study journal); remove it to tune again",
            out.display()
        );
    }
    let journal = Journal::open(&journal_path, config.fingerprint())?;
    write_atomic(&out.join("config.toml"), config.to_toml().as_bytes())?;
    let rungs = config.rungs();
    let jobs = match config.jobs {
        0 => std::thread::available_parallelism().map_or(1, |n| n.get()),
        n => n,
    };
    let here = Process::this();
    let bar = progress::bar(
        0,
        progress,
        "{prefix} [{bar:30}] {pos}/{len} trial×rung trainings {msg} (ETA {eta})",
    );
    bar.set_prefix(format!("tune {}", config.name));
    let stop = AtomicBool::new(false);
    let worker = Worker {
        config,
        out,
        journal: &journal,
        here: &here,
        bar: &bar,
        stop: &stop,
    };
    let trained = std::thread::scope(|scope| {
        let (alive, beats) = std::sync::mpsc::channel::<()>();
        scope.spawn(|| heartbeat(&journal, &here, beats));
        // One plain thread per job, not a rayon pool: a worker waits (polls the journal) while
        // other trials train, and as a rayon job it could be stolen onto the stack of a thread
        // whose training is itself waiting inside rayon (a polars read), which then never
        // resumes: the tune hung with two jobs on a loaded machine.
        let trained = if jobs == 1 {
            worker.work()
        } else {
            let workers: Vec<_> = (0..jobs).map(|_| scope.spawn(|| worker.work())).collect();
            workers.into_iter().try_fold(0, |sum, w| {
                let trained = w
                    .join()
                    .map_err(|_| anyhow::anyhow!("a trial's thread panicked"))??;
                anyhow::Ok(sum + trained)
            })
        };
        drop(alive);
        trained
    })?;
    bar.finish_and_clear();
    let snapshot = journal.update(|entries| (None, Snapshot::replay(entries, now(), &here)))?;
    let mut results: Vec<RungResult> = snapshot.finished.values().cloned().collect();
    results.sort_by_key(|r| (r.rung, r.trial));
    let scores = scores(&snapshot);
    let ladder = Ladder::new(config.trials, rungs.len(), config.eta, &scores);
    let best = ladder
        .ranked_last(&scores)
        .first()
        .copied()
        .filter(|&t| scores[&(t, rungs.len() - 1)].is_some())
        .with_context(|| {
            format!(
                "every trial diverged before the last rung; lower the learning rates of {}",
                out.join("config.toml").display()
            )
        })?;
    let mut winner = config.trial(best, config.max_epochs);
    winner.name = format!("{}_best", config.name);
    write_atomic(&out.join("best.toml"), toml::to_string(&winner)?.as_bytes())?;
    write_results(config, &results, &out.join("results.parquet"))?;
    let svg = plot::scores_svg(&results, config.trials, best, snapshot.baseline_score)?;
    write_atomic(&out.join("scores.svg"), svg.as_bytes())?;
    write_atomic(
        &out.join("report.md"),
        report(
            config,
            &results,
            best,
            snapshot.baseline_score,
            snapshot.workers,
            &Machine::this(jobs),
        )
        .as_bytes(),
    )?;
    Ok(TuneRun {
        out: out.to_path_buf(),
        results,
        best,
        best_run: trial_dir(out, best),
        trained,
        workers: snapshot.workers,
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
    [
        c.model.hidden.to_string(),
        c.model.depth.to_string(),
        format!("{:e}", c.training.learning_rate),
        c.model.steps.to_string(),
        format!("{:?}", c.model.schedule).to_lowercase(),
        crate::learn::Condition::set_name(&c.conditions),
        format!(
            "[{}]",
            c.fractions()
                .iter()
                .map(|p| format!("{}", (p * 1e4).round() / 1e4))
                .collect::<Vec<_>>()
                .join(", ")
        ),
        c.training.rel_cost_weighting.to_string(),
    ]
}

/// `report.md`: the schedule, where it ran, and every trial's values and scores per rung.
fn report(
    config: &TuneConfig,
    results: &[RungResult],
    best: usize,
    baseline: Option<f64>,
    workers: usize,
    machine: &Machine,
) -> String {
    let rungs = config.rungs();
    let mut out = format!(
        "# Tune `{}`: {} — asynchronous successive halving over {} trials\n\n",
        config.name, config.base.robot, config.trials
    );
    out.push_str(&format!(
        "{workers} worker process(es) took part; this report was written on {} ({} logical cores; trainings at a time: {}), dbtrain {}. Rungs of {:?} epochs; a trial goes on to the next rung once it is in the top 1/{} of the first k trials to enter its rung and those k have finished (ASHA, decided in entry order: the outcome depends on the scores alone, not on which worker finished first). Score: the trainer's planner score on its validation set (10 × success rate − median duration ratio − median best-cost ratio against the baseline's trials, shared by every trial; the baseline scores {} against itself), the best over the trial's evaluations so far. Durations are in work units (the planner's and the networks' counted work), so a rerun on another machine ranks the trials the same unless a time limit cut a planner run short.\n\n",
        machine.cpu,
        machine.cores,
        machine.jobs,
        env!("CARGO_PKG_VERSION"),
        rungs,
        config.eta,
        baseline.map_or("—".to_string(), |b| format!("{b:.2}"))
    ));
    out.push_str(&format!(
        "Winner: trial {best} (`trials/trial_{best:02}/`, trained for {} epochs; its config is `best.toml`). Each trial's score against its epochs: `scores.svg`.\n\n",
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
