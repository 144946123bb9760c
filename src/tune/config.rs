//! Tune configs (`configs/tune/<name>.toml`): the training config to start from, the search
//! space, and the successive-halving schedule.

use std::path::{Path, PathBuf};

use rand::seq::IndexedRandom;
use serde::{Deserialize, Serialize};

use crate::diffusion::ScheduleKind;
use crate::error::{InputError, check_name, parse_toml};
use crate::files::read_text;
use crate::learn::{Condition, TrainConfig};
use crate::seed::rng_for;

/// The values each searched field may take; a field left out keeps the base config's value.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Space {
    /// Hidden layer widths.
    #[serde(default)]
    pub hidden: Vec<usize>,
    /// Numbers of hidden layers.
    #[serde(default)]
    pub depth: Vec<usize>,
    /// Adam learning rates.
    #[serde(default)]
    pub learning_rate: Vec<f64>,
    /// Diffusion steps T.
    #[serde(default)]
    pub steps: Vec<usize>,
    /// Noise schedules.
    #[serde(default)]
    pub schedule: Vec<ScheduleKind>,
    /// Condition sets (each a list of features).
    #[serde(default)]
    pub conditions: Vec<Vec<Condition>>,
    /// Length fractions p_n (each one fraction per length).
    #[serde(default)]
    pub fractions: Vec<Vec<f64>>,
    /// Whether rows are weighted by rel_cost.
    #[serde(default)]
    pub rel_cost_weighting: Vec<bool>,
}

/// A tune config as written in the file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: Option<String>,
    base: PathBuf,
    #[serde(default = "default_trials")]
    trials: usize,
    #[serde(default)]
    seed: u64,
    #[serde(default = "default_eta")]
    eta: usize,
    #[serde(default = "default_min_epochs")]
    min_epochs: usize,
    #[serde(default = "default_max_epochs")]
    max_epochs: usize,
    #[serde(default)]
    space: Space,
    #[serde(default = "one")]
    jobs: usize,
}

fn one() -> usize {
    1
}

fn default_trials() -> usize {
    12
}

fn default_eta() -> usize {
    3
}

fn default_min_epochs() -> usize {
    10
}

fn default_max_epochs() -> usize {
    90
}

/// A validated tune config.
#[derive(Debug, Clone, Serialize)]
pub struct TuneConfig {
    /// Tune name: the output folder `runs/<name>/tune/` (default: the file's stem).
    pub name: String,
    /// The training config every trial starts from (robot, dataset, lengths, evaluation, …).
    pub base: TrainConfig,
    /// Configs sampled from the space.
    pub trials: usize,
    /// Seed of the sampling (each trial's training keeps the base's seed).
    pub seed: u64,
    /// Each rung keeps the best 1/eta of its trials and gives them eta times the epochs.
    pub eta: usize,
    /// Epochs of the first rung.
    pub min_epochs: usize,
    /// Epochs of the last rung.
    pub max_epochs: usize,
    /// The search space.
    pub space: Space,
    /// Trials of a rung trained at a time (0: one per core), each on a thread of its own. Not
    /// part of the tune's identity: the scores are in work units, so the results are the same.
    #[serde(skip)]
    pub jobs: usize,
}

impl TuneConfig {
    /// Reads and validates a config and its base training config; errors name the file and the
    /// field.
    pub fn load(path: &Path) -> Result<TuneConfig, InputError> {
        let file = path.display().to_string();
        let raw: RawConfig = parse_toml(&read_text(path)?, &file)?;
        let base = TrainConfig::load(&raw.base).map_err(|e| match e {
            InputError::Io { .. } => InputError::field(&file, "base", e.to_string()),
            other => other,
        })?;
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("tune");
        TuneConfig::from_raw(raw, base, &file, stem)
    }

    fn from_raw(
        raw: RawConfig,
        base: TrainConfig,
        file: &str,
        stem: &str,
    ) -> Result<TuneConfig, InputError> {
        let bad = |field: &str, message: &str| Err(InputError::field(file, field, message));
        if raw.trials == 0 {
            return bad("trials", "must be at least 1");
        }
        if raw.eta < 2 {
            return bad("eta", "must be at least 2");
        }
        if raw.min_epochs == 0 || raw.max_epochs < raw.min_epochs {
            return bad("max_epochs", "need 1 ≤ min_epochs ≤ max_epochs");
        }
        let name = raw.name.clone().unwrap_or_else(|| stem.to_string());
        check_name(file, &name)?;
        let config = TuneConfig {
            name,
            base,
            trials: raw.trials,
            seed: raw.seed,
            eta: raw.eta,
            min_epochs: raw.min_epochs,
            jobs: raw.jobs,
            max_epochs: raw.max_epochs,
            space: raw.space,
        };
        // Every value of the space must give a valid training config on its own.
        let s = &config.space;
        let probe = |field: &str, edit: &dyn Fn(&mut TrainConfig)| {
            let mut c = config.base.clone();
            edit(&mut c);
            c.validate(file)
                .map_err(|e| e.in_section(&format!("space.{field}: ")))
        };
        for &v in &s.hidden {
            probe("hidden", &|c| c.model.hidden = v)?;
        }
        for &v in &s.depth {
            probe("depth", &|c| c.model.depth = v)?;
        }
        for &v in &s.learning_rate {
            probe("learning_rate", &|c| c.training.learning_rate = v)?;
        }
        for &v in &s.steps {
            probe("steps", &|c| c.model.steps = v)?;
        }
        for v in &s.conditions {
            probe("conditions", &|c| c.conditions = v.clone())?;
        }
        for v in &s.fractions {
            probe("fractions", &|c| c.sampling.fractions = v.clone())?;
        }
        Ok(config)
    }

