//! The run folder `runs/<name>/`: where each length's checkpoints live, the progress file that
//! names the last and the best epoch (the one record a training block commits), and the pruning
//! of checkpoints that record does not name.

use std::path::{Path, PathBuf};

use anyhow::Context;
use serde::{Deserialize, Serialize};

use super::metrics::Metric;
use crate::files::read_text;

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
pub(super) fn prune_checkpoints(
    run: &Path,
    lengths: &[usize],
    keep: &[usize],
) -> anyhow::Result<()> {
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

/// Progress saved after every evaluation block.
#[derive(Debug, Clone, Default, Serialize, Deserialize)]
pub(super) struct State {
    /// Epochs done.
    pub(super) epoch: usize,
    /// The best score so far.
    pub(super) best_score: Option<f64>,
    /// The epoch of the best score (its checkpoints are kept).
    pub(super) best_epoch: Option<usize>,
    /// The `[sampling] cache_factor` the best score was measured with, which the score depends
    /// on (absent in runs from before it was recorded: the one in the run's config.toml).
    #[serde(default)]
    pub(super) best_cache_factor: Option<usize>,
    /// The baseline's score against itself.
    pub(super) baseline_score: f64,
    /// Every metrics row so far.
    pub(super) metrics: Vec<Metric>,
}
