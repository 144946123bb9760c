//! The trained ε-predictor as plain f32 matrices, for sampling. A sampling batch is small (tens
//! to a few hundred rows) and the chain short, so burn's per-operation cost (a tensor allocated
//! and dispatched per operation) outweighed the arithmetic; here a chain reuses its buffers and
//! the matrix products go straight to nalgebra's gemm (matrixmultiply, as burn's ndarray
//! backend uses too). Training stays on burn: this only reads the weights it learned.

use burn::prelude::*;
use nalgebra::{DMatrix, DVector};

use super::Denoiser;
use super::model::timestep_embedding;

/// One linear layer: y = W x + b, W of `[d_out, d_in]`.
struct Dense {
    weight: DMatrix<f32>,
    bias: DVector<f32>,
}

/// A `Denoiser`'s layers, with ReLU between them as there (none after the last).
pub(super) struct DenseDenoiser {
    layers: Vec<Dense>,
    /// Length of the step embedding.
    time_embedding: usize,
    /// T, which scales the embedded step.
    steps: usize,
}

/// The buffers of one batch's evaluations: the input columns [x_t; embedding(t); condition], one
/// per sample, and each layer's output.
pub(super) struct Evaluation {
    input: DMatrix<f32>,
    outputs: Vec<DMatrix<f32>>,
}

impl DenseDenoiser {
    /// The layers of `model`, copied out of its tensors.
    pub(super) fn of<B: Backend>(model: &Denoiser<B>) -> DenseDenoiser {
        let layers = model
            .layers
            .iter()
            .map(|layer| {
                // burn stores W as [d_in, d_out] row-major: the same values, column-major, are
                // the [d_out, d_in] matrix that multiplies a column.
                let weight = layer.weight.val();
                let [d_in, d_out] = weight.dims();
                let values = |data: TensorData| data.iter::<f32>().collect::<Vec<f32>>();
                let bias = layer.bias.as_ref().map_or_else(
                    || DVector::zeros(d_out),
                    |b| DVector::from_vec(values(b.val().into_data())),
                );
                Dense {
                    weight: DMatrix::from_vec(d_out, d_in, values(weight.into_data())),
                    bias,
                }
            })
            .collect();
        DenseDenoiser {
            layers,
            time_embedding: model.time_embedding,
            steps: model.steps,
        }
    }

    /// Number of weights and biases: the multiply-adds of evaluating one sample, about.
    pub(super) fn num_params(&self) -> usize {
        self.layers
            .iter()
            .map(|l| l.weight.len() + l.bias.len())
            .sum()
    }

    /// Buffers for evaluating `n` samples under fixed `condition`s (normalized, column-major
    /// `[condition_dim, n]`, as `as_slice` of a column per sample).
    pub(super) fn evaluation(&self, condition: &[f32], n: usize) -> Evaluation {
        let input_dim = self.layers.first().map_or(0, |l| l.weight.ncols());
        let condition_dim = condition.len() / n.max(1);
        let mut input = DMatrix::zeros(input_dim, n);
        let first_condition_row = input_dim - condition_dim;
        for (k, column) in condition.chunks(condition_dim.max(1)).enumerate().take(n) {
            input
                .view_mut((first_condition_row, k), (condition_dim, 1))
                .copy_from_slice(column);
        }
        let outputs = self
            .layers
            .iter()
            .map(|l| DMatrix::zeros(l.weight.nrows(), n))
            .collect();
        Evaluation { input, outputs }
    }

    /// ε̂ at step `t` (0-based, the same for the whole batch) for the samples `x_t` (column-major
    /// `[sample_dim, n]`), into `eval`'s last output.
    pub(super) fn forward<'e>(&self, x_t: &[f32], t: usize, eval: &'e mut Evaluation) -> &'e [f32] {
        let n = eval.input.ncols();
        let sample_dim = x_t.len() / n.max(1);
        let embedding = timestep_embedding(&[t], self.steps, self.time_embedding);
        for (k, x) in x_t.chunks(sample_dim.max(1)).enumerate().take(n) {
            let mut column = eval.input.column_mut(k);
            column.rows_mut(0, sample_dim).copy_from_slice(x);
            column
                .rows_mut(sample_dim, self.time_embedding)
                .copy_from_slice(&embedding);
        }
        let last = self.layers.len() - 1;
        for (i, layer) in self.layers.iter().enumerate() {
            let (done, rest) = eval.outputs.split_at_mut(i);
            let input = done.last().unwrap_or(&eval.input);
            let output = &mut rest[0];
            output.gemm(1.0, &layer.weight, input, 0.0);
            for mut column in output.column_iter_mut() {
                column += &layer.bias;
                if i < last {
                    column.apply(|v| *v = v.max(0.0));
                }
            }
        }
        eval.outputs[last].as_slice()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::diffusion::{DenoiserConfig, InferenceBackend};

    #[test]
    fn equals_the_burn_network() {
        let device = Default::default();
        for (condition_dim, depth) in [(0, 2), (3, 2), (3, 0)] {
            let config = DenoiserConfig {
                hidden: 16,
                depth,
                ..DenoiserConfig::new(4, condition_dim)
            };
            let model = config.init::<InferenceBackend>(&device);
            let dense = DenseDenoiser::of(&model);
            assert_eq!(dense.num_params(), model.num_params());
            let values = |len: usize, phase: f32| -> Vec<f32> {
                (0..len).map(|i| (i as f32 * 0.37 + phase).sin()).collect()
            };
            let n = 5;
            let (x, condition) = (values(n * 4, 0.1), values(n * condition_dim, 0.7));
            let tensor = |data: &[f32], cols: usize| {
                Tensor::<InferenceBackend, 2>::from_data(
                    TensorData::new(data.to_vec(), [n, cols]),
                    &device,
                )
            };
            let mut eval = dense.evaluation(&condition, n);
            for t in [0, 7, 29] {
                let burn: Vec<f32> = model
                    .forward(tensor(&x, 4), &[t; 5], tensor(&condition, condition_dim))
                    .into_data()
                    .iter::<f32>()
                    .collect();
                let plain = dense.forward(&x, t, &mut eval);
                for (a, b) in burn.iter().zip(plain) {
                    assert!(
                        (a - b).abs() < 1e-5,
                        "condition_dim {condition_dim}, depth {depth}, t {t}: {a} vs {b}"
                    );
                }
            }
        }
    }
}
