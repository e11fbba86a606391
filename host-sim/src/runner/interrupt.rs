//! SIGINT/SIGTERM as a stop request (signal-hook): the first signal sets a flag the tick loop
//! and the batch queue read (the run finishes its tick, stops the controller, flushes and writes
//! its summary); a second signal exits at once with 128 + signal number.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use signal_hook::consts::{SIGINT, SIGTERM};

/// The signal handlers could not be installed.
#[derive(Debug, thiserror::Error)]
#[error("cannot install the signal handlers")]
pub struct InstallError(#[source] std::io::Error);

/// A stop flag raised by SIGINT or SIGTERM.
#[derive(Clone, Debug)]
pub struct Interrupt(Arc<AtomicBool>);

impl Interrupt {
    /// Install the handlers for this process.
    pub fn install() -> Result<Self, InstallError> {
        let flag = Arc::new(AtomicBool::new(false));
        for sig in [SIGINT, SIGTERM] {
            // Order matters: the conditional exit sees the flag of an earlier signal.
            signal_hook::flag::register_conditional_shutdown(sig, 128 + sig, Arc::clone(&flag))
                .map_err(InstallError)?;
            signal_hook::flag::register(sig, Arc::clone(&flag)).map_err(InstallError)?;
        }
        Ok(Self(flag))
    }

    /// The flag, for [`super::RunOptions::stop`].
    pub fn flag(&self) -> Arc<AtomicBool> {
        Arc::clone(&self.0)
    }

    /// Whether a stop was requested.
    pub fn raised(&self) -> bool {
        self.0.load(Ordering::Relaxed)
    }
}
