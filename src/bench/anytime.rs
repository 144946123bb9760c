//! The anytime view of a bench (as planner papers plot it): for each arm, the share of trials
//! solved and the median best cost against the wall time a user waits — the model arm's
//! sampling before the loop included — on the random instances with the default setting.

use super::{Arm, Trial};

/// Points on the time axis of the curves.
const GRID_POINTS: usize = 120;

/// The earliest time on the (logarithmic) time axis (s).
const FIRST_TIME_S: f64 = 1e-3;

/// One arm's curves over a time grid.
#[derive(Debug, Clone, PartialEq)]
pub struct AnytimeCurve {
    /// Which arm.
    pub arm: Arm,
    /// The times (s), increasing.
    pub times_s: Vec<f64>,
    /// The share of the arm's trials (%) with an accepted solution by each time.
    pub solved: Vec<f64>,
    /// The median over all the arm's trials of the best cost found by each time, an unsolved
    /// trial counting as infinitely expensive: None while fewer than half are solved.
    pub median_cost: Vec<Option<f64>>,
}

/// Logarithmically spaced times from `FIRST_TIME_S` to `end_s`.
fn time_grid(end_s: f64) -> Vec<f64> {
    let (a, b) = (FIRST_TIME_S.ln(), end_s.max(2.0 * FIRST_TIME_S).ln());
    (0..GRID_POINTS)
        .map(|i| (a + (b - a) * i as f64 / (GRID_POINTS - 1) as f64).exp())
        .collect()
}

/// The best cost `trial` had found by `time_s` of end-to-end wall time, if any.
fn best_cost_by(trial: &Trial, time_s: f64) -> Option<f64> {
    trial
        .solution_times_s
        .iter()
        .zip(&trial.solution_costs)
        .filter(|(t, _)| **t + trial.inference_s <= time_s)
        .map(|(_, c)| *c)
        .reduce(f64::min)
}

/// The median of `values`, infinite ones included (stats::median leaves them out, which here
/// would hide the unsolved trials); None when empty.
fn median_counting_infinite(mut values: Vec<f64>) -> Option<f64> {
    values.sort_by(f64::total_cmp);
    let n = values.len();
    match n {
        0 => None,
        _ if n % 2 == 1 => Some(values[n / 2]),
        _ => Some(0.5 * (values[n / 2 - 1] + values[n / 2])),
    }
}

/// Both arms' curves over the trials of one group, up to `end_s`.
pub fn curves(trials: &[&Trial], end_s: f64) -> Vec<AnytimeCurve> {
    let times_s = time_grid(end_s);
    [Arm::Baseline, Arm::Model]
        .into_iter()
        .filter_map(|arm| {
            let mine: Vec<&Trial> = trials.iter().copied().filter(|t| t.arm == arm).collect();
            if mine.is_empty() {
                return None;
            }
            let (mut solved, mut median_cost) = (Vec::new(), Vec::new());
            for &time in &times_s {
                let costs: Vec<f64> = mine
                    .iter()
                    .map(|t| best_cost_by(t, time).unwrap_or(f64::INFINITY))
                    .collect();
                let found = costs.iter().filter(|c| c.is_finite()).count();
                solved.push(100.0 * found as f64 / mine.len() as f64);
                median_cost.push(median_counting_infinite(costs).filter(|m| m.is_finite()));
            }
            Some(AnytimeCurve {
                arm,
                times_s: times_s.clone(),
                solved,
                median_cost,
            })
        })
        .collect()
}

