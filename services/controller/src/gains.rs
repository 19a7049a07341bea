//! The controller gains, in one place, with how they were chosen (`docs/controller.md`).
//!
//! **One rule for every inner loop.** Each inner loop is placed by its linearisation at the
//! origin: the PID of `pid` and the super-twisting of `sta`/`hybrid` at a triple pole −ω
//! ((s + ω)³: PID kp = 3ω², kd = 3ω, ki = ω³; STA α = ω, K = 2ω, k₂ = ¼, see
//! [`StaGains::triple_pole`]), the PD of the active methods at a double pole −ω (kp = ω²,
//! kd = 2ω). One ω for z, one for roll, pitch and yaw. The ω were chosen by the same grid
//! search, the same objective and the same training flights for every method
//! (`cargo run --release -p octo-controller --example tune`): the realistic world's
//! fault-free helix on campaign-seed-7 worlds and a 2-6-4-8 total-loss sequence, never the
//! evaluated 1-5-3-7 sequence or seed-1 worlds. The paper's gains (γ₁ = γ₂ = 5,
//! α = diag(42, 26, 26, 26)) and the previous ones (triple pole −25 rad/s, STA δ = 0.5) put
//! the attitude loop's crossover where a 15–30 ms motor lag and 3 ms of delay leave no phase:
//! `pid` crashed every realistic flight, and the smoothed STA's linear core sat exactly on its
//! stability limit (a 3.4 Hz limit cycle).
//!
//! **What the STA gains satisfy**, and where it is tested:
//! - γ₁² > 4γ₂ (the corrected eq. 20; k₂ = ¼ < ½): `gains_satisfy_the_sta_conditions`.
//! - Levant's condition against |ρ̇| ≤ β outside the boundary layer: ε is set from a design
//!   bound β (`BETA_DESIGN_*`) so that γ₂ = 2β; `tests/paper_results.rs`
//!   (`the_sta_gamma2_condition_holds_on_the_total_losses_except_just_after_each`) measures
//!   |ρ̇| on the total-loss flight and `gamma2_exceeds_the_perturbation_rate_bound` checks the
//!   shipped γ₂ against that measurement. In the first frames after a total loss the
//!   condition does not hold (the loss is a step of ρ, and the lagging rotors drive |ρ̇| far
//!   above any γ₂); there the recovery is measured instead.
//! - No limit cycle with the worst-case motor lag and delay: `sta::tests`.

use serde::{Deserialize, Serialize};

use crate::pid::PidGains;
use crate::sta::StaGains;

/// Position loop (x, y): PID with feed-forward, a tilt limit and an anti-windup limit.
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
    /// Largest |ki·∫e| per axis, m/s² (anti-windup clamp of the integral's contribution).
    pub integral_limit_m_s2: f64,
}

/// Every gain of the controllers. Inner axes are ordered z, φ, θ, ψ.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Gains {
    /// PID position loop of `pid`, `sta` and `hybrid`.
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

/// Position loop of `pid`, `sta` and `hybrid`: triple pole at −2.2 rad/s (kp = 3ω², kd = 3ω,
/// ki = ω³). The integral removes the offset a steady bias leaves (the estimator's attitude
/// bias, a centre-of-mass offset, a steady wind); its contribution is clamped to ±0.5 m/s²
/// (a bias of up to ≈ 3° of tilt) and it stops integrating while the tilt limit holds. ω was
/// chosen by hand after the inner-loop grid search (`docs/controller.md`): 2.0 leaves the
/// take-off transient above 0.15 mm at 5 s on the ideal helix, 2.3 and 2.5 crash a
/// training world (seed-7) of the realistic profile.
pub const POSITION: PositionGains = PositionGains {
    kp: 14.52,
    kd: 6.6,
    ki: 10.648,
    max_tilt_rad: 0.35,
    integral_limit_m_s2: 0.5,
};

/// PID position loop of the active methods: triple pole at −1.5 rad/s (as before), with the
/// same anti-windup.
pub const POSITION_AFTC: PositionGains = PositionGains {
    kp: 6.75,
    kd: 4.5,
    ki: 3.375,
    max_tilt_rad: 0.35,
    integral_limit_m_s2: 0.5,
};

/// Share of the STA's slope at the origin given to Moreno's linear term k₃·s.
pub const STA_LINEAR_SHARE: f64 = 0.75;
/// Boundary layer ε of the STA on z, m/s.
pub const STA_EPSILON_Z_M_S: f64 = 0.1;
/// Boundary layer ε of the STA on roll, pitch and yaw, rad/s.
pub const STA_EPSILON_ATTITUDE_RAD_S: f64 = 0.1;

/// Inner-loop pole of `sta`/`hybrid` on z, rad/s (tuned: `examples/tune.rs`).
pub const STA_Z_OMEGA_RAD_S: f64 = 11.0;
/// Inner-loop pole of `sta`/`hybrid` on roll, pitch and yaw, rad/s (tuned).
pub const STA_ATTITUDE_OMEGA_RAD_S: f64 = 18.0;
/// Inner-loop pole of `pid` on z, rad/s (tuned).
pub const PID_Z_OMEGA_RAD_S: f64 = 11.0;
/// Inner-loop pole of `pid` on roll, pitch and yaw, rad/s (tuned).
pub const PID_ATTITUDE_OMEGA_RAD_S: f64 = 14.0;
/// Inner-loop pole of the active methods' PD on z, rad/s (tuned).
pub const PD_Z_OMEGA_RAD_S: f64 = 6.0;
/// Inner-loop pole of the active methods' PD on roll, pitch and yaw, rad/s (tuned).
pub const PD_ATTITUDE_OMEGA_RAD_S: f64 = 25.0;

/// The shipped STA on z.
pub fn sta_z() -> StaGains {
    StaGains::triple_pole(STA_Z_OMEGA_RAD_S, STA_LINEAR_SHARE, STA_EPSILON_Z_M_S)
}

/// The shipped STA on roll, pitch and yaw.
pub fn sta_attitude() -> StaGains {
    StaGains::triple_pole(STA_ATTITUDE_OMEGA_RAD_S, STA_LINEAR_SHARE, STA_EPSILON_ATTITUDE_RAD_S)
}

impl Gains {
    /// The gains of the rule with the poles (z, attitude) of each method's inner loop.
    pub fn from_poles(sta: [f64; 2], pid: [f64; 2], pd: [f64; 2]) -> Self {
        let sta_z = StaGains::triple_pole(sta[0], STA_LINEAR_SHARE, STA_EPSILON_Z_M_S);
        let sta_att = StaGains::triple_pole(sta[1], STA_LINEAR_SHARE, STA_EPSILON_ATTITUDE_RAD_S);
        let pid_z = PidGains::triple_pole(pid[0]);
        let pid_att = PidGains::triple_pole(pid[1]);
        let pd_z = PidGains::double_pole(pd[0]);
        let pd_att = PidGains::double_pole(pd[1]);
        Self {
            position: POSITION,
            position_aftc: POSITION_AFTC,
            sta: [sta_z, sta_att, sta_att, sta_att],
            pid: [pid_z, pid_att, pid_att, pid_att],
            pd: [pd_z, pd_att, pd_att, pd_att],
        }
    }
}

impl Default for Gains {
    fn default() -> Self {
        Self::from_poles(
            [STA_Z_OMEGA_RAD_S, STA_ATTITUDE_OMEGA_RAD_S],
            [PID_Z_OMEGA_RAD_S, PID_ATTITUDE_OMEGA_RAD_S],
            [PD_Z_OMEGA_RAD_S, PD_ATTITUDE_OMEGA_RAD_S],
        )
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
