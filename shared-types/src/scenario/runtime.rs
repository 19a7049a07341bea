//! The multi-process sections: injected stage faults (`[[stage_faults]]`), deadlines
//! (`[deadlines]`) and supervision (`[supervision]`).

use serde::{Deserialize, Serialize};

use super::FieldError;
use crate::messages::Stage;

/// What an injected stage fault does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageFaultKind {
    /// The stage publishes NaN in its output of that frame.
    Nan,
    /// The stage sleeps `duration_ms` before handling that frame.
    Stall,
    /// The stage's process exits when it reaches that frame.
    Exit,
}

/// A fault injected into a stage of the multi-process runtime, for testing deadline logic and
/// sample validation. The in-process simulator ignores these.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageFaultSpec {
    /// The stage.
    pub stage: Stage,
    /// The frame.
    pub frame: u64,
    /// What happens.
    pub kind: StageFaultKind,
    /// Length of a stall, ms.
    #[serde(default)]
    pub duration_ms: f64,
}

/// Per-stage deadlines of real-time runs, µs after the frame's state was published. A stage
/// whose output of frame k is not published by its deadline is charged a deadline miss; the
/// allocator only when its inputs were on time (its lateness then is its own).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct DeadlinesConfig {
    /// Controller's virtual input. Default 400.
    pub controller_us: f64,
    /// FDD's fault estimate. Default 400.
    pub fdd_us: f64,
    /// Allocator's motor command. Default 800 (the plant needs it before the next 1 ms tick).
    pub allocator_us: f64,
}

impl Default for DeadlinesConfig {
    fn default() -> Self {
        Self {
            controller_us: 400.0,
            fdd_us: 400.0,
            allocator_us: 800.0,
        }
    }
}

/// How the supervisor treats failing services in multi-process runs.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct SupervisionConfig {
    /// Restarts allowed per service (the plant is never restarted: it is fail-stop).
    /// Default 3.
    pub max_restarts: u32,
    /// Wait before the first restart, ms; doubled for each further restart of the same
    /// service. Default 20.
    pub restart_backoff_ms: f64,
    /// A service that is behind the plant and has published nothing for this long (ms, i.e.
    /// frames of wall-clock time) is taken as hung, killed and restarted. Default 250.
    pub hang_frames: u64,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            max_restarts: 3,
            restart_backoff_ms: 20.0,
            hang_frames: 250,
        }
    }
}

impl StageFaultSpec {
    /// Checks the fault against a run of `frames` frames.
    pub fn validate(&self, frames: u64) -> Result<(), FieldError> {
        if self.frame >= frames {
            return Err(FieldError::new(
                "frame",
                format!(
                    "must be below the run's {frames} frames, got {}",
                    self.frame
                ),
            ));
        }
        if self.kind == StageFaultKind::Stall
            && !(self.duration_ms.is_finite()
                && self.duration_ms > 0.0
                && self.duration_ms <= 60_000.0)
        {
            return Err(FieldError::new(
                "duration_ms",
                format!(
                    "a stall needs 0 < duration_ms <= 60000, got {}",
                    self.duration_ms
                ),
            ));
        }
        Ok(())
    }
}

impl DeadlinesConfig {
    /// Every budget within the 1 ms frame.
    pub fn validate(&self) -> Result<(), FieldError> {
        for (name, v) in [
            ("controller_us", self.controller_us),
            ("fdd_us", self.fdd_us),
            ("allocator_us", self.allocator_us),
        ] {
            if !(v.is_finite() && v > 0.0 && v <= 1000.0) {
                return Err(FieldError::new(
                    name,
                    format!("must be within the 1 ms frame, 0 < value <= 1000 µs, got {v}"),
                ));
            }
        }
        Ok(())
    }
}

impl SupervisionConfig {
    /// A bounded backoff and a hang threshold of at least 10 frames.
    pub fn validate(&self) -> Result<(), FieldError> {
        if !(self.restart_backoff_ms.is_finite()
            && (0.0..=10_000.0).contains(&self.restart_backoff_ms))
        {
            return Err(FieldError::new(
                "restart_backoff_ms",
                format!("must be within 0..=10000, got {}", self.restart_backoff_ms),
            ));
        }
        if self.hang_frames < 10 {
            return Err(FieldError::new(
                "hang_frames",
                format!("must be at least 10, got {}", self.hang_frames),
            ));
        }
        Ok(())
    }
}
