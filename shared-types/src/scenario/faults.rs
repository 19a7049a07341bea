//! The scenario's actuator faults (`[[faults]]`).

use octo_model::{ROTOR_COUNT, frame_at_or_after};
use serde::{Deserialize, Serialize};

use super::FieldError;

/// One actuator fault: from `t_s` on, motor `motor` loses a fraction `loss` of its
/// effectiveness (eq. 15) and/or its speed carries Gaussian noise of `noise_sigma_rad_s`.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FaultSpec {
    /// When the fault starts, s of simulation time. It takes effect at the first frame boundary
    /// at or after this time.
    pub t_s: f64,
    /// Motor number, 1..=8 (numbering of `docs/vehicle.md`).
    pub motor: u8,
    /// Effectiveness loss ε ∈ [0, 1]: the rotor then gives (1 − ε) of its thrust and torque.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub loss: Option<f64>,
    /// Standard deviation of white Gaussian noise added to the rotor's speed, rad/s, sampled
    /// once per frame.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub noise_sigma_rad_s: Option<f64>,
}

impl FaultSpec {
    /// First frame at which this fault is active.
    pub fn start_frame(&self) -> u64 {
        frame_at_or_after(self.t_s)
    }
}

impl FaultSpec {
    /// Checks the fault against a run of `duration_s`.
    pub fn validate(&self, duration_s: f64) -> Result<(), FieldError> {
        if !(self.t_s.is_finite() && self.t_s >= 0.0 && self.t_s <= duration_s) {
            return Err(FieldError::new(
                "t_s",
                format!(
                    "must lie within the run, 0..={duration_s} s, got {}",
                    self.t_s
                ),
            ));
        }
        if !(1..=ROTOR_COUNT as u8).contains(&self.motor) {
            return Err(FieldError::new(
                "motor",
                format!("must be 1..=8, got {}", self.motor),
            ));
        }
        if self.loss.is_none() && self.noise_sigma_rad_s.is_none() {
            return Err(FieldError::new(
                "",
                "needs `loss` (0..1) or `noise_sigma_rad_s` (>= 0), or both",
            ));
        }
        if let Some(loss) = self.loss
            && !(loss.is_finite() && (0.0..=1.0).contains(&loss))
        {
            return Err(FieldError::new(
                "loss",
                format!("must be within 0..=1, got {loss}"),
            ));
        }
        if let Some(sigma) = self.noise_sigma_rad_s
            && !(sigma.is_finite() && sigma >= 0.0)
        {
            return Err(FieldError::new(
                "noise_sigma_rad_s",
                format!("must be >= 0, got {sigma}"),
            ));
        }
        Ok(())
    }
}
