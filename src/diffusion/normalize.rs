//! Z-score normalization per column, so that samples and conditions enter the network with zero
//! mean and unit variance whatever their units, plus the range of each column; the statistics
//! travel in the checkpoint.

use serde::{Deserialize, Serialize};

/// The smallest standard deviation used: a constant column (std 0) maps to 0 instead of NaN.
const MIN_STD: f32 = 1e-6;

/// Per-column statistics of the rows it was fitted on: `apply` maps a row to (x − mean) / std,
/// `invert` back; `min` / `max` bound what sampling may produce (see `Ddpm::sample`).
#[derive(Serialize, Deserialize, Clone, Debug, PartialEq)]
pub struct Normalizer {
    /// Column means.
    pub mean: Vec<f32>,
    /// Column standard deviations (population), at least 1e-6.
    pub std: Vec<f32>,
    /// Column minima.
    pub min: Vec<f32>,
    /// Column maxima.
    pub max: Vec<f32>,
}

impl Normalizer {
    /// The statistics of `rows`, which all have the same length (the first row's; no rows give a
    /// zero-column normalizer). Accumulates in f64.
    pub fn fit(rows: &[Vec<f32>]) -> Self {
        let dim = rows.first().map_or(0, Vec::len);
        let n = rows.len().max(1) as f64;
        let mut mean = vec![0.0f64; dim];
        for row in rows {
            for (m, &x) in mean.iter_mut().zip(row) {
                *m += f64::from(x);
            }
        }
        mean.iter_mut().for_each(|m| *m /= n);
        let mut var = vec![0.0f64; dim];
        let (mut min, mut max) = (vec![f32::INFINITY; dim], vec![f32::NEG_INFINITY; dim]);
        for row in rows {
            for (j, &x) in row.iter().enumerate().take(dim) {
                var[j] += (f64::from(x) - mean[j]).powi(2);
                min[j] = min[j].min(x);
                max[j] = max[j].max(x);
            }
        }
        Normalizer {
            min,
            max,
            mean: mean.iter().map(|&m| m as f32).collect(),
            std: var
                .iter()
                .map(|&v| ((v / n).sqrt() as f32).max(MIN_STD))
                .collect(),
        }
    }

    /// The number of columns.
    pub fn dim(&self) -> usize {
        self.mean.len()
    }

    /// (x − mean) / std per column.
    pub fn apply(&self, row: &[f32]) -> Vec<f32> {
        row.iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&x, (&m, &s))| (x - m) / s)
            .collect()
    }

    /// x · std + mean per column: the inverse of `apply`.
    pub fn invert(&self, row: &[f32]) -> Vec<f32> {
        row.iter()
            .zip(self.mean.iter().zip(&self.std))
            .map(|(&x, (&m, &s))| x * s + m)
            .collect()
    }

    /// Why these statistics cannot be used for `dim` columns (wrong lengths, a value not finite,
    /// std not positive, min > max), if they cannot: checks a normalizer read from a file.
    pub fn problem(&self, dim: usize) -> Option<String> {
        let columns = [
            ("mean", &self.mean),
            ("std", &self.std),
            ("min", &self.min),
            ("max", &self.max),
        ];
        for (name, values) in columns {
            if values.len() != dim {
                return Some(format!(
                    "{} values of {name} for {dim} columns",
                    values.len()
                ));
            }
            if let Some(i) = values.iter().position(|v| !v.is_finite()) {
                return Some(format!("{name}[{i}] is {}", values[i]));
            }
        }
        if let Some(i) = self.std.iter().position(|&s| s <= 0.0) {
            return Some(format!("std[{i}] is {}", self.std[i]));
        }
        if let Some(i) = (0..dim).find(|&i| self.min[i] > self.max[i]) {
            return Some(format!(
                "min[{i}] {} > max[{i}] {}",
                self.min[i], self.max[i]
            ));
        }
        None
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fit_apply_invert() {
        let rows = vec![
            vec![1.0, 10.0, 5.0],
            vec![3.0, 30.0, 5.0],
            vec![5.0, 20.0, 5.0],
        ];
        let n = Normalizer::fit(&rows);
        assert_eq!(n.dim(), 3);
        assert!((n.mean[0] - 3.0).abs() < 1e-6 && (n.mean[1] - 20.0).abs() < 1e-6);
        assert!((n.std[0] - (8.0f32 / 3.0).sqrt()).abs() < 1e-6);
        assert_eq!(n.min, [1.0, 10.0, 5.0]);
        assert_eq!(n.max, [5.0, 30.0, 5.0]);
        // The constant column works: std floored, values map to 0 and back.
        assert_eq!(n.std[2], MIN_STD);
        let z: Vec<Vec<f32>> = rows.iter().map(|r| n.apply(r)).collect();
        for j in 0..2 {
            let mean: f32 = z.iter().map(|r| r[j]).sum::<f32>() / 3.0;
            let var: f32 = z.iter().map(|r| r[j] * r[j]).sum::<f32>() / 3.0;
            assert!(mean.abs() < 1e-6 && (var - 1.0).abs() < 1e-5);
        }
        assert!(z.iter().all(|r| r[2] == 0.0));
        for (r, zr) in rows.iter().zip(&z) {
            let back = n.invert(zr);
            assert!(r.iter().zip(&back).all(|(a, b)| (a - b).abs() < 1e-5));
        }
        assert_eq!(n.problem(3), None);
        assert!(n.problem(2).is_some());
    }

    #[test]
    fn empty_and_serde() {
        let n = Normalizer::fit(&[]);
        assert_eq!(n.dim(), 0);
        assert!(n.apply(&[]).is_empty());
        let n = Normalizer::fit(&[vec![1.0, 2.0], vec![2.0, 4.0]]);
        let json = serde_json::to_string(&n).ok();
        let back: Option<Normalizer> = json.and_then(|j| serde_json::from_str(&j).ok());
        assert_eq!(back, Some(n));
        let good = Normalizer::fit(&[vec![1.0]]);
        assert_eq!(good.problem(1), None);
        let bad = [
            Normalizer {
                std: vec![0.0],
                ..good.clone()
            },
            Normalizer {
                mean: vec![f32::NAN],
                ..good.clone()
            },
            Normalizer {
                min: vec![2.0],
                ..good.clone()
            },
            Normalizer {
                max: vec![],
                ..good.clone()
            },
        ];
        assert!(bad.iter().all(|n| n.problem(1).is_some()));
    }
}
