//! Progress bar of a run, drawn from an atomic tick counter by its own thread.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::Duration;

/// Progress indication on stderr from a separate thread (hidden when stderr is not a TTY).
pub(super) struct Progress {
    done: Arc<AtomicBool>,
    handle: Option<std::thread::JoinHandle<()>>,
}

impl Progress {
    pub(super) fn start(enabled: bool, total: u64, counter: Arc<AtomicU64>, label: String) -> Self {
        let done = Arc::new(AtomicBool::new(false));
        let handle = if enabled && total >= 2000 {
            let done2 = done.clone();
            std::thread::Builder::new()
                .name("progress".into())
                .spawn(move || {
                    let bar = indicatif::ProgressBar::with_draw_target(
                        Some(total),
                        indicatif::ProgressDrawTarget::stderr(),
                    );
                    if let Ok(style) = indicatif::ProgressStyle::with_template(
                        "{msg} [{bar:30}] {pos}/{len} ticks {per_sec} eta {eta}",
                    ) {
                        bar.set_style(style.progress_chars("=> "));
                    }
                    bar.set_message(label);
                    while !done2.load(Ordering::Relaxed) {
                        bar.set_position(counter.load(Ordering::Relaxed));
                        std::thread::sleep(Duration::from_millis(100));
                    }
                    bar.set_position(counter.load(Ordering::Relaxed));
                    bar.finish_and_clear();
                })
                .ok()
        } else {
            None
        };
        Self { done, handle }
    }
}

impl Drop for Progress {
    fn drop(&mut self) {
        self.done.store(true, Ordering::Relaxed);
        if let Some(h) = self.handle.take() {
            let _ = h.join();
        }
    }
}
