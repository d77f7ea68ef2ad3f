//! SIGINT and SIGTERM during a run (`docs/interface.md`, Interruption):
//! the handler only records which signal arrived; the time loop asks
//! [`requested`] between blocks of steps, finishes the step it is in and
//! stops, and the run writes a consistent truth.h5 and a report marked
//! interrupted before exiting with 128 + the signal (130, 143). Handlers
//! are installed only by commands that can stop cleanly.

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Once;

/// The signal received (0: none).
static REQUESTED: AtomicUsize = AtomicUsize::new(0);
static INSTALL: Once = Once::new();

pub use signal_hook::consts::{SIGINT, SIGTERM};

/// Record SIGINT and SIGTERM instead of dying of them (once per process).
pub fn install() -> anyhow::Result<()> {
    let mut result = Ok(());
    INSTALL.call_once(|| {
        for sig in [SIGINT, SIGTERM] {
            if let Err(e) = signal_hook::flag::register_usize(sig, &REQUESTED, sig as usize) {
                result = Err(anyhow::anyhow!("cannot install the handler of signal {sig}: {e}"));
            }
        }
    });
    result
}

/// The signal that asked the run to stop, if one arrived.
pub fn requested() -> Option<i32> {
    match REQUESTED.load(Ordering::SeqCst) {
        0 => None,
        s => Some(s as i32),
    }
}

/// The conventional name of a stop signal.
pub fn name(sig: i32) -> &'static str {
    match sig {
        SIGINT => "SIGINT",
        SIGTERM => "SIGTERM",
        _ => "a signal",
    }
}
