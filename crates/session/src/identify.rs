//! `blimp identify`: run folders in, a configuration of the blimp that flew
//! them out, with its uncertainties, a validation and a figure.
//!
//! Reads what `blimp fly` and `blimp sim` write (`readings.csv`,
//! `trace.csv`, `summary.json`, `config.toml`; see docs/files.md), checks
//! that the flights excite every parameter, fits with
//! [`blimp_identify::fit`], and validates the result on a held-out flight
//! (or the last 30% of the last one) by open-loop prediction against the
//! readings, beside the base configuration's simulator.

use std::fs::File;
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};

use blimp_core::provenance::Header;
use blimp_identify::{
    fit, per_mass, predict, Command, DelayFit, Estimate, Excitation, FitError, FitOptions, Flight,
    Model, Params, Reading,
};
use serde::{Deserialize, Serialize};

use crate::config::{Config, ConfigError};
use crate::live_log::{READINGS, TRACE_WITHOUT_TRUTH};

/// `format` of the summary `blimp identify` writes.
pub const IDENTIFY_SUMMARY_FORMAT: &str = "blimp-rl identify summary";

/// Rows a log may hold at most: 2,000,000 readings are 55 h at 10 Hz.
/// A longer file is not a flight log and is not read into memory.
pub const MAX_LOG_ROWS: usize = 2_000_000;

/// Share of the last flight held out for validation when no `--validate`
/// flight is given (its last 30%, by time in the air).
pub const HELD_OUT_SHARE: f64 = 0.3;

/// Windows of the open-loop validation, seconds.
pub const HORIZONS_S: [f64; 2] = [10.0, 30.0];

/// A relative standard deviation at or below this is "well identified":
/// two standard deviations within 10%.
pub const WELL_IDENTIFIED: f64 = 0.05;

/// The run summaries a flight log may come with, and the newest version of each this build reads.
const FLIGHT_SUMMARIES: [(&str, u32); 3] = [
    (crate::fly::FLY_SUMMARY_FORMAT, 1),
    (crate::simulate::SIM_SUMMARY_FORMAT, 1),
    (
        crate::learn::LEARN_SUMMARY_FORMAT,
        crate::learn::LEARN_SUMMARY_VERSION,
    ),
];

/// Why a configuration could not be identified.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum IdentifyError {
    /// A run folder that is not there.
    #[error("{}: no such folder (give the run folders of the flights to fit)", dir.display())]
    NotAFolder {
        /// The path given.
        dir: PathBuf,
    },
    /// A run folder without readings.
    #[error("{}: no readings (no trace.csv, or neither a readings.csv nor a trace.csv with readings); blimp identify reads the run folders of `blimp fly`, `blimp sim` and `blimp learn`", dir.display())]
    NoReadings {
        /// The folder.
        dir: PathBuf,
    },
    /// A run folder without the commands.
    #[error("{}: no trace.csv, so the commands the flight applied are unknown", dir.display())]
    NoTrace {
        /// The folder.
        dir: PathBuf,
    },
    /// A file could not be read.
    #[error("cannot read {}", path.display())]
    Read {
        /// The file.
        path: PathBuf,
        /// Why.
        #[source]
        source: std::io::Error,
    },
    /// A log's columns are not those this build writes.
    #[error("{}: its columns are `{found}`, but this blimp-rl reads `{expected}`: the log was written by another format version", path.display())]
    Columns {
        /// The file.
        path: PathBuf,
        /// Its header.
        found: String,
        /// What this build reads.
        expected: String,
    },
    /// The run summary is of another kind or a newer version.
    #[error("{}: written as `{format}` version {version}; blimp identify reads the summaries of blimp fly, sim and learn up to this build's versions", path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// Its format.
        format: String,
        /// Its version.
        version: u32,
    },
    /// A row that is not one.
    #[error("{}, line {line}: {reason}", path.display())]
    Row {
        /// The file.
        path: PathBuf,
        /// The line, from 1.
        line: usize,
        /// What is wrong.
        reason: String,
    },
    /// A log longer than any flight.
    #[error("{}: more than {MAX_LOG_ROWS} rows; that is not a flight log", path.display())]
    TooLong {
        /// The file.
        path: PathBuf,
    },
    /// The flights do not excite every parameter.
    #[error("the flights cannot identify the model: {}; fly `blimp fly --controller excite` (or `blimp sim --controller excite`) for 150 s", missing.join("; "))]
    NotExcited {
        /// What is missing, each with the parameter it would identify.
        missing: Vec<String>,
    },
    /// The fit failed.
    #[error("the fit failed")]
    Fit(#[from] FitError),
    /// The identified configuration cannot be written as TOML.
    #[error("the identified configuration cannot be written as TOML: {0}")]
    Toml(String),
    /// A configuration (base, truth or the identified one) is invalid.
    #[error("configuration {what}")]
    Config {
        /// Which.
        what: String,
        /// Why (boxed: a configuration error is large).
        #[source]
        source: Box<ConfigError>,
    },
}

