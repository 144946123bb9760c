//! Pictures of a problem and, optionally, a trajectory: obstacles, map bounds, start and goal
//! poses, the path and the robot's footprint along it (car and trailer), as SVG or PNG; and the
//! font, panel and error plumbing that the other plots (training, anytime, tune) share.

use std::path::Path;
use std::sync::OnceLock;

use plotters::coord::Shift;
use plotters::prelude::*;

use anyhow::Context;

use crate::files::write_atomic;
use crate::problem::Problem;
use crate::robot::{BoxPart, MAX_PARTS};

/// Fonts tried, in order, for the caption and axis labels (plotters measures text with them).
const FONT_PATHS: &[&str] = &[
    "/usr/share/fonts/truetype/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/TTF/DejaVuSans.ttf",
    "/usr/share/fonts/dejavu/DejaVuSans.ttf",
    "/usr/share/fonts/truetype/liberation/LiberationSans-Regular.ttf",
    "/Library/Fonts/Arial.ttf",
];

/// Registers a system font once; false when none is found (the picture then has no text).
pub(crate) fn font_available() -> bool {
    static AVAILABLE: OnceLock<bool> = OnceLock::new();
    *AVAILABLE.get_or_init(|| {
        FONT_PATHS.iter().any(|path| {
            std::fs::read(path).ok().is_some_and(|bytes| {
                let bytes: &'static [u8] = Box::leak(bytes.into_boxed_slice());
                plotters::style::register_font("sans-serif", FontStyle::Normal, bytes).is_ok()
            })
        })
    })
}

/// A chart builder for one panel of a plot (training curves, anytime curves, tune scores), with
/// its title and room for the axis labels when a font is available (`text`).
pub(crate) fn panel<'a, 'b, DB: DrawingBackend>(
    area: &'a DrawingArea<DB, plotters::coord::Shift>,
    title: &str,
    text: bool,
) -> ChartBuilder<'a, 'b, DB> {
    let mut chart = ChartBuilder::on(area);
    chart.margin(15);
    if text {
        chart
            .caption(title, ("sans-serif", 16))
            .x_label_area_size(35)
            .y_label_area_size(50);
    }
    chart
}

/// A trajectory to draw over the problem.
pub struct Overlay<'a> {
    /// States x₀..x_K.
    pub states: &'a [Vec<f64>],
    /// Text for the caption, e.g. the cost.
    pub label: String,
}

/// Renders `problem` (and `overlay`, if given) to `out`; the format follows the extension
/// (`.svg` or `.png`). `width` is the image width in pixels.
pub fn render(
    problem: &Problem,
    overlay: Option<&Overlay>,
    out: &Path,
    width: u32,
) -> anyhow::Result<()> {
    let env = &problem.environment();
    let aspect = (env.max[1] - env.min[1]) / (env.max[0] - env.min[0]);
    let height = ((width as f64 - 60.0) * aspect + 90.0)
        .round()
        .clamp(100.0, 8000.0) as u32;
    let extension = out
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    match extension.as_str() {
        "svg" => {
            let mut svg = String::new();
            {
                let root = SVGBackend::with_string(&mut svg, (width, height)).into_drawing_area();
                draw(problem, overlay, &root, font_available())?;
                root.present()?;
            }
            write_atomic(out, svg.as_bytes())?;
        }
        "png" => {
            // The PNG encoder writes to a path: a temp file beside `out`, renamed when complete
            // and removed when drawing fails.
            if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
                std::fs::create_dir_all(dir).with_context(|| {
                    format!("--out: cannot create the folder {}", dir.display())
                })?;
            }
            let tmp = out.with_file_name(format!(
                ".{}.tmp{}.png",
                out.file_stem()
                    .map(|s| s.to_string_lossy().into_owned())
                    .unwrap_or_default(),
                std::process::id()
            ));
            let drawn = (|| -> anyhow::Result<()> {
                let root = BitMapBackend::new(&tmp, (width, height)).into_drawing_area();
                draw(problem, overlay, &root, font_available())?;
                root.present()?;
                Ok(())
            })();
            if let Err(e) = drawn {
                let _ = std::fs::remove_file(&tmp);
                return Err(e.context(format!("cannot write {}", out.display())));
            }
            std::fs::rename(&tmp, out)
                .with_context(|| format!("cannot write {}", out.display()))?;
        }
        other => anyhow::bail!(
            "{}: unsupported image format '{other}' (use .svg or .png)",
            out.display()
        ),
    }
    Ok(())
}

fn corners(part: &BoxPart) -> Vec<(f64, f64)> {
    let (s, c) = part.angle.sin_cos();
    let [hx, hy] = part.half_extents;
    [
        (-1.0, -1.0),
        (1.0, -1.0),
        (1.0, 1.0),
        (-1.0, 1.0),
        (-1.0, -1.0),
    ]
    .iter()
    .map(|(a, b)| {
        let (lx, ly) = (a * hx, b * hy);
        (
            part.center[0] + c * lx - s * ly,
            part.center[1] + s * lx + c * ly,
        )
    })
    .collect()
}

