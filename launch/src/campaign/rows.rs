//! The rows of a campaign: one [`FlightRow`] per flight (`flights.csv`) and one [`FaultRow`]
//! per fault (`faults.csv`), made from a flight's [`Summary`], written and read back as CSV.
//!
//! Floats are written in their shortest exact form (the CSV writer's), so reading a file and
//! writing it again gives the same bytes: this is what lets `octo campaign merge` reproduce an
//! unsharded campaign byte for byte.

use std::io::{Read, Write};
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};
use shared_types::metrics::Summary;
use shared_types::scenario::{FailureMode, Fault, Method};

/// Columns of `flights.csv`, in order.
pub const FLIGHT_COLUMNS: [&str; 23] = [
    "scenario",
    "method",
    "flight",
    "seed",
    "world_digest",
    "crashed",
    "rms_error_m",
    "max_error_m",
    "faults",
    "faults_detected",
    "faults_isolated",
    "false_alarms",
    "worst_fault_deviation_m",
    "trajectory_digest",
    "profile",
    "detectable_faults",
    "crash_t_s",
    "steps",
    "duration_s",
    "rail_fraction",
    "torque_limited_fraction",
    "max_motor_torque_n_m",
    "max_yaw_rate_rad_s",
];

/// Columns of `faults.csv`, in order.
pub const FAULT_COLUMNS: [&str; 23] = [
    "scenario",
    "method",
    "flight",
    "motor",
    "mode",
    "t_s",
    "loss",
    "detected_s",
    "detection_delay_s",
    "isolated_motor",
    "max_deviation_m",
    "recovery_s",
    "noise_sigma_rad_s",
    "detectable",
    "struck",
    "isolated_s",
    "withheld",
    "isolation_confidence",
    "loss_estimate",
    "mode_estimate",
    "revised_s",
    "revised_from_motor",
    "isolated_pair",
];

/// One flight of a campaign: a line of `flights.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FlightRow {
    pub scenario: String,
    pub method: Method,
    /// Flight index k (0-based) within the scenario.
    pub flight: u64,
    /// The flight seed (`flight_seed(campaign seed, scenario, k)`).
    pub seed: u64,
    /// Digest of everything drawn: equal for every method on flight k of a scenario.
    pub world_digest: String,
    pub crashed: bool,
    /// Tracking error after the settle time, m.
    pub rms_error_m: f64,
    pub max_error_m: f64,
    /// Faults of the flight (every `[[faults]]` entry, speed noise included; also those a
    /// crash came before).
    pub faults: u32,
    /// Of the [`FlightRow::detectable_faults`], those the FDD detected.
    pub faults_detected: u32,
    /// Of the [`FlightRow::detectable_faults`], those the FDD isolated as their own motor.
    pub faults_isolated: u32,
    /// FDD detections with no fault active.
    pub false_alarms: u32,
    /// Largest `max_deviation_m` over the faults that struck, m (empty when none did).
    pub worst_fault_deviation_m: Option<f64>,
    pub trajectory_digest: String,
    /// World profile (`ideal`, `realistic`).
    pub profile: String,
    /// Faults to detect: they take thrust away (`Fault::removes_thrust`) and struck before
    /// the flight ended ([`FaultRow::to_detect`]).
    pub detectable_faults: u32,
    /// Simulation time of the crash, s.
    pub crash_t_s: Option<f64>,
    /// Frames simulated (1 ms each; fewer than the duration's when crashed).
    pub steps: u64,
    /// The scenario's duration, s.
    pub duration_s: f64,
    /// Share of frames with some motor command at 0 or its maximum (`actuation` of the
    /// summary).
    pub rail_fraction: f64,
    /// Share of frames with some motor at its torque limit (`actuation` of the summary).
    pub torque_limited_fraction: f64,
    /// Largest |motor torque| of any rotor, N·m.
    pub max_motor_torque_n_m: f64,
    /// Largest |yaw rate| after the settle time, rad/s.
    pub max_yaw_rate_rad_s: f64,
}

