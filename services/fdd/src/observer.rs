//! The nonlinear Thau observer of the seed's eqs. (24)–(26).
//!
//! State (eq. 24's order, named rather than indexed): position p, attitude η = (φ, θ, ψ),
//! velocity ṗ, body rate ω = (p, q, r). Output y = (p, η). The model is
//!
//! ```text
//! ẋ = A x + B u + Δ(x, u),   y = C x
//! A: ṗ ← velocity, η̇ ← ω (a chain of integrators per axis)
//! B u: angular accelerations τ/I
//! Δ: translational δ of eq. (25) — R(η)·e₃·u_f/m − g·e₃ —, the gyroscopic term −I⁻¹(ω × Iω)
//!    (the corrected eq. 14's (Iyy−Izz)/Ixx·qr, …) and the Euler kinematics (W(η) − 1)·ω,
//! ```
//!
//! i.e. the paper's structure with its small-angle shortcuts (η̇ ≈ ω) moved into Δ, so the
//! observer's model of a healthy vehicle is exact up to integration error. Where Δ depends on
//! the attitude it is evaluated at the *measured* attitude y (thrust direction, Euler
//! kinematics W(η)): a fault makes the estimated attitude run away from the measured one by
//! tenths of a radian, and evaluating W at η̂ would leak the large roll/pitch residuals into
//! the weak yaw residual (measured: a motor-1 loss in hover flipped the yaw residual's sign
//! 110 ms after the fault). Only the gyroscopic term uses the estimated rates.
//!
//! and the observer x̂̇ = A x̂ + B u + Δ(x̂, u) + K (y − ŷ), integrated with forward Euler at the
//! frame rate. The input u = (u_f, τ) is what the rotors give according to the observer's
//! fault model: B·diag(h)·ω², from the *measured* rotor speeds ω and the current health
//! estimate h (1 healthy, 0 failed). A rotor that spins but does not push (a broken propeller,
//! an effectiveness loss) therefore shows up in r = y − ŷ with the sign pattern of the paper's
//! Table II; once isolated (h = 0) the residual returns to zero and the detector re-arms.
//!
//! **Gain design.** Per axis the error dynamics are a double integrator with output injection
//! K = (k₁, k₂). K is the steady-state Kalman (Riccati) gain for process noise on the
//! acceleration only, Q = diag(0, q), R = r: solving A P + P Aᵀ − P Cᵀ R⁻¹ C P + Q = 0 gives
//! k₂ = ω², k₁ = √2·ω with ω = (q/r)^¼ — a Butterworth pair. Thau's condition for the
//! Lipschitz nonlinearity (γ < λmin(Q̄)/(2 λmax(P̄)) for (A−KC)ᵀP̄ + P̄(A−KC) = −Q̄) is checked in
//! the rate coordinates scaled by 1/ω, where it reads γ < ω/(2·λmax(P₁)) with P₁ the Lyapunov
//! solution of the ω = 1 error matrix: see [`thau_lipschitz_bound`] and the tests, which
//! check the chosen ω against the gyroscopic terms' Lipschitz constant over the flight
//! envelope.

use nalgebra::{Matrix2, Rotation3, Vector3};
use octo_model::ROTOR_COUNT;
use octo_model::effectiveness::EffectivenessMatrix;
use octo_model::params::{ROTORS, VehicleParams};
use serde::{Deserialize, Serialize};
use shared_types::messages::StateSample;

/// Observer bandwidths.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ObserverGains {
    /// ω of the attitude channels, rad/s.
    pub attitude_omega_rad_s: f64,
    /// ω of the position channels, rad/s.
    pub position_omega_rad_s: f64,
}

impl Default for ObserverGains {
    fn default() -> Self {
        Self {
            attitude_omega_rad_s: 25.0,
            position_omega_rad_s: 6.0,
        }
    }
}

/// Output-injection gains (k₁, k₂) of one double-integrator channel from the Riccati design
/// with bandwidth ω.
pub fn riccati_gains(omega_rad_s: f64) -> (f64, f64) {
    (
        std::f64::consts::SQRT_2 * omega_rad_s,
        omega_rad_s * omega_rad_s,
    )
}

/// Solves Aᵀ P + P A = −I for a 2×2 Hurwitz A.
pub fn lyapunov_2x2(a: &Matrix2<f64>) -> Option<Matrix2<f64>> {
    // Unknowns p11, p12, p22 of the symmetric P.
    let (a11, a12, a21, a22) = (a[(0, 0)], a[(0, 1)], a[(1, 0)], a[(1, 1)]);
    let m = nalgebra::Matrix3::new(
        2.0 * a11,
        2.0 * a21,
        0.0, //
        a12,
        a11 + a22,
        a21, //
        0.0,
        2.0 * a12,
        2.0 * a22,
    );
    let p = m.lu().solve(&Vector3::new(-1.0, 0.0, -1.0))?;
    Some(Matrix2::new(p[0], p[1], p[1], p[2]))
}

