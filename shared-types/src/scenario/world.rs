//! The world the plant flies in (`[world]`): how far the real vehicle departs from the nominal
//! one the stages know, the coaxial wake, the rotors and their motors (inertia, torque limit,
//! battery sag, telemetry), rotor drag and the wind, the ground, and what the sensors hand the
//! stages. Every value has a profile default (`ideal`: everything off, the
//! paper's exact world; `realistic`: `docs/world.md`), and every key can be overridden.
//!
//! Only the plant sees the world. The stages get the nominal vehicle (`[vehicle]`) and never
//! the world, the faults or the seed.

use serde::{Deserialize, Serialize};

use super::FieldError;
use super::bounds::{Bound, check, check_int};

/// Which defaults the world starts from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Profile {
    /// Everything off: the plant is exactly the nominal vehicle, no wind, perfect sensors.
    #[default]
    Ideal,
    /// The values of `docs/world.md`, with their sources.
    Realistic,
}

impl Profile {
    /// `ideal` or `realistic`.
    pub fn name(self) -> &'static str {
        match self {
            Profile::Ideal => "ideal",
            Profile::Realistic => "realistic",
        }
    }
}

/// Declares a section's resolved values (`$name`) and its file form (`$file`, every field
/// optional, `deny_unknown_fields`), with `apply` to lay the file's values over a profile's.
macro_rules! section {
    ($(#[$doc:meta])* $name:ident / $file:ident { $($(#[$fdoc:meta])* $field:ident : $ty:ty),* $(,)? }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
        #[serde(deny_unknown_fields)]
        pub struct $name { $($(#[$fdoc])* pub $field: $ty,)* }

        #[doc = concat!("The file form of [`", stringify!($name), "`]: what the scenario overrides.")]
        #[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
        #[serde(default, deny_unknown_fields)]
        pub struct $file {
            $(#[serde(skip_serializing_if = "Option::is_none")] pub $field: Option<$ty>,)*
        }

        impl $file {
            /// `base` with every value this section sets.
            pub fn apply(&self, mut base: $name) -> $name {
                $(if let Some(v) = self.$field { base.$field = v; })*
                base
            }
        }
    };
}

section! {
    /// How far each flight's vehicle departs from the nominal one: every value is drawn
    /// uniformly in ±fraction of its nominal value, once per flight.
    Dispersion / DispersionFile {
        /// Mass, ± fraction.
        mass_frac: f64,
        /// Each principal moment of inertia, independently, ± fraction.
        inertia_frac: f64,
        /// Each rotor's thrust coefficient Kf, ± fraction.
        thrust_coefficient_frac: f64,
        /// Each rotor's drag-torque coefficient Kt, ± fraction.
        drag_coefficient_frac: f64,
        /// Each rotor's motor time constants (rising and falling, independently), ± fraction.
        motor_time_constant_frac: f64,
        /// Each rotor's maximum speed, ± fraction.
        rotor_speed_max_frac: f64,
        /// Centre-of-mass offset from the geometric centre, each of x and y uniform in ± this, m.
        com_offset_max_m: f64,
        /// Each motor's torque limit (`[world.rotor] motor_torque_max_n_m`), ± fraction.
        motor_torque_max_frac: f64,
    }
}

section! {
    /// The coaxial wake: the lower rotor of each pair (even motors 2, 4, 6, 8) works in the
    /// upper rotor's slipstream and loses a fraction of its thrust and of its torque.
    Coaxial / CoaxialFile {
        /// Fraction of the lower rotor's thrust lost when both rotors of the pair spin at the
        /// same speed; the loss scales with the inflow ratio ρ = √(T_upper/T_lower) (the upper
        /// wake's induced velocity against the lower rotor's own, momentum theory; Ω_upper/Ω_lower
        /// for equal rotors), capped at twice this, and vanishes when the upper rotor stops or
        /// loses its propeller.
        lower_loss_at_hover: f64,
        /// Fraction of the lower rotor's drag torque lost at equal speeds (same law): smaller
        /// than the thrust loss, since the faster inflow raises the induced torque per thrust.
        lower_torque_loss_at_hover: f64,
    }
}

section! {
    /// The rotors as spinning bodies, their motors, ESCs and battery.
    RotorInertia / RotorInertiaFile {
        /// Moment of inertia of each rotor (propeller and motor bell) about its axis, kg·m²:
        /// gyroscopic torque −ω × Σ J·Ωᵢ and the yaw reaction of each rotor's acceleration.
        inertia_kg_m2: f64,
        /// Most torque a motor gives (its k_t times the ESC's current limit), N·m; 0: no limit,
        /// the rotor follows its command as a first-order lag. With a limit (and rotor inertia)
        /// J·Ω̇ = Q_m − Q_aero, Q_m the ESC speed loop's torque, saturated.
        motor_torque_max_n_m: f64,
        /// True: the ESC brakes actively (Q_m down to −`motor_torque_max_n_m`, damped light);
        /// false: it only drives (Q_m ≥ 0) and a rotor slows under its own drag.
        esc_active_braking: bool,
        /// Fraction of each rotor's maximum speed lost over one battery pack (the pack's voltage
        /// sag), falling linearly over `battery_pack_s`.
        battery_sag_frac: f64,
        /// Flight time of one pack, s: the sag is complete then and stays.
        battery_pack_s: f64,
        /// Resolution of the ESC's rotor-speed telemetry, rad/s (the measured speed is rounded
        /// to a multiple of it); 0: exact.
        speed_telemetry_quantum_rad_s: f64,
    }
}

section! {
    /// Wind and the air: a steady wind drawn per flight, Dryden turbulence and 1−cos gusts,
    /// acting through body drag (`[world.drag]`).
    Wind / WindFile {
        /// Steady wind speed, drawn uniformly in [min, max] per flight, m/s.
        speed_min_m_s: f64,
        /// See `speed_min_m_s`.
        speed_max_m_s: f64,
        /// Direction the steady wind blows from, degrees clockwise from north (world +y),
        /// meteorological convention; negative: drawn uniformly per flight.
        from_deg: f64,
        /// Dryden low-altitude turbulence intensity: the wind speed at 20 ft, m/s (light
        /// 7.72 = 15 kt, moderate 15.4, severe 23.2; 0 = off). Used when
        /// `turbulence_from_wind` is false.
        turbulence_w20_m_s: f64,
        /// True: the turbulence intensity W20 is the flight's drawn steady wind (MIL-F-8785C's
        /// W20 is the wind at 20 ft), floored at `turbulence_w20_min_m_s`.
        turbulence_from_wind: bool,
        /// Calm-air floor of W20 when `turbulence_from_wind`, m/s.
        turbulence_w20_min_m_s: f64,
        /// Number of discrete 1−cos gusts per flight (at most 8), at uniform random times.
        gust_count: u32,
        /// Peak speed of each gust, drawn uniformly in [0, max], horizontal, random direction, m/s.
        gust_peak_max_m_s: f64,
        /// Length of each gust, drawn uniformly in [min, max], s.
        gust_duration_min_s: f64,
        /// See `gust_duration_min_s`.
        gust_duration_max_s: f64,
    }
}

section! {
    /// Rotor aerodynamics in moving air: the rotor drag (H-force) of each rotor, linear in the
    /// air's velocity across its disk and in its speed, applied at its hub.
    Aero / AeroFile {
        /// Mass-normalised rotor drag of the whole vehicle at hover, 1/s: with every rotor at
        /// the nominal hover speed, the rotors' drag is −m·d·v_rel (in the rotor plane). Each
        /// rotor gives −k·Ωᵢ·v_rel,i, k = m·d/(8·Ω_hover); 0: off.
        rotor_drag_hover_1_s: f64,
        /// Height of the upper rotors' hubs above the centre of mass, m.
        upper_hub_height_m: f64,
        /// Height of the lower rotors' hubs above the centre of mass, m (negative: below).
        lower_hub_height_m: f64,
    }
}

section! {
    /// The ground z = 0: four landing-gear feet, each a spring and damper against the plane
    /// with Coulomb friction, and the touchdown speed the gear survives.
    Ground / GroundFile {
        /// True: the feet stand on the plane (flights start resting on it); false: the plane
        /// holds nothing up (the paper's world) and only the crash rule's depth sees it.
        contact: bool,
        /// How far the gear compresses under the vehicle's weight, m: each foot's stiffness is
        /// m·g / (4 · this).
        static_deflection_m: f64,
        /// Damping ratio of the gear's vertical mode.
        damping_ratio: f64,
        /// Coulomb friction coefficient between a foot and the ground.
        friction_coefficient: f64,
        /// Distance of each foot from the centre, m (four feet, between the arms).
        foot_radius_m: f64,
        /// Fastest sink at which the gear may touch the ground, m/s: a faster touchdown is a
        /// crash.
        touchdown_speed_max_m_s: f64,
        /// Largest tilt at which the vehicle may touch the ground, rad: on the ground past it
        /// a propeller or an arm strikes (a crash); in the air only a tilt past 90° is one.
        strike_tilt_rad: f64,
    }
}

section! {
    /// Body drag F = −½ρ·CdA·|v_rel|·v_rel, per body axis.
    Drag / DragFile {
        /// Drag area of the body x and y axes, m².
        cda_horizontal_m2: f64,
        /// Drag area of the body z axis, m².
        cda_vertical_m2: f64,
        /// Air density, kg/m³.
        air_density_kg_m3: f64,
    }
}

section! {
    /// What the state estimator hands the stages: the true state, late by a latency per
    /// channel, with a coloured (first-order Gauss–Markov) and a white error on position,
    /// velocity and attitude, one gyro error (white noise, a per-flight bias and its random
    /// walk) on the body rates, an attitude bias, and white noise on the rotor speeds.
    Sensors / SensorsFile {
        /// Position error σ, m: the stationary σ of the Gauss–Markov error when
        /// `position_correlation_s` > 0, white noise when it is 0.
        position_sigma_m: f64,
        /// Correlation time of the position error, s (0: white).
        position_correlation_s: f64,
        /// White noise added to the position on top of the Gauss–Markov error, σ, m.
        position_white_sigma_m: f64,
        /// Velocity error σ, m/s (Gauss–Markov when `velocity_correlation_s` > 0, else white).
        velocity_sigma_m_s: f64,
        /// Correlation time of the velocity error, s (0: white).
        velocity_correlation_s: f64,
        /// White noise added to the velocity, σ, m/s.
        velocity_white_sigma_m_s: f64,
        /// Attitude (Euler angle) error σ, rad (Gauss–Markov when `attitude_correlation_s` > 0,
        /// else white).
        attitude_sigma_rad: f64,
        /// Correlation time of the attitude error, s (0: white).
        attitude_correlation_s: f64,
        /// White noise added to the attitude, σ, rad.
        attitude_white_sigma_rad: f64,
        /// Attitude bias, drawn uniformly in ± this per flight, for roll and pitch, rad.
        attitude_bias_max_roll_pitch_rad: f64,
        /// Attitude bias bound for yaw, rad.
        attitude_bias_max_yaw_rad: f64,
        /// Attitude bias random walk: σ of its change over one second, rad/√s.
        attitude_bias_walk_rad_sqrt_s: f64,
        /// Gyro white noise σ on the body rates, rad/s (the Euler rates are derived from the
        /// measured body rates through the measured attitude).
        rate_sigma_rad_s: f64,
        /// Rate bias, drawn uniformly in ± this per flight per axis, rad/s.
        rate_bias_max_rad_s: f64,
        /// Rate bias random walk: σ of its change over one second, rad/s/√s.
        rate_bias_walk_rad_s_sqrt_s: f64,
        /// Rotor speed measurement noise σ, rad/s.
        rotor_speed_sigma_rad_s: f64,
        /// Latency of the attitude channel, frames (1 ms each).
        attitude_latency_frames: u32,
        /// Latency of the body rates (and so of the Euler rates derived from them), frames.
        rate_latency_frames: u32,
        /// Latency of position, frames.
        position_latency_frames: u32,
        /// Latency of velocity, frames.
        velocity_latency_frames: u32,
        /// Latency of the measured rotor speeds, frames.
        rotor_speed_latency_frames: u32,
    }
}

/// Most frames of latency a channel may have ([`super::bounds::world::LATENCY_FRAMES`]).
pub const MAX_LATENCY_FRAMES: u32 = super::bounds::world::LATENCY_FRAMES.hi as u32;
/// Most gusts per flight ([`super::bounds::world::GUST_COUNT`]).
pub const MAX_GUSTS: u32 = super::bounds::world::GUST_COUNT.hi as u32;
/// Metres per second in one knot (exact: 1852 m per hour).
pub const M_S_PER_KNOT: f64 = 1852.0 / 3600.0;
/// Wind speed at 20 ft for light turbulence (15 kt), m/s (MIL-F-8785C, MathWorks Dryden block).
pub const W20_LIGHT_M_S: f64 = 15.0 * M_S_PER_KNOT;
/// Flight time of one battery pack when a scenario does not say, s (15 minutes).
pub const DEFAULT_BATTERY_PACK_S: f64 = 900.0;
/// Sea-level air density of the ICAO standard atmosphere, kg/m³.
pub const AIR_DENSITY_SEA_LEVEL_KG_M3: f64 = 1.225;
/// The default `[world.ground] strike_tilt_rad` (30°): with the gear 15 cm below the lower
/// propellers, a propeller tip 0.40 m out (the 0.275 m arm and a 10-inch blade) meets the
/// ground when the vehicle pivots on a foot (0.2 m out, between the arms) by
/// atan(0.15 / (0.40 − 0.2·cos 45°)) ≈ 30°.
pub const STRIKE_TILT_RAD: f64 = std::f64::consts::PI / 6.0;

/// The world section of a scenario, as written: a profile and the keys it overrides.
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct WorldSpec {
    /// `ideal` (default) or `realistic`.
    pub profile: Profile,
    #[serde(skip_serializing_if = "is_default")]
    pub dispersion: DispersionFile,
    #[serde(skip_serializing_if = "is_default")]
    pub coaxial: CoaxialFile,
    #[serde(skip_serializing_if = "is_default")]
    pub rotor: RotorInertiaFile,
    #[serde(skip_serializing_if = "is_default")]
    pub wind: WindFile,
    #[serde(skip_serializing_if = "is_default")]
    pub aero: AeroFile,
    #[serde(skip_serializing_if = "is_default")]
    pub drag: DragFile,
    #[serde(skip_serializing_if = "is_default")]
    pub ground: GroundFile,
    #[serde(skip_serializing_if = "is_default")]
    pub sensors: SensorsFile,
}

fn is_default<T: Default + PartialEq>(v: &T) -> bool {
    *v == T::default()
}

/// The world's settings with every value resolved: the profile's, overridden by the file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct WorldModel {
    pub profile: Profile,
    pub dispersion: Dispersion,
    pub coaxial: Coaxial,
    pub rotor: RotorInertia,
    pub wind: Wind,
    pub aero: Aero,
    pub drag: Drag,
    pub ground: Ground,
    pub sensors: Sensors,
}

impl WorldModel {
    /// The ideal world: nothing departs from the nominal model.
    pub const IDEAL: WorldModel = WorldModel {
        profile: Profile::Ideal,
        dispersion: Dispersion {
            mass_frac: 0.0,
            inertia_frac: 0.0,
            thrust_coefficient_frac: 0.0,
            drag_coefficient_frac: 0.0,
            motor_time_constant_frac: 0.0,
            rotor_speed_max_frac: 0.0,
            com_offset_max_m: 0.0,
            motor_torque_max_frac: 0.0,
        },
        coaxial: Coaxial {
            lower_loss_at_hover: 0.0,
            lower_torque_loss_at_hover: 0.0,
        },
        rotor: RotorInertia {
            inertia_kg_m2: 0.0,
            motor_torque_max_n_m: 0.0,
            esc_active_braking: true,
            battery_sag_frac: 0.0,
            battery_pack_s: DEFAULT_BATTERY_PACK_S,
            speed_telemetry_quantum_rad_s: 0.0,
        },
        wind: Wind {
            speed_min_m_s: 0.0,
            speed_max_m_s: 0.0,
            from_deg: 0.0,
            turbulence_w20_m_s: 0.0,
            turbulence_from_wind: false,
            turbulence_w20_min_m_s: 0.0,
            gust_count: 0,
            gust_peak_max_m_s: 0.0,
            gust_duration_min_s: 1.0,
            gust_duration_max_s: 1.0,
        },
        aero: Aero {
            rotor_drag_hover_1_s: 0.0,
            upper_hub_height_m: 0.0,
            lower_hub_height_m: 0.0,
        },
        drag: Drag {
            cda_horizontal_m2: 0.0,
            cda_vertical_m2: 0.0,
            air_density_kg_m3: AIR_DENSITY_SEA_LEVEL_KG_M3,
        },
        ground: Ground {
            contact: false,
            static_deflection_m: 0.01,
            damping_ratio: 0.7,
            friction_coefficient: 0.5,
            foot_radius_m: 0.2,
            touchdown_speed_max_m_s: 2.0,
            strike_tilt_rad: STRIKE_TILT_RAD,
        },
        sensors: Sensors {
            position_sigma_m: 0.0,
            position_correlation_s: 0.0,
            position_white_sigma_m: 0.0,
            velocity_sigma_m_s: 0.0,
            velocity_correlation_s: 0.0,
            velocity_white_sigma_m_s: 0.0,
            attitude_sigma_rad: 0.0,
            attitude_correlation_s: 0.0,
            attitude_white_sigma_rad: 0.0,
            attitude_bias_max_roll_pitch_rad: 0.0,
            attitude_bias_max_yaw_rad: 0.0,
            attitude_bias_walk_rad_sqrt_s: 0.0,
            rate_sigma_rad_s: 0.0,
            rate_bias_max_rad_s: 0.0,
            rate_bias_walk_rad_s_sqrt_s: 0.0,
            rotor_speed_sigma_rad_s: 0.0,
            attitude_latency_frames: 0,
            rate_latency_frames: 0,
            position_latency_frames: 0,
            velocity_latency_frames: 0,
            rotor_speed_latency_frames: 0,
        },
    };

    /// The realistic profile (`docs/world.md` gives each value's source).
    pub const REALISTIC: WorldModel = WorldModel {
        profile: Profile::Realistic,
        dispersion: Dispersion {
            mass_frac: 0.10,
            inertia_frac: 0.15,
            thrust_coefficient_frac: 0.05,
            drag_coefficient_frac: 0.10,
            motor_time_constant_frac: 0.20,
            rotor_speed_max_frac: 0.03,
            com_offset_max_m: 0.005,
            motor_torque_max_frac: 0.10,
        },
        coaxial: Coaxial {
            lower_loss_at_hover: 0.15,
            lower_torque_loss_at_hover: 0.05,
        },
        rotor: RotorInertia {
            inertia_kg_m2: 5e-5,
            motor_torque_max_n_m: 0.2,
            esc_active_braking: true,
            battery_sag_frac: 0.10,
            battery_pack_s: DEFAULT_BATTERY_PACK_S,
            speed_telemetry_quantum_rad_s: 1.5,
        },
        wind: Wind {
            speed_min_m_s: 0.0,
            speed_max_m_s: 5.0,
            from_deg: -1.0,
            turbulence_w20_m_s: W20_LIGHT_M_S,
            turbulence_from_wind: true,
            turbulence_w20_min_m_s: 1.0,
            gust_count: 2,
            gust_peak_max_m_s: 3.0,
            gust_duration_min_s: 1.0,
            gust_duration_max_s: 4.0,
        },
        aero: Aero {
            rotor_drag_hover_1_s: 0.3,
            upper_hub_height_m: 0.06,
            lower_hub_height_m: -0.02,
        },
        drag: Drag {
            cda_horizontal_m2: 0.05,
            cda_vertical_m2: 0.10,
            air_density_kg_m3: AIR_DENSITY_SEA_LEVEL_KG_M3,
        },
        ground: Ground {
            contact: true,
            static_deflection_m: 0.01,
            damping_ratio: 0.7,
            friction_coefficient: 0.5,
            foot_radius_m: 0.2,
            touchdown_speed_max_m_s: 2.0,
            strike_tilt_rad: STRIKE_TILT_RAD,
        },
        sensors: Sensors {
            position_sigma_m: 0.02,
            position_correlation_s: 3.0,
            position_white_sigma_m: 3e-3,
            velocity_sigma_m_s: 0.04,
            velocity_correlation_s: 1.0,
            velocity_white_sigma_m_s: 0.01,
            attitude_sigma_rad: 2e-3,
            attitude_correlation_s: 2.0,
            attitude_white_sigma_rad: 2e-4,
            attitude_bias_max_roll_pitch_rad: 0.3 * std::f64::consts::PI / 180.0,
            attitude_bias_max_yaw_rad: std::f64::consts::PI / 180.0,
            attitude_bias_walk_rad_sqrt_s: 0.0,
            rate_sigma_rad_s: 0.01,
            rate_bias_max_rad_s: 0.005,
            rate_bias_walk_rad_s_sqrt_s: 2e-4,
            rotor_speed_sigma_rad_s: 5.0,
            attitude_latency_frames: 2,
            rate_latency_frames: 2,
            position_latency_frames: 10,
            velocity_latency_frames: 10,
            rotor_speed_latency_frames: 5,
        },
    };

    /// The defaults of `profile`.
    pub fn of(profile: Profile) -> Self {
        match profile {
            Profile::Ideal => Self::IDEAL,
            Profile::Realistic => Self::REALISTIC,
        }
    }

    /// True when the plant is exactly the nominal vehicle (no dispersion, wake, rotor
    /// inertia, wind or drag): it then integrates the paper's equations unchanged.
    pub fn is_nominal_plant(&self) -> bool {
        let ideal = Self::IDEAL;
        self.dispersion == ideal.dispersion
            && self.coaxial == ideal.coaxial
            && self.rotor == ideal.rotor
            && self.wind.speed_max_m_s == 0.0
            && self.wind.turbulence_w20_m_s == 0.0
            && !(self.wind.turbulence_from_wind && self.wind.turbulence_w20_min_m_s > 0.0)
            && self.aero.rotor_drag_hover_1_s == 0.0
            && (self.wind.gust_count == 0 || self.wind.gust_peak_max_m_s == 0.0)
            && self.drag.cda_horizontal_m2 == 0.0
            && self.drag.cda_vertical_m2 == 0.0
            && !self.ground.contact
    }

    /// Every value in range ([`super::bounds::world`]); the error names the field within
    /// `world`.
    pub fn validate(&self) -> Result<(), FieldError> {
        use super::bounds::world as b;
        let d = &self.dispersion;
        within(
            "dispersion",
            &[
                ("mass_frac", d.mass_frac, b::DISPERSION_FRAC),
                ("inertia_frac", d.inertia_frac, b::DISPERSION_FRAC),
                (
                    "thrust_coefficient_frac",
                    d.thrust_coefficient_frac,
                    b::DISPERSION_FRAC,
                ),
                (
                    "drag_coefficient_frac",
                    d.drag_coefficient_frac,
                    b::DISPERSION_FRAC,
                ),
                (
                    "motor_time_constant_frac",
                    d.motor_time_constant_frac,
                    b::DISPERSION_FRAC,
                ),
                (
                    "rotor_speed_max_frac",
                    d.rotor_speed_max_frac,
                    b::DISPERSION_FRAC,
                ),
                ("com_offset_max_m", d.com_offset_max_m, b::COM_OFFSET_MAX_M),
                (
                    "motor_torque_max_frac",
                    d.motor_torque_max_frac,
                    b::DISPERSION_FRAC,
                ),
            ],
        )?;
        within(
            "coaxial",
            &[
                (
                    "lower_loss_at_hover",
                    self.coaxial.lower_loss_at_hover,
                    b::LOWER_LOSS_AT_HOVER,
                ),
                (
                    "lower_torque_loss_at_hover",
                    self.coaxial.lower_torque_loss_at_hover,
                    b::LOWER_LOSS_AT_HOVER,
                ),
            ],
        )?;
        let r = &self.rotor;
        within(
            "rotor",
            &[
                ("inertia_kg_m2", r.inertia_kg_m2, b::ROTOR_INERTIA_KG_M2),
                (
                    "motor_torque_max_n_m",
                    r.motor_torque_max_n_m,
                    b::MOTOR_TORQUE_MAX_N_M,
                ),
                ("battery_sag_frac", r.battery_sag_frac, b::BATTERY_SAG_FRAC),
                ("battery_pack_s", r.battery_pack_s, b::BATTERY_PACK_S),
                (
                    "speed_telemetry_quantum_rad_s",
                    r.speed_telemetry_quantum_rad_s,
                    b::SPEED_TELEMETRY_QUANTUM_RAD_S,
                ),
            ],
        )?;
        if r.motor_torque_max_n_m > 0.0 && r.inertia_kg_m2 == 0.0 {
            return Err(FieldError::new(
                "rotor.motor_torque_max_n_m",
                format!(
                    "a motor torque limit needs rotor inertia (inertia_kg_m2 > 0), got {} N·m with none",
                    r.motor_torque_max_n_m
                ),
            ));
        }
        let w = &self.wind;
        within(
            "wind",
            &[
                ("speed_min_m_s", w.speed_min_m_s, b::WIND_SPEED_M_S),
                ("speed_max_m_s", w.speed_max_m_s, b::WIND_SPEED_M_S),
                ("from_deg", w.from_deg, b::WIND_FROM_DEG),
                (
                    "turbulence_w20_m_s",
                    w.turbulence_w20_m_s,
                    b::TURBULENCE_W20_M_S,
                ),
                (
                    "turbulence_w20_min_m_s",
                    w.turbulence_w20_min_m_s,
                    b::TURBULENCE_W20_M_S,
                ),
                (
                    "gust_peak_max_m_s",
                    w.gust_peak_max_m_s,
                    b::GUST_PEAK_MAX_M_S,
                ),
                (
                    "gust_duration_min_s",
                    w.gust_duration_min_s,
                    b::GUST_DURATION_S,
                ),
                (
                    "gust_duration_max_s",
                    w.gust_duration_max_s,
                    b::GUST_DURATION_S,
                ),
            ],
        )?;
        if w.speed_min_m_s > w.speed_max_m_s {
            return Err(FieldError::new(
                "wind.speed_min_m_s",
                format!(
                    "must not exceed speed_max_m_s ({}), got {}",
                    w.speed_max_m_s, w.speed_min_m_s
                ),
            ));
        }
        if w.gust_duration_min_s > w.gust_duration_max_s {
            return Err(FieldError::new(
                "wind.gust_duration_min_s",
                format!(
                    "must not exceed gust_duration_max_s ({}), got {}",
                    w.gust_duration_max_s, w.gust_duration_min_s
                ),
            ));
        }
        check_int("wind.gust_count", w.gust_count.into(), b::GUST_COUNT)?;
        let a = &self.aero;
        within(
            "aero",
            &[
                (
                    "rotor_drag_hover_1_s",
                    a.rotor_drag_hover_1_s,
                    b::ROTOR_DRAG_HOVER_1_S,
                ),
                ("upper_hub_height_m", a.upper_hub_height_m, b::HUB_HEIGHT_M),
                ("lower_hub_height_m", a.lower_hub_height_m, b::HUB_HEIGHT_M),
            ],
        )?;
        let g = &self.drag;
        within(
            "drag",
            &[
                ("cda_horizontal_m2", g.cda_horizontal_m2, b::CDA_M2),
                ("cda_vertical_m2", g.cda_vertical_m2, b::CDA_M2),
                (
                    "air_density_kg_m3",
                    g.air_density_kg_m3,
                    b::AIR_DENSITY_KG_M3,
                ),
            ],
        )?;
        let gr = &self.ground;
        within(
            "ground",
            &[
                (
                    "static_deflection_m",
                    gr.static_deflection_m,
                    b::STATIC_DEFLECTION_M,
                ),
                ("damping_ratio", gr.damping_ratio, b::DAMPING_RATIO),
                (
                    "friction_coefficient",
                    gr.friction_coefficient,
                    b::FRICTION_COEFFICIENT,
                ),
                ("foot_radius_m", gr.foot_radius_m, b::FOOT_RADIUS_M),
                (
                    "touchdown_speed_max_m_s",
                    gr.touchdown_speed_max_m_s,
                    b::TOUCHDOWN_SPEED_MAX_M_S,
                ),
                ("strike_tilt_rad", gr.strike_tilt_rad, b::STRIKE_TILT_RAD),
            ],
        )?;
        let s = &self.sensors;
        within(
            "sensors",
            &[
                ("position_sigma_m", s.position_sigma_m, b::POSITION_SIGMA_M),
                (
                    "position_correlation_s",
                    s.position_correlation_s,
                    b::CORRELATION_S,
                ),
                (
                    "position_white_sigma_m",
                    s.position_white_sigma_m,
                    b::POSITION_SIGMA_M,
                ),
                (
                    "velocity_sigma_m_s",
                    s.velocity_sigma_m_s,
                    b::VELOCITY_SIGMA_M_S,
                ),
                (
                    "velocity_correlation_s",
                    s.velocity_correlation_s,
                    b::CORRELATION_S,
                ),
                (
                    "velocity_white_sigma_m_s",
                    s.velocity_white_sigma_m_s,
                    b::VELOCITY_SIGMA_M_S,
                ),
                (
                    "attitude_sigma_rad",
                    s.attitude_sigma_rad,
                    b::ATTITUDE_SIGMA_RAD,
                ),
                (
                    "attitude_correlation_s",
                    s.attitude_correlation_s,
                    b::CORRELATION_S,
                ),
                (
                    "attitude_white_sigma_rad",
                    s.attitude_white_sigma_rad,
                    b::ATTITUDE_SIGMA_RAD,
                ),
                (
                    "attitude_bias_max_roll_pitch_rad",
                    s.attitude_bias_max_roll_pitch_rad,
                    b::ATTITUDE_BIAS_ROLL_PITCH_RAD,
                ),
                (
                    "attitude_bias_max_yaw_rad",
                    s.attitude_bias_max_yaw_rad,
                    b::ATTITUDE_BIAS_YAW_RAD,
                ),
                (
                    "attitude_bias_walk_rad_sqrt_s",
                    s.attitude_bias_walk_rad_sqrt_s,
                    b::ATTITUDE_BIAS_WALK,
                ),
                ("rate_sigma_rad_s", s.rate_sigma_rad_s, b::RATE_SIGMA_RAD_S),
                (
                    "rate_bias_max_rad_s",
                    s.rate_bias_max_rad_s,
                    b::RATE_BIAS_MAX_RAD_S,
                ),
                (
                    "rate_bias_walk_rad_s_sqrt_s",
                    s.rate_bias_walk_rad_s_sqrt_s,
                    b::RATE_BIAS_WALK,
                ),
                (
                    "rotor_speed_sigma_rad_s",
                    s.rotor_speed_sigma_rad_s,
                    b::ROTOR_SPEED_SIGMA_RAD_S,
                ),
            ],
        )?;
        for (name, v) in [
            ("attitude_latency_frames", s.attitude_latency_frames),
            ("rate_latency_frames", s.rate_latency_frames),
            ("position_latency_frames", s.position_latency_frames),
            ("velocity_latency_frames", s.velocity_latency_frames),
            ("rotor_speed_latency_frames", s.rotor_speed_latency_frames),
        ] {
            check_int(&format!("sensors.{name}"), v.into(), b::LATENCY_FRAMES)?;
        }
        Ok(())
    }
}

/// Each value within its bound; the error names `section.field`.
fn within(section: &str, values: &[(&str, f64, Bound)]) -> Result<(), FieldError> {
    for &(name, v, bound) in values {
        check(&format!("{section}.{name}"), v, bound)?;
    }
    Ok(())
}

impl WorldSpec {
    /// The profile's values with the file's overrides laid over them.
    pub fn resolve(&self) -> WorldModel {
        let base = WorldModel::of(self.profile);
        WorldModel {
            profile: self.profile,
            dispersion: self.dispersion.apply(base.dispersion),
            coaxial: self.coaxial.apply(base.coaxial),
            rotor: self.rotor.apply(base.rotor),
            wind: self.wind.apply(base.wind),
            aero: self.aero.apply(base.aero),
            drag: self.drag.apply(base.drag),
            ground: self.ground.apply(base.ground),
            sensors: self.sensors.apply(base.sensors),
        }
    }

    /// A world with the given profile and no overrides.
    pub fn profile(profile: Profile) -> Self {
        Self {
            profile,
            ..Self::default()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(text: &str) -> Result<WorldSpec, String> {
        toml::from_str(text).map_err(|e| e.to_string())
    }

    #[test]
    fn the_ideal_world_is_the_nominal_plant_and_the_realistic_one_is_not() {
        assert!(WorldSpec::default().resolve().is_nominal_plant());
        assert!(WorldModel::IDEAL.validate().is_ok());
        let r = WorldSpec::profile(Profile::Realistic).resolve();
        assert!(!r.is_nominal_plant());
        assert!(r.validate().is_ok());
        assert_eq!(r, WorldModel::REALISTIC);
    }

    #[test]
    fn overrides_change_only_what_they_name() {
        let w = parse("profile = \"realistic\"\n[wind]\nspeed_max_m_s = 8.0\n").unwrap();
        let r = w.resolve();
        assert_eq!(r.wind.speed_max_m_s, 8.0);
        assert_eq!(r.wind.turbulence_w20_m_s, W20_LIGHT_M_S);
        assert_eq!(r.sensors, WorldModel::REALISTIC.sensors);
        // An ideal world with only sensor noise still flies the nominal plant.
        let w = parse("[sensors]\nattitude_sigma_rad = 0.001\n")
            .unwrap()
            .resolve();
        assert!(w.is_nominal_plant());
        assert_eq!(w.sensors.attitude_sigma_rad, 0.001);
    }

    #[test]
    fn bad_keys_and_values_name_the_field() {
        let e = parse("[wind]\nspeed_m_s = 3.0\n").unwrap_err();
        assert!(e.contains("unknown field `speed_m_s`"), "{e}");
        let e = parse("profile = \"stormy\"\n").unwrap_err();
        assert!(e.contains("stormy"), "{e}");
        let cases = [
            (
                "[sensors]\nposition_sigma_m = 1e308",
                "sensors.position_sigma_m",
            ),
            (
                "[sensors]\nposition_correlation_s = -1.0",
                "sensors.position_correlation_s",
            ),
            (
                "[sensors]\nposition_white_sigma_m = 11.0",
                "sensors.position_white_sigma_m",
            ),
            (
                "[sensors]\nvelocity_correlation_s = nan",
                "sensors.velocity_correlation_s",
            ),
            (
                "[sensors]\nvelocity_white_sigma_m_s = -0.1",
                "sensors.velocity_white_sigma_m_s",
            ),
            (
                "[sensors]\nattitude_correlation_s = 1e9",
                "sensors.attitude_correlation_s",
            ),
            (
                "[sensors]\nattitude_white_sigma_rad = inf",
                "sensors.attitude_white_sigma_rad",
            ),
            (
                "[sensors]\nrate_latency_frames = 101",
                "sensors.rate_latency_frames",
            ),
            ("[dispersion]\nmass_frac = -0.1", "dispersion.mass_frac"),
            (
                "[wind]\nspeed_min_m_s = 4.0\nspeed_max_m_s = 1.0",
                "wind.speed_min_m_s",
            ),
            ("[wind]\ngust_count = 9", "wind.gust_count"),
            ("[drag]\nair_density_kg_m3 = 0.0", "drag.air_density_kg_m3"),
            (
                "[coaxial]\nlower_loss_at_hover = nan",
                "coaxial.lower_loss_at_hover",
            ),
            (
                "[coaxial]\nlower_torque_loss_at_hover = 0.9",
                "coaxial.lower_torque_loss_at_hover",
            ),
            (
                "[rotor]\nmotor_torque_max_n_m = -0.1",
                "rotor.motor_torque_max_n_m",
            ),
            (
                "[rotor]\ninertia_kg_m2 = 0.0\nmotor_torque_max_n_m = 0.2",
                "rotor.motor_torque_max_n_m",
            ),
            ("[rotor]\nbattery_sag_frac = 0.8", "rotor.battery_sag_frac"),
            ("[rotor]\nbattery_pack_s = 0.0", "rotor.battery_pack_s"),
            (
                "[rotor]\nspeed_telemetry_quantum_rad_s = inf",
                "rotor.speed_telemetry_quantum_rad_s",
            ),
            (
                "[dispersion]\nmotor_torque_max_frac = 0.7",
                "dispersion.motor_torque_max_frac",
            ),
            (
                "[wind]\nturbulence_w20_min_m_s = 99.0",
                "wind.turbulence_w20_min_m_s",
            ),
            (
                "[aero]\nrotor_drag_hover_1_s = -1.0",
                "aero.rotor_drag_hover_1_s",
            ),
            (
                "[aero]\nupper_hub_height_m = 2.0",
                "aero.upper_hub_height_m",
            ),
        ];
        for (text, field) in cases {
            let e = parse(text).unwrap().resolve().validate().unwrap_err();
            assert_eq!(e.field, field, "{text}: {}", e.problem);
        }
    }
}