/// One fault of a flight: a line of `faults.csv`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct FaultRow {
    pub scenario: String,
    pub method: Method,
    pub flight: u64,
    pub motor: u8,
    pub mode: FailureMode,
    /// Start, s.
    pub t_s: f64,
    /// Effectiveness loss (1 for the total modes; empty for speed noise alone).
    pub loss: Option<f64>,
    /// When the FDD declared a motor failed after this fault, s.
    pub detected_s: Option<f64>,
    /// `detected_s − t_s`, s.
    pub detection_delay_s: Option<f64>,
    /// The motor the FDD isolated for this fault.
    pub isolated_motor: Option<u8>,
    /// Largest deviation from the reference after the fault, m.
    pub max_deviation_m: f64,
    /// Time to get back into the recovery band, s (empty: never).
    pub recovery_s: Option<f64>,
    /// Rotor speed noise σ, rad/s.
    pub noise_sigma_rad_s: Option<f64>,
    /// True when the fault takes thrust away (what an FDD should detect).
    pub detectable: bool,
    /// True when the fault started before the flight ended (a crash may end it first).
    pub struck: bool,
    /// When the FDD isolated a motor (or withheld the isolation) for this fault, s.
    pub isolated_s: Option<f64>,
    /// True when the FDD withheld the isolation: it reported the pair ("motor 1 or 2").
    #[serde(default)]
    pub withheld: bool,
    /// The FDD's probability that its upper/lower choice was right.
    pub isolation_confidence: Option<f64>,
    /// The FDD's estimate ε̂ of the loss.
    pub loss_estimate: Option<f64>,
    /// How the FDD says the rotor failed (`motor-stop`, `prop-loss` from the speed tracking;
    /// `effectiveness` from the airframe residual).
    #[serde(default)]
    pub mode_estimate: Option<FailureMode>,
    /// When the FDD revised its declaration for this fault, s (to the partner, or the pair).
    #[serde(default)]
    pub revised_s: Option<f64>,
    /// The motor declared first when the revision moved the declaration to its partner.
    #[serde(default)]
    pub revised_from_motor: Option<u8>,
    /// True when the revision declared both rotors of the arm.
    #[serde(default)]
    pub isolated_pair: bool,
}

impl FaultRow {
    /// True for a fault the FDD should have detected: one that takes thrust away and struck
    /// before the flight ended. Detection, isolation and the confusion matrix count these.
    pub fn to_detect(&self) -> bool {
        self.detectable && self.struck
    }
}

