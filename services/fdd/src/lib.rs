//! `octo-fdd`: fault detection and isolation: a nonlinear Thau observer on the attitude (the seed's
//! eqs. 24–26) and a detector that turns its residuals into a fault estimate.
//!
//! May depend on: `octo-model` (B, Table II), `shared-types` (without `zero-copy`),
//! `nalgebra`, `serde`. No transport, no runtime, no other stage's crate; the process
//! `octo-fdd` lives in `process/`.
//!
//! # Layout
//! - [`observer`]: the Thau observer, its Riccati gain design and the Lipschitz check.
//! - [`FaultDetector`]: thresholds with a persistence window, isolation by the residual sign
//!   pattern of the paper's Table II (derived from B, see
//!   `octo_model::effectiveness::residual_sign_table`), and re-arming on the new baseline after each isolation, so successive faults are found one
//!   after another.
//!
//! Pure library: samples in, estimates out; no clock, no I/O, no allocation per frame.

#![forbid(unsafe_code)]

pub mod observer;

use octo_model::effectiveness::residual_sign_table;
use octo_model::params::VehicleParams;
use octo_model::{FrameGap, ROTOR_COUNT};
use serde::{Deserialize, Serialize};
use shared_types::messages::{FaultEstimate, Header, NOT_DETECTED, StateSample};

pub use observer::{ObserverGains, ThauObserver};

/// Largest body rate of the envelope over which the observer's convergence condition is
/// checked, rad/s.
pub const ENVELOPE_RATE_RAD_S: f64 = 2.0;

/// Detector settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorConfig {
    /// Observer bandwidths.
    pub observer: ObserverGains,
    /// Thresholds on |r − baseline| for roll, pitch, yaw, rad. See [`DEFAULT_THRESHOLDS_RAD`].
    pub threshold_rad: [f64; 3],
    /// Roll or pitch residual must stay above its threshold this many consecutive samples
    /// (frames, unless the stage skipped some in real time).
    pub persistence_frames: u32,
    /// After roll/pitch confirm a fault, wait at most this many frames for the (weak) yaw
    /// residual to cross its threshold before isolating on its sign anyway.
    pub yaw_wait_frames: u32,
    /// Time constant of the baseline that follows slow residual offsets while armed (an
    /// undetected small loss, a drift), s.
    pub baseline_time_constant_s: f64,
    /// After an isolation, frames to wait for the observer to settle on the new fault model
    /// before taking the residual as the new baseline and re-arming.
    pub settle_frames: u32,
    /// Frames that may be missing between two samples (a stage that fell behind in real time
    /// takes the newest sample) and still be integrated over as one step.
    pub max_bridged_gap_frames: u32,
    /// After a longer gap the observer restarts on the measurement and decisions are held
    /// this many frames (the baseline is kept). A confirmation in progress is dropped: a fault
    /// keeps its residual after the restart and is confirmed again.
    pub resync_frames: u32,
}

/// Residual thresholds, rad. Chosen from fault-free flights: three times the largest residual
/// seen on each axis over the 400 s fault-free and motor-noise scenarios flown by every FDD
/// method, rounded up (`cargo run --release --example calibrate_fdd` prints the peaks, all from
/// the noisy motor; without it the residuals stay below 2e-6 rad because the observer's model
/// of a healthy vehicle is exact up to integration). On flights the calibration never saw
/// (held-out seeds and trajectories, `tests/fdd_flights.rs`) the margin measured 2.7–3.6;
/// `tests/fdd_results.rs` requires at least 2 there. Recalibrate when enabling sensor noise.
pub const DEFAULT_THRESHOLDS_RAD: [f64; 3] = [0.0096, 0.0096, 0.00042];

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            observer: ObserverGains::default(),
            threshold_rad: DEFAULT_THRESHOLDS_RAD,
            persistence_frames: 10,
            yaw_wait_frames: 150,
            baseline_time_constant_s: 5.0,
            settle_frames: 300,
            max_bridged_gap_frames: 4,
            resync_frames: 25,
        }
    }
}

/// Where the detector is in its cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Watching for a roll/pitch residual above threshold; counts consecutive frames.
    Armed { above: u32 },
    /// Roll/pitch confirmed a fault at `since`; waiting for the yaw residual's sign.
    Confirming { since: u64, below: u32 },
    /// A motor was just isolated at `since`; the observer settles on the new fault model.
    Settling { since: u64 },
    /// The observer restarted after a gap in the samples; no decision before `until`.
    Resync { until: u64 },
}

/// The detector: observer, baseline, thresholds, isolation, health estimate.
///
/// Cycle: **armed** — the baseline follows slow offsets of the residual; a roll or pitch
/// residual (minus baseline) above threshold for `persistence_frames` moves to
/// **confirming** — the baseline freezes; as soon as the yaw residual also crosses its
/// threshold (or after `yaw_wait_frames`) the motor whose Table II pattern best matches is
/// declared failed (health 0, in the observer's model too) and the detector goes to
/// **settling** — after `settle_frames` the residual, now explained by the new fault model,
/// becomes the new baseline and the detector re-arms for the next fault.
#[derive(Debug, Clone)]
pub struct FaultDetector {
    config: DetectorConfig,
    observer: ThauObserver,
    signs: [[i8; 3]; ROTOR_COUNT],
    health: [f64; ROTOR_COUNT],
    failed_mask: u8,
    detected_frame: u64,
    baseline: [f64; 3],
    phase: Phase,
    gap: FrameGap,
}

