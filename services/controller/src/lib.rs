//! `octo-controller`: flight controllers — the position loop and the inner loops of the passive
//! methods — super-twisting sliding mode ([`sta`]) and the PID baseline ([`pid`]).
//!
//! May depend on: `octo-model` (parameters, trajectories), `shared-types` (without
//! `zero-copy`), `serde`. No transport, no runtime, no other stage's crate; the process
//! `octo-controller` lives in `process/`.
//!
//! # Layout
//! - The references (the helix of eq. 23, hover-at-point) are `octo_model::trajectory`'s.
//! - [`filter`]: the low-passes on the measured rates and velocity ahead of the loops.
//! - [`gains`]: every gain, documented with how it was chosen and what it satisfies.
//! - [`sta`], [`pid`]: one axis of each inner-loop law, plain structs.
//! - [`reaction`]: the yaw loop's compensator of the rotors' reaction torque.
//! - [`takeoff`]: a flight that starts on its gear flies level, with every integrator held,
//!   until it has lifted off ([`FlightController::with_world`]).
//! - [`windup`]: the inner integrators hold on an axis the allocator reports saturated
//!   ([`FlightController::note_applied`], the previous frame's motor command).
//! - [`FlightController`]: the cascade. A PID position loop (anti-windup: clamped integral,
//!   held while the tilt limit is active or the error is outside a band) with the reference's acceleration fed forward maps the x–y error to desired roll and pitch (small-angle inversion, tilt
//!   limited); the inner loop (STA or PID) tracks z, φ, θ, ψ and the model inversion
//!   u = g⁻¹(v − f(x)) of the corrected eq. (14) turns its commanded accelerations into the
//!   virtual input U = (u_f, τφ, τθ, τψ); the yaw torque goes through the reaction-path
//!   compensator (the rotors' spin-up reaction makes most of a fast yaw torque).
//!
//! Time is handed in: [`FlightController::step`] uses the sample's frame time and the fixed
//! frame period, never a clock, so tests step it by hand.

#![forbid(unsafe_code)]

pub mod filter;
pub mod gains;
pub mod pid;
pub mod reaction;
pub mod sta;
pub mod takeoff;
pub mod windup;

use octo_model::params::VehicleParams;
use octo_model::trajectory::{Reference, Trajectory, TrajectorySpec};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{Header, MotorCommand, StateSample, VirtualInput};
use shared_types::scenario::{Method, StageWorld};

use crate::filter::LowPass;
use crate::gains::Gains;
use crate::pid::Pid;
use crate::reaction::ReactionCompensator;
use crate::sta::SuperTwisting;
use crate::takeoff::Takeoff;
use crate::windup::AxisSaturation;

/// Desired roll and pitch from a desired horizontal acceleration (small-angle inversion of
/// ẍ = (θcosψ + φsinψ)g, ÿ = (θsinψ − φcosψ)g), each limited to ±`max_tilt_rad`.
pub fn attitude_from_acceleration(
    accel_x_m_s2: f64,
    accel_y_m_s2: f64,
    yaw_rad: f64,
    gravity_m_s2: f64,
    max_tilt_rad: f64,
) -> (f64, f64) {
    let (s, c) = yaw_rad.sin_cos();
    let pitch = (accel_x_m_s2 * c + accel_y_m_s2 * s) / gravity_m_s2;
    let roll = (accel_x_m_s2 * s - accel_y_m_s2 * c) / gravity_m_s2;
    (
        roll.clamp(-max_tilt_rad, max_tilt_rad),
        pitch.clamp(-max_tilt_rad, max_tilt_rad),
    )
}

/// The inner loop on (z, φ, θ, ψ).
#[derive(Debug, Clone, Copy)]
enum InnerLoop {
    Sta([SuperTwisting; 4]),
    Pid([Pid; 4]),
}

/// The cascade controller of one method.
#[derive(Debug, Clone)]
pub struct FlightController {
    params: VehicleParams,
    trajectory: Trajectory,
    position: gains::PositionGains,
    position_integral: [f64; 2],
    inner: InnerLoop,
    yaw_reaction: ReactionCompensator,
    /// The allocator's saturation report of the last command it noted.
    saturated_mask: u8,
    takeoff: Takeoff,
    /// The collective thrust asked for in the frame before, N (the take-off's "unloaded").
    last_thrust_n: f64,
    rate_filter: LowPass<3>,
    velocity_filter: LowPass<3>,
}

impl FlightController {
    /// A controller for `method` flying `trajectory` with the default gains.
    pub fn new(method: Method, params: VehicleParams, trajectory: TrajectorySpec) -> Self {
        Self::with_gains(method, params, trajectory, Gains::default())
    }

