//! Learning over many seeds (`blimp learn --seeds`): each seed a
//! [`blimp_session::learn`] run in its own folder, their figures and medians
//! in `seeds.json`, and the study cut into slices and merged back.

use std::path::Path;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use blimp_baseline::DpPolicy;
use blimp_core::nan_as_null::shown;
use blimp_session::config::Config;
use blimp_session::learn::{learn, LearnSettings, LearnSummary};
use blimp_session::order::median;
use rayon::prelude::*;
use serde::{Deserialize, Serialize};

use crate::progress::{Progress, SharedBar};
use crate::shard::{self, Merged, Shard, ShardFile};

/// One seed's figures in `seeds.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedFigures {
    /// The seed.
    pub seed: u64,
    /// RMS error of the learned hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_rms_error_m: f64,
    /// RMS error of PD^2-T_2's hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_hold_rms_error_m: f64,
    /// Their ratio.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_ratio_to_pd2t2: f64,
    /// RMS error of the learned hold after its first 60 s, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_settled_rms_error_m: f64,
    /// The same for PD^2-T_2, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub pd2t2_hold_settled_rms_error_m: f64,
    /// RMS error of the DP policy's hold, metres.
    #[serde(with = "blimp_core::nan_as_null")]
    pub dp_hold_rms_error_m: f64,
    /// The learned hold's RMS over the DP's.
    #[serde(with = "blimp_core::nan_as_null")]
    pub hold_ratio_to_dp: f64,
    /// Contacts while learning.
    pub collisions: u32,
    /// Contacts during the learned hold.
    pub hold_collisions: u32,
    /// Policy error vs DP after learning.
    #[serde(with = "blimp_core::nan_as_null")]
    pub policy_error_vs_dp: f64,
    /// 99th percentile decision time, milliseconds.
    #[serde(with = "blimp_core::nan_as_null")]
    pub decision_p99_ms: f64,
    /// Samples in the GP at the end.
    pub samples: usize,
}

/// What `seeds.json` says it is, so that a reader can refuse a file it does not know.
pub const STUDY_FORMAT: &str = "blimp-rl seed study";
/// Raised when a field of `seeds.json` changes meaning or goes away.
pub const STUDY_VERSION: u32 = 1;

/// `seeds.json`: a study over seeds.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SeedStudy {
    /// [`STUDY_FORMAT`] (empty in files written before it was recorded).
    #[serde(default)]
    pub format: String,
    /// [`STUDY_VERSION`] (0 in files written before it was recorded).
    #[serde(default)]
    pub version: u32,
    /// The build that wrote it (empty in files written before it was recorded).
    #[serde(flatten)]
    pub made_by: blimp_core::provenance::MadeBy,
    /// Seconds learned per seed.
    pub seconds: f64,
    /// The seeds.
    pub seeds: Vec<u64>,
    /// Median over seeds of the learned hold's RMS error, metres.
    pub median_hold_rms_error_m: f64,
    /// Median over seeds of PD^2-T_2's, metres.
    pub median_pd2t2_hold_rms_error_m: f64,
    /// Median over seeds of the per-seed ratio (the median of the ratios,
    /// not the ratio of the medians).
    pub median_hold_ratio_to_pd2t2: f64,
    /// The largest per-seed ratio.
    pub worst_hold_ratio_to_pd2t2: f64,
    /// Seeds whose ratio is at most 1.2.
    pub seeds_within_1_2x: usize,
    /// Median over seeds of the settled hold RMS (after 60 s), metres.
    pub median_hold_settled_rms_error_m: f64,
    /// Median over seeds of PD^2-T_2's settled hold RMS, metres.
    pub median_pd2t2_hold_settled_rms_error_m: f64,
    /// Median over seeds of the DP hold's RMS, metres.
    pub median_dp_hold_rms_error_m: f64,
    /// Median over seeds of the per-seed ratio to the DP.
    pub median_hold_ratio_to_dp: f64,
    /// The largest per-seed ratio to the DP.
    pub worst_hold_ratio_to_dp: f64,
    /// Contacts while learning, all seeds.
    pub collisions_learning: u32,
    /// Contacts in the learned holds, all seeds.
    pub collisions_hold: u32,
    /// Per seed.
    pub per_seed: Vec<SeedFigures>,
}

impl SeedStudy {
    /// The merge of `shards` slices into `out`, in one line.
    pub fn merged_line(&self, shards: usize, out: &Path) -> String {
        format!(
            "merged {shards} slices of a study over {} seeds: hold ratio to PD^2-T_2 median {} (worst {}); wrote {}",
            self.seeds.len(),
            shown(self.median_hold_ratio_to_pd2t2, 2, ""),
            shown(self.worst_hold_ratio_to_pd2t2, 2, ""),
            out.join("seeds.json").display()
        )
    }

