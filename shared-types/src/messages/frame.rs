//! The frame data: the samples of one frame and their common [`Header`].

#[cfg(feature = "zero-copy")]
use iceoryx2::prelude::ZeroCopySend;
use octo_model::ROTOR_COUNT;

/// Common header of every sample.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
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
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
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
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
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

/// Rotor speed commands for the step from frame k to k+1, and what the allocator applied: the
/// virtual input the commands make by its model, and which axes it could not meet. The
/// controller reads the previous frame's to stop its integrators on a saturated axis.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::MotorCommand/v2")
)]
#[repr(C)]
pub struct MotorCommand {
    pub header: Header,
    /// Commanded rotor speeds, rad/s, motor 1 first, within the motor limits.
    pub rotor_speed_cmd_rad_s: [f64; ROTOR_COUNT],
    /// Total thrust these commands make by the allocator's model (B·u over the squared
    /// speeds, motors it takes as failed giving nothing), N.
    pub achieved_thrust_n: f64,
    /// Roll, pitch and yaw torques these commands make by that model, N·m.
    pub achieved_torque_n_m: [f64; 3],
    /// The axes whose demand the commands do not meet ([`saturation`] bits: thrust, roll,
    /// pitch, yaw limited from above or from below).
    pub saturated_mask: u8,
}

/// The bits of [`MotorCommand::saturated_mask`]. Axis a is 0 (thrust), 1 (roll), 2 (pitch)
/// or 3 (yaw); an axis is saturated when what the commands make differs from the demand by
/// more than its tolerance ([`saturation::TOLERANCE`]).
pub mod saturation {
    /// Bit of axis `a` limited from above: the commands make less than a demand above it
    /// (an integrator that would raise the demand further must hold).
    pub const fn high(axis: usize) -> u8 {
        1 << axis
    }

    /// Bit of axis `a` limited from below: the commands make more than a demand below it.
    pub const fn low(axis: usize) -> u8 {
        1 << (axis + 4)
    }

    /// The difference between demand and achieved that counts as saturated, per axis: N for
    /// the thrust, N·m for the torques (0.1 % of the hover thrust, 0.1 mN·m: far above the
    /// allocators' rounding, far below any control action).
    pub const TOLERANCE: [f64; 4] = [0.02, 1e-4, 1e-4, 1e-4];

    /// The mask of `achieved` against `demand` (axes thrust, roll, pitch, yaw).
    pub fn mask(demand: &[f64; 4], achieved: &[f64; 4]) -> u8 {
        let mut m = 0;
        for a in 0..4 {
            let short = demand[a] - achieved[a];
            if short > TOLERANCE[a] {
                m |= high(a);
            } else if short < -TOLERANCE[a] {
                m |= low(a);
            }
        }
        m
    }
}

/// Value of [`FaultEstimate::detected_frame`] while nothing has been detected.
pub const NOT_DETECTED: u64 = u64::MAX;

/// The FDD observer's estimate of the actuator faults.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(feature = "log", derive(foxglove::Encode))]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::FaultEstimate/v3")
)]
#[repr(C)]
pub struct FaultEstimate {
    pub header: Header,
    /// Observer residuals r = y − ŷ on roll, pitch, yaw, rad.
    pub residual_rad: [f64; 3],
    /// Detection thresholds on the residuals, rad.
    pub threshold_rad: [f64; 3],
    /// Estimated effectiveness per motor, 1 = healthy, 0 = failed: 1 − ε̂, the loss estimate
    /// (a motor under suspicion carries its share of its pair's estimated loss).
    pub health: [f64; ROTOR_COUNT],
    /// Motors declared failed (isolated, possibly partially: see `health`): bit i-1 for motor i.
    pub failed_mask: u8,
    /// The coaxial pair under suspicion while the detector tells its upper rotor from its lower
    /// one (both bits set; its estimated loss is shared between them in `health`).
    pub suspect_mask: u8,
    /// Pairs whose isolation was withheld ("motor 1 or 2"): the evidence never reached the
    /// required confidence; the loss stays shared between the two.
    pub withheld_mask: u8,
    /// Motors whose declaration was withdrawn as wrong: the residual it should have explained
    /// persisted, and the partner (or the whole pair) was declared instead.
    pub revised_mask: u8,
    /// Motors declared on their speed tracking as slower than their motor model (a stopped
    /// motor).
    pub stopped_mask: u8,
    /// Motors declared on their speed tracking as faster than their motor model (a lost
    /// propeller, a runaway).
    pub runaway_mask: u8,
    /// Frame of the most recent detection (the fault confirmed, before isolation), or
    /// [`NOT_DETECTED`].
    pub detected_frame: u64,
    /// Probability, under the detector's noise model, that the most recent isolation picked the
    /// right rotor of its pair (1 when the partner could not be the one).
    pub isolation_confidence: f64,
    /// Each rotor's speed-tracking residual: measured speed − the motor model's speed for the
    /// commands it was given (filtered), rad/s.
    pub speed_residual_rad_s: [f64; ROTOR_COUNT],
    /// Threshold on |`speed_residual_rad_s`|, rad/s (0: no speed tracking).
    pub speed_threshold_rad_s: f64,
}

impl Default for FaultEstimate {
    fn default() -> Self {
        Self {
            header: Header::default(),
            residual_rad: [0.0; 3],
            threshold_rad: [0.0; 3],
            health: [1.0; ROTOR_COUNT],
            failed_mask: 0,
            suspect_mask: 0,
            withheld_mask: 0,
            revised_mask: 0,
            stopped_mask: 0,
            runaway_mask: 0,
            detected_frame: NOT_DETECTED,
            isolation_confidence: 0.0,
            speed_residual_rad_s: [0.0; ROTOR_COUNT],
            speed_threshold_rad_s: 0.0,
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