    /// A controller with explicit gains.
    pub fn with_gains(
        method: Method,
        params: VehicleParams,
        trajectory: TrajectorySpec,
        gains: Gains,
    ) -> Self {
        let (position, inner) = match method {
            Method::Sta | Method::Hybrid => (
                gains.position,
                InnerLoop::Sta(gains.sta.map(SuperTwisting::new)),
            ),
            Method::Pid => (gains.position, InnerLoop::Pid(gains.pid.map(Pid::new))),
            Method::AftcOnline | Method::AftcOffline => {
                (gains.position_aftc, InnerLoop::Pid(gains.pd.map(Pid::new)))
            }
        };
        Self {
            params,
            trajectory: Trajectory::new(trajectory),
            position,
            position_integral: [0.0; 2],
            inner,
            yaw_reaction: ReactionCompensator::new(&params, 0.0),
            saturated_mask: 0,
            takeoff: Takeoff::Airborne,
            last_thrust_n: 0.0,
            rate_filter: LowPass::new(gains.filters.rate_cutoff_hz),
            velocity_filter: LowPass::new(gains.filters.velocity_cutoff_hz),
        }
    }

    /// Takes note of what the allocator applied (the last motor command, the previous frame's
    /// in lockstep): its saturated axes hold the inner integrators of the next [`Self::step`]
    /// ([`windup`]).
    pub fn note_applied(&mut self, applied: &MotorCommand) {
        self.saturated_mask = applied.saturated_mask;
    }

    /// The controller in the world a flight stack knows (`Scenario::stage_world`): with
    /// rotor inertia (0, the default, in the ideal world) the yaw torque is shaped by the
    /// [`reaction`] compensator; a flight that starts on its gear flies the [`takeoff`] phase
    /// first.
    pub fn with_world(mut self, world: StageWorld) -> Self {
        self.yaw_reaction = ReactionCompensator::new(&self.params, world.rotor_inertia_kg_m2);
        self.takeoff = Takeoff::starting(world.starts_landed);
        self
    }

    /// True while the vehicle is taken to stand on its gear ([`takeoff`]).
    pub fn landed(&self) -> bool {
        self.takeoff.is_landed()
    }

    /// The reference at the sample's time.
    pub fn reference(&self, t_s: f64) -> Reference {
        self.trajectory.at(t_s)
    }

    /// Computes the virtual input for one frame's state sample; `dt_s` is the frame period.
    pub fn step(&mut self, state: &StateSample, dt_s: f64) -> VirtualInput {
        let p = &self.params;
        let r = self.trajectory.at(state.header.sim_time_s);
        let [roll, pitch, yaw] = state.attitude_rad;
        let [roll_rate, pitch_rate, yaw_rate] = self.rate_filter.step(state.euler_rate_rad_s, dt_s);
        let velocity_m_s = self.velocity_filter.step(state.velocity_m_s, dt_s);
        let unloaded = self.last_thrust_n >= p.mass_kg * p.gravity_m_s2;
        let authority = self.takeoff.authority(state.position_m[2], unloaded);
        let landed = self.takeoff.is_landed();
        let damping = if landed { 0.0 } else { 1.0 };

        // Position loop: PID with the reference acceleration fed forward. Anti-windup: the
        // integral's contribution is clamped to ±integral_limit_m_s2, and it holds while the
        // tilt limit is active or the axis's error is outside integral_band_m.
        let pl = self.position;
        let mut accel = [0.0; 2];
        let mut error = [0.0; 2];
        for (k, a) in accel.iter_mut().enumerate() {
            error[k] = r.position_m[k] - state.position_m[k];
            *a = authority
                * (r.acceleration_m_s2[k] + pl.kp * error[k] + pl.ki * self.position_integral[k])
                + damping * pl.kd * (authority * r.velocity_m_s[k] - velocity_m_s[k]);
        }
        let (roll_ref, pitch_ref) =
            attitude_from_acceleration(accel[0], accel[1], yaw, p.gravity_m_s2, pl.max_tilt_rad);
        let tilt_limited = roll_ref.abs() >= pl.max_tilt_rad || pitch_ref.abs() >= pl.max_tilt_rad;
        if pl.ki > 0.0 && !tilt_limited && authority >= 1.0 {
            let limit = pl.integral_limit_m_s2 / pl.ki;
            for (i, e) in self.position_integral.iter_mut().zip(error) {
                if e.abs() <= pl.integral_band_m {
                    *i = (*i + e * dt_s).clamp(-limit, limit);
                }
            }
        }

        // Inner loop: commanded accelerations of z, φ, θ, ψ. The attitude references are
        // treated as quasi-static (their rates and accelerations taken as zero).
        let errors = [
            (
                r.position_m[2] - state.position_m[2],
                r.velocity_m_s[2] - velocity_m_s[2],
                r.acceleration_m_s2[2],
            ),
            (roll_ref - roll, -roll_rate, 0.0),
            (pitch_ref - pitch, -pitch_rate, 0.0),
            (wrap_angle(r.yaw_rad - yaw), -yaw_rate, 0.0),
        ];
        let mut v = [0.0; 4];
        let mask = self.saturated_mask;
        let limit = |a: usize| {
            if landed {
                AxisSaturation::Held
            } else {
                AxisSaturation::of(mask, a)
            }
        };
        match &mut self.inner {
            InnerLoop::Sta(axes) => {
                for (a, (axis, (e, e_dot, acc))) in axes.iter_mut().zip(errors).enumerate() {
                    v[a] = axis.step_within(e, e_dot, acc, dt_s, limit(a));
                }
            }
            InnerLoop::Pid(axes) => {
                for (a, (axis, (e, e_dot, acc))) in axes.iter_mut().zip(errors).enumerate() {
                    v[a] = axis.step_within(e, e_dot, acc, dt_s, limit(a));
                }
            }
        }

        // Model inversion u = g⁻¹(v − f), corrected eq. (14).
        let [ixx, iyy, izz] = p.inertia_kg_m2;
        let tilt_cos = (roll.cos() * pitch.cos()).max(0.5);
        let thrust_n = (p.mass_kg * (v[0] + p.gravity_m_s2) / tilt_cos).max(0.0);
        self.last_thrust_n = thrust_n;
        let torque_n_m = [
            ixx * v[1] - (iyy - izz) * pitch_rate * yaw_rate,
            iyy * v[2] - (izz - ixx) * roll_rate * yaw_rate,
            self.yaw_reaction
                .step(izz * v[3] - (ixx - iyy) * roll_rate * pitch_rate, dt_s),
        ];
        VirtualInput {
            header: Header {
                frame: state.header.frame,
                sim_time_s: state.header.sim_time_s,
                ..state.header
            },
            thrust_n,
            torque_n_m,
            position_ref_m: r.position_m,
            attitude_ref_rad: [roll_ref, pitch_ref, r.yaw_rad],
        }
    }
}

