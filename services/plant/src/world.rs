//! The plant's side of the uncertain world (`docs/world.md`): the equations of motion of
//! [`crate::dynamics`] extended by per-rotor coefficients and motors, a centre-of-mass offset,
//! the coaxial wake, rotor inertia (gyroscopic torque and the motors' reaction), the failure
//! modes, rotor drag and body drag in moving air:
//!
//! ```text
//! v̇ = R(q)·(0, 0, T)/m − (0, 0, g) + (F_drag + R(q)·Σ Hᵢ)/m
//! ω̇ = I⁻¹ (τ − ω × (Iω + Σ hᵢ))                        hᵢ = −sᵢ·J·Ωᵢ·ẑ, sᵢ = yaw torque sign
//! τ  = Σ rᵢ × (0, 0, Tᵢ) + Σ rᵢ × Hᵢ + Σ sᵢ·Q_m,i·ẑ      rᵢ: hub i from the centre of mass
//! Hᵢ = −k·ηᵢ·Ωᵢ·(v_rel,i)ₓᵧ                             v_rel,i = Rᵀ(v − v_air) + ω × rᵢ
//! F_ground = Σ_feet (−μN·v̂_xy, N),  N = max(0, −k·z_f − c·ż_f)  (feet below z = 0)
//! lower rotor: T ×= 1 − min(k_T·ρ, 2k_T), Q ×= 1 − min(k_Q·ρ, 2k_Q),  ρ = √(T_upper/T_lower)
//! J·Ω̇ᵢ = Q_m,i − Q_aero,i     Q_m,i = sat(Q_aero,i + (J/τᵢ)(Ωᵢ,cmd − Ωᵢ))  (driven)
//!        Q_m,i = 0 (motor stopped)
//! Ω̇ᵢ = (Ω_max,i − Ωᵢ)/τ_up,i (propeller lost; the bare motor's inertia is neglected)
//! ```
//!
//! The ESC's speed loop has the gain J/τᵢ and feeds its load forward (as its integral would
//! settle to), so unsaturated it is exactly the first-order lag of [`crate::dynamics`] with the
//! rotor's time constants; saturated, the rotor accelerates at (Q_max − Q_aero)/J. The body
//! feels the motor torque Q_m (the drag torque plus the reaction J·Ω̇). Without rotor inertia
//! the rotor follows the lag and the motor torque is its drag torque.
//!
//! Coaxial pairs are (1, 2), (3, 4), (5, 6), (7, 8): the odd motor is the upper rotor, the even
//! one works in its wake.

use nalgebra::{Quaternion, UnitQuaternion, Vector3};
use octo_model::ROTOR_COUNT;
use octo_model::params::{ROTORS, VehicleParams};
use shared_types::flight::{DrawnRotor, DrawnWorld};
use shared_types::scenario::world::Ground;

use crate::dynamics::{ActuatorCondition, RotorMode, STATE_LEN};
use crate::wind::{Gust, Wind, body_drag_n};

/// What the rotors do at one state: each rotor's thrust (N), aerodynamic torque magnitude
/// (N·m), acceleration (rad/s²) and motor torque (N·m, signed: positive drives the rotor), and
/// which driven motors sit at their torque limit (bit i: rotor i + 1).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RotorLoads {
    pub thrust_n: [f64; ROTOR_COUNT],
    pub aero_torque_n_m: [f64; ROTOR_COUNT],
    pub accel_rad_s2: [f64; ROTOR_COUNT],
    pub motor_torque_n_m: [f64; ROTOR_COUNT],
    pub torque_limited_mask: u8,
}

/// The drawn world as the integrator uses it.
#[derive(Debug, Clone)]
pub struct PlantWorld {
    /// True when the plant is exactly the nominal vehicle: the paper's equations
    /// ([`crate::dynamics::derivative`]) are integrated unchanged.
    pub nominal: bool,
    rotors: [DrawnRotor; ROTOR_COUNT],
    com_offset_m: [f64; 2],
    lower_loss_at_hover: f64,
    lower_torque_loss_at_hover: f64,
    rotor_inertia_kg_m2: f64,
    active_braking: bool,
    /// k of the rotor drag Hᵢ = −k·ηᵢ·Ωᵢ·v: N per (m/s of airspeed · rad/s of rotor speed).
    rotor_drag_n_s2_m_rad: f64,
    hub_height_m: [f64; 2],
    battery_sag_frac: f64,
    battery_pack_s: f64,
    cda_m2: [f64; 3],
    air_density_kg_m3: f64,
    ground: GroundContact,
}

