//! Conditioned diffusion models (DDPM, Ho et al. 2020; paper §IV.C): learns p(sample | condition)
//! for fixed-size f32 vectors and samples from it. Knows nothing about robots, problems, planners
//! or datasets (it imports none of them): `learn` lays out samples and conditions, runs the
//! training job and checks the checkpoint's `meta`.
//!
//! Parts: `schedule` (β, α, ᾱ, forward noising), `normalize` (z-scores), `model` (the MLP
//! ε-predictor), `ddpm` (training with Adam, ancestral sampling), `dense` (the trained network as
//! plain matrices, which sampling runs on) and `checkpoint` (atomic save, validated load).
//!
//! Tensor code is generic over burn's `Backend`; the concrete backends are the two aliases
//! below, used only by the non-generic `Trainer` and `Ddpm`, so another backend (e.g. a GPU one
//! behind a feature flag) is a change of these lines, and the generic code is compiled once, in
//! this crate.

mod checkpoint;
mod ddpm;
mod dense;
mod model;
mod normalize;
mod schedule;

pub use checkpoint::{CheckpointError, has_optimizer_state};
pub use ddpm::{DataError, Ddpm, Trainer};
pub use model::{Denoiser, DenoiserConfig};
pub use normalize::Normalizer;
pub use schedule::{Schedule, ScheduleKind};

/// The backend a checkpoint is loaded on before its weights are copied into `dense` for
/// sampling: burn's ndarray CPU backend with f32 (single-threaded as built).
pub type InferenceBackend = burn::backend::NdArray<f32>;

/// The backend for training: autodiff over `InferenceBackend`.
pub type TrainBackend = burn::backend::Autodiff<InferenceBackend>;
