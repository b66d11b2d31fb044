//! The whole configuration, nine sections (`[sim]`, `[filter]`, `[flight]`,
//! `[learn]`, `[dp]`, `[pd2t2]`, `[tabular]`, `[gp]`, `[epsilon]`), loaded
//! from a partial TOML file over the defaults and validated once, here at
//! the edge.

use std::fmt::Write as _;
use std::path::Path;

use blimp_baseline::dp::{DpConfig, DpError};
use blimp_control::Pd2T2Gains;
use blimp_core::{FieldDocs, FieldError, Fields};
use blimp_estimate::{FilterConfig, FilterConfigError};
use blimp_learn::gp_q::GpQConfig;
use blimp_learn::mc::EpsilonSchedule;
use blimp_learn::tabular::TabularConfig;
use blimp_learn::{LearnConfig, LearnConfigError};
use blimp_sim::{SimConfig, SimConfigError};
use documented::DocumentedFields;
use serde::{Deserialize, Serialize};

/// The task: where the blimp should fly.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, DocumentedFields)]
#[serde(default, deny_unknown_fields)]
pub struct FlightConfig {
    /// Target altitude `h*` of the range sensor above the floor, metres (paper, Fig. 4: 2 m).
    pub target_m: f64,
    /// The real hall's ceiling above the range sensor's floor, metres, for
    /// `blimp fly`: a reading beyond it is impossible and never reaches the
    /// filter (the paper's hall is 5 m high; the simulated hall is `[sim.hall]`).
    pub hall_ceiling_m: f64,
}

impl Default for FlightConfig {
    fn default() -> Self {
        FlightConfig {
            target_m: 2.0,
            hall_ceiling_m: 5.0,
        }
    }
}

/// The highest hall a flight over a link is planned for, metres: no
/// indoor hall a blimp flies in is higher (an airship hangar is about 100 m).
const HALL_CEILING_MOST_M: f64 = 100.0;

impl FlightConfig {
    /// Check the task against the hall: the target lies between the floor
    /// and `highest_m`, the highest the range sensor can be.
    pub fn validate(&self, highest_m: f64) -> Result<(), FieldError> {
        let c = self.hall_ceiling_m;
        if !(c > 0.0 && c <= HALL_CEILING_MOST_M) {
            return Err(Fields::section("flight").invalid(
                "hall_ceiling_m",
                c,
                format!("must be a height in (0, {HALL_CEILING_MOST_M}] m"),
            ));
        }
        let t = self.target_m;
        if t.is_finite() && t > 0.0 && t < highest_m {
            return Ok(());
        }
        Err(Fields::section("flight").invalid(
            "target_m",
            t,
            format!(
                "must lie between the floor and the highest sensor height, 0 < target < {highest_m:.2} m"
            ),
        ))
    }
}

/// Every setting of blimp-rl.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize, Default)]
#[serde(default, deny_unknown_fields)]
pub struct Config {
    /// The simulated blimp and its sensor.
    pub sim: SimConfig,
    /// The Kalman filter.
    pub filter: FilterConfig,
    /// The task.
    pub flight: FlightConfig,
    /// Reinforcement-learning constants shared by learners and the DP baseline.
    pub learn: LearnConfig,
    /// The DP baseline's grid.
    pub dp: DpConfig,
    /// The PD^2-T_2 baseline's gains.
    pub pd2t2: Pd2T2Gains,
    /// The tabular Monte Carlo baseline's grid.
    pub tabular: TabularConfig,
    /// The GP Q-function of the learner.
    pub gp: GpQConfig,
    /// The learner's exploration schedule.
    pub epsilon: EpsilonSchedule,
}

impl Config {
    /// This configuration with the simulator starting at `start_m` and,
    /// if given, another target, checked (the flags `--start` and
    /// `--target` set them).
    pub fn starting_at(
        &self,
        start_m: f64,
        target_m: Option<f64>,
    ) -> Result<Config, crate::settings::SettingsError> {
        let mut config = self.clone();
        if let Some(target) = target_m {
            config.flight.target_m = target;
        }
        config.sim.start_height_m = start_m;
        config
            .validate("the command line (--start/--target)")
            .map_err(|e| {
                crate::settings::SettingsError(format!(
                    "invalid --start or --target: {}",
                    blimp_core::error_chain(&e)
                ))
            })?;
        Ok(config)
    }
}

