//! The controller gains, in one place, with how they were chosen.
//!
//! The paper's gains (γ₁ = γ₂ = 5, α = diag(42, 26, 26, 26)) are for a vehicle whose
//! parameters it does not give; on the reference vehicle with its motor lag they diverge after
//! a total rotor loss (`docs/paper-errata.md` §7). The gains here were tuned on the reference vehicle with
//! the full plant in the loop (`octo sim`; see the README's tuning section). What they satisfy,
//! and where it is tested:
//! - γ₁² > 4γ₂ (the corrected eq. 20) on every inner axis: `gains_satisfy_the_sta_conditions`.
//! - γ₂ > β, β bounding the rate of the perturbation of the sliding dynamics, on the worst
//!   shipped fault (a total rotor loss) — except in the first 0.5 s after the loss. Measured on
//!   the total-loss flight (every frame), |ρ̇| stays below 0.93 m/s³ on z and 6.6 rad/s³ on the
//!   attitude outside those windows; `tests/paper_results.rs`
//!   (`the_sta_gamma2_condition_holds_on_the_total_losses_except_just_after_each`) measures it
//!   against β = 2× those figures, and `gamma2_exceeds_the_perturbation_rate_bound` checks the
//!   shipped γ₂ = 200 against that β. Inside the windows the condition does not hold: the loss
//!   is a step of the perturbation (≈ 16 rad/s² of roll acceleration in one frame, a new
//!   initial condition rather than a rate) and the rotors, lagging the STA's reaction, drive
//!   |ρ̇| on roll and pitch to ≈ 2450 rad/s³ for up to ≈ 120 ms; there the finite-time
//!   guarantee is lost and the recovery is measured instead.

use serde::{Deserialize, Serialize};

use crate::pid::PidGains;
use crate::sta::StaGains;

/// Position loop (x, y): PD with feed-forward and a tilt limit.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PositionGains {
    /// Proportional gain, 1/s².
    pub kp: f64,
    /// Derivative gain, 1/s.
    pub kd: f64,
    /// Integral gain, 1/s³ (0 for a PD position loop).
    pub ki: f64,
    /// Largest desired roll or pitch, rad.
    pub max_tilt_rad: f64,
}

/// Every gain of the passive controllers. Inner axes are ordered z, φ, θ, ψ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// PD position loop of `pid`, `sta` and `hybrid`.
    pub position: PositionGains,
    /// PID position loop of the active methods (the paper's Section 4.3).
    pub position_aftc: PositionGains,
    /// STA inner loop of `sta` and `hybrid`.
    pub sta: [StaGains; 4],
    /// PID inner loop of `pid`.
    pub pid: [PidGains; 4],
    /// PD inner loop of the active methods (the paper's Section 4.3).
    pub pd: [PidGains; 4],
}

/// Position loop: critically damped at ω = 2 rad/s (kp = ω², kd = 2ω).
pub const POSITION: PositionGains = PositionGains {
    kp: 4.0,
    kd: 4.0,
    ki: 0.0,
    max_tilt_rad: 0.35,
};

/// PID position loop of the active methods: triple pole at −1.5 rad/s
/// (kp = 3ω², kd = 3ω, ki = ω³), about the PD loop's bandwidth.
pub const POSITION_AFTC: PositionGains = PositionGains {
    kp: 6.75,
    kd: 4.5,
    ki: 3.375,
    max_tilt_rad: 0.35,
};

/// STA on altitude.
pub const STA_Z: StaGains = StaGains {
    alpha: 10.0,
    gamma1: 200.0,
    gamma2: 200.0,
    smoothing: 0.5,
};
/// STA on roll, pitch and yaw.
pub const STA_ATTITUDE: StaGains = StaGains {
    alpha: 16.0,
    gamma1: 200.0,
    gamma2: 200.0,
    smoothing: 0.5,
};

/// PID on altitude: triple pole at −6 rad/s.
pub const PID_Z_OMEGA_RAD_S: f64 = 6.0;
/// PID on attitude: triple pole at −25 rad/s.
pub const PID_ATTITUDE_OMEGA_RAD_S: f64 = 25.0;
// The active methods' PD inner loop uses the same bandwidths as a double pole
// (kp = ω², kd = 2ω): without the integral it leaves the fault to the reallocation.

impl Default for Gains {
    fn default() -> Self {
        let z = PidGains::triple_pole(PID_Z_OMEGA_RAD_S);
        let att = PidGains::triple_pole(PID_ATTITUDE_OMEGA_RAD_S);
        let pd_z = PidGains::double_pole(PID_Z_OMEGA_RAD_S);
        let pd_att = PidGains::double_pole(PID_ATTITUDE_OMEGA_RAD_S);
        Self {
            position: POSITION,
            position_aftc: POSITION_AFTC,
            sta: [STA_Z, STA_ATTITUDE, STA_ATTITUDE, STA_ATTITUDE],
            pid: [z, att, att, att],
            pd: [pd_z, pd_att, pd_att, pd_att],
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves every shipped STA axis has positive gains and satisfies γ₁² > 4γ₂ (the
    /// corrected eq. 20).
    #[test]
    fn gains_satisfy_the_sta_conditions() {
        for g in Gains::default().sta {
            assert!(g.gamma1 > 0.0 && g.gamma2 > 0.0 && g.alpha > 0.0);
            assert!(g.satisfies_gamma_condition(), "{g:?}");
        }
    }

    /// β of the γ₂ condition per inner axis (z, φ, θ, ψ), m/s³ and rad/s³: the bound on the
    /// rate of the STA's perturbation for the shipped gains, the reference vehicle and the
    /// worst shipped fault (the total losses of `launch/scenarios/total-loss.toml`), outside
    /// the first 0.5 s after each loss. Measured, not derived: the largest |ρ̇| of that flight
    /// (octo sim, sta, seed 1, every frame from 5 s) is 0.93, 6.57, 6.58 and 0.79; these are
    /// 2× that, the bound `tests/paper_results.rs` holds the flight to (its `STA_BETA`; keep
    /// the two equal).
    const BETA: [f64; 4] = [1.9, 13.2, 13.2, 1.6];

    /// Proves the shipped γ₂ exceeds β (the second STA condition, γ₂ > β) on every inner axis,
    /// outside the first 0.5 s after a total loss; see the module documentation for inside.
    #[test]
    fn gamma2_exceeds_the_perturbation_rate_bound() {
        for (axis, (g, beta)) in Gains::default().sta.iter().zip(BETA).enumerate() {
            assert!(
                g.gamma2 > beta,
                "axis {axis}: γ₂ = {} ≤ β = {beta}",
                g.gamma2
            );
        }
    }
}
