//! Ctrl-C (SIGINT) and SIGTERM during training: the first sets [`STOP`], which the trainer
//! reads at the end of each RL episode (it then writes a checkpoint and returns), the second
//! exits at once (losing the work since the last checkpoint). A run stopped so exits with
//! [`STOPPED`] (130, the shell's status for SIGINT).

use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;

/// The exit status of a run stopped by Ctrl-C or SIGTERM (after its checkpoint).
pub const STOPPED: u8 = 130;

/// Set by the first Ctrl-C / SIGTERM; the trainer stops at the end of the episode.
pub static STOP: AtomicBool = AtomicBool::new(false);

/// Ctrl-C and SIGTERM set [`STOP`]; a second one exits at once.
pub fn catch() -> anyhow::Result<()> {
    ctrlc::set_handler(|| {
        if STOP.swap(true, Ordering::SeqCst) {
            eprintln!("interrupted again: quitting without a checkpoint");
            std::process::exit(STOPPED.into());
        }
        eprintln!(
            "interrupted: stopping after this episode with a checkpoint (Ctrl-C again quits \
             at once)"
        );
    })
    .context("cannot install the Ctrl-C handler")
}
