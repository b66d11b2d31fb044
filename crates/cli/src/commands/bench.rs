//! `blimp bench`: can this computer run the learner at its control rate
//! (2 Hz by default)? (The timing itself is `blimp_experiments::bench`.)

use std::process::ExitCode;

use blimp_experiments::bench::measure;

use crate::cli::BenchArgs;

pub fn run(args: &BenchArgs) -> anyhow::Result<ExitCode> {
    let sizes: Vec<usize> = args
        .sizes
        .split(',')
        .map(|s| {
            s.trim().parse::<usize>().map_err(|_| {
                blimp_session::SettingsError(format!("--sizes: `{s}` is not a whole number")).into()
            })
        })
        .collect::<anyhow::Result<_>>()?;
    // 10,000 samples make an 800 MB covariance factor, a third of a small
    // machine's memory; the learner's budget is 2,000.
    const LARGEST: usize = 10_000;
    if let Some(n) = sizes.iter().find(|n| !(2..=LARGEST).contains(*n)) {
        return crate::exit::usage(format!(
            "--sizes: {n} is not between 2 and {LARGEST} samples"
        ));
    }
    if !(10..=1_000_000).contains(&args.repeats) {
        return crate::exit::usage(format!(
            "--repeats {} must be between 10 (for a p99 to mean anything) and 1000000",
            args.repeats
        ));
    }
    let mut results = Vec::new();
    for n in sizes {
        let r = measure(n, args.repeats)?;
        if !args.json {
            println!("{r}");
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
