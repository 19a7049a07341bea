//! How metrics are computed (`[metrics]`) and what the run writes (`[output]`).
//! Sensor noise is part of the world (`[world.sensors]`).

use serde::{Deserialize, Serialize};

use super::FieldError;
use super::bounds::{check, check_int};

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

impl MetricsConfig {
    /// Every value within its bound ([`super::bounds::metrics`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        use super::bounds::metrics as b;
        for (name, v, bound) in [
            ("settle_s", self.settle_s, b::SETTLE_S),
            ("recovery_band_m", self.recovery_band_m, b::RECOVERY_BAND_M),
            (
                "recovery_band_factor",
                self.recovery_band_factor,
                b::RECOVERY_BAND_FACTOR,
            ),
            (
                "recovery_peak_fraction",
                self.recovery_peak_fraction,
                b::RECOVERY_PEAK_FRACTION,
            ),
            (
                "pre_fault_window_s",
                self.pre_fault_window_s,
                b::PRE_FAULT_WINDOW_S,
            ),
        ] {
            check(name, v, bound)?;
        }
        Ok(())
    }
}

impl OutputConfig {
    /// At least one frame between time-series rows, at most a million.
    pub fn validate(&self) -> Result<(), FieldError> {
        check_int(
            "timeseries_every_frames",
            self.timeseries_every_frames.into(),
            super::bounds::runtime::TIMESERIES_EVERY_FRAMES,
        )
    }
}
