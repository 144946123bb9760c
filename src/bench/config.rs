//! Bench configs (`configs/bench/<name>.toml`): which model, which instances, how many trials,
//! and which planner settings to sweep.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{InputError, check_name, check_robot, parse_toml};
use crate::files::read_text;
use crate::planner::{PlannerOverrides, PlannerParams};
use crate::problem::InstanceParams;
use crate::robot::{Robot, robot_by_name};

/// A bench config as written in the file.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: Option<String>,
    robot: String,
    model: PathBuf,
    #[serde(default)]
    compare: Vec<PathBuf>,
    #[serde(default = "default_seed")]
    seed: u64,
    #[serde(default = "ten")]
    instances: usize,
    #[serde(default = "ten")]
    trials: usize,
    #[serde(default)]
    canonical: Vec<PathBuf>,
    #[serde(default = "default_library_size")]
    library_size: usize,
    #[serde(default)]
    jobs: usize,
    sampling_steps: Option<usize>,
    cache_factor: Option<usize>,
    #[serde(default)]
    planner: PlannerOverrides,
    #[serde(default)]
    instance: InstanceParams,
    #[serde(default)]
    sweep: Sweep,
}

fn default_seed() -> u64 {
    777
}

fn ten() -> usize {
    10
}

fn default_library_size() -> usize {
    2000
}

/// Planner settings to vary one at a time (paper Tables I and II), each on the random instances.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Sweep {
    /// Values of n₀ (`planner.primitives`).
    #[serde(default)]
    pub primitives: Vec<usize>,
    /// Values of δ₀ (`planner.delta`).
    #[serde(default)]
    pub delta: Vec<f64>,
}

/// One planner setting of a bench: the config's own, or one swept value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Setting {
    /// The config's planner settings.
    Default,
    /// n₀ replaced.
    Primitives(usize),
    /// δ₀ replaced.
    Delta(f64),
}

impl Setting {
    /// What this setting changes in the config's planner settings.
    pub fn overrides(&self) -> PlannerOverrides {
        match *self {
            Setting::Default => PlannerOverrides::default(),
            Setting::Primitives(n) => PlannerOverrides {
                primitives: Some(n),
                ..Default::default()
            },
            Setting::Delta(d) => PlannerOverrides {
                delta: Some(d),
                ..Default::default()
            },
        }
    }

    /// The planner settings of this setting, from the config's.
    pub fn apply(&self, base: &PlannerParams) -> PlannerParams {
        self.overrides().applied_to(base)
    }
}

/// Checks that every swept value gives valid planner settings (δ₀ ≥ `delta_min`, say) and
/// that none is repeated (its trials would count twice in the setting's row).
fn check_sweep(sweep: &Sweep, planner: &PlannerParams, file: &str) -> Result<(), InputError> {
    let primitives = sweep.primitives.iter().enumerate();
    let settings = (primitives
        .map(|(i, &n)| (format!("sweep.primitives[{i}]"), Setting::Primitives(n))))
    .chain(
        sweep
            .delta
            .iter()
            .enumerate()
            .map(|(i, &d)| (format!("sweep.delta[{i}]"), Setting::Delta(d))),
    );
    let mut seen = Vec::new();
    for (field, setting) in settings {
        let invalid = |message: String| Err(InputError::field(file, &field, message));
        match setting.apply(planner).validate(file) {
            Err(InputError::Field {
                field: planner_field,
                message,
                ..
            }) => {
                return invalid(format!(
                    "makes the planner's {planner_field} invalid: it {message}"
                ));
            }
            Err(other) => return Err(other),
            Ok(()) => {}
        }
        if seen.contains(&setting) {
            return invalid("repeats an earlier value".into());
        }
        seen.push(setting);
    }
    Ok(())
}

/// A validated bench config with the planner settings resolved (the robot's defaults, then the
/// config's `[planner]` table).
#[derive(Debug, Clone, Serialize)]
pub struct BenchConfig {
    /// Bench name: the output folder `<model>/bench/<name>/` (default: the file's stem).
    pub name: String,
    /// Robot type name.
    pub robot: String,
    /// The training run (`runs/<name>/`) whose models are benchmarked against the baseline.
    pub model: PathBuf,
    /// Further runs benchmarked the same way, each against the baseline on the same instances
    /// and seeds, and compared with `model` in one table (the conditioning ablation, tuned
    /// against untuned models).
    pub compare: Vec<PathBuf>,
    /// Seed of the random instances, the baseline libraries and the planner runs.
    pub seed: u64,
    /// Random instances drawn with `instance` (indices 0..instances).
    pub instances: usize,
    /// Trials (planner seeds) per instance, setting and arm.
    pub trials: usize,
    /// Problem files benchmarked in a table of their own, with the default setting.
    pub canonical: Vec<PathBuf>,
    /// Rollout primitives in each trial's baseline library.
    pub library_size: usize,
    /// Trials run at a time (0: one per core). Part of the fingerprint: durations and successes
    /// near the time limit are wall time, so trials run under another load are not mixed.
    pub jobs: usize,
    /// Network evaluations per model sample, overriding the run's `[sampling] steps` (None: the
    /// run's choice).
    pub sampling_steps: Option<usize>,
    /// Primitives the models sample before the loop, as a multiple of n₀, overriding the run's
    /// `[sampling] cache_factor` (None: the run's choice).
    pub cache_factor: Option<usize>,
    /// The planner's settings.
    pub planner: PlannerParams,
    /// How the random instances are drawn.
    pub instance: InstanceParams,
    /// Settings varied one at a time.
    pub sweep: Sweep,
}