    /// The study for people: the medians (and the file they are in,
    /// `out/seeds.json`), then a line per seed.
    pub fn describe(&self, out: &Path) -> String {
        let report = self;
        let n = report.per_seed.len();
        let m = |v: f64| shown(v, 3, " m");
        let x = |v: f64| shown(v, 2, "");
        let mut text = format!(
            "learned {:.0} s on {n} seeds: hold ratio to PD^2-T_2 median {} (worst {}, {}/{n} within 1.2x), to the DP median {}; hold RMS median {}, {} after 60 s (PD^2-T_2 {} / {}); {} collisions learning, {} holding; wrote {}",
            report.seconds,
            x(report.median_hold_ratio_to_pd2t2),
            x(report.worst_hold_ratio_to_pd2t2),
            report.seeds_within_1_2x,
            x(report.median_hold_ratio_to_dp),
            m(report.median_hold_rms_error_m),
            m(report.median_hold_settled_rms_error_m),
            m(report.median_pd2t2_hold_rms_error_m),
            m(report.median_pd2t2_hold_settled_rms_error_m),
            report.collisions_learning,
            report.collisions_hold,
            out.join("seeds.json").display()
        );
        text.push('\n');
        for s in &report.per_seed {
            text += &format!(
                "  seed {}: ratio {} to PD^2-T_2, {} to the DP; hold RMS {} ({} after 60 s); {} + {} collisions",
                s.seed,
                x(s.hold_ratio_to_pd2t2),
                x(s.hold_ratio_to_dp),
                m(s.hold_rms_error_m),
                m(s.hold_settled_rms_error_m),
                s.collisions,
                s.hold_collisions
            );
            text.push('\n');
        }
        text
    }
}

/// What a slice of a study (`blimp learn --seeds K --shard I/N`) did.
/// Serialised in alphabetical order, as the first releases printed it.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct StudySlice {
    /// The slice's folder.
    pub out: std::path::PathBuf,
    /// Seeds learned in the slice.
    pub seeds_learned: usize,
    /// Which slice (`I/N`).
    pub shard: String,
    /// Seeds in the whole study.
    #[serde(skip)]
    pub seeds: usize,
}

impl std::fmt::Display for StudySlice {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "learned slice {} ({} of the {} seeds) into {}; put the slices together with `blimp experiment merge DIR... --out DIR`",
            self.shard,
            self.seeds_learned,
            self.seeds,
            self.out.display()
        )
    }
}

/// The experiment name of a study's shard file (`seeds.shard.json`).
pub const STUDY_SHARD: &str = "seeds";

/// What every slice of a study shares: the settings besides the seed.
fn study_settings(config: &Config, settings: &LearnSettings) -> anyhow::Result<serde_json::Value> {
    Ok(serde_json::json!({
        "seconds": settings.seconds,
        "hold_seconds": settings.hold.seconds,
        "hold_start_m": settings.hold.start_m,
        "config": serde_json::to_value(config)?,
    }))
}

