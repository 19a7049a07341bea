//! The run's time series: one row every `output.timeseries_every_frames` frames, kept in memory
//! during the run (allocated up front) and written as CSV afterwards ([`Timeseries`]), or — for
//! the multi-process plant, whose real-time runs may last hours — written while the run flies
//! ([`TimeseriesWriter`]), with the same bytes.

use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::mpsc::{SyncSender, sync_channel};
use std::thread::JoinHandle;

use crate::{ActuatorCondition, PlantState};
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use shared_types::messages::{FaultEstimate, VirtualInput};

/// Number of columns of a row.
pub const COLUMNS: usize = 26 + 3 * ROTOR_COUNT + 7;

/// Column names, with units.
pub fn header() -> Vec<String> {
    let mut h: Vec<String> = [
        "t_s",
        "x_m",
        "y_m",
        "z_m",
        "x_ref_m",
        "y_ref_m",
        "z_ref_m",
        "error_m",
        "vx_m_s",
        "vy_m_s",
        "vz_m_s",
        "roll_rad",
        "pitch_rad",
        "yaw_rad",
        "roll_ref_rad",
        "pitch_ref_rad",
        "yaw_ref_rad",
        "p_rad_s",
        "q_rad_s",
        "r_rad_s",
        "thrust_n",
        "tau_roll_n_m",
        "tau_pitch_n_m",
        "tau_yaw_n_m",
        "tilt_rad",
        "frame",
    ]
    .iter()
    .map(|s| s.to_string())
    .collect();
    for i in 1..=ROTOR_COUNT {
        h.push(format!("w{i}_rad_s"));
    }
    for i in 1..=ROTOR_COUNT {
        h.push(format!("w{i}_cmd_rad_s"));
    }
    for i in 1..=ROTOR_COUNT {
        h.push(format!("eta{i}"));
    }
    for name in [
        "r_roll_rad",
        "r_pitch_rad",
        "r_yaw_rad",
        "th_roll_rad",
        "th_pitch_rad",
        "th_yaw_rad",
        "failed_mask",
    ] {
        h.push(name.to_string());
    }
    h
}

/// One row.
#[derive(Debug, Clone, Copy)]
pub struct TimeseriesRow(pub [f64; COLUMNS]);

impl TimeseriesRow {
    /// The row of frame `k`.
    pub fn new(
        k: u64,
        truth: &PlantState,
        u: &VirtualInput,
        cmd: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
        estimate: &FaultEstimate,
        error_m: f64,
    ) -> Self {
        let mut r = [0.0; COLUMNS];
        let e = truth.euler_rad();
        let head = [
            k as f64 * FRAME_PERIOD_S,
            truth.position_m.x,
            truth.position_m.y,
            truth.position_m.z,
            u.position_ref_m[0],
            u.position_ref_m[1],
            u.position_ref_m[2],
            error_m,
            truth.velocity_m_s.x,
            truth.velocity_m_s.y,
            truth.velocity_m_s.z,
            e[0],
            e[1],
            e[2],
            u.attitude_ref_rad[0],
            u.attitude_ref_rad[1],
            u.attitude_ref_rad[2],
            truth.body_rate_rad_s.x,
            truth.body_rate_rad_s.y,
            truth.body_rate_rad_s.z,
            u.thrust_n,
            u.torque_n_m[0],
            u.torque_n_m[1],
            u.torque_n_m[2],
            truth.tilt_rad(),
            k as f64,
        ];
        r[..26].copy_from_slice(&head);
        for i in 0..ROTOR_COUNT {
            r[26 + i] = (truth.rotor_speed_rad_s[i] + condition.speed_noise_rad_s[i]).max(0.0);
            r[26 + ROTOR_COUNT + i] = cmd[i];
            r[26 + 2 * ROTOR_COUNT + i] = condition.effectiveness[i];
        }
        let tail = 26 + 3 * ROTOR_COUNT;
        r[tail..tail + 3].copy_from_slice(&estimate.residual_rad);
        r[tail + 3..tail + 6].copy_from_slice(&estimate.threshold_rad);
        r[tail + 6] = f64::from(estimate.failed_mask);
        Self(r)
    }
}

