//! Zero-copy samples exchanged between the services, one per frame.
//!
//! Every message is `#[repr(C)]`, fixed-size, carries an explicit, versioned iceoryx2
//! `type_name` (two builds with different layouts refuse to connect instead of misreading each
//! other), and starts with a [`Header`] that names the frame it belongs to.
//!
//! Frame semantics (`docs/runtime.md`, "One frame"): the plant publishes [`StateSample`] for frame k; the
//! controller answers with [`VirtualInput`] for frame k, the FDD observer with [`FaultEstimate`]
//! for frame k; the allocator turns them into [`MotorCommand`] for frame k, which the plant
//! applies over the step from k to k+1.

#[cfg(feature = "zero-copy")]
use iceoryx2::prelude::ZeroCopySend;

use octo_model::ROTOR_COUNT;

/// Names of the iceoryx2 services of one run. The supervisor scopes them to a per-run
/// namespace (its own iceoryx2 root path and prefix), so the names themselves are fixed.
pub mod service_names {
    /// Plant → controller, FDD: the measured vehicle state.
    pub const STATE: &str = "octoftc/state";
    /// Controller → allocator: the virtual input U = (thrust, roll, pitch, yaw torques).
    pub const VIRTUAL_INPUT: &str = "octoftc/virtual_input";
    /// FDD → allocator: the fault estimate.
    pub const FAULT_ESTIMATE: &str = "octoftc/fault_estimate";
    /// Allocator → plant: the rotor speed commands.
    pub const MOTOR_COMMAND: &str = "octoftc/motor_command";
    /// Supervisor → services: start and stop.
    pub const CONTROL: &str = "octoftc/control";
    /// Services → supervisor: lifecycle state and heartbeat.
    pub const STATUS: &str = "octoftc/status";
    /// Services → supervisor and monitors: loop timing and counters.
    pub const TELEMETRY: &str = "octoftc/telemetry";
    /// `octo inject` → plant: actuator faults injected into a running run.
    pub const INJECTION: &str = "octoftc/injection";
    /// Plant, supervisor → monitors: what happened to the run (injections applied, service
    /// failures, restarts); the last few are kept for monitors that attach later.
    pub const EVENTS: &str = "octoftc/events";
}

/// The four hard-rate stages, as carried in [`Status::stage`] and [`Telemetry::stage`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Stage {
    Plant = 0,
    Controller = 1,
    Fdd = 2,
    Allocator = 3,
}

impl Stage {
    /// Every stage, in frame order.
    pub const ALL: [Stage; 4] = [
        Stage::Plant,
        Stage::Controller,
        Stage::Fdd,
        Stage::Allocator,
    ];

    /// The stage's process (binary) name.
    pub fn binary(self) -> &'static str {
        match self {
            Stage::Plant => "octo-plant",
            Stage::Controller => "octo-controller",
            Stage::Fdd => "octo-fdd",
            Stage::Allocator => "octo-allocator",
        }
    }

    /// The short name used in summaries (`plant`, `controller`, `fdd`, `allocator`).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Plant => "plant",
            Stage::Controller => "controller",
            Stage::Fdd => "fdd",
            Stage::Allocator => "allocator",
        }
    }

    /// The stage with wire id `id`.
    pub fn from_id(id: u32) -> Option<Self> {
        Stage::ALL.into_iter().find(|s| *s as u32 == id)
    }
}

/// [`Control::command`]: nothing (the initial value).
pub const CONTROL_NONE: u32 = 0;
/// [`Control::command`]: start the run.
pub const CONTROL_START: u32 = 1;
/// [`Control::command`]: stop and exit.
pub const CONTROL_STOP: u32 = 2;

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

/// [`Status::state`]: ports are open, waiting for the start command.
pub const STATUS_READY: u32 = 1;
/// [`Status::state`]: running.
pub const STATUS_RUNNING: u32 = 2;
/// [`Status::state`]: the run is over (the plant has written its record).
pub const STATUS_FINISHED: u32 = 3;
/// [`Status::state`]: the service hit an error and is exiting.
pub const STATUS_FAILED: u32 = 4;

/// A service's lifecycle state; published on every change and as a heartbeat.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Status/v1")
)]
#[repr(C)]
pub struct Status {
    /// [`Stage`] as u32.
    pub stage: u32,
    /// One of the `STATUS_*` values.
    pub state: u32,
    /// The service's process id.
    pub pid: u32,
    pub reserved: u32,
    /// Last frame the service handled.
    pub frame: u64,
    /// Monotonic clock at publication, ns.
    pub stamp_ns: u64,
}