/// Learn with every seed of `seeds` in parallel, each into `out/seed-N`,
/// and write their figures and medians to `out/seeds.json`. With `shard`,
/// only that slice of the seeds is learned and `out/seeds.shard.json`
/// written for [`merge_study`] (and `None` returned). `progress` counts
/// the simulated seconds and the seeds done.
#[allow(clippy::too_many_arguments)] // the run's inputs, then where its work goes
pub fn study(
    config: &Config,
    dp: &Arc<DpPolicy>,
    reference: &[f64],
    settings: &LearnSettings,
    seeds: &[u64],
    out: &Path,
    shard: Option<Shard>,
    progress: &Progress,
) -> anyhow::Result<Option<SeedStudy>> {
    let mine: Vec<(usize, u64)> = seeds
        .iter()
        .copied()
        .enumerate()
        .filter(|(i, _)| shard.is_none_or(|s| s.holds(*i)))
        .collect();
    progress.expect_runs(mine.len());
    let started = Instant::now();
    let summaries: Vec<LearnSummary> = mine
        .par_iter()
        .map(|&(_, seed)| {
            let dir = out.join(format!("seed-{seed}"));
            std::fs::create_dir_all(&dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
            let mut bar = SharedBar::new(progress.clone());
            let summary = learn(config, dp, reference, settings, seed, &dir, &mut [&mut bar]);
            progress.run_done();
            summary
        })
        .collect::<anyhow::Result<_>>()?;
    progress.finish();
    let Some(shard) = shard else {
        return Ok(Some(write_study(settings.seconds, seeds, &summaries, out)?));
    };
    let runs = mine
        .iter()
        .zip(&summaries)
        .map(|(&(index, seed), summary)| shard::encode(STUDY_SHARD, index, seed, summary))
        .collect::<Result<_, _>>()?;
    shard::write(
        out,
        &ShardFile::of_this_build(
            STUDY_SHARD,
            shard,
            seeds,
            study_settings(config, settings)?,
            serde_json::Value::Null,
            started.elapsed().as_secs_f64(),
            runs,
        ),
    )?;
    Ok(None)
}

/// Put a study's slices back together into `out`: `seeds.json` as the
/// unsharded study writes it, and every seed's folder copied from its slice.
pub fn merge_study(merged: &Merged, out: &Path) -> anyhow::Result<SeedStudy> {
    let summaries: Vec<LearnSummary> = shard::decode(merged)?;
    let seconds = merged.settings["seconds"].as_f64().ok_or_else(|| {
        anyhow::anyhow!("the study's shards do not say how long each seed learned")
    })?;
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    for run in &merged.runs {
        let name = format!("seed-{}", run.seed);
        let slice = &merged.files[run.index % merged.shards];
        let from = slice.parent().unwrap_or(Path::new(".")).join(&name);
        copy_folder(&from, &out.join(&name))
            .with_context(|| format!("cannot copy {} into {}", from.display(), out.display()))?;
    }
    write_study(seconds, &merged.seeds, &summaries, out)
}

/// Copy a folder of files (a seed's outputs: no links, one level of
/// subfolders at most) by hand: a crate for this is more than it needs.
fn copy_folder(from: &Path, to: &Path) -> std::io::Result<()> {
    std::fs::create_dir_all(to)?;
    for entry in std::fs::read_dir(from)? {
        let entry = entry?;
        let target = to.join(entry.file_name());
        if entry.file_type()?.is_dir() {
            copy_folder(&entry.path(), &target)?;
        } else {
            std::fs::copy(entry.path(), target)?;
        }
    }
    Ok(())
}

/// The study's medians over `summaries`, written to `out/seeds.json`.
fn write_study(
    seconds: f64,
    seeds: &[u64],
    summaries: &[LearnSummary],
    out: &Path,
) -> anyhow::Result<SeedStudy> {
    let field = |f: fn(&LearnSummary) -> f64| median(&summaries.iter().map(f).collect::<Vec<_>>());
    // NaN-aware: a NaN ratio (a hold that could not be scored) is the worst.
    let worst = |f: fn(&LearnSummary) -> f64| {
        summaries
            .iter()
            .map(f)
            .max_by(|a, b| a.total_cmp(b))
            .unwrap_or(f64::NAN)
    };
    let report = SeedStudy {
        format: STUDY_FORMAT.into(),
        made_by: blimp_core::provenance::MadeBy::this_build(),
        version: STUDY_VERSION,
        seconds,
        seeds: seeds.to_vec(),
        median_hold_rms_error_m: field(|s| s.hold_rms_error_m),
        median_pd2t2_hold_rms_error_m: field(|s| s.pd2t2_hold_rms_error_m),
        median_hold_ratio_to_pd2t2: field(|s| s.hold_ratio_to_pd2t2),
        worst_hold_ratio_to_pd2t2: worst(|s| s.hold_ratio_to_pd2t2),
        seeds_within_1_2x: summaries
            .iter()
            .filter(|s| s.hold_ratio_to_pd2t2 <= 1.2)
            .count(),
        median_hold_settled_rms_error_m: field(|s| s.hold_settled_rms_error_m),
        median_pd2t2_hold_settled_rms_error_m: field(|s| s.pd2t2_hold_settled_rms_error_m),
        median_dp_hold_rms_error_m: field(|s| s.dp_hold_rms_error_m),
        median_hold_ratio_to_dp: field(|s| s.hold_ratio_to_dp),
        worst_hold_ratio_to_dp: worst(|s| s.hold_ratio_to_dp),
        collisions_learning: summaries.iter().map(|s| s.collisions).sum(),
        collisions_hold: summaries.iter().map(|s| s.hold_collisions).sum(),
        per_seed: summaries
            .iter()
            .map(|s| SeedFigures {
                seed: s.seed,
                hold_rms_error_m: s.hold_rms_error_m,
                pd2t2_hold_rms_error_m: s.pd2t2_hold_rms_error_m,
                hold_ratio_to_pd2t2: s.hold_ratio_to_pd2t2,
                hold_settled_rms_error_m: s.hold_settled_rms_error_m,
                pd2t2_hold_settled_rms_error_m: s.pd2t2_hold_settled_rms_error_m,
                dp_hold_rms_error_m: s.dp_hold_rms_error_m,
                hold_ratio_to_dp: s.hold_ratio_to_dp,
                collisions: s.collisions,
                hold_collisions: s.hold_collisions,
                policy_error_vs_dp: s.policy_error_vs_dp,
                decision_p99_ms: s.decision_p99_ms,
                samples: s.samples,
            })
            .collect(),
    };
    let path = out.join("seeds.json");
    std::fs::write(&path, serde_json::to_string_pretty(&report)? + "\n")
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(report)
}
