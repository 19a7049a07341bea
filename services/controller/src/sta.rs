//! Super-twisting sliding mode on one axis: Moreno's generalized super-twisting algorithm
//! (GSTA) on the sliding variable s = ė + αe, with a regularised square root that keeps the
//! law's gain at the origin finite — and, with the shipped gains, below what the motor lag
//! allows (`docs/controller.md`).
//!
//! With e = x₁d − x₁ (so ë = ẍ₁d − ẍ₁) and the commanded acceleration
//!
//! ```text
//! v = ẍ₁d + αė + φ₁(s) + z,     ż = k₂·φ₁'(s)·φ₁(s),     k₂ = 2γ₂/γ₁²
//! φ₁(s) = γ₁·ψ(s) + k₃·s,       ψ(s) = s / √(|s| + ε)
//! ```
//!
//! the controller turns v into a force or torque by u = g⁻¹(v − f(x)), and the closed loop
//! (rotors that follow at once) is ṡ = −φ₁(s) − z + ρ, ż = k₂φ₁'φ₁: Moreno's GSTA
//! (J. A. Moreno, "A linear framework for the robust stability analysis of a generalized
//! super-twisting algorithm", CCE 2009), whose proof needs only φ₁ odd, increasing and
//! φ₂ = φ₁'φ₁. Expanded, the integrand is
//!
//! ```text
//! k₂φ₁'φ₁ = γ₂·σ(s) + (3/2)·k₂γ₁k₃·χ(s) + k₂k₃²·s,
//! σ(s) = 2ψψ' = s(|s| + 2ε)/(|s| + ε)²  → sign(s)          as ε → 0,
//! χ(s) = (ψ + sψ')/(3/2)               → |s|^½ sign(s)    as ε → 0,
//! ```
//!
//! so for |s| ≫ ε this is the paper's law v = ẍ₁d + αė + γ₁|s|^½sign(s) + γ₂∫sign(s) (the
//! corrected eq. 19) plus Moreno's linear terms k₃s and k₂k₃²∫s, and for |s| ≪ ε it is linear:
//! φ₁ ≈ K·s with K = γ₁/√ε + k₃ and ż ≈ k₂K²·s. What it satisfies:
//!
//! - **Unperturbed, any lag-free loop:** with ζ = (φ₁(s), z), ζ̇ = φ₁'(s)·A·ζ, A = [[−1, −1],
//!   [k₂, 0]], Hurwitz for every k₂ > 0; V = ζᵀPζ with AᵀP + PA = −I is a strict Lyapunov
//!   function (V̇ = −φ₁'(s)|ζ|² < 0, φ₁' ≥ K_min > 0), so s, z → 0 from anywhere; for |s| ≫ ε
//!   the |s|^½ term gives the super-twisting's finite-time reaching of the layer |s| ~ ε.
//! - **Perturbed, |ρ̇| ≤ β (outside the layer):** Levant's sufficient condition for the
//!   super-twisting terms, γ₂ > β and γ₁² ≥ 4β(γ₂ + β)/(γ₂ − β) (A. Levant, "Sliding order and
//!   sliding accuracy in sliding mode control", IJC 1993); the linear terms only add
//!   damping. The paper's own condition γ₁² > 4γ₂ (`docs/paper-errata.md` §3) is k₂ < ½.
//! - **With the motor lag (what the paper's analysis leaves out):** inside the layer the loop
//!   is the linear one, (s + α)(s² + Ks + k₂K²) without lag; the shipped gains place it at a
//!   triple pole −ω (α = ω, K = 2ω, k₂ = ¼; ¾ of K from k₃, ε = 0.1), ω chosen by the grid
//!   search of `examples/tune.rs` on realistic-world training flights (`gains`) and checked
//!   here against a 15 ms first-order motor lag and a 2 ms delay. Outside the layer the
//!   describing-function gains of ψ and σ fall with the amplitude (≈ 1/√A and 1/A), below
//!   their values at the origin, so no amplitude meets the lag's critical gain: no limit cycle
//!   (the smoothed law of eq. 22 with δ = 0.5 had one, at 3.4 Hz, because its gain at the
//!   origin was exactly critical). `tests::*limit_cycle*` checks this on one axis.
//!
//! ε = 0 gives the discontinuous STA; the shipped gains never use it (the lag would make it
//! chatter). The per-frame step does not allocate.