/// Why a configuration was refused.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum ConfigError {
    /// The file could not be read.
    #[error("cannot read config file {path}")]
    Read {
        /// The file.
        path: String,
        /// The I/O error.
        source: std::io::Error,
    },
    /// `preset:NAME` names no built-in preset.
    #[error("no preset `{name}`: the built-in presets are {}", crate::presets::names().join(", "))]
    UnknownPreset {
        /// The name given.
        name: String,
    },
    /// The TOML is malformed, names an unknown field or has a value of the wrong type.
    #[error("config {origin}")]
    Parse {
        /// Where the text came from.
        origin: String,
        /// The parser's error, naming the field and the position.
        source: toml::de::Error,
    },
    /// The configuration could not be written as TOML.
    #[error("the configuration cannot be written as TOML")]
    Serialise(#[source] toml::ser::Error),
    /// A simulator value is not physical.
    #[error("config {origin}")]
    Sim {
        /// Where the text came from.
        origin: String,
        /// What is wrong.
        source: SimConfigError,
    },
    /// A filter value cannot work.
    #[error("config {origin}")]
    Filter {
        /// Where the text came from.
        origin: String,
        /// What is wrong.
        source: FilterConfigError,
    },
    /// A learning constant cannot work.
    #[error("config {origin}")]
    Learn {
        /// Where the text came from.
        origin: String,
        /// What is wrong.
        source: LearnConfigError,
    },
    /// A DP setting cannot work.
    #[error("config {origin}")]
    Dp {
        /// Where the text came from.
        origin: String,
        /// What is wrong.
        source: DpError,
    },
    /// A setting of another section cannot work (`flight`, `pd2t2`,
    /// `tabular`, `gp`, `epsilon`).
    #[error("config {origin}")]
    Field {
        /// Where the text came from.
        origin: String,
        /// The field, its value and what is required.
        source: FieldError,
    },
}

