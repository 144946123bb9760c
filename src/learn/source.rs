//! The diffusion `PrimitiveSource`: primitives sampled for the problem at hand from one model
//! per primitive length — a few times n₀ before the loop starts, more when an iteration needs
//! them.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use rand::RngExt;
use rand_chacha::ChaCha8Rng;
use rayon::prelude::*;

use super::TrainConfig;
use super::layout::{Condition, ProblemFeatures, condition_len, decode_sample, sample_len};
use crate::diffusion::Ddpm;
use crate::planner::{PrimitiveSource, Work};
use crate::primitive::{Primitive, order_by_dispersion};
use crate::problem::Problem;
use crate::robot::Robot;
use crate::seed::{derive_seed, rng_for};

/// The models of a run, one per length, with how to mix them.
pub struct ModelSet {
    robot: Arc<dyn Robot>,
    /// (length, model, fraction of the primitives it contributes).
    models: Vec<(usize, Ddpm, f64)>,
    conditions: Vec<Condition>,
    /// Primitives sampled before the loop, as a multiple of n₀ (the paper's 5·L samples them
    /// all up front; here later iterations sample what they need beyond these).
    cache_factor: usize,
    /// Network evaluations per sample (None: each model's T).
    sampling_steps: Option<usize>,
}

/// Decoded samples that leave the state bounds are dropped: this many extra are drawn.
const OVERSAMPLE: f64 = 1.25;

/// Sampling rounds per model and problem before settling for fewer primitives than wanted.
const SAMPLING_ROUNDS: usize = 3;

impl ModelSet {
    /// The models of a trained run `runs/<name>/`: its best-scoring checkpoints, as its progress
    /// file names them. Checks that the run is for `robot`.
    pub fn load(run: &Path, robot: Arc<dyn Robot>) -> anyhow::Result<ModelSet> {
        let config = TrainConfig::load(&run.join("config.toml"))
            .with_context(|| format!("{} is not a training run", run.display()))?;
        if config.robot != robot.name() {
            anyhow::bail!(
                "{}: the run is for '{}', the problem's robot is '{}'",
                run.display(),
                config.robot,
                robot.name()
            );
        }
        let (last, best) = super::run::checkpoint_epochs(run)?;
        let epoch = best.unwrap_or(last);
        let mut models = Vec::new();
        for (&length, &fraction) in config.lengths.iter().zip(&config.fractions()) {
            let dir = super::run::checkpoint_dir(run, length, epoch);
            let (model, meta) = Ddpm::load(&dir)?;
            super::run::check_meta(&meta, robot.name(), length, &dir)?;
            let dims = (model.config().sample_dim, model.config().condition_dim);
            let expected = (
                sample_len(robot.as_ref(), length),
                condition_len(robot.as_ref(), &config.conditions),
            );
            if dims != expected {
                anyhow::bail!(
                    "{}: the model takes samples and conditions of {dims:?} values, the run's config asks for {expected:?}",
                    dir.display()
                );
            }
            models.push((length, model, fraction));
        }
        Ok(ModelSet {
            robot,
            models,
            conditions: config.conditions.clone(),
            cache_factor: config.sampling.cache_factor,
            sampling_steps: config.sampling.steps,
        })
    }

    /// The same models sampled with `steps` network evaluations per sample (strided over each
    /// model's T, at least 2; all T when larger), overriding the run's `[sampling] steps`.
    pub fn with_sampling_steps(mut self, steps: usize) -> ModelSet {
        self.sampling_steps = Some(steps);
        self
    }

    /// The same models with `cache_factor`·n₀ primitives sampled before the loop, overriding the
    /// run's `[sampling] cache_factor` (fewer cost less end to end; more give the dispersion order
    /// more to choose from: README, "Sampling time of the models").
    pub fn with_cache_factor(mut self, cache_factor: usize) -> ModelSet {
        self.cache_factor = cache_factor.max(1);
        self
    }

    /// A set from models in memory (the trainer's evaluation).
    pub fn new(
        robot: Arc<dyn Robot>,
        models: Vec<(usize, Ddpm, f64)>,
        conditions: Vec<Condition>,
        cache_factor: usize,
        sampling_steps: Option<usize>,
    ) -> ModelSet {
        ModelSet {
            robot,
            models,
            conditions,
            cache_factor,
            sampling_steps,
        }
    }