/// What to identify from.
#[derive(Debug, Clone)]
pub struct IdentifySettings {
    /// The flights to fit (run folders).
    pub runs: Vec<PathBuf>,
    /// A held-out flight to validate on; without it, the last 30% of the last run.
    pub validate: Option<PathBuf>,
    /// The configuration whose hull geometry and hall are taken as known
    /// and whose parameters the fit starts from; without it, the first
    /// run's config.toml, else the defaults.
    pub base: Option<PathBuf>,
    /// A configuration known to be the blimp's (a simulator's), to compare with.
    pub truth: Option<PathBuf>,
    /// The fit's settings.
    pub options: FitOptions,
}

/// One quantity a height sensor sees, identified and compared.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Quantity {
    /// What it is (a force per effective mass, or a parameter on its own).
    pub quantity: String,
    /// Unit.
    pub unit: String,
    /// The identified model's.
    pub identified: f64,
    /// The base configuration's (where the fit started).
    pub base: f64,
    /// The truth's, with `--truth`.
    pub truth: Option<f64>,
    /// `identified / truth - 1`, with `--truth`.
    pub error: Option<f64>,
}

/// The open-loop validation at one horizon.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct Validation {
    /// Window length, seconds.
    pub horizon_s: f64,
    /// Windows scored.
    pub windows: usize,
    /// RMS of readings minus the identified model's prediction, metres.
    pub identified_rms_m: f64,
    /// The same for the base configuration's simulator, metres.
    pub base_rms_m: f64,
    /// The same for the true model (`--truth`): the floor no model beats,
    /// set by the gusts and the sensor noise, metres.
    pub truth_rms_m: Option<f64>,
}

/// What happened to the readings of the fitted flights.
#[derive(Debug, Clone, Copy, Serialize, Deserialize)]
pub struct ReadingCounts {
    /// In the likelihood.
    pub used: usize,
    /// Left out as spikes (false echoes).
    pub spikes: usize,
    /// Without an echo.
    pub missing: usize,
    /// Refused by the flight's filter (stuck, invalid, implausible).
    pub refused: usize,
}

/// `summary.json` of `blimp identify`.
#[derive(Debug, Clone, Serialize, Deserialize)]
pub struct IdentifyReport {
    /// Format, version and what made it.
    #[serde(flatten)]
    pub header: Header,
    /// The fitted flights.
    pub flights: Vec<String>,
    /// The validation flight, and from when it was scored (seconds on its clock).
    pub validated_on: (String, f64),
    /// What the fitted flights held of each kind of excitation.
    pub excitation: Excitation,
    /// Every fitted parameter, with its uncertainty.
    pub estimates: Vec<Estimate>,
    /// The delay from a command to the readings chosen, seconds.
    pub delay_s: f64,
    /// The fit at each delay tried: its likelihood, its lag, and whether
    /// the flights can tell it from the chosen one.
    pub by_delay: Vec<DelayFit>,
    /// The delay plus the motor lag, least and greatest over the delays the
    /// flights cannot tell apart, seconds: what they determine when they
    /// cannot split the two.
    pub response_time_range_s: (f64, f64),
    /// What a height sensor sees, identified, at the base and (with `--truth`) true.
    pub quantities: Vec<Quantity>,
    /// Open-loop prediction on the validation flight.
    pub validation: Vec<Validation>,
    /// The standard deviation of a reading the fit found (the sensor-noise floor), metres.
    pub reading_std_m: f64,
    /// The fitted flights' readings.
    pub readings: ReadingCounts,
    /// Parameters determined within 10% (two standard deviations).
    pub well_identified: Vec<String>,
    /// The others, each with the excitation that would pin it down and how
    /// many flights like these would (the bound falls as one over the square
    /// root of the readings).
    pub poorly_identified: Vec<(String, String)>,
    /// Nelder-Mead iterations.
    pub iterations: u64,
}