impl TimeseriesRow {
    /// Simulation time, s.
    pub fn t_s(&self) -> f64 {
        self.0[0]
    }

    /// Tracking error, m.
    pub fn error_m(&self) -> f64 {
        self.0[7]
    }

    /// Body rates p, q, r, rad/s.
    pub fn body_rate_rad_s(&self) -> [f64; 3] {
        [self.0[17], self.0[18], self.0[19]]
    }

    /// FDD residuals (relative to the baseline), rad; zeros without FDD.
    pub fn residual_rad(&self) -> [f64; 3] {
        let tail = 26 + 3 * ROTOR_COUNT;
        [self.0[tail], self.0[tail + 1], self.0[tail + 2]]
    }
}

/// All rows of a run.
#[derive(Debug, Clone, Default)]
pub struct Timeseries {
    pub rows: Vec<TimeseriesRow>,
}

impl Timeseries {
    /// Room for `rows` rows.
    pub fn with_capacity(rows: usize) -> Self {
        Self {
            rows: Vec::with_capacity(rows),
        }
    }

    /// Appends a row (within the capacity reserved, so no allocation).
    pub fn push(&mut self, row: TimeseriesRow) {
        self.rows.push(row);
    }

    /// Writes the CSV (header, then one line per row).
    pub fn write_csv<W: Write>(&self, out: W) -> csv::Result<()> {
        write_csv(out, self.rows.iter().copied())
    }

    /// Reads what [`Timeseries::write_csv`] wrote (or the multi-process plant's
    /// [`TimeseriesWriter`]): the same rows, every value bit for bit (the CSV holds each `f64`
    /// in its shortest round-trip form).
    pub fn read_csv<R: std::io::Read>(input: R) -> Result<Self, ReadTimeseriesError> {
        let mut r = csv::Reader::from_reader(input);
        let found: Vec<String> = r
            .headers()
            .map_err(ReadTimeseriesError::Csv)?
            .iter()
            .map(str::to_string)
            .collect();
        if found != header() {
            return Err(ReadTimeseriesError::Header {
                columns: found.len(),
            });
        }
        let mut rows = Vec::new();
        for (i, record) in r.records().enumerate() {
            let record = record.map_err(ReadTimeseriesError::Csv)?;
            let mut row = [0.0; COLUMNS];
            for (c, (value, field)) in row.iter_mut().zip(record.iter()).enumerate() {
                *value = field.parse().map_err(|_| ReadTimeseriesError::Value {
                    row: i + 1,
                    column: header()[c].clone(),
                    text: field.to_string(),
                })?;
            }
            rows.push(TimeseriesRow(row));
        }
        Ok(Self { rows })
    }
}

/// Why a time series could not be read ([`Timeseries::read_csv`]).
#[derive(Debug, thiserror::Error)]
pub enum ReadTimeseriesError {
    /// The file is not readable CSV (or a row has another number of fields).
    #[error("not a readable time series")]
    Csv(#[source] csv::Error),
    /// The header is not this build's.
    #[error(
        "the header is not this build's time series ({columns} columns; expected {COLUMNS}: t_s, x_m, …)"
    )]
    Header { columns: usize },
    /// A value is not a number.
    #[error("row {row}, column {column}: `{text}` is not a number")]
    Value {
        row: usize,
        column: String,
        text: String,
    },
}

/// The CSV of `rows`: the header, then one line per row.
fn write_csv<W: Write>(out: W, rows: impl IntoIterator<Item = TimeseriesRow>) -> csv::Result<()> {
    let mut w = csv::Writer::from_writer(out);
    w.write_record(header())?;
    for row in rows {
        w.serialize(row.0.as_slice())?;
    }
    w.flush()?;
    Ok(())
}

