//! The FDD's calibration: `services/fdd/calibration.toml`, written by `octo calibrate-fdd`
//! and reviewed like code. It holds what the detector's defaults take from it (thresholds and
//! persistence) and how they were chosen (the calibration flights, the peaks measured on
//! them, the factor), so a reader can check the choice and rerun it.
//!
//! The file is compiled in; [`calibrated`] parses it once (a malformed file fails the unit
//! test below, so it cannot ship).

use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

/// The calibration file's text, as shipped.
pub const CALIBRATION_TOML: &str = include_str!("../calibration.toml");

/// What the detector's defaults take from the calibration.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibrated {
    /// Thresholds on the filtered roll, pitch, yaw residuals, rad.
    pub threshold_rad: [f64; 3],
    /// Consecutive frames above threshold that make a detection.
    pub persistence_frames: u32,
    /// Threshold on a rotor's filtered speed-tracking residual, rad/s.
    pub speed_threshold_rad_s: f64,
}

/// How the thresholds were chosen.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Provenance {
    /// The command that wrote the file.
    pub command: String,
    /// Scenario files of the calibration flights.
    pub scenarios: Vec<String>,
    /// Campaign seed of the calibration flights (held-out evaluation uses other seeds).
    pub campaign_seed: u64,
    /// Flights per scenario.
    pub flights: u32,
    /// Methods flown (detection disabled, so every flight is fault-free in the FDD's eyes).
    pub methods: Vec<String>,
    /// Largest persistent filtered residual per axis over every frame of every calibration
    /// flight (the level a detection needs to exceed), rad.
    pub peak_rad: [f64; 3],
    /// Largest persistent filtered speed-tracking residual over every rotor, frame and
    /// calibration flight, rad/s.
    #[serde(default)]
    pub peak_speed_rad_s: f64,
    /// threshold = factor × peak.
    pub factor: f64,
    /// Campaign seed of the held-out evaluation flights (the ROC).
    pub holdout_seed: u64,
    /// Held-out flights per scenario.
    pub holdout_flights: u32,
    /// Scenario files of the held-out flights.
    pub holdout_scenarios: Vec<String>,
}

/// One point of the ROC: a threshold factor flown on the held-out flights.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RocPoint {
    pub factor: f64,
    pub threshold_rad: [f64; 3],
    /// The speed-tracking threshold at this factor, rad/s.
    #[serde(default)]
    pub speed_threshold_rad_s: f64,
    /// Decisions no fault explains, on the held-out fault-free flights.
    pub false_alarms: u64,
    pub flight_hours: f64,
    pub false_alarms_per_hour: f64,
    pub flights_with_false_alarm: u64,
    pub fault_free_flights: u64,
    /// Faults to detect on the held-out single-loss flights.
    pub faults: u64,
    pub detected_fraction: f64,
    pub isolated_fraction: f64,
    /// Detection delay quantiles over the detected faults, ms (NaN when none was detected).
    pub detection_delay_p50_ms: f64,
    pub detection_delay_p95_ms: f64,
}

/// The calibration file.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Calibration {
    pub detector: Calibrated,
    pub provenance: Provenance,
    /// The ROC on the held-out flights, by factor.
    #[serde(default)]
    pub roc: Vec<RocPoint>,
}

impl Calibration {
    /// Parses a calibration file.
    pub fn parse(text: &str) -> Result<Self, toml::de::Error> {
        toml::from_str(text)
    }

    /// The file's text (what [`Calibration::parse`] reads back).
    pub fn to_toml(&self) -> Result<String, toml::ser::Error> {
        toml::to_string(self)
    }
}

/// The shipped calibration.
///
/// # Panics
/// If the compiled-in file does not parse — which the unit test `the_shipped_file_parses`
/// rules out before anything ships.
pub fn calibrated() -> &'static Calibration {
    static CELL: OnceLock<Calibration> = OnceLock::new();
    CELL.get_or_init(|| {
        Calibration::parse(CALIBRATION_TOML)
            .unwrap_or_else(|e| panic!("services/fdd/calibration.toml: {e}"))
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the shipped file parses, its thresholds are positive and finite and are the
    /// stated factor times the stated peaks.
    #[test]
    fn the_shipped_file_parses() {
        let c = Calibration::parse(CALIBRATION_TOML).unwrap();
        for k in 0..3 {
            let th = c.detector.threshold_rad[k];
            assert!(th.is_finite() && th > 0.0);
            let expected = c.provenance.factor * c.provenance.peak_rad[k];
            assert!((th - expected).abs() <= 1e-12 + 1e-9 * expected, "axis {k}");
        }
        let speed = c.detector.speed_threshold_rad_s;
        let expected = c.provenance.factor * c.provenance.peak_speed_rad_s;
        assert!(speed.is_finite() && speed > 0.0);
        assert!((speed - expected).abs() <= 1e-9 * expected, "speed");
        assert!(c.detector.persistence_frames >= 1);
    }

    /// Proves a misspelt key is refused, naming it.
    #[test]
    fn an_unknown_key_is_refused() {
        let text = CALIBRATION_TOML.replace("persistence_frames", "persistance_frames");
        let e = Calibration::parse(&text).unwrap_err().to_string();
        assert!(e.contains("persistance_frames"), "{e}");
    }
}