/// What `blimp identify` makes.
#[derive(Debug, Clone)]
pub struct IdentifyOutcome {
    /// The identified configuration (the base with the fitted values).
    pub config: Config,
    /// Its report.
    pub report: IdentifyReport,
    /// The validation flight, with the identified and the base model's
    /// stitched 30 s predictions (time, height), for the figure.
    pub drawn: DrawnValidation,
}

/// The validation flight as the figure draws it.
#[derive(Debug, Clone, Default)]
pub struct DrawnValidation {
    /// Readings used: (time, range).
    pub readings: Vec<(f64, f64)>,
    /// The commands: (time, command).
    pub commands: Vec<(f64, f64)>,
    /// The identified model's predictions.
    pub identified: Vec<(f64, f64)>,
    /// The base model's predictions.
    pub base: Vec<(f64, f64)>,
}

fn read_err(path: &Path) -> impl FnOnce(std::io::Error) -> IdentifyError + '_ {
    move |source| IdentifyError::Read {
        path: path.to_path_buf(),
        source,
    }
}

/// The rows of a CSV log after its header, which must start with `expected`.
fn csv_rows(path: &Path, expected: &[&str]) -> Result<(Vec<String>, Vec<String>), IdentifyError> {
    let file = File::open(path).map_err(read_err(path))?;
    let mut lines = BufReader::new(file).lines();
    let header = match lines.next() {
        Some(line) => line.map_err(read_err(path))?,
        None => String::new(),
    };
    let columns: Vec<String> = header.split(',').map(str::to_string).collect();
    if columns.len() < expected.len() || columns.iter().zip(expected).any(|(a, b)| a != b) {
        return Err(IdentifyError::Columns {
            path: path.to_path_buf(),
            found: header,
            expected: expected.join(","),
        });
    }
    let mut rows = Vec::new();
    for line in lines {
        if rows.len() >= MAX_LOG_ROWS {
            return Err(IdentifyError::TooLong {
                path: path.to_path_buf(),
            });
        }
        let line = line.map_err(read_err(path))?;
        if !line.is_empty() {
            rows.push(line);
        }
    }
    Ok((columns, rows))
}

fn number(path: &Path, line: usize, name: &str, text: &str) -> Result<f64, IdentifyError> {
    text.parse::<f64>()
        .ok()
        .filter(|x| x.is_finite())
        .ok_or_else(|| IdentifyError::Row {
            path: path.to_path_buf(),
            line,
            reason: format!("{name} `{text}` is not a finite number"),
        })
}