/// Percentiles of one timing histogram, µs.
#[derive(Debug, Clone, Copy, Default, PartialEq, serde::Serialize, serde::Deserialize)]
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

/// Common header of every sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Header/v1")
)]
#[repr(C)]
pub struct Header {
    /// Frame number k this sample belongs to (frame k spans simulation time k·1 ms).
    pub frame: u64,
    /// Simulation time of the frame, s.
    pub sim_time_s: f64,
    /// Monotonic clock reading when the plant published the state of this frame, ns. Carried
    /// through every stage so the end-to-end state→motor-command latency can be measured.
    /// 0 in the in-process simulator, which reads no clock.
    pub origin_stamp_ns: u64,
    /// Monotonic clock reading when this sample was published, ns (0 in-process).
    pub publish_stamp_ns: u64,
}

/// The measured vehicle state, published by the plant every frame.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::StateSample/v1")
)]
#[repr(C)]
pub struct StateSample {
    pub header: Header,
    /// Position in the world frame (x, y, z up), m.
    pub position_m: [f64; 3],
    /// Velocity in the world frame, m/s.
    pub velocity_m_s: [f64; 3],
    /// Euler angles roll φ, pitch θ, yaw ψ (Z-Y-X convention), rad.
    pub attitude_rad: [f64; 3],
    /// Euler angle rates φ̇, θ̇, ψ̇, rad/s.
    pub euler_rate_rad_s: [f64; 3],
    /// Body angular rates p, q, r, rad/s.
    pub body_rate_rad_s: [f64; 3],
    /// Measured rotor speeds, rad/s, motor 1 first.
    pub rotor_speed_rad_s: [f64; ROTOR_COUNT],
}

/// The controller's virtual input U = (u_f, τφ, τθ, τψ) and the reference it tracked.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::VirtualInput/v1")
)]
#[repr(C)]
pub struct VirtualInput {
    pub header: Header,
    /// Total thrust along body z, N.
    pub thrust_n: f64,
    /// Torques about body x (roll), y (pitch), z (yaw), N·m.
    pub torque_n_m: [f64; 3],
    /// Position reference of this frame, m.
    pub position_ref_m: [f64; 3],
    /// Attitude reference (roll and pitch from the position loop, yaw reference), rad.
    pub attitude_ref_rad: [f64; 3],
}

/// Rotor speed commands for the step from frame k to k+1.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::MotorCommand/v1")
)]
#[repr(C)]
pub struct MotorCommand {
    pub header: Header,
    /// Commanded rotor speeds, rad/s, motor 1 first, within the motor limits.
    pub rotor_speed_cmd_rad_s: [f64; ROTOR_COUNT],
}

/// Value of [`FaultEstimate::detected_frame`] while nothing has been detected.
pub const NOT_DETECTED: u64 = u64::MAX;

/// The FDD observer's estimate of the actuator faults.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::FaultEstimate/v1")
)]
#[repr(C)]
pub struct FaultEstimate {
    pub header: Header,
    /// Observer residuals r = y − ŷ on roll, pitch, yaw, rad.
    pub residual_rad: [f64; 3],
    /// Detection thresholds on the residuals, rad.
    pub threshold_rad: [f64; 3],
    /// Estimated effectiveness per motor, 1 = healthy, 0 = failed.
    pub health: [f64; ROTOR_COUNT],
    /// Motors declared failed: bit i-1 set for motor i.
    pub failed_mask: u8,
    /// Frame of the most recent detection, or [`NOT_DETECTED`].
    pub detected_frame: u64,
}

impl Default for FaultEstimate {
    fn default() -> Self {
        Self {
            header: Header::default(),
            residual_rad: [0.0; 3],
            threshold_rad: [0.0; 3],
            health: [1.0; ROTOR_COUNT],
            failed_mask: 0,
            detected_frame: NOT_DETECTED,
        }
    }
}

/// A sample that belongs to a frame.
pub trait Framed: Copy {
    /// The sample's header.
    fn header(&self) -> &Header;
    /// The sample's header, to stamp.
    fn header_mut(&mut self) -> &mut Header;
    /// Makes the sample invalid (NaN in its first value): for fault injection in tests.
    fn poison(&mut self);
}