impl BenchConfig {
    /// Reads and validates a config, and checks that the run and the canonical files it names
    /// exist; errors name the file and the field.
    pub fn load(path: &Path) -> Result<BenchConfig, InputError> {
        let file = path.display().to_string();
        let stem = path.file_stem().and_then(|s| s.to_str()).unwrap_or("bench");
        let config = BenchConfig::from_toml(&read_text(path)?, &file, stem)?;
        let runs = std::iter::once(("model".to_string(), &config.model)).chain(
            config
                .compare
                .iter()
                .enumerate()
                .map(|(i, run)| (format!("compare[{i}]"), run)),
        );
        for (field, run) in runs {
            if !run.join("config.toml").is_file() {
                return Err(InputError::field(
                    &file,
                    field,
                    format!(
                        "{} is not a training run (no config.toml); train it with `dbtrain train`",
                        run.display()
                    ),
                ));
            }
        }
        if let Some((i, missing)) = config
            .canonical
            .iter()
            .enumerate()
            .find(|(_, p)| !p.is_file())
        {
            return Err(InputError::field(
                &file,
                format!("canonical[{i}]"),
                format!("{} is not a file", missing.display()),
            ));
        }
        Ok(config)
    }

    /// Parses and validates config TOML; `file` names the source in errors, `stem` is the
    /// default name.
    pub fn from_toml(text: &str, file: &str, stem: &str) -> Result<BenchConfig, InputError> {
        let raw: RawConfig = parse_toml(text, file)?;
        check_robot(file, &raw.robot)?;
        let bad = |field: &str, message: String| Err(InputError::field(file, field, message));
        if raw.trials == 0 {
            return bad("trials", "must be at least 1".into());
        }
        if raw.instances == 0 && raw.canonical.is_empty() {
            return bad(
                "instances",
                "is 0 and `canonical` is empty: nothing to benchmark".into(),
            );
        }
        if raw.library_size == 0 {
            return bad("library_size", "must be at least 1".into());
        }
        if raw.model.as_os_str().is_empty() {
            return bad("model", "must name a training run folder".into());
        }
        if raw.sampling_steps.is_some_and(|s| s < 2) {
            return bad("sampling_steps", "must be at least 2".into());
        }
        if raw.cache_factor == Some(0) {
            return bad("cache_factor", "must be at least 1".into());
        }
        let name = raw.name.clone().unwrap_or_else(|| stem.to_string());
        check_name(file, &name)?;
        let planner = raw.planner.resolve(&raw.robot, file)?;
        if planner.time_limit_s <= 0.0 {
            return bad("planner.time_limit_s", "must be positive".into());
        }
        check_sweep(&raw.sweep, &planner, file)?;
        let mut stems = std::collections::BTreeSet::new();
        for (i, path) in raw.canonical.iter().enumerate() {
            if !stems.insert(path.file_stem()) {
                return bad(
                    &format!("canonical[{i}]"),
                    format!(
                        "{} has the file name of an earlier entry: tables name instances by it",
                        path.display()
                    ),
                );
            }
        }
        raw.instance.check(file, "instance.")?;
        Ok(BenchConfig {
            name,
            robot: raw.robot,
            model: raw.model,
            compare: raw.compare,
            seed: raw.seed,
            instances: raw.instances,
            trials: raw.trials,
            canonical: raw.canonical,
            library_size: raw.library_size,
            jobs: raw.jobs,
            sampling_steps: raw.sampling_steps,
            cache_factor: raw.cache_factor,
            planner,
            instance: raw.instance,
            sweep: raw.sweep,
        })
    }

    /// The robot model.
    pub fn robot_model(&self) -> Arc<dyn Robot> {
        Arc::from(robot_by_name(&self.robot).expect("validated in from_toml"))
    }

