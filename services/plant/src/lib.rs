//! `octo-plant`: a coaxial octorotor as a full nonlinear 6-DoF rigid body (the seed's eq. 1, not
//! the small-angle model of eq. 2), first-order motors with speed limits, actuator faults
//! (effectiveness loss, eq. 15; Gaussian noise on rotor speed) and optional sensor noise.
//!
//! May depend on: `octo-model` (parameters, the rotor wrench), `shared-types` (without
//! `zero-copy`), `nalgebra`, `rand`/`rand_chacha`/`rand_distr`, `csv`, `serde`. No transport,
//! no runtime, no other stage's crate; the process `octo-plant` lives in `process/`.
//!
//! # Layout
//! - [`PlantState`]: the true state (world position and velocity, body-to-world attitude
//!   quaternion, body rates, rotor speeds) and its packing for the integrator and the digest.
//! - [`dynamics`]: the equations of motion, pure functions of the state and the inputs.
//! - [`Plant`]: steps the dynamics one frame (1 ms, classic RK4), applies the scenario's faults
//!   at frame boundaries and publishes measurements.
//! - [`recorder`]: the flight recorder — metrics, trajectory digest, time series and FDD
//!   decisions, fed frame by frame with the truth and what the other stages sent. The
//!   in-process simulator and the plant process both use it, so their summaries agree bit for
//!   bit.
//! - [`timeseries`]: the rows of the time series and their CSV.
//!
//! Frames and time are handed in by the caller (`step` advances exactly one frame); the plant
//! reads no clock and does no I/O. All randomness comes from the scenario seed, on separate
//! streams for motor noise and sensor noise so that enabling one does not change the other.

#![forbid(unsafe_code)]

pub mod dynamics;
pub mod recorder;
pub mod timeseries;

use nalgebra::{UnitQuaternion, Vector3};
use octo_model::params::VehicleParams;
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::messages::{Header, StateSample};
use shared_types::scenario::{FaultSpec, SensorNoise};

pub use dynamics::{ActuatorCondition, STATE_LEN};

/// The true state of the vehicle.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlantState {
    /// Position in the world frame (z up), m.
    pub position_m: Vector3<f64>,
    /// Velocity in the world frame, m/s.
    pub velocity_m_s: Vector3<f64>,
    /// Rotation from body to world.
    pub attitude: UnitQuaternion<f64>,
    /// Angular velocity in the body frame (p, q, r), rad/s.
    pub body_rate_rad_s: Vector3<f64>,
    /// Rotor speeds, rad/s, motor 1 first.
    pub rotor_speed_rad_s: [f64; ROTOR_COUNT],
}

impl PlantState {
    /// At rest at `position_m`, level, every rotor spinning at the eight-rotor hover speed.
    pub fn at_rest_in_hover(params: &VehicleParams, position_m: [f64; 3]) -> Self {
        Self {
            position_m: Vector3::from(position_m),
            velocity_m_s: Vector3::zeros(),
            attitude: UnitQuaternion::identity(),
            body_rate_rad_s: Vector3::zeros(),
            rotor_speed_rad_s: [params.hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT],
        }
    }

    /// Packs the state as the integrator's vector: p, v, q (w, i, j, k), ω, rotor speeds.
    pub fn to_array(&self) -> [f64; STATE_LEN] {
        let mut x = [0.0; STATE_LEN];
        x[0..3].copy_from_slice(self.position_m.as_slice());
        x[3..6].copy_from_slice(self.velocity_m_s.as_slice());
        let q = self.attitude.quaternion();
        x[6..10].copy_from_slice(&[q.w, q.i, q.j, q.k]);
        x[10..13].copy_from_slice(self.body_rate_rad_s.as_slice());
        x[13..].copy_from_slice(&self.rotor_speed_rad_s);
        x
    }

    /// Unpacks [`PlantState::to_array`], normalising the quaternion.
    pub fn from_array(x: &[f64; STATE_LEN]) -> Self {
        let q = nalgebra::Quaternion::new(x[6], x[7], x[8], x[9]);
        let mut rotor_speed_rad_s = [0.0; ROTOR_COUNT];
        rotor_speed_rad_s.copy_from_slice(&x[13..]);
        Self {
            position_m: Vector3::new(x[0], x[1], x[2]),
            velocity_m_s: Vector3::new(x[3], x[4], x[5]),
            attitude: UnitQuaternion::from_quaternion(q),
            body_rate_rad_s: Vector3::new(x[10], x[11], x[12]),
            rotor_speed_rad_s,
        }
    }

    /// Euler angles (roll, pitch, yaw), Z-Y-X convention, rad.
    pub fn euler_rad(&self) -> [f64; 3] {
        let (r, p, y) = self.attitude.euler_angles();
        [r, p, y]
    }

    /// Euler angle rates from the body rates, rad/s.
    pub fn euler_rate_rad_s(&self) -> [f64; 3] {
        let [roll, pitch, _] = self.euler_rad();
        let (p, q, r) = (
            self.body_rate_rad_s.x,
            self.body_rate_rad_s.y,
            self.body_rate_rad_s.z,
        );
        let (s, c) = roll.sin_cos();
        let cos_pitch = pitch.cos();
        [
            p + (q * s + r * c) * pitch.tan(),
            q * c - r * s,
            (q * s + r * c) / cos_pitch,
        ]
    }

