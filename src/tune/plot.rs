//! `scores.svg`: each trial's score against the epochs it was trained for, one line per trial
//! through the rungs it reached, the winner drawn thick and the baseline dashed.

use plotters::prelude::*;

use super::RungResult;
use crate::render::{font_available, panel, plot_error};

/// The plot of `results` (failed trainings left out), as SVG.
pub fn scores_svg(
    results: &[RungResult],
    trials: usize,
    best: usize,
    baseline: Option<f64>,
) -> anyhow::Result<String> {
    let scored: Vec<(usize, f64, f64)> = results
        .iter()
        .filter_map(|r| r.score.map(|s| (r.trial, r.epochs as f64, s)))
        .collect();
    let values = scored.iter().map(|p| p.2).chain(baseline);
    let (lo, hi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
        (a.min(v), b.max(v))
    });
    let (lo, hi) = if lo <= hi { (lo, hi) } else { (0.0, 10.0) };
    let last = scored.iter().map(|p| p.1).fold(1.0, f64::max);
    let first = scored.iter().map(|p| p.1).fold(last, f64::min);
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 450)).into_drawing_area();
        root.fill(&WHITE).map_err(plot_error)?;
        let text = font_available();
        let mut chart = panel(
            &root,
            "planner score per trial and epochs (winner thick, baseline dashed)",
            text,
        )
        .build_cartesian_2d(
            ((first / 1.2)..(last * 1.2)).log_scale(),
            (lo - 0.5)..(hi + 0.5),
        )
        .map_err(plot_error)?;
        if text {
            chart
                .configure_mesh()
                .x_desc("epochs")
                .y_desc("score")
                .draw()
                .map_err(plot_error)?;
        }
        for trial in 0..trials {
            let points: Vec<(f64, f64)> = scored
                .iter()
                .filter(|p| p.0 == trial)
                .map(|p| (p.1, p.2))
                .collect();
            let color = Palette99::pick(trial).to_rgba();
            let width = if trial == best { 4 } else { 1 };
            chart
                .draw_series(LineSeries::new(points.clone(), color.stroke_width(width)))
                .map_err(plot_error)?;
            chart
                .draw_series(points.iter().map(|&p| Circle::new(p, 3, color.filled())))
                .map_err(plot_error)?;
        }
        if let Some(b) = baseline {
            chart
                .draw_series(DashedLineSeries::new(
                    vec![(first / 1.2, b), (last * 1.2, b)],
                    6,
                    4,
                    BLACK.stroke_width(1),
                ))
                .map_err(plot_error)?;
        }
        root.present().map_err(plot_error)?;
    }
    Ok(svg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_scored_trial_is_drawn() {
        let r = |trial, epochs, score| RungResult {
            rung: 0,
            trial,
            epochs,
            score,
            wall_s: 0.0,
        };
        let results = [r(0, 10, Some(7.5)), r(1, 10, None), r(0, 30, Some(8.2))];
        let svg = scores_svg(&results, 2, 0, Some(8.0)).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<circle"), "{svg}");
        assert_eq!(
            svg.matches("<circle").count(),
            2,
            "the failed one is left out"
        );
    }
}