/// Rows handed to the [`TimeseriesWriter`]'s thread and not written yet, at most (10 s of
/// 10 ms rows; the thread writes far faster than rows come).
const QUEUE_ROWS: usize = 1024;

/// The time series written while the run flies: rows go through a bounded queue to a thread
/// that writes the CSV [`Timeseries::write_csv`] would (same bytes), so memory stays bounded
/// however long the run is, and the caller's loop does no formatting or I/O. Dropped without
/// [`TimeseriesWriter::finish`] (a run that failed), it removes the partial file.
#[derive(Debug)]
pub struct TimeseriesWriter {
    tx: Option<SyncSender<TimeseriesRow>>,
    thread: Option<JoinHandle<csv::Result<()>>>,
    path: PathBuf,
}

impl TimeseriesWriter {
    /// Creates (truncates) the CSV file at `path` and starts the writing thread.
    pub fn create(path: &Path) -> std::io::Result<Self> {
        let file = File::create(path)?;
        let (tx, rx) = sync_channel::<TimeseriesRow>(QUEUE_ROWS);
        let thread = std::thread::Builder::new()
            .name("timeseries".to_string())
            .spawn(move || write_csv(BufWriter::new(file), rx))?;
        Ok(Self {
            tx: Some(tx),
            thread: Some(thread),
            path: path.to_path_buf(),
        })
    }

    /// Hands a row to the thread (waits while the queue is full). After a write error the
    /// rows are dropped; [`TimeseriesWriter::finish`] reports the error.
    pub fn push(&mut self, row: TimeseriesRow) {
        if let Some(tx) = &self.tx
            && tx.send(row).is_err()
        {
            self.tx = None;
        }
    }

    /// Writes the rows still queued, flushes and closes the file.
    pub fn finish(mut self) -> csv::Result<()> {
        self.tx = None;
        match self.thread.take().map(JoinHandle::join) {
            Some(Ok(result)) => result,
            Some(Err(_)) => Err(std::io::Error::other("the time series thread panicked").into()),
            None => Ok(()),
        }
    }
}

impl Drop for TimeseriesWriter {
    fn drop(&mut self) {
        self.tx = None;
        if let Some(thread) = self.thread.take() {
            let _ = thread.join();
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves a written time series reads back bit for bit, and that a foreign header and a
    /// bad value are named.
    #[test]
    fn a_written_time_series_reads_back_bit_for_bit() {
        let mut ts = Timeseries::default();
        for k in 0..3 {
            let mut row = [0.0; COLUMNS];
            for (c, v) in row.iter_mut().enumerate() {
                *v = (k * COLUMNS + c) as f64 / 7.0 - 1e-300 * c as f64 + f64::EPSILON;
            }
            ts.push(TimeseriesRow(row));
        }
        let mut bytes = Vec::new();
        ts.write_csv(&mut bytes).unwrap();
        let back = Timeseries::read_csv(bytes.as_slice()).unwrap();
        assert_eq!(back.rows.len(), 3);
        for (a, b) in ts.rows.iter().zip(&back.rows) {
            assert!(
                a.0.iter()
                    .zip(&b.0)
                    .all(|(x, y)| x.to_bits() == y.to_bits())
            );
        }
        let err = Timeseries::read_csv("t_s,x_m\n0,1\n".as_bytes()).unwrap_err();
        assert!(
            matches!(err, ReadTimeseriesError::Header { columns: 2 }),
            "{err}"
        );
        let text = String::from_utf8(bytes).unwrap();
        let mut lines: Vec<String> = text.lines().map(str::to_string).collect();
        lines[1] = lines[1].replacen(",", ",nope", 1);
        let broken = lines.join("\n");
        let err = Timeseries::read_csv(broken.as_bytes()).unwrap_err();
        assert!(
            err.to_string().contains("row 1, column x_m") && err.to_string().contains("nope"),
            "{err}"
        );
    }
}