impl Config {
    /// Parse a (partial) TOML text over the defaults and validate it.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Config, ConfigError> {
        let config: Config = toml::from_str(text).map_err(|source| ConfigError::Parse {
            origin: origin.to_owned(),
            source,
        })?;
        config.validate(origin)?;
        Ok(config)
    }

    /// Load a (partial) TOML file over the defaults and validate it;
    /// `preset:NAME` is the built-in preset NAME (see [`crate::presets`]).
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        if let Some(name) = path.to_str().and_then(|p| p.strip_prefix("preset:")) {
            return crate::presets::named(name)
                .ok_or_else(|| ConfigError::UnknownPreset {
                    name: name.to_owned(),
                })?
                .config();
        }
        let read_err = |source| ConfigError::Read {
            path: path.display().to_string(),
            source,
        };
        let bytes = blimp_learn::files::read_capped(path, blimp_learn::files::MAX_CONFIG_BYTES)
            .map_err(read_err)?;
        let text = String::from_utf8(bytes).map_err(|_| {
            read_err(std::io::Error::new(
                std::io::ErrorKind::InvalidData,
                "not UTF-8 text",
            ))
        })?;
        Config::from_toml_str(&text, &path.display().to_string())
    }

    /// The defaults, or the file's settings over them.
    pub fn load_or_default(path: Option<&Path>) -> Result<Config, ConfigError> {
        match path {
            Some(p) => Config::load(p),
            None => {
                let config = Config::default();
                config.validate("defaults")?;
                Ok(config)
            }
        }
    }

    /// Check every section.
    pub fn validate(&self, origin: &str) -> Result<(), ConfigError> {
        self.sim.validate().map_err(|source| ConfigError::Sim {
            origin: origin.to_owned(),
            source,
        })?;
        self.filter
            .validate()
            .map_err(|source| ConfigError::Filter {
                origin: origin.to_owned(),
                source,
            })?;
        self.learn.validate().map_err(|source| ConfigError::Learn {
            origin: origin.to_owned(),
            source,
        })?;
        let highest = blimp_sim::plant::Plant::from_config(&self.sim).max_height_m();
        self.dp
            .validate_for(highest, self.flight.target_m)
            .map_err(|source| ConfigError::Dp {
                origin: origin.to_owned(),
                source,
            })?;
        let field = |source| ConfigError::Field {
            origin: origin.to_owned(),
            source,
        };
        self.learn_periods_in_whole_ticks().map_err(field)?;
        self.tabular.validate().map_err(field)?;
        self.gp.validate().map_err(field)?;
        self.epsilon.validate().map_err(field)?;
        self.pd2t2.validate().map_err(field)?;
        let hull_height = self.sim.hull.diameter_m + self.sim.hull.gondola_drop_m;
        self.flight
            .validate(self.sim.hall.ceiling_m - hull_height)
            .map_err(field)?;
        Ok(())
    }

    /// The learner's two periods are whole numbers of sensor periods
    /// (`[sim.sensor] rate_hz`, which the controllers of `fly` take as the
    /// gondola's rate too). A flight decides only when a reading has come
    /// (`blimp_flight::fly` rounds a controller's period to whole ticks), so
    /// 0.25 s at 10 Hz would fly as 0.2 s or 0.3 s while the discount and
    /// the exploration's persistence, which are per decision, stayed as set
    /// for 0.25 s.
    fn learn_periods_in_whole_ticks(&self) -> Result<(), FieldError> {
        let tick_s = 1.0 / self.sim.sensor.rate_hz;
        // Seconds for a message: 3 x 0.1 s reads as 0.3, not 0.30000000000000004.
        let seconds_text = |s: f64| blimp_core::readable_number((s * 1e6).round() / 1e6);
        let fields = Fields::section("learn");
        for (name, period_s) in [
            ("control_period_s", self.learn.control_period_s),
            ("hold_decision_period_s", self.learn.hold_decision_period_s),
        ] {
            if !blimp_flight::is_whole_ticks(period_s, tick_s) {
                return Err(fields.invalid(
                    name,
                    period_s,
                    format!(
                        "must be a whole number of the sensor's {} s periods ([sim.sensor] rate_hz = {}): \
                         a flight decides when a reading comes, so it would decide every {} s",
                        seconds_text(tick_s),
                        blimp_core::readable_number(self.sim.sensor.rate_hz),
                        seconds_text(
                            blimp_flight::ticks_in(period_s, tick_s).unwrap_or(1) as f64 * tick_s
                        ),
                    ),
                ));
            }
        }
        Ok(())
    }

    /// The configuration as TOML with every field commented with its meaning and unit.
    pub fn documented_toml(&self) -> Result<String, ConfigError> {
        let value = toml::Value::try_from(self).map_err(ConfigError::Serialise)?;
        let mut out = String::from(
            "# blimp-rl configuration. Every field is optional: a file passed with\n\
             # --config only needs the fields it changes.\n",
        );
        if let toml::Value::Table(table) = value {
            write_table(&mut out, &table);
        }
        Ok(out)
    }

    /// Every field of this configuration as a Markdown reference: a table
    /// per section (`[sim.hull]`, ...) of field, value and documentation,
    /// the page `docs/configuration.md` is (`blimp config --markdown`).
    pub fn markdown_reference(&self) -> Result<String, ConfigError> {
        let value = toml::Value::try_from(self).map_err(ConfigError::Serialise)?;
        let mut out = String::from(
            "# Configuration reference\n\n\
             Every field a configuration file may set, by section, with its default and\n\
             what it means (the same text `blimp config` prints as comments). A file\n\
             passed with `--config FILE` only needs the fields it changes; `blimp config\n\
             --config FILE` shows it merged over the defaults, and `--config preset:NAME`\n\
             takes a built-in preset (`blimp config --preset NAME` prints it). This page\n\
             is generated: `blimp config --markdown > docs/configuration.md`.\n",
        );
        if let toml::Value::Table(table) = value {
            write_markdown_table(&mut out, &table);
        }
        Ok(out)
    }
}

/// The documentation of a field by its dotted path (`sim.hull.length_m`):
/// the field's doc comment, if there is such a field.
pub fn field_doc(path: &str) -> Option<&'static str> {
    let (section, rest) = path.split_once('.')?;
    match section {
        "sim" => SimConfig::field_doc(rest),
        "filter" => FilterConfig::field_doc(rest),
        "flight" => FlightConfig::field_doc(rest),
        "learn" => LearnConfig::field_doc(rest),
        "dp" => DpConfig::field_doc(rest),
        "pd2t2" => Pd2T2Gains::field_doc(rest),
        "tabular" => TabularConfig::field_doc(rest),
        "gp" => GpQConfig::field_doc(rest),
        "epsilon" => EpsilonSchedule::field_doc(rest),
        _ => None,
    }
}