use serde::{Deserialize, Serialize};

use crate::windup::AxisSaturation;

/// Gains of one super-twisting axis (the law of the module documentation).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StaGains {
    /// Sliding-surface slope α, 1/s.
    pub alpha: f64,
    /// γ₁, the gain of the |s|^½ term (units of s^½ per second).
    pub gamma1: f64,
    /// γ₂, the gain of the integral's sign(s) term (units of s per second).
    pub gamma2: f64,
    /// ε of the regularised square root ψ(s) = s/√(|s| + ε), in the units of s (m/s on z,
    /// rad/s on the attitude): the boundary layer below which the law is linear.
    pub smoothing: f64,
    /// k₃, Moreno's linear term k₃·s (and k₂k₃²∫s), 1/s; 0 for the plain super-twisting.
    pub linear_gain_1_s: f64,
}

impl StaGains {
    /// γ₁² > 4γ₂ (the corrected eq. 20 of the paper; for this law, k₂ = 2γ₂/γ₁² < ½).
    pub fn satisfies_gamma_condition(&self) -> bool {
        self.gamma1 * self.gamma1 > 4.0 * self.gamma2
    }

    /// Levant's sufficient condition for the super-twisting terms against a perturbation
    /// whose rate is bounded by `beta`: γ₂ > β and γ₁² ≥ 4β(γ₂ + β)/(γ₂ − β).
    pub fn satisfies_levant_condition(&self, beta: f64) -> bool {
        self.gamma2 > beta
            && self.gamma1 * self.gamma1 >= 4.0 * beta * (self.gamma2 + beta) / (self.gamma2 - beta)
    }

    /// k₂ = 2γ₂/γ₁², Moreno's integral gain (0 when γ₁ = 0).
    pub fn k2(&self) -> f64 {
        if self.gamma1 > 0.0 {
            2.0 * self.gamma2 / (self.gamma1 * self.gamma1)
        } else {
            0.0
        }
    }

    /// The slope K of φ₁ at the origin, γ₁/√ε + k₃, 1/s (infinite for ε = 0, γ₁ > 0).
    pub fn slope_at_origin_1_s(&self) -> f64 {
        self.gamma1 / self.smoothing.sqrt() + self.linear_gain_1_s
    }

    /// The gains whose linearisation at the origin is the triple pole −ω, (s + ω)³: α = ω,
    /// K = 2ω, k₂ = ¼. Of the slope K, the share `linear_share` is Moreno's linear term
    /// (k₃ = linear_share·K) and the rest the regularised square root's (γ₁/√ε); ε =
    /// `epsilon` (the units of s). Then γ₁ = (1 − linear_share)·2ω√ε and γ₂ = k₂γ₁²/2.
    pub fn triple_pole(omega_rad_s: f64, linear_share: f64, epsilon: f64) -> Self {
        let k = 2.0 * omega_rad_s;
        let gamma1 = (1.0 - linear_share) * k * epsilon.sqrt();
        Self {
            alpha: omega_rad_s,
            gamma1,
            gamma2: 0.25 * gamma1 * gamma1 / 2.0,
            smoothing: epsilon,
            linear_gain_1_s: linear_share * k,
        }
    }
}

