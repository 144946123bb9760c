//! Noise schedules: the variances β_t of the forward (noising) process and the products ᾱ_t that
//! give x_t in closed form (paper eq. 4–5).

use serde::{Deserialize, Serialize};

/// How the noise variances β_t grow over the T steps.
#[derive(Serialize, Deserialize, Clone, Copy, Debug, Default, PartialEq, Eq)]
#[serde(rename_all = "lowercase")]
pub enum ScheduleKind {
    /// β linear in t (Ho et al. 2020), from 1e-4 to 0.02 for T = 1000 and scaled by 1000/T so that
    /// a short chain (T = 10–50) still ends in noise.
    Linear,
    /// ᾱ_t = f(t)/f(0), f(t) = cos²((t/T + s)/(1 + s) · π/2), s = 0.008 (Nichol & Dhariwal 2021):
    /// gentler at both ends than linear, and ᾱ_T ≈ 0.
    #[default]
    Cosine,
}

/// The largest β (both kinds): β_t = 1 would wipe x completely and make 1/√α_t infinite in sampling.
const MAX_BETA: f64 = 0.999;
/// The offset s of the cosine schedule, which keeps β_1 from being vanishingly small.
const COSINE_OFFSET: f64 = 0.008;
/// ᾱ_T below this counts as "reaches noise": x_T is then (almost) independent of x_0, as sampling
/// from N(0, I) assumes.
const NOISE_THRESHOLD: f64 = 0.05;

/// A noise schedule with T steps.
///
/// Convention: the arrays are indexed by a 0-based `t` ∈ 0..T, and index `t` is the paper's step
/// t + 1: `betas[t]` = β_{t+1}, `alphas[t]` = α_{t+1} = 1 − β_{t+1} and
/// `alpha_bars[t]` = ᾱ_{t+1} = Π_{s ≤ t} alphas[s], so `alpha_bars[T − 1]` is ᾱ_T and index 0 is the
/// least noisy step (x_0, the data, has no index).
#[derive(Clone, Debug, PartialEq)]
pub struct Schedule {
    /// β per step, in (0, 1).
    pub betas: Vec<f64>,
    /// α = 1 − β per step.
    pub alphas: Vec<f64>,
    /// ᾱ per step: the cumulative products of `alphas`, strictly decreasing.
    pub alpha_bars: Vec<f64>,
}

impl Schedule {
    /// The schedule of `kind` with `steps` (T) steps; `steps = 0` gives empty arrays.
    pub fn new(kind: ScheduleKind, steps: usize) -> Self {
        let betas: Vec<f64> = match kind {
            ScheduleKind::Linear => {
                let scale = 1000.0 / steps as f64;
                let (first, last) = (1e-4 * scale, 0.02 * scale);
                (0..steps)
                    .map(|t| {
                        let frac = if steps > 1 {
                            t as f64 / (steps - 1) as f64
                        } else {
                            0.0
                        };
                        (first + frac * (last - first)).min(MAX_BETA)
                    })
                    .collect()
            }
            ScheduleKind::Cosine => {
                let f = |t: usize| {
                    let phase = (t as f64 / steps as f64 + COSINE_OFFSET) / (1.0 + COSINE_OFFSET);
                    (phase * std::f64::consts::FRAC_PI_2).cos().powi(2)
                };
                (1..=steps)
                    .map(|t| (1.0 - f(t) / f(t - 1)).min(MAX_BETA))
                    .collect()
            }
        };
        let alphas: Vec<f64> = betas.iter().map(|b| 1.0 - b).collect();
        let alpha_bars = alphas
            .iter()
            .scan(1.0, |prod, a| {
                *prod *= a;
                Some(*prod)
            })
            .collect();
        Schedule {
            betas,
            alphas,
            alpha_bars,
        }
    }

    /// The number of steps T.
    pub fn steps(&self) -> usize {
        self.betas.len()
    }

    /// ᾱ_T: how much of x_0 survives in x_T (1 for an empty schedule).
    pub fn final_alpha_bar(&self) -> f64 {
        self.alpha_bars.last().copied().unwrap_or(1.0)
    }

    /// Whether x_T is close enough to pure noise (ᾱ_T < 0.05) for sampling from N(0, I) to be
    /// sound; callers warn when it is not (e.g. a linear schedule with very few steps).
    pub fn reaches_noise(&self) -> bool {
        self.final_alpha_bar() < NOISE_THRESHOLD
    }