    /// A source for `problem` that samples `cache_factor`·n₀ primitives now, before the loop
    /// (timed: `inference_s`), and more whenever an iteration asks for more than it holds (that
    /// time falls inside the loop, so the loop's durations count it).
    pub fn source(&self, problem: &Problem, n0: usize, seed: u64) -> DiffusionSource<'_> {
        let clock = Instant::now();
        let mut source = DiffusionSource {
            models: self,
            features: ProblemFeatures::of(problem),
            seed,
            batches: 0,
            cache: Vec::new(),
            macs: 0,
            inference_s: 0.0,
            inference_macs: 0,
            seconds_per_primitive: 0.0,
        };
        source.extend(self.cache_factor.max(1) * n0.max(1));
        source.inference_s = clock.elapsed().as_secs_f64();
        source.inference_macs = source.macs;
        source
    }

    /// At least `wanted` decoded primitives of one model where a few rounds of sampling give them,
    /// in increasing rel_loc within each round.
    fn sample_decoded(
        &self,
        model: &Ddpm,
        length: usize,
        features: &ProblemFeatures,
        wanted: usize,
        rng: &mut ChaCha8Rng,
        macs: &mut u64,
    ) -> Vec<Primitive> {
        let mut decoded = Vec::new();
        for _round in 0..SAMPLING_ROUNDS {
            if decoded.len() >= wanted {
                break;
            }
            let drawn = ((wanted - decoded.len()) as f64 * OVERSAMPLE).ceil() as usize + 4;
            let conditions: Vec<Vec<f32>> = (0..drawn)
                .map(|j| {
                    let rel_loc = j as f64 / (drawn - 1).max(1) as f64;
                    features.values(rel_loc).vector(&self.conditions)
                })
                .collect();
            *macs += drawn as u64 * model.sample_macs(self.sampling_steps);
            match model.sample_with_steps(&conditions, self.sampling_steps, rng) {
                Ok(samples) => decoded.extend(
                    samples
                        .iter()
                        .filter_map(|s| decode_sample(self.robot.as_ref(), s, length)),
                ),
                Err(e) => {
                    // Not expected (the sizes were checked at load): say so rather than
                    // planning on silently fewer primitives.
                    crate::progress::warn(format_args!(
                        "the length-{length} model could not sample: {e}"
                    ));
                    break;
                }
            }
        }
        decoded
    }
}

/// Primitives sampled for one problem; iteration i gets the first n_i of them, sampled when
/// first needed.
pub struct DiffusionSource<'a> {
    models: &'a ModelSet,
    features: ProblemFeatures,
    seed: u64,
    /// Sampling batches so far (each draws from its own random streams).
    batches: u64,
    cache: Vec<Primitive>,
    /// Network multiply-adds of every sample drawn so far.
    macs: u64,
    /// Time spent sampling and decoding before the loop (s): reported apart from planning time.
    pub inference_s: f64,
    /// Sampling time per primitive so far (s): how many more the time left can buy.
    seconds_per_primitive: f64,
    /// The network multiply-adds of that sampling: the same, counted (`planner::Work`).
    pub inference_macs: u64,
}

impl DiffusionSource<'_> {
    /// Number of primitives sampled so far.
    pub fn len(&self) -> usize {
        self.cache.len()
    }

    /// True when no sample decoded to a valid primitive.
    pub fn is_empty(&self) -> bool {
        self.cache.is_empty()
    }

    /// Samples about `count` more primitives: each model its fraction, asked for a best-cost
    /// solution with windows spread evenly over rel_loc ∈ [0, 1], in an order where every
    /// prefix of the batch covers what the models propose (dispersion order per length, as the
    /// baseline library) and mixes the lengths by their fractions (to within one primitive per
    /// length). Samples that leave the state bounds are redrawn (a few rounds at most, so a
    /// model that rarely decodes gives fewer primitives rather than a hang).
    fn extend(&mut self, count: usize) {
        let clock = Instant::now();
        let models = self.models;
        let batch = self.batches;
        self.batches += 1;
        let mut order_rng = rng_for(derive_seed(self.seed, &[u64::MAX, batch]), 0);
        // The lengths' models sample at once, one thread each where cores are free (each has its
        // own random streams, so the result does not depend on the threads).
        let features = &self.features;
        let per_length: Vec<(Vec<Primitive>, u64)> = models
            .models
            .par_iter()
            .enumerate()
            .map(|(slot, (length, model, fraction))| {
                let wanted = (fraction * count as f64).round() as usize;
                let mut rng = rng_for(derive_seed(self.seed, &[slot as u64, batch]), 0);
                let mut macs = 0;
                let decoded =
                    models.sample_decoded(model, *length, features, wanted, &mut rng, &mut macs);
                // Ordered like the baseline library (greedy max-min dispersion), so that the
                // first n_i cover the model's support instead of repeating its modes.
                (
                    order_by_dispersion(models.robot.as_ref(), decoded, wanted),
                    macs,
                )
            })
            .collect();
        let mut keyed: Vec<(f64, Primitive)> = Vec::with_capacity(count);
        for (ordered, macs) in per_length {
            self.macs += macs;
            // A stratified key (k + u)/n per length makes every prefix of the sorted batch a mix.
            let n = ordered.len();
            for (k, primitive) in ordered.into_iter().enumerate() {
                let key = (k as f64 + order_rng.random::<f64>()) / n as f64;
                keyed.push((key, primitive));
            }
        }
        keyed.sort_by(|a, b| a.0.total_cmp(&b.0));
        self.cache.extend(keyed.into_iter().map(|(_, p)| p));
        self.seconds_per_primitive = self
            .seconds_per_primitive
            .max(clock.elapsed().as_secs_f64() / count.max(1) as f64);
    }
}

/// Sampling batches per problem at most: a model that decodes too few samples to fill an
/// iteration is not asked again and again.
const MAX_BATCHES: u64 = 16;

impl PrimitiveSource for DiffusionSource<'_> {
    fn primitives(&mut self, _iteration: usize, count: usize, time_left_s: f64) -> Vec<Primitive> {
        let affordable = 0.5 * time_left_s.max(0.0) / self.seconds_per_primitive.max(1e-9);
        let wanted = count
            .saturating_sub(self.cache.len())
            .min(affordable as usize);
        if wanted > 0 && self.batches < MAX_BATCHES {
            self.extend(wanted);
        }
        self.cache[..count.min(self.cache.len())].to_vec()
    }

    fn preparation_s(&self) -> f64 {
        self.inference_s
    }

    fn preparation_work(&self) -> Work {
        Work {
            network_macs: self.inference_macs,
            ..Work::default()
        }
    }
}
