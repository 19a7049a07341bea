//! The summary schema: what `summary.json` holds for every run.

use serde::{Deserialize, Serialize};

use super::report::{Incident, Timing};
use crate::flight::Flight;
use crate::scenario::FailureMode;

/// Tracking metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub settle_s: f64,
    pub rms_error_m: f64,
    pub max_error_m: f64,
}

/// What happened after one fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    pub t_s: f64,
    pub motor: u8,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub noise_sigma_rad_s: Option<f64>,
    /// How the rotor failed (omitted for the default, `effectiveness`).
    #[serde(default, skip_serializing_if = "FailureMode::is_effectiveness")]
    pub mode: FailureMode,
    pub max_deviation_m: f64,
    pub recovery_band_m: f64,
    pub recovery_s: Option<f64>,
    /// Time the FDD detected this fault (confirmed it on its pair, before isolation), s (null
    /// without FDD or detection).
    pub detected_s: Option<f64>,
    /// `detected_s − t_s`, s.
    #[serde(default)]
    pub detection_delay_s: Option<f64>,
    /// Time the FDD isolated a motor (or withheld the isolation) for this fault, s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolated_s: Option<f64>,
    /// The motor the FDD isolated for this fault (null without FDD, detection, or when the
    /// isolation was withheld).
    pub isolated_motor: Option<u8>,
    /// The pair the FDD could not tell apart ("motor 1 or 2"), when it withheld the isolation.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub withheld_motors: Option<[u8; 2]>,
    /// The FDD's probability that its upper/lower choice was right.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub isolation_confidence: Option<f64>,
    /// The FDD's estimate ε̂ of this fault's loss (at the end of the fault's window; for a
    /// withheld pair, the pair's total).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss_estimate: Option<f64>,
    /// How the FDD says the rotor failed: `motor-stop` or `prop-loss` from its speed tracking,
    /// `effectiveness` from the airframe residual alone.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub mode_estimate: Option<FailureMode>,
    /// When the FDD revised its declaration for this fault (to the partner, or to the whole
    /// pair), s.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revised_s: Option<f64>,
    /// The motor declared first, when the revision moved the declaration to its partner
    /// (`isolated_motor` is the one declared after it).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revised_from_motor: Option<u8>,
    /// The revision declared the whole pair (both rotors of the arm) for this fault.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub isolated_pair: bool,
}

impl FaultReport {
    /// True when the fault takes thrust away: what an FDD should detect
    /// ([`crate::scenario::Fault::removes_thrust`]).
    pub fn can_be_detected(&self) -> bool {
        crate::scenario::Fault {
            t_s: self.t_s,
            motor: self.motor,
            loss: self.loss,
            noise_sigma_rad_s: self.noise_sigma_rad_s,
            mode: self.mode,
        }
        .removes_thrust()
    }
}

/// One FDD decision: at `frame`, `motor` (1..=8) was declared failed — or, when `withheld`,
/// the isolation between `motor` and its coaxial partner was withheld.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Detection {
    pub frame: u64,
    pub motor: u8,
    /// Frame the fault was detected (before the isolation), ≤ `frame`.
    #[serde(default)]
    pub detected_frame: u64,
    /// The isolation was withheld: `motor` or its partner.
    #[serde(default)]
    pub withheld: bool,
    /// The FDD's probability that the upper/lower choice was right.
    #[serde(default)]
    pub confidence: f64,
    /// The loss the FDD attributes to this decision, ε̂ (updated until the next detection).
    #[serde(default)]
    pub loss_estimate: f64,
    /// The decision revises the one on this motor (the coaxial partner): it replaces it when
    /// `swapped`, extends it to the whole pair otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub revises: Option<u8>,
    /// With `revises`: the partner's declaration was withdrawn at the same frame.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub swapped: bool,
    /// How the FDD says the rotor failed.
    #[serde(default, skip_serializing_if = "FailureMode::is_effectiveness")]
    pub mode_estimate: FailureMode,
}

impl Detection {
    /// A plain isolation of `motor` at `frame`, detected at the same frame.
    pub fn isolated(frame: u64, motor: u8) -> Self {
        Self {
            frame,
            motor,
            detected_frame: frame,
            withheld: false,
            confidence: 1.0,
            loss_estimate: 1.0,
            revises: None,
            swapped: false,
            mode_estimate: FailureMode::Effectiveness,
        }
    }
}

/// Control effort integrals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    pub thrust_n_s: f64,
    pub roll_n_m_s: f64,
    pub pitch_n_m_s: f64,
    pub yaw_n_m_s: f64,
}

/// Actuator smoothness: total variations over the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Smoothness {
    pub rotor_cmd_total_variation_rad_s: f64,
    pub rotor_speed_total_variation_rad_s: f64,
}

