//! Dataset configs (`configs/dataset/<name>.toml`): what to solve, how, and how to cut it.

use std::path::{Path, PathBuf};
use std::sync::Arc;

use serde::{Deserialize, Serialize};

use crate::error::{InputError, check_name, check_robot, parse_toml};
use crate::files::read_text;
use crate::planner::{PlannerOverrides, PlannerParams};
use crate::problem::InstanceParams;
use crate::robot::{Robot, robot_by_name};

/// A dataset config as written in the file; every field but `robot` and `instances` optional.
#[derive(Debug, Clone, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawConfig {
    name: Option<String>,
    robot: String,
    instances: usize,
    #[serde(default = "one")]
    repeats: usize,
    #[serde(default)]
    seed: u64,
    #[serde(default = "default_lengths")]
    lengths: Vec<usize>,
    #[serde(default = "default_library_size")]
    library_size: usize,
    #[serde(default)]
    planner: PlannerOverrides,
    #[serde(default, rename = "instance")]
    instance: InstanceParams,
}

fn one() -> usize {
    1
}

fn default_lengths() -> Vec<usize> {
    vec![5, 10, 15, 20]
}

fn default_library_size() -> usize {
    2000
}

/// A validated dataset config with the planner settings resolved (the robot's defaults of
/// `configs/planner/<robot>.toml`, overridden by the config's `[planner]` table).
#[derive(Debug, Clone, Serialize)]
pub struct DatasetConfig {
    /// Dataset name: the output folder `data/datasets/<name>/` (default: the file's stem).
    pub name: String,
    /// Robot type name.
    pub robot: String,
    /// Number of random instances (indices 0..instances).
    pub instances: usize,
    /// Planner runs per instance, each with its own baseline library draw and seed.
    pub repeats: usize,
    /// Seed of every random choice: instances, libraries, planner runs and windows.
    pub seed: u64,
    /// Window lengths (actions) cut from each solution: one Parquet file per length.
    pub lengths: Vec<usize>,
    /// Rollout primitives in each repeat's baseline library.
    pub library_size: usize,
    /// The planner's settings.
    pub planner: PlannerParams,
    /// How instances are drawn.
    pub instance: InstanceParams,
}

impl DatasetConfig {
    /// Reads and validates a config; errors name the file and the field.
    pub fn load(path: &Path) -> Result<DatasetConfig, InputError> {
        let file = path.display().to_string();
        let stem = path
            .file_stem()
            .and_then(|s| s.to_str())
            .unwrap_or("dataset");
        DatasetConfig::from_toml(&read_text(path)?, &file, stem)
    }

    /// Parses and validates config TOML; `file` names the source in errors, `stem` is the
    /// default name.
    pub fn from_toml(text: &str, file: &str, stem: &str) -> Result<DatasetConfig, InputError> {
        let raw: RawConfig = parse_toml(text, file)?;
        check_robot(file, &raw.robot)?;
        let bad = |field: &str, message: String| Err(InputError::field(file, field, message));
        if raw.instances == 0 {
            return bad("instances", "must be at least 1".into());
        }
        if raw.repeats == 0 {
            return bad("repeats", "must be at least 1".into());
        }
        if raw.lengths.is_empty() || raw.lengths.contains(&0) {
            return bad("lengths", "must list at least one length ≥ 1".into());
        }
        if raw.library_size == 0 {
            return bad("library_size", "must be at least 1".into());
        }
        let name = raw.name.clone().unwrap_or_else(|| stem.to_string());
        check_name(file, &name)?;
        let planner = raw.planner.resolve(&raw.robot, file)?;
        if planner.time_limit_s <= 0.0 {
            return bad(
                "planner.time_limit_s",
                "must be positive: a dataset needs solutions".into(),
            );
        }
        raw.instance.check(file, "instance.")?;
        let mut lengths = raw.lengths.clone();
        lengths.sort_unstable();
        lengths.dedup();
        Ok(DatasetConfig {
            name,
            robot: raw.robot,
            instances: raw.instances,
            repeats: raw.repeats,
            seed: raw.seed,
            lengths,
            library_size: raw.library_size,
            planner,
            instance: raw.instance,
        })
    }

    /// The robot model.
    pub fn robot_model(&self) -> Arc<dyn Robot> {
        Arc::from(robot_by_name(&self.robot).expect("validated in from_toml"))
    }

    /// Where the dataset goes by default: `data/datasets/<name>/`.
    pub fn default_out(&self) -> PathBuf {
        Path::new("data").join("datasets").join(&self.name)
    }
}

/// Stored in the manifest, and (hashed) in every part file so that a rerun never mixes parts of
/// different configs.
impl crate::seed::Fingerprint for DatasetConfig {}
