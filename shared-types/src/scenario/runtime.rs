//! The multi-process sections: injected stage faults (`[[stage_faults]]`), deadlines
//! (`[deadlines]`) and supervision (`[supervision]`).

use serde::{Deserialize, Serialize};

use super::FieldError;
use super::bounds::{check, check_int, runtime as b};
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
    /// A restarted controller, FDD or allocator resumes from its last checkpoint (warm);
    /// `false` restarts it from scratch (cold), e.g. to measure what the handover buys.
    /// Default true.
    pub warm_restart: bool,
}

impl Default for SupervisionConfig {
    fn default() -> Self {
        Self {
            max_restarts: 3,
            restart_backoff_ms: 20.0,
            hang_frames: 250,
            warm_restart: true,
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
        let bound = if self.kind == StageFaultKind::Stall {
            b::STALL_MS
        } else {
            b::DURATION_MS
        };
        check("duration_ms", self.duration_ms, bound).map_err(|e| {
            if self.kind == StageFaultKind::Stall {
                FieldError::new("duration_ms", format!("a stall {}", e.problem))
            } else {
                e
            }
        })
    }
}

impl DeadlinesConfig {
    /// Every budget within the 1 ms frame ([`b::DEADLINE_US`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        for (name, v) in [
            ("controller_us", self.controller_us),
            ("fdd_us", self.fdd_us),
            ("allocator_us", self.allocator_us),
        ] {
            check(name, v, b::DEADLINE_US)
                .map_err(|e| FieldError::new(name, format!("{} (the 1 ms frame)", e.problem)))?;
        }
        Ok(())
    }
}

impl SupervisionConfig {
    /// A bounded number of restarts and backoff, and a hang threshold of 10 frames to 10
    /// minutes ([`b`]).
    pub fn validate(&self) -> Result<(), FieldError> {
        check_int("max_restarts", self.max_restarts.into(), b::MAX_RESTARTS)?;
        check(
            "restart_backoff_ms",
            self.restart_backoff_ms,
            b::RESTART_BACKOFF_MS,
        )?;
        check_int("hang_frames", self.hang_frames, b::HANG_FRAMES)
    }
}
