//! The run's lifecycle: the supervisor's [`Control`] commands, each service's [`Status`]
//! and its loop [`Telemetry`].

#[cfg(feature = "zero-copy")]
use iceoryx2::prelude::ZeroCopySend;

use super::codes::{ControlCommand, LifecycleState, Stage, UnknownCode};

/// A command from the supervisor; services keep the latest.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Control/v1")
)]
#[repr(C)]
pub struct Control {
    /// Increases with every command.
    pub seq: u64,
    /// [`CONTROL_NONE`], [`CONTROL_START`] or [`CONTROL_STOP`].
    pub command: u32,
    pub reserved: u32,
    /// Monotonic clock at which frame 0 starts (real-time mode), ns.
    pub start_stamp_ns: u64,
}

/// A service's lifecycle state; published on every change and as a heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Status/v2")
)]
#[repr(C)]
pub struct Status {
    /// [`Stage`] as u32.
    pub stage: u32,
    /// One of the `STATUS_*` values.
    pub state: u32,
    /// The service's process id.
    pub pid: u32,
    /// [`RestartKind`](super::RestartKind) as u32: `Unset` except in the one report a
    /// restarted service sends when it decided between a warm and a cold start.
    pub restart: u32,
    /// Last frame the service handled (in a warm restart's report: the checkpoint's frame).
    pub frame: u64,
    /// Monotonic clock at publication, ns.
    pub stamp_ns: u64,
}

/// Percentiles of one timing histogram, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Percentiles/v1")
)]
#[repr(C)]
pub struct Percentiles {
    /// Samples recorded.
    pub count: u64,
    pub p50_us: f64,
    pub p99_us: f64,
    pub p999_us: f64,
    pub max_us: f64,
}

/// A service's loop timing and counters, published periodically and at the end of the run.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Telemetry/v2")
)]
#[repr(C)]
pub struct Telemetry {
    /// [`Stage`] as u32.
    pub stage: u32,
    pub pid: u32,
    /// Frames handled.
    pub frames: u64,
    /// Execution time of one frame's work (receive to publish).
    pub exec: Percentiles,
    /// Time between the starts of successive frames.
    pub period: Percentiles,
    /// Plant: state published → motor command received (end to end). Others: state published
    /// → this stage's output published.
    pub latency: Percentiles,
    /// Plant in real-time mode: lateness of every tick against its schedule (catch-up ticks
    /// after a stall included).
    pub lateness: Percentiles,
    /// Plant in real-time mode: lateness of the ticks it actually slept for (what cyclictest
    /// measures).
    pub wakeup: Percentiles,
    /// Frames whose input did not arrive in time (the last good value was used).
    pub deadline_misses: u64,
    /// Incoming samples refused (NaN or infinity); the last good value was used.
    pub rejected_samples: u64,
    /// Plant in real-time mode: ticks whose time had already passed when the plant got to
    /// them (run back to back to catch up after a stall).
    pub overruns: u64,
    /// Plant in real-time mode: the deadline misses it attributed to each stage (index =
    /// [`Stage`] as u32; the plant's own entry counts frames it started too late itself).
    pub attributed_misses: [u64; 4],
    /// 1 in the last telemetry a service publishes.
    pub final_report: u32,
    pub reserved: u32,
}

impl Control {
    /// Command number `seq`.
    pub fn new(seq: u64, command: ControlCommand, start_stamp_ns: u64) -> Self {
        Self {
            seq,
            command: command.code(),
            reserved: 0,
            start_stamp_ns,
        }
    }

    /// The command, or the unknown code.
    pub fn command(&self) -> Result<ControlCommand, UnknownCode> {
        ControlCommand::try_from(self.command)
    }
}

impl Status {
    /// The service's stage, or the unknown code.
    pub fn stage(&self) -> Result<Stage, UnknownCode> {
        Stage::try_from(self.stage)
    }

    /// The lifecycle state, or the unknown code.
    pub fn state(&self) -> Result<LifecycleState, UnknownCode> {
        LifecycleState::try_from(self.state)
    }

    /// The restart report's kind, or the unknown code.
    pub fn restart(&self) -> Result<super::RestartKind, UnknownCode> {
        super::RestartKind::try_from(self.restart)
    }
}

impl Telemetry {
    /// The service's stage, or the unknown code.
    pub fn stage(&self) -> Result<Stage, UnknownCode> {
        Stage::try_from(self.stage)
    }
}