/// How hard the actuators were driven: the check that a result was not flown with the motors
/// on their rails (the module doc of [`crate::metrics`] defines each figure).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Actuation {
    /// Share of the frames in which some motor's command sits at the speed range's lower or
    /// upper end.
    pub rail_fraction: f64,
    /// Share of the frames in which some motor's torque sits at its limit (the ESC asks for
    /// more than the motor gives; 0 without a torque limit).
    pub torque_limited_fraction: f64,
    /// Largest |motor torque| of any rotor over the run, N·m.
    pub max_motor_torque_n_m: f64,
    /// RMS over rotors and frames of command − actual rotor speed, rad/s.
    pub rms_speed_tracking_rad_s: f64,
    /// Largest |body yaw rate| after the settle time, rad/s.
    pub max_yaw_rate_rad_s: f64,
}

/// One touchdown: a foot of the gear reaching the ground after the vehicle was airborne
/// (a flight that starts on the ground takes off without one). Only in a world whose ground
/// holds the vehicle up (`[world.ground] contact`).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Touchdown {
    /// Simulation time of the first frame on the ground, s.
    pub t_s: f64,
    /// Sink speed at contact (positive downwards), m/s.
    pub vertical_speed_m_s: f64,
    /// Speed across the ground at contact, m/s.
    pub horizontal_speed_m_s: f64,
    /// Tilt (body z from world z) at contact, rad.
    pub tilt_rad: f64,
    /// The flight crashed at this touchdown (the crash rule at the contact frame: faster than
    /// the gear survives, `touchdown_speed_max_m_s`, or past the crash tilt).
    pub hard: bool,
}

/// The most touchdowns a summary lists (a vehicle bouncing on its gear makes one per bounce;
/// the count beyond is in [`Summary::touchdowns_unlisted`]).
pub const TOUCHDOWNS_LISTED: usize = 16;

/// Mean computation time per frame of each stage, µs (in-process runs measure it around each
/// library call, on one frame in sixteen; it does not influence the trajectory).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ComputeCost {
    pub plant_us: f64,
    pub controller_us: f64,
    /// 0 for methods without FDD.
    #[serde(default)]
    pub fdd_us: f64,
    pub allocator_us: f64,
}

/// Names of the entries of [`Summary::final_state`], in order.
pub const FINAL_STATE_FIELDS: [&str; 12] = [
    "x_m",
    "y_m",
    "z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
];

/// The summary of one run: `summary.json`, and what `--json` prints. Field names are a stable
/// interface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub method: String,
    /// The flight seed (the scenario's own, or the campaign flight's).
    pub seed: u64,
    /// The world the flight was flown in.
    #[serde(default)]
    pub world: WorldSummary,
    /// The stage settings the scenario set over the shipped ones, as given (absent: the
    /// shipped settings).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub settings: Option<crate::settings::StageSettings>,
    pub duration_s: f64,
    /// Frames simulated (fewer than duration / 1 ms when the vehicle crashed).
    pub steps: u64,
    pub crashed: bool,
    /// Simulation time of the crash, s.
    pub crash_t_s: Option<f64>,
    pub tracking: Tracking,
    pub faults: Vec<FaultReport>,
    pub effort: Effort,
    pub smoothness: Smoothness,
    /// Rails, motor torques, speed tracking and yaw rate.
    #[serde(default)]
    pub actuation: Actuation,
    /// Touchdowns after take-off, in time order (at most [`TOUCHDOWNS_LISTED`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub touchdowns: Vec<Touchdown>,
    /// Touchdowns beyond the first [`TOUCHDOWNS_LISTED`].
    #[serde(default, skip_serializing_if = "is_zero")]
    pub touchdowns_unlisted: u64,
    /// Detections the FDD made with no fault active (0 for methods without FDD).
    pub false_alarms: u32,
    pub compute: ComputeCost,
    /// Final true state, ordered as [`FINAL_STATE_FIELDS`].
    pub final_state: Vec<f64>,
    /// BLAKE3 over the bits of every frame's full plant state: equal digests mean bit-identical
    /// trajectories.
    pub trajectory_digest: String,
    /// Multi-process runs only: timing, deadline misses, refused samples, process ids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    /// Multi-process runs only: every service failure the supervisor handled.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub incidents: Vec<Incident>,
    /// Multi-process runs only: faults injected with `octo inject`, as applied.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub injections: Vec<InjectionRecord>,
}

/// The world a flight was flown in: its profile and a digest of everything drawn (equal for
/// every method flying the same scenario and flight seed).
#[derive(Debug, Clone, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct WorldSummary {
    /// `ideal` or `realistic` (overrides included in the digest).
    pub profile: String,
    /// [`Flight::world_digest`].
    pub digest: String,
}

impl WorldSummary {
    /// The summary of `flight`'s world.
    pub fn of(flight: &Flight) -> Self {
        Self {
            profile: flight.world.model.profile.name().to_string(),
            digest: flight.world_digest(),
        }
    }
}

/// A fault injected into a running run and when the plant applied it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectionRecord {
    /// Simulation time asked for (`--at-s`), s; null for "now".
    pub requested_t_s: Option<f64>,
    /// Frame at which the plant applied it.
    pub applied_frame: u64,
    /// Motor 1..=8.
    pub motor: u8,
    /// `loss`, `noise` or `clear`.
    pub kind: crate::messages::InjectionKind,
    /// Loss fraction or noise σ (rad/s); 0 for `clear`.
    pub value: f64,
}

fn is_zero(n: &u64) -> bool {
    *n == 0
}
