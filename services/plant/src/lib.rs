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
//! - [`world`]: the uncertain world's equations (dispersed rotors, centre-of-mass offset,
//!   coaxial wake, rotor inertia, failure modes, body drag); [`wind`]: steady wind, Dryden
//!   turbulence and gusts; [`sensors`]: latency, noise, bias and bias walk of the measurement.
//!   In the ideal world the plant integrates [`dynamics`] unchanged.
//!
//! Frames and time are handed in by the caller (`step` advances exactly one frame); the plant
//! reads no clock and does no I/O. All randomness comes from the flight seed, on separate
//! streams for motor noise, sensor noise and turbulence so that enabling one does not change
//! the others (`shared_types::flight` lists them).

#![forbid(unsafe_code)]

pub mod dynamics;
pub mod recorder;
pub mod sensors;
pub mod timeseries;
pub mod wind;
pub mod world;

use nalgebra::{UnitQuaternion, Vector3};
use octo_model::params::VehicleParams;
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::flight::{Flight, TURBULENCE_STREAM};
use shared_types::messages::StateSample;
use shared_types::scenario::world::WorldModel;
use shared_types::scenario::{FailureMode, Fault};

pub use dynamics::{ActuatorCondition, RotorMode, STATE_LEN};
use sensors::SensorModel;
use wind::Wind;
use world::PlantWorld;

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

    /// Euler angle rates from the body rates, rad/s ([`euler_rate_of_body_rate`]).
    pub fn euler_rate_rad_s(&self) -> [f64; 3] {
        euler_rate_of_body_rate(self.euler_rad(), self.body_rate_rad_s.into())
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

/// Euler angle rates (roll, pitch, yaw; Z-Y-X) of the body rates `body_rate_rad_s` (p, q, r)
/// at the attitude `euler_rad`, rad/s. Singular at pitch ±90°.
pub fn euler_rate_of_body_rate(euler_rad: [f64; 3], body_rate_rad_s: [f64; 3]) -> [f64; 3] {
    let [roll, pitch, _] = euler_rad;
    let [p, q, r] = body_rate_rad_s;
    let (s, c) = roll.sin_cos();
    let cos_pitch = pitch.cos();
    [
        p + (q * s + r * c) * pitch.tan(),
        q * c - r * s,
        (q * s + r * c) / cos_pitch,
    ]
}

/// Stream of the seeded generator used for rotor speed noise.
const MOTOR_NOISE_STREAM: u64 = 1;
/// Stream of the seeded generator used for sensor noise.
const SENSOR_NOISE_STREAM: u64 = 2;
/// Most faults a plant can hold (a scenario with more is refused by [`Plant::new`]).
pub const MAX_FAULTS: usize = shared_types::scenario::bounds::faults::COUNT.hi as usize;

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
    /// The real vehicle (the drawn one; the nominal one in an ideal world).
    params: VehicleParams,
    world: PlantWorld,
    state: [f64; STATE_LEN],
    frame: u64,
    faults: [(u64, Fault); MAX_FAULTS],
    fault_count: usize,
    next_fault: usize,
    condition: ActuatorCondition,
    noise_sigma_rad_s: [f64; ROTOR_COUNT],
    sensors: SensorModel,
    wind: Wind,
    air_velocity_m_s: Vector3<f64>,
    motor_rng: ChaCha8Rng,
    turbulence_rng: ChaCha8Rng,
    /// Each motor's torque at the start of the last step, N·m.
    motor_torque_n_m: [f64; ROTOR_COUNT],
    torque_limited_mask: u8,
    /// Resolution of the rotor-speed telemetry, rad/s (0: exact).
    speed_quantum_rad_s: f64,
}

fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

impl Plant {
    /// A plant of the nominal vehicle `params` in the ideal world (no wind, perfect sensors),
    /// starting in `initial` at frame 0, with `faults`.
    pub fn new(
        params: VehicleParams,
        initial: PlantState,
        faults: &[Fault],
        seed: u64,
    ) -> Result<Self, PlantError> {
        let world = PlantWorld::nominal(&params);
        let sensors = SensorModel::new(
            WorldModel::IDEAL.sensors,
            [0.0; 3],
            [0.0; 3],
            stream(seed, SENSOR_NOISE_STREAM),
        );
        Self::build(params, world, sensors, Wind::calm(), initial, faults, seed)
    }

    fn build(
        params: VehicleParams,
        world: PlantWorld,
        sensors: SensorModel,
        wind: Wind,
        initial: PlantState,
        faults: &[Fault],
        seed: u64,
    ) -> Result<Self, PlantError> {
        if faults.len() > MAX_FAULTS {
            return Err(PlantError::TooManyFaults(faults.len()));
        }
        let mut table = [(u64::MAX, Fault::loss(0.0, 1, 0.0)); MAX_FAULTS];
        for (slot, f) in table.iter_mut().zip(faults) {
            *slot = (f.start_frame(), *f);
        }
        table[..faults.len()].sort_by_key(|(frame, _)| *frame);
        Ok(Self {
            params,
            world,
            state: initial.to_array(),
            frame: 0,
            faults: table,
            fault_count: faults.len(),
            next_fault: 0,
            condition: ActuatorCondition::healthy(),
            noise_sigma_rad_s: [0.0; ROTOR_COUNT],
            sensors,
            wind,
            air_velocity_m_s: Vector3::zeros(),
            motor_rng: stream(seed, MOTOR_NOISE_STREAM),
            turbulence_rng: stream(seed, TURBULENCE_STREAM),
            motor_torque_n_m: [0.0; ROTOR_COUNT],
            torque_limited_mask: 0,
            speed_quantum_rad_s: 0.0,
        })
    }

