//! `blimp plot DIR`: a run's figures drawn again from its folder alone (its
//! CSV files and `config.toml`), at any resolution: `policy.png` from
//! `policy.csv`, `hold.png` from `hold.csv`, `altitude.png` from
//! `trace.csv` (a point per decision). Nothing is flown or learned again.

use std::path::{Path, PathBuf};

use anyhow::Context as _;
use blimp_plot::{Resolution, Series};

use crate::config::Config;
use crate::outputs::{draw_hold, draw_policy, DrawnFlight, HOLD_COLUMNS};

/// Why a folder's figures cannot be drawn again.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum RedrawError {
    /// The folder holds none of the files a figure is drawn from.
    #[error("{} holds no run's files to draw from (policy.csv, hold.csv, trace.csv)", dir.display())]
    Nothing {
        /// The folder.
        dir: PathBuf,
    },
    /// A file is not what its run wrote.
    #[error("{}: {why}", path.display())]
    File {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        why: String,
    },
}

/// A CSV file's columns by name, each value a number (empty: NaN).
struct Table {
    path: PathBuf,
    names: Vec<String>,
    rows: Vec<Vec<f64>>,
}

/// The largest CSV file drawn from: a day's trace at 10 Hz is ~100 MB.
const MAX_CSV_BYTES: u64 = 1 << 30;

impl Table {
    fn read(path: &Path) -> anyhow::Result<Table> {
        let size = std::fs::metadata(path)
            .with_context(|| format!("cannot read {}", path.display()))?
            .len();
        if size > MAX_CSV_BYTES {
            return Err(RedrawError::File {
                path: path.to_path_buf(),
                why: format!("{size} bytes is more than a run writes"),
            }
            .into());
        }
        let mut reader = csv::Reader::from_path(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let names: Vec<String> = reader.headers()?.iter().map(str::to_owned).collect();
        let mut rows = Vec::new();
        for (line, record) in reader.records().enumerate() {
            let record = record.with_context(|| format!("cannot read {}", path.display()))?;
            let row = record
                .iter()
                .map(|field| match field {
                    "" => Ok(f64::NAN),
                    text => text.parse::<f64>().map_err(|_| RedrawError::File {
                        path: path.to_path_buf(),
                        why: format!("line {}: `{text}` is not a number", line + 2),
                    }),
                })
                .collect::<Result<Vec<f64>, RedrawError>>()?;
            rows.push(row);
        }
        Ok(Table {
            path: path.to_path_buf(),
            names,
            rows,
        })
    }

    fn column(&self, name: &str) -> Result<Vec<f64>, RedrawError> {
        let at = self
            .names
            .iter()
            .position(|n| n == name)
            .ok_or_else(|| RedrawError::File {
                path: self.path.clone(),
                why: format!("no column `{name}`"),
            })?;
        Ok(self
            .rows
            .iter()
            .map(|row| row.get(at).copied().unwrap_or(f64::NAN))
            .collect())
    }

    fn has(&self, name: &str) -> bool {
        self.names.iter().any(|n| n == name)
    }
}

/// The sorted distinct values of `values`.
fn grid_of(values: &[f64]) -> Vec<f64> {
    let mut grid: Vec<f64> = values.to_vec();
    grid.sort_by(f64::total_cmp);
    grid.dedup();
    grid
}

/// Draw every figure `dir`'s files allow, at `resolution`; the figures
/// drawn (their stems).
pub fn redraw(dir: &Path, resolution: Resolution) -> anyhow::Result<Vec<String>> {
    let config_path = dir.join("config.toml");
    let config = if config_path.exists() {
        Config::load(&config_path)?
    } else {
        Config::default()
    };
    let target_m = config.flight.target_m;
    let mut drawn = Vec::new();
    let policy = dir.join("policy.csv");
    if policy.exists() {
        let table = Table::read(&policy)?;
        let (d, v) = (table.column("d_m")?, table.column("v_mps")?);
        let (d_grid, v_grid) = (grid_of(&d), grid_of(&v));
        if d_grid.len() * v_grid.len() != d.len() {
            return Err(RedrawError::File {
                path: policy,
                why: "its rows are not a whole d x v grid".into(),
            }
            .into());
        }
        let (learned, optimal) = (table.column("action")?, table.column("dp_action")?);
        draw_policy(dir, resolution, d_grid, v_grid, learned, optimal, target_m)?;
        drawn.push("policy".to_string());
    }
    let hold = dir.join("hold.csv");
    if hold.exists() {
        let table = Table::read(&hold)?;
        let t_s = table.column(HOLD_COLUMNS[0])?;
        let flight = |height: &str, command: &str| -> Result<DrawnFlight, RedrawError> {
            Ok(DrawnFlight {
                t_s: t_s.clone(),
                height_m: table.column(height)?,
                command: table.column(command)?,
            })
        };
        let learned = flight(HOLD_COLUMNS[1], HOLD_COLUMNS[2])?;
        let pd2t2 = flight(HOLD_COLUMNS[3], HOLD_COLUMNS[4])?;
        draw_hold(dir, resolution, &learned, &pd2t2, target_m)?;
        drawn.push("hold".to_string());
    }
    let trace = dir.join("trace.csv");
    if trace.exists() {
        let table = Table::read(&trace)?;
        let t_s = table.column("t_s")?;
        if table.has("true_height_m") {
            let heights = DrawnFlight {
                t_s: t_s.clone(),
                height_m: table.column("true_height_m")?,
                command: table.column("action")?,
            };
            let epsilon = Series::new("epsilon", t_s, table.column("epsilon")?);
            crate::outputs::draw_learning_altitude(dir, resolution, &heights, epsilon, target_m)?;
        } else {
            let estimated: Vec<f64> = table.column("d_m")?.iter().map(|d| d + target_m).collect();
            let heights = [Series::new("estimated height", t_s.clone(), estimated)];
            let commands = [Series::new("command", t_s, table.column("action")?)];
            crate::outputs::heights_over_panel(
                &dir.join("altitude"),
                resolution,
                "A flight over a link (estimated height, from trace.csv)",
                &heights,
                target_m,
                "command",
                &commands,
            )?;
        }
        drawn.push("altitude".to_string());
    }
    if drawn.is_empty() {
        return Err(RedrawError::Nothing {
            dir: dir.to_path_buf(),
        }
        .into());
    }
    Ok(drawn)
}