/// The largest Lipschitz constant γ (w.r.t. the rate error, in the 1/ω-scaled coordinates)
/// for which Thau's condition guarantees convergence of a channel with bandwidth ω.
pub fn thau_lipschitz_bound(omega_rad_s: f64) -> f64 {
    let (k1, k2) = riccati_gains(1.0);
    let a0 = Matrix2::new(-k1, 1.0, -k2, 0.0);
    let p = lyapunov_2x2(&a0).unwrap_or_else(Matrix2::identity);
    let lambda_max = p.symmetric_eigenvalues().max();
    omega_rad_s / (2.0 * lambda_max)
}

/// Lipschitz constant of the gyroscopic terms of eq. (14) w.r.t. the attitude rates, over an
/// envelope where every rate stays below `max_rate_rad_s`: the Frobenius norm of their
/// Jacobian at the worst corner.
pub fn gyroscopic_lipschitz(params: &VehicleParams, max_rate_rad_s: f64) -> f64 {
    let [ixx, iyy, izz] = params.inertia_kg_m2;
    let c = [
        ((iyy - izz) / ixx).abs(),
        ((izz - ixx) / iyy).abs(),
        ((ixx - iyy) / izz).abs(),
    ];
    // Each term c·a·b has gradient (c·b, c·a) over its two rates.
    (c.iter()
        .map(|ci| 2.0 * (ci * max_rate_rad_s).powi(2))
        .sum::<f64>())
    .sqrt()
}

/// Euler angle rates W(η)·ω from body rates (Z-Y-X angles).
pub fn euler_rates(attitude_rad: &[f64; 3], body_rate_rad_s: &[f64; 3]) -> [f64; 3] {
    let (s, c) = attitude_rad[0].sin_cos();
    let [p, q, r] = *body_rate_rad_s;
    let cos_pitch = attitude_rad[1].cos();
    [
        p + (q * s + r * c) * attitude_rad[1].tan(),
        q * c - r * s,
        (q * s + r * c) / cos_pitch,
    ]
}

/// The observer state (named, eq. 24's order).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ObserverState {
    pub position_m: [f64; 3],
    pub attitude_rad: [f64; 3],
    pub velocity_m_s: [f64; 3],
    pub body_rate_rad_s: [f64; 3],
}

/// What the observer keeps of the previous sample: its position and attitude (the output
/// injection of the step), the input the rotors gave by the model, and the rotors' signed spin
/// sum Σ sᵢΩᵢ (rad/s, sᵢ the yaw torque sign) whose change is their reaction on the body.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Previous {
    pub position_m: [f64; 3],
    pub attitude_rad: [f64; 3],
    pub input: [f64; 4],
    pub spin_sum_rad_s: f64,
}

/// The Thau observer.
#[derive(Debug, Clone)]
pub struct ThauObserver {
    params: VehicleParams,
    b: EffectivenessMatrix,
    /// Each rotor's nominal inertia J, kg·m² (0: the rotors' momentum is not modelled).
    rotor_inertia_kg_m2: f64,
    k_position: (f64, f64),
    k_attitude: (f64, f64),
    state: ObserverState,
    last: Option<Previous>,
}

/// The rotors' signed spin sum Σ sᵢΩᵢ, rad/s: their angular momentum about body z is −J·Σ sᵢΩᵢ
/// (the plant's hᵢ = −sᵢ·J·Ωᵢ·ẑ).
pub fn spin_sum_rad_s(rotor_speed_rad_s: &[f64; ROTOR_COUNT]) -> f64 {
    (0..ROTOR_COUNT)
        .map(|i| ROTORS[i].spin.yaw_torque_sign() * rotor_speed_rad_s[i])
        .sum()
}

/// Wraps an angle difference into (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    let w = a.rem_euclid(std::f64::consts::TAU);
    if w > std::f64::consts::PI {
        w - std::f64::consts::TAU
    } else {
        w
    }
}

impl ThauObserver {
    /// An observer for `params` with the given bandwidths; it starts on the first sample.
    pub fn new(params: VehicleParams, gains: ObserverGains) -> Self {
        Self {
            params,
            b: octo_model::effectiveness::effectiveness_matrix(&params),
            k_position: riccati_gains(gains.position_omega_rad_s),
            k_attitude: riccati_gains(gains.attitude_omega_rad_s),
            rotor_inertia_kg_m2: 0.0,
            state: ObserverState::default(),
            last: None,
        }
    }

    /// The observer with the rotors' momentum modelled: each rotor's nominal inertia J (kg·m²).
    /// Their reaction on the body, J·Σ sᵢΩ̇ᵢ about z, and their gyroscopic torque −ω × h then
    /// enter the model in momentum form (the change of the measured spin sum over a step, not
    /// a differentiated speed), so a redistribution of rotor speeds after a loss leaves no yaw
    /// bias.
    pub fn with_rotor_inertia(mut self, rotor_inertia_kg_m2: f64) -> Self {
        self.rotor_inertia_kg_m2 = rotor_inertia_kg_m2.max(0.0);
        self
    }

