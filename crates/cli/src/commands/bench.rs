//! `blimp bench`: can this computer run the learner at 1 Hz? (The timing
//! itself is `blimp_experiments::bench`.)

use std::process::ExitCode;

use anyhow::{bail, Context};
use blimp_experiments::bench::{measure, CANDIDATES};

use crate::cli::BenchArgs;

pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let sizes: Vec<usize> = args
        .sizes
        .split(',')
        .map(|s| {
            s.trim()
                .parse::<usize>()
                .with_context(|| format!("--sizes: `{s}` is not a whole number"))
        })
        .collect::<anyhow::Result<_>>()?;
    if sizes.iter().any(|n| *n < 2) {
        bail!("--sizes: every size must be at least 2 samples");
    }
    if args.repeats < 10 {
        bail!("--repeats must be at least 10 for a p99 to mean anything");
    }
    let mut results = Vec::new();
    for n in sizes {
        let r = measure(n, args.repeats)?;
        if !args.json {
            println!(
                "N = {:5}: decision (add + {} candidates) p50 {:6.3} ms, p99 {:6.3} ms; add {:6.3} ms; warm refit {:7.1} ms ({} evaluations)",
                r.n, CANDIDATES, r.decision_p50_ms, r.decision_p99_ms, r.add_sample_ms, r.refit_ms, r.refit_evaluations
            );
        }
        results.push(r);
    }
    if args.json {
        println!(
            "{}",
            serde_json::to_string(&serde_json::json!({ "sizes": results }))?
        );
    }
    Ok(ExitCode::SUCCESS)
}
