//! Equations of motion of the octorotor — the Newton–Euler rigid body of the seed's eq. (1),
//! written in the world frame for translation and the body frame for rotation:
//!
//! ```text
//! ṗ = v
//! v̇ = R(q)·(0, 0, T)/m − (0, 0, g)
//! q̇ = ½ q ⊗ (0, ω)
//! ω̇ = I⁻¹ (τ − ω × Iω)
//! Ω̇ᵢ = (Ωᵢ,cmd − Ωᵢ)/τᵢ       τᵢ = τ_up when speeding up, τ_down when slowing down
//! ```
//!
//! Rotor i at body (xᵢ, yᵢ) with effectiveness ηᵢ = 1 − εᵢ and speed Ωᵢ (plus noise) gives
//! thrust ηᵢKfΩᵢ² along body z, torque (yᵢ, −xᵢ, 0)·ηᵢKfΩᵢ² and drag torque ±ηᵢKtΩᵢ² about z.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use octo_model::ROTOR_COUNT;
use octo_model::effectiveness::rotor_wrench;
use octo_model::params::VehicleParams;

/// Length of the integrator state: position 3, velocity 3, quaternion 4, body rate 3, rotors 8.
pub const STATE_LEN: usize = 21;

/// How a rotor is driven (the failure modes of `docs/world.md`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum RotorMode {
    /// The motor follows its command.
    Driven,
    /// The propeller is gone: no thrust or drag; the unloaded motor runs up to its maximum.
    PropLost,
    /// The motor no longer drives: the rotor spins down under its own drag.
    Stopped,
}

/// What is wrong with the actuators during one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ActuatorCondition {
    /// ηᵢ = 1 − εᵢ, the fraction of thrust and torque rotor i still gives.
    pub effectiveness: [f64; ROTOR_COUNT],
    /// Noise added to each rotor's speed over the step, rad/s.
    pub speed_noise_rad_s: [f64; ROTOR_COUNT],
    /// How each rotor is driven (only [`crate::world::PlantWorld`] integrates the modes other
    /// than `Driven`).
    pub mode: [RotorMode; ROTOR_COUNT],
    /// The battery's share of each rotor's full maximum speed still reachable (1: full; the
    /// battery sag of `docs/world.md` lowers it over the flight).
    pub speed_max_scale: f64,
}

impl ActuatorCondition {
    /// Every rotor fully effective, no noise.
    pub const fn healthy() -> Self {
        Self {
            effectiveness: [1.0; ROTOR_COUNT],
            speed_noise_rad_s: [0.0; ROTOR_COUNT],
            mode: [RotorMode::Driven; ROTOR_COUNT],
            speed_max_scale: 1.0,
        }
    }

    /// True when every rotor follows its command.
    pub fn all_driven(&self) -> bool {
        self.mode.iter().all(|m| *m == RotorMode::Driven)
    }
}

/// Total thrust (N, along body z) and body torque (N·m) produced by the rotors: the sum of
/// [`rotor_wrench`] (the definition B is built from) over the effective squared speeds.
pub fn wrench(
    params: &VehicleParams,
    rotor_speed_rad_s: &[f64; ROTOR_COUNT],
    condition: &ActuatorCondition,
) -> (f64, Vector3<f64>) {
    let mut thrust = 0.0;
    let mut torque = Vector3::zeros();
    for (i, (&speed_rad_s, (&noise_rad_s, &eta))) in rotor_speed_rad_s
        .iter()
        .zip(
            condition
                .speed_noise_rad_s
                .iter()
                .zip(&condition.effectiveness),
        )
        .enumerate()
    {
        let speed = (speed_rad_s + noise_rad_s).max(0.0);
        let sq = eta * speed * speed;
        let [f, roll_n_m, pitch_n_m, yaw_n_m] = rotor_wrench(params, i, sq);
        thrust += f;
        torque.x += roll_n_m;
        torque.y += pitch_n_m;
        torque.z += yaw_n_m;
    }
    (thrust, torque)
}

/// Time derivative of the packed state `x` under rotor commands `cmd`.
pub fn derivative(
    params: &VehicleParams,
    x: &[f64; STATE_LEN],
    cmd: &[f64; ROTOR_COUNT],
    condition: &ActuatorCondition,
) -> [f64; STATE_LEN] {
    let mut dx = [0.0; STATE_LEN];
    let q = UnitQuaternion::from_quaternion(Quaternion::new(x[6], x[7], x[8], x[9]));
    let omega = Vector3::new(x[10], x[11], x[12]);
    let mut rotors = [0.0; ROTOR_COUNT];
    rotors.copy_from_slice(&x[13..]);

    let (thrust, torque) = wrench(params, &rotors, condition);
    let accel = q * Vector3::new(0.0, 0.0, thrust / params.mass_kg)
        - Vector3::new(0.0, 0.0, params.gravity_m_s2);
    let inertia = Vector3::from(params.inertia_kg_m2);
    let omega_dot = (torque - omega.cross(&omega.component_mul(&inertia))).component_div(&inertia);
    let q_dot = q.quaternion() * Quaternion::from_parts(0.0, omega) * 0.5;

    dx[0..3].copy_from_slice(&x[3..6]);
    dx[3..6].copy_from_slice(accel.as_slice());
    dx[6..10].copy_from_slice(&[q_dot.w, q_dot.i, q_dot.j, q_dot.k]);
    dx[10..13].copy_from_slice(omega_dot.as_slice());
    for i in 0..ROTOR_COUNT {
        let tau = if cmd[i] > rotors[i] {
            params.motor_time_constant_up_s
        } else {
            params.motor_time_constant_down_s
        };
        dx[13 + i] = (cmd[i] - rotors[i]) / tau;
    }
    dx
}

fn axpy(x: &[f64; STATE_LEN], a: f64, d: &[f64; STATE_LEN]) -> [f64; STATE_LEN] {
    std::array::from_fn(|i| x[i] + a * d[i])
}

/// One classic fourth-order Runge–Kutta step of `dt_s`, inputs held over the step; the
/// quaternion is renormalised afterwards.
pub fn rk4_step(
    params: &VehicleParams,
    x: &[f64; STATE_LEN],
    cmd: &[f64; ROTOR_COUNT],
    condition: &ActuatorCondition,
    dt_s: f64,
) -> [f64; STATE_LEN] {
    rk4_with(x, dt_s, |s| derivative(params, s, cmd, condition))
}

/// The classic RK4 step of `dt_s` for the derivative `f`, quaternion renormalised.
pub fn rk4_with(
    x: &[f64; STATE_LEN],
    dt_s: f64,
    f: impl Fn(&[f64; STATE_LEN]) -> [f64; STATE_LEN],
) -> [f64; STATE_LEN] {
    let k1 = f(x);
    let k2 = f(&axpy(x, dt_s / 2.0, &k1));
    let k3 = f(&axpy(x, dt_s / 2.0, &k2));
    let k4 = f(&axpy(x, dt_s, &k3));
    let mut next: [f64; STATE_LEN] =
        std::array::from_fn(|i| x[i] + dt_s / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]));
    let norm =
        (next[6] * next[6] + next[7] * next[7] + next[8] * next[8] + next[9] * next[9]).sqrt();
    for v in &mut next[6..10] {
        *v /= norm;
    }
    next
}
