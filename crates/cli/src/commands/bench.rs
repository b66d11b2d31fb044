//! `blimp bench`: can this computer run the learner at its control rate
//! (2 Hz by default)? (The timing itself is `blimp_experiments::bench`.)

use std::process::ExitCode;

use blimp_experiments::bench::{measure, Verdict};

use crate::cli::BenchArgs;

pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let sizes = blimp_experiments::bench::sizes_and_repeats(&args.sizes, args.repeats)?;
    let mut results = Vec::new();
    for n in sizes {
        let r = measure(n, args.repeats)?;
        if !args.json {
            super::say(format_args!("{r}"))?;
        }
        results.push(r);
    }
    let config = blimp_session::Config::default();
    let verdict = Verdict::of(&results, &config);
    if args.json {
        super::say(format_args!(
            "{}",
            serde_json::to_string(&serde_json::json!({ "sizes": results, "verdict": verdict }))?
        ))?;
    } else if let Some(verdict) = verdict {
        super::say(verdict)?;
    }
    Ok(ExitCode::SUCCESS)
}
