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
    use crate::gains::{STA_ATTITUDE, STA_Z};
    use octo_model::effectiveness::{VirtualInputVector, effectiveness_matrix, rotor_wrench};
    use octo_model::params::VehicleParams;
    use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

    /// Altitude and roll of the reference vehicle with its motors in the loop, flown by the
    /// shipped STA axes (`gains::STA_Z`, `gains::STA_ATTITUDE`, δ = 0.5). The commanded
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
                sta: [SuperTwisting::new(STA_Z), SuperTwisting::new(STA_ATTITUDE)],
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

    /// Proves the shipped gains, with the motor lag in the loop, take a 0.1 m and a 0.1 rad
    /// step from rest within a few millimetres of overshoot, settle within 1 mm / 1 mrad, and
    /// then hold a bounded limit cycle (the smoothed STA's chattering through the lag).
    /// Measured (this loop): overshoot 1.73 mm and 2.75 mrad; within 1 mm after 690 ms and
    /// 1 mrad after 674 ms; over 3–5 s |e| ≤ 1.86e-5 m and 1.22e-5 rad, command peak-to-peak
    /// 3.7e-2 N of thrust and 3.8e-4 N·m of roll torque. Bounds 2×.
    #[test]
    fn with_the_motor_lag_the_shipped_gains_settle_a_step_and_chatter_in_a_bounded_band() {
        let log = VerticalPlane::at_hover().fly(5000, 0.1, 0.1, |_, _| {});
        let overshoot_z = -log.iter().map(|r| r.error_z_m).fold(0.0, f64::min);
        let overshoot_roll = -log.iter().map(|r| r.error_roll_rad).fold(0.0, f64::min);
        assert!(overshoot_z < 3.5e-3, "z overshoot {overshoot_z} m");
        assert!(
            overshoot_roll < 5.5e-3,
            "roll overshoot {overshoot_roll} rad"
        );
        let settle_z = settling_frames(&log, 0, 1e-3, |r| r.error_z_m);
        let settle_roll = settling_frames(&log, 0, 1e-3, |r| r.error_roll_rad);
        assert!(settle_z < 1380, "z within 1 mm after {settle_z} ms");
        assert!(
            settle_roll < 1350,
            "roll within 1 mrad after {settle_roll} ms"
        );
        let band_z = peak(&log, 3000, 5000, |r| r.error_z_m);
        let band_roll = peak(&log, 3000, 5000, |r| r.error_roll_rad);
        let thrust_pp = spread(&log, 3000, 5000, |r| r.thrust_n);
        let torque_pp = spread(&log, 3000, 5000, |r| r.torque_n_m);
        assert!(band_z < 3.7e-5, "z band {band_z} m");
        assert!(band_roll < 2.5e-5, "roll band {band_roll} rad");
        assert!(thrust_pp < 7.4e-2, "thrust chattering {thrust_pp} N");
        assert!(torque_pp < 7.6e-4, "torque chattering {torque_pp} N·m");
    }

    /// Proves the remaining chattering is the motor lag's: the same loop with rotors that reach
    /// their commands at once converges more than 5× closer over 3–5 s (measured 9.6e-7 m and
    /// 8.3e-7 rad, 19× and 15× below the lagged loop's 1.86e-5 m and 1.22e-5 rad).
    #[test]
    fn without_the_motor_lag_the_same_loop_chatters_far_less() {
        let lagged = VerticalPlane::at_hover().fly(5000, 0.1, 0.1, |_, _| {});
        let mut instant = VerticalPlane::at_hover();
        instant.lag = false;
        let instant = instant.fly(5000, 0.1, 0.1, |_, _| {});
        let z = |log: &[Frame]| peak(log, 3000, 5000, |r| r.error_z_m);
        let roll = |log: &[Frame]| peak(log, 3000, 5000, |r| r.error_roll_rad);
        assert!(
            5.0 * z(&instant) < z(&lagged),
            "{} {}",
            z(&instant),
            z(&lagged)
        );
        assert!(
            5.0 * roll(&instant) < roll(&lagged),
            "{} {}",
            roll(&instant),
            roll(&lagged)
        );
    }

    /// Proves the shipped gains, with the motor lag, reject a constant matched roll
    /// disturbance of −16 rad/s² (about one rotor's share of the hover roll torque): the
    /// integral term learns it and the error returns into the chattering band. Measured: peak
    /// 6.56 mrad, within 1e-4 rad after 979 ms, over 2–3 s |e| ≤ 1.42e-5 rad, γ₂∫sign(s)
    /// within 4.2e-3 rad/s² of −d. Bounds 2×.
    #[test]
    fn with_the_motor_lag_the_shipped_gains_reject_a_constant_matched_disturbance() {
        let d = -16.0;
        let mut plane = VerticalPlane::at_hover();
        let log = plane.fly(3000, 0.0, 0.0, |k, p| {
            if k == 100 {
                p.disturbance_rad_s2 = d;
            }
        });
        let worst = peak(&log, 0, 3000, |r| r.error_roll_rad);
        assert!(worst > 1e-3, "the disturbance acted: {worst}");
        assert!(worst < 13e-3, "peak {worst} rad");
        let settle = settling_frames(&log, 100, 1e-4, |r| r.error_roll_rad);
        assert!(settle < 1960, "within 1e-4 rad after {settle} ms");
        let band = peak(&log, 2000, 3000, |r| r.error_roll_rad);
        assert!(band < 2.9e-5, "band {band} rad");
        let learned = STA_ATTITUDE.gamma2 * plane.sta[1].integral();
        assert!(
            (learned + d).abs() < 8.5e-3,
            "γ₂∫ = {learned} against d = {d}"
        );
    }

    /// Proves the shipped gains, with the motor lag and the fixed allocation, ride out a total
    /// loss of motor 1 in hover: bounded peak, back within 1 mrad, then a limit cycle about
    /// eight times the fault-free one. Measured: peak 8.52 mrad and 1.35 mm, within 1 mrad
    /// after 858 ms, over 4–5 s |e| ≤ 9.7e-5 rad and 2.8e-5 m, command peak-to-peak 5.6e-2 N
    /// of thrust and 4.4e-3 N·m of roll torque. Bounds 2×.
    #[test]
    fn with_the_motor_lag_the_shipped_gains_ride_out_a_total_loss_of_motor_1() {
        let log = VerticalPlane::at_hover().fly(5000, 0.0, 0.0, |k, p| {
            if k == 100 {
                p.effectiveness[0] = 0.0;
            }
        });
        let worst_roll = peak(&log, 0, 5000, |r| r.error_roll_rad);
        let worst_z = peak(&log, 0, 5000, |r| r.error_z_m);
        assert!(worst_roll > 1e-3, "the loss acted: {worst_roll}");
        assert!(worst_roll < 17e-3, "roll peak {worst_roll} rad");
        assert!(worst_z < 2.7e-3, "z peak {worst_z} m");
        let settle = settling_frames(&log, 100, 1e-3, |r| r.error_roll_rad);
        assert!(settle < 1720, "within 1 mrad after {settle} ms");
        let band_roll = peak(&log, 4000, 5000, |r| r.error_roll_rad);
        let band_z = peak(&log, 4000, 5000, |r| r.error_z_m);
        let thrust_pp = spread(&log, 4000, 5000, |r| r.thrust_n);
        let torque_pp = spread(&log, 4000, 5000, |r| r.torque_n_m);
        assert!(band_roll < 1.95e-4, "roll band {band_roll} rad");
        assert!(band_z < 5.6e-5, "z band {band_z} m");
        assert!(thrust_pp < 0.112, "thrust chattering {thrust_pp} N");
        assert!(torque_pp < 8.9e-3, "torque chattering {torque_pp} N·m");
    }

    /// Proves the law's signs: below the reference and at rest (e > 0) it accelerates
    /// upwards, above it downwards (the corrected eq. 19).
    #[test]
    fn signs_push_towards_the_reference() {
        let mut sta = SuperTwisting::new(STA_ATTITUDE);
        assert!(sta.step(0.1, 0.0, 0.0, 1e-3) > 0.0);
        let mut sta = SuperTwisting::new(STA_ATTITUDE);
        assert!(sta.step(-0.1, 0.0, 0.0, 1e-3) < 0.0);
    }

    /// Proves the smoothed sign is eq. (22), s/(|s| + δ), with the shipped δ.
    #[test]
    fn smoothing_is_eq_22() {
        for gains in [STA_Z, STA_ATTITUDE] {
            let sta = SuperTwisting::new(gains);
            let delta = gains.smoothing;
            assert!((sta.smooth_sign(delta) - 0.5).abs() < 1e-12);
            assert!((sta.smooth_sign(-3.0 * delta) + 0.75).abs() < 1e-12);
            assert!(sta.smooth_sign(1e6) > 0.999);
        }
    }
}
