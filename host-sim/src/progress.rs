//! Progress of long batch work (sweeps, reproduction, campaigns): a bar on a terminal,
//! otherwise one stderr line per 10 %.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// A progress reporter over `total` items called `unit` ("runs", "cases"); shareable across
/// worker threads.
pub struct Progress {
    bar: ProgressBar,
    label: String,
    unit: &'static str,
    total: usize,
    done: AtomicUsize,
    tty: bool,
}

impl Progress {
    /// Start reporting.
    pub fn new(label: &str, unit: &'static str, total: usize) -> Self {
        let bar = ProgressBar::with_draw_target(Some(total as u64), ProgressDrawTarget::stderr());
        bar.set_style(
            ProgressStyle::with_template(&format!(
                "{{prefix:>12}} [{{bar:40}}] {{pos}}/{{len}} {unit}, {{elapsed}} elapsed, eta {{eta}}"
            ))
            .unwrap_or_else(|_| ProgressStyle::default_bar())
            .progress_chars("=> "),
        );
        bar.set_prefix(label.to_string());
        Self {
            bar,
            label: label.to_string(),
            unit,
            total,
            done: AtomicUsize::new(0),
            tty: std::io::stderr().is_terminal(),
        }
    }

    /// One item finished.
    pub fn inc(&self) {
        self.bar.inc(1);
        let d = self.done.fetch_add(1, Ordering::Relaxed) + 1;
        let n = self.total.max(1);
        if !self.tty && (d * 10 / n != (d - 1) * 10 / n || d == n) {
            eprintln!("{}: {d}/{n} {}", self.label, self.unit);
        }
    }

    /// Done: clear the bar.
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}