/// The rows of one flight, made from its summary (`k`: its index within the scenario).
pub fn rows_of(summary: &Summary, method: Method, k: u64) -> (FlightRow, Vec<FaultRow>) {
    let faults: Vec<FaultRow> = summary
        .faults
        .iter()
        .map(|f| {
            let fault = Fault {
                t_s: f.t_s,
                motor: f.motor,
                loss: f.loss,
                noise_sigma_rad_s: f.noise_sigma_rad_s,
                mode: f.mode,
            };
            FaultRow {
                scenario: summary.scenario.clone(),
                method,
                flight: k,
                motor: f.motor,
                mode: f.mode,
                t_s: f.t_s,
                loss: f.loss,
                detected_s: f.detected_s,
                detection_delay_s: f.detection_delay_s,
                isolated_motor: f.isolated_motor,
                max_deviation_m: f.max_deviation_m,
                recovery_s: f.recovery_s,
                noise_sigma_rad_s: f.noise_sigma_rad_s,
                detectable: fault.removes_thrust(),
                struck: fault.start_frame() < summary.steps,
                isolated_s: f.isolated_s,
                withheld: f.withheld_motors.is_some(),
                isolation_confidence: f.isolation_confidence,
                loss_estimate: f.loss_estimate,
                mode_estimate: f.mode_estimate,
                revised_s: f.revised_s,
                revised_from_motor: f.revised_from_motor,
                isolated_pair: f.isolated_pair,
            }
        })
        .collect();
    let detectable = || faults.iter().filter(|f| f.to_detect());
    let count = |n: usize| u32::try_from(n).unwrap_or(u32::MAX);
    let flight = FlightRow {
        scenario: summary.scenario.clone(),
        method,
        flight: k,
        seed: summary.seed,
        world_digest: summary.world.digest.clone(),
        crashed: summary.crashed,
        rms_error_m: summary.tracking.rms_error_m,
        max_error_m: summary.tracking.max_error_m,
        faults: count(faults.len()),
        faults_detected: count(detectable().filter(|f| f.detected_s.is_some()).count()),
        faults_isolated: count(
            detectable()
                .filter(|f| f.isolated_motor == Some(f.motor))
                .count(),
        ),
        false_alarms: summary.false_alarms,
        worst_fault_deviation_m: faults
            .iter()
            .filter(|f| f.struck)
            .map(|f| f.max_deviation_m)
            .max_by(f64::total_cmp),
        trajectory_digest: summary.trajectory_digest.clone(),
        profile: summary.world.profile.clone(),
        detectable_faults: count(detectable().count()),
        crash_t_s: summary.crash_t_s,
        steps: summary.steps,
        duration_s: summary.duration_s,
        rail_fraction: summary.actuation.rail_fraction,
        torque_limited_fraction: summary.actuation.torque_limited_fraction,
        max_motor_torque_n_m: summary.actuation.max_motor_torque_n_m,
        max_yaw_rate_rad_s: summary.actuation.max_yaw_rate_rad_s,
    };
    (flight, faults)
}

/// Writes `rows` as CSV with the header `columns` (written even when there is no row).
pub fn write_csv<T: Serialize>(out: impl Write, columns: &[&str], rows: &[T]) -> csv::Result<()> {
    let mut w = csv::WriterBuilder::new()
        .has_headers(false)
        .from_writer(out);
    w.write_record(columns)?;
    for r in rows {
        w.serialize(r)?;
    }
    w.flush()?;
    Ok(())
}

/// Reads CSV rows whose header must be exactly `columns`.
pub fn read_csv<T: for<'de> Deserialize<'de>>(
    input: impl Read,
    columns: &[&str],
) -> anyhow::Result<Vec<T>> {
    let mut r = csv::Reader::from_reader(input);
    let header = r.headers()?.clone();
    anyhow::ensure!(
        header.iter().eq(columns.iter().copied()),
        "unexpected columns: {} (expected {})",
        header.iter().collect::<Vec<_>>().join(","),
        columns.join(",")
    );
    r.deserialize()
        .enumerate()
        .map(|(i, row)| row.with_context(|| format!("line {}", i + 2)))
        .collect()
}

/// Writes `rows` to the file `path` ([`write_csv`]).
pub fn write_csv_file<T: Serialize>(
    path: &Path,
    columns: &[&str],
    rows: &[T],
) -> anyhow::Result<()> {
    let file =
        std::fs::File::create(path).with_context(|| format!("cannot create {}", path.display()))?;
    write_csv(std::io::BufWriter::new(file), columns, rows)
        .with_context(|| format!("cannot write {}", path.display()))
}