/// One super-twisting axis: the gains and the integral state z.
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

    /// The sliding variable for errors `e` and `e_dot`.
    pub fn surface(&self, e: f64, e_dot: f64) -> f64 {
        e_dot + self.gains.alpha * e
    }

    /// (φ₁(s), k₂φ₁'(s)φ₁(s)): the proportional action and the integrand.
    pub fn phi(&self, s: f64) -> (f64, f64) {
        let g = self.gains;
        let a = s.abs();
        let r = a + g.smoothing;
        if r <= 0.0 {
            return (0.0, 0.0);
        }
        let root = r.sqrt();
        let psi = s / root;
        let dpsi = (0.5 * a + g.smoothing) / (r * root);
        let k2 = g.k2();
        let k3 = g.linear_gain_1_s;
        let phi1 = g.gamma1 * psi + k3 * s;
        // k₂φ₁'φ₁ expanded; γ₂σ(s) with σ = 2ψψ', so that ε → 0 leaves γ₂·sign(s).
        let sigma = 2.0 * psi * dpsi;
        let phi2 = g.gamma2 * sigma + k2 * g.gamma1 * k3 * (psi + s * dpsi) + k2 * k3 * k3 * s;
        (phi1, phi2)
    }

    /// Commanded acceleration for error e = x₁d − x₁, its rate ė and the reference's
    /// second derivative; then integrates k₂φ₁'φ₁ over `dt_s`.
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
        let s = self.surface(e, e_dot);
        let (phi1, phi2) = self.phi(s);
        let v = reference_accel + self.gains.alpha * e_dot + phi1 + self.integral;
        if !saturation.holds(phi2) {
            self.integral += phi2 * dt_s;
        }
        v
    }

    /// The integral term's state z.
    pub fn integral(&self) -> f64 {
        self.integral
    }

    /// Replaces the integral state z (a warm restart).
    pub fn set_integral(&mut self, integral: f64) {
        self.integral = integral;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::gains::{sta_attitude, sta_z};
    use octo_model::effectiveness::{VirtualInputVector, effectiveness_matrix, rotor_wrench};
    use octo_model::params::VehicleParams;
    use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

    /// Altitude and roll of the reference vehicle with its motors in the loop, flown by the
    /// shipped STA axes (`gains::sta_z`, `gains::sta_attitude`). The commanded
    /// accelerations become thrust and roll torque by the controller's model inversion, eight
    /// rotor speeds by the fixed pseudo-inverse of B (clamped to the speed limits), and each
    /// rotor follows its command as a first-order lag with the vehicle's time constants
    /// (12.5 ms up, 25 ms down), as in the plant. z̈ = T·cos φ/m − g, φ̈ = τφ/Ixx + d.
    struct VerticalPlane {
        params: VehicleParams,
        pinv: [[f64; 4]; ROTOR_COUNT],
        sta: [SuperTwisting; 2],
        /// False: the rotors reach their commands at once (to show what the lag does).
        lag: bool,
        speed_rad_s: [f64; ROTOR_COUNT],
        effectiveness: [f64; ROTOR_COUNT],
        /// A matched roll disturbance d, rad/s².
        disturbance_rad_s2: f64,
        z: [f64; 2],
        roll: [f64; 2],
    }

    /// What one frame gave: the errors after it and the commands of it.
    #[derive(Debug, Clone, Copy)]
    struct Frame {
        error_z_m: f64,
        error_roll_rad: f64,
        thrust_n: f64,
        torque_n_m: f64,
    }

    impl VerticalPlane {
        /// At rest at z = 0, level, every rotor at hover speed.
        fn at_hover() -> Self {
            let params = VehicleParams::default();
            let b = effectiveness_matrix(&params);
            let gram_inv = (b * b.transpose()).try_inverse().unwrap();
            let m = b.transpose() * gram_inv;
            Self {
                params,
                pinv: std::array::from_fn(|i| std::array::from_fn(|c| m[(i, c)])),
                sta: [
                    SuperTwisting::new(sta_z()),
                    SuperTwisting::new(sta_attitude()),
                ],
                lag: true,
                speed_rad_s: [params.hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT],
                effectiveness: [1.0; ROTOR_COUNT],
                disturbance_rad_s2: 0.0,
                z: [0.0; 2],
                roll: [0.0; 2],
            }
        }

        /// One 1 ms frame towards constant references: the STA axes see (z, ż) and (φ, φ̇),
        /// then rotors and body are integrated over the frame (10 Euler sub-steps).
        fn frame(&mut self, z_ref: f64, roll_ref: f64) -> Frame {
            let p = self.params;
            let dt = FRAME_PERIOD_S;
            let v_z = self.sta[0].step(z_ref - self.z[0], -self.z[1], 0.0, dt);
            let v_roll = self.sta[1].step(roll_ref - self.roll[0], -self.roll[1], 0.0, dt);
            let tilt_cos = self.roll[0].cos().max(0.5);
            let thrust_n = (p.mass_kg * (v_z + p.gravity_m_s2) / tilt_cos).max(0.0);
            let torque_n_m = p.inertia_kg_m2[0] * v_roll;
            let u = VirtualInputVector::new(thrust_n, torque_n_m, 0.0, 0.0);
            let cmd: [f64; ROTOR_COUNT] = std::array::from_fn(|i| {
                let sq: f64 = (0..4).map(|c| self.pinv[i][c] * u[c]).sum();
                sq.clamp(
                    p.rotor_speed_min_rad_s.powi(2),
                    p.rotor_speed_max_rad_s.powi(2),
                )
                .sqrt()
            });
            let h = dt / 10.0;
            for _ in 0..10 {
                let (mut f, mut t) = (0.0, 0.0);
                for (i, speed) in self.speed_rad_s.iter_mut().enumerate() {
                    if !self.lag {
                        *speed = cmd[i];
                    }
                    let w = rotor_wrench(&p, i, self.effectiveness[i] * *speed * *speed);
                    f += w[0];
                    t += w[1];
                    let time_constant = if cmd[i] > *speed {
                        p.motor_time_constant_up_s
                    } else {
                        p.motor_time_constant_down_s
                    };
                    *speed += h * (cmd[i] - *speed) / time_constant;
                }
                let z_acc = f * self.roll[0].cos() / p.mass_kg - p.gravity_m_s2;
                let roll_acc = t / p.inertia_kg_m2[0] + self.disturbance_rad_s2;
                self.z = [self.z[0] + h * self.z[1], self.z[1] + h * z_acc];
                self.roll = [self.roll[0] + h * self.roll[1], self.roll[1] + h * roll_acc];
            }
            Frame {
                error_z_m: z_ref - self.z[0],
                error_roll_rad: roll_ref - self.roll[0],
                thrust_n,
                torque_n_m,
            }
        }

        /// Flies `frames` frames towards (z_ref, roll_ref), calling `event` before each.
        fn fly(
            &mut self,
            frames: usize,
            z_ref: f64,
            roll_ref: f64,
            event: impl Fn(usize, &mut Self),
        ) -> Vec<Frame> {
            (0..frames)
                .map(|k| {
                    event(k, self);
                    self.frame(z_ref, roll_ref)
                })
                .collect()
        }
    }

    /// Largest |f| over frames `from..to`.
    fn peak(log: &[Frame], from: usize, to: usize, f: impl Fn(&Frame) -> f64) -> f64 {
        log[from..to].iter().map(|r| f(r).abs()).fold(0.0, f64::max)
    }

    /// Peak-to-peak of f over frames `from..to`.
    fn spread(log: &[Frame], from: usize, to: usize, f: impl Fn(&Frame) -> f64) -> f64 {
        let (lo, hi) = log[from..to]
            .iter()
            .map(f)
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), x| {
                (lo.min(x), hi.max(x))
            });
        hi - lo
    }

    /// Frames after `from` until |f| stays within `tol` for good (within the log).
    fn settling_frames(log: &[Frame], from: usize, tol: f64, f: impl Fn(&Frame) -> f64) -> usize {
        log[from..]
            .iter()
            .rposition(|r| f(r).abs() > tol)
            .map_or(0, |k| k + 1)
    }

    /// One axis as the limit-cycle analysis sees it: a double integrator ẍ = a, whose
    /// acceleration a follows the commanded v through a first-order motor lag of
    /// `lag_s`, the controller seeing the state `delay_frames` frames late and stepping at
    /// 1 kHz (zero-order hold; 10 Euler sub-steps per frame). `law(e, ė, dt) → v` towards
    /// x = 0 from x = `x0`. Returns |s| per frame, s = ė + αe with the law's `alpha`.
    fn lagged_axis(
        x0: f64,
        lag_s: f64,
        delay_frames: usize,
        seconds: f64,
        alpha: f64,
        mut law: impl FnMut(f64, f64, f64) -> f64,
    ) -> Vec<f64> {
        let dt = FRAME_PERIOD_S;
        let frames = (seconds / dt).round() as usize;
        let (mut x, mut xd, mut a) = (x0, 0.0, 0.0);
        let mut seen = std::collections::VecDeque::from(vec![(x0, 0.0); delay_frames + 1]);
        let mut out = Vec::with_capacity(frames);
        for _ in 0..frames {
            seen.push_back((x, xd));
            let (xm, xdm) = seen.pop_front().unwrap_or((x, xd));
            let (e, e_dot) = (-xm, -xdm);
            out.push((e_dot + alpha * e).abs());
            let v = law(e, e_dot, dt);
            let h = dt / 10.0;
            for _ in 0..10 {
                a += h * (v - a) / lag_s;
                xd += h * a;
                x += h * xd;
            }
        }
        out
    }

    /// Largest value per whole second of `series` (1 kHz).
    fn envelope_per_second(series: &[f64]) -> Vec<f64> {
        series
            .chunks(1000)
            .map(|c| c.iter().copied().fold(0.0, f64::max))
            .collect()
    }

    /// Worst-case motor lag of the limit-cycle tests: the nominal 12.5 ms rising time
    /// constant × 1.2 (the realistic world's ±20 % dispersion), s.
    const WORST_LAG_S: f64 = 0.0125 * 1.2;
    /// The realistic world's attitude latency, frames (2 ms).
    const DELAY_FRAMES: usize = 2;
    /// The bound on |s| over the last second of a 10 s flight from a 0.1 rad error: a
    /// decaying loop reaches it easily (the shipped attitude axis's linear core, a triple
    /// pole at −12 rad/s with ≈ 35° of phase margin at this lag, decays at ≥ 5 rad/s, so
    /// from |s| ≈ 1.2 rad/s at the start it is below 1.2·e^(−5·9) ≈ 3e-20 after 9 s; measured
    /// with the shipped gains: see the test), while any limit cycle holds |s| at its
    /// amplitude — 1e-3 rad/s of s is 0.08 mrad of roll at α = 12, already far below the
    /// δ = 0.5 law's measured cycle.
    const SETTLED_S_BOUND: f64 = 1e-9;

    /// Whether the envelope of |s| decays: every second from the 5th is at most half the
    /// one before it (or below 1e-15, the floor of double precision on |s| ≈ 1), and the
    /// last second is below [`SETTLED_S_BOUND`].
    fn decays(envelope: &[f64]) -> bool {
        let tail = &envelope[5..];
        tail.windows(2).all(|w| w[1] <= 0.5 * w[0] || w[1] < 1e-15)
            && envelope.last().is_some_and(|&last| last < SETTLED_S_BOUND)
    }

    /// The shipped attitude axis from a 0.1 rad error through the worst-case lag and delay.
    fn shipped_attitude_envelope(lag_s: f64) -> Vec<f64> {
        let g = crate::gains::sta_attitude();
        let mut sta = SuperTwisting::new(g);
        envelope_per_second(&lagged_axis(
            0.1,
            lag_s,
            DELAY_FRAMES,
            10.0,
            g.alpha,
            |e, ed, dt| sta.step(e, ed, 0.0, dt),
        ))
    }

    /// Proves there is no limit cycle: the shipped attitude STA, on one axis with the
    /// worst-case motor lag (15 ms), a 2 ms measurement delay and its 1 kHz step, decays from
    /// a 0.1 rad error — the envelope of |s| halves (at least) every second from the 5th and
    /// ends below [`SETTLED_S_BOUND`]; also with the slower falling time constant × 1.2
    /// (30 ms), and on z with its own gains.
    #[test]
    fn the_shipped_sta_has_no_limit_cycle_with_the_worst_case_motor_lag() {
        for lag_s in [WORST_LAG_S, 0.025 * 1.2] {
            let env = shipped_attitude_envelope(lag_s);
            assert!(decays(&env), "lag {lag_s} s: envelope {env:?}");
        }
        let g = crate::gains::sta_z();
        let mut sta = SuperTwisting::new(g);
        let env = envelope_per_second(&lagged_axis(
            0.1,
            WORST_LAG_S,
            DELAY_FRAMES,
            10.0,
            g.alpha,
            |e, ed, dt| sta.step(e, ed, 0.0, dt),
        ));
        assert!(decays(&env), "z: envelope {env:?}");
    }

    /// Proves the limit-cycle test can fail: the previous law (the smoothed sign of eq. 22,
    /// v = αė + γ₁|s|^½·s/(|s|+δ) + γ₂∫s/(|s|+δ), α = 16, γ₁ = γ₂ = 200, δ = 0.5) holds a
    /// limit cycle in the same loop (its linear core kp = 400, ki = 6400, kd = 16 sits on the
    /// stability limit), and so does the new law placed without regard to the lag (a triple
    /// pole at −40 rad/s: no phase margin left at 15 ms + 2 ms). Neither passes `decays`, and
    /// both keep |s| above 1e-4 over the last second.
    #[test]
    fn the_limit_cycle_test_fails_for_the_old_law_and_for_a_lag_unaware_gain() {
        let (alpha, gamma1, gamma2, delta) = (16.0, 200.0, 200.0, 0.5);
        let mut integral = 0.0;
        let old = envelope_per_second(&lagged_axis(
            0.1,
            WORST_LAG_S,
            DELAY_FRAMES,
            10.0,
            alpha,
            |e, ed, dt| {
                let s: f64 = ed + alpha * e;
                let sign = s / (s.abs() + delta);
                let v = alpha * ed + gamma1 * s.abs().sqrt() * sign + gamma2 * integral;
                integral += sign * dt;
                v
            },
        ));
        assert!(!decays(&old), "old law: {old:?}");
        assert!(old[9] > 1e-4, "old law: {old:?}");
        let g = StaGains::triple_pole(
            40.0,
            crate::gains::STA_LINEAR_SHARE,
            crate::gains::STA_EPSILON_ATTITUDE_RAD_S,
        );
        let mut sta = SuperTwisting::new(g);
        let fast = envelope_per_second(&lagged_axis(
            0.1,
            WORST_LAG_S,
            DELAY_FRAMES,
            10.0,
            g.alpha,
            |e, ed, dt| sta.step(e, ed, 0.0, dt),
        ));
        assert!(!decays(&fast), "lag-unaware: {fast:?}");
        assert!(fast[9] > 1e-4, "lag-unaware: {fast:?}");
    }

    /// Proves the shipped gains, with the motor lag, reject a constant matched roll
    /// disturbance of −16 rad/s² (about one rotor's share of the hover roll torque): the
    /// integral term learns it and the error converges — no chattering band is left (the old
    /// δ = 0.5 law kept 1.4e-5 rad here). Measured (ω_att = 14 rad/s): peak 31.7 mrad, within
    /// 1e-4 rad after 810 ms, over 4–5 s |e| ≤ 4.4e-16 rad, z within 1.2e-13 rad/s² of −d.
    /// Bounds 2× on the peak and the settling; 1e-9 (convergence, not a band) on the rest.
    #[test]
    fn with_the_motor_lag_the_shipped_gains_reject_a_constant_matched_disturbance() {
        let d = -16.0;
        let mut plane = VerticalPlane::at_hover();
        let log = plane.fly(5000, 0.0, 0.0, |k, p| {
            if k == 100 {
                p.disturbance_rad_s2 = d;
            }
        });
        let worst = peak(&log, 0, 5000, |r| r.error_roll_rad);
        assert!(worst > 1e-3, "the disturbance acted: {worst}");
        assert!(worst < 64e-3, "peak {worst} rad");
        let settle = settling_frames(&log, 100, 1e-4, |r| r.error_roll_rad);
        assert!(settle < 1620, "within 1e-4 rad after {settle} ms");
        let band = peak(&log, 4000, 5000, |r| r.error_roll_rad);
        assert!(band < 1e-9, "band {band} rad");
        let learned = plane.sta[1].integral();
        assert!((learned + d).abs() < 1e-9, "z = {learned} against d = {d}");
    }

    /// Proves the shipped gains, with the motor lag and the fixed allocation, ride out a total
    /// loss of motor 1 in hover: bounded peak, back within 1 mrad, then converged (no limit
    /// cycle; the old δ = 0.5 law kept 9.7e-5 rad and 4.4e-3 N·m of chattering here).
    /// Measured (ω_z = 6, ω_att = 14 rad/s): peak 41.6 mrad and 14.5 mm, within 1 mrad after
    /// 607 ms, over 7–8 s |e| ≤ 1.3e-14 rad and 9.1e-14 m, command peak-to-peak 3.5e-12 N of
    /// thrust and 1.0e-13 N·m of roll torque. Bounds 2× on the peaks and the settling; 1e-9 on
    /// the rest.
    #[test]
    fn with_the_motor_lag_the_shipped_gains_ride_out_a_total_loss_of_motor_1() {
        let log = VerticalPlane::at_hover().fly(8000, 0.0, 0.0, |k, p| {
            if k == 100 {
                p.effectiveness[0] = 0.0;
            }
        });
        let worst_roll = peak(&log, 0, 8000, |r| r.error_roll_rad);
        let worst_z = peak(&log, 0, 8000, |r| r.error_z_m);
        assert!(worst_roll > 1e-3, "the loss acted: {worst_roll}");
        assert!(worst_roll < 83e-3, "roll peak {worst_roll} rad");
        assert!(worst_z < 29e-3, "z peak {worst_z} m");
        let settle = settling_frames(&log, 100, 1e-3, |r| r.error_roll_rad);
        assert!(settle < 1214, "within 1 mrad after {settle} ms");
        let band_roll = peak(&log, 7000, 8000, |r| r.error_roll_rad);
        let band_z = peak(&log, 7000, 8000, |r| r.error_z_m);
        let thrust_pp = spread(&log, 7000, 8000, |r| r.thrust_n);
        let torque_pp = spread(&log, 7000, 8000, |r| r.torque_n_m);
        assert!(band_roll < 1e-9, "roll band {band_roll} rad");
        assert!(band_z < 1e-9, "z band {band_z} m");
        assert!(thrust_pp < 1e-9, "thrust chattering {thrust_pp} N");
        assert!(torque_pp < 1e-9, "torque chattering {torque_pp} N·m");
    }

    /// Proves the law's signs: below the reference and at rest (e > 0) it accelerates
    /// upwards, above it downwards (the corrected eq. 19).
    #[test]
    fn signs_push_towards_the_reference() {
        let mut sta = SuperTwisting::new(sta_attitude());
        assert!(sta.step(0.1, 0.0, 0.0, 1e-3) > 0.0);
        let mut sta = SuperTwisting::new(sta_attitude());
        assert!(sta.step(-0.1, 0.0, 0.0, 1e-3) < 0.0);
    }

    /// Proves the law is the generalized super-twisting outside the boundary layer and linear
    /// inside: for |s| = 10⁴ε, φ₁ is within 0.01 % of γ₁|s|^½ + k₃|s| and the integrand
    /// within 0.02 % of γ₂ + (3/2)k₂γ₁k₃|s|^½ + k₂k₃²|s| (Moreno's φ₂); at |s| = 10⁻⁶ε,
    /// φ₁ = K·s and the integrand k₂K²·s (K = γ₁/√ε + k₃) to 10⁻⁵; with ε = 0 it is the
    /// discontinuous STA exactly; the integrand is k₂φ₁'φ₁ (checked against a central
    /// difference).
    #[test]
    fn the_law_is_the_super_twisting_outside_the_layer_and_linear_inside() {
        for g in [sta_z(), sta_attitude()] {
            let sta = SuperTwisting::new(g);
            let eps = g.smoothing;
            let (k2, k3) = (g.k2(), g.linear_gain_1_s);
            let big: f64 = 1e4 * eps;
            let (p1, p2) = sta.phi(-big);
            let gsta1 = g.gamma1 * big.sqrt() + k3 * big;
            let gsta2 = g.gamma2 + 1.5 * k2 * g.gamma1 * k3 * big.sqrt() + k2 * k3 * k3 * big;
            assert!((p1 / -gsta1 - 1.0).abs() < 1e-4, "{p1} {gsta1}");
            assert!((p2 / -gsta2 - 1.0).abs() < 2e-4, "{p2} {gsta2}");
            let small = 1e-6 * eps;
            let k = g.slope_at_origin_1_s();
            let (p1, p2) = sta.phi(small);
            assert!((p1 / (k * small) - 1.0).abs() < 1e-5, "{p1}");
            assert!((p2 / (k2 * k * k * small) - 1.0).abs() < 1e-5, "{p2}");
            for s in [-0.3, -0.01, 0.002, 0.05, 1.0] {
                let h = 1e-7;
                let d1 = (sta.phi(s + h).0 - sta.phi(s - h).0) / (2.0 * h);
                let (p1, p2) = sta.phi(s);
                assert!((p2 - k2 * d1 * p1).abs() < 1e-6 * (1.0 + p2.abs()), "s {s}");
            }
        }
        let mut g = sta_attitude();
        g.smoothing = 0.0;
        g.linear_gain_1_s = 0.0;
        let (p1, p2) = SuperTwisting::new(g).phi(0.25);
        assert!((p1 - g.gamma1 * 0.5).abs() < 1e-12 && (p2 - g.gamma2).abs() < 1e-12);
        assert_eq!(SuperTwisting::new(g).phi(0.0), (0.0, 0.0));
    }
}
