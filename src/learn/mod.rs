//! What ties the diffusion core to planning: the training config and job (`dbtrain train`), the
//! run folder and its resume state, the planner-in-the-loop evaluation, the metrics and plot,
//! the layout of samples and conditions, shipping a run, and the diffusion `PrimitiveSource`.
//!
//! Parts: `config` (the typed training config), `layout` (dataset rows and problems as model
//! samples and conditions), `job` (the training loop), `run` (the run folder), `evaluate` (the
//! validation set and the score), `metrics` (metrics.parquet, training.svg), `source` (the
//! models of a run as a primitive source) and `ship` (what a repository ships of a run).

mod config;
mod evaluate;
mod job;
mod layout;
mod metrics;
mod run;
mod ship;
mod source;

pub use config::{EvaluationConfig, ModelConfig, SamplingConfig, TrainConfig, TrainingConfig};
pub use evaluate::score;
pub use job::{Diverged, TrainSummary, train};
pub use layout::{
    Condition, ConditionValues, PAPER_CONDITIONS, ProblemFeatures, condition_len, decode_sample,
    row_condition, row_sample, sample_len,
};
pub use metrics::Metric;
pub use run::{check_meta, checkpoint_dir, checkpoint_epochs};
pub use ship::ship;
pub use source::{DiffusionSource, ModelSet};
