//! A PID axis for the baseline controller: v = ẍd + kp·e + ki·∫e + kd·ė.

use serde::{Deserialize, Serialize};

use crate::windup::AxisSaturation;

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
        self.step_within(e, e_dot, reference_accel, dt_s, AxisSaturation::Clear)
    }

    /// [`Self::step`], with the integral held when it would push the axis further into the
    /// allocator's limit `saturation`.
    pub fn step_within(
        &mut self,
        e: f64,
        e_dot: f64,
        reference_accel: f64,
        dt_s: f64,
        saturation: AxisSaturation,
    ) -> f64 {
        let g = self.gains;
        let v = reference_accel + g.kp * e + g.ki * self.integral + g.kd * e_dot;
        if !saturation.holds(g.ki * e) {
            self.integral += e * dt_s;
        }
        v
    }

    /// The integral state ∫e.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Replaces the integral state (a warm restart).
    pub fn set_integral(&mut self, integral: f64) {
        self.integral = integral;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves `triple_pole` places the closed loop of a double integrator ẍ = v + d (constant
    /// d = −16) at a triple pole −ω: from x = 0.5, ẋ = 0 the 1 kHz loop follows the exact
    /// solution x(t) = (A + Bt + Ct²)·e^(−ωt) (A = 0.5, B = ωA, C = (ẍ₀ + 2ωB − ω²A)/2 with
    /// ẍ₀ = −kp·0.5 + d) to within the discretisation, and the integral learns −d. Measured:
    /// largest deviation 3.33 mm (of 0.5 m), bound 2×; after 5 s |x| = 4.9e-16 and
    /// |ki∫e + d| = 1.5e-13, bound 1e-12 (rounding).
    #[test]
    fn triple_pole_gains_follow_the_triple_pole_and_reject_a_constant_disturbance() {
        let omega = 10.0;
        let gains = PidGains::triple_pole(omega);
        let mut pid = Pid::new(gains);
        let (mut x, mut xd, dt, d) = (0.5, 0.0, 1e-3, -16.0);
        let a = 0.5;
        let b = omega * a;
        let c = (-gains.kp * a + d + 2.0 * omega * b - omega * omega * a) / 2.0;
        let mut worst: f64 = 0.0;
        for k in 0..5_000 {
            let t = f64::from(k) * dt;
            let exact = (a + b * t + c * t * t) * (-omega * t).exp();
            worst = worst.max((x - exact).abs());
            let v = pid.step(-x, -xd, 0.0, dt);
            xd += (v + d) * dt;
            x += xd * dt;
        }
        assert!(worst < 6.7e-3, "deviation from the triple pole {worst} m");
        assert!(x.abs() < 1e-12, "x = {x}");
        let learned = gains.ki * pid.integral;
        assert!((learned + d).abs() < 1e-12, "ki∫e = {learned}");
    }

    /// Proves the PD law of the active methods is a double pole: kp = ω², kd = 2ω, ki = 0.
    #[test]
    fn double_pole_gains_are_a_pd_law_with_a_double_pole() {
        let g = PidGains::double_pole(25.0);
        assert_eq!((g.kp, g.ki, g.kd), (625.0, 0.0, 50.0));
    }
}