    /// Angle between body z and world z, rad.
    pub fn tilt_rad(&self) -> f64 {
        let z_body = self.attitude * Vector3::z();
        z_body.z.clamp(-1.0, 1.0).acos()
    }

    /// Angular momentum in the world frame, kg·m²/s.
    pub fn angular_momentum_world(&self, params: &VehicleParams) -> Vector3<f64> {
        let inertia = Vector3::from(params.inertia_kg_m2);
        self.attitude * self.body_rate_rad_s.component_mul(&inertia)
    }

    /// The 12 entries of `final_state` in the summary (position, velocity, Euler angles, body
    /// rates).
    pub fn summary_vector(&self) -> [f64; 12] {
        let e = self.euler_rad();
        [
            self.position_m.x,
            self.position_m.y,
            self.position_m.z,
            self.velocity_m_s.x,
            self.velocity_m_s.y,
            self.velocity_m_s.z,
            e[0],
            e[1],
            e[2],
            self.body_rate_rad_s.x,
            self.body_rate_rad_s.y,
            self.body_rate_rad_s.z,
        ]
    }
}

/// Stream of the seeded generator used for rotor speed noise.
const MOTOR_NOISE_STREAM: u64 = 1;
/// Stream of the seeded generator used for sensor noise.
const SENSOR_NOISE_STREAM: u64 = 2;
/// Most faults a plant can hold (a scenario with more is refused by [`Plant::new`]).
pub const MAX_FAULTS: usize = 64;

/// Why a plant could not be built.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum PlantError {
    /// More than [`MAX_FAULTS`] faults.
    TooManyFaults(usize),
}

impl std::fmt::Display for PlantError {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            PlantError::TooManyFaults(n) => {
                write!(
                    f,
                    "the scenario has {n} faults; the plant holds at most {MAX_FAULTS}"
                )
            }
        }
    }
}

impl std::error::Error for PlantError {}

/// The simulated vehicle. Call [`Plant::measure`] for frame k, then [`Plant::step`] with the
/// motor command of frame k to advance to k+1.
#[derive(Debug, Clone)]
pub struct Plant {
    params: VehicleParams,
    state: [f64; STATE_LEN],
    frame: u64,
    faults: [(u64, FaultSpec); MAX_FAULTS],
    fault_count: usize,
    next_fault: usize,
    condition: ActuatorCondition,
    noise_sigma_rad_s: [f64; ROTOR_COUNT],
    sensors: SensorNoise,
    motor_rng: ChaCha8Rng,
    sensor_rng: ChaCha8Rng,
}

impl Plant {
    /// A plant starting in `initial` at frame 0, with the faults of a scenario.
    pub fn new(
        params: VehicleParams,
        initial: PlantState,
        faults: &[FaultSpec],
        sensors: SensorNoise,
        seed: u64,
    ) -> Result<Self, PlantError> {
        if faults.len() > MAX_FAULTS {
            return Err(PlantError::TooManyFaults(faults.len()));
        }
        let placeholder = FaultSpec {
            t_s: 0.0,
            motor: 1,
            loss: None,
            noise_sigma_rad_s: None,
        };
        let mut table = [(u64::MAX, placeholder); MAX_FAULTS];
        for (slot, f) in table.iter_mut().zip(faults) {
            *slot = (f.start_frame(), *f);
        }
        table[..faults.len()].sort_by_key(|(frame, _)| *frame);
        let mut motor_rng = ChaCha8Rng::seed_from_u64(seed);
        motor_rng.set_stream(MOTOR_NOISE_STREAM);
        let mut sensor_rng = ChaCha8Rng::seed_from_u64(seed);
        sensor_rng.set_stream(SENSOR_NOISE_STREAM);
        Ok(Self {
            params,
            state: initial.to_array(),
            frame: 0,
            faults: table,
            fault_count: faults.len(),
            next_fault: 0,
            condition: ActuatorCondition::healthy(),
            noise_sigma_rad_s: [0.0; ROTOR_COUNT],
            sensors,
            motor_rng,
            sensor_rng,
        })
    }

    /// The plant of a scenario: at rest in hover on the reference's first point (what every
    /// run starts from), with the scenario's faults, sensor noise and seed.
    pub fn for_scenario(scenario: &shared_types::scenario::Scenario) -> Result<Self, PlantError> {
        let params = scenario.vehicle;
        let start = octo_model::trajectory::Trajectory::new(scenario.trajectory)
            .at(0.0)
            .position_m;
        Self::new(
            params,
            PlantState::at_rest_in_hover(&params, start),
            &scenario.faults,
            scenario.sensors,
            scenario.seed,
        )
    }

    /// The frame the plant is at.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// The vehicle parameters.
    pub fn params(&self) -> &VehicleParams {
        &self.params
    }