/// The flight logged in run folder `dir`.
pub fn read_flight(dir: &Path) -> Result<Flight, IdentifyError> {
    if !dir.is_dir() {
        return Err(IdentifyError::NotAFolder {
            dir: dir.to_path_buf(),
        });
    }
    let readings_path = dir.join("readings.csv");
    let trace_path = dir.join("trace.csv");
    if !trace_path.is_file() {
        return Err(if readings_path.is_file() {
            IdentifyError::NoTrace {
                dir: dir.to_path_buf(),
            }
        } else {
            IdentifyError::NoReadings {
                dir: dir.to_path_buf(),
            }
        });
    }
    let summary_path = dir.join("summary.json");
    if summary_path.is_file() {
        let text = std::fs::read_to_string(&summary_path).map_err(read_err(&summary_path))?;
        let header: Header = serde_json::from_str(&text).map_err(|e| IdentifyError::Row {
            path: summary_path.clone(),
            line: e.line(),
            reason: e.to_string(),
        })?;
        let known = FLIGHT_SUMMARIES
            .iter()
            .any(|(format, newest)| header.format == *format && header.version <= *newest);
        if !known {
            return Err(IdentifyError::Format {
                path: summary_path,
                format: header.format,
                version: header.version,
            });
        }
    }
    let (readings, commands) = if readings_path.is_file() {
        (read_readings(&readings_path)?, read_decisions(&trace_path)?)
    } else {
        read_ticks(dir, &trace_path)?
    };
    for (name, times) in [
        (
            "readings.csv",
            readings.iter().map(|r| r.t_s).collect::<Vec<_>>(),
        ),
        ("trace.csv", commands.iter().map(|c| c.t_s).collect()),
    ] {
        if let Some(k) = times.windows(2).position(|w| w[1] < w[0]) {
            return Err(IdentifyError::Row {
                path: dir.join(name),
                line: k + 3,
                reason: "time goes backwards".to_string(),
            });
        }
    }
    Ok(Flight {
        name: dir.display().to_string(),
        readings,
        commands,
    })
}

/// `readings.csv` of the streamed logs (`blimp fly`, `blimp learn`).
fn read_readings(path: &Path) -> Result<Vec<Reading>, IdentifyError> {
    let (_, rows) = csv_rows(path, &READINGS)?;
    let mut readings = Vec::with_capacity(rows.len());
    let mut arrivals = Vec::with_capacity(rows.len());
    for (k, row) in rows.iter().enumerate() {
        let line = k + 2;
        let fields: Vec<&str> = row.split(',').collect();
        let [vehicle_t, flight_t, range, _, outcome] = fields[..] else {
            return Err(IdentifyError::Row {
                path: path.to_path_buf(),
                line,
                reason: format!("{} fields, {} expected", fields.len(), READINGS.len()),
            });
        };
        let range_m = if range.is_empty() {
            None
        } else {
            Some(number(path, line, "range_m", range)?)
        };
        readings.push(Reading {
            t_s: number(path, line, "vehicle_t_s", vehicle_t)?,
            range_m,
            refused: refused(outcome),
        });
        arrivals.push(number(path, line, "flight_t_s", flight_t)?);
    }
    // A reading is stamped twice: when the gondola took it (its clock,
    // evenly spaced) and when the flight loop had it (the controller's
    // clock, the commands' clock, with the link's jitter and a tick's
    // rounding). The gondola's stamps moved onto the controller's clock by
    // their median offset keep the even spacing; what latency is left is
    // the fit's delay.
    let mut offsets: Vec<f64> = readings
        .iter()
        .zip(&arrivals)
        .map(|(r, arrived)| arrived - r.t_s)
        .collect();
    offsets.sort_by(f64::total_cmp);
    let offset = offsets.get(offsets.len() / 2).copied().unwrap_or(0.0);
    for r in &mut readings {
        r.t_s += offset;
    }
    Ok(readings)
}

/// Whether the flight's filter refused a reading as no evidence of the
/// height (a spike it gated is left to the fit's own gate).
fn refused(outcome: &str) -> bool {
    matches!(outcome, "invalid" | "implausible" | "repeated")
}

/// A motor command from a log's `action` field.
fn command(path: &Path, line: usize, text: &str) -> Result<f64, IdentifyError> {
    let command = number(path, line, "action", text)?;
    if !(-1.0..=1.0).contains(&command) {
        return Err(IdentifyError::Row {
            path: path.to_path_buf(),
            line,
            reason: format!("action {command} is not a motor command"),
        });
    }
    Ok(command)
}

/// The rows of `path` split into fields, each row as long as the header.
fn fields_of(
    path: &Path,
    columns: &[String],
    rows: &[String],
) -> Result<Vec<Vec<String>>, IdentifyError> {
    rows.iter()
        .enumerate()
        .map(|(k, row)| {
            let fields: Vec<String> = row.split(',').map(str::to_string).collect();
            if fields.len() == columns.len() {
                Ok(fields)
            } else {
                Err(IdentifyError::Row {
                    path: path.to_path_buf(),
                    line: k + 2,
                    reason: format!("{} fields, {} expected", fields.len(), columns.len()),
                })
            }
        })
        .collect()
}