    /// One plain bench per run, `model` first then each of `compare`: the same instances, seeds
    /// and settings, so their baselines are the same trials.
    pub fn per_run(&self) -> Vec<BenchConfig> {
        std::iter::once(&self.model)
            .chain(&self.compare)
            .map(|run| BenchConfig {
                model: run.clone(),
                compare: Vec::new(),
                ..self.clone()
            })
            .collect()
    }

    /// Where the bench goes by default: `<model>/bench/<name>/`.
    pub fn default_out(&self) -> PathBuf {
        self.model.join("bench").join(&self.name)
    }

    /// The settings benchmarked on the random instances: the default first, then each swept
    /// value that differs from it.
    pub fn settings(&self) -> Vec<Setting> {
        let mut settings = vec![Setting::Default];
        settings.extend(
            self.sweep
                .primitives
                .iter()
                .filter(|&&n| n != self.planner.primitives)
                .map(|&n| Setting::Primitives(n)),
        );
        settings.extend(
            self.sweep
                .delta
                .iter()
                .filter(|&&d| d != self.planner.delta)
                .map(|&d| Setting::Delta(d)),
        );
        settings
    }
}

/// Stored (hashed, with the run's progress record) in every part file.
impl crate::seed::Fingerprint for BenchConfig {}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::seed::Fingerprint;

    fn parse(text: &str) -> Result<BenchConfig, InputError> {
        BenchConfig::from_toml(text, "b.toml", "b")
    }

    #[test]
    fn defaults_and_settings() {
        let c = parse(
            "robot = 'unicycle1_v0'\nmodel = 'runs/x'\n[sweep]\nprimitives = [100, 200]\ndelta = [0.3]\n",
        )
        .unwrap();
        assert_eq!(
            (c.name.as_str(), c.seed, c.instances, c.trials),
            ("b", 777, 10, 10)
        );
        assert_eq!(c.default_out(), Path::new("runs/x/bench/b"));
        // n₀ = 100 is the default setting already: not benchmarked twice.
        assert_eq!(
            c.settings(),
            vec![
                Setting::Default,
                Setting::Primitives(200),
                Setting::Delta(0.3)
            ]
        );
        assert_eq!(Setting::Delta(0.3).apply(&c.planner).delta, 0.3);
    }

    #[test]
    fn settings_that_change_results_change_the_fingerprint() {
        let a = parse("robot = 'car1_v0'\nmodel = 'm'\njobs = 1\n").unwrap();
        let b = parse("robot = 'car1_v0'\nmodel = 'm'\njobs = 4\n").unwrap();
        let c = parse("robot = 'car1_v0'\nmodel = 'm'\njobs = 1\ntrials = 3\n").unwrap();
        let d = parse("robot = 'car1_v0'\nmodel = 'm'\njobs = 1\ncache_factor = 2\n").unwrap();
        let a_again = parse("jobs = 1\nmodel = 'm'\nrobot = 'car1_v0'\n").unwrap();
        assert_eq!(a.fingerprint(), a_again.fingerprint());
        assert_ne!(a.fingerprint(), b.fingerprint());
        assert_ne!(a.fingerprint(), c.fingerprint());
        assert_ne!(a.fingerprint(), d.fingerprint());
    }

    #[test]
    fn bad_fields_are_named() {
        for (text, field) in [
            ("robot = 'boat'\nmodel = 'm'\n", "robot"),
            ("robot = 'car1_v0'\nmodel = 'm'\ntrials = 0\n", "trials"),
            (
                "robot = 'car1_v0'\nmodel = 'm'\ninstances = 0\n",
                "instances",
            ),
            (
                "robot = 'car1_v0'\nmodel = 'm'\n[sweep]\ndelta = [0.0]\n",
                "sweep.delta[0]",
            ),
            (
                "robot = 'car1_v0'\nmodel = 'm'\n[sweep]\ndelta = [0.3, 0.3]\n",
                "sweep.delta[1]",
            ),
            (
                "robot = 'car1_v0'\nmodel = 'm'\n[sweep]\nprimitives = [0]\n",
                "sweep.primitives[0]",
            ),
            (
                "robot = 'car1_v0'\nmodel = 'm'\ncanonical = ['a/x.yaml', 'b/x.yaml']\n",
                "canonical[1]",
            ),
            (
                "robot = 'car1_v0'\nmodel = 'm'\n[planner]\ntime_limit_s = 0.0\n",
                "time_limit_s",
            ),
            ("robot = 'car1_v0'\nmodel = 'm'\nname = 'a/b'\n", "name"),
            (
                "robot = 'car1_v0'\nmodel = 'm'\ncache_factor = 0\n",
                "cache_factor",
            ),
            ("robot = 'car1_v0'\n", "model"),
        ] {
            let message = parse(text).unwrap_err().to_string();
            assert!(
                message.contains(field) && message.contains("b.toml"),
                "{text}: {message}"
            );
        }
    }
}