    /// The true state.
    pub fn state(&self) -> PlantState {
        PlantState::from_array(&self.state)
    }

    /// The raw integrator state (what the trajectory digest hashes).
    pub fn state_array(&self) -> &[f64; STATE_LEN] {
        &self.state
    }

    /// Actuator condition in force during the last step (effectiveness and noise drawn).
    pub fn condition(&self) -> &ActuatorCondition {
        &self.condition
    }

    /// The measurement of the current frame, with sensor noise when configured.
    pub fn measure(&mut self) -> StateSample {
        let s = self.state();
        let mut sample = StateSample {
            header: Header {
                frame: self.frame,
                sim_time_s: self.frame as f64 * FRAME_PERIOD_S,
                origin_stamp_ns: 0,
                publish_stamp_ns: 0,
            },
            position_m: s.position_m.into(),
            velocity_m_s: s.velocity_m_s.into(),
            attitude_rad: s.euler_rad(),
            euler_rate_rad_s: s.euler_rate_rad_s(),
            body_rate_rad_s: s.body_rate_rad_s.into(),
            rotor_speed_rad_s: s.rotor_speed_rad_s,
        };
        if self.sensors.any() {
            let n = self.sensors;
            let rng = &mut self.sensor_rng;
            add_noise(rng, &mut sample.position_m, n.position_sigma_m);
            add_noise(rng, &mut sample.velocity_m_s, n.velocity_sigma_m_s);
            add_noise(rng, &mut sample.attitude_rad, n.attitude_sigma_rad);
            add_noise(rng, &mut sample.euler_rate_rad_s, n.rate_sigma_rad_s);
            add_noise(rng, &mut sample.body_rate_rad_s, n.rate_sigma_rad_s);
            add_noise(
                rng,
                &mut sample.rotor_speed_rad_s,
                n.rotor_speed_sigma_rad_s,
            );
        }
        sample
    }

    /// Changes motor `motor`'s (1..=8) faults from now on: a new effectiveness loss, a new
    /// speed-noise σ, or (`None`, `None`) to clear both. Takes effect with the next step.
    pub fn inject(&mut self, motor: u8, loss: Option<f64>, noise_sigma_rad_s: Option<f64>) {
        let Some(i) = usize::from(motor)
            .checked_sub(1)
            .filter(|i| *i < ROTOR_COUNT)
        else {
            return;
        };
        match (loss, noise_sigma_rad_s) {
            (None, None) => {
                self.condition.effectiveness[i] = 1.0;
                self.noise_sigma_rad_s[i] = 0.0;
            }
            (l, n) => {
                if let Some(l) = l {
                    self.condition.effectiveness[i] = 1.0 - l.clamp(0.0, 1.0);
                }
                if let Some(n) = n {
                    self.noise_sigma_rad_s[i] = n.max(0.0);
                }
            }
        }
    }

    /// The scenario's faults that the next [`Plant::step`] applies (their start frame has come
    /// and they are not applied yet), with their start frames.
    pub fn faults_due(&self) -> &[(u64, FaultSpec)] {
        let pending = &self.faults[self.next_fault..self.fault_count];
        let due = pending
            .iter()
            .take_while(|(start, _)| *start <= self.frame)
            .count();
        &pending[..due]
    }

    /// Applies `rotor_speed_cmd_rad_s` (clamped to the motor limits) over one frame and
    /// advances to the next frame. Faults whose start frame has come are applied first.
    pub fn step(&mut self, rotor_speed_cmd_rad_s: &[f64; ROTOR_COUNT]) {
        while self.next_fault < self.fault_count && self.faults[self.next_fault].0 <= self.frame {
            let f = self.faults[self.next_fault].1;
            let i = usize::from(f.motor - 1);
            if let Some(loss) = f.loss {
                self.condition.effectiveness[i] = 1.0 - loss;
            }
            if let Some(sigma) = f.noise_sigma_rad_s {
                self.noise_sigma_rad_s[i] = sigma;
            }
            self.next_fault += 1;
        }
        for (noise, &sigma) in self
            .condition
            .speed_noise_rad_s
            .iter_mut()
            .zip(&self.noise_sigma_rad_s)
        {
            *noise = if sigma > 0.0 {
                let z: f64 = StandardNormal.sample(&mut self.motor_rng);
                sigma * z
            } else {
                0.0
            };
        }
        let cmd: [f64; ROTOR_COUNT] = std::array::from_fn(|i| {
            rotor_speed_cmd_rad_s[i].clamp(
                self.params.rotor_speed_min_rad_s,
                self.params.rotor_speed_max_rad_s,
            )
        });
        self.state = dynamics::rk4_step(
            &self.params,
            &self.state,
            &cmd,
            &self.condition,
            FRAME_PERIOD_S,
        );
        self.frame += 1;
    }
}

fn add_noise<const N: usize>(rng: &mut ChaCha8Rng, values: &mut [f64; N], sigma: f64) {
    if sigma > 0.0 {
        for v in values.iter_mut() {
            let z: f64 = StandardNormal.sample(rng);
            *v += sigma * z;
        }
    }
}

#[cfg(test)]
mod tests;