fn column(path: &Path, columns: &[String], name: &str) -> Result<usize, IdentifyError> {
    columns
        .iter()
        .position(|c| c == name)
        .ok_or_else(|| IdentifyError::Columns {
            path: path.to_path_buf(),
            found: columns.join(","),
            expected: format!("t_s,...,{name},..."),
        })
}

/// `trace.csv` of the streamed logs: a row per decision, its command
/// applied from its time on. Both of its layouts (with and without a true
/// state) start with `t_s`; the command is the `action` column.
fn read_decisions(path: &Path) -> Result<Vec<Command>, IdentifyError> {
    let (columns, rows) = csv_rows(path, &TRACE_WITHOUT_TRUTH[..1])?;
    let action = column(path, &columns, "action")?;
    fields_of(path, &columns, &rows)?
        .iter()
        .enumerate()
        .map(|(k, fields)| {
            Ok(Command {
                t_s: number(path, k + 2, "t_s", &fields[0])?,
                command: command(path, k + 2, &fields[action])?,
            })
        })
        .collect()
}

/// `trace.csv` of `blimp sim`: a row per tick ending at `t_s`, with the
/// tick's reading and the command applied during it (decided at the
/// tick's start, the previous row's time).
fn read_ticks(dir: &Path, path: &Path) -> Result<(Vec<Reading>, Vec<Command>), IdentifyError> {
    let (columns, rows) = csv_rows(path, &TRACE_WITHOUT_TRUTH[..1])?;
    let (Ok(reading), Ok(outcome)) = (
        column(path, &columns, "reading_m"),
        column(path, &columns, "reading_outcome"),
    ) else {
        return Err(IdentifyError::NoReadings {
            dir: dir.to_path_buf(),
        });
    };
    let action = column(path, &columns, "action")?;
    let mut readings = Vec::with_capacity(rows.len());
    let mut commands = Vec::with_capacity(rows.len());
    let mut tick_start = 0.0;
    for (k, fields) in fields_of(path, &columns, &rows)?.iter().enumerate() {
        let line = k + 2;
        let t_s = number(path, line, "t_s", &fields[0])?;
        commands.push(Command {
            t_s: tick_start,
            command: command(path, line, &fields[action])?,
        });
        tick_start = t_s;
        if fields[outcome] == "none" {
            continue;
        }
        let range_m = if fields[reading].is_empty() {
            None
        } else {
            Some(number(path, line, "reading_m", &fields[reading])?)
        };
        readings.push(Reading {
            t_s,
            range_m,
            refused: refused(&fields[outcome]),
        });
    }
    Ok((readings, commands))
}

fn load(path: &Path, what: &str) -> Result<Config, IdentifyError> {
    Config::load(path).map_err(|source| IdentifyError::Config {
        what: format!("{what} {}", path.display()),
        source: Box::new(source),
    })
}

/// The excitation that pins a parameter down, for the report.
fn advice(key: &str) -> &'static str {
    match key {
        // A draught and a net lift are the same force: only time (or still
        // air) averages the draughts out (docs/flying.md).
        "sim.hull.trim_net_lift_n" => "a longer flight, or several, in as still air as you can",
        "sim.scenario.lift_drift_n_per_s" => "a longer flight: a drift shows over minutes",
        "sim.motors.max_thrust_per_motor_n" => "climb at full command until the speed settles",
        "sim.motors.reverse_thrust_ratio" => {
            "descend at full reverse command until the speed settles"
        }
        "sim.motors.dead_zone" => "hold commands just above and below the dead zone",
        "sim.motors.lag_s" => "sharper reversals at full command",
        "sim.hull.drag_coefficient" => {
            "climbs and descents at several commands: quadratic drag shows at speed"
        }
        "sim.hull.linear_damping_n_s_per_m" => {
            "slow drifts at small commands: linear damping shows at low speed"
        }
        "sim.gust.force_std_n" | "sim.gust.correlation_time_s" => "a longer flight, or several",
        _ => "more readings",
    }
}

