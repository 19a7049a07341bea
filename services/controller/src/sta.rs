//! Super-twisting sliding mode (second-order SMC) on one axis, with the corrected signs of the
//! seed's eq. (19) (`docs/paper-errata.md` §2) and the smoothed sign of eq. (22).
//!
//! With e = x₁d − x₁ and s = ė + αe, the axis's commanded acceleration is
//!
//! ```text
//! v = ẍ₁d + αė + γ₁|s|^½ sign(s) + γ₂ ∫ sign(s) dτ
//! ```
//!
//! and the controller turns it into a force or torque by u = g⁻¹(v − f(x)). On the closed loop
//! this gives ṡ = −γ₁|s|^½ sign(s) − γ₂∫sign(s) + (perturbation): the super-twisting
//! algorithm, which drives s and ṡ to zero in finite time when γ₂ > β (the bound on the
//! perturbation's derivative) and γ₁² > 4γ₂ (`docs/paper-errata.md` §3). sign(s) is smoothed as
//! s/(|s| + δ), eq. (22).

use serde::{Deserialize, Serialize};

/// Gains of one super-twisting axis.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaGains {
    /// Sliding-surface slope α, 1/s.
    pub alpha: f64,
    /// γ₁, the gain of the |s|^½ term.
    pub gamma1: f64,
    /// γ₂, the gain of the integral term.
    pub gamma2: f64,
    /// Smoothing δ of sign(s) ≈ s/(|s| + δ), eq. (22). The paper uses 0.05.
    pub smoothing: f64,
}

impl StaGains {
    /// γ₁² > 4γ₂ (the corrected eq. 20): the condition this project's gains are checked for.
    pub fn satisfies_gamma_condition(&self) -> bool {
        self.gamma1 * self.gamma1 > 4.0 * self.gamma2
    }
}

/// One super-twisting axis: the gains and the integral state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SuperTwisting {
    gains: StaGains,
    integral: f64,
}

impl SuperTwisting {
    /// A fresh axis with zero integral.
    pub fn new(gains: StaGains) -> Self {
        Self {
            gains,
            integral: 0.0,
        }
    }

    /// The smoothed sign of eq. (22).
    pub fn smooth_sign(&self, s: f64) -> f64 {
        s / (s.abs() + self.gains.smoothing)
    }

    /// The sliding variable for errors `e` and `e_dot`.
    pub fn surface(&self, e: f64, e_dot: f64) -> f64 {
        e_dot + self.gains.alpha * e
    }

    /// Commanded acceleration for error e = x₁d − x₁, its rate ė and the reference's
    /// second derivative; then integrates sign(s) over `dt_s`.
    pub fn step(&mut self, e: f64, e_dot: f64, reference_accel: f64, dt_s: f64) -> f64 {
        let g = self.gains;
        let s = self.surface(e, e_dot);
        let sign = self.smooth_sign(s);
        let v = reference_accel
            + g.alpha * e_dot
            + g.gamma1 * s.abs().sqrt() * sign
            + g.gamma2 * self.integral;
        self.integral += sign * dt_s;
        v
    }

    /// The integral term's state ∫sign(s) dτ.
    pub fn integral(&self) -> f64 {
        self.integral
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GAINS: StaGains = StaGains {
        alpha: 8.0,
        gamma1: 30.0,
        gamma2: 200.0,
        smoothing: 0.05,
    };

    /// A double integrator ẍ = v + d with a constant disturbance d: the STA must reject it
    /// (the integral term learns −d) and drive e to zero.
    #[test]
    fn rejects_a_constant_matched_disturbance_on_a_double_integrator() {
        let mut sta = SuperTwisting::new(GAINS);
        let (mut x, mut xd, dt, d) = (0.5, 0.0, 1e-3, -16.0);
        for _ in 0..10_000 {
            let v = sta.step(-x, -xd, 0.0, dt);
            let acc = v + d;
            xd += acc * dt;
            x += xd * dt;
        }
        assert!(x.abs() < 1e-3, "x = {x}");
        assert!(
            (GAINS.gamma2 * sta.integral() + d).abs() < 0.1,
            "integral {}",
            sta.integral()
        );
    }

    #[test]
    fn signs_push_towards_the_reference() {
        // Below the reference and at rest: e > 0, the command must accelerate upwards.
        let mut sta = SuperTwisting::new(GAINS);
        assert!(sta.step(0.1, 0.0, 0.0, 1e-3) > 0.0);
        let mut sta = SuperTwisting::new(GAINS);
        assert!(sta.step(-0.1, 0.0, 0.0, 1e-3) < 0.0);
    }

    #[test]
    fn smoothing_is_eq_22() {
        let sta = SuperTwisting::new(GAINS);
        assert!((sta.smooth_sign(0.05) - 0.5).abs() < 1e-12);
        assert!(sta.smooth_sign(1e6) > 0.999);
        assert!(GAINS.satisfies_gamma_condition());
    }
}