macro_rules! framed {
    ($t:ty, |$s:ident| $poison:expr) => {
        impl Framed for $t {
            fn header(&self) -> &Header {
                &self.header
            }
            fn header_mut(&mut self) -> &mut Header {
                &mut self.header
            }
            fn poison(&mut self) {
                let $s = self;
                $poison;
            }
        }
    };
}

framed!(StateSample, |s| s.position_m[0] = f64::NAN);
framed!(VirtualInput, |s| s.thrust_n = f64::NAN);
framed!(MotorCommand, |s| s.rotor_speed_cmd_rad_s[0] = f64::NAN);
framed!(FaultEstimate, |s| s.residual_rad[0] = f64::NAN);

/// [`Injection::kind`]: effectiveness loss `value` (0..1).
pub const INJECT_LOSS: u32 = 0;
/// [`Injection::kind`]: Gaussian noise of σ = `value` rad/s on the rotor speed.
pub const INJECT_NOISE: u32 = 1;
/// [`Injection::kind`]: clear every fault of the motor.
pub const INJECT_CLEAR: u32 = 2;
/// [`Injection::at_frame`] for "at the next frame boundary".
pub const INJECT_NOW: u64 = u64::MAX;

/// An actuator fault injected into a running run; the plant applies it at a frame boundary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Injection/v1")
)]
#[repr(C)]
pub struct Injection {
    /// Distinguishes requests.
    pub seq: u64,
    /// Motor 1..=8.
    pub motor: u32,
    /// `INJECT_LOSS`, `INJECT_NOISE` or `INJECT_CLEAR`.
    pub kind: u32,
    /// Loss fraction or noise σ, rad/s.
    pub value: f64,
    /// First frame at which it applies, or [`INJECT_NOW`].
    pub at_frame: u64,
}

/// [`Event::kind`]: the plant applied an injected fault (`motor`, `code` = `INJECT_*`, `value`).
pub const EVENT_INJECTION: u32 = 1;
/// [`Event::kind`]: a service failed (`stage`, `pid` of the dead process, `code` =
/// `ACTION_*`, `text` = what happened).
pub const EVENT_INCIDENT: u32 = 2;
/// [`Event::kind`]: the supervisor restarted a service (`stage`, `pid` of the new process,
/// `count` = its restarts so far).
pub const EVENT_RESTART: u32 = 3;
/// [`Event::kind`]: one of the scenario's planned faults began (`motor`, `code` = `INJECT_*`,
/// `value`).
pub const EVENT_FAULT: u32 = 4;
/// [`Event::code`] of an incident: the service will be restarted.
pub const ACTION_RESTART: u32 = 1;
/// [`Event::code`] of an incident: the restart limit is reached; the run ends.
pub const ACTION_GAVE_UP: u32 = 2;
/// [`Event::code`] of an incident: the plant failed; the run ends (fail-stop).
pub const ACTION_FAIL_STOP: u32 = 3;

/// Bytes of [`Event::text`].
pub const EVENT_TEXT_BYTES: usize = 96;

/// Something that happened to a run, for monitors. Not part of the frame chain: published when
/// it happens, with a short history for late subscribers.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Event/v1")
)]
#[repr(C)]
pub struct Event {
    /// Increases with every event of one publisher.
    pub seq: u64,
    /// `EVENT_*`.
    pub kind: u32,
    /// The [`Stage`] concerned, as u32.
    pub stage: u32,
    /// The plant's frame when it happened.
    pub frame: u64,
    /// Motor 1..=8 (injections), 0 otherwise.
    pub motor: u32,
    /// `INJECT_*` (injections) or `ACTION_*` (incidents).
    pub code: u32,
    /// Loss fraction or noise σ (rad/s) of an injection.
    pub value: f64,
    /// Process id concerned: the failed process (incidents), the new one (restarts).
    pub pid: u32,
    /// Restarts of the service so far (restarts).
    pub count: u32,
    /// Readable detail, UTF-8, zero-padded (see [`Event::text`]).
    pub text_bytes: [u8; EVENT_TEXT_BYTES],
}

impl Default for Event {
    fn default() -> Self {
        Self {
            seq: 0,
            kind: 0,
            stage: 0,
            frame: 0,
            motor: 0,
            code: 0,
            value: 0.0,
            pid: 0,
            count: 0,
            text_bytes: [0; EVENT_TEXT_BYTES],
        }
    }
}

impl Event {
    /// Sets the detail text, cut at a character boundary to fit [`EVENT_TEXT_BYTES`].
    pub fn with_text(mut self, text: &str) -> Self {
        let mut end = text.len().min(EVENT_TEXT_BYTES);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.text_bytes = [0; EVENT_TEXT_BYTES];
        self.text_bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
        self
    }

