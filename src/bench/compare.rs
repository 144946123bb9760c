//! Several runs on one bench (`compare` in the bench config: the conditioning ablation, tuned
//! against untuned models): each run benched against the baseline on the same instances with the
//! same seeds, in `<out>/runs/NN_<folder>/` (a plain bench folder each, resumable on its own),
//! and `compare.md`, one row per run.

use std::path::{Path, PathBuf};

use super::{BenchConfig, BenchRun, summarize};
use crate::files::write_atomic;
use crate::learn::{Condition, TrainConfig};
use crate::progress;

/// One compared run and its bench.
#[derive(Debug, Clone, PartialEq)]
pub struct Compared {
    /// The training run.
    pub run: PathBuf,
    /// Its bench against the baseline.
    pub bench: BenchRun,
}

/// A run's label in the table: its folder and its condition set.
fn label(run: &Path) -> String {
    let conditions = TrainConfig::load(&run.join("config.toml"))
        .map_or_else(|_| "?".to_string(), |c| Condition::set_name(&c.conditions));
    format!("`{}` ({conditions})", run.display())
}

/// Benches `config.model` and every run of `config.compare` (resuming what is done) and writes
/// `<out>/compare.md`.
pub fn run_all(config: &BenchConfig, out: &Path, progress: bool) -> anyhow::Result<Vec<Compared>> {
    let configs = config.per_run();
    let mut compared = Vec::with_capacity(configs.len());
    for (i, c) in configs.iter().enumerate() {
        let folder = c
            .model
            .file_name()
            .and_then(|n| n.to_str())
            .unwrap_or("run");
        let sub = out.join("runs").join(format!("{i:02}_{folder}"));
        progress::line(format_args!(
            "bench {} of {}: {}",
            i + 1,
            configs.len(),
            c.model.display()
        ));
        let bench = super::run(c, &sub, progress)?;
        compared.push(Compared {
            run: c.model.clone(),
            bench,
        });
    }
    write_atomic(
        &out.join("compare.md"),
        markdown(config, &compared).as_bytes(),
    )?;
    Ok(compared)
}

/// `compare.md`: each run's row of the default setting on the random instances (the canonical
/// ones pooled when there are none), and where each run's own report is.
fn markdown(config: &BenchConfig, compared: &[Compared]) -> String {
    let rows: Vec<_> = compared
        .iter()
        .filter_map(|c| {
            let summaries = summarize(&c.bench.trials);
            let row = summaries
                .iter()
                .find(|s| s.table == "random" && s.label == "default")
                .or(summaries.first())?
                .clone();
            Some(super::report::Summary {
                label: label(&c.run),
                ..row
            })
        })
        .collect();
    let mut text = format!(
        "# Bench `{}`: {} runs compared, each against the baseline\n\nThe default setting on the {} ({} trials per arm and run; the same instances and planner seeds for every run, so the baseline columns repeat up to wall-time noise). Medians [25 %, 75 %]; each run's full report is `runs/NN_<folder>/report.md`.\n\n",
        config.name,
        compared.len(),
        if config.instances > 0 {
            "random instances"
        } else {
            "first canonical problem"
        },
        rows.first().map_or(0, |r| r.trials),
    );
    let refs: Vec<_> = rows.iter().collect();
    text.push_str(&super::report::table(&refs, "run (conditions)"));
    text.push_str("\nThe same durations in work units (load-independent: runs taken under different loads compare):\n\n");
    text.push_str(&super::report::work_table(&refs, "run (conditions)"));
    text.push_str("\nThe median regrets with their 95 % intervals over the instances. ");
    text.push_str(super::report::INTERVAL_NOTE);
    text.push_str(&super::report::interval_table(&refs, "run (conditions)"));
    text
}
