//! Progress reporting: indicatif bars on a terminal, plain periodic lines
//! otherwise, nothing with `--quiet`. Counted per item (part or recording).

use indicatif::{ProgressBar, ProgressStyle};
use std::io::IsTerminal;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::Mutex;
use std::time::{Duration, Instant};

/// How progress is shown.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// Bars (stderr is a terminal).
    Bars,
    /// A line every few seconds.
    Lines,
    /// Nothing.
    Quiet,
}

impl Mode {
    /// Bars on a terminal, lines otherwise, unless quiet.
    pub fn detect(quiet: bool) -> Self {
        if quiet {
            Mode::Quiet
        } else if std::io::stderr().is_terminal() {
            Mode::Bars
        } else {
            Mode::Lines
        }
    }
}

/// Progress of one stage.
pub struct StageProgress {
    mode: Mode,
    label: String,
    total: u64,
    done: AtomicU64,
    bar: Option<ProgressBar>,
    started: Instant,
    last_line: Mutex<Instant>,
}

const LINE_EVERY: Duration = Duration::from_secs(5);

impl StageProgress {
    /// Starts reporting a stage of `total` items.
    pub fn start(mode: Mode, stage: &str, total: u64) -> Self {
        let bar = (mode == Mode::Bars).then(|| {
            let bar = ProgressBar::new(total);
            bar.set_style(
                ProgressStyle::with_template("{prefix:>12} [{bar:30}] {pos}/{len} {per_sec} eta {eta}")
                    .expect("valid template")
                    .progress_chars("=> "),
            );
            bar.set_prefix(stage.to_string());
            bar
        });
        Self {
            mode,
            label: stage.to_string(),
            total,
            done: AtomicU64::new(0),
            bar,
            started: Instant::now(),
            last_line: Mutex::new(Instant::now()),
        }
    }

    /// One more item done.
    pub fn inc(&self) {
        let done = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        if let Some(bar) = &self.bar {
            bar.inc(1);
        } else if self.mode == Mode::Lines {
            let mut last = self.last_line.lock().expect("progress lock");
            if last.elapsed() >= LINE_EVERY {
                *last = Instant::now();
                let rate = done as f64 / self.started.elapsed().as_secs_f64().max(1e-9);
                eprintln!("[{}] {done}/{} items, {rate:.1}/s", self.label, self.total);
            }
        }
    }

    /// Ends the stage with a summary line.
    pub fn finish(self, summary: &str) {
        if let Some(bar) = self.bar {
            bar.finish_and_clear();
        }
        if self.mode != Mode::Quiet {
            eprintln!(
                "[{}] {summary} in {:.2} s",
                self.label,
                self.started.elapsed().as_secs_f64()
            );
        }
    }
}
