//! What a receiver checks: every float finite, every code known, every motor in range.

use super::codes::UnknownCode;
use super::*;

/// Why a sample was refused.
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum SampleError {
    /// A field holds NaN or an infinity.
    #[error("field `{0}` is not finite")]
    NotFinite(&'static str),
    /// A code field names no known value.
    #[error(transparent)]
    UnknownCode(#[from] UnknownCode),
    /// An injection request out of range (motor, loss, σ).
    #[error(transparent)]
    Injection(#[from] InjectionError),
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
        Ok(())
    }
}

impl Validate for Telemetry {
    fn validate(&self) -> Result<(), SampleError> {
        self.stage()?;
        Ok(())
    }
}

impl Validate for FaultEstimate {
    fn validate(&self) -> Result<(), SampleError> {
        finite("residual_rad", &self.residual_rad)?;
        finite("threshold_rad", &self.threshold_rad)?;
        finite("health", &self.health)?;
        finite("isolation_confidence", &[self.isolation_confidence])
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
        assert_eq!(core::mem::size_of::<MotorCommand>(), 32 + 8 * 8);
        assert_eq!(core::mem::size_of::<Event>(), 48 + EVENT_TEXT_BYTES);
    }
}