impl FaultDetector {
    /// A detector for `params`.
    pub fn new(params: VehicleParams, config: DetectorConfig) -> Self {
        Self {
            config,
            observer: ThauObserver::new(params, config.observer),
            signs: residual_sign_table(&octo_model::effectiveness::effectiveness_matrix(&params)),
            health: [1.0; ROTOR_COUNT],
            failed_mask: 0,
            detected_frame: NOT_DETECTED,
            baseline: [0.0; 3],
            phase: Phase::Armed { above: 0 },
            gap: FrameGap::default(),
        }
    }

    /// Motors declared failed so far (bit i-1 for motor i).
    pub fn failed_mask(&self) -> u8 {
        self.failed_mask
    }

    /// The healthy motor whose Table II pattern best matches the residuals (normalised by the
    /// thresholds), 0-based, or `None` when every motor is already declared failed.
    pub fn isolate(&self, residual_rad: &[f64; 3]) -> Option<usize> {
        let th = self.config.threshold_rad;
        let normalised: [f64; 3] = std::array::from_fn(|k| residual_rad[k] / th[k]);
        (0..ROTOR_COUNT)
            .filter(|i| self.failed_mask & (1 << i) == 0)
            .map(|i| {
                let score: f64 = (0..3)
                    .map(|k| normalised[k] * f64::from(self.signs[i][k]))
                    .sum();
                (i, score)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// Takes frame k's state sample, returns the fault estimate of frame k. Its residuals are
    /// relative to the baseline: what the thresholds are compared with.
    ///
    /// `dt_s` is the frame period. Frames missing since the previous sample (real time: the
    /// stage fell behind and took the newest) are integrated over as one longer step when at
    /// most `max_bridged_gap_frames`; after a longer gap the observer restarts on this sample
    /// and the detector holds its decisions for `resync_frames` (the jump of the state across
    /// the gap is not a fault).
    pub fn step(&mut self, sample: &StateSample, dt_s: f64) -> FaultEstimate {
        let frame = sample.header.frame;
        let gap = self.gap.frames(frame);
        if gap > u64::from(self.config.max_bridged_gap_frames) {
            self.observer.restart();
            self.phase = match self.phase {
                // Still settling on a new fault model: start the settling window again.
                Phase::Settling { .. } => Phase::Settling { since: frame },
                _ => Phase::Resync {
                    until: frame + u64::from(self.config.resync_frames),
                },
            };
        }
        // The time this step spans: one frame, or a bridged gap (a restart starts anew).
        let step_s = dt_s * gap.min(u64::from(self.config.max_bridged_gap_frames)) as f64;
        let raw = self.observer.step(sample, &self.health, step_s);
        let r: [f64; 3] = std::array::from_fn(|k| raw[k] - self.baseline[k]);
        let th = self.config.threshold_rad;
        let roll_pitch_above = r[0].abs() > th[0] || r[1].abs() > th[1];
        let n = self.config.persistence_frames;
        self.phase = match self.phase {
            Phase::Armed { above } => {
                let above = if roll_pitch_above { above + 1 } else { 0 };
                if above == 0 {
                    let gain = (step_s / self.config.baseline_time_constant_s).min(1.0);
                    for (b, rk) in self.baseline.iter_mut().zip(r) {
                        *b += gain * rk;
                    }
                }
                if above >= n {
                    Phase::Confirming {
                        since: frame,
                        below: 0,
                    }
                } else {
                    Phase::Armed { above }
                }
            }
            Phase::Confirming { since, below } => {
                let below = if roll_pitch_above { 0 } else { below + 1 };
                let yaw_decided = r[2].abs() > th[2];
                let waited = frame.saturating_sub(since) >= u64::from(self.config.yaw_wait_frames);
                if below >= n {
                    Phase::Armed { above: 0 }
                } else if yaw_decided || waited {
                    if let Some(i) = self.isolate(&r) {
                        self.health[i] = 0.0;
                        self.failed_mask |= 1 << i;
                        self.detected_frame = frame;
                    }
                    Phase::Settling { since: frame }
                } else {
                    Phase::Confirming { since, below }
                }
            }
            Phase::Resync { until } => {
                if frame >= until {
                    Phase::Armed { above: 0 }
                } else {
                    Phase::Resync { until }
                }
            }
            Phase::Settling { since } => {
                if frame.saturating_sub(since) >= u64::from(self.config.settle_frames) {
                    self.baseline = raw;
                    Phase::Armed { above: 0 }
                } else {
                    Phase::Settling { since }
                }
            }
        };
        FaultEstimate {
            header: Header {
                frame,
                sim_time_s: sample.header.sim_time_s,
                ..sample.header
            },
            residual_rad: r,
            threshold_rad: th,
            health: self.health,
            failed_mask: self.failed_mask,
            detected_frame: self.detected_frame,
        }
    }
}

#[cfg(test)]
mod tests;
