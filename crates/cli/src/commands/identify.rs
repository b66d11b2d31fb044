//! `blimp identify RUN_DIR... --out FILE`: flags -> `blimp_session::identify`
//! -> the configuration file, its report folder and the summary.

use std::path::PathBuf;
use std::process::ExitCode;

use blimp_identify::FitOptions;
use blimp_plot::Series;
use blimp_session::identify::{config_text, identify, IdentifyOutcome, IdentifySettings};
use blimp_session::outputs::heights_over_panel;
use blimp_session::run_folder::RunFolder;

use crate::cli::IdentifyArgs;

/// The report folder beside `--out`: `my-blimp.toml` -> `my-blimp.identify`.
fn report_dir(out: &std::path::Path) -> PathBuf {
    out.with_extension("identify")
}

pub fn run(args: &IdentifyArgs) -> anyhow::Result<ExitCode> {
    if args.out.extension().is_none_or(|e| e != "toml") {
        return crate::exit::usage(format!(
            "--out {}: the identified configuration is a TOML file; name it FILE.toml",
            args.out.display()
        ));
    }
    if args.out.exists() && !args.force {
        return crate::exit::usage(format!(
            "--out {} exists; add --force to overwrite it",
            args.out.display()
        ));
    }
    let resolution = args.figures.resolution()?;
    let settings = IdentifySettings {
        runs: args.runs.clone(),
        validate: args.validate.clone(),
        base: args.config.clone(),
        truth: args.truth.clone(),
        options: FitOptions::default(),
    };
    super::note(format_args!(
        "fitting {} flight(s): a few tens of seconds per flight",
        args.runs.len()
    ));
    let outcome = identify(&settings)?;
    let folder = RunFolder::create("identify", Some(&report_dir(&args.out)), args.force)?;
    let command_line: Vec<String> = std::env::args().collect();
    folder.describe(Some(&outcome.config), &command_line)?;
    let text = config_text(&outcome)?;
    // The file must load as what it says before anyone flies it.
    write_checked(&args.out, &text)?;
    std::fs::write(folder.path().join("identified.toml"), &text)?;
    std::fs::write(
        folder.path().join("summary.json"),
        serde_json::to_string_pretty(&outcome.report)? + "\n",
    )?;
    draw(&outcome, folder.path(), resolution)?;
    let mut folder = folder;
    folder.keep();
    let report_path = folder.path().display().to_string();
    super::print_result(args.json, &outcome.report, |r| {
        format!(
            "{r}wrote {} (use it with --config) and {report_path}/ (summary.json, identify.png)",
            args.out.display()
        )
    })?;
    Ok(ExitCode::SUCCESS)
}

/// Write `text` to `path` whole: into a temporary file beside it, loaded
/// back as a configuration, then renamed over `path`. A file that would not
/// load never takes the place of one that did.
fn write_checked(path: &std::path::Path, text: &str) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp.toml");
    let written = std::fs::write(&tmp, text)
        .map_err(anyhow::Error::from)
        .and_then(|()| Ok(blimp_session::Config::load(&tmp)?))
        .and_then(|_| Ok(std::fs::rename(&tmp, path)?));
    if written.is_err() {
        let _ = std::fs::remove_file(&tmp);
    }
    written
}

/// `identify.png` and `.svg`: the validation flight's readings against the
/// identified and the base model's open-loop predictions, over the commands.
fn draw(
    outcome: &IdentifyOutcome,
    dir: &std::path::Path,
    resolution: blimp_plot::Resolution,
) -> anyhow::Result<()> {
    let d = &outcome.drawn;
    let series = |label: &str, points: &[(f64, f64)], colour: usize| {
        Series::new(
            label,
            points.iter().map(|p| p.0).collect(),
            points.iter().map(|p| p.1).collect(),
        )
        .with_colour(colour)
    };
    let readings = series("readings", &d.readings, 7).faint();
    let mut heights = vec![readings];
    if !d.identified.is_empty() {
        heights.push(series("identified model, 30 s open loop", &d.identified, 0));
        heights.push(series("base model, 30 s open loop", &d.base, 1));
    }
    let commands = [series("command", &d.commands, 2)];
    heights_over_panel(
        &dir.join("identify"),
        resolution,
        "Validation flight: readings and open-loop predictions",
        &heights,
        outcome.config.flight.target_m,
        "command",
        &commands,
    )
}