/// How many flights like the `flights` fitted would bring a parameter of
/// relative standard deviation `relative_std` within [`WELL_IDENTIFIED`]
/// (the Cramér-Rao bound falls as one over the square root of the
/// readings); `None` when the flights do not determine it at all.
fn flights_needed(relative_std: Option<f64>, flights: usize) -> Option<u64> {
    let r = relative_std.filter(|r| r.is_finite())?;
    let factor = (r / WELL_IDENTIFIED).powi(2);
    Some((factor * flights.max(1) as f64).ceil().min(1e6) as u64)
}

/// Fit the configuration of the blimp that flew `settings.runs`.
pub fn identify(settings: &IdentifySettings) -> Result<IdentifyOutcome, IdentifyError> {
    let mut flights = settings
        .runs
        .iter()
        .map(|dir| read_flight(dir))
        .collect::<Result<Vec<_>, _>>()?;
    let base = match (&settings.base, settings.runs.first()) {
        (Some(path), _) => load(path, "--config")?,
        (None, Some(first)) if first.join("config.toml").is_file() => {
            load(&first.join("config.toml"), "of the flight")?
        }
        _ => Config::default(),
    };
    let truth = settings
        .truth
        .as_deref()
        .map(|p| load(p, "--truth"))
        .transpose()?;
    // The validation flight, and from when on it is scored.
    let (validation, from_s) = match &settings.validate {
        Some(dir) => (read_flight(dir)?, 0.0),
        None => {
            let last = flights.pop().ok_or(FitError::NoData)?;
            let start = last.lift_off().map_or(0.0, |i| last.readings[i].t_s);
            let split = start + (1.0 - HELD_OUT_SHARE) * last.airborne_s();
            flights.push(last.until(split));
            (last, split)
        }
    };
    let excitation = Excitation::of(&flights);
    let missing = excitation.missing();
    if !missing.is_empty() {
        return Err(IdentifyError::NotExcited { missing });
    }
    let start = Params::from_sim(&base.sim);
    let identified = fit(&flights, &base.sim, start, &settings.options)?;
    let mut config = base.clone();
    config.sim = identified.params.apply(&base.sim);
    let total = (identified.used + identified.gated + identified.missing).max(1) as f64;
    let dropout = identified.missing as f64 / total;
    // The fit's share is of the echoes; the simulator's, of every reading.
    config.sim.sensor.spike_probability = identified.spike_probability * (1.0 - dropout);
    config.sim.sensor.dropout_probability = dropout;
    config
        .validate("the identified model")
        .map_err(|source| IdentifyError::Config {
            what: "identified".to_string(),
            source: Box::new(source),
        })?;

    let fitted_model = Model::new(&identified.params, &base.sim);
    let base_model = Model::new(&start, &base.sim);
    let truth_model = truth
        .as_ref()
        .map(|t| Model::new(&Params::from_sim(&t.sim), &t.sim));
    let validation_rows = HORIZONS_S
        .iter()
        .map(|&horizon| {
            let fitted = predict(&fitted_model, &validation, from_s, horizon);
            let at_base = predict(&base_model, &validation, from_s, horizon);
            Validation {
                horizon_s: horizon,
                windows: fitted.windows,
                identified_rms_m: fitted.rms_m,
                base_rms_m: at_base.rms_m,
                truth_rms_m: truth_model
                    .as_ref()
                    .map(|m| predict(m, &validation, from_s, horizon).rms_m),
            }
        })
        .collect();
    let (least, chosen, greatest) = identified.response_time_s();
    let identified_per_mass = per_mass(&config.sim);
    let base_per_mass = per_mass(&base.sim);
    let truth_per_mass = truth.as_ref().map(|t| per_mass(&t.sim));
    let quantities = identified_per_mass
        .iter()
        .enumerate()
        .map(|(k, (name, unit, value))| {
            let true_value = truth_per_mass.as_ref().map(|t| t[k].2);
            Quantity {
                quantity: name.to_string(),
                unit: unit.to_string(),
                identified: *value,
                base: base_per_mass[k].2,
                truth: true_value,
                error: true_value.filter(|t| *t != 0.0).map(|t| value / t - 1.0),
            }
        })
        .chain(std::iter::once({
            // The simulator has no delay: the truth's response time is its lag.
            let true_lag = truth.as_ref().map(|t| t.sim.motors.lag_s);
            Quantity {
                quantity: "motor lag + delay".to_string(),
                unit: "s".to_string(),
                identified: chosen,
                base: base.sim.motors.lag_s,
                truth: true_lag,
                error: true_lag.map(|t| chosen / t - 1.0),
            }
        }))
        .collect();
    let mut well_identified = Vec::new();
    let mut poorly_identified = Vec::new();
    for e in &identified.estimates {
        match e.relative_std() {
            Some(r) if r <= WELL_IDENTIFIED => well_identified.push(e.key.clone()),
            r => poorly_identified.push((
                e.key.clone(),
                format!(
                    "{}{}",
                    advice(&e.key),
                    flights_needed(r, flights.len()).map_or(String::new(), |n| format!(
                        "; or about {n} flights like these"
                    ))
                ),
            )),
        }
    }
    let drawn = drawn_validation(&validation, from_s, &fitted_model, &base_model);
    let report = IdentifyReport {
        header: Header::new(IDENTIFY_SUMMARY_FORMAT, 2),
        flights: flights.iter().map(|f| f.name.clone()).collect(),
        validated_on: (validation.name.clone(), from_s),
        excitation,
        estimates: identified.estimates,
        delay_s: identified.params.delay_s,
        by_delay: identified.by_delay,
        response_time_range_s: (least, greatest),
        quantities,
        validation: validation_rows,
        reading_std_m: identified.params.reading_std_m,
        readings: ReadingCounts {
            used: identified.used,
            spikes: identified.gated,
            missing: identified.missing,
            refused: identified.refused,
        },
        well_identified,
        poorly_identified,
        iterations: identified.iterations,
    };
    Ok(IdentifyOutcome {
        config,
        report,
        drawn,
    })
}

