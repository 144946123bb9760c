//! Training (the ε-MSE loss over random steps, Adam) and ancestral sampling (paper eq. 4–8).
//!
//! Training's tensor work is the backend-generic `train_step`, which `Trainer` pins to the CPU
//! backend of `super` (monomorphized once, here); sampling (`denoise`) runs on the network's
//! plain matrices (`super::dense`).

use std::sync::Mutex;

use burn::module::AutodiffModule;
use burn::optim::adaptor::OptimizerAdaptor;
use burn::optim::{Adam, AdamConfig, GradientsParams, Optimizer};
use burn::prelude::*;
use burn::tensor::backend::AutodiffBackend;
use rand::RngExt;
use rand::seq::SliceRandom;
use rand_chacha::ChaCha8Rng;
use rand_distr::StandardNormal;

use super::dense::{DenseDenoiser, Evaluation};
use super::{Denoiser, DenoiserConfig, Normalizer, Schedule, TrainBackend};

/// Training or sampling input that does not fit the model.
#[derive(Debug, thiserror::Error)]
pub enum DataError {
    /// The denoiser config is unusable.
    #[error("denoiser config: {0}")]
    Config(String),
    /// There is nothing to train on.
    #[error("no training samples")]
    Empty,
    /// Two per-sample inputs differ in length (samples vs conditions or weights).
    #[error("{what}: {got} rows for {expected} samples")]
    RowCount {
        /// Which input: samples, conditions or weights.
        what: &'static str,
        /// How many were given.
        got: usize,
        /// How many the model expects.
        expected: usize,
    },
    /// A row has the wrong number of values.
    #[error("{what} row {row}: {got} values, the model takes {expected}")]
    RowLength {
        /// Which input: samples, conditions or weights.
        what: &'static str,
        /// Index of the offending row.
        row: usize,
        /// How many were given.
        got: usize,
        /// How many the model expects.
        expected: usize,
    },
    /// A value is NaN or infinite, or a weight negative.
    #[error("{what} row {row}: invalid value {value}")]
    Value {
        /// Which input: samples, conditions or weights.
        what: &'static str,
        /// Index of the offending row.
        row: usize,
        /// The offending value.
        value: f32,
    },
    /// The batch size is 0.
    #[error("batch size must be at least 1")]
    BatchSize,
}

/// The optimizer: Adam (burn defaults: β₁ 0.9, β₂ 0.999, ε 1e-5, no weight decay).
pub(super) type Optim = OptimizerAdaptor<Adam, Denoiser<TrainBackend>, TrainBackend>;

/// Serializes seeding burn's process-global RNG and drawing the initial weights, so that parallel
/// trainers (or tests) cannot interleave their draws.
static INIT_LOCK: Mutex<()> = Mutex::new(());

/// A denoiser being trained: the network on the autodiff backend, its Adam state, and the
/// normalization fitted on the training data. Save and resume with `save` / `load`.
pub struct Trainer {
    pub(super) model: Denoiser<TrainBackend>,
    pub(super) optim: Optim,
    pub(super) config: DenoiserConfig,
    pub(super) schedule: Schedule,
    pub(super) sample_normalizer: Normalizer,
    pub(super) condition_normalizer: Normalizer,
    pub(super) epoch: usize,
}

/// A trained denoiser for sampling: its weights as plain matrices (`DenseDenoiser`).
pub struct Ddpm {
    pub(super) network: DenseDenoiser,
    pub(super) config: DenoiserConfig,
    pub(super) schedule: Schedule,
    pub(super) sample_normalizer: Normalizer,
    pub(super) condition_normalizer: Normalizer,
}

