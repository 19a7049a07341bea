//! How metrics are computed (`[metrics]`) and what the run writes (`[output]`).
//! Sensor noise is part of the world (`[world.sensors]`).

use serde::{Deserialize, Serialize};

use super::FieldError;

/// How the metrics (`docs/cli.md`, "The summary") are computed.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct MetricsConfig {
    /// Tracking metrics ignore the first `settle_s` seconds (the take-off transient), s.
    /// Default 5.
    pub settle_s: f64,
    /// Smallest recovery band, m: an absolute floor, off by default (0) so that no fixed
    /// figure decides a ranking. See [`crate::metrics`] for the rule.
    pub recovery_band_m: f64,
    /// The band is at least this factor times the largest error in the
    /// `pre_fault_window_s` before the fault. Default 2.
    pub recovery_band_factor: f64,
    /// The band is also at least the pre-fault error plus this fraction of the fault's own
    /// excursion above it (peak − pre-fault). Default 0.1.
    pub recovery_peak_fraction: f64,
    /// Length of the pre-fault window, s. Default 5.
    pub pre_fault_window_s: f64,
}

impl Default for MetricsConfig {
    fn default() -> Self {
        Self {
            settle_s: 5.0,
            recovery_band_m: 0.0,
            recovery_band_factor: 2.0,
            recovery_peak_fraction: 0.1,
            pre_fault_window_s: 5.0,
        }
    }
}

/// What a run writes besides its summary.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OutputConfig {
    /// Write one time-series row every this many frames. Default 10 (100 Hz).
    pub timeseries_every_frames: u32,
}

impl Default for OutputConfig {
    fn default() -> Self {
        Self {
            timeseries_every_frames: 10,
        }
    }
}

/// Each named value must be finite and at least 0.
fn non_negative(values: &[(&str, f64)]) -> Result<(), FieldError> {
    for &(name, v) in values {
        if !(v.is_finite() && v >= 0.0) {
            return Err(FieldError::new(name, format!("must be >= 0, got {v}")));
        }
    }
    Ok(())
}

impl MetricsConfig {
    /// Every value finite and at least 0.
    pub fn validate(&self) -> Result<(), FieldError> {
        non_negative(&[
            ("settle_s", self.settle_s),
            ("recovery_band_m", self.recovery_band_m),
            ("recovery_band_factor", self.recovery_band_factor),
            ("recovery_peak_fraction", self.recovery_peak_fraction),
            ("pre_fault_window_s", self.pre_fault_window_s),
        ])
    }
}

impl OutputConfig {
    /// At least one frame between time-series rows.
    pub fn validate(&self) -> Result<(), FieldError> {
        if self.timeseries_every_frames == 0 {
            return Err(FieldError::new(
                "timeseries_every_frames",
                "must be at least 1",
            ));
        }
        Ok(())
    }
}
