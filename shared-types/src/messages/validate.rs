//! What a receiver checks: every float finite and within a physical sanity range
//! ([`limits`]), every header's frame within the longest run with its time matching it, every
//! code known, every motor in range.

use octo_model::FRAME_PERIOD_S;

use super::codes::UnknownCode;
use super::*;

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// A field holds NaN or an infinity.
    #[error("field `{0}` is not finite")]
    NotFinite(&'static str),
    /// A field holds a finite value no flight can produce (a rotor faster than any motor,
    /// a vehicle a thousand kilometres away, a negative rotor command).
    #[error("field `{0}` is out of range")]
    OutOfRange(&'static str),
    /// The header's frame is beyond the longest run, or its time is not the frame's.
    #[error("the header is not of a frame of any run (frame {0})")]
    Frame(u64),
    /// A code field names no known value.
    #[error(transparent)]
    UnknownCode(#[from] UnknownCode),
    /// An injection request out of range (motor, loss, σ).
    #[error(transparent)]
    Injection(#[from] InjectionError),
}

/// Checks a sample before it is used: every floating-point field finite and within its sanity
/// range, the frame header consistent, every code known, naming the first field that is not.
/// Every stage calls this on what it receives; a refused sample is counted, never used.
pub trait Validate {
    /// `Ok` when the sample may be used.
    fn validate(&self) -> Result<(), SampleError>;
}

/// The largest magnitude of each quantity a sample may carry. Far beyond anything a flight of
/// this vehicle produces (a crash ends the run long before), so they never refuse a real
/// sample; they refuse the finite garbage (1e300) that would overflow the stages' arithmetic.
pub mod limits {
    /// Position, and position reference, m.
    pub const POSITION_M: f64 = 1e6;
    /// Velocity, m/s.
    pub const VELOCITY_M_S: f64 = 1e4;
    /// Euler angles (yaw may wind up over a long spin), and attitude references, rad.
    pub const ANGLE_RAD: f64 = 1e4;
    /// Euler and body rates, rad/s.
    pub const RATE_RAD_S: f64 = 1e4;
    /// Rotor speed, measured or commanded, rad/s (commands are also >= 0).
    pub const ROTOR_SPEED_RAD_S: f64 = 1e5;
    /// Thrust, N.
    pub const THRUST_N: f64 = 1e6;
    /// Torque, N·m.
    pub const TORQUE_N_M: f64 = 1e6;
    /// The highest frame of the longest run (86 400 s at 1 kHz).
    pub const MAX_FRAME: u64 = 86_400_000;
}

fn finite(name: &'static str, values: &[f64]) -> Result<(), SampleError> {
    if values.iter().all(|v| v.is_finite()) {
        Ok(())
    } else {
        Err(SampleError::NotFinite(name))
    }
}

/// Every value finite and |v| <= `limit`.
fn bounded(name: &'static str, values: &[f64], limit: f64) -> Result<(), SampleError> {
    finite(name, values)?;
    if values.iter().all(|v| v.abs() <= limit) {
        Ok(())
    } else {
        Err(SampleError::OutOfRange(name))
    }
}

/// Every value finite and within `lo..=hi`.
fn within(name: &'static str, values: &[f64], lo: f64, hi: f64) -> Result<(), SampleError> {
    finite(name, values)?;
    if values.iter().all(|v| (lo..=hi).contains(v)) {
        Ok(())
    } else {
        Err(SampleError::OutOfRange(name))
    }
}

impl Header {
    /// The frame is one a run can have (at most [`limits::MAX_FRAME`]) and the time is that
    /// frame's (within half a frame): what the plant stamps and every stage passes on.
    pub fn check(&self) -> Result<(), SampleError> {
        finite("sim_time_s", &[self.sim_time_s])?;
        let expected = self.frame as f64 * FRAME_PERIOD_S;
        if self.frame > limits::MAX_FRAME
            || (self.sim_time_s - expected).abs() > 0.5 * FRAME_PERIOD_S
        {
            return Err(SampleError::Frame(self.frame));
        }
        Ok(())
    }
}

impl Validate for StateSample {
    fn validate(&self) -> Result<(), SampleError> {
        self.header.check()?;
        bounded("position_m", &self.position_m, limits::POSITION_M)?;
        bounded("velocity_m_s", &self.velocity_m_s, limits::VELOCITY_M_S)?;
        bounded("attitude_rad", &self.attitude_rad, limits::ANGLE_RAD)?;
        bounded(
            "euler_rate_rad_s",
            &self.euler_rate_rad_s,
            limits::RATE_RAD_S,
        )?;
        bounded("body_rate_rad_s", &self.body_rate_rad_s, limits::RATE_RAD_S)?;
        bounded(
            "rotor_speed_rad_s",
            &self.rotor_speed_rad_s,
            limits::ROTOR_SPEED_RAD_S,
        )
    }
}

impl Validate for VirtualInput {
    fn validate(&self) -> Result<(), SampleError> {
        self.header.check()?;
        bounded("thrust_n", &[self.thrust_n], limits::THRUST_N)?;
        bounded("torque_n_m", &self.torque_n_m, limits::TORQUE_N_M)?;
        bounded("position_ref_m", &self.position_ref_m, limits::POSITION_M)?;
        bounded(
            "attitude_ref_rad",
            &self.attitude_ref_rad,
            limits::ANGLE_RAD,
        )
    }
}

impl Validate for MotorCommand {
    fn validate(&self) -> Result<(), SampleError> {
        self.header.check()?;
        within(
            "rotor_speed_cmd_rad_s",
            &self.rotor_speed_cmd_rad_s,
            0.0,
            limits::ROTOR_SPEED_RAD_S,
        )?;
        bounded(
            "achieved_thrust_n",
            &[self.achieved_thrust_n],
            limits::THRUST_N,
        )?;
        bounded(
            "achieved_torque_n_m",
            &self.achieved_torque_n_m,
            limits::TORQUE_N_M,
        )
    }
}

impl Validate for Event {
    fn validate(&self) -> Result<(), SampleError> {
        self.kind()?;
        self.stage()?;
        finite("value", &[self.value])
    }
}

impl Validate for Injection {
    fn validate(&self) -> Result<(), SampleError> {
        self.check()?;
        Ok(())
    }
}

impl Validate for Control {
    fn validate(&self) -> Result<(), SampleError> {
        self.command()?;
        Ok(())
    }
}

impl Validate for Status {
    fn validate(&self) -> Result<(), SampleError> {
        self.stage()?;
        self.state()?;
        self.restart()?;
        Ok(())
    }
}

impl Validate for Telemetry {
    fn validate(&self) -> Result<(), SampleError> {
        self.stage()?;
        for (name, p) in [
            ("exec", &self.exec),
            ("period", &self.period),
            ("latency", &self.latency),
            ("lateness", &self.lateness),
            ("wakeup", &self.wakeup),
        ] {
            // Timings in µs: finite, not negative (at most a day).
            within(
                name,
                &[p.p50_us, p.p99_us, p.p999_us, p.max_us],
                0.0,
                86_400e6,
            )?;
        }
        Ok(())
    }
}

impl Validate for FaultEstimate {
    fn validate(&self) -> Result<(), SampleError> {
        self.header.check()?;
        bounded("residual_rad", &self.residual_rad, limits::ANGLE_RAD)?;
        within("threshold_rad", &self.threshold_rad, 0.0, limits::ANGLE_RAD)?;
        within("health", &self.health, 0.0, 1.0)?;
        within(
            "isolation_confidence",
            &[self.isolation_confidence],
            0.0,
            1.0,
        )?;
        bounded(
            "speed_residual_rad_s",
            &self.speed_residual_rad_s,
            limits::ROTOR_SPEED_RAD_S,
        )?;
        within(
            "speed_threshold_rad_s",
            &[self.speed_threshold_rad_s],
            0.0,
            limits::ROTOR_SPEED_RAD_S,
        )?;
        if self.detected_frame != NOT_DETECTED && self.detected_frame > self.header.frame {
            return Err(SampleError::OutOfRange("detected_frame"));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::messages::codes::*;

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
    fn an_unknown_code_or_an_out_of_range_motor_is_refused_never_truncated() {
        let ok = Injection::new(1, 3, InjectionKind::Loss, 0.5, INJECT_NOW).unwrap();
        assert_eq!(ok.validate(), Ok(()));
        // Motor 259 would be motor 3 if truncated to u8.
        let far = Injection { motor: 259, ..ok };
        assert_eq!(
            far.validate(),
            Err(SampleError::Injection(InjectionError::Motor(259)))
        );
        assert!(Injection { motor: 0, ..ok }.validate().is_err());
        assert!(Injection { motor: 9, ..ok }.validate().is_err());
        // An unknown kind is refused, not taken for "clear".
        assert_eq!(
            Injection { kind: 7, ..ok }.validate(),
            Err(SampleError::Injection(InjectionError::Kind(UnknownCode {
                what: "InjectionKind",
                code: 7
            })))
        );
        assert!(Injection::new(1, 3, InjectionKind::Loss, 1.5, INJECT_NOW).is_err());
        assert!(Injection::new(1, 3, InjectionKind::Noise, -1.0, INJECT_NOW).is_err());
        assert!(Injection::new(1, 3, InjectionKind::Noise, f64::NAN, INJECT_NOW).is_err());
        let status = Status {
            stage: Stage::Fdd.code(),
            state: LifecycleState::Running.code(),
            ..Default::default()
        };
        assert_eq!(status.validate(), Ok(()));
        assert!(Status { state: 9, ..status }.validate().is_err());
        assert!(Status { stage: 4, ..status }.validate().is_err());
        let event = Event {
            kind: EventKind::Restart.code(),
            stage: Stage::Controller.code(),
            ..Default::default()
        };
        assert_eq!(event.validate(), Ok(()));
        assert!(Event { kind: 0, ..event }.validate().is_err());
        assert!(Control::new(1, ControlCommand::Start, 0).validate().is_ok());
        assert!(
            Control {
                command: 3,
                ..Default::default()
            }
            .validate()
            .is_err()
        );
    }

    #[test]
    fn messages_have_fixed_sizes() {
        // Layout changes must bump the `type_name` version; this pins the current sizes.
        assert_eq!(core::mem::size_of::<Header>(), 32);
        assert_eq!(core::mem::size_of::<StateSample>(), 32 + 8 * 23);
        // Eight speeds, thrust, three torques, and the saturation mask padded to 8 bytes.
        assert_eq!(core::mem::size_of::<MotorCommand>(), 32 + 8 * 8 + 8 * 4 + 8);
        assert_eq!(core::mem::size_of::<Event>(), 48 + EVENT_TEXT_BYTES);
    }
}
