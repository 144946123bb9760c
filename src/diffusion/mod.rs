//! Conditioned diffusion models (DDPM, Ho et al. 2020; paper §IV.C): learns p(sample | condition)
//! for fixed-size f32 vectors and samples from it. Knows nothing about robots or datasets: the
//! caller lays out samples and conditions and checks the checkpoint's `meta`.
//!
//! Parts: `schedule` (β, α, ᾱ, forward noising), `normalize` (z-scores), `model` (the MLP
//! ε-predictor), `ddpm` (training with Adam, ancestral sampling) and `checkpoint` (atomic save,
//! validated load).
//!
//! Tensor code is generic over burn's `Backend`; the concrete backends are the two aliases
//! below, used only by the non-generic `Trainer` and `Ddpm`, so another backend (e.g. a GPU one
//! behind a feature flag) is a change of these lines, and the generic code is compiled once, in
//! this crate.

mod checkpoint;
mod ddpm;
mod layout;
mod model;
mod normalize;
mod schedule;
mod ship;
mod source;
mod train;

pub use checkpoint::CheckpointError;
pub use ddpm::{DataError, Ddpm, Trainer};
pub use layout::{
    Condition, ConditionValues, PAPER_CONDITIONS, ProblemFeatures, condition_len, decode_sample,
    row_condition, row_sample, sample_len,
};
pub use model::{Denoiser, DenoiserConfig};
pub use normalize::Normalizer;
pub use schedule::{Schedule, ScheduleKind};
pub use ship::ship;
pub use source::{DiffusionSource, ModelSet};
pub use train::{
    Diverged, EvaluationConfig, Metric, ModelConfig, SamplingConfig, TrainConfig, TrainSummary,
    TrainingConfig, Trial, check_meta, checkpoint_dir, checkpoint_epochs, score, train,
};

/// The backend for sampling: burn's ndarray CPU backend with f32 (single-threaded as built).
pub type InferenceBackend = burn::backend::NdArray<f32>;

/// The backend for training: autodiff over `InferenceBackend`.
pub type TrainBackend = burn::backend::Autodiff<InferenceBackend>;