impl Trainer {
    /// A fresh trainer for `config`, with the normalizers fitted on `samples` and `conditions`
    /// (one row each per training sample) and the initial weights drawn from `seed`.
    pub fn new(
        config: DenoiserConfig,
        samples: &[Vec<f32>],
        conditions: &[Vec<f32>],
        seed: u64,
    ) -> Result<Trainer, DataError> {
        config.validate()?;
        check_rows(&config, samples, conditions, None)?;
        let device = Default::default();
        let model = {
            // A poisoned lock only means another init panicked; the RNG is reseeded anyway.
            let _guard = INIT_LOCK.lock().unwrap_or_else(|e| e.into_inner());
            TrainBackend::seed(&device, seed);
            let model = config.init::<TrainBackend>(&device);
            model.materialize();
            model
        };
        Ok(Trainer {
            model,
            optim: AdamConfig::new().init(),
            schedule: Schedule::new(config.schedule, config.steps),
            sample_normalizer: Normalizer::fit(samples),
            condition_normalizer: Normalizer::fit(conditions),
            config,
            epoch: 0,
        })
    }

    /// The model's config.
    pub fn config(&self) -> &DenoiserConfig {
        &self.config
    }

    /// The noise schedule (check `reaches_noise` to warn about a short linear chain).
    pub fn schedule(&self) -> &Schedule {
        &self.schedule
    }

    /// The number of epochs trained so far (restored by `load`).
    pub fn epoch(&self) -> usize {
        self.epoch
    }

    /// One pass over the data in a random order, in batches of `batch_size`; returns the mean
    /// loss. Per sample: a step t uniform in 0..T, noise ε ~ N(0, I), x_t in closed form, and the
    /// loss ‖ε − ε̂‖²/dim; a batch's loss is Σ w_i·loss_i / Σ w_i with `weights` (≥ 0, one per
    /// sample; all 1 without), and a batch with Σ w = 0 is skipped. The returned mean is weighted
    /// the same way over the epoch.
    ///
    /// All randomness comes from `rng`: the same rng state, data and trainer state give
    /// bit-identical results, so resuming from a checkpoint with the rng of the epoch (e.g.
    /// `crate::seed::rng_for(seed, epoch)`) repeats the uninterrupted run exactly.
    pub fn train_epoch(
        &mut self,
        samples: &[Vec<f32>],
        conditions: &[Vec<f32>],
        weights: Option<&[f32]>,
        batch_size: usize,
        lr: f64,
        rng: &mut ChaCha8Rng,
    ) -> Result<f32, DataError> {
        check_rows(&self.config, samples, conditions, weights)?;
        if batch_size == 0 {
            return Err(DataError::BatchSize);
        }
        let (dim, steps) = (self.config.sample_dim, self.config.steps);
        let device = Default::default();
        let mut order: Vec<usize> = (0..samples.len()).collect();
        order.shuffle(rng);
        let mut model = self.model.clone();
        let (mut loss_sum, mut weight_sum) = (0.0f64, 0.0f64);
        for chunk in order.chunks(batch_size) {
            let mut batch = Batch::default();
            for &i in chunk {
                let t = rng.random_range(0..steps);
                let eps = standard_normal(rng, dim);
                let x0 = self.sample_normalizer.apply(&samples[i]);
                batch.x_t.extend(self.schedule.noise(&x0, t, &eps));
                batch.t.push(t);
                batch.eps.extend(eps);
                batch
                    .condition
                    .extend(self.condition_normalizer.apply(&conditions[i]));
                batch.weights.push(weights.map_or(1.0, |w| w[i]));
            }
            let batch_weight: f64 = batch.weights.iter().map(|&w| f64::from(w)).sum();
            if batch_weight <= 0.0 {
                continue;
            }
            let (stepped, loss) =
                train_step(model, &mut self.optim, &batch, &self.config, lr, &device);
            model = stepped;
            loss_sum += f64::from(loss) * batch_weight;
            weight_sum += batch_weight;
        }
        self.model = model;
        self.epoch += 1;
        Ok(if weight_sum > 0.0 {
            (loss_sum / weight_sum) as f32
        } else {
            0.0
        })
    }

    /// The current network, without the autodiff graph, for sampling.
    pub fn inference(&self) -> Ddpm {
        Ddpm {
            network: DenseDenoiser::of(&self.model.valid()),
            config: self.config.clone(),
            schedule: self.schedule.clone(),
            sample_normalizer: self.sample_normalizer.clone(),
            condition_normalizer: self.condition_normalizer.clone(),
        }
    }
}

impl Ddpm {
    /// The model's config.
    pub fn config(&self) -> &DenoiserConfig {
        &self.config
    }

