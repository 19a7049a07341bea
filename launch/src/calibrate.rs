//! `octo calibrate-fdd`: the FDD's thresholds chosen on calibration flights and judged on
//! held-out ones.
//!
//! **Procedure** (what [`calibrate`] does):
//! 1. *Calibration flights*: the fault-free and noisy-motor scenarios of the realistic world,
//!    `flights` worlds each from the calibration campaign seed, flown by every FDD method with
//!    detection off (infinite thresholds, so no decision changes the flight). On every frame
//!    after the detector arms (`arming_frames`, the take-off) the filtered roll and pitch
//!    residuals are read and their **persistent peak** taken: the
//!    largest value that |r| stays above for `persistence_frames` consecutive frames — exactly
//!    what a detection has to exceed ([`PersistentPeak`]).
//! 2. *Thresholds*: `factor` × the largest persistent peak over every calibration flight (roll
//!    and pitch take the larger of the two: the vehicle is symmetric). The factor is a margin
//!    fixed before any held-out flight is seen.
//! 3. *Held-out evaluation*, on worlds of another campaign seed: for every factor of the grid
//!    (the chosen one among them), the fault-free flights give false alarms per flight hour
//!    and the single-loss flights the detection delay and the isolation rate — the ROC. The
//!    held-out figures are reported, never used to pick the factor.
//!
//! The result is written as `services/fdd/calibration.toml` (compiled into the FDD) and a
//! Markdown report; both are reviewed and committed. Evaluation campaigns must use yet
//! another seed: `octo campaign` refuses the two seeds named in the file.

use std::path::{Path, PathBuf};

use anyhow::Context;
use octo_fdd::calibration::{Calibrated, Calibration, Provenance, RocPoint};
use rayon::prelude::*;
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};

use crate::sim::{SimConfig, simulate_flight_inspecting, simulate_flight_with};

/// The largest level a signal stays above for `n` consecutive frames: max over k of
/// min(|x(k−n+1)|, …, |x(k)|). Fed frame by frame; no allocation after [`PersistentPeak::new`].
#[derive(Debug, Clone)]
pub struct PersistentPeak {
    ring: Vec<f64>,
    next: usize,
    filled: usize,
    peak: f64,
}

impl PersistentPeak {
    /// A tracker for runs of `n` frames (at least 1).
    pub fn new(n: usize) -> Self {
        Self {
            ring: vec![0.0; n.max(1)],
            next: 0,
            filled: 0,
            peak: 0.0,
        }
    }

    /// Takes the next frame's value.
    pub fn push(&mut self, x: f64) {
        self.ring[self.next] = x.abs();
        self.next = (self.next + 1) % self.ring.len();
        self.filled = (self.filled + 1).min(self.ring.len());
        if self.filled == self.ring.len() {
            let low = self.ring.iter().copied().fold(f64::INFINITY, f64::min);
            self.peak = self.peak.max(low);
        }
    }

    /// The persistent peak so far.
    pub fn peak(&self) -> f64 {
        self.peak
    }
}

/// What to calibrate on and evaluate with.
#[derive(Debug, Clone)]
pub struct CalibrationPlan {
    /// Fault-free scenarios (path as given, scenario): calibration and false alarms.
    pub quiet: Vec<(String, Scenario)>,
    /// Scenarios with a drawn single loss: the held-out detection delay and isolation.
    pub faulty: Vec<(String, Scenario)>,
    /// FDD methods flown.
    pub methods: Vec<Method>,
    /// Calibration worlds per quiet scenario.
    pub flights: u32,
    /// Held-out worlds per scenario.
    pub holdout_flights: u32,
    /// Campaign seed of the calibration worlds.
    pub seed: u64,
    /// Campaign seed of the held-out worlds (≠ `seed`).
    pub holdout_seed: u64,
    /// The margin: thresholds = factor × peak.
    pub factor: f64,
    /// Factors of the ROC (the chosen one is added when missing).
    pub roc_factors: Vec<f64>,
    /// Persistence of a detection, frames.
    pub persistence_frames: u32,
    /// The command line, recorded in the file.
    pub command: String,
}