    /// The plant of a flight: the drawn vehicle and world, at rest in hover on the reference's
    /// first point (what every run starts from), with the flight's faults and seed.
    pub fn for_flight(flight: &Flight) -> Result<Self, PlantError> {
        let scenario = &flight.scenario;
        let params = flight.world.vehicle;
        let start = octo_model::trajectory::Trajectory::new(scenario.trajectory)
            .at(0.0)
            .position_m;
        let w = &flight.world;
        let sensors = SensorModel::new(
            w.model.sensors,
            w.attitude_bias_rad,
            w.rate_bias_rad_s,
            stream(flight.seed, SENSOR_NOISE_STREAM),
        );
        let wind = world::wind_of(w);
        let mut plant = Self::build(
            params,
            PlantWorld::drawn(w, &scenario.vehicle),
            sensors,
            wind,
            PlantState::at_rest_in_hover(&params, start),
            &flight.faults,
            flight.seed,
        )?;
        plant.speed_quantum_rad_s = w.model.rotor.speed_telemetry_quantum_rad_s;
        Ok(plant)
    }

    /// The plant of a scenario flown with its own seed ([`Flight::of`]).
    pub fn for_scenario(scenario: &shared_types::scenario::Scenario) -> Result<Self, PlantError> {
        Self::for_flight(&Flight::of(scenario))
    }

    /// True when the vehicle has crashed: the crash rule of `shared_types::metrics`, over a
    /// ground that holds the vehicle up or one that does not ([`GroundContact::crashed`]).
    pub fn crashed(&self) -> bool {
        let s = self.state();
        self.world
            .ground()
            .crashed(&s.position_m, &s.velocity_m_s, &s.attitude, s.tilt_rad())
    }

    /// True when some foot of the gear is on the ground (never in a world without contact).
    pub fn on_ground(&self) -> bool {
        let ground = self.world.ground();
        if !ground.contact {
            return false;
        }
        let s = self.state();
        ground.touching(&s.position_m, &s.attitude)
    }

    /// The frame the plant is at.
    pub fn frame(&self) -> u64 {
        self.frame
    }

    /// The real vehicle's parameters.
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

    /// The air's velocity during the last step (steady wind, turbulence, gusts), world, m/s.
    pub fn air_velocity_m_s(&self) -> Vector3<f64> {
        self.air_velocity_m_s
    }

    /// Each motor's torque at the start of the last step, N·m (signed: positive drives the
    /// rotor; without rotor inertia, its drag torque).
    pub fn motor_torque_n_m(&self) -> &[f64; ROTOR_COUNT] {
        &self.motor_torque_n_m
    }

    /// Whether some driven motor's torque was at its limit at the start of the last step
    /// (its ESC asked for more than the motor can give).
    pub fn motor_torque_limited(&self) -> bool {
        self.torque_limited_mask != 0
    }

    /// The measurement of the current frame, as the flight's sensors give it (the rotor
    /// speeds rounded to the ESC telemetry's resolution).
    pub fn measure(&mut self) -> StateSample {
        let mut sample = self.sensors.measure(self.frame, &self.state);
        let q = self.speed_quantum_rad_s;
        if q > 0.0 {
            for w in &mut sample.rotor_speed_rad_s {
                *w = (*w / q).round() * q;
            }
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
    pub fn faults_due(&self) -> &[(u64, Fault)] {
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
            match f.mode {
                FailureMode::Effectiveness => {
                    if let Some(loss) = f.loss {
                        self.condition.effectiveness[i] = 1.0 - loss;
                    }
                }
                FailureMode::PropLoss => {
                    self.condition.effectiveness[i] = 0.0;
                    self.condition.mode[i] = RotorMode::PropLost;
                }
                FailureMode::MotorStop => self.condition.mode[i] = RotorMode::Stopped,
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
        let t_s = self.frame as f64 * FRAME_PERIOD_S;
        self.condition.speed_max_scale = self.world.speed_max_scale(t_s);
        let scale = self.condition.speed_max_scale;
        let cmd: [f64; ROTOR_COUNT] = std::array::from_fn(|i| {
            rotor_speed_cmd_rad_s[i].clamp(
                self.params.rotor_speed_min_rad_s,
                self.world.speed_max_rad_s(i) * scale,
            )
        });
        let mut rotors = [0.0; ROTOR_COUNT];
        rotors.copy_from_slice(&self.state[13..]);
        let loads = self
            .world
            .rotor_loads(&self.params, &rotors, &cmd, &self.condition);
        self.motor_torque_n_m = loads.motor_torque_n_m;
        self.torque_limited_mask = loads.torque_limited_mask;
        self.state = if self.world.nominal && self.condition.all_driven() {
            dynamics::rk4_step(
                &self.params,
                &self.state,
                &cmd,
                &self.condition,
                FRAME_PERIOD_S,
            )
        } else {
            let velocity = Vector3::new(self.state[3], self.state[4], self.state[5]);
            self.air_velocity_m_s = self.wind.air_velocity_m_s(
                t_s,
                self.state[2],
                velocity,
                FRAME_PERIOD_S,
                &mut self.turbulence_rng,
            );
            self.world.rk4_step(
                &self.params,
                &self.state,
                &cmd,
                &self.condition,
                &self.air_velocity_m_s,
                FRAME_PERIOD_S,
            )
        };
        self.frame += 1;
    }
}

#[cfg(test)]
mod tests;
