//! `blimp plot DIR`: a run's figures drawn again from its folder
//! (`blimp_session::redraw`).

use std::process::ExitCode;

use crate::cli::PlotArgs;

pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    if !args.dir.is_dir() {
        return crate::exit::usage(format!("{} is not a run's folder", args.dir.display()));
    }
    let drawn = blimp_session::redraw::redraw(&args.dir, args.figures.resolution()?)?;
    let names: Vec<String> = drawn
        .iter()
        .map(|stem| format!("{stem}.png/.svg"))
        .collect();
    super::say(format_args!(
        "drew {} in {}",
        names.join(", "),
        args.dir.display()
    ))?;
    Ok(ExitCode::SUCCESS)
}