/// Largest persistent peaks of one flight with detection off: of the filtered (roll, pitch,
/// yaw) residual, and of the largest filtered speed-tracking residual over the rotors.
fn flight_peak(
    flight: &Flight,
    method: Method,
    persistence: u32,
) -> anyhow::Result<([f64; 3], f64)> {
    let mut config = SimConfig::default();
    config.fdd.threshold_rad = [f64::INFINITY; 3];
    config.fdd.speed_threshold_rad_s = f64::INFINITY;
    config.fdd.persistence_frames = persistence;
    let mut peaks: [PersistentPeak; 3] =
        std::array::from_fn(|_| PersistentPeak::new(persistence as usize));
    let mut speed_peak = PersistentPeak::new(persistence as usize);
    let arming = config.fdd.arming_frames;
    simulate_flight_inspecting(flight, method, &config, |e| {
        // Before the detector arms nothing is decided: not part of what it must tolerate.
        if e.header.frame >= arming {
            for (p, r) in peaks.iter_mut().zip(e.residual_rad) {
                p.push(r);
            }
            speed_peak.push(
                e.speed_residual_rad_s
                    .iter()
                    .fold(0.0f64, |m, v| m.max(v.abs())),
            );
        }
    })?;
    Ok((peaks.map(|p| p.peak()), speed_peak.peak()))
}

/// The flights of `scenarios` × `flights` worlds of campaign `seed`.
fn worlds(scenarios: &[(String, Scenario)], flights: u32, seed: u64) -> Vec<Flight> {
    scenarios
        .iter()
        .flat_map(|(_, s)| {
            (0..u64::from(flights)).map(move |k| Flight::draw(s, flight_seed(seed, &s.name, k)))
        })
        .collect()
}

