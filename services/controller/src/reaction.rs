//! The yaw loop's account of the reaction path: a compensator between the yaw law and the
//! allocator that makes the yaw torque the rotors deliver equal the one the law asked for.
//!
//! The allocator maps a yaw torque τ to a speed differential through the rotors' drag torques
//! (τ = Σ sᵢ·k_Q·Ωᵢ², so a differential ΔΩ makes K·ΔΩ with K = 2·k_Q·Ω per rotor). But each
//! motor's reaction torque reaches the body too: a rotor that speeds up pushes the body by
//! J·Ω̇ the way its drag does. Behind the ESC's speed loop (a first-order lag τ_m) the yaw
//! torque a differential command makes is therefore
//!
//! ```text
//! τ_made(s) = (1 + T_r·s) / (1 + τ_m·s) · τ_cmd(s),      T_r = J / (2·k_Q·Ω_hover)
//! ```
//!
//! On the realistic vehicle (J = 5·10⁻⁵ kg·m², k_Q = 9.4·10⁻⁸ N·m·s², Ω_hover ≈ 648 rad/s)
//! T_r ≈ 0.41 s: above 2.4 rad/s the reaction, not the drag, makes the yaw torque, and a yaw
//! law designed for the drag map runs up to T_r/τ_m ≈ 25× too hot — the limit cycle that kept
//! the motors at their torque limit. The compensator is the inverse,
//!
//! ```text
//! C(s) = (1 + τ_m·s) / (1 + T_r·s) = τ_m/T_r + (1 − τ_m/T_r) / (1 + T_r·s)
//! ```
//!
//! a direct share τ_m/T_r plus a first-order low-pass (discretised exactly for the frame's
//! dt), so the loop sees the drag map it was designed for (the angular momentum exchanged
//! with the rotors is what moves the body first; the drag differential follows). τ_m is the
//! harmonic mean of the up and down time constants (a yaw differential speeds half the rotors
//! up and slows half down). With no rotor inertia (the ideal world) C = 1.
//!
//! Not modelled: the ESC's torque limit (C keeps the demanded differential small, so it is
//! rarely reached: `actuation.torque_limited_fraction`), the coaxial wake's change of k_Q on
//! the lower rotors and Ω's change with thrust (T_r scales with 1/Ω; ±20 % over the flight).

use octo_model::params::VehicleParams;

/// The reaction-path compensator of the yaw torque (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReactionCompensator {
    /// T_r, s (0: no rotor inertia, the compensator passes its input through).
    time_constant_s: f64,
    /// τ_m / T_r, the input's direct share.
    direct_share: f64,
    /// The low-pass state, N·m.
    lowpass_n_m: f64,
}

impl ReactionCompensator {
    /// The compensator of `params`'s rotors with rotor inertia `rotor_inertia_kg_m2` (each
    /// rotor's, as the world's `rotor.inertia_kg_m2`).
    pub fn new(params: &VehicleParams, rotor_inertia_kg_m2: f64) -> Self {
        let hover_speed_rad_s = (params.mass_kg * params.gravity_m_s2
            / (octo_model::ROTOR_COUNT as f64 * params.thrust_coefficient_n_s2_rad2))
            .sqrt();
        let time_constant_s = if rotor_inertia_kg_m2 > 0.0 {
            rotor_inertia_kg_m2 / (2.0 * params.drag_coefficient_n_m_s2_rad2 * hover_speed_rad_s)
        } else {
            0.0
        };
        let motor_s =
            2.0 / (1.0 / params.motor_time_constant_up_s + 1.0 / params.motor_time_constant_down_s);
        let direct_share = if time_constant_s > 0.0 {
            (motor_s / time_constant_s).min(1.0)
        } else {
            1.0
        };
        Self {
            time_constant_s,
            direct_share,
            lowpass_n_m: 0.0,
        }
    }

    /// T_r, s (0 when the rotors have no inertia).
    pub fn time_constant_s(&self) -> f64 {
        self.time_constant_s
    }

    /// The yaw torque to allocate for the demanded `yaw_torque_n_m`, `dt_s` after the last.
    pub fn step(&mut self, yaw_torque_n_m: f64, dt_s: f64) -> f64 {
        if self.time_constant_s <= 0.0 {
            return yaw_torque_n_m;
        }
        let a = 1.0 - (-dt_s / self.time_constant_s).exp();
        self.lowpass_n_m += (yaw_torque_n_m - self.lowpass_n_m) * a;
        self.direct_share * yaw_torque_n_m + (1.0 - self.direct_share) * self.lowpass_n_m
    }

    /// The low-pass state, N·m (a checkpoint's).
    pub fn state_n_m(&self) -> f64 {
        self.lowpass_n_m
    }

