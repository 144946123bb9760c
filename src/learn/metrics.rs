//! A run's record of its training: one metrics row per epoch and length (`metrics.parquet`) and
//! the loss and score curves (`training.svg`).

use std::path::Path;

use serde::{Deserialize, Serialize};

use super::run::State;
use crate::files::write_atomic;
use crate::parquet_io::TableWriter;

/// One line of the metrics table.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Metric {
    /// Epochs done.
    pub epoch: usize,
    /// Primitive length of the model.
    pub length: usize,
    /// Mean training loss of that epoch.
    pub loss: f64,
    /// Planner score of all models after that epoch, where one was taken.
    pub score: Option<f64>,
}

pub(super) fn write_metrics(metrics: &[Metric], path: &Path) -> anyhow::Result<()> {
    TableWriter::new(metrics)
        .u32("epoch", |m| m.epoch as u32)
        .u32("length", |m| m.length as u32)
        .f64("loss", |m| m.loss)
        .opt_f64("score", |m| m.score)
        .write(path)?;
    Ok(())
}

/// The loss of every length and the planner score over the epochs, as SVG.
pub(super) fn plot(state: &State, path: &Path) -> anyhow::Result<()> {
    use plotters::prelude::*;
    let mut svg = String::new();
    {
        let root = SVGBackend::with_string(&mut svg, (900, 700)).into_drawing_area();
        root.fill(&WHITE).map_err(crate::render::plot_error)?;
        let (top, bottom) = root.split_vertically(350);
        let text = crate::render::font_available();
        let last = state
            .metrics
            .iter()
            .map(|m| m.epoch)
            .max()
            .unwrap_or(1)
            .max(1) as f64;
        let losses: Vec<f64> = state.metrics.iter().map(|m| m.loss.max(1e-6)).collect();
        let (lo, hi) = losses
            .iter()
            .fold((f64::INFINITY, 0.0f64), |(a, b), &v| (a.min(v), b.max(v)));
        let mut chart = crate::render::panel(&top, "training loss (ε MSE) per length", text)
            .build_cartesian_2d(0.0..last, (lo.min(hi) * 0.9..hi.max(lo) * 1.1).log_scale())
            .map_err(crate::render::plot_error)?;
        if text {
            chart
                .configure_mesh()
                .x_desc("epoch")
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        let mut lengths: Vec<usize> = state.metrics.iter().map(|m| m.length).collect();
        lengths.sort_unstable();
        lengths.dedup();
        for (i, &length) in lengths.iter().enumerate() {
            let color = Palette99::pick(i).to_rgba();
            let points: Vec<(f64, f64)> = state
                .metrics
                .iter()
                .filter(|m| m.length == length)
                .map(|m| (m.epoch as f64, m.loss.max(1e-6)))
                .collect();
            let series = chart
                .draw_series(LineSeries::new(points, color.stroke_width(2)))
                .map_err(crate::render::plot_error)?;
            if text {
                series
                    .label(format!("L = {length}"))
                    .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], color));
            }
        }
        if text {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        let scores: Vec<(f64, f64)> = state
            .metrics
            .iter()
            .filter_map(|m| m.score.map(|s| (m.epoch as f64, s)))
            .collect();
        let values = scores.iter().map(|p| p.1).chain([state.baseline_score]);
        let (slo, shi) = values.fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
        let mut chart = crate::render::panel(
            &bottom,
            "planner score on the validation set (baseline dashed)",
            text,
        )
        .build_cartesian_2d(0.0..last, (slo - 0.5)..(shi + 0.5))
        .map_err(crate::render::plot_error)?;
        if text {
            chart
                .configure_mesh()
                .x_desc("epoch")
                .draw()
                .map_err(crate::render::plot_error)?;
        }
        chart
            .draw_series(LineSeries::new(scores.clone(), BLUE.stroke_width(2)))
            .map_err(crate::render::plot_error)?;
        chart
            .draw_series(scores.iter().map(|&p| Circle::new(p, 3, BLUE.filled())))
            .map_err(crate::render::plot_error)?;
        chart
            .draw_series(DashedLineSeries::new(
                vec![(0.0, state.baseline_score), (last, state.baseline_score)],
                6,
                4,
                BLACK.stroke_width(1),
            ))
            .map_err(crate::render::plot_error)?;
        root.present().map_err(crate::render::plot_error)?;
    }
    write_atomic(path, svg.as_bytes())?;
    Ok(())
}
