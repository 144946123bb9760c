//! Progress of long commands: a live bar on a terminal, and a plain line every minute when
//! stderr is a file, so that the log of a batch job (a Slurm array, a Kubernetes Job) shows how
//! far it is and when it will end.
//!
//! Library code writes its notes and warnings through [`line`], [`note`] and [`warn`] rather
//! than `eprintln!`: a line printed while a bar is drawn on the terminal would be torn by the
//! bar's next redraw, so these clear the live bars, print, and draw them again.

use std::fmt::Display;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Duration;

use indicatif::{ProgressBar, ProgressStyle, WeakProgressBar};

/// The bars drawn on the terminal, as handed out by [`bar`]; dropped ones are pruned.
static LIVE: Mutex<Vec<WeakProgressBar>> = Mutex::new(Vec::new());

/// How often a log line is written when stderr is not a terminal.
const LOG_EVERY: Duration = Duration::from_secs(60);

/// A progress bar over `len` steps drawn with the indicatif `template`; hidden when not
/// `enabled`. When enabled but stderr is not a terminal, the bar is hidden and a background
/// thread writes its prefix, position, message and ETA to stderr every minute until the bar
/// is finished or dropped.
pub fn bar(len: u64, enabled: bool, template: &str) -> ProgressBar {
    let terminal = std::io::stderr().is_terminal();
    let bar = if enabled && terminal {
        ProgressBar::new(len)
    } else {
        ProgressBar::hidden()
    };
    bar.set_length(len);
    bar.set_style(
        ProgressStyle::with_template(template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    if enabled && terminal {
        let mut live = LIVE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        live.retain(|weak| weak.upgrade().is_some());
        live.push(bar.downgrade());
    }
    if enabled && !terminal {
        spawn_logger(&bar);
    }
    bar
}

/// Writes `text` as one line on stderr, above the progress bars being drawn (each is cleared
/// while the line is written and drawn again after it); plain `eprintln!` when none is.
pub fn line(text: impl Display) {
    let bars: Vec<ProgressBar> = {
        let mut live = LIVE.lock().unwrap_or_else(|poisoned| poisoned.into_inner());
        live.retain(|weak| weak.upgrade().is_some());
        live.iter()
            .filter_map(WeakProgressBar::upgrade)
            .filter(|bar| !bar.is_finished())
            .collect()
    };
    suspended(&bars, || eprintln!("{text}"));
}

/// [`line`] with `note: ` before `text`: something the user may want to know, nothing wrong.
pub fn note(text: impl Display) {
    line(format_args!("note: {text}"));
}

/// [`line`] with `warning: ` before `text`: the job goes on, but not as the user would expect.
pub fn warn(text: impl Display) {
    line(format_args!("warning: {text}"));
}

/// Runs `f` with every bar of `bars` cleared from the terminal.
fn suspended(bars: &[ProgressBar], f: impl FnOnce()) {
    match bars.split_first() {
        Some((first, rest)) => first.suspend(|| suspended(rest, f)),
        None => f(),
    }
}

/// Writes a line about `bar` to stderr every `LOG_EVERY` while it lives and is not finished.
fn spawn_logger(bar: &ProgressBar) {
    let weak = bar.downgrade();
    let spawned = std::thread::Builder::new()
        .name("progress-log".into())
        .spawn(move || {
            let tick = Duration::from_secs(1);
            let mut waited = Duration::ZERO;
            loop {
                std::thread::sleep(tick);
                waited += tick;
                let Some(bar) = weak.upgrade() else { return };
                if bar.is_finished() {
                    return;
                }
                if waited >= LOG_EVERY {
                    waited = Duration::ZERO;
                    line(log_line(&bar));
                }
            }
        });
    // Without the thread the job still runs, only without log lines.
    if let Err(error) = spawned {
        note(format_args!("no progress log lines ({error})"));
    }
}

/// `prefix pos/len (pct%) message, elapsed …, ETA …` for a log file.
fn log_line(bar: &ProgressBar) -> String {
    let (pos, len) = (bar.position(), bar.length().unwrap_or(0));
    let percent = if len > 0 {
        100.0 * pos as f64 / len as f64
    } else {
        0.0
    };
    let mut line = String::new();
    let prefix = bar.prefix();
    if !prefix.is_empty() {
        line.push_str(&prefix);
        line.push(' ');
    }
    line.push_str(&format!("{pos}/{len} ({percent:.0}%)"));
    let message = bar.message();
    if !message.is_empty() {
        line.push_str(&format!(" {message}"));
    }
    // The ETA from the average rate so far: steps can be minutes apart (training blocks), where
    // a recent-rate estimate is meaningless.
    let elapsed = bar.elapsed();
    let eta = if pos > 0 && len >= pos {
        minutes(elapsed.mul_f64((len - pos) as f64 / pos as f64))
    } else {
        "?".to_string()
    };
    line.push_str(&format!(", elapsed {}, ETA {eta}", minutes(elapsed)));
    line
}

/// A duration as `1h02m`, `3m05s` or `12s`.
fn minutes(d: Duration) -> String {
    let s = d.as_secs();
    match s {
        0..=59 => format!("{s}s"),
        60..=3599 => format!("{}m{:02}s", s / 60, s % 60),
        _ => format!("{}h{:02}m", s / 3600, (s % 3600) / 60),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn durations_read_naturally() {
        assert_eq!(minutes(Duration::from_secs(12)), "12s");
        assert_eq!(minutes(Duration::from_secs(185)), "3m05s");
        assert_eq!(minutes(Duration::from_secs(3720)), "1h02m");
    }

    #[test]
    fn log_line_names_the_job_its_position_and_message() {
        let bar = bar(200, false, "{pos}");
        bar.set_prefix("dataset u1");
        bar.set_position(50);
        bar.set_message("solved 48/50");
        let line = log_line(&bar);
        assert!(
            line.starts_with("dataset u1 50/200 (25%) solved 48/50, elapsed "),
            "{line}"
        );
        // A quarter done at once: three times the (near zero) elapsed time to go.
        assert!(line.ends_with("ETA 0s"), "{line}");
        let fresh = super::bar(10, false, "{pos}");
        assert!(log_line(&fresh).ends_with("ETA ?"), "no rate yet");
    }
}