/// One ROC point: `thresholds` flown on the held-out worlds.
fn roc_point(
    plan: &CalibrationPlan,
    factor: f64,
    calibrated: Calibrated,
    quiet: &[Flight],
    faulty: &[Flight],
) -> anyhow::Result<RocPoint> {
    let mut config = SimConfig::default();
    config.fdd.threshold_rad = calibrated.threshold_rad;
    config.fdd.speed_threshold_rad_s = calibrated.speed_threshold_rad_s;
    config.fdd.persistence_frames = calibrated.persistence_frames;
    let jobs: Vec<(&Flight, Method, bool)> = plan
        .methods
        .iter()
        .flat_map(|&m| {
            quiet
                .iter()
                .map(move |f| (f, m, false))
                .chain(faulty.iter().map(move |f| (f, m, true)))
        })
        .collect();
    let summaries = jobs
        .par_iter()
        .map(|&(f, m, faulty)| {
            simulate_flight_with(f, m, &config)
                .map(|r| (r.summary, faulty))
                .with_context(|| format!("{} with {m}", f.scenario.name))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (mut alarms, mut hours, mut alarmed_flights, mut quiet_flights) = (0u64, 0.0, 0u64, 0u64);
    let (mut to_detect, mut detected, mut isolated) = (0u64, 0u64, 0u64);
    let mut delays_s = Vec::new();
    for (s, faulty) in &summaries {
        if *faulty {
            for f in s.faults.iter().filter(|f| f.can_be_detected()) {
                if octo_model::frame_at_or_after(f.t_s) >= s.steps {
                    continue;
                }
                to_detect += 1;
                if let Some(d) = f.detection_delay_s {
                    detected += 1;
                    delays_s.push(d);
                }
                isolated += u64::from(f.isolated_motor == Some(f.motor));
            }
        } else {
            quiet_flights += 1;
            alarms += u64::from(s.false_alarms);
            alarmed_flights += u64::from(s.false_alarms > 0);
            hours += s.steps as f64 * octo_model::FRAME_PERIOD_S / 3600.0;
        }
    }
    delays_s.sort_by(f64::total_cmp);
    let quantile_ms = |q: f64| {
        (!delays_s.is_empty()).then(|| {
            let i = ((delays_s.len() - 1) as f64 * q).round() as usize;
            delays_s[i] * 1000.0
        })
    };
    let fraction = |n: u64, d: u64| if d == 0 { 0.0 } else { n as f64 / d as f64 };
    Ok(RocPoint {
        factor,
        threshold_rad: calibrated.threshold_rad,
        speed_threshold_rad_s: calibrated.speed_threshold_rad_s,
        false_alarms: alarms,
        flight_hours: hours,
        false_alarms_per_hour: if hours > 0.0 {
            alarms as f64 / hours
        } else {
            0.0
        },
        flights_with_false_alarm: alarmed_flights,
        fault_free_flights: quiet_flights,
        faults: to_detect,
        detected_fraction: fraction(detected, to_detect),
        isolated_fraction: fraction(isolated, to_detect),
        detection_delay_p50_ms: quantile_ms(0.5).unwrap_or(f64::NAN),
        detection_delay_p95_ms: quantile_ms(0.95).unwrap_or(f64::NAN),
    })
}

/// Thresholds for `factor` × `peak` (roll and pitch share the larger peak) and `factor` ×
/// the speed peak.
pub fn thresholds(
    peak_rad: [f64; 3],
    peak_speed_rad_s: f64,
    factor: f64,
    persistence_frames: u32,
) -> Calibrated {
    let roll_pitch = peak_rad[0].max(peak_rad[1]);
    Calibrated {
        threshold_rad: [
            factor * roll_pitch,
            factor * roll_pitch,
            factor * peak_rad[2],
        ],
        persistence_frames,
        speed_threshold_rad_s: factor * peak_speed_rad_s,
    }
}

/// Runs the procedure of the module doc.
pub fn calibrate(plan: &CalibrationPlan) -> anyhow::Result<Calibration> {
    anyhow::ensure!(
        plan.seed != plan.holdout_seed,
        "the held-out seed must differ from the calibration seed (both {})",
        plan.seed
    );
    let calibration_worlds = worlds(&plan.quiet, plan.flights, plan.seed);
    let jobs: Vec<(&Flight, Method)> = plan
        .methods
        .iter()
        .flat_map(|&m| calibration_worlds.iter().map(move |f| (f, m)))
        .collect();
    let peaks = jobs
        .par_iter()
        .map(|&(f, m)| flight_peak(f, m, plan.persistence_frames))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let mut peak_rad = [0.0f64; 3];
    let mut peak_speed_rad_s = 0.0f64;
    for (p, speed) in &peaks {
        for k in 0..3 {
            peak_rad[k] = peak_rad[k].max(p[k]);
        }
        peak_speed_rad_s = peak_speed_rad_s.max(*speed);
    }
    // The thresholds are factor × peak exactly (the file's test checks the product).
    let roll_pitch = peak_rad[0].max(peak_rad[1]);
    peak_rad = [roll_pitch, roll_pitch, peak_rad[2]];
    let detector = thresholds(
        peak_rad,
        peak_speed_rad_s,
        plan.factor,
        plan.persistence_frames,
    );

    let quiet = worlds(&plan.quiet, plan.holdout_flights, plan.holdout_seed);
    let faulty = worlds(&plan.faulty, plan.holdout_flights, plan.holdout_seed);
    let mut factors = plan.roc_factors.clone();
    if !factors.iter().any(|f| (f - plan.factor).abs() < 1e-12) {
        factors.push(plan.factor);
    }
    factors.sort_by(f64::total_cmp);
    let roc = factors
        .iter()
        .map(|&f| {
            roc_point(
                plan,
                f,
                thresholds(peak_rad, peak_speed_rad_s, f, plan.persistence_frames),
                &quiet,
                &faulty,
            )
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    Ok(Calibration {
        detector,
        provenance: Provenance {
            command: plan.command.clone(),
            scenarios: plan.quiet.iter().map(|(p, _)| p.clone()).collect(),
            campaign_seed: plan.seed,
            flights: plan.flights,
            methods: plan.methods.iter().map(|m| m.name().to_string()).collect(),
            peak_rad,
            peak_speed_rad_s,
            factor: plan.factor,
            holdout_seed: plan.holdout_seed,
            holdout_flights: plan.holdout_flights,
            holdout_scenarios: plan
                .quiet
                .iter()
                .chain(&plan.faulty)
                .map(|(p, _)| p.clone())
                .collect(),
        },
        roc,
    })
}

/// The calibration as a Markdown report: the procedure, the peaks and the ROC with the chosen
/// point marked.
pub fn report(c: &Calibration) -> String {
    let p = &c.provenance;
    let mut out = String::new();
    out.push_str("# FDD calibration\n\n");
    out.push_str(&format!(
        "Generated by `{}` (with `--write-shipped` it replaces `services/fdd/calibration.toml`, \
         compiled into the FDD); the procedure is `launch/src/calibrate.rs`'s module doc.\n\n",
        p.command
    ));
    out.push_str(&format!(
        "- Calibration: {} worlds of campaign seed {} for each of {}, flown by {} with detection off; \
         persistent peak ({} frames) of the filtered residual over every frame: roll/pitch {:.3e} rad, yaw {:.3e} rad; \
         of the largest rotor speed-tracking residual: {:.1} rad/s.\n",
        p.flights,
        p.campaign_seed,
        p.scenarios.join(", "),
        p.methods.join(", "),
        c.detector.persistence_frames,
        p.peak_rad[0],
        p.peak_rad[2],
        p.peak_speed_rad_s,
    ));
    out.push_str(&format!(
        "- Chosen: factor {} → thresholds roll/pitch {:.3e} rad (yaw {:.3e} rad, not used to detect), speed tracking {:.1} rad/s, persistence {} frames.\n",
        p.factor, c.detector.threshold_rad[0], c.detector.threshold_rad[2], c.detector.speed_threshold_rad_s, c.detector.persistence_frames
    ));
    out.push_str(&format!(
        "- Held out: {} worlds of campaign seed {} for each of {} — never seen by the calibration; \
         the evaluation campaigns use other seeds again (`octo campaign` refuses these two).\n\n",
        p.holdout_flights,
        p.holdout_seed,
        p.holdout_scenarios.join(", ")
    ));
    out.push_str("| factor | threshold roll/pitch (rad) | speed threshold (rad/s) | false alarms / flight hour (held out) | fault-free flights with a false alarm | faults detected | isolated correctly | detection delay p50 / p95 (ms) |\n|---|---|---|---|---|---|---|---|\n");
    for r in &c.roc {
        let chosen = (r.factor - p.factor).abs() < 1e-12;
        out.push_str(&format!(
            "| {}{} | {:.3e} | {:.1} | {:.3} ({} in {:.2} h) | {} / {} | {:.1} % | {:.1} % | {:.0} / {:.0} |\n",
            r.factor,
            if chosen { " **(chosen)**" } else { "" },
            r.threshold_rad[0],
            r.speed_threshold_rad_s,
            r.false_alarms_per_hour,
            r.false_alarms,
            r.flight_hours,
            r.flights_with_false_alarm,
            r.fault_free_flights,
            100.0 * r.detected_fraction,
            100.0 * r.isolated_fraction,
            r.detection_delay_p50_ms,
            r.detection_delay_p95_ms,
        ));
    }
    out
}

/// Writes the calibration file and the report.
pub fn write(c: &Calibration, toml_path: &Path, report_path: &Path) -> anyhow::Result<()> {
    let mut text = String::from(
        "# The FDD's calibration — generated by `octo calibrate-fdd`, reviewed, committed.\n\
         # The procedure: launch/src/calibrate.rs. The report: docs/fdd-calibration.md.\n",
    );
    text.push_str(&c.to_toml().context("cannot serialise the calibration")?);
    for (path, body) in [(toml_path, text), (report_path, report(c))] {
        if let Some(dir) = path.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
        std::fs::write(path, body).with_context(|| format!("cannot write {}", path.display()))?;
    }
    Ok(())
}

/// The thresholds file's name in a calibration folder (`octo calibrate-fdd --out`).
pub const TOML_NAME: &str = "calibration.toml";
/// The report's name in a calibration folder.
pub const REPORT_NAME: &str = "fdd-calibration.md";

/// The shipped files' paths, relative to the repository root (`--write-shipped`).
pub fn default_paths() -> (PathBuf, PathBuf) {
    (
        PathBuf::from("services/fdd").join(TOML_NAME),
        PathBuf::from("docs").join(REPORT_NAME),
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the persistent peak is the largest level held for n frames: a single spike does
    /// not count, a plateau of n frames does.
    #[test]
    fn persistent_peak_needs_n_frames() {
        let mut p = PersistentPeak::new(3);
        for x in [0.1, 5.0, 0.1, 0.2, -0.3, 0.25, 0.4, 0.0] {
            p.push(x);
        }
        // Windows: (0.1,5,0.1) 0.1; (5,0.1,0.2) 0.1; (0.1,0.2,0.3) 0.1; (0.2,0.3,0.25) 0.2;
        // (0.3,0.25,0.4) 0.25; (0.25,0.4,0) 0.
        assert!((p.peak() - 0.25).abs() < 1e-12, "{}", p.peak());
    }

    /// Proves roll and pitch share the larger peak and the factor multiplies every axis.
    #[test]
    fn thresholds_are_the_factor_times_the_peak() {
        let c = thresholds([1e-3, 2e-3, 1e-4], 40.0, 1.5, 10);
        for (got, want) in c.threshold_rad.iter().zip([3e-3, 3e-3, 1.5e-4]) {
            assert!((got - want).abs() < 1e-15, "{got} {want}");
        }
        assert!((c.speed_threshold_rad_s - 60.0).abs() < 1e-12);
        assert_eq!(c.persistence_frames, 10);
    }
}