/// Below this foot speed across the ground, N, Coulomb friction is regularised to a viscous
/// one (a foot at rest does not chatter between the friction's two signs), m/s.
pub const FRICTION_SLIP_M_S: f64 = 0.05;

/// The ground as the integrator uses it: four feet, each a spring and damper pushing up and
/// Coulomb friction across the plane z = 0 (the feet are taken at the centre of mass's
/// height, so the vehicle rests at z = 0, where the references start).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct GroundContact {
    /// False: nothing holds the vehicle up.
    pub contact: bool,
    /// Each foot's stiffness, N/m.
    pub stiffness_n_m: f64,
    /// Each foot's damping, N·s/m.
    pub damping_n_s_m: f64,
    pub friction_coefficient: f64,
    /// The feet, body frame, m.
    pub feet_m: [Vector3<f64>; 4],
    pub touchdown_speed_max_m_s: f64,
    /// Largest tilt on the ground, rad.
    pub strike_tilt_rad: f64,
}

impl GroundContact {
    /// No contact.
    pub fn none() -> Self {
        Self {
            contact: false,
            stiffness_n_m: 0.0,
            damping_n_s_m: 0.0,
            friction_coefficient: 0.0,
            feet_m: [Vector3::zeros(); 4],
            touchdown_speed_max_m_s: f64::INFINITY,
            strike_tilt_rad: std::f64::consts::PI,
        }
    }

    /// The gear of `ground` under a vehicle of `mass_kg`: each of the four feet carries a
    /// quarter of the weight at the static deflection, and the vertical mode has the damping
    /// ratio asked for.
    pub fn of(ground: &Ground, mass_kg: f64, gravity_m_s2: f64) -> Self {
        if !ground.contact {
            return Self::none();
        }
        let quarter_kg = mass_kg / 4.0;
        let stiffness_n_m = quarter_kg * gravity_m_s2 / ground.static_deflection_m;
        let damping_n_s_m = 2.0 * ground.damping_ratio * (stiffness_n_m * quarter_kg).sqrt();
        let r = ground.foot_radius_m;
        let feet_m = std::array::from_fn(|k| {
            let a = std::f64::consts::FRAC_PI_4 + k as f64 * std::f64::consts::FRAC_PI_2;
            Vector3::new(r * a.cos(), r * a.sin(), 0.0)
        });
        Self {
            contact: true,
            stiffness_n_m,
            damping_n_s_m,
            friction_coefficient: ground.friction_coefficient,
            feet_m,
            touchdown_speed_max_m_s: ground.touchdown_speed_max_m_s,
            strike_tilt_rad: ground.strike_tilt_rad,
        }
    }

    /// The ground's force (world frame, N) and its torque about the centre of mass (body
    /// frame, N·m) on a vehicle at `position_m` moving at `velocity_m_s` (world), with
    /// attitude `q` and body rates `omega`.
    pub fn wrench(
        &self,
        position_m: &Vector3<f64>,
        velocity_m_s: &Vector3<f64>,
        q: &UnitQuaternion<f64>,
        omega: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        if !self.contact {
            return (force, torque);
        }
        for foot in &self.feet_m {
            let height = position_m.z + q.transform_vector(foot).z;
            if height >= 0.0 {
                continue;
            }
            let v = velocity_m_s + q.transform_vector(&omega.cross(foot));
            let normal = (-self.stiffness_n_m * height - self.damping_n_s_m * v.z).max(0.0);
            let slip = v.x.hypot(v.y);
            let friction = self.friction_coefficient * normal / slip.max(FRICTION_SLIP_M_S);
            let f = Vector3::new(-friction * v.x, -friction * v.y, normal);
            force += f;
            torque += foot.cross(&q.inverse_transform_vector(&f));
        }
        (force, torque)
    }