    /// One sample per condition (rows of `condition_dim` raw, un-normalized values), all in one
    /// batch, by ancestral sampling: x_T ~ N(0, I), then for t = T..1 x_{t−1} = μ̃_t + σ_t z,
    /// z ~ N(0, I) except at the last step. Returns de-normalized samples; all randomness comes
    /// from `rng`.
    ///
    /// The mean is that of the paper's eq. 8, μ̃_t = (x_t − β_t/√(1 − ᾱ_t) ε̂)/√α_t, computed in the
    /// equivalent form μ̃_t = √ᾱ_{t−1} β_t/(1 − ᾱ_t) x̂_0 + √α_t (1 − ᾱ_{t−1})/(1 − ᾱ_t) x_t with
    /// x̂_0 = (x_t − √(1 − ᾱ_t) ε̂)/√ᾱ_t clipped to the training samples' range per column
    /// (`Normalizer::min`/`max`; Ho et al. clip x̂_0 the same way). Without the clip a chain whose
    /// β_t reach 0.999 (a short linear schedule, the last cosine step) multiplies the network's
    /// error by up to 1/√α_t ≈ 32 per step and can diverge; with it no sample leaves that range.
    /// σ_t² is the posterior variance β̃_t = β_t (1 − ᾱ_{t−1})/(1 − ᾱ_t) (exact when the data is a
    /// single point; smaller than the alternative σ_t² = β_t at the noisy end).
    pub fn sample(
        &self,
        conditions: &[Vec<f32>],
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Vec<f32>>, DataError> {
        self.sample_with_steps(conditions, None, rng)
    }

    /// Multiply-adds of drawing one sample with `steps` network evaluations (as
    /// `sample_with_steps`): the evaluations times the network's parameters, the cost of
    /// sampling counted rather than timed.
    pub fn sample_macs(&self, steps: Option<usize>) -> u64 {
        let evaluations = strided_timesteps(self.schedule.steps(), steps).len() as u64;
        evaluations * self.network.num_params() as u64
    }

    /// `sample` with `steps` (S, 2 ≤ S ≤ T; None: all T) network evaluations instead of T: the
    /// chain visits S timesteps spread evenly over T−1..0 and jumps between them by the same
    /// posterior step over the skipped interval (DDIM's strided sampling with η = 1; S = T is
    /// exactly `sample`). Fewer steps sample proportionally faster from the same trained model;
    /// the bench judges what it costs in planning.
    pub fn sample_with_steps(
        &self,
        conditions: &[Vec<f32>],
        steps: Option<usize>,
        rng: &mut ChaCha8Rng,
    ) -> Result<Vec<Vec<f32>>, DataError> {
        let n = conditions.len();
        let (sample_dim, condition_dim) = (self.config.sample_dim, self.config.condition_dim);
        check_lengths("conditions", conditions, condition_dim)?;
        if n == 0 {
            return Ok(Vec::new());
        }
        let condition: Vec<f32> = conditions
            .iter()
            .flat_map(|c| self.condition_normalizer.apply(c))
            .collect();
        let bounds = [
            self.sample_normalizer.apply(&self.sample_normalizer.min),
            self.sample_normalizer.apply(&self.sample_normalizer.max),
        ];
        let timesteps = strided_timesteps(self.schedule.steps(), steps);
        let x = denoise(
            &self.network,
            &mut self.network.evaluation(&condition, n),
            &self.schedule,
            &timesteps,
            (n, sample_dim),
            &bounds,
            rng,
        );
        Ok(x.chunks(sample_dim)
            .map(|row| self.sample_normalizer.invert(row))
            .collect())
    }
}

/// One training batch on the CPU, row-major.
#[derive(Default)]
struct Batch {
    x_t: Vec<f32>,
    t: Vec<usize>,
    eps: Vec<f32>,
    condition: Vec<f32>,
    weights: Vec<f32>,
}

/// Forward, weighted ε-MSE, backward and one optimizer step; returns the stepped model and the
/// batch loss.
fn train_step<B: AutodiffBackend, O: Optimizer<Denoiser<B>, B>>(
    model: Denoiser<B>,
    optim: &mut O,
    batch: &Batch,
    config: &DenoiserConfig,
    lr: f64,
    device: &B::Device,
) -> (Denoiser<B>, f32) {
    let n = batch.t.len();
    let (sample_dim, condition_dim) = (config.sample_dim, config.condition_dim);
    let tensor = |data: &[f32], cols: usize| -> Tensor<B, 2> {
        Tensor::from_data(TensorData::new(data.to_vec(), [n, cols]), device)
    };
    let eps_hat = model.forward(
        tensor(&batch.x_t, sample_dim),
        &batch.t,
        tensor(&batch.condition, condition_dim),
    );
    let diff = eps_hat - tensor(&batch.eps, sample_dim);
    let per_sample = (diff.clone() * diff).sum_dim(1);
    let weight_sum: f64 = batch.weights.iter().map(|&w| f64::from(w)).sum();
    let loss = (per_sample * tensor(&batch.weights, 1))
        .sum()
        .div_scalar(weight_sum * sample_dim as f64);
    let value = loss.clone().into_scalar().elem::<f32>();
    let grads = GradientsParams::from_grads(loss.backward(), &model);
    (optim.step(lr, model, grads), value)
}

/// S timesteps spread evenly over T−1..0, ascending, both ends included (all T when `steps` is
/// None or at least T; at least the two ends).
fn strided_timesteps(total: usize, steps: Option<usize>) -> Vec<usize> {
    let last = total.saturating_sub(1);
    let count = steps.unwrap_or(total).clamp(2, total.max(2));
    if count >= total {
        return (0..total).collect();
    }
    let mut timesteps: Vec<usize> = (0..count)
        .map(|i| ((i * last) as f64 / (count - 1) as f64).round() as usize)
        .collect();
    timesteps.dedup();
    timesteps
}

/// The reverse chain of `Ddpm::sample` over `timesteps` (ascending, from 0) in normalized space,
/// for `n` samples of `sample_dim` values: the posterior step from each timestep to the one
/// below it. `network` evaluates ε̂ in `evaluation`'s buffers (bound to the batch's conditions);
/// x̂_0 is clipped to `bounds` (lower, upper: one value per sample column). Returns the n samples
/// row-major.
fn denoise(
    network: &DenseDenoiser,
    evaluation: &mut Evaluation,
    schedule: &Schedule,
    timesteps: &[usize],
    (n, sample_dim): (usize, usize),
    bounds: &[Vec<f32>; 2],
    rng: &mut ChaCha8Rng,
) -> Vec<f32> {
    let [lower, upper] = bounds;
    let mut x = standard_normal(rng, n * sample_dim);
    for (i, &t) in timesteps.iter().enumerate().rev() {
        let alpha_bar = schedule.alpha_bars[t];
        let eps = network.forward(&x, t, evaluation);
        let (noise_scale, signal_scale) =
            ((1.0 - alpha_bar).sqrt() as f32, alpha_bar.sqrt() as f32);
        // x_p = c0·x̂_0 + ct·x_t + σ·z. The paper's step 1 (i = 0): ᾱ_0 = 1 makes μ̃ = x̂_0, and
        // no noise is added.
        let (c0, ct, sigma) = if i == 0 {
            (1.0, 0.0, 0.0)
        } else {
            // From t to the next timestep p below it: α_{t|p} = ᾱ_t/ᾱ_p, β_{t|p} = 1 − α_{t|p}
            // (the schedule's own α_t, β_t when p = t − 1, so S = T is plain ancestral sampling).
            let p = timesteps[i - 1];
            let prev = schedule.alpha_bars[p];
            let (beta, alpha) = if p + 1 == t {
                (schedule.betas[t], schedule.alphas[t])
            } else {
                (1.0 - alpha_bar / prev, alpha_bar / prev)
            };
            let variance = beta * (1.0 - prev) / (1.0 - alpha_bar);
            (
                (prev.sqrt() * beta / (1.0 - alpha_bar)) as f32,
                (alpha.sqrt() * (1.0 - prev) / (1.0 - alpha_bar)) as f32,
                variance.sqrt() as f32,
            )
        };
        // In place, one noise draw per value in order (as `standard_normal` would draw them).
        for (j, (xj, &ej)) in x.iter_mut().zip(eps).enumerate() {
            let column = j % sample_dim;
            let x0 = ((*xj - noise_scale * ej) / signal_scale).clamp(lower[column], upper[column]);
            let z: f32 = if i == 0 {
                0.0
            } else {
                rng.sample(StandardNormal)
            };
            *xj = c0 * x0 + ct * *xj + sigma * z;
        }
    }
    x
}

/// n values ~ N(0, 1) from `rng` (rand_distr's ziggurat in f32), independent of burn's global RNG.
/// Sampling draws one per value and step, as many as the network has inputs per row, so this
/// must cost little beside a network evaluation (Box–Muller's ln and cos in f64 took a third of
/// the sampling time).
pub(super) fn standard_normal(rng: &mut ChaCha8Rng, n: usize) -> Vec<f32> {
    (0..n).map(|_| rng.sample(StandardNormal)).collect()
}

/// Checks the training inputs against the config: at least one sample, one condition (and
/// weight) row per sample, right lengths, finite values, weights ≥ 0.
fn check_rows(
    config: &DenoiserConfig,
    samples: &[Vec<f32>],
    conditions: &[Vec<f32>],
    weights: Option<&[f32]>,
) -> Result<(), DataError> {
    if samples.is_empty() {
        return Err(DataError::Empty);
    }
    let expected = samples.len();
    if conditions.len() != expected {
        return Err(DataError::RowCount {
            what: "conditions",
            got: conditions.len(),
            expected,
        });
    }
    check_lengths("samples", samples, config.sample_dim)?;
    check_lengths("conditions", conditions, config.condition_dim)?;
    if let Some(weights) = weights {
        if weights.len() != expected {
            return Err(DataError::RowCount {
                what: "weights",
                got: weights.len(),
                expected,
            });
        }
        if let Some(row) = weights.iter().position(|w| !(w.is_finite() && *w >= 0.0)) {
            return Err(DataError::Value {
                what: "weights",
                row,
                value: weights[row],
            });
        }
    }
    Ok(())
}

/// Checks that every row has `dim` finite values.
fn check_lengths(what: &'static str, rows: &[Vec<f32>], dim: usize) -> Result<(), DataError> {
    for (row, values) in rows.iter().enumerate() {
        if values.len() != dim {
            return Err(DataError::RowLength {
                what,
                row,
                got: values.len(),
                expected: dim,
            });
        }
        if let Some(&value) = values.iter().find(|v| !v.is_finite()) {
            return Err(DataError::Value { what, row, value });
        }
    }
    Ok(())
}

#[cfg(test)]
pub(super) mod tests {
    use std::error::Error;
    use std::time::Instant;

