//! The per-tick CSV trace (`trace.csv`).
//!
//! One row per tick (one sensor period). Columns:
//! `t_s` (end of the tick, s), `true_height_m`, `true_velocity_mps` (empty on
//! hardware), `reading_m` (empty when the echo was missing), `reading_outcome`
//! (what the filter did with it), `est_height_m`, `est_velocity_mps`,
//! `action` (the command applied during the tick).

use std::io::Write;

use serde::Serialize;

use crate::{FlightObserver, ObserverError, TickRecord};

#[derive(Serialize)]
struct Row {
    t_s: f64,
    true_height_m: Option<f64>,
    true_velocity_mps: Option<f64>,
    reading_m: Option<f64>,
    reading_outcome: &'static str,
    est_height_m: f64,
    est_velocity_mps: f64,
    action: f64,
}

/// Writes the trace as CSV to any writer.
pub struct CsvTrace<W: Write> {
    writer: csv::Writer<W>,
}

impl<W: Write> CsvTrace<W> {
    /// A trace writing to `writer`; the header is written with the first row.
    pub fn new(writer: W) -> CsvTrace<W> {
        CsvTrace {
            writer: csv::Writer::from_writer(writer),
        }
    }
}

fn failed(e: impl std::error::Error + Send + Sync + 'static) -> ObserverError {
    ObserverError::new("csv trace", e)
}

impl<W: Write> FlightObserver for CsvTrace<W> {
    fn observe(&mut self, r: &TickRecord) -> Result<(), ObserverError> {
        let outcome = r.reading_outcome().map_or("none", |o| o.name());
        self.writer
            .serialize(Row {
                t_s: r.t_s,
                true_height_m: r.truth.map(|t| t.height_m),
                true_velocity_mps: r.truth.map(|t| t.velocity_mps),
                reading_m: r.reading().and_then(|x| x.range_m),
                reading_outcome: outcome,
                est_height_m: r.estimate.height_m,
                est_velocity_mps: r.estimate.velocity_mps,
                action: r.command,
            })
            .map_err(failed)
    }

    fn finish(&mut self) -> Result<(), ObserverError> {
        self.writer.flush().map_err(failed)
    }
}
