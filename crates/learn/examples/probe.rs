//! Look into a learned model: its fitted hyperparameters and its greedy
//! action over a grid of offsets `d` (rows) and previous commands (columns)
//! at one vertical speed, to see where a policy of `(d, v, a_prev)` changes
//! sign or settles on a fixed point away from the target (BENCHMARKS.md,
//! "Where the learned switching rule goes wrong").
//!
//! `cargo run --release -p blimp-learn --example probe -- MODEL.json [V_MPS]`

use anyhow::Context as _;
use std::fmt::Write as _;
use std::io::Write as _;
use std::path::Path;

use blimp_learn::gp_q::ModelFile;
use blimp_learn::mc::{LearnerState, QFunction};

/// Offsets from the target, metres: the approach from below, the target, above.
const OFFSETS_M: [f64; 10] = [-1.0, -0.6, -0.4, -0.3, -0.2, -0.1, 0.0, 0.1, 0.2, 0.4];
/// Previous commands: both ends, the motors' 0.15 dead zone, between.
const PREVIOUS: [f64; 7] = [-0.8, -0.4, 0.0, 0.15, 0.3, 0.5, 0.8];

// anyhow at the edge, as the `blimp` binary: the error and its causes on stderr, exit 1.
fn main() -> anyhow::Result<()> {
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
    // The table is built first and written once, so that a reader that
    // stops early (`| head`) ends the output instead of a panic in `print!`.
    let mut out = String::new();
    for (name, value) in q.fitted_numbers() {
        write!(out, "{name} {value:.4}  ")?;
    }
    writeln!(
        out,
        "\ngreedy action at v = {v_mps} m/s; rows d (m), columns the command in force"
    )?;
    write!(out, "{:>8}", "d \\ a_prev")?;
    for p in PREVIOUS {
        write!(out, " {p:6.2}")?;
    }
    writeln!(out)?;
    for d in OFFSETS_M {
        write!(out, "{d:>10.2}")?;
        for previous_action in PREVIOUS {
            let state = LearnerState {
                d_m: d,
                v_mps,
                previous_action,
            };
            // The whole command range: the safety rule is the learner's, not the model's.
            let a = q.greedy(&state, (blimp_core::COMMAND_MIN, blimp_core::COMMAND_MAX));
            write!(out, " {a:6.2}")?;
        }
        writeln!(out)?;
    }
    match std::io::stdout().write_all(out.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(e).context("writing the table to standard output")
        }
        _ => Ok(()),
    }
}