    /// The forward process in closed form (paper eq. 5): x = √ᾱ_t x_0 + √(1 − ᾱ_t) ε, with `t` the
    /// 0-based index of the convention above. `x0` and `eps` have the same length.
    ///
    /// Panics if `t >= self.steps()`.
    pub fn noise(&self, x0: &[f32], t: usize, eps: &[f32]) -> Vec<f32> {
        debug_assert_eq!(x0.len(), eps.len());
        let (signal, noise) = (self.alpha_bars[t].sqrt(), (1.0 - self.alpha_bars[t]).sqrt());
        x0.iter()
            .zip(eps)
            .map(|(&x, &e)| (signal * f64::from(x) + noise * f64::from(e)) as f32)
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const KINDS: [ScheduleKind; 2] = [ScheduleKind::Linear, ScheduleKind::Cosine];

    #[test]
    fn betas_in_unit_interval_and_alpha_bar_strictly_decreasing() {
        for kind in KINDS {
            for steps in [1, 2, 5, 10, 20, 30, 50, 100, 1000] {
                let s = Schedule::new(kind, steps);
                assert_eq!(s.steps(), steps);
                assert_eq!(s.alphas.len(), steps);
                assert_eq!(s.alpha_bars.len(), steps);
                for (i, &b) in s.betas.iter().enumerate() {
                    assert!(b > 0.0 && b < 1.0, "{kind:?} T={steps}: beta[{i}] = {b}");
                    assert_eq!(s.alphas[i], 1.0 - b);
                }
                assert!(s.alpha_bars[0] < 1.0);
                for w in s.alpha_bars.windows(2) {
                    assert!(w[1] < w[0], "{kind:?} T={steps}: {} !< {}", w[1], w[0]);
                }
            }
        }
    }

    #[test]
    fn alpha_bar_is_the_cumulative_product() {
        for kind in KINDS {
            let s = Schedule::new(kind, 30);
            let mut prod = 1.0;
            for t in 0..30 {
                prod *= 1.0 - s.betas[t];
                assert!((s.alpha_bars[t] - prod).abs() < 1e-15);
            }
        }
    }

    #[test]
    fn cosine_ends_in_noise() {
        for steps in 10..=50 {
            let s = Schedule::new(ScheduleKind::Cosine, steps);
            assert!(
                s.final_alpha_bar() < 1e-3,
                "T={steps}: {}",
                s.final_alpha_bar()
            );
            assert!(s.reaches_noise());
        }
        assert!(Schedule::new(ScheduleKind::Cosine, 1000).final_alpha_bar() < 1e-3);
    }

    #[test]
    fn linear_reaches_noise_from_ten_steps() {
        for steps in (10..=50).chain([100, 1000]) {
            let s = Schedule::new(ScheduleKind::Linear, steps);
            assert!(s.reaches_noise(), "T={steps}: {}", s.final_alpha_bar());
        }
        // The 1000-step schedule is the one of Ho et al.
        let ho = Schedule::new(ScheduleKind::Linear, 1000);
        assert!((ho.betas[0] - 1e-4).abs() < 1e-12 && (ho.betas[999] - 0.02).abs() < 1e-12);
        // A single step does not reach noise: the caller's warning is needed.
        assert!(!Schedule::new(ScheduleKind::Linear, 1).reaches_noise());
        assert!(!Schedule::new(ScheduleKind::Cosine, 0).reaches_noise());
    }

    #[test]
    fn noise_matches_the_closed_form() {
        let s = Schedule::new(ScheduleKind::Cosine, 20);
        let x0 = [1.5f32, -0.25, 3.0];
        let eps = [0.3f32, -1.2, 0.0];
        for t in [0, 7, 19] {
            let x = s.noise(&x0, t, &eps);
            let ab = s.alpha_bars[t];
            for i in 0..3 {
                let want = ab.sqrt() * x0[i] as f64 + (1.0 - ab).sqrt() * eps[i] as f64;
                assert!((x[i] as f64 - want).abs() < 1e-6, "t={t} i={i}");
            }
        }
        // The last step is (almost) pure noise, the first (almost) the data.
        let last = s.noise(&x0, 19, &eps);
        assert!(last.iter().zip(&eps).all(|(a, b)| (a - b).abs() < 0.02));
        let first = s.noise(&x0, 0, &eps);
        assert!(first.iter().zip(&x0).all(|(a, b)| (a - b).abs() < 0.15));
    }

    #[test]
    fn kind_serializes_lowercase() {
        assert_eq!(
            serde_json::to_string(&ScheduleKind::Cosine).ok().as_deref(),
            Some("\"cosine\"")
        );
        let linear: Result<ScheduleKind, _> = serde_json::from_str("\"linear\"");
        assert_eq!(linear.ok(), Some(ScheduleKind::Linear));
        assert!(serde_json::from_str::<ScheduleKind>("\"Linear\"").is_err());
    }
}