/// The validation flight and both models' back-to-back 30 s predictions.
fn drawn_validation(flight: &Flight, from_s: f64, fitted: &Model, base: &Model) -> DrawnValidation {
    let horizon = HORIZONS_S[HORIZONS_S.len() - 1];
    let stitched = |model: &Model| -> Vec<(f64, f64)> {
        let points = blimp_identify::fit::predicted_points(model, flight, from_s, horizon);
        points
            .into_iter()
            .map(|(i, h)| (flight.readings[i].t_s, h))
            .collect()
    };
    DrawnValidation {
        readings: flight
            .readings
            .iter()
            .filter(|r| r.t_s >= from_s && !r.refused)
            .filter_map(|r| r.range_m.map(|h| (r.t_s, h)))
            .collect(),
        commands: flight
            .commands
            .iter()
            .filter(|c| c.t_s >= from_s)
            .map(|c| (c.t_s, c.command))
            .collect(),
        identified: stitched(fitted),
        base: stitched(base),
    }
}

/// The identified configuration as a TOML file: the whole `[sim]` section,
/// each fitted value with its uncertainty and the flights it came from.
pub fn config_text(outcome: &IdentifyOutcome) -> Result<String, IdentifyError> {
    #[derive(Serialize)]
    struct SimOnly<'a> {
        sim: &'a blimp_sim::SimConfig,
    }
    let body = toml::to_string(&SimOnly {
        sim: &outcome.config.sim,
    })
    .map_err(|e| IdentifyError::Toml(e.to_string()))?;
    let report = &outcome.report;
    let mut text = format!(
        "# The blimp identified by `blimp identify` (blimp-rl {}, commit {}) from\n# {}.\n",
        report.header.made_by.blimp_version,
        report.header.made_by.commit,
        report.flights.join(", ")
    );
    text += "# Forces are relative to the effective mass of this hull's geometry (a\n\
             # height sensor sees only accelerations); geometry, hall and sensor\n\
             # rate are the base configuration's. `blimp --config THIS_FILE ...` flies it.\n";
    for v in &report.validation {
        text += &format!(
            "# Open-loop prediction over {:.0} s on {}: {:.1} cm RMS (the base model: {:.1} cm).\n",
            v.horizon_s,
            report.validated_on.0,
            100.0 * v.identified_rms_m,
            100.0 * v.base_rms_m
        );
    }
    text += &format!(
        "# Delay from command to reading: {:.1} s.\n\n",
        report.delay_s
    );
    let mut section = String::new();
    for line in body.lines() {
        if let Some(name) = line.strip_prefix('[').and_then(|l| l.strip_suffix(']')) {
            section = name.to_string();
        }
        let key = line
            .split_once(" = ")
            .map(|(k, _)| format!("{section}.{k}"));
        let estimate = key
            .as_deref()
            .and_then(|k| report.estimates.iter().find(|e| e.key == k));
        text += line;
        match (estimate, key.as_deref()) {
            (Some(e), Some("sim.sensor.noise_std_m")) => {
                text += &format!(
                    "  # identified: a reading's std {:.4} m with quantisation, {}",
                    e.value,
                    uncertainty(e)
                );
            }
            (Some(e), _) => text += &format!("  # identified, {}", uncertainty(e)),
            (None, Some("sim.sensor.spike_probability")) => {
                text += &format!(
                    "  # measured: {} of the readings were false echoes",
                    report.readings.spikes
                );
            }
            (None, Some("sim.sensor.dropout_probability")) => {
                text += &format!(
                    "  # measured: {} of the readings had no echo",
                    report.readings.missing
                );
            }
            _ => {}
        }
        text += "\n";
    }
    Ok(text)
}

