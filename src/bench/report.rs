//! The bench's tables and plots: success per arm, durations and costs with their spread, and the
//! paper's regret r_x = 100·(x − x̃_baseline)/x̃_baseline per instance (§VI).

use std::collections::BTreeMap;

use super::{Arm, BenchConfig, Trial};
use crate::stats::{Spread, median_interval, medians_by_key, rank_correlation};

/// The machine a bench ran on, for the report.
#[derive(Debug, Clone, PartialEq)]
pub struct Machine {
    /// CPU model name.
    pub cpu: String,
    /// Logical cores.
    pub cores: usize,
    /// Trials run at a time.
    pub jobs: usize,
}

impl Machine {
    /// This machine, with `jobs` trials at a time.
    pub fn this(jobs: usize) -> Machine {
        let cpu = std::fs::read_to_string("/proc/cpuinfo")
            .ok()
            .and_then(|text| {
                text.lines()
                    .find(|l| l.starts_with("model name"))
                    .and_then(|l| l.split_once(':'))
                    .map(|(_, v)| v.trim().to_string())
            })
            .unwrap_or_else(|| std::env::consts::ARCH.to_string());
        Machine {
            cpu,
            cores: std::thread::available_parallelism().map_or(1, usize::from),
            jobs,
        }
    }
}

/// One row of a bench table: both arms on a group of trials (a setting on the random instances,
/// or one canonical instance).
#[derive(Debug, Clone, PartialEq)]
pub struct Summary {
    /// `random` or `canonical`.
    pub table: String,
    /// The row's label: the setting (random) or the instance (canonical).
    pub label: String,
    /// Trials per arm.
    pub trials: usize,
    /// Success rate (%) of the baseline and the model.
    pub success: [f64; 2],
    /// Time to the first solution (s) of the solved trials, per arm: the planning loop only (the
    /// paper's d).
    pub duration: [Option<Spread>; 2],
    /// The same with the model's sampling added (what a user waits for; the baseline has none).
    pub duration_with_sampling: [Option<Spread>; 2],
    /// Best cost (s) of the solved trials, per arm.
    pub best_cost: [Option<Spread>; 2],
    /// The model's regret (%) in duration, first cost, best cost, and duration with sampling.
    pub regret: [Option<Spread>; 4],
    /// Per instance, the first-cost regret (%) that a model trial would have if its first
    /// solution were the cheapest solution any trial of the row found there (either arm, at any
    /// time): how low r_c first can go on these instances, as far as this bench can tell. Where
    /// the baseline's first solution is already near the cheapest, no model can win much.
    pub first_cost_floor: Option<Spread>,
    /// Inference time of the model arm (s).
    pub inference: Option<Spread>,
    /// Time to the first solution in work units (s, `planner::Work`) of the solved trials, per
    /// arm: the planning loop only, the same on any machine under any load.
    pub duration_work: [Option<Spread>; 2],
    /// The model's regret (%) in work units: duration, and duration with sampling.
    pub work_regret: [Option<Spread>; 2],
    /// 95 % intervals of the median regrets (`regret`, then `work_regret`), resampling the
    /// row's instances: how far each median could move on other instances drawn alike.
    pub regret_interval: [Option<(f64, f64)>; 6],
}

/// A trial's value of one metric (None when it has no solution).
type Metric = fn(&Trial) -> Option<f64>;

/// The metrics regret is taken of: duration (the planning loop, as the paper), first cost, best
/// cost, and duration with the sampling before the loop (end to end).
const METRICS: [(&str, Metric); 4] = [
    ("duration", |t| t.duration_s),
    ("first cost", |t| t.first_cost),
    ("best cost", |t| t.best_cost),
    ("duration + sampling", Trial::duration_with_sampling_s),
];

/// The same durations in work units: the load-independent regrets that compare runs taken
/// under different loads.
const WORK_METRICS: [Metric; 2] = [|t| t.duration_work_s, Trial::duration_work_with_sampling_s];

