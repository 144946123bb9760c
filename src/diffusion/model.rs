//! The ε-predictor g(x_t, t, c): an MLP with ReLU whose input is the noisy sample, a sinusoidal
//! embedding of the step and the (normalized) condition, and whose output is the predicted noise.

use burn::nn::{Linear, LinearConfig};
use burn::prelude::*;
use burn::tensor::activation::relu;
use serde::{Deserialize, Serialize};

use super::{DataError, ScheduleKind};

/// The shape of a denoiser and its diffusion chain: everything needed to rebuild the network
/// from a checkpoint (it is saved in `checkpoint.json`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct DenoiserConfig {
    /// Length of a sample vector (also the network's output: ε has the sample's shape).
    pub sample_dim: usize,
    /// Length of a condition vector (0: unconditional).
    pub condition_dim: usize,
    /// Width of the hidden layers.
    #[serde(default = "default_hidden")]
    pub hidden: usize,
    /// Number of hidden layers (0: a single linear map).
    #[serde(default = "default_depth")]
    pub depth: usize,
    /// Length of the sinusoidal timestep embedding (even).
    #[serde(default = "default_time_embedding")]
    pub time_embedding: usize,
    /// Number of diffusion steps T.
    #[serde(default = "default_steps")]
    pub steps: usize,
    /// The noise schedule.
    #[serde(default)]
    pub schedule: ScheduleKind,
}

fn default_hidden() -> usize {
    256
}

fn default_depth() -> usize {
    3
}

fn default_time_embedding() -> usize {
    32
}

fn default_steps() -> usize {
    30
}

impl DenoiserConfig {
    /// The default network (256 wide, 3 hidden layers, 32-dim time embedding, T = 30, cosine) for
    /// samples of `sample_dim` and conditions of `condition_dim` values.
    pub fn new(sample_dim: usize, condition_dim: usize) -> Self {
        DenoiserConfig {
            sample_dim,
            condition_dim,
            hidden: default_hidden(),
            depth: default_depth(),
            time_embedding: default_time_embedding(),
            steps: default_steps(),
            schedule: ScheduleKind::default(),
        }
    }

    /// Checks that the config describes a usable network and chain.
    pub fn validate(&self) -> Result<(), DataError> {
        let problem = if self.sample_dim == 0 {
            Some("sample_dim must be at least 1".to_string())
        } else if self.hidden == 0 && self.depth > 0 {
            Some("hidden must be at least 1".to_string())
        } else if self.time_embedding == 0 || !self.time_embedding.is_multiple_of(2) {
            Some(format!(
                "time_embedding must be even and at least 2, got {}",
                self.time_embedding
            ))
        } else if self.steps == 0 {
            Some("steps must be at least 1".to_string())
        } else {
            None
        };
        problem.map_or(Ok(()), |p| Err(DataError::Config(p)))
    }

    /// The input width: sample ⊕ time embedding ⊕ condition.
    pub fn input_dim(&self) -> usize {
        self.sample_dim + self.time_embedding + self.condition_dim
    }

    /// `[d_in, d_out]` of each linear layer in order (burn's layout: weights are `[d_in, d_out]`),
    /// which is what a loaded checkpoint's weights are checked against.
    pub fn layer_shapes(&self) -> Vec<[usize; 2]> {
        let mut dims = vec![self.input_dim()];
        dims.extend(std::iter::repeat_n(self.hidden, self.depth));
        dims.push(self.sample_dim);
        dims.windows(2).map(|w| [w[0], w[1]]).collect()
    }

    /// A freshly initialized network (burn's default Kaiming-uniform init, drawn lazily on
    /// first access from the backend's global RNG).
    pub fn init<B: Backend>(&self, device: &B::Device) -> Denoiser<B> {
        Denoiser {
            layers: self
                .layer_shapes()
                .iter()
                .map(|&[d_in, d_out]| LinearConfig::new(d_in, d_out).init(device))
                .collect(),
            time_embedding: self.time_embedding,
            steps: self.steps,
        }
    }
}

/// The ε-predictor network, generic over the burn backend.
#[derive(Module, Debug)]
pub struct Denoiser<B: Backend> {
    /// The linear layers; ReLU between them, none after the last.
    pub layers: Vec<Linear<B>>,
    /// Length of the timestep embedding (from the config, not learned).
    pub time_embedding: usize,
    /// T, which scales the embedded step (from the config, not learned).
    pub steps: usize,
}