    /// The crash rule of `shared_types::metrics` over this ground: where it holds the vehicle
    /// up, a tilt past 90° in the air, or a touch faster than `touchdown_speed_max_m_s` or
    /// tilted past `strike_tilt_rad`; where it holds nothing up, the rule without a ground
    /// (a tilt past 60°). Both: depth below the plane, a state no longer finite.
    pub fn crashed(
        &self,
        position_m: &Vector3<f64>,
        velocity_m_s: &Vector3<f64>,
        q: &UnitQuaternion<f64>,
        tilt_rad: f64,
    ) -> bool {
        use shared_types::metrics::{self, GroundContact as Contact};
        let z = position_m.z;
        if !self.contact {
            return metrics::is_crashed(z, tilt_rad);
        }
        let contact = if self.touching(position_m, q) {
            Contact::Touching {
                sink_m_s: -velocity_m_s.z,
            }
        } else {
            Contact::InAir
        };
        metrics::is_crashed_over_ground(
            z,
            tilt_rad,
            contact,
            self.touchdown_speed_max_m_s,
            self.strike_tilt_rad,
        )
    }

    /// True when the ground holds the vehicle up and some foot is on (or in) it (a foot
    /// exactly on the plane, as at the start of a flight on its gear, counts).
    pub fn touching(&self, position_m: &Vector3<f64>, q: &UnitQuaternion<f64>) -> bool {
        self.contact
            && self
                .feet_m
                .iter()
                .any(|f| position_m.z + q.transform_vector(f).z <= 0.0)
    }
}

impl PlantWorld {
    /// The nominal world of `params`: nothing departs from the paper's model.
    pub fn nominal(params: &VehicleParams) -> Self {
        Self {
            nominal: true,
            rotors: [DrawnRotor {
                thrust_scale: 1.0,
                drag_scale: 1.0,
                time_constant_up_s: params.motor_time_constant_up_s,
                time_constant_down_s: params.motor_time_constant_down_s,
                speed_max_rad_s: params.rotor_speed_max_rad_s,
                torque_max_n_m: 0.0,
            }; ROTOR_COUNT],
            com_offset_m: [0.0; 2],
            lower_loss_at_hover: 0.0,
            lower_torque_loss_at_hover: 0.0,
            rotor_inertia_kg_m2: 0.0,
            active_braking: true,
            rotor_drag_n_s2_m_rad: 0.0,
            hub_height_m: [0.0; 2],
            battery_sag_frac: 0.0,
            battery_pack_s: 1.0,
            cda_m2: [0.0; 3],
            air_density_kg_m3: 1.225,
            ground: GroundContact::none(),
        }
    }

    /// The world of a drawn flight around the `nominal` vehicle.
    pub fn drawn(world: &DrawnWorld, nominal: &VehicleParams) -> Self {
        let m = &world.model;
        Self {
            nominal: m.is_nominal_plant(),
            rotors: world.rotors,
            com_offset_m: world.com_offset_m,
            lower_loss_at_hover: m.coaxial.lower_loss_at_hover,
            lower_torque_loss_at_hover: m.coaxial.lower_torque_loss_at_hover,
            rotor_inertia_kg_m2: m.rotor.inertia_kg_m2,
            active_braking: m.rotor.esc_active_braking,
            rotor_drag_n_s2_m_rad: m.aero.rotor_drag_hover_1_s * nominal.mass_kg
                / (ROTOR_COUNT as f64 * nominal.hover_rotor_speed_rad_s(ROTOR_COUNT)),
            hub_height_m: [m.aero.upper_hub_height_m, m.aero.lower_hub_height_m],
            battery_sag_frac: m.rotor.battery_sag_frac,
            battery_pack_s: m.rotor.battery_pack_s,
            cda_m2: [
                m.drag.cda_horizontal_m2,
                m.drag.cda_horizontal_m2,
                m.drag.cda_vertical_m2,
            ],
            air_density_kg_m3: m.drag.air_density_kg_m3,
            ground: GroundContact::of(&m.ground, world.vehicle.mass_kg, world.vehicle.gravity_m_s2),
        }
    }

    /// The ground the vehicle stands on.
    pub fn ground(&self) -> &GroundContact {
        &self.ground
    }

    /// Highest speed rotor `i` reaches with a full battery, rad/s.
    pub fn speed_max_rad_s(&self, i: usize) -> f64 {
        self.rotors[i].speed_max_rad_s
    }

    /// The share of each rotor's full maximum speed its battery still gives at `t_s`: the
    /// pack's sag, linear over its flight time, then held (1 with no sag).
    pub fn speed_max_scale(&self, t_s: f64) -> f64 {
        1.0 - self.battery_sag_frac * (t_s / self.battery_pack_s).clamp(0.0, 1.0)
    }

    /// True when the rotors have inertia (the reaction and gyroscopic torques act).
    pub fn has_rotor_inertia(&self) -> bool {
        self.rotor_inertia_kg_m2 > 0.0
    }

