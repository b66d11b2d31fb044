//! SIGINT and SIGTERM as a flag the long-running commands poll, so they stop
//! cleanly (failsafe command sent, files written), and remember which came,
//! so that the program then exits 130 or 143 as a shell expects.

use std::sync::atomic::{AtomicBool, AtomicI32, Ordering};
use std::sync::{Arc, OnceLock};

use crate::exit;

/// The flag the handlers set (shared with the commands).
static STOP: OnceLock<Arc<AtomicBool>> = OnceLock::new();
/// The signal that asked to stop, 0 before any.
static SIGNAL: AtomicI32 = AtomicI32::new(0);

/// Async-signal-safe: atomic stores only.
extern "C" fn on_stop(signal: std::ffi::c_int) {
    SIGNAL.store(signal, Ordering::Relaxed);
    if let Some(flag) = STOP.get() {
        flag.store(true, Ordering::Relaxed);
    }
}

/// A flag set by SIGINT or SIGTERM (the handlers are installed once).
pub fn stop_flag() -> anyhow::Result<Arc<AtomicBool>> {
    use nix::sys::signal::{sigaction, SaFlags, SigAction, SigHandler, SigSet, Signal};
    let flag = Arc::clone(STOP.get_or_init(|| Arc::new(AtomicBool::new(false))));
    let action = SigAction::new(
        SigHandler::Handler(on_stop),
        SaFlags::SA_RESTART,
        SigSet::empty(),
    );
    for signal in [Signal::SIGINT, Signal::SIGTERM] {
        // SAFETY: the handler only stores to atomics, which is
        // async-signal-safe, and the flag it reads is set before.
        unsafe { sigaction(signal, &action) }
            .map_err(|e| anyhow::anyhow!("cannot handle {signal}: {e}"))?;
    }
    Ok(flag)
}

/// The exit code after a clean stop: 130 after SIGINT, 143 after SIGTERM,
/// 0 if no signal came.
pub fn exit_code() -> std::process::ExitCode {
    let code = match SIGNAL.load(Ordering::Relaxed) {
        0 => exit::OK,
        s if s == nix::sys::signal::Signal::SIGINT as i32 => exit::INTERRUPTED,
        _ => exit::TERMINATED,
    };
    std::process::ExitCode::from(code)
}
