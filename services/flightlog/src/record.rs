//! What a run hands the flight log.

use octo_model::ROTOR_COUNT;
use serde::{Deserialize, Serialize};
use shared_types::messages::{Event, FaultEstimate, MotorCommand, StateSample, VirtualInput};

use crate::messages::StageTiming;
pub use shared_types::run_folder::LogLevel;

/// Everything the log keeps of one frame k: the plant's truth and measurement, what each stage
/// received and sent, the command applied, the actuators' condition.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameRecord {
    /// The true state at frame k (noise-free; the header names the frame).
    pub truth: StateSample,
    /// The true attitude as a unit quaternion (w, x, y, z), body → world.
    pub attitude_wxyz: [f64; 4],
    /// The measurement of frame k, as the controller and the FDD received it.
    pub measurement: StateSample,
    /// The newest virtual input the plant had received by frame k (in real time it may be an
    /// older frame's; None before the first).
    pub virtual_input: Option<VirtualInput>,
    /// The newest fault estimate the plant had received by frame k.
    pub estimate: Option<FaultEstimate>,
    /// The allocator's motor command of frame k, when it came in time.
    pub command: Option<MotorCommand>,
    /// The rotor commands the plant applied over the step k → k+1 (the last good ones when
    /// the command was late or refused), rad/s.
    pub applied_rad_s: [f64; ROTOR_COUNT],
    /// Each rotor's effectiveness 1 − ε in force.
    pub effectiveness: [f64; ROTOR_COUNT],
    /// Each rotor's speed-noise σ in force, rad/s.
    pub speed_noise_rad_s: [f64; ROTOR_COUNT],
    /// Each rotor's mode: 0 driven, 1 propeller lost, 2 stopped.
    pub rotor_mode: [u8; ROTOR_COUNT],
    /// Multi-process runs: the frame's timing.
    pub timing: Option<StageTiming>,
    /// When the plant recorded the frame.
    pub clocks: Clocks,
}

/// The clocks when a frame was recorded: the wall clock (Unix time, ns; 0 when the run keeps
/// simulated time) and the monotonic clock of the samples' stamps (ns), read together, so a
/// stamp converts to wall-clock time.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Clocks {
    pub wall_ns: u64,
    pub mono_ns: u64,
}

/// What the log receives.
#[derive(Debug, Clone, Copy, PartialEq)]
// Held inline on purpose: a Box would allocate on every frame, inside the run's loop.
#[allow(clippy::large_enum_variant)]
pub enum LogItem {
    /// A frame.
    Frame(FrameRecord),
    /// A run event (injection applied, planned fault begun, incident, restart), with the wall
    /// clock (Unix time, ns) when it was seen in real time, else 0.
    Event(Event, u64),
    /// A stage's telemetry report, with the wall clock (real time) or 0.
    Telemetry(shared_types::messages::Telemetry, u64),
}

/// The run a log belongs to (its metadata record, `octoftc`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunInfo {
    /// How it ran: `in-process`, `lockstep` or `realtime`.
    pub mode: String,
    /// The method flown.
    pub method: String,
    /// The flight flown (`flight.json`: the scenario and everything drawn from its seed), as
    /// JSON: what `octo replay` rebuilds the stages from.
    pub flight_json: String,
    /// The scenario's name.
    pub scenario: String,
    /// The scenario's seed.
    pub seed: u64,
    /// The FDD settings the run used, as TOML (replay rebuilds the FDD with them).
    pub fdd_toml: String,
    /// The controller gains the run used, as TOML.
    pub gains_toml: String,
}

/// What is known only at the end of a run.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Closing {
    /// The trajectory digest (BLAKE3 of the plant's state, `summary.json`'s `digest`).
    pub digest: String,
    /// Frames flown.
    pub frames: u64,
}

impl FrameRecord {
    /// The record of `plant`'s current frame, with what the stages sent for it and the rotor
    /// commands `applied` over the coming step.
    #[allow(clippy::too_many_arguments)]
    pub fn of(
        plant: &octo_plant::Plant,
        measurement: &StateSample,
        virtual_input: Option<&VirtualInput>,
        estimate: Option<&FaultEstimate>,
        command: Option<&MotorCommand>,
        applied_rad_s: &[f64; ROTOR_COUNT],
        timing: Option<StageTiming>,
        clocks: Clocks,
    ) -> Self {
        let x = plant.state();
        let q = x.attitude.quaternion();
        let condition = plant.condition();
        let frame = plant.frame();
        let truth = StateSample {
            header: shared_types::messages::Header {
                frame,
                sim_time_s: frame as f64 * octo_model::FRAME_PERIOD_S,
                origin_stamp_ns: measurement.header.origin_stamp_ns,
                publish_stamp_ns: measurement.header.publish_stamp_ns,
            },
            position_m: x.position_m.into(),
            velocity_m_s: x.velocity_m_s.into(),
            attitude_rad: x.euler_rad(),
            euler_rate_rad_s: x.euler_rate_rad_s(),
            body_rate_rad_s: x.body_rate_rad_s.into(),
            rotor_speed_rad_s: x.rotor_speed_rad_s,
        };
        Self {
            truth,
            attitude_wxyz: [q.w, q.i, q.j, q.k],
            measurement: *measurement,
            virtual_input: virtual_input.copied(),
            estimate: estimate.copied(),
            command: command.copied(),
            applied_rad_s: *applied_rad_s,
            effectiveness: condition.effectiveness,
            speed_noise_rad_s: condition.speed_noise_rad_s,
            rotor_mode: condition.mode.map(|m| match m {
                octo_plant::dynamics::RotorMode::Driven => 0,
                octo_plant::dynamics::RotorMode::PropLost => 1,
                octo_plant::dynamics::RotorMode::Stopped => 2,
            }),
            timing: timing.map(|t| StageTiming {
                header: truth.header,
                ..t
            }),
            clocks,
        }
    }
}
