//! Shipping a training run: the part of a run folder that a repository or a colleague needs to
//! plan with its models and to see how they were trained — the best epoch's weights, the config,
//! the progress file, the metrics and their plot, the cached validation baseline — without the
//! optimizer state or any other epoch (a fifth of the size). `train` on a shipped run goes on
//! from the best epoch's weights.

use std::path::Path;

use anyhow::Context;

use super::TrainConfig;
use super::run::{checkpoint_dir, checkpoint_epochs};
use crate::error::InputError;

/// The run-level files that are shipped, where the run has them.
const RUN_FILES: [&str; 5] = [
    "config.toml",
    "state.json",
    "metrics.parquet",
    "training.svg",
    "baseline.json",
];

/// The checkpoint files that are shipped (not `optimizer.bin`).
const CHECKPOINT_FILES: [&str; 2] = ["checkpoint.json", "model.bin"];

/// Copies the shipped part of the finished run `run` to the folder `to` (which must not exist;
/// it appears whole or not at all) and returns its size in bytes.
pub fn ship(run: &Path, to: &Path) -> anyhow::Result<u64> {
    if to.exists() {
        anyhow::bail!("--ship-to: {} exists; ship into a new folder", to.display());
    }
    let config = TrainConfig::load(&run.join("config.toml"))
        .with_context(|| format!("{} is not a training run", run.display()))?;
    let (_, best) = checkpoint_epochs(run)?;
    let best = best.with_context(|| {
        format!(
            "{}: no epoch was scored yet, so there is no best one to ship",
            run.display()
        )
    })?;
    let name = to
        .file_name()
        .and_then(|n| n.to_str())
        .context("--ship-to: the folder needs a name")?;
    let tmp = to.with_file_name(format!(".{name}.tmp"));
    if tmp.exists() {
        std::fs::remove_dir_all(&tmp)
            .with_context(|| format!("cannot remove {}", tmp.display()))?;
    }
    let mut bytes = 0;
    let mut copy = |from: &Path, into: &Path| -> anyhow::Result<()> {
        std::fs::create_dir_all(into.parent().unwrap_or(Path::new(".")))
            .map_err(|e| InputError::io(into, e))?;
        bytes += std::fs::copy(from, into)
            .with_context(|| format!("cannot copy {} to {}", from.display(), into.display()))?;
        Ok(())
    };
    for file in RUN_FILES {
        let from = run.join(file);
        if from.is_file() {
            copy(&from, &tmp.join(file))?;
        }
    }
    for &length in &config.lengths {
        let (from, into) = (
            checkpoint_dir(run, length, best),
            checkpoint_dir(&tmp, length, best),
        );
        for file in CHECKPOINT_FILES {
            copy(&from.join(file), &into.join(file))?;
        }
    }
    std::fs::rename(&tmp, to)
        .with_context(|| format!("cannot rename {} to {}", tmp.display(), to.display()))?;
    Ok(bytes)
}