    use super::*;
    use crate::diffusion::ScheduleKind;
    use crate::seed::rng_for;

    const MEANS: [[f32; 2]; 2] = [[-2.0, 1.0], [2.0, -1.0]];

    /// `n` draws of the toy: condition bit c (alternating) selects N(MEANS[c], 0.3² I).
    pub(in crate::diffusion) fn two_gaussians(
        n: usize,
        seed: u64,
    ) -> (Vec<Vec<f32>>, Vec<Vec<f32>>) {
        let noise = standard_normal(&mut rng_for(seed, 0), 2 * n);
        (0..n)
            .map(|i| {
                let c = i % 2;
                let sample = vec![
                    MEANS[c][0] + 0.3 * noise[2 * i],
                    MEANS[c][1] + 0.3 * noise[2 * i + 1],
                ];
                (sample, vec![c as f32])
            })
            .unzip()
    }

    /// A small network for the toy.
    pub(in crate::diffusion) fn toy_config(hidden: usize, depth: usize) -> DenoiserConfig {
        DenoiserConfig {
            hidden,
            depth,
            steps: 20,
            ..DenoiserConfig::new(2, 1)
        }
    }

    #[test]
    fn strided_timesteps_span_the_chain() {
        assert_eq!(strided_timesteps(30, None), (0..30).collect::<Vec<_>>());
        assert_eq!(strided_timesteps(30, Some(40)), (0..30).collect::<Vec<_>>());
        assert_eq!(strided_timesteps(10, Some(4)), vec![0, 3, 6, 9]);
        assert_eq!(strided_timesteps(30, Some(2)), vec![0, 29]);
        assert_eq!(
            strided_timesteps(30, Some(1)),
            vec![0, 29],
            "at least both ends"
        );
    }