blimp_core::field_docs_from_doc_comments!(FlightConfig);

/// `doc` as TOML comment lines of at most 78 columns.
fn write_comment(out: &mut String, doc: &str) {
    let mut line = String::new();
    for word in doc.split_whitespace() {
        if !line.is_empty() && line.len() + 1 + word.len() > 76 {
            let _ = writeln!(out, "# {line}");
            line.clear();
        }
        if !line.is_empty() {
            line.push(' ');
        }
        line.push_str(word);
    }
    if !line.is_empty() {
        let _ = writeln!(out, "# {line}");
    }
}

/// One section of a configuration's TOML: its dotted path (empty at the
/// top) and its fields that are not sections, as `(key, dotted path, value)`.
struct Section<'a> {
    path: String,
    fields: Vec<(&'a str, String, &'a toml::Value)>,
}

/// Every section of `table` under `prefix`, each before its subsections,
/// in the table's order.
fn sections<'a>(prefix: &str, table: &'a toml::map::Map<String, toml::Value>) -> Vec<Section<'a>> {
    let mut fields = vec![];
    let mut subtables = vec![];
    for (key, value) in table {
        let path = if prefix.is_empty() {
            key.clone()
        } else {
            format!("{prefix}.{key}")
        };
        match value {
            toml::Value::Table(t) => subtables.push((path, t)),
            _ => fields.push((key.as_str(), path, value)),
        }
    }
    let mut all = vec![Section {
        path: prefix.to_string(),
        fields,
    }];
    for (path, t) in subtables {
        all.extend(sections(&path, t));
    }
    all
}

/// The documented TOML of every section of `table` (see [`Config::documented_toml`]).
fn write_table(out: &mut String, table: &toml::map::Map<String, toml::Value>) {
    for section in sections("", table) {
        if !section.path.is_empty() {
            // Writing to a String cannot fail.
            let _ = writeln!(out, "\n[{}]", section.path);
        }
        for (key, path, value) in section.fields {
            write_comment(out, field_doc(&path).unwrap_or("(undocumented)"));
            let _ = writeln!(out, "{key} = {value}");
        }
    }
}

