//! A PID axis for the baseline controller: v = ẍd + kp·e + ki·∫e + kd·ė.

use serde::{Deserialize, Serialize};

/// Gains of one PID axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PidGains {
    pub kp: f64,
    pub ki: f64,
    pub kd: f64,
}

impl PidGains {
    /// Places the closed-loop poles of a double integrator ẍ = v at a triple pole −ω:
    /// (s + ω)³ = s³ + 3ωs² + 3ω²s + ω³ ⇒ kd = 3ω, kp = 3ω², ki = ω³.
    pub fn triple_pole(omega_rad_s: f64) -> Self {
        Self {
            kp: 3.0 * omega_rad_s.powi(2),
            ki: omega_rad_s.powi(3),
            kd: 3.0 * omega_rad_s,
        }
    }
}

impl PidGains {
    /// A PD law (ki = 0) with a double pole at −ω: kp = ω², kd = 2ω.
    pub fn double_pole(omega_rad_s: f64) -> Self {
        Self {
            kp: omega_rad_s.powi(2),
            ki: 0.0,
            kd: 2.0 * omega_rad_s,
        }
    }
}

/// One PID axis with its integral state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pid {
    gains: PidGains,
    integral: f64,
}

impl Pid {
    /// A fresh axis.
    pub fn new(gains: PidGains) -> Self {
        Self {
            gains,
            integral: 0.0,
        }
    }

    /// Commanded acceleration for error `e`, its rate `e_dot` and the reference's second
    /// derivative; then integrates e over `dt_s`.
    pub fn step(&mut self, e: f64, e_dot: f64, reference_accel: f64, dt_s: f64) -> f64 {
        let g = self.gains;
        let v = reference_accel + g.kp * e + g.ki * self.integral + g.kd * e_dot;
        self.integral += e * dt_s;
        v
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn triple_pole_gains_reject_a_constant_disturbance() {
        let mut pid = Pid::new(PidGains::triple_pole(10.0));
        let (mut x, mut xd, dt) = (0.5, 0.0, 1e-3);
        for _ in 0..5_000 {
            let v = pid.step(-x, -xd, 0.0, dt);
            xd += (v - 16.0) * dt;
            x += xd * dt;
        }
        assert!(x.abs() < 1e-3, "x = {x}");
    }
}