/// The model's regrets (%) in `metric` over `trials` (one group: a table and setting): for each
/// solved model trial, 100·(x − m)/m with m the median of the solved baseline trials on the
/// same instance. Trials without a solution, or on an instance the baseline never solved, have
/// none (paper §VI); they count in the success rates instead.
pub fn regrets(trials: &[&Trial], metric: Metric) -> Vec<f64> {
    instance_regrets(trials, metric)
        .into_iter()
        .map(|(_, r)| r)
        .collect()
}

/// `regrets`, each with its instance.
fn instance_regrets<'a>(trials: &[&'a Trial], metric: Metric) -> Vec<(&'a str, f64)> {
    let baseline = baseline_medians(trials, metric);
    trials
        .iter()
        .filter(|t| t.arm == Arm::Model && t.solved)
        .filter_map(|t| {
            let m = *baseline.get(t.instance.as_str())?;
            Some((t.instance.as_str(), 100.0 * (metric(t)? - m) / m.max(1e-12)))
        })
        .collect()
}

/// The median of `metric` over the solved baseline trials, per instance: what regrets are
/// taken against.
fn baseline_medians<'a>(trials: &[&'a Trial], metric: Metric) -> BTreeMap<&'a str, f64> {
    medians_by_key(
        trials
            .iter()
            .filter(|b| b.arm == Arm::Baseline && b.solved)
            .filter_map(|b| Some((b.instance.as_str(), metric(b)?))),
    )
}

/// `Summary::first_cost_floor` of `trials` (one group).
fn first_cost_floor(trials: &[&Trial]) -> Option<Spread> {
    let baseline_first = baseline_medians(trials, |t| t.first_cost);
    let mut cheapest: BTreeMap<&str, f64> = BTreeMap::new();
    let solved = trials.iter().filter(|t| t.solved);
    for (instance, cost) in solved.filter_map(|t| Some((t.instance.as_str(), t.best_cost?))) {
        let c = cheapest.entry(instance).or_insert(cost);
        *c = c.min(cost);
    }
    let floors: Vec<f64> = baseline_first
        .iter()
        .filter_map(|(instance, m)| Some(100.0 * (cheapest.get(instance)? - m) / m.max(1e-12)))
        .collect();
    Spread::of(&floors)
}

/// Bootstrap resamples behind a regret interval, and their fixed seed (the same trials give the
/// same report).
const INTERVAL_RESAMPLES: usize = 2000;
const INTERVAL_SEED: u64 = 0x0064_7265_6772_6574;

/// The spread of the model's regrets in `metric` over `trials`, and the 95 % interval of their
/// median, resampling instances (`stats::median_interval`).
fn regret_spread(trials: &[&Trial], metric: Metric) -> (Option<Spread>, Option<(f64, f64)>) {
    let pairs = instance_regrets(trials, metric);
    let values: Vec<f64> = pairs.iter().map(|&(_, r)| r).collect();
    let mut by_instance: BTreeMap<&str, Vec<f64>> = BTreeMap::new();
    for (instance, r) in pairs {
        by_instance.entry(instance).or_default().push(r);
    }
    let groups: Vec<Vec<f64>> = by_instance.into_values().collect();
    (
        Spread::of(&values),
        median_interval(&groups, INTERVAL_RESAMPLES, INTERVAL_SEED),
    )
}

fn summary(table: &str, label: &str, group: &[&Trial]) -> Summary {
    let arm = |a: Arm| group.iter().filter(move |t| t.arm == a);
    let per_arm = |f: Metric| {
        [Arm::Baseline, Arm::Model]
            .map(|a| Spread::of(&arm(a).filter_map(|t| f(t)).collect::<Vec<_>>()))
    };
    let regret = METRICS.map(|(_, f)| regret_spread(group, f));
    let work_regret = WORK_METRICS.map(|f| regret_spread(group, f));
    let success = [Arm::Baseline, Arm::Model].map(|a| {
        let n = arm(a).count();
        100.0 * arm(a).filter(|t| t.solved).count() as f64 / n.max(1) as f64
    });
    Summary {
        table: table.to_string(),
        label: label.to_string(),
        trials: arm(Arm::Baseline).count(),
        success,
        duration: per_arm(|t| t.duration_s),
        duration_with_sampling: per_arm(Trial::duration_with_sampling_s),
        best_cost: per_arm(|t| t.best_cost),
        regret: regret.map(|(s, _)| s),
        first_cost_floor: first_cost_floor(group),
        inference: Spread::of(&arm(Arm::Model).map(|t| t.inference_s).collect::<Vec<_>>()),
        duration_work: per_arm(|t| t.duration_work_s),
        work_regret: work_regret.map(|(s, _)| s),
        regret_interval: [
            regret[0].1,
            regret[1].1,
            regret[2].1,
            regret[3].1,
            work_regret[0].1,
            work_regret[1].1,
        ],
    }
}