    /// Replaces the low-pass state (a warm restart).
    pub fn set_state_n_m(&mut self, lowpass_n_m: f64) {
        self.lowpass_n_m = lowpass_n_m;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const DT_S: f64 = 1e-3;

    /// The yaw torque the rotors make for a commanded torque: the plant's model of a yaw
    /// differential behind the ESC's lag, τ_made = K·ΔΩ + J'·dΔΩ/dt with τ_m·dΔΩ/dt = ΔΩ_cmd − ΔΩ
    /// and ΔΩ_cmd = τ_cmd/K (the allocator's drag map), integrated at a tenth of the frame.
    struct YawActuator {
        gain_n_m_per_rad_s: f64,
        inertia_kg_m2: f64,
        motor_s: f64,
        differential_rad_s: f64,
    }

    impl YawActuator {
        fn new(p: &VehicleParams, rotor_inertia_kg_m2: f64) -> Self {
            let n = octo_model::ROTOR_COUNT as f64;
            let hover = (p.mass_kg * p.gravity_m_s2 / (n * p.thrust_coefficient_n_s2_rad2)).sqrt();
            Self {
                gain_n_m_per_rad_s: n * 2.0 * p.drag_coefficient_n_m_s2_rad2 * hover,
                inertia_kg_m2: n * rotor_inertia_kg_m2,
                motor_s: 2.0
                    / (1.0 / p.motor_time_constant_up_s + 1.0 / p.motor_time_constant_down_s),
                differential_rad_s: 0.0,
            }
        }

        /// Mean torque made over one frame for a command held over it.
        fn frame(&mut self, cmd_n_m: f64) -> f64 {
            let target = cmd_n_m / self.gain_n_m_per_rad_s;
            let h = DT_S / 10.0;
            let mut made = 0.0;
            for _ in 0..10 {
                let rate = (target - self.differential_rad_s) / self.motor_s;
                made +=
                    self.gain_n_m_per_rad_s * self.differential_rad_s + self.inertia_kg_m2 * rate;
                self.differential_rad_s += rate * h;
            }
            made / 10.0
        }
    }

    /// Proves the realistic vehicle's T_r is the documented 0.41 s (J = 5e-5 kg·m²).
    #[test]
    fn the_reaction_time_constant_is_the_documented_one() {
        let c = ReactionCompensator::new(&VehicleParams::default(), 5e-5);
        assert!(
            (c.time_constant_s() - 0.41).abs() < 0.01,
            "{}",
            c.time_constant_s()
        );
    }

    /// Proves C = 1 without rotor inertia: the ideal world's yaw command is untouched.
    #[test]
    fn no_rotor_inertia_passes_the_torque_through() {
        let mut c = ReactionCompensator::new(&VehicleParams::default(), 0.0);
        for k in 0..100 {
            let x = (k as f64 * 0.37).sin();
            assert_eq!(c.step(x, DT_S), x);
        }
    }

    /// Proves the compensated actuator makes the torque asked for: a 0.1 N·m step and a 3 Hz
    /// sine through C and the actuator model give back the demand to within a few per cent
    /// after the first frames, where the bare actuator overshoots the step 17-fold at once
    /// (the reaction, T_r/τ_m) and the sine about 8-fold. Fails if C is removed or its time
    /// constant is wrong by 2×.
    #[test]
    fn the_compensated_actuator_makes_the_demanded_torque() {
        let p = VehicleParams::default();
        let j = 5e-5;
        let demand = |k: usize| {
            let t = k as f64 * DT_S;
            0.1 + 0.05 * (std::f64::consts::TAU * 3.0 * t).sin()
        };
        let mut worst_compensated: f64 = 0.0;
        let mut worst_bare: f64 = 0.0;
        let (mut c, mut with_c, mut bare) = (
            ReactionCompensator::new(&p, j),
            YawActuator::new(&p, j),
            YawActuator::new(&p, j),
        );
        for k in 0..3000 {
            let d = demand(k);
            let made = with_c.frame(c.step(d, DT_S));
            let made_bare = bare.frame(d);
            if k > 20 {
                worst_compensated = worst_compensated.max((made - d).abs());
                worst_bare = worst_bare.max((made_bare - d).abs());
            }
        }
        assert!(
            worst_compensated < 0.005,
            "compensated error {worst_compensated} N·m"
        );
        assert!(worst_bare > 0.1, "bare error {worst_bare} N·m");
        // The wrong time constant leaves an error an order of magnitude larger.
        let mut wrong = ReactionCompensator::new(&p, j / 2.0);
        let mut act = YawActuator::new(&p, j);
        let mut worst_wrong: f64 = 0.0;
        for k in 0..3000 {
            let d = demand(k);
            let made = act.frame(wrong.step(d, DT_S));
            if k > 20 {
                worst_wrong = worst_wrong.max((made - d).abs());
            }
        }
        assert!(worst_wrong > 0.02, "half-T_r error {worst_wrong} N·m");
    }
}