    #[test]
    fn learns_two_conditioned_gaussians() -> Result<(), Box<dyn Error>> {
        let (samples, conditions) = two_gaussians(2000, 1);
        let mut trainer = Trainer::new(toy_config(64, 2), &samples, &conditions, 7)?;
        let start = Instant::now();
        let epochs = 50; // 16 batches each: 800 Adam steps
        let mut losses = Vec::new();
        for epoch in 0..epochs {
            let mut rng = rng_for(11, epoch);
            losses.push(trainer.train_epoch(&samples, &conditions, None, 128, 3e-3, &mut rng)?);
        }
        let trained = start.elapsed();
        assert_eq!(trainer.epoch(), epochs as usize);
        assert!(losses[epochs as usize - 1] < 0.8 * losses[0], "{losses:?}");
        let per_condition = 500;
        let queries: Vec<Vec<f32>> = (0..2 * per_condition)
            .map(|i| vec![(i / per_condition) as f32])
            .collect();
        let start = Instant::now();
        let out = trainer.inference().sample(&queries, &mut rng_for(12, 0))?;
        let sampled = start.elapsed();
        // Strided sampling of the same model, 5 of its 20 steps, finds the same two Gaussians.
        let strided =
            trainer
                .inference()
                .sample_with_steps(&queries, Some(5), &mut rng_for(12, 0))?;
        for (what, out) in [("all steps", &out), ("5 strided steps", &strided)] {
            assert_eq!(out.len(), 2 * per_condition);
            for (c, mean_want) in MEANS.iter().enumerate() {
                let rows = &out[c * per_condition..(c + 1) * per_condition];
                for j in 0..2 {
                    let values: Vec<f32> = rows.iter().map(|r| r[j]).collect();
                    let mean = values.iter().sum::<f32>() / per_condition as f32;
                    let std = (values.iter().map(|v| (v - mean).powi(2)).sum::<f32>()
                        / per_condition as f32)
                        .sqrt();
                    crate::progress::line(format_args!(
                        "{what}: condition {c} coordinate {j}: mean {mean:.3} std {std:.3}"
                    ));
                    assert!(
                        (mean - mean_want[j]).abs() < 0.25,
                        "{what}: c={c} j={j}: mean {mean}"
                    );
                    assert!((std - 0.3).abs() < 0.15, "{what}: c={c} j={j}: std {std}");
                }
            }
        }
        crate::progress::line(format_args!(
            "trained {epochs} epochs in {trained:.2?} (loss {:.3} -> {:.3}), sampled {} in {sampled:.2?}",
            losses[0],
            losses[epochs as usize - 1],
            out.len()
        ));
        Ok(())
    }