/// Every section of `table` with fields as a Markdown table of field,
/// value and documentation (see [`Config::markdown_reference`]).
fn write_markdown_table(out: &mut String, table: &toml::map::Map<String, toml::Value>) {
    for section in sections("", table) {
        if section.fields.is_empty() {
            continue;
        }
        // Writing to a String cannot fail.
        let _ = writeln!(
            out,
            "\n## `[{}]`\n\n| field | default | meaning |\n|---|---|---|",
            section.path
        );
        for (key, path, value) in section.fields {
            // One line per row: the doc comment's lines joined, and a `|`
            // in it escaped so it does not end the cell.
            let doc = field_doc(&path)
                .unwrap_or("(undocumented)")
                .split_whitespace()
                .collect::<Vec<_>>()
                .join(" ")
                .replace('|', "\\|");
            let shown = value.to_string().replace('|', "\\|");
            let _ = writeln!(out, "| `{key}` | `{shown}` | {doc} |");
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn leaf_paths(prefix: &str, value: &toml::Value, out: &mut Vec<String>) {
        if let toml::Value::Table(t) = value {
            for (k, v) in t {
                let path = if prefix.is_empty() {
                    k.clone()
                } else {
                    format!("{prefix}.{k}")
                };
                leaf_paths(&path, v, out);
            }
        } else {
            out.push(prefix.to_owned());
        }
    }

    #[test]
    fn the_configuration_reference_in_docs_is_current() {
        let page = Config::default()
            .markdown_reference()
            .expect("the defaults serialise");
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../docs/configuration.md");
        let committed = std::fs::read_to_string(path).unwrap_or_default();
        assert!(
            committed == page,
            "docs/configuration.md is not the defaults' reference: run `cargo run --release -- config --markdown > docs/configuration.md`"
        );
        assert!(page.contains("| `control_period_s` | `0.5` |"), "{page}");
        assert!(page.contains("## `[sim.hull]`"), "{page}");
    }

    #[test]
    fn every_field_is_documented_and_the_documented_toml_round_trips() {
        let config = Config::default();
        let value = toml::Value::try_from(&config).expect("serialisable");
        let mut paths = vec![];
        leaf_paths("", &value, &mut paths);
        assert!(paths.len() > 30);
        for path in &paths {
            assert!(field_doc(path).is_some(), "{path} has no documentation");
        }
        let text = config.documented_toml().expect("documented");
        assert!(!text.contains("(undocumented)"));
        let back = Config::from_toml_str(&text, "round trip").expect("parses");
        assert_eq!(back, config);
    }

    #[test]
    fn partial_files_override_only_what_they_name() {
        let config = Config::from_toml_str("[sim.hull]\nlength_m = 2.0\n", "test").expect("valid");
        assert_eq!(config.sim.hull.length_m, 2.0);
        assert_eq!(config.sim.hull.diameter_m, 0.6);
        assert_eq!(config.flight, FlightConfig::default());
    }

    #[test]
    fn bad_values_name_the_field_and_the_value() {
        let message = |text: &str| {
            let error = Config::from_toml_str(text, "bad.toml").expect_err("must be refused");
            let mut chain = error.to_string();
            let mut source = std::error::Error::source(&error);
            while let Some(cause) = source {
                chain = format!("{chain}: {cause}");
                source = cause.source();
            }
            chain
        };
        let m = message("[sim.hull]\nlengthh_m = 2.0\n");
        assert!(m.contains("lengthh_m"), "{m}");
        let m = message("[sim.hull]\nlength_m = \"long\"\n");
        assert!(m.contains("length_m") && m.contains("bad.toml"), "{m}");
        let m = message("[sim.sensor]\nrate_hz = 0.0\n");
        assert!(m.contains("sim.sensor.rate_hz = 0"), "{m}");
        let m = message("[sim.hall]\nceiling_m = -1.0\n");
        assert!(m.contains("sim.hall.ceiling_m = -1"), "{m}");
        let m = message("[sim.hull]\ntrim_net_lift_n = 10.0\n");
        assert!(m.contains("sim.hull.trim_net_lift_n = 10"), "{m}");
        let m = message("[flight]\ntarget_m = 7.0\n");
        assert!(m.contains("flight.target_m = 7"), "{m}");
        let m = message("[filter]\ngate_sigma = -2.0\n");
        assert!(m.contains("filter.gate_sigma = -2"), "{m}");
        // Values that used to hang or exhaust memory (issue 13, "Config").
        let m = message("[learn]\ngamma = 0.999999\n");
        assert!(
            m.contains("learn.gamma = 0.999999") && m.contains("1000 steps"),
            "{m}"
        );
        let m = message("[learn]\ncontrol_period_s = 1e6\n");
        assert!(m.contains("learn.control_period_s = 1000000"), "{m}");
        // Periods the flight would round to whole sensor ticks.
        let m = message("[learn]\nhold_decision_period_s = 0.05\n");
        assert!(
            m.contains("learn.hold_decision_period_s = 0.05")
                && m.contains("0.1 s periods")
                && m.contains("decide every 0.1 s"),
            "{m}"
        );
        let m = message("[learn]\ncontrol_period_s = 0.25\n");
        assert!(
            m.contains("learn.control_period_s = 0.25") && m.contains("decide every 0.3 s"),
            "{m}"
        );
        let faster = "[sim.sensor]\nrate_hz = 20.0\n[learn]\ncontrol_period_s = 0.25\nhold_decision_period_s = 0.05\n";
        assert!(Config::from_toml_str(faster, "fast.toml").is_ok());
        let odd = "[learn]\ncontrol_period_s = 0.3\nhold_decision_period_s = 0.3\n";
        assert!(
            Config::from_toml_str(odd, "odd.toml").is_ok(),
            "0.3 s is three 0.1 s ticks"
        );
        let m = message("[gp]\ncandidates = 100000000\n");
        assert!(m.contains("gp.candidates = 100000000"), "{m}");
        let m = message("[gp]\nbudget = 1000000\n");
        assert!(m.contains("gp.budget = 1000000"), "{m}");
        let m = message("[tabular]\nd_min_m = -inf\n");
        assert!(m.contains("tabular.d_min_m = -inf"), "{m}");
        let m = message("[tabular]\nd_cells = 1000000000\n");
        assert!(m.contains("tabular.d_cells = 1000000000"), "{m}");
    }
}
