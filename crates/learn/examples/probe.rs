//! Look into a learned model: its fitted hyperparameters and its greedy
//! action over a grid of offsets `d` (rows) and previous commands (columns)
//! at one vertical speed, to see where a policy of `(d, v, a_prev)` changes
//! sign or settles on a fixed point away from the target (docs/learning.md,
//! "How the defaults were chosen").
//!
//! `cargo run --release -p blimp-learn --example probe -- MODEL.json [V_MPS]`

use anyhow::Context as _;
use std::path::Path;

use blimp_learn::gp_q::ModelFile;
use blimp_learn::mc::{LearnerState, QFunction};

/// Offsets from the target, metres: the approach from below, the target, above.
const OFFSETS_M: [f64; 10] = [-1.0, -0.6, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.4];
/// Previous commands: both ends, the motors' 0.15 dead zone, between.
const PREVIOUS: [f64; 7] = [-0.8, -0.4, 0.0, 0.15, 0.3, 0.5, 0.8];

/// `probe ... | head`: once the reader has gone, the next write ends the
/// program without a word, as in the `blimp` binary (`crates/cli/src/main.rs`,
/// whose comment says why): Rust starts with SIGPIPE ignored, and `print!`
/// then panics.
fn end_quietly_on_a_closed_pipe() {
    #[cfg(unix)]
    {
        use nix::sys::signal::{signal, SigHandler, Signal};
        // SAFETY: sets the default disposition of one signal, at the start
        // of main, before any other thread exists or any handler is installed.
        let _ = unsafe { signal(Signal::SIGPIPE, SigHandler::SigDfl) };
    }
}

// anyhow at the edge, as the `blimp` binary: the error and its causes on stderr, exit 1.
fn main() -> anyhow::Result<()> {
    end_quietly_on_a_closed_pipe();
    let mut args = std::env::args().skip(1);
    let path = args
        .next()
        .context("usage: probe MODEL.json [V_MPS] (the model.json of a `blimp learn`)")?;
    let v_mps: f64 = match args.next() {
        Some(v) => v
            .parse()
            .with_context(|| format!("V_MPS {v:?} is not a number"))?,
        None => 0.0,
    };
    let (_, q) = ModelFile::load(Path::new(&path))?;
    for (name, value) in q.fitted_numbers() {
        print!("{name} {value:.4}  ");
    }
    println!("\ngreedy action at v = {v_mps} m/s; rows d (m), columns the command in force");
    print!("{:>8}", "d \\ a_prev");
    for p in PREVIOUS {
        print!(" {p:6.2}");
    }
    println!();
    for d in OFFSETS_M {
        print!("{d:>10.2}");
        for previous_action in PREVIOUS {
            let state = LearnerState {
                d_m: d,
                v_mps,
                previous_action,
            };
            // The whole command range: the safety rule is the learner's, not the model's.
            let a = q.greedy(&state, (blimp_core::COMMAND_MIN, blimp_core::COMMAND_MAX));
            print!(" {a:6.2}");
        }
        println!();
    }
    Ok(())
}