fn uncertainty(e: &Estimate) -> String {
    match (e.std, e.relative_std()) {
        (Some(s), Some(r)) => format!("+- {s:.3e} (1 sigma, {:.1}%)", 100.0 * r),
        _ => "not determined by the flights".to_string(),
    }
}

impl std::fmt::Display for IdentifyReport {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(
            f,
            "identified from {} flight(s), {} readings ({} false echoes and {} without an echo left out); delay {:.1} s",
            self.flights.len(),
            self.readings.used,
            self.readings.spikes,
            self.readings.missing,
            self.delay_s
        )?;
        let (least, greatest) = self.response_time_range_s;
        if greatest - least > 1e-3 {
            writeln!(
                f,
                "the flights cannot split the delay from the motor lag: their sum is {:.2}-{:.2} s over delays of {}",
                least,
                greatest,
                self.by_delay
                    .iter()
                    .filter(|d| d.consistent)
                    .map(|d| format!("{:.2} s (lag {:.2} s)", d.delay_s, d.lag_s))
                    .collect::<Vec<_>>()
                    .join(", ")
            )?;
        }
        writeln!(
            f,
            "{:<26} {:>12} {:>12} {:>12}",
            "quantity", "identified", "base", "truth"
        )?;
        for q in &self.quantities {
            let truth = match (q.truth, q.error) {
                (Some(t), Some(e)) => format!("{t:>12.4e} ({:+.1}%)", 100.0 * e),
                (Some(t), None) => format!("{t:>12.4e}"),
                _ => String::new(),
            };
            writeln!(
                f,
                "{:<26} {:>12.4e} {:>12.4e} {truth}",
                format!("{} ({})", q.quantity, q.unit),
                q.identified,
                q.base
            )?;
        }
        for v in &self.validation {
            let truth = v.truth_rms_m.map_or(String::new(), |t| {
                format!(", true model {:.1} cm", 100.0 * t)
            });
            writeln!(
                f,
                "open loop over {:.0} s ({} windows): {:.1} cm RMS, base model {:.1} cm{truth}; reading noise {:.1} cm",
                v.horizon_s,
                v.windows,
                100.0 * v.identified_rms_m,
                100.0 * v.base_rms_m,
                100.0 * self.reading_std_m
            )?;
        }
        if !self.poorly_identified.is_empty() {
            writeln!(f, "not within 10% (2 sigma):")?;
            for (key, advice) in &self.poorly_identified {
                writeln!(f, "  {key}: {advice}")?;
            }
        }
        Ok(())
    }
}
