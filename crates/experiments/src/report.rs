//! `report.md` for `blimp experiment all`: each figure beside the paper's
//! claim and our number, the paper's learner beside the default learner,
//! and what produced them (configuration, commit).

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context as _;
use blimp_session::config::Config;

use crate::experiment::{Done, ExperimentSettings, DEFAULT_LEARNER_DIR};

/// The commit the binary was built from (see build.rs).
use blimp_core::provenance::COMMIT;

const TITLES: &[(&str, &str)] = &[
    (
        "fig2",
        "Fig. 2: GP Monte Carlo vs tabular Monte Carlo (Sec. VI-A)",
    ),
    ("fig3", "Fig. 3: learning online (Sec. VI-B)"),
    (
        "fig4",
        "Fig. 4: altitude while learning, and the epsilon schedule",
    ),
    ("fig5", "Fig. 5: the learned policy beside the DP policy"),
    ("fig6", "Fig. 6: the learned policy vs PD^2-T_2 (Sec. VI-C)"),
    ("parity", "Time to parity with PD^2-T_2 (not in the paper)"),
    (
        "variants",
        "Variant blimps no default was tuned for (not in the paper)",
    ),
    (
        "adapt",
        "Adaptation: learning on through a change of payload or lift (not in the paper)",
    ),
    (
        "faults",
        "The fault campaign: sensor faults, a payload step, a drift and 3x gusts at once (not in the paper)",
    ),
    (
        "lifelong",
        "Learning for hours: the hold after 120 s to 10,000 s of learning (not in the paper)",
    ),
    (
        "ladder",
        "The ablation ladder: from the paper's learner to the default, one change at a time (not in the paper)",
    ),
];

fn title(name: &str) -> &str {
    TITLES
        .iter()
        .find(|(n, _)| *n == name)
        .map_or(name, |(_, t)| t)
}

/// A wall time for people: tenths below 10 s (a quick run's figures take
/// well under a second), whole seconds up to 10 minutes, then minutes.
fn seconds(s: f64) -> String {
    if s < 10.0 {
        format!("{s:.1} s")
    } else if s < 600.0 {
        format!("{s:.0} s")
    } else {
        format!("{:.0} min", s / 60.0)
    }
}

/// Write `report.md` into the settings' output folder.
pub fn write(
    config: &Config,
    args: &ExperimentSettings,
    done: &[Done],
    beside: &[Done],
    wall_s: f64,
) -> anyhow::Result<()> {
    let out: &Path = &args.out;
    let mut md = String::new();
    writeln!(md, "# blimp-rl: the paper's experiments, regenerated\n")?;
    writeln!(
        md,
        "Rottmann, Plagemann, Hilgers and Burgard, \"Autonomous Blimp Control using Model-free Reinforcement Learning in a Continuous State and Action Space\" (IROS 2007), Sec. VI, on the blimp-rl simulator.\n"
    )?;
    writeln!(
        md,
        "Produced by `blimp experiment all --runs {} --seed {}{}{}` from commit `{COMMIT}` in {} wall time. Every run uses the deterministic fit mode, so the same command reproduces these numbers. The policy error is the sum of squared differences between the greedy action and the DP policy's over the fixed grid of 31 x 13 states d in [-1.5, 1.5] m (step 0.1), v in [-0.3, 0.3] m/s (step 0.05); its bands are 95% t-intervals of the mean over runs, clipped at 0 (an error cannot be negative). Beside it, on the same scale (403 times a mean squared difference, so a policy wrong by the same amount everywhere scores the same on each): the error weighted by how often the flight was at each grid state (its visits, at the nearest grid state), on the states it visited at all, and on those it never visited; the uniform sum is the visited and the never-visited parts, each by its share of the grid.\n",
        args.runs,
        args.seed,
        args.seconds.map_or(String::new(), |s| format!(" --seconds {s}")),
        args.config_file
            .as_ref()
            .map_or(String::new(), |c| format!(" --config {}", c.display()))
            + &args
                .learner_file
                .as_ref()
                .map_or(String::new(), |c| format!(" --learner {}", c.display())),
        seconds(wall_s),
    )?;
    writeln!(
        md,
        "The learner of Fig. 2-6 is `{}`; the section [The paper's learner beside the default learner](#the-papers-learner-beside-the-default-learner) repeats Fig. 2, 3 and 6 with {} on the same blimp and seeds, and the experiments beyond the paper test it.\n",
        args.config_name, args.learner_name
    )?;
    writeln!(md, "| figure | the paper | we measured | wall time |")?;
    writeln!(md, "|---|---|---|---|")?;
    for Done {
        outcome: o,
        wall_s: w,
    } in done
    {
        writeln!(
            md,
            "| {} | {} | {} | {} |",
            o.name,
            o.claim,
            o.finding,
            seconds(*w)
        )?;
    }
    writeln!(md)?;
    for Done { outcome: o, .. } in done {
        writeln!(md, "## {}\n", title(o.name))?;
        if out.join(format!("{}.png", o.name)).exists() {
            writeln!(md, "![{}]({}.png)\n", o.name, o.name)?;
        }
        writeln!(md, "* The paper: {}", o.claim)?;
        writeln!(md, "* We measured: {}", o.finding)?;
        if let Some(table) = o.result.markdown_table() {
            writeln!(md, "\n{table}")?;
        }
        let vector = if out.join(format!("{}.svg", o.name)).exists() {
            format!(", vector figure [{0}.svg]({0}.svg)", o.name)
        } else {
            String::new()
        };
        writeln!(
            md,
            "* Data: [{0}.csv]({0}.csv), [{0}.json]({0}.json){vector}\n",
            o.name
        )?;
    }
    writeln!(md, "## The paper's learner beside the default learner\n")?;
    writeln!(
        md,
        "Left: `{}`; right: {} (its `[learn]`, `[gp]` and `[epsilon]`), same blimp, seeds and runs; its files are in [{DEFAULT_LEARNER_DIR}/]({DEFAULT_LEARNER_DIR}/).\n",
        args.config_name, args.learner_name
    )?;
    for Done { outcome: d, .. } in beside {
        let Some(Done { outcome: p, .. }) = done.iter().find(|x| x.outcome.name == d.name) else {
            continue;
        };
        writeln!(md, "### {}\n", title(d.name))?;
        writeln!(md, "| `{}` | default learner |", args.config_name)?;
        writeln!(md, "|---|---|")?;
        writeln!(
            md,
            "| ![{0}]({0}.png) | ![{0}, default learner]({DEFAULT_LEARNER_DIR}/{0}.png) |",
            d.name
        )?;
        writeln!(md, "| {} | {} |\n", p.finding, d.finding)?;
    }
    writeln!(md, "## Configuration\n")?;
    writeln!(md, "```toml\n{}```", config.documented_toml()?)?;
    let path = out.join("report.md");
    std::fs::write(&path, md).with_context(|| format!("cannot write {}", path.display()))
}