    /// The loss sequence of `epochs` epochs from a fresh trainer.
    fn losses(seed: u64, weights: Option<&[f32]>, epochs: u64) -> Result<Vec<f32>, DataError> {
        let (samples, conditions) = two_gaussians(100, 3);
        let mut trainer = Trainer::new(toy_config(16, 2), &samples, &conditions, seed)?;
        (0..epochs)
            .map(|e| {
                trainer.train_epoch(&samples, &conditions, weights, 32, 1e-3, &mut rng_for(5, e))
            })
            .collect()
    }

    #[test]
    fn training_is_deterministic_and_weights_are_normalized() -> Result<(), DataError> {
        let a = losses(1, None, 3)?;
        assert_eq!(a, losses(1, None, 3)?);
        assert_ne!(a, losses(2, None, 3)?);
        // Σ w normalizes: all weights 2 is the unweighted loss, bit for bit.
        assert_eq!(a, losses(1, Some(&[2.0; 100]), 3)?);
        let mut skewed = vec![1.0; 100];
        skewed[..50].fill(0.1);
        assert_ne!(a, losses(1, Some(&skewed), 3)?);
        // Zero weight everywhere: nothing to learn from, no step.
        assert_eq!(losses(1, Some(&[0.0; 100]), 1)?, vec![0.0]);
        Ok(())
    }