    /// Thrust (N) and drag torque magnitude (N·m) of each rotor at its speed, after
    /// effectiveness, the failure mode, the rotor's own coefficients and the coaxial wake.
    pub fn rotor_forces(
        &self,
        params: &VehicleParams,
        rotor_speed_rad_s: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
    ) -> [(f64, f64); ROTOR_COUNT] {
        let mut out = [(0.0, 0.0); ROTOR_COUNT];
        for (i, o) in out.iter_mut().enumerate() {
            let speed = (rotor_speed_rad_s[i] + condition.speed_noise_rad_s[i]).max(0.0);
            let eta = match condition.mode[i] {
                RotorMode::PropLost => 0.0,
                RotorMode::Driven | RotorMode::Stopped => condition.effectiveness[i],
            };
            let sq = eta * speed * speed;
            let r = &self.rotors[i];
            *o = (
                r.thrust_scale * params.thrust_coefficient_n_s2_rad2 * sq,
                r.drag_scale * params.drag_coefficient_n_m_s2_rad2 * sq,
            );
        }
        if self.lower_loss_at_hover > 0.0 || self.lower_torque_loss_at_hover > 0.0 {
            for lower in (1..ROTOR_COUNT).step_by(2) {
                let ratio = wake_inflow_ratio(out[lower - 1].0, out[lower].0);
                let (kt, kq) = (self.lower_loss_at_hover, self.lower_torque_loss_at_hover);
                out[lower].0 *= 1.0 - (kt * ratio).min(2.0 * kt);
                out[lower].1 *= 1.0 - (kq * ratio).min(2.0 * kq);
            }
        }
        out
    }

    /// The rotors' thrust, aerodynamic torque, acceleration and motor torque at rotor speeds
    /// `rotors` under commands `cmd` (see the module doc).
    pub fn rotor_loads(
        &self,
        params: &VehicleParams,
        rotors: &[f64; ROTOR_COUNT],
        cmd: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
    ) -> RotorLoads {
        let forces = self.rotor_forces(params, rotors, condition);
        let j = self.rotor_inertia_kg_m2;
        let mut loads = RotorLoads {
            thrust_n: forces.map(|f| f.0),
            aero_torque_n_m: forces.map(|f| f.1),
            accel_rad_s2: [0.0; ROTOR_COUNT],
            motor_torque_n_m: [0.0; ROTOR_COUNT],
            torque_limited_mask: 0,
        };
        for i in 0..ROTOR_COUNT {
            let r = &self.rotors[i];
            let speed = rotors[i];
            // The aerodynamic torque opposes the rotor's spin.
            let q_aero = forces[i].1 * speed.signum();
            let (accel, q_motor) = match condition.mode[i] {
                RotorMode::Driven => {
                    let tau = if cmd[i] > speed {
                        r.time_constant_up_s
                    } else {
                        r.time_constant_down_s
                    };
                    if j > 0.0 {
                        let mut q = q_aero + j * (cmd[i] - speed) / tau;
                        if r.torque_max_n_m > 0.0 {
                            let low = if self.active_braking {
                                -r.torque_max_n_m
                            } else {
                                0.0
                            };
                            let clamped = q.clamp(low, r.torque_max_n_m);
                            if clamped != q {
                                loads.torque_limited_mask |= 1 << i;
                            }
                            q = clamped;
                        }
                        ((q - q_aero) / j, q)
                    } else {
                        ((cmd[i] - speed) / tau, q_aero)
                    }
                }
                RotorMode::PropLost => (
                    (r.speed_max_rad_s * condition.speed_max_scale - speed) / r.time_constant_up_s,
                    0.0,
                ),
                RotorMode::Stopped => {
                    if j > 0.0 {
                        (-q_aero / j, 0.0)
                    } else {
                        (-speed / r.time_constant_down_s, 0.0)
                    }
                }
            };
            loads.accel_rad_s2[i] = accel;
            loads.motor_torque_n_m[i] = q_motor;
        }
        loads
    }

    /// Total thrust along body z (N) and body torque about the centre of mass (N·m) of the
    /// rotors' thrusts and aerodynamic torques.
    pub fn wrench(
        &self,
        params: &VehicleParams,
        rotor_speed_rad_s: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
    ) -> (f64, Vector3<f64>) {
        let forces = self.rotor_forces(params, rotor_speed_rad_s, condition);
        self.thrust_wrench(params, &forces.map(|f| f.0), &forces.map(|f| f.1))
    }