/// The rows of the bench tables: each setting on the random instances (pooled over instances),
/// then each canonical instance, in the order the trials list them.
pub fn summarize(trials: &[Trial]) -> Vec<Summary> {
    let mut keys: Vec<(&str, &str)> = Vec::new();
    for t in trials {
        let key = if t.table == "random" {
            (t.table.as_str(), t.setting.as_str())
        } else {
            (t.table.as_str(), t.instance.as_str())
        };
        if !keys.contains(&key) {
            keys.push(key);
        }
    }
    keys.iter()
        .map(|&(table, label)| {
            let group: Vec<&Trial> = trials
                .iter()
                .filter(|t| {
                    t.table == table
                        && if table == "random" {
                            t.setting == label
                        } else {
                            t.instance == label
                        }
                })
                .collect();
            summary(table, label, &group)
        })
        .collect()
}

/// `median [q1, q3]` with `digits` decimals, or `—`.
fn spread(s: &Option<Spread>, digits: usize) -> String {
    match s {
        Some(s) => format!(
            "{:.digits$} [{:.digits$}, {:.digits$}]",
            s.median, s.q1, s.q3
        ),
        None => "—".into(),
    }
}

/// One column of a bench table: its header and a row's cell.
type Column = (&'static str, fn(&Summary) -> String);

/// The main table's columns: success, durations and best costs of both arms, the regrets (and how
/// low the first-cost regret could go).
const MAIN_COLUMNS: [Column; 12] = [
    ("p_B (%)", |r| format!("{:.1}", r.success[0])),
    ("p_M (%)", |r| format!("{:.1}", r.success[1])),
    ("d_B (s)", |r| spread(&r.duration[0], 2)),
    ("d_M (s)", |r| spread(&r.duration[1], 2)),
    ("d_M + sampling (s)", |r| {
        spread(&r.duration_with_sampling[1], 2)
    }),
    ("c_best B (s)", |r| spread(&r.best_cost[0], 1)),
    ("c_best M (s)", |r| spread(&r.best_cost[1], 1)),
    ("r_d (%)", |r| spread(&r.regret[0], 1)),
    ("r_d + sampling (%)", |r| spread(&r.regret[3], 1)),
    ("r_c first (%)", |r| spread(&r.regret[1], 1)),
    ("r_c first floor (%)", |r| spread(&r.first_cost_floor, 1)),
    ("r_c best (%)", |r| spread(&r.regret[2], 1)),
];

/// The load-independent companion: the durations and their regrets in work units.
const WORK_COLUMNS: [Column; 4] = [
    ("d_B work (s)", |r| spread(&r.duration_work[0], 2)),
    ("d_M work (s)", |r| spread(&r.duration_work[1], 2)),
    ("r_d work (%)", |r| spread(&r.work_regret[0], 1)),
    ("r_d work + sampling (%)", |r| spread(&r.work_regret[1], 1)),
];

/// The median regrets with their 95 % intervals over instances (`Summary::regret_interval`).
const INTERVAL_COLUMNS: [Column; 6] = [
    ("r_d (%)", |r| interval(&r.regret[0], r.regret_interval[0])),
    ("r_d + sampling (%)", |r| {
        interval(&r.regret[3], r.regret_interval[3])
    }),
    ("r_c first (%)", |r| {
        interval(&r.regret[1], r.regret_interval[1])
    }),
    ("r_c best (%)", |r| {
        interval(&r.regret[2], r.regret_interval[2])
    }),
    ("r_d work (%)", |r| {
        interval(&r.work_regret[0], r.regret_interval[4])
    }),
    ("r_d work + sampling (%)", |r| {
        interval(&r.work_regret[1], r.regret_interval[5])
    }),
];

/// A median and its interval as a cell: `median (low to high)`, or `—` without either.
fn interval(s: &Option<Spread>, bounds: Option<(f64, f64)>) -> String {
    match (s, bounds) {
        (Some(s), Some((low, high))) => format!("{:.1} ({low:.1} to {high:.1})", s.median),
        _ => "—".to_string(),
    }
}

/// A Markdown table of `columns`, one row per summary, labelled in the column `first`.
fn columns_table(rows: &[&Summary], first: &str, columns: &[Column]) -> String {
    let headers: Vec<&str> = columns.iter().map(|(header, _)| *header).collect();
    let mut out = format!(
        "| {first} | {} |\n|---|{}\n",
        headers.join(" | "),
        "---|".repeat(columns.len())
    );
    for r in rows {
        let cells: Vec<String> = columns.iter().map(|(_, cell)| cell(r)).collect();
        out.push_str(&format!("| {} | {} |\n", r.label, cells.join(" | ")));
    }
    out
}

/// A bench table: one row per summary, labelled in the column `first`.
pub(super) fn table(rows: &[&Summary], first: &str) -> String {
    columns_table(rows, first, &MAIN_COLUMNS)
}

/// The same rows' durations and duration regrets in work units.
pub(super) fn work_table(rows: &[&Summary], first: &str) -> String {
    columns_table(rows, first, &WORK_COLUMNS)
}

/// What the median-regret intervals mean, above their table.
pub(super) const INTERVAL_NOTE: &str = "Each cell: the median regret and its 95 % interval, the 2.5 % and 97.5 % quantiles of the medians of 2000 bootstrap resamples of the row's instances, each instance's trials kept together (a canonical row, one instance, resamples its trials). It says how far the median could move on other instances drawn alike: two runs whose intervals overlap widely are not told apart by these instances, and a target outside a row's interval is met or missed beyond their spread.\n\n";

/// The same rows' median regrets with their 95 % intervals.
pub(super) fn interval_table(rows: &[&Summary], first: &str) -> String {
    columns_table(rows, first, &INTERVAL_COLUMNS)
}

/// `report.md`: how the bench was run, where, and its tables.
pub fn markdown(
    config: &BenchConfig,
    summaries: &[Summary],
    trials: &[Trial],
    machine: &Machine,
) -> String {
    let p = &config.planner;
    let budget = p.max_iterations.map_or_else(
        || "no iteration budget".to_string(),
        |n| format!("at most {n} iterations"),
    );
    let inference = Spread::of(
        &trials
            .iter()
            .filter(|t| t.arm == Arm::Model)
            .map(|t| t.inference_s)
            .collect::<Vec<_>>(),
    );
    let rejected: usize = trials.iter().map(|t| t.rejected).sum();
    let mut out = format!(
        "# Bench `{}`: {} — baseline vs the models of `{}`\n\n",
        config.name,
        config.robot,
        config.model.display()
    );
    out.push_str(&format!(
        "Taken {} on {} ({} logical cores), {} trials at a time; dbtrain {}.\n\n",
        utc_now(),
        machine.cpu,
        machine.cores,
        machine.jobs,
        env!("CARGO_PKG_VERSION")
    ));
    out.push_str(&format!(
        "Planner: time limit {} s, {budget}, n₀ = {}, δ₀ = {} (sweeps change one of them), optimizer {} (at most {} s per call). Baseline: {} rollout primitives, drawn afresh for each trial index (trial t uses the same draw on every instance and setting). Model: primitives sampled for each problem and trial before the loop (inference {} s per trial: not counted in d, the paper's duration; counted in d + sampling, what a user waits for). Both arms use the same planner seed in each trial. A trial counts as solved only when `check` accepts its solution ({} reported solutions were rejected); failed trials count in p and have no d or cost. Regret r_x = 100·(x − x̃_B)/x̃_B against the baseline's median on the same instance (paper §VI); model trials on an instance the baseline never solved have none. Cells: median [25 %, 75 %].\n\n",
        p.time_limit_s,
        p.primitives,
        p.delta,
        p.trajopt.method.name(),
        p.trajopt.time_limit_s,
        config.library_size,
        spread(&inference, 3),
        rejected
    ));
    if summaries.iter().any(|s| s.table == "random") {
        out.push_str(&format!(
            "## Random instances ({} instances × {} trials per arm and setting)\n\n",
            config.instances, config.trials
        ));
        out.push_str(&random_table(summaries));
        out.push('\n');
    }
    let canonical: Vec<&Summary> = summaries
        .iter()
        .filter(|s| s.table == "canonical")
        .collect();
    if !canonical.is_empty() {
        out.push_str(&format!(
            "## Canonical instances ({} trials per arm, default setting)\n\n",
            config.trials
        ));
        out.push_str(&table(&canonical, "instance"));
        out.push('\n');
    }
    if !summaries.is_empty() {
        out.push_str("## The same durations in work units\n\n");
        out.push_str(&work_units_line(trials));
        let rows: Vec<&Summary> = summaries.iter().collect();
        out.push_str(&work_table(
            &rows,
            "setting (random) or instance (canonical)",
        ));
        out.push_str("\n## How sure the median regrets are\n\n");
        out.push_str(INTERVAL_NOTE);
        out.push_str(&interval_table(
            &rows,
            "setting (random) or instance (canonical)",
        ));
        out.push('\n');
    }
    let per_instance = random_instances(trials);
    if !per_instance.is_empty() {
        out.push_str(&format!(
            "## Random instances one by one ({} trials per arm, default setting)\n\n",
            config.trials
        ));
        out.push_str(&table(&per_instance.iter().collect::<Vec<_>>(), "instance"));
    }
    out
}

/// How well the load-independent duration (work units, `planner::Work`) orders the solved
/// trials as their wall-time duration does.
fn work_units_line(trials: &[Trial]) -> String {
    let correlation = |wall: fn(&Trial) -> Option<f64>, work: fn(&Trial) -> Option<f64>| {
        let (a, b): (Vec<f64>, Vec<f64>) = trials
            .iter()
            .filter_map(|t| Some((wall(t)?, work(t)?)))
            .unzip();
        rank_correlation(&a, &b).map(|r| (r, a.len()))
    };
    let loop_only = correlation(|t| t.duration_s, |t| t.duration_work_s);
    let end_to_end = correlation(
        Trial::duration_with_sampling_s,
        Trial::duration_work_with_sampling_s,
    );
    match (loop_only, end_to_end) {
        (Some((r, n)), Some((r_all, _))) => format!(
            "Durations in work units (`duration_work_s` and `inference_work_s` in results.parquet: the planner's and the networks' counted work, weighted by seconds calibrated on the CI machine kind) against wall time over the {n} solved trials: rank correlation {r:.3} for d, {r_all:.3} for d + sampling.\n\n"
        ),
        _ => String::new(),
    }
}

/// The main table: both arms on the random instances, one row per setting (pooled over the
/// instances); empty when the bench has no random instances.
pub fn random_table(summaries: &[Summary]) -> String {
    let random: Vec<&Summary> = summaries.iter().filter(|s| s.table == "random").collect();
    if random.is_empty() {
        return String::new();
    }
    table(&random, "setting")
}

/// One row per random instance with the default setting: where the arms differ.
pub fn random_instances(trials: &[Trial]) -> Vec<Summary> {
    let default: Vec<&Trial> = trials
        .iter()
        .filter(|t| t.table == "random" && t.setting == "default")
        .collect();
    let mut names: Vec<&str> = default.iter().map(|t| t.instance.as_str()).collect();
    names.dedup();
    names.sort_unstable();
    names.dedup();
    names
        .iter()
        .map(|&name| {
            let group: Vec<&Trial> = default
                .iter()
                .copied()
                .filter(|t| t.instance == name)
                .collect();
            summary("random", name, &group)
        })
        .collect()
}

/// `regret.svg`: box plots (quartile box, median line, whiskers at min and max) of the model's
/// regrets in duration, first cost, best cost and duration with sampling with the default
/// setting, one panel per table.
pub fn regret_svg(trials: &[Trial]) -> anyhow::Result<String> {
    use plotters::prelude::*;
    let tables: Vec<&str> = ["random", "canonical"]
        .into_iter()
        .filter(|table| trials.iter().any(|t| t.table == *table))
        .collect();
    let boxes: Vec<Vec<Option<Spread>>> = tables
        .iter()
        .map(|table| {
            let group: Vec<&Trial> = trials
                .iter()
                .filter(|t| t.table == *table && t.setting == "default")
                .collect();
            METRICS
                .iter()
                .map(|(_, f)| Spread::of(&regrets(&group, *f)))
                .collect()
        })
        .collect();
    let (lo, hi) = boxes
        .iter()
        .flatten()
        .flatten()
        .fold((-10.0f64, 10.0f64), |(a, b), s| {
            (a.min(s.min), b.max(s.max))
        });
    let margin = 0.05 * (hi - lo);
    let mut svg = String::new();
    {
        let width = 420 * tables.len().max(1) as u32;
        let root = SVGBackend::with_string(&mut svg, (width, 400)).into_drawing_area();
        root.fill(&WHITE).map_err(crate::render::plot_error)?;
        let text = crate::render::font_available();
        let panels = root.split_evenly((1, tables.len().max(1)));
        for ((panel, table), spreads) in panels.iter().zip(&tables).zip(&boxes) {
            let mut builder = ChartBuilder::on(panel);
            builder.margin(15);
            if text {
                builder
                    .caption(
                        format!("model regret (%), {table} instances"),
                        ("sans-serif", 16),
                    )
                    .x_label_area_size(30)
                    .y_label_area_size(50);
            }
            let mut chart = builder
                .build_cartesian_2d(
                    -0.5f64..(METRICS.len() as f64 - 0.5),
                    (lo - margin)..(hi + margin),
                )
                .map_err(crate::render::plot_error)?;
            if text {
                chart
                    .configure_mesh()
                    .disable_x_mesh()
                    .x_labels(METRICS.len())
                    .x_label_formatter(&|x| {
                        let i = x.round() as usize;
                        METRICS
                            .get(i)
                            .map_or(String::new(), |(name, _)| (*name).to_string())
                    })
                    .draw()
                    .map_err(crate::render::plot_error)?;
            }
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![(-0.5, 0.0), (METRICS.len() as f64 - 0.5, 0.0)],
                    BLACK.mix(0.5),
                )))
                .map_err(crate::render::plot_error)?;
            for (i, s) in spreads.iter().enumerate() {
                let Some(s) = s else { continue };
                let x = i as f64;
                let color = Palette99::pick(i).to_rgba();
                chart
                    .draw_series([
                        Rectangle::new(
                            [(x - 0.25, s.q1), (x + 0.25, s.q3)],
                            color.mix(0.3).filled(),
                        ),
                        Rectangle::new([(x - 0.25, s.q1), (x + 0.25, s.q3)], color.stroke_width(2)),
                    ])
                    .map_err(crate::render::plot_error)?;
                chart
                    .draw_series([
                        PathElement::new(
                            vec![(x - 0.25, s.median), (x + 0.25, s.median)],
                            BLACK.stroke_width(2),
                        ),
                        PathElement::new(vec![(x, s.q3), (x, s.max)], color.stroke_width(1)),
                        PathElement::new(vec![(x, s.q1), (x, s.min)], color.stroke_width(1)),
                        PathElement::new(
                            vec![(x - 0.1, s.max), (x + 0.1, s.max)],
                            color.stroke_width(1),
                        ),
                        PathElement::new(
                            vec![(x - 0.1, s.min), (x + 0.1, s.min)],
                            color.stroke_width(1),
                        ),
                    ])
                    .map_err(crate::render::plot_error)?;
            }
        }
        root.present().map_err(crate::render::plot_error)?;
    }
    Ok(svg)
}