    /// The epochs of each rung: min_epochs·eta^r, the last one max_epochs.
    pub fn rungs(&self) -> Vec<usize> {
        let mut rungs = vec![self.min_epochs];
        while let Some(&last) = rungs.last() {
            if last >= self.max_epochs {
                break;
            }
            rungs.push((last * self.eta).min(self.max_epochs));
        }
        rungs
    }

    /// Trial `index`'s training config: the base with one value of each searched field, drawn
    /// from the seed (the same trial always gets the same values) and unlike every earlier
    /// trial's while the space allows, trained for `epochs`.
    pub fn trial(&self, index: usize, epochs: usize) -> TrainConfig {
        /// Draws tried per trial before a repeat of an earlier trial is accepted.
        const TRIES: usize = 64;
        let mut drawn: Vec<TrainConfig> = Vec::with_capacity(index + 1);
        for i in 0..=index {
            let fresh = (0..TRIES)
                .map(|attempt| self.draw((i * TRIES + attempt) as u64))
                .find(|c| !drawn.contains(c));
            drawn.push(fresh.unwrap_or_else(|| self.draw((i * TRIES) as u64)));
        }
        let mut c = drawn.pop().expect("index + 1 trials were drawn");
        c.name = format!("{}_trial{index:02}", self.name);
        c.training.epochs = epochs;
        c
    }

    /// The base with one value of each searched field, drawn from stream `stream` of the seed.
    fn draw(&self, stream: u64) -> TrainConfig {
        let mut rng = rng_for(self.seed, stream);
        let mut c = self.base.clone();
        let s = &self.space;
        if let Some(&v) = s.hidden.choose(&mut rng) {
            c.model.hidden = v;
        }
        if let Some(&v) = s.depth.choose(&mut rng) {
            c.model.depth = v;
        }
        if let Some(&v) = s.learning_rate.choose(&mut rng) {
            c.training.learning_rate = v;
        }
        if let Some(&v) = s.steps.choose(&mut rng) {
            c.model.steps = v;
        }
        if let Some(&v) = s.schedule.choose(&mut rng) {
            c.model.schedule = v;
        }
        if let Some(v) = s.conditions.choose(&mut rng) {
            c.conditions = v.clone();
        }
        if let Some(v) = s.fractions.choose(&mut rng) {
            c.sampling.fractions = v.clone();
        }
        if let Some(&v) = s.rel_cost_weighting.choose(&mut rng) {
            c.training.rel_cost_weighting = v;
        }
        c
    }
}

/// Stored (hashed) in the tune's progress file.
impl crate::seed::Fingerprint for TuneConfig {}

#[cfg(test)]
mod tests {
    use super::*;

    fn config(text: &str) -> Result<TuneConfig, InputError> {
        let base = TrainConfig::from_toml(
            "robot = 'unicycle1_v0'\ndataset = 'data/x'\nlengths = [5, 10]\n",
            "base.toml",
        )
        .unwrap();
        let raw: RawConfig = parse_toml(text, "t.toml")?;
        TuneConfig::from_raw(raw, base, "t.toml", "t")
    }

    #[test]
    fn rungs_grow_by_eta_up_to_the_maximum() {
        let c = config("base = 'b'\nmin_epochs = 10\nmax_epochs = 100\neta = 3\n").unwrap();
        assert_eq!(c.rungs(), vec![10, 30, 90, 100]);
        let c = config("base = 'b'\nmin_epochs = 5\nmax_epochs = 5\n").unwrap();
        assert_eq!(c.rungs(), vec![5]);
    }

    #[test]
    fn trials_draw_from_the_space_reproducibly() {
        let c = config(
            "base = 'b'\n[space]\nhidden = [32, 64]\nlearning_rate = [1e-3, 3e-3]\nconditions = [['rel_cost'], ['start', 'goal']]\n",
        )
        .unwrap();
        let a = c.trial(3, 10);
        assert_eq!(a, c.trial(3, 10));
        assert!([32, 64].contains(&a.model.hidden));
        assert_eq!(a.training.epochs, 10);
        assert_eq!(a.name, "t_trial03");
        assert_eq!(
            a.lengths,
            vec![5, 10],
            "unsearched fields keep the base's value"
        );
        let hidden: std::collections::BTreeSet<usize> =
            (0..20).map(|i| c.trial(i, 1).model.hidden).collect();
        assert_eq!(hidden.len(), 2, "both values are drawn");
        // 2 × 2 × 2 combinations: the first eight trials are all different.
        let key = |t: &TrainConfig| {
            format!(
                "{:?}",
                (t.model.hidden, t.training.learning_rate, &t.conditions)
            )
        };
        let distinct: std::collections::BTreeSet<String> =
            (0..8).map(|i| key(&c.trial(i, 1))).collect();
        assert_eq!(distinct.len(), 8);
    }

    #[test]
    fn bad_fields_are_named() {
        for (text, field) in [
            ("base = 'b'\ntrials = 0\n", "trials"),
            ("base = 'b'\neta = 1\n", "eta"),
            (
                "base = 'b'\nmin_epochs = 20\nmax_epochs = 10\n",
                "max_epochs",
            ),
            ("base = 'b'\n[space]\nhidden = [0]\n", "space.hidden"),
            (
                "base = 'b'\n[space]\nfractions = [[1.0]]\n",
                "space.fractions",
            ),
            ("base = 'b'\n[space]\ncolour = [1]\n", "colour"),
        ] {
            let message = config(text).unwrap_err().to_string();
            assert!(
                message.contains(field) && message.contains("t.toml"),
                "{text}: {message}"
            );
        }
    }
}