    /// [`PlantWorld::wrench`] of given thrusts and yaw torques (N·m, along each rotor's
    /// reaction on the body).
    fn thrust_wrench(
        &self,
        params: &VehicleParams,
        thrust_n: &[f64; ROTOR_COUNT],
        yaw_torque_n_m: &[f64; ROTOR_COUNT],
    ) -> (f64, Vector3<f64>) {
        let [dx, dy] = self.com_offset_m;
        let mut thrust = 0.0;
        let mut torque = Vector3::zeros();
        for i in 0..ROTOR_COUNT {
            // rotor_wrench's lever arms (y·f, −x·f), taken about the shifted centre of mass.
            let [x, y] = params.rotor_position_m(i);
            let f = thrust_n[i];
            thrust += f;
            torque.x += (y - dy) * f;
            torque.y += -(x - dx) * f;
            torque.z += ROTORS[i].spin.yaw_torque_sign() * yaw_torque_n_m[i];
        }
        (thrust, torque)
    }

    /// Hub of rotor `i` relative to the centre of mass, body frame, m.
    fn hub_m(&self, params: &VehicleParams, i: usize) -> Vector3<f64> {
        let [x, y] = params.rotor_position_m(i);
        let [dx, dy] = self.com_offset_m;
        Vector3::new(x - dx, y - dy, self.hub_height_m[i % 2])
    }

    /// The rotors' drag (H-force): body-frame force (N) and its torque about the centre of
    /// mass (N·m), for the air's velocity relative to the vehicle's centre of mass
    /// `v_rel_body_m_s` (body frame) and body rates `omega`.
    pub fn rotor_drag(
        &self,
        params: &VehicleParams,
        rotors: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
        v_rel_body_m_s: &Vector3<f64>,
        omega: &Vector3<f64>,
    ) -> (Vector3<f64>, Vector3<f64>) {
        let mut force = Vector3::zeros();
        let mut torque = Vector3::zeros();
        if self.rotor_drag_n_s2_m_rad == 0.0 {
            return (force, torque);
        }
        for (i, &speed) in rotors.iter().enumerate() {
            let eta = match condition.mode[i] {
                RotorMode::PropLost => continue,
                RotorMode::Driven | RotorMode::Stopped => condition.effectiveness[i],
            };
            let hub = self.hub_m(params, i);
            let v = v_rel_body_m_s + omega.cross(&hub);
            let k = self.rotor_drag_n_s2_m_rad * eta * speed.max(0.0);
            let h = Vector3::new(-k * v.x, -k * v.y, 0.0);
            force += h;
            torque += hub.cross(&h);
        }
        (force, torque)
    }