/// Reads the file `path` ([`read_csv`]).
pub fn read_csv_file<T: for<'de> Deserialize<'de>>(
    path: &Path,
    columns: &[&str],
) -> anyhow::Result<Vec<T>> {
    let file =
        std::fs::File::open(path).with_context(|| format!("cannot open {}", path.display()))?;
    read_csv(std::io::BufReader::new(file), columns)
        .with_context(|| format!("cannot read {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flight() -> FlightRow {
        FlightRow {
            scenario: "rand-loss".into(),
            method: Method::AftcOnline,
            flight: 3,
            seed: u64::MAX,
            world_digest: "0123456789abcdef".into(),
            crashed: false,
            rms_error_m: 0.1 + 0.2,
            max_error_m: 1e-7,
            faults: 1,
            faults_detected: 1,
            faults_isolated: 0,
            false_alarms: 2,
            worst_fault_deviation_m: Some(std::f64::consts::PI),
            trajectory_digest: "ab".repeat(32),
            profile: "realistic".into(),
            detectable_faults: 1,
            crash_t_s: None,
            steps: 12_000,
            duration_s: 12.0,
            rail_fraction: 0.0,
            torque_limited_fraction: 0.0,
            max_motor_torque_n_m: 0.0,
            max_yaw_rate_rad_s: 0.0,
        }
    }

    fn fault() -> FaultRow {
        FaultRow {
            scenario: "rand-loss".into(),
            method: Method::Hybrid,
            flight: 0,
            motor: 6,
            mode: FailureMode::PropLoss,
            t_s: 7.279_740_575_795_977,
            loss: Some(1.0),
            detected_s: Some(7.347),
            detection_delay_s: Some(0.067_259_424_204_022_98),
            isolated_motor: Some(6),
            max_deviation_m: 0.019_580_947_100_154_69,
            recovery_s: None,
            noise_sigma_rad_s: None,
            detectable: true,
            struck: true,
            isolated_s: Some(7.412),
            withheld: false,
            isolation_confidence: Some(0.997),
            loss_estimate: Some(0.968_123_456_789),
            mode_estimate: Some(FailureMode::PropLoss),
            revised_s: Some(7.433),
            revised_from_motor: Some(5),
            isolated_pair: false,
        }
    }

    /// The header constants are the structs' field names, and writing, reading and writing
    /// again gives the same bytes (floats included): what makes merged shards byte-identical.
    #[test]
    fn csv_round_trips_byte_for_byte() {
        let flights = vec![
            flight(),
            FlightRow {
                crash_t_s: Some(5.5),
                worst_fault_deviation_m: None,
                method: Method::Sta,
                ..flight()
            },
        ];
        let mut a = Vec::new();
        write_csv(&mut a, &FLIGHT_COLUMNS, &flights).unwrap();
        let back: Vec<FlightRow> = read_csv(a.as_slice(), &FLIGHT_COLUMNS).unwrap();
        assert_eq!(back, flights);
        let mut b = Vec::new();
        write_csv(&mut b, &FLIGHT_COLUMNS, &back).unwrap();
        assert_eq!(a, b);
        let text = String::from_utf8(a).unwrap();
        assert!(text.starts_with("scenario,method,flight,seed,world_digest,crashed,rms_error_m,max_error_m,faults,faults_detected,faults_isolated,false_alarms,worst_fault_deviation_m,trajectory_digest,"));
        assert!(
            text.contains(",aftc-online,3,18446744073709551615,"),
            "{text}"
        );

        let faults = vec![fault()];
        let mut a = Vec::new();
        write_csv(&mut a, &FAULT_COLUMNS, &faults).unwrap();
        let back: Vec<FaultRow> = read_csv(a.as_slice(), &FAULT_COLUMNS).unwrap();
        assert_eq!(back, faults);
        let text = String::from_utf8(a).unwrap();
        assert!(text.contains(",prop-loss,"), "{text}");
        assert!(text.contains(",,"), "None is an empty cell: {text}");

        // With no row, the header alone; a wrong header is refused.
        let mut empty = Vec::new();
        write_csv::<FaultRow>(&mut empty, &FAULT_COLUMNS, &[]).unwrap();
        assert_eq!(String::from_utf8(empty.clone()).unwrap().lines().count(), 1);
        assert!(read_csv::<FaultRow>(empty.as_slice(), &FLIGHT_COLUMNS).is_err());
    }

    /// The constants name every field of the structs, in order (serde's own header).
    #[test]
    fn the_header_constants_are_the_field_names() {
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(flight()).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), FLIGHT_COLUMNS.join(","));
        let mut w = csv::Writer::from_writer(Vec::new());
        w.serialize(fault()).unwrap();
        let text = String::from_utf8(w.into_inner().unwrap()).unwrap();
        assert_eq!(text.lines().next().unwrap(), FAULT_COLUMNS.join(","));
    }
}