    /// The virtual input the rotors give under the health estimate `health`.
    pub fn modelled_input(
        &self,
        rotor_speed_rad_s: &[f64; ROTOR_COUNT],
        health: &[f64; ROTOR_COUNT],
    ) -> [f64; 4] {
        let mut u = [0.0; 4];
        for i in 0..ROTOR_COUNT {
            let v = health[i] * rotor_speed_rad_s[i] * rotor_speed_rad_s[i];
            for (row, out) in u.iter_mut().enumerate() {
                *out += self.b[(row, i)] * v;
            }
        }
        u
    }

    /// Forgets the estimate: the next sample initialises it on the measurement again (after a
    /// gap in the samples too long to integrate over).
    pub fn restart(&mut self) {
        self.last = None;
    }

    /// The current estimate.
    pub fn state(&self) -> &ObserverState {
        &self.state
    }

    /// The estimate and what it keeps of the previous sample (None before the first sample or
    /// after a restart): the whole state, for a checkpoint.
    pub fn memory(&self) -> (&ObserverState, Option<&Previous>) {
        (&self.state, self.last.as_ref())
    }

    /// Replaces the state by one [`Self::memory`] gave (a warm restart).
    pub fn resume(&mut self, state: ObserverState, last: Option<Previous>) {
        self.state = state;
        self.last = last;
    }

    /// Takes the sample of the next frame; returns the attitude residuals r = y − ŷ (rad).
    /// The first sample initialises the estimate on the measurement.
    pub fn step(
        &mut self,
        sample: &StateSample,
        health: &[f64; ROTOR_COUNT],
        dt_s: f64,
    ) -> [f64; 3] {
        let u_now = self.modelled_input(&sample.rotor_speed_rad_s, health);
        let spin_now = spin_sum_rad_s(&sample.rotor_speed_rad_s);
        let now = Previous {
            position_m: sample.position_m,
            attitude_rad: sample.attitude_rad,
            input: u_now,
            spin_sum_rad_s: spin_now,
        };
        let Some(Previous {
            position_m: y_pos,
            attitude_rad: y_att,
            input: u_prev,
            spin_sum_rad_s: spin_prev,
        }) = self.last
        else {
            self.state = ObserverState {
                position_m: sample.position_m,
                attitude_rad: sample.attitude_rad,
                velocity_m_s: sample.velocity_m_s,
                body_rate_rad_s: sample.body_rate_rad_s,
            };
            self.last = Some(now);
            return [0.0; 3];
        };
        // Propagate over the step with the input averaged over it (trapezoid) and the output
        // injection of the previous measurement.
        let u: [f64; 4] = std::array::from_fn(|i| 0.5 * (u_prev[i] + u_now[i]));
        let s = self.state;
        let p = &self.params;
        let rot = Rotation3::from_euler_angles(y_att[0], y_att[1], y_att[2]);
        let thrust_dir = rot * Vector3::z();
        let accel = thrust_dir * (u[0] / p.mass_kg) - Vector3::new(0.0, 0.0, p.gravity_m_s2);
        let [ixx, iyy, izz] = p.inertia_kg_m2;
        let [wp, wq, wr] = s.body_rate_rad_s;
        // The rotors' momentum h_z = −J·Σ sᵢΩᵢ: gyroscopic torque −ω × (0, 0, h_z).
        let j = self.rotor_inertia_kg_m2;
        let h_z = -j * 0.5 * (spin_prev + spin_now);
        let ang_accel = [
            u[1] / ixx + (iyy - izz) / ixx * wq * wr - wq * h_z / ixx,
            u[2] / iyy + (izz - ixx) / iyy * wp * wr + wp * h_z / iyy,
            u[3] / izz + (ixx - iyy) / izz * wp * wq,
        ];
        // The motors' reaction J·Σ sᵢΩ̇ᵢ over the step, as the change of the spin sum.
        let yaw_reaction_rate_rad_s = j * (spin_now - spin_prev) / izz;
        let euler_rate = euler_rates(&y_att, &s.body_rate_rad_s);
        let mut next = s;
        for k in 0..3 {
            let e_pos = y_pos[k] - s.position_m[k];
            next.position_m[k] += dt_s * (s.velocity_m_s[k] + self.k_position.0 * e_pos);
            next.velocity_m_s[k] += dt_s * (accel[k] + self.k_position.1 * e_pos);
            let e_att = wrap_angle(y_att[k] - s.attitude_rad[k]);
            next.attitude_rad[k] += dt_s * (euler_rate[k] + self.k_attitude.0 * e_att);
            next.body_rate_rad_s[k] += dt_s * (ang_accel[k] + self.k_attitude.1 * e_att);
        }
        next.body_rate_rad_s[2] += yaw_reaction_rate_rad_s;
        self.state = next;
        self.last = Some(now);
        std::array::from_fn(|k| wrap_angle(sample.attitude_rad[k] - next.attitude_rad[k]))
    }
}