/// `anytime.svg`: success (%) and median best cost against wall time, one line per arm, for
/// the default setting on the random instances (the canonical ones when there are none);
/// `time_limit_s` is the planner's, the model's sampling extends the axis beyond it.
pub fn anytime_svg(trials: &[Trial], time_limit_s: f64) -> anyhow::Result<String> {
    use plotters::prelude::*;
    let table = if trials.iter().any(|t| t.table == "random") {
        "random"
    } else {
        "canonical"
    };
    let group: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.table == table && t.setting == "default")
        .collect();
    let inference = group.iter().map(|t| t.inference_s).fold(0.0, f64::max);
    let end_s = time_limit_s + inference;
    let curves = curves(&group, end_s);
    let costs = curves.iter().flat_map(|c| c.median_cost.iter().flatten());
    let (lo, hi) = costs.fold((f64::INFINITY, 0.0f64), |(a, b), &c| (a.min(c), b.max(c)));
    let (lo, hi) = if lo <= hi {
        (0.9 * lo, 1.1 * hi.max(lo + 1e-9))
    } else {
        (0.0, 1.0)
    };
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 380)).into_drawing_area();
        root.fill(&WHITE).map_err(crate::render::plot_error)?;
        let text = crate::render::font_available();
        let panels = root.split_evenly((1, 2));
        let x_range = (FIRST_TIME_S..end_s.max(2.0 * FIRST_TIME_S)).log_scale();
        let panel_specs = [
            (
                format!("solved (%), {table} instances"),
                0.0..100.0,
                "solved (%)",
            ),
            (
                format!("median best cost (s), {table} instances"),
                lo..hi,
                "cost (s)",
            ),
        ];
        for (p, (panel, (caption, y_range, y_desc))) in panels.iter().zip(panel_specs).enumerate() {
            let mut chart = crate::render::panel(panel, &caption, text)
                .build_cartesian_2d(x_range.clone(), y_range)
                .map_err(crate::render::plot_error)?;
            if text {
                chart
                    .configure_mesh()
                    .x_desc("wall time, sampling included (s)")
                    .y_desc(y_desc)
                    .draw()
                    .map_err(crate::render::plot_error)?;
            }
            for (i, curve) in curves.iter().enumerate() {
                let color = Palette99::pick(i).to_rgba();
                let points: Vec<(f64, f64)> = if p == 0 {
                    curve
                        .times_s
                        .iter()
                        .copied()
                        .zip(curve.solved.clone())
                        .collect()
                } else {
                    curve
                        .times_s
                        .iter()
                        .zip(&curve.median_cost)
                        .filter_map(|(&t, c)| Some((t, (*c)?)))
                        .collect()
                };
                let series = chart
                    .draw_series(LineSeries::new(points, color.stroke_width(2)))
                    .map_err(crate::render::plot_error)?;
                if text {
                    series.label(curve.arm.name()).legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 20, y)], color.stroke_width(2))
                    });
                }
            }
            if text {
                chart
                    .configure_series_labels()
                    .position(if p == 0 {
                        SeriesLabelPosition::UpperLeft
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()
                    .map_err(crate::render::plot_error)?;
            }
        }
        root.present().map_err(crate::render::plot_error)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(arm: Arm, found: &[(f64, f64)], inference_s: f64) -> Trial {
        super::super::test_trial("0000", arm, found, inference_s)
    }

    #[test]
    fn curves_count_unsolved_trials_and_the_sampling_time() {
        let trials = [
            trial(Arm::Baseline, &[(0.1, 20.0), (1.0, 15.0)], 0.0),
            trial(Arm::Baseline, &[(2.0, 10.0)], 0.0),
            trial(Arm::Baseline, &[], 0.0),
            trial(Arm::Model, &[(0.05, 12.0)], 0.5),
        ];
        let refs: Vec<&Trial> = trials.iter().collect();
        let curves = curves(&refs, 5.0);
        assert_eq!(curves.len(), 2);
        let at = |curve: &AnytimeCurve, time: f64| {
            let i = curve.times_s.iter().rposition(|&t| t <= time).unwrap();
            (curve.solved[i], curve.median_cost[i])
        };
        let baseline = &curves[0];
        // Before any solution: nothing solved, no median.
        assert_eq!(at(baseline, 0.05), (0.0, None));
        // One of three solved: the median is still infinite, so none is drawn.
        assert!((at(baseline, 0.5).0 - 100.0 / 3.0).abs() < 1e-9);
        assert_eq!(at(baseline, 0.5).1, None);
        // Two of three: the median of {15, 10, ∞} is 15.
        let (solved, cost) = at(baseline, 4.0);
        assert!((solved - 200.0 / 3.0).abs() < 1e-9);
        assert_eq!(cost, Some(15.0));
        let model = &curves[1];
        // The model's solution at 0.05 s in the loop comes 0.5 s of sampling later.
        assert_eq!(at(model, 0.5).0, 0.0);
        assert_eq!(at(model, 0.6), (100.0, Some(12.0)));
        assert!((model.times_s.last().unwrap() - 5.0).abs() < 1e-9);
    }

    #[test]
    fn the_plot_is_an_svg_even_without_trials() {
        let svg = anytime_svg(&[], 5.0).unwrap();
        assert!(svg.contains("<svg"));
        let trials = [
            trial(Arm::Baseline, &[(0.1, 20.0)], 0.0),
            trial(Arm::Model, &[(0.05, 12.0)], 0.2),
        ];
        assert!(anytime_svg(&trials, 5.0).unwrap().contains("<svg"));
    }
}