    /// The detail text (up to the first zero byte; invalid UTF-8 is cut off).
    pub fn text(&self) -> &str {
        let len = self
            .text_bytes
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(EVENT_TEXT_BYTES);
        match std::str::from_utf8(&self.text_bytes[..len]) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&self.text_bytes[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum SampleError {
    /// A field holds NaN or an infinity.
    #[error("field `{0}` is not finite")]
    NotFinite(&'static str),
}

/// Checks that every floating-point field of a sample is finite, naming the first that is not.
/// Every stage calls this on what it receives; a refused sample is counted, never used.
pub trait Validate {
    /// `Ok` when every field is finite.
    fn validate(&self) -> Result<(), SampleError>;
}

fn finite(name: &'static str, values: &[f64]) -> Result<(), SampleError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SampleError::NotFinite(name))
    }
}

impl Validate for StateSample {
    fn validate(&self) -> Result<(), SampleError> {
        finite("sim_time_s", &[self.header.sim_time_s])?;
        finite("position_m", &self.position_m)?;
        finite("velocity_m_s", &self.velocity_m_s)?;
        finite("attitude_rad", &self.attitude_rad)?;
        finite("euler_rate_rad_s", &self.euler_rate_rad_s)?;
        finite("body_rate_rad_s", &self.body_rate_rad_s)?;
        finite("rotor_speed_rad_s", &self.rotor_speed_rad_s)
    }
}

impl Validate for VirtualInput {
    fn validate(&self) -> Result<(), SampleError> {
        finite("thrust_n", &[self.thrust_n])?;
        finite("torque_n_m", &self.torque_n_m)?;
        finite("position_ref_m", &self.position_ref_m)?;
        finite("attitude_ref_rad", &self.attitude_ref_rad)
    }
}

impl Validate for MotorCommand {
    fn validate(&self) -> Result<(), SampleError> {
        finite("rotor_speed_cmd_rad_s", &self.rotor_speed_cmd_rad_s)
    }
}

impl Validate for Event {
    fn validate(&self) -> Result<(), SampleError> {
        finite("value", &[self.value])
    }
}

impl Validate for FaultEstimate {
    fn validate(&self) -> Result<(), SampleError> {
        finite("residual_rad", &self.residual_rad)?;
        finite("threshold_rad", &self.threshold_rad)?;
        finite("health", &self.health)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_nan_anywhere_is_refused_and_named() {
        let mut s = StateSample::default();
        assert_eq!(s.validate(), Ok(()));
        s.attitude_rad[1] = f64::NAN;
        assert_eq!(s.validate(), Err(SampleError::NotFinite("attitude_rad")));
        let u = VirtualInput {
            thrust_n: f64::INFINITY,
            ..Default::default()
        };
        assert_eq!(u.validate(), Err(SampleError::NotFinite("thrust_n")));
        let mut m = MotorCommand::default();
        m.rotor_speed_cmd_rad_s[7] = f64::NEG_INFINITY;
        assert!(m.validate().is_err());
    }

    #[test]
    fn event_text_round_trips_and_is_cut_at_a_character_boundary() {
        let e = Event::default().with_text("killed: signal 9 (SIGKILL)");
        assert_eq!(e.text(), "killed: signal 9 (SIGKILL)");
        let long = "é".repeat(EVENT_TEXT_BYTES); // 2 bytes each
        let e = Event::default().with_text(&long);
        assert_eq!(e.text().len(), EVENT_TEXT_BYTES);
        assert!(e.text().chars().all(|c| c == 'é'));
        let odd = format!("x{long}");
        assert_eq!(
            Event::default().with_text(&odd).text().len(),
            EVENT_TEXT_BYTES - 1
        );
        let mut bad = Event::default();
        bad.text_bytes[..3].copy_from_slice(&[b'o', b'k', 0xff]);
        assert_eq!(bad.text(), "ok");
    }

    #[test]
    fn messages_have_fixed_sizes() {
        // Layout changes must bump the `type_name` version; this pins the current sizes.
        assert_eq!(core::mem::size_of::<Header>(), 32);
        assert_eq!(core::mem::size_of::<StateSample>(), 32 + 8 * 23);
        assert_eq!(core::mem::size_of::<MotorCommand>(), 32 + 8 * 8);
        assert_eq!(core::mem::size_of::<Event>(), 48 + EVENT_TEXT_BYTES);
    }
}