impl<B: Backend> Denoiser<B> {
    /// ε̂ for a batch: `x_t` is `[n, sample_dim]`, `t` the n 0-based step indices (see
    /// `Schedule`), `condition` `[n, condition_dim]` (normalized); returns `[n, sample_dim]`.
    pub fn forward(&self, x_t: Tensor<B, 2>, t: &[usize], condition: Tensor<B, 2>) -> Tensor<B, 2> {
        let device = x_t.device();
        let embedding = timestep_embedding(t, self.steps, self.time_embedding);
        let embedding = Tensor::from_data(
            TensorData::new(embedding, [t.len(), self.time_embedding]),
            &device,
        );
        let mut parts = vec![x_t, embedding];
        if condition.dims()[1] > 0 {
            parts.push(condition);
        }
        let mut x = Tensor::cat(parts, 1);
        let last = self.layers.len().saturating_sub(1);
        for (i, layer) in self.layers.iter().enumerate() {
            x = layer.forward(x);
            if i < last {
                x = relu(x);
            }
        }
        x
    }

    /// Forces the lazily initialized parameters to be drawn now, in layer order, so that the
    /// weights depend only on the seed (and clones share them; burn draws per clone otherwise).
    pub(super) fn materialize(&self) {
        for layer in &self.layers {
            let _ = layer.weight.val();
            if let Some(bias) = &layer.bias {
                let _ = bias.val();
            }
        }
    }
}

/// Sinusoidal embedding (Vaswani et al., as in DDPM) of each 0-based step index `t`, row-major
/// `[t.len(), dim]`: sin then cos of τ·f_k, f_k = 10000^(−k/(dim/2)). The embedded position is
/// τ = (t + 1)·1000/T, the paper's step number on a 1000-step scale, so that the frequencies
/// resolve the steps whatever T is.
pub(super) fn timestep_embedding(t: &[usize], steps: usize, dim: usize) -> Vec<f32> {
    let half = dim / 2;
    let scale = 1000.0 / steps.max(1) as f64;
    let freqs: Vec<f64> = (0..half)
        .map(|k| (-(10000f64).ln() * k as f64 / half as f64).exp())
        .collect();
    let mut out = Vec::with_capacity(t.len() * dim);
    for &ti in t {
        let tau = (ti + 1) as f64 * scale;
        out.extend(freqs.iter().map(|f| (tau * f).sin() as f32));
        out.extend(freqs.iter().map(|f| (tau * f).cos() as f32));
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::InferenceBackend;

    #[test]
    fn config_defaults_and_serde() {
        let c = DenoiserConfig::new(7, 3);
        assert_eq!(
            (c.hidden, c.depth, c.time_embedding, c.steps),
            (256, 3, 32, 30)
        );
        assert_eq!(c.schedule, ScheduleKind::Cosine);
        assert!(c.validate().is_ok());
        let parsed: Result<DenoiserConfig, _> =
            serde_json::from_str(r#"{"sample_dim": 7, "condition_dim": 3}"#);
        assert_eq!(parsed.ok(), Some(c.clone()));
        assert_eq!(
            c.layer_shapes(),
            vec![[42, 256], [256, 256], [256, 256], [256, 7]]
        );
        let bad = DenoiserConfig {
            time_embedding: 5,
            ..c.clone()
        };
        assert!(bad.validate().is_err());
        assert!(DenoiserConfig::new(0, 3).validate().is_err());
    }

    #[test]
    fn embedding_values() {
        let e = timestep_embedding(&[0, 9], 10, 4);
        assert_eq!(e.len(), 8);
        // τ = 100 for t = 0 with T = 10; frequencies 1 and 1/100.
        let want = [100f64.sin(), 1f64.sin(), 100f64.cos(), 1f64.cos()];
        for (a, b) in e[..4].iter().zip(want) {
            assert!((*a as f64 - b).abs() < 1e-6);
        }
        assert!((e[5] as f64 - 10f64.sin()).abs() < 1e-6);
    }

    #[test]
    fn forward_shapes_with_and_without_condition() {
        let device = Default::default();
        for condition_dim in [0, 2] {
            let config = DenoiserConfig {
                hidden: 8,
                depth: 2,
                ..DenoiserConfig::new(3, condition_dim)
            };
            let model = config.init::<InferenceBackend>(&device);
            let x = Tensor::<InferenceBackend, 2>::zeros([5, 3], &device);
            let c = Tensor::<InferenceBackend, 2>::zeros([5, condition_dim], &device);
            let out = model.forward(x, &[0, 1, 2, 3, 4], c);
            assert_eq!(out.dims(), [5, 3]);
            let dims: Vec<[usize; 2]> = model.layers.iter().map(|l| l.weight.dims()).collect();
            assert_eq!(dims, config.layer_shapes());
        }
    }
}