/// The state: the position loop's two integrals, the inner loop's four, the yaw
/// compensator's low-pass, the last saturation report, the take-off phase and the
/// measurement filters (the gains, vehicle and reference
/// are the run's and come from its spec).
impl Checkpointed for FlightController {
    fn save(&self, w: &mut StateWriter<'_>) {
        w.f64s(&self.position_integral);
        match &self.inner {
            InnerLoop::Sta(axes) => axes.iter().for_each(|a| w.f64(a.integral())),
            InnerLoop::Pid(axes) => axes.iter().for_each(|a| w.f64(a.integral())),
        }
        w.f64(self.yaw_reaction.state_n_m());
        w.u64(u64::from(self.saturated_mask));
        let (phase, start_z_m, authority) = self.takeoff.to_parts();
        w.u64(phase);
        w.f64(start_z_m);
        w.f64(authority);
        w.f64(self.last_thrust_n);
        for f in [&self.rate_filter, &self.velocity_filter] {
            let (y, primed) = f.state();
            w.f64s(&y);
            w.u64(u64::from(primed));
        }
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        self.position_integral = r.f64s()?;
        let inner: [f64; 4] = r.f64s()?;
        match &mut self.inner {
            InnerLoop::Sta(axes) => axes
                .iter_mut()
                .zip(inner)
                .for_each(|(a, z)| a.set_integral(z)),
            InnerLoop::Pid(axes) => axes
                .iter_mut()
                .zip(inner)
                .for_each(|(a, z)| a.set_integral(z)),
        }
        self.yaw_reaction.set_state_n_m(r.f64()?);
        self.saturated_mask = u8::try_from(r.u64()?).unwrap_or(0);
        let phase = r.u64()?;
        let start_z_m = r.f64()?;
        self.takeoff = Takeoff::from_parts(phase, start_z_m, r.f64()?);
        self.last_thrust_n = r.f64()?;
        for f in [&mut self.rate_filter, &mut self.velocity_filter] {
            let y: [f64; 3] = r.f64s()?;
            f.set_state(y, r.u64()? != 0);
        }
        Ok(())
    }
}