/// The current UTC time as `YYYY-MM-DD HH:MM UTC`.
fn utc_now() -> String {
    let secs = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    utc_time(secs as i64)
}

/// `secs` since 1970-01-01 UTC as `YYYY-MM-DD HH:MM UTC` (the seconds past the epoch where
/// they lie beyond chrono's range of dates, about 262,000 years either side).
fn utc_time(secs: i64) -> String {
    chrono::DateTime::from_timestamp_secs(secs).map_or_else(
        || format!("{secs} s after 1970-01-01 00:00 UTC"),
        |time| time.format("%Y-%m-%d %H:%M UTC").to_string(),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    fn trial(instance: &str, arm: Arm, duration: Option<f64>, cost: f64) -> Trial {
        let found: Vec<(f64, f64)> = duration.map(|d| (d, cost)).into_iter().collect();
        let inference_s = if arm == Arm::Model { 0.1 } else { 0.0 };
        super::super::test_trial(instance, arm, &found, inference_s)
    }

    #[test]
    fn regret_is_against_the_baselines_median_on_the_same_instance() {
        let trials = [
            trial("a", Arm::Baseline, Some(1.0), 10.0),
            trial("a", Arm::Baseline, Some(3.0), 10.0),
            trial("a", Arm::Baseline, None, 0.0),
            trial("a", Arm::Model, Some(1.0), 5.0),
            trial("a", Arm::Model, None, 0.0),
            trial("b", Arm::Baseline, Some(4.0), 8.0),
            trial("b", Arm::Model, Some(6.0), 8.0),
            // The baseline never solved c: its model trial has no regret.
            trial("c", Arm::Baseline, None, 0.0),
            trial("c", Arm::Model, Some(1.0), 1.0),
        ];
        let group: Vec<&Trial> = trials.iter().collect();
        // a: median 2 → (1 − 2)/2 = −50 %; b: (6 − 4)/4 = +50 %.
        assert_eq!(regrets(&group, |t| t.duration_s), vec![-50.0, 50.0]);
        assert_eq!(regrets(&group, |t| t.best_cost), vec![-50.0, 0.0]);
        // End to end, the model's 0.1 s of sampling counts: a (1.1 − 2)/2, b (6.1 − 4)/4.
        let end_to_end = regrets(&group, Trial::duration_with_sampling_s);
        assert_eq!(end_to_end.len(), 2);
        for (got, want) in end_to_end.iter().zip([-45.0, 52.5]) {
            assert!((got - want).abs() < 1e-9, "{got} vs {want}");
        }
        let rows = summarize(&trials);
        assert_eq!(rows.len(), 1);
        let row = &rows[0];
        assert_eq!(row.trials, 5);
        // Failed trials count in the success rate: 3 of 5 baseline trials, 3 of 4 model trials.
        assert_eq!(row.success, [60.0, 75.0]);
        assert_eq!(row.regret[0].map(|s| s.median), Some(0.0));
    }

    #[test]
    fn the_first_cost_floor_is_the_cheapest_solution_against_the_baselines_first() {
        let found = |first: f64, later: f64| [(1.0, first), (2.0, later)];
        let trials = [
            // a: the baseline's first solutions 10 and 12 (median 11), the cheapest solution
            // any trial found 8.8 (a baseline's later one): (8.8 − 11)/11 = −20 %.
            super::super::test_trial("a", Arm::Baseline, &found(10.0, 8.8), 0.0),
            super::super::test_trial("a", Arm::Baseline, &found(12.0, 11.0), 0.0),
            super::super::test_trial("a", Arm::Model, &found(10.0, 9.0), 0.1),
            // b: the model's later solution is the cheapest: (7 − 8)/8 = −12.5 %.
            super::super::test_trial("b", Arm::Baseline, &found(8.0, 8.0), 0.0),
            super::super::test_trial("b", Arm::Model, &found(9.0, 7.0), 0.1),
            // c: never solved by the baseline, so no floor.
            trial("c", Arm::Baseline, None, 0.0),
            trial("c", Arm::Model, Some(1.0), 1.0),
        ];
        let group: Vec<&Trial> = trials.iter().collect();
        let floor = first_cost_floor(&group).unwrap();
        assert_eq!(floor.count, 2);
        assert!((floor.min + 20.0).abs() < 1e-9 && (floor.max + 12.5).abs() < 1e-9);
        assert!(table(&[&summarize(&trials)[0]], "setting").contains(" | -16.2 [-18.1, -14.4] | "));
    }

    #[test]
    fn work_unit_regrets_use_the_counted_work() {
        let mut trials = [
            trial("a", Arm::Baseline, Some(1.0), 10.0),
            trial("a", Arm::Model, Some(1.0), 10.0),
        ];
        // Wall times equal, counted work halved, its sampling a tenth of the baseline's work.
        trials[0].duration_work_s = Some(2.0);
        trials[1].duration_work_s = Some(1.0);
        trials[1].inference_work_s = 0.2;
        let row = &summarize(&trials)[0];
        assert_eq!(row.regret[0].map(|s| s.median), Some(0.0));
        assert_eq!(row.work_regret[0].map(|s| s.median), Some(-50.0));
        let with_sampling = row.work_regret[1].map(|s| s.median).unwrap();
        assert!((with_sampling + 40.0).abs() < 1e-9, "{with_sampling}");
        assert_eq!(row.duration_work[0].map(|s| s.median), Some(2.0));
        let main = table(&[row], "setting");
        assert!(
            main.starts_with("| setting | p_B (%) | p_M (%) | d_B (s) | d_M (s) | d_M + sampling (s) | c_best B (s) | c_best M (s) | r_d (%) | r_d + sampling (%) | r_c first (%) | r_c first floor (%) | r_c best (%) |\n|---|---|---|---|---|---|---|---|---|---|---|---|---|\n| default | 100.0 | 100.0 | 1.00 [1.00, 1.00] |"),
            "{main}"
        );
        let text = work_table(&[row], "setting");
        assert!(
            text.contains("| default | 2.00 [2.00, 2.00] | 1.00 [1.00, 1.00] | -50.0"),
            "{text}"
        );
    }

    #[test]
    fn regret_intervals_resample_the_rows_instances() {
        // Two instances, the model halving one's duration and matching the other's.
        let mut trials = Vec::new();
        for (instance, model) in [("a", 1.0), ("b", 2.0)] {
            for _ in 0..3 {
                trials.push(trial(instance, Arm::Baseline, Some(2.0), 10.0));
                trials.push(trial(instance, Arm::Model, Some(model), 10.0));
            }
        }
        let row = &summarize(&trials)[0];
        // Pooled, the median regret is −25 %; a resample of the two instances is a, b or both.
        assert_eq!(row.regret[0].map(|s| s.median), Some(-25.0));
        assert_eq!(row.regret_interval[0], Some((-50.0, 0.0)));
        // Costs are the same in both arms: no doubt about a zero regret.
        assert_eq!(row.regret_interval[1], Some((0.0, 0.0)));
        let text = interval_table(&[row], "setting");
        assert!(
            text.contains("| default | -25.0 (-50.0 to 0.0) |"),
            "{text}"
        );
        // Without a solved model trial there is neither a median nor an interval.
        let unsolved = [
            trial("a", Arm::Baseline, Some(2.0), 10.0),
            trial("a", Arm::Model, None, 0.0),
        ];
        let row = &summarize(&unsolved)[0];
        assert_eq!(row.regret_interval, [None; 6]);
        assert!(interval_table(&[row], "setting").contains("| default | — |"));
    }

    #[test]
    fn canonical_instances_get_a_row_each() {
        let mut trials = vec![trial("r", Arm::Baseline, Some(1.0), 1.0)];
        for name in ["bugtrap_0", "kink_0"] {
            let mut t = trial(name, Arm::Model, Some(1.0), 1.0);
            t.table = "canonical".into();
            trials.push(t);
        }
        let labels: Vec<String> = summarize(&trials).into_iter().map(|s| s.label).collect();
        assert_eq!(labels, ["default", "bugtrap_0", "kink_0"]);
        let rows: Vec<String> = random_instances(&trials)
            .into_iter()
            .map(|s| s.label)
            .collect();
        assert_eq!(rows, ["r"], "canonical instances are not random ones");
    }

    #[test]
    fn the_plot_is_svg() {
        let trials = [
            trial("a", Arm::Baseline, Some(2.0), 10.0),
            trial("a", Arm::Model, Some(1.0), 5.0),
        ];
        let svg = regret_svg(&trials).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("<rect"), "{svg}");
    }

    #[test]
    fn dates_are_civil() {
        assert_eq!(utc_time(0), "1970-01-01 00:00 UTC");
        assert_eq!(utc_time(951_825_900), "2000-02-29 12:05 UTC");
        assert_eq!(utc_time(1_797_291_600), "2026-12-14 23:40 UTC");
    }
}