    #[test]
    fn bad_inputs_are_errors() -> Result<(), DataError> {
        let (samples, conditions) = two_gaussians(10, 3);
        let config = toy_config(8, 1);
        assert!(matches!(
            Trainer::new(config.clone(), &[], &[], 0),
            Err(DataError::Empty)
        ));
        assert!(matches!(
            Trainer::new(config.clone(), &samples, &conditions[..9], 0),
            Err(DataError::RowCount { .. })
        ));
        let mut short = samples.clone();
        short[4].pop();
        assert!(matches!(
            Trainer::new(config.clone(), &short, &conditions, 0),
            Err(DataError::RowLength { row: 4, .. })
        ));
        let mut nan = samples.clone();
        nan[2][1] = f32::NAN;
        assert!(matches!(
            Trainer::new(config.clone(), &nan, &conditions, 0),
            Err(DataError::Value { row: 2, .. })
        ));
        assert!(matches!(
            Trainer::new(
                DenoiserConfig {
                    steps: 0,
                    ..config.clone()
                },
                &samples,
                &conditions,
                0
            ),
            Err(DataError::Config(_))
        ));
        let mut trainer = Trainer::new(config, &samples, &conditions, 0)?;
        let mut rng = rng_for(0, 0);
        let mut weights = [1.0; 10];
        weights[3] = -1.0;
        let result = trainer.train_epoch(&samples, &conditions, Some(&weights), 4, 1e-3, &mut rng);
        assert!(matches!(result, Err(DataError::Value { row: 3, .. })));
        let result = trainer.train_epoch(&samples, &conditions, Some(&[1.0; 9]), 4, 1e-3, &mut rng);
        assert!(matches!(result, Err(DataError::RowCount { .. })));
        let result = trainer.train_epoch(&samples, &conditions, None, 0, 1e-3, &mut rng);
        assert!(matches!(result, Err(DataError::BatchSize)));
        assert_eq!(trainer.epoch(), 0);
        let ddpm = trainer.inference();
        assert!(matches!(
            ddpm.sample(&[vec![0.0, 1.0]], &mut rng),
            Err(DataError::RowLength { .. })
        ));
        assert!(ddpm.sample(&[], &mut rng)?.is_empty());
        Ok(())
    }

    #[test]
    fn unconditional_short_linear_chain_stays_in_the_data_range() -> Result<(), DataError> {
        // T = 10 linear: half the β are clipped at 0.999, where the unclipped update multiplies
        // the network's error by ≈ 32 per step.
        let (samples, _) = two_gaussians(64, 4);
        let none = vec![Vec::new(); samples.len()];
        let config = DenoiserConfig {
            condition_dim: 0,
            steps: 10,
            schedule: ScheduleKind::Linear,
            ..toy_config(8, 1)
        };
        let mut trainer = Trainer::new(config, &samples, &none, 0)?;
        let loss = trainer.train_epoch(&samples, &none, None, 16, 1e-3, &mut rng_for(0, 0))?;
        assert!(loss.is_finite());
        let out = trainer
            .inference()
            .sample(&vec![Vec::new(); 200], &mut rng_for(0, 1))?;
        assert!(out.len() == 200 && out.iter().all(|r| r.len() == 2));
        let data = Normalizer::fit(&samples);
        for j in 0..2 {
            let tolerance = 1e-5 * (data.max[j] - data.min[j]);
            assert!(out.iter().all(|r| r[j] >= data.min[j] - tolerance));
            assert!(out.iter().all(|r| r[j] <= data.max[j] + tolerance));
        }
        Ok(())
    }

    #[test]
    fn trainers_move_to_threads_and_models_are_shared() {
        fn send<T: Send>() {}
        fn sync<T: Sync>() {}
        send::<Trainer>();
        send::<Ddpm>();
        sync::<Ddpm>();
    }
}