/// Wraps an angle difference into (−π, π].
fn wrap_angle(a: f64) -> f64 {
    let two_pi = std::f64::consts::TAU;
    let w = a.rem_euclid(two_pi);
    if w > std::f64::consts::PI {
        w - two_pi
    } else {
        w
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn hover_sample(z: f64) -> StateSample {
        StateSample {
            position_m: [0.0, 0.0, z],
            ..Default::default()
        }
    }

    #[test]
    fn level_at_the_reference_commands_hover_thrust_and_no_torque() {
        let p = VehicleParams::default();
        for method in Method::ALL {
            let mut c = FlightController::new(
                method,
                p,
                TrajectorySpec::Hover {
                    position_m: [0.0, 0.0, 2.0],
                },
            );
            let u = c.step(&hover_sample(2.0), 1e-3);
            assert!(
                (u.thrust_n - p.mass_kg * p.gravity_m_s2).abs() < 1e-9,
                "{method}: {}",
                u.thrust_n
            );
            assert_eq!(u.torque_n_m, [0.0; 3]);
        }
    }

    #[test]
    fn below_the_reference_commands_more_thrust() {
        let p = VehicleParams::default();
        for method in Method::ALL {
            let mut c = FlightController::new(
                method,
                p,
                TrajectorySpec::Hover {
                    position_m: [0.0, 0.0, 2.0],
                },
            );
            let u = c.step(&hover_sample(1.5), 1e-3);
            assert!(u.thrust_n > p.mass_kg * p.gravity_m_s2, "{method}");
        }
    }

    #[test]
    fn a_reference_ahead_in_x_pitches_forward_and_one_to_the_left_rolls_left() {
        // Positive pitch tilts thrust towards +x; negative roll tilts it towards +y.
        let (roll, pitch) = attitude_from_acceleration(1.0, 0.0, 0.0, 9.81, 0.3);
        assert!(pitch > 0.0 && roll.abs() < 1e-12);
        let (roll, pitch) = attitude_from_acceleration(0.0, 1.0, 0.0, 9.81, 0.3);
        assert!(roll < 0.0 && pitch.abs() < 1e-12);
        let (roll, _) = attitude_from_acceleration(0.0, 100.0, 0.0, 9.81, 0.3);
        assert_eq!(roll, -0.3);
    }

    /// Proves the take-off phase: a controller told its flight starts on the gear asks for a
    /// level attitude and holds every integrator while the gear is loaded and the measured
    /// altitude stays within `LIFTOFF_HEIGHT_M` of its first value, though the reference is
    /// ahead of it; the same controller in the air tilts towards the reference and integrates.
    #[test]
    fn a_controller_on_its_gear_flies_level_and_holds_its_integrators_until_lift_off() {
        let p = VehicleParams::default();
        let world = |starts_landed| StageWorld {
            starts_landed,
            ..StageWorld::default()
        };
        // Ahead across the ground, a little below it: the altitude loop asks for less than
        // the weight, so the gear stays loaded.
        let ahead = TrajectorySpec::Hover {
            position_m: [1.0, -1.0, -0.02],
        };
        for method in Method::ALL {
            let mut on_gear = FlightController::new(method, p, ahead).with_world(world(true));
            let mut in_air = FlightController::new(method, p, ahead).with_world(world(false));
            let mut sample = hover_sample(0.0);
            sample.attitude_rad = [0.01, -0.01, 0.02];
            for k in 0..200 {
                sample.header.sim_time_s = k as f64 * 1e-3;
                sample.header.frame = k;
                let u = on_gear.step(&sample, 1e-3);
                assert_eq!(u.attitude_ref_rad[..2], [0.0, 0.0], "{method}: level");
                in_air.step(&sample, 1e-3);
            }
            assert!(on_gear.landed(), "{method}");
            let integrals = |c: &FlightController| {
                // The first six words: the position loop's two integrals, the inner four.
                let mut words = [0.0; shared_types::messages::checkpoint::CHECKPOINT_WORDS];
                c.save(&mut StateWriter::new(&mut words));
                words[..6].to_vec()
            };
            assert!(
                integrals(&on_gear).iter().all(|z| *z == 0.0),
                "{method}: {:?}",
                integrals(&on_gear)
            );
            assert!(integrals(&in_air).iter().any(|z| *z != 0.0), "{method}");
            // Lifted 6 cm: the phase ends and never comes back.
            sample.position_m[2] = 0.06;
            on_gear.step(&sample, 1e-3);
            assert!(!on_gear.landed(), "{method}");
        }
    }

    #[test]
    fn yaw_error_wraps() {
        assert!((wrap_angle(2.0 * std::f64::consts::PI - 0.1) + 0.1).abs() < 1e-12);
        assert!((wrap_angle(-0.1) + 0.1).abs() < 1e-12);
    }

    #[test]
    fn controller_is_deterministic_given_the_same_samples() {
        let p = VehicleParams::default();
        let mut a = FlightController::new(Method::Sta, p, TrajectorySpec::paper_helix());
        let mut b = a.clone();
        let s = StateSample {
            position_m: [12.4, 7.6, 0.1],
            attitude_rad: [0.01, -0.02, 0.0],
            ..Default::default()
        };
        for _ in 0..100 {
            assert_eq!(a.step(&s, 1e-3), b.step(&s, 1e-3));
        }
    }
}
