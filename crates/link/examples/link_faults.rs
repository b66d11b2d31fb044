//! The link's recovery campaign (docs/protocol.md, "Recovery"): each
//! scenario flown `--runs` times at `--speed` times real time through the
//! faulty loopback proxy against the simulator server, and a table of how
//! long control took to come back after the network healed.
//!
//! ```text
//! cargo run --release -p blimp-link --example link_faults -- --runs 20 --speed 1
//! ```

use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Mutex;

use blimp_link::campaign::{fly, RunOutcome, Scenario};

/// Control must be back within this many flight seconds of the heal.
const TARGET_S: f64 = 2.0;

fn flag(args: &[String], name: &str, default: &str) -> Result<String, String> {
    match args.iter().position(|a| a == name) {
        Some(k) => args
            .get(k + 1)
            .cloned()
            .ok_or_else(|| format!("{name} needs a value")),
        None => Ok(default.to_string()),
    }
}

fn main() -> Result<(), String> {
    let args: Vec<String> = std::env::args().skip(1).collect();
    if let Some(unknown) = args
        .iter()
        .step_by(2)
        .find(|a| !["--runs", "--speed", "--jobs", "--seed"].contains(&a.as_str()))
    {
        return Err(format!(
            "unknown argument `{unknown}` (--runs N --speed X --jobs J --seed S)"
        ));
    }
    let number = |name: &str, default: &str| -> Result<f64, String> {
        let text = flag(&args, name, default)?;
        text.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| format!("{name} `{text}` is not a positive number"))
    };
    let runs = number("--runs", "20")? as usize;
    let speed = number("--speed", "1")?;
    let jobs = (number("--jobs", "4")? as usize).max(1);
    let seed = flag(&args, "--seed", "0")?
        .parse::<u64>()
        .map_err(|e| format!("--seed: {e}"))?;
    if !blimp_link::speed_is_valid(speed) {
        return Err(format!("--speed {speed} is outside the link's range"));
    }
    let work: Vec<(Scenario, u64)> = Scenario::ALL
        .iter()
        .flat_map(|s| (0..runs as u64).map(move |k| (*s, seed + k)))
        .collect();
    let next = AtomicUsize::new(0);
    let results: Mutex<Vec<(Scenario, Result<RunOutcome, String>)>> = Mutex::new(Vec::new());
    std::thread::scope(|scope| {
        for _ in 0..jobs {
            scope.spawn(|| loop {
                let k = next.fetch_add(1, Ordering::Relaxed);
                let Some((scenario, run_seed)) = work.get(k).copied() else {
                    break;
                };
                let outcome =
                    fly(scenario, speed, run_seed).map_err(|e| blimp_core::error_chain(&e));
                if let Ok(mut r) = results.lock() {
                    r.push((scenario, outcome));
                }
            });
        }
    });
    let results = results.into_inner().map_err(|e| e.to_string())?;
    println!("recovery after the network heals, {runs} runs each at {speed}x real time (seeds {seed}..{}):", seed + runs as u64 - 1);
    println!();
    println!("| scenario | within {TARGET_S} s | median s | worst s | outages (median) | sessions (median) | handshake (worst, wall ms) | replayed bytes answered | failed runs |");
    println!("|---|---|---|---|---|---|---|---|---|");
    for scenario in Scenario::ALL {
        let mine: Vec<&Result<RunOutcome, String>> = results
            .iter()
            .filter(|(s, _)| *s == scenario)
            .map(|(_, r)| r)
            .collect();
        let ok: Vec<&RunOutcome> = mine.iter().filter_map(|r| r.as_ref().ok()).collect();
        let failed: Vec<&String> = mine.iter().filter_map(|r| r.as_ref().err()).collect();
        let mut times: Vec<f64> = ok
            .iter()
            .map(|o| o.recovered_after_s.unwrap_or(f64::INFINITY))
            .collect();
        times.sort_by(f64::total_cmp);
        let within = times.iter().filter(|t| **t <= TARGET_S + 1e-9).count();
        let median = |mut v: Vec<f64>| -> f64 {
            v.sort_by(f64::total_cmp);
            if v.is_empty() {
                f64::NAN
            } else {
                v[v.len() / 2]
            }
        };
        let show = |t: f64| {
            if t.is_finite() {
                format!("{t:.1}")
            } else {
                "never".to_string()
            }
        };
        let handshake_ms = ok.iter().map(|o| o.handshake_s * 1e3).fold(0.0, f64::max);
        let (out, back) = ok.iter().fold((0u64, 0u64), |(a, b), o| {
            (a + o.replayed_bytes.0, b + o.replayed_bytes.1)
        });
        let answered = if out == 0 {
            "-".to_string()
        } else {
            format!("{back} of {out} ({:.3})", back as f64 / out as f64)
        };
        println!(
            "| {} | {within} of {} | {} | {} | {} | {} | {handshake_ms:.0} | {answered} | {} |",
            scenario.name(),
            ok.len(),
            show(median(times.clone())),
            show(times.last().copied().unwrap_or(f64::NAN)),
            median(ok.iter().map(|o| o.outages as f64).collect()),
            median(ok.iter().map(|o| o.sessions as f64).collect()),
            failed.len()
        );
        for e in failed {
            eprintln!("{}: {e}", scenario.name());
        }
    }
    Ok(())
}