    /// Time derivative of the packed state under rotor commands `cmd` (already clamped to
    /// each rotor's limits), in air moving at `air_velocity_m_s` (world).
    pub fn derivative(
        &self,
        params: &VehicleParams,
        x: &[f64; STATE_LEN],
        cmd: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
        air_velocity_m_s: &Vector3<f64>,
    ) -> [f64; STATE_LEN] {
        let mut dx = [0.0; STATE_LEN];
        let q = UnitQuaternion::from_quaternion(Quaternion::new(x[6], x[7], x[8], x[9]));
        let omega = Vector3::new(x[10], x[11], x[12]);
        let velocity = Vector3::new(x[3], x[4], x[5]);
        let mut rotors = [0.0; ROTOR_COUNT];
        rotors.copy_from_slice(&x[13..]);

        let loads = self.rotor_loads(params, &rotors, cmd, condition);
        let (thrust, mut torque) = if self.rotor_inertia_kg_m2 > 0.0 {
            // The body feels each motor's torque (its drag torque plus the reaction of its
            // acceleration) and the rotors' gyroscopic torque; a lost propeller takes its
            // inertia away (its bare motor gives no torque).
            let (thrust, torque) =
                self.thrust_wrench(params, &loads.thrust_n, &loads.motor_torque_n_m);
            let mut h_z = 0.0;
            for i in 0..ROTOR_COUNT {
                if condition.mode[i] == RotorMode::PropLost {
                    continue;
                }
                h_z += -ROTORS[i].spin.yaw_torque_sign() * self.rotor_inertia_kg_m2 * rotors[i];
            }
            (thrust, torque - omega.cross(&Vector3::new(0.0, 0.0, h_z)))
        } else {
            self.thrust_wrench(params, &loads.thrust_n, &loads.aero_torque_n_m)
        };
        let rotor_accel = loads.accel_rad_s2;

        let mut accel = q * Vector3::new(0.0, 0.0, thrust / params.mass_kg)
            - Vector3::new(0.0, 0.0, params.gravity_m_s2);
        let v_rel = velocity - air_velocity_m_s;
        if self.cda_m2.iter().any(|&c| c > 0.0) {
            accel += body_drag_n(v_rel, &q, self.cda_m2, self.air_density_kg_m3) / params.mass_kg;
        }
        if self.rotor_drag_n_s2_m_rad > 0.0 {
            let v_body = q.inverse_transform_vector(&v_rel);
            let (force, moment) = self.rotor_drag(params, &rotors, condition, &v_body, &omega);
            accel += q.transform_vector(&force) / params.mass_kg;
            torque += moment;
        }
        if self.ground.contact {
            let position = Vector3::new(x[0], x[1], x[2]);
            let (force, moment) = self.ground.wrench(&position, &velocity, &q, &omega);
            accel += force / params.mass_kg;
            torque += moment;
        }
        let inertia = Vector3::from(params.inertia_kg_m2);
        let omega_dot =
            (torque - omega.cross(&omega.component_mul(&inertia))).component_div(&inertia);
        let q_dot = q.quaternion() * Quaternion::from_parts(0.0, omega) * 0.5;

        dx[0..3].copy_from_slice(&x[3..6]);
        dx[3..6].copy_from_slice(accel.as_slice());
        dx[6..10].copy_from_slice(&[q_dot.w, q_dot.i, q_dot.j, q_dot.k]);
        dx[10..13].copy_from_slice(omega_dot.as_slice());
        dx[13..].copy_from_slice(&rotor_accel);
        dx
    }

    /// One RK4 step of `dt_s` (inputs and air held over the step), quaternion renormalised.
    pub fn rk4_step(
        &self,
        params: &VehicleParams,
        x: &[f64; STATE_LEN],
        cmd: &[f64; ROTOR_COUNT],
        condition: &ActuatorCondition,
        air_velocity_m_s: &Vector3<f64>,
        dt_s: f64,
    ) -> [f64; STATE_LEN] {
        let f = |s: &[f64; STATE_LEN]| self.derivative(params, s, cmd, condition, air_velocity_m_s);
        crate::dynamics::rk4_with(x, dt_s, f)
    }
}

/// The lower rotor's wake inflow ratio ρ = √(T_upper/T_lower): the upper wake's induced
/// velocity over the lower rotor's own (momentum theory, v ∝ √T), Ω_upper/Ω_lower for two
/// equal rotors; 0 when the upper rotor gives no thrust, and 0 when the lower gives none (no
/// thrust to lose).
pub fn wake_inflow_ratio(upper_thrust_n: f64, lower_thrust_n: f64) -> f64 {
    if upper_thrust_n <= 0.0 || lower_thrust_n <= 0.0 {
        0.0
    } else {
        (upper_thrust_n / lower_thrust_n).sqrt()
    }
}

/// The Dryden intensity W20 of a drawn world, m/s: its steady wind (floored at the calm-air
/// value) when the turbulence follows the wind, the fixed setting otherwise.
pub fn turbulence_w20_m_s(world: &DrawnWorld) -> f64 {
    let w = &world.model.wind;
    if w.turbulence_from_wind {
        let [x, y, _] = world.steady_wind_m_s;
        x.hypot(y).max(w.turbulence_w20_min_m_s)
    } else {
        w.turbulence_w20_m_s
    }
}

/// The air of a drawn world: its steady wind, turbulence and gusts.
pub fn wind_of(world: &DrawnWorld) -> Wind {
    let [x, y, _] = world.steady_wind_m_s;
    let speed_m_s = x.hypot(y);
    // `blowing_from` moves the air towards −(sin, cos) of the bearing it comes from.
    let from_rad = if speed_m_s > 0.0 { (-x).atan2(-y) } else { 0.0 };
    let mut wind = Wind::new(speed_m_s, from_rad, turbulence_w20_m_s(world));
    for g in &world.gusts {
        // The draw holds at most as many gusts as the wind does (both MAX_GUSTS).
        let _ = wind.add_gust(Gust::new(
            g.start_s,
            g.duration_s,
            Vector3::from(g.peak_m_s),
        ));
    }
    wind
}