fn draw<DB: DrawingBackend>(
    problem: &Problem,
    overlay: Option<&Overlay>,
    root: &DrawingArea<DB, Shift>,
    with_text: bool,
) -> anyhow::Result<()>
where
    DB::ErrorType: 'static,
{
    let env = &problem.environment();
    let robot = problem.robot.as_ref();
    root.fill(&WHITE).map_err(plot_error)?;
    let mut builder = ChartBuilder::on(root);
    builder.margin(15);
    if with_text {
        let name = problem
            .name
            .clone()
            .unwrap_or_else(|| "problem".to_string());
        let label = overlay
            .map(|o| format!(" — {}", o.label))
            .unwrap_or_default();
        builder
            .caption(
                format!("{name} ({}){label}", robot.name()),
                ("sans-serif", 18),
            )
            .x_label_area_size(30)
            .y_label_area_size(40);
    }
    let mut chart = builder
        .build_cartesian_2d(env.min[0]..env.max[0], env.min[1]..env.max[1])
        .map_err(plot_error)?;
    if with_text {
        chart
            .configure_mesh()
            .light_line_style(WHITE)
            .bold_line_style(RGBColor(235, 235, 235))
            .x_desc("x [m]")
            .y_desc("y [m]")
            .draw()
            .map_err(plot_error)?;
    }

    for o in &env.obstacles {
        let lo = (o.center[0] - 0.5 * o.size[0], o.center[1] - 0.5 * o.size[1]);
        let hi = (o.center[0] + 0.5 * o.size[0], o.center[1] + 0.5 * o.size[1]);
        chart
            .draw_series(std::iter::once(Rectangle::new(
                [lo, hi],
                RGBColor(90, 90, 90).filled(),
            )))
            .map_err(plot_error)?;
    }
    let bounds = [
        (env.min[0], env.min[1]),
        (env.max[0], env.min[1]),
        (env.max[0], env.max[1]),
        (env.min[0], env.max[1]),
        (env.min[0], env.min[1]),
    ];
    chart
        .draw_series(std::iter::once(PathElement::new(
            bounds.to_vec(),
            BLACK.stroke_width(2),
        )))
        .map_err(plot_error)?;

    let body = RGBColor(30, 90, 200);
    let start = RGBColor(0, 150, 60).stroke_width(3);
    let goal = RGBColor(210, 30, 30).stroke_width(3);
    let trailer = RGBColor(230, 120, 20);
    let mut parts = [BoxPart::default(); MAX_PARTS];
    let n = robot.num_parts();
    let mut footprint =
        |x: &[f64], style: ShapeStyle, trailer: ShapeStyle| -> Vec<PathElement<(f64, f64)>> {
            robot.collision_parts(x, &mut parts[..n]);
            let mut elements: Vec<PathElement<(f64, f64)>> = parts[..n]
                .iter()
                .enumerate()
                .map(|(i, p)| PathElement::new(corners(p), if i == 0 { style } else { trailer }))
                .collect();
            if n > 1 {
                let hitch = vec![(x[0], x[1]), (parts[1].center[0], parts[1].center[1])];
                elements.push(PathElement::new(hitch, trailer));
            }
            let heading = (x[0] + 0.3 * x[2].cos(), x[1] + 0.3 * x[2].sin());
            elements.push(PathElement::new(vec![(x[0], x[1]), heading], style));
            elements
        };

    if let Some(overlay) = overlay {
        let path: Vec<(f64, f64)> = overlay.states.iter().map(|x| (x[0], x[1])).collect();
        chart
            .draw_series(std::iter::once(PathElement::new(
                path,
                body.stroke_width(2),
            )))
            .map_err(plot_error)?;
        let stride = (overlay.states.len() / 40).max(1);
        for x in overlay.states.iter().step_by(stride) {
            chart
                .draw_series(footprint(
                    x,
                    body.mix(0.35).stroke_width(1),
                    trailer.mix(0.35).stroke_width(1),
                ))
                .map_err(plot_error)?;
        }
    }
    chart
        .draw_series(footprint(&problem.start, start, start))
        .map_err(plot_error)?;
    chart
        .draw_series(footprint(&problem.goal, goal, goal))
        .map_err(plot_error)?;
    Ok(())
}

/// A plotters drawing error as an anyhow error.
pub(crate) fn plot_error<E: std::error::Error + Send + Sync + 'static>(
    e: DrawingAreaErrorKind<E>,
) -> anyhow::Error {
    anyhow::anyhow!("drawing failed: {e}")
}
