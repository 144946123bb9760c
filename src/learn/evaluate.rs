//! The planner-in-the-loop evaluation: a fixed validation set of random instances, the
//! baseline's trials on it (run once per run and cached in `baseline.json`), and the score of the
//! models' trials against them.

use std::path::Path;
use std::sync::Arc;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::TrainConfig;
use crate::dataset::DatasetConfig;
use crate::files::write_atomic;
use crate::planner::{LibrarySource, PlannerParams, PrimitiveSource, default_params};
use crate::primitive::baseline_library;
use crate::problem::{Problem, generate_instance};
use crate::robot::Robot;
use crate::seed::derive_seed;
use crate::stats::{median, medians_by_key};
use crate::trial::{Arm, Trial, TrialLabel, run_trial};

/// The validation set: problems and the planner settings every trial uses.
pub(super) struct Validation {
    problems: Vec<Problem>,
    pub(super) params: PlannerParams,
    seeds: usize,
    /// A hash of everything the set depends on, so that a cached baseline is only reused for
    /// the same set.
    key: u64,
}

impl Validation {
    /// Every trial of `arm` on the set: each problem with each planner seed, primitives from
    /// `source(problem, seed)`.
    pub(super) fn trials<'a>(
        &self,
        arm: Arm,
        mut source: impl FnMut(&Problem, u64) -> Box<dyn PrimitiveSource + 'a>,
    ) -> Vec<Trial> {
        let mut trials = Vec::new();
        for (instance, problem) in self.problems.iter().enumerate() {
            for seed in 0..self.seeds as u64 {
                let label = TrialLabel {
                    table: "validation".into(),
                    setting: "default".into(),
                    instance: format!("{instance:04}"),
                    trial: seed as usize,
                    arm,
                };
                let mut primitives = source(problem, seed);
                trials.push(run_trial(
                    problem,
                    primitives.as_mut(),
                    &self.params,
                    seed,
                    label,
                ));
            }
        }
        trials
    }
}

/// The score of `trials` against the baseline's on the same set: 10 × success rate, minus the
/// median over solved trials of duration / baseline median duration on that instance, minus
/// the same for the best cost (a ratio of 2 where nothing is comparable). The duration is end to
/// end (the models' sampling included) and in work units (`planner::Work`), so the same models
/// get the same score on any machine and under any load. Higher is better; the baseline scores
/// about 10·p − 2 against itself.
pub fn score(trials: &[Trial], baseline: &[Trial]) -> f64 {
    let ratios = |f: fn(&Trial) -> Option<f64>| {
        let per_instance = medians_by_key(
            baseline
                .iter()
                .filter(|t| t.solved)
                .filter_map(|t| Some((t.instance.as_str(), f(t)?))),
        );
        median(
            &trials
                .iter()
                .filter(|t| t.solved)
                .filter_map(|t| Some(f(t)? / per_instance.get(t.instance.as_str())?.max(1e-9)))
                .collect::<Vec<_>>(),
        )
        .unwrap_or(2.0)
    };
    let success = trials.iter().filter(|t| t.solved).count() as f64 / trials.len().max(1) as f64;
    10.0 * success - ratios(Trial::duration_work_with_sampling_s) - ratios(|t| t.best_cost)
}

pub(super) fn validation(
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
    let mut params = default_params(robot.name())?;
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

/// The baseline's trials on the validation set, computed once per run and cached, and whether
/// they replace a cache made for another validation set (the dataset's instance parameters or
/// the planner defaults changed since): a resumed run must then rescore its best epoch, which
/// was chosen against the old baseline.
pub(super) fn baseline_trials(
    config: &TrainConfig,
    run: &Path,
    validation: &Validation,
    robot: &dyn Robot,
) -> anyhow::Result<(Vec<Trial>, bool)> {
    let path = run.join("baseline.json");
    let mut replaced = false;
    if let Ok(text) = std::fs::read_to_string(&path) {
        match serde_json::from_str::<BaselineFile>(&text) {
            Ok(file) if file.key == validation.key => return Ok((file.trials, false)),
            Ok(_) => replaced = true,
            Err(e) => crate::progress::note(format_args!(
                "{}: unreadable ({e}); running the baseline again",
                path.display()
            )),
        }
    }
    let library = baseline_library(
        robot,
        config.evaluation.library_size,
        derive_seed(config.evaluation.seed, &[1]),
        false,
    );
    let file = BaselineFile {
        key: validation.key,
        trials: validation.trials(Arm::Baseline, |_, _| {
            Box::new(LibrarySource::new(library.clone()))
        }),
    };
    write_atomic(&path, serde_json::to_string(&file)?.as_bytes())?;
    Ok((file.trials, replaced))
}

/// `baseline.json`: the baseline's validation trials and the key of the validation set they
/// were run on.
#[derive(Debug, Serialize, Deserialize)]
struct BaselineFile {
    key: u64,
    trials: Vec<Trial>,
}
