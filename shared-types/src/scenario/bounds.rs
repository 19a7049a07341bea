//! The allowed range of every number a scenario gives, one constant per bound; the vehicle's
//! and the trajectory's live beside their types ([`octo_model::bounds`]). [`LISTED`] names
//! every bound with its field's path, and `docs/scenarios.md` ("Bounds") lists them all (a
//! test holds the two together).

pub use octo_model::bounds::{Bound, show, trajectory, vehicle};

/// The scenario's own fields.
pub mod top {
    use super::Bound;

    /// Simulated duration: one frame to one day.
    pub const DURATION_S: Bound = Bound::closed(0.001, 86_400.0, "s");
    /// Characters of the name (it names run folders).
    pub const NAME_CHARS: Bound = Bound::closed(1.0, 64.0, "characters");
}

/// `[[faults]]`.
pub mod faults {
    use super::Bound;

    /// Faults per scenario (what the plant holds).
    pub const COUNT: Bound = Bound::closed(0.0, 64.0, "faults");
    /// A motor number.
    pub const MOTOR: Bound = Bound::closed(1.0, 8.0, "");
    /// Motors in a list to draw from.
    pub const MOTOR_LIST_LEN: Bound = Bound::closed(1.0, 64.0, "motors");
    /// Effectiveness loss ε.
    pub const LOSS: Bound = Bound::closed(0.0, 1.0, "");
    /// Rotor speed noise σ (the hover speed is about 650 rad/s).
    pub const NOISE_SIGMA_RAD_S: Bound = Bound::closed(0.0, 1000.0, "rad/s");
}

/// `[world.*]`: the world only the plant sees.
pub mod world {
    use super::Bound;

    /// Every dispersion fraction (± of the nominal value).
    pub const DISPERSION_FRAC: Bound = Bound::closed(0.0, 0.5, "");
    /// Centre-of-mass offset.
    pub const COM_OFFSET_MAX_M: Bound = Bound::closed(0.0, 0.05, "m");
    /// Coaxial wake loss at hover.
    pub const LOWER_LOSS_AT_HOVER: Bound = Bound::closed(0.0, 0.5, "");
    /// Rotor moment of inertia.
    pub const ROTOR_INERTIA_KG_M2: Bound = Bound::closed(0.0, 0.01, "kg·m²");
    /// A motor's torque limit (0: none); a 22xx motor gives about 0.2 N·m.
    pub const MOTOR_TORQUE_MAX_N_M: Bound = Bound::closed(0.0, 10.0, "N·m");
    /// Share of the maximum speed lost over a pack.
    pub const BATTERY_SAG_FRAC: Bound = Bound::closed(0.0, 0.5, "");
    /// Flight time of one pack.
    pub const BATTERY_PACK_S: Bound = Bound::closed(1.0, 86_400.0, "s");
    /// Resolution of the rotor-speed telemetry.
    pub const SPEED_TELEMETRY_QUANTUM_RAD_S: Bound = Bound::closed(0.0, 100.0, "rad/s");
    /// Mass-normalised rotor drag at hover.
    pub const ROTOR_DRAG_HOVER_1_S: Bound = Bound::closed(0.0, 5.0, "1/s");
    /// Height of a rotor hub above the centre of mass.
    pub const HUB_HEIGHT_M: Bound = Bound::closed(-0.5, 0.5, "m");
    /// Steady wind speed (beyond what an 8 kg-thrust-class vehicle can hold against).
    pub const WIND_SPEED_M_S: Bound = Bound::closed(0.0, 30.0, "m/s");
    /// Wind direction; negative (-1): drawn per flight.
    pub const WIND_FROM_DEG: Bound = Bound::closed(-1.0, 360.0, "°");
    /// Dryden turbulence intensity W20 (severe: 23.2 m/s).
    pub const TURBULENCE_W20_M_S: Bound = Bound::closed(0.0, 25.0, "m/s");
    /// Gusts per flight.
    pub const GUST_COUNT: Bound = Bound::closed(0.0, 8.0, "gusts");
    /// Gust peak speed.
    pub const GUST_PEAK_MAX_M_S: Bound = Bound::closed(0.0, 20.0, "m/s");
    /// Gust length.
    pub const GUST_DURATION_S: Bound = Bound::closed(0.01, 60.0, "s");
    /// Body drag area.
    pub const CDA_M2: Bound = Bound::closed(0.0, 2.0, "m²");
    /// Air density: sea level 1.225, about 0.5 at 7 km.
    pub const AIR_DENSITY_KG_M3: Bound = Bound::closed(0.5, 1.5, "kg/m³");
    /// The gear's compression under the vehicle's weight (a soft gear stays stable at the
    /// 1 ms step down to about 1 mm).
    pub const STATIC_DEFLECTION_M: Bound = Bound::closed(0.001, 0.2, "m");
    /// Damping ratio of the gear.
    pub const DAMPING_RATIO: Bound = Bound::closed(0.0, 2.0, "");
    /// Foot–ground friction coefficient.
    pub const FRICTION_COEFFICIENT: Bound = Bound::closed(0.0, 2.0, "");
    /// Distance of a foot from the centre.
    pub const FOOT_RADIUS_M: Bound = Bound::closed(0.01, 2.0, "m");
    /// Fastest survivable touchdown.
    pub const TOUCHDOWN_SPEED_MAX_M_S: Bound = Bound::closed(0.0, 20.0, "m/s");
    /// Largest tilt on the ground (π/2: a vehicle on its side).
    pub const STRIKE_TILT_RAD: Bound = Bound::closed(0.0, std::f64::consts::FRAC_PI_2, "rad");
    /// Position noise σ.
    pub const POSITION_SIGMA_M: Bound = Bound::closed(0.0, 10.0, "m");
    /// Velocity noise σ.
    pub const VELOCITY_SIGMA_M_S: Bound = Bound::closed(0.0, 10.0, "m/s");
    /// Attitude noise σ.
    pub const ATTITUDE_SIGMA_RAD: Bound = Bound::closed(0.0, 0.5, "rad");
    /// Correlation time of a Gauss–Markov sensor error (0: white), up to an hour.
    pub const CORRELATION_S: Bound = Bound::closed(0.0, 3600.0, "s");
    /// Roll and pitch bias bound.
    pub const ATTITUDE_BIAS_ROLL_PITCH_RAD: Bound = Bound::closed(0.0, 0.2, "rad");
    /// Yaw bias bound.
    pub const ATTITUDE_BIAS_YAW_RAD: Bound = Bound::closed(0.0, 0.5, "rad");
    /// Attitude bias random walk.
    pub const ATTITUDE_BIAS_WALK: Bound = Bound::closed(0.0, 0.1, "rad/√s");
    /// Rate noise σ.
    pub const RATE_SIGMA_RAD_S: Bound = Bound::closed(0.0, 10.0, "rad/s");
    /// Rate bias bound.
    pub const RATE_BIAS_MAX_RAD_S: Bound = Bound::closed(0.0, 1.0, "rad/s");
    /// Rate bias random walk.
    pub const RATE_BIAS_WALK: Bound = Bound::closed(0.0, 1.0, "rad/s/√s");
    /// Rotor speed measurement noise σ.
    pub const ROTOR_SPEED_SIGMA_RAD_S: Bound = Bound::closed(0.0, 500.0, "rad/s");
    /// Latency of a sensor channel.
    pub const LATENCY_FRAMES: Bound = Bound::closed(0.0, 100.0, "frames");
}

/// `[metrics]`.
pub mod metrics {
    use super::Bound;

    /// Settling time ignored by the tracking metrics.
    pub const SETTLE_S: Bound = Bound::closed(0.0, 3600.0, "s");
    /// Absolute floor of the recovery band.
    pub const RECOVERY_BAND_M: Bound = Bound::closed(0.0, 100.0, "m");
    /// Recovery band factor.
    pub const RECOVERY_BAND_FACTOR: Bound = Bound::closed(0.0, 100.0, "");
    /// Recovery band's fraction of the excursion.
    pub const RECOVERY_PEAK_FRACTION: Bound = Bound::closed(0.0, 1.0, "");
    /// Pre-fault window.
    pub const PRE_FAULT_WINDOW_S: Bound = Bound::closed(0.0, 3600.0, "s");
}

/// `[output]`, `[deadlines]`, `[supervision]`, `[[stage_faults]]`.
pub mod runtime {
    use super::Bound;

    /// Frames between time-series rows.
    pub const TIMESERIES_EVERY_FRAMES: Bound = Bound::closed(1.0, 1_000_000.0, "frames");
    /// A stage's deadline within the 1 ms frame.
    pub const DEADLINE_US: Bound = Bound::above(0.0, 1000.0, "µs");
    /// Restarts per service.
    pub const MAX_RESTARTS: Bound = Bound::closed(0.0, 100.0, "restarts");
    /// Wait before the first restart.
    pub const RESTART_BACKOFF_MS: Bound = Bound::closed(0.0, 10_000.0, "ms");
    /// Silence after which a service is taken as hung (up to 10 minutes).
    pub const HANG_FRAMES: Bound = Bound::closed(10.0, 600_000.0, "frames");
    /// Injected stage faults per scenario.
    pub const STAGE_FAULT_COUNT: Bound = Bound::closed(0.0, 64.0, "stage faults");
    /// Length of an injected stall.
    pub const STALL_MS: Bound = Bound::above(0.0, 60_000.0, "ms");
    /// `duration_ms` of the other kinds (ignored; 0 by default).
    pub const DURATION_MS: Bound = Bound::closed(0.0, 60_000.0, "ms");
}

/// Every bound with the path of the field it bounds (`[]` for every element of a list or
/// an array) and, where it depends on the scenario, the rule instead (`Err`, its text).
pub const LISTED: &[(&str, Result<Bound, &str>)] = &[
    ("duration_s", Ok(top::DURATION_S)),
    ("name", Ok(top::NAME_CHARS)),
    ("trajectory.radius_m", Ok(trajectory::RADIUS_M)),
    ("trajectory.center_m[]", Ok(trajectory::HORIZONTAL_M)),
    (
        "trajectory.angular_rate_rad_s",
        Ok(trajectory::ANGULAR_RATE_RAD_S),
    ),
    (
        "trajectory.angular_rate_rad_s",
        Ok(trajectory::TANGENTIAL_SPEED_M_S),
    ),
    ("trajectory.climb_rate_m_s", Ok(trajectory::CLIMB_RATE_M_S)),
    ("trajectory.climb_rate_m_s", Ok(trajectory::ALTITUDE_M)),
    ("trajectory.position_m[0]", Ok(trajectory::HORIZONTAL_M)),
    ("trajectory.position_m[1]", Ok(trajectory::HORIZONTAL_M)),
    ("trajectory.position_m[2]", Ok(trajectory::ALTITUDE_M)),
    ("faults", Ok(faults::COUNT)),
    ("faults[].t_s", Err("0..=duration_s s")),
    ("faults[].motor", Ok(faults::MOTOR)),
    ("faults[].motor", Ok(faults::MOTOR_LIST_LEN)),
    ("faults[].loss", Ok(faults::LOSS)),
    ("faults[].noise_sigma_rad_s", Ok(faults::NOISE_SIGMA_RAD_S)),
    ("vehicle.mass_kg", Ok(vehicle::MASS_KG)),
    ("vehicle.gravity_m_s2", Ok(vehicle::GRAVITY_M_S2)),
    ("vehicle.arm_length_m", Ok(vehicle::ARM_LENGTH_M)),
    ("vehicle.inertia_kg_m2[]", Ok(vehicle::INERTIA_KG_M2)),
    (
        "vehicle.thrust_coefficient_n_s2_rad2",
        Ok(vehicle::THRUST_COEFFICIENT),
    ),
    (
        "vehicle.drag_coefficient_n_m_s2_rad2",
        Ok(vehicle::DRAG_COEFFICIENT),
    ),
    (
        "vehicle.rotor_speed_min_rad_s",
        Ok(vehicle::ROTOR_SPEED_MIN_RAD_S),
    ),
    (
        "vehicle.rotor_speed_max_rad_s",
        Ok(vehicle::ROTOR_SPEED_MAX_RAD_S),
    ),
    (
        "vehicle.motor_time_constant_up_s",
        Ok(vehicle::MOTOR_TIME_CONSTANT_S),
    ),
    (
        "vehicle.motor_time_constant_down_s",
        Ok(vehicle::MOTOR_TIME_CONSTANT_S),
    ),
    ("world.dispersion.*_frac", Ok(world::DISPERSION_FRAC)),
    (
        "world.dispersion.com_offset_max_m",
        Ok(world::COM_OFFSET_MAX_M),
    ),
    (
        "world.coaxial.lower_loss_at_hover",
        Ok(world::LOWER_LOSS_AT_HOVER),
    ),
    (
        "world.coaxial.lower_torque_loss_at_hover",
        Ok(world::LOWER_LOSS_AT_HOVER),
    ),
    ("world.rotor.inertia_kg_m2", Ok(world::ROTOR_INERTIA_KG_M2)),
    (
        "world.rotor.motor_torque_max_n_m",
        Ok(world::MOTOR_TORQUE_MAX_N_M),
    ),
    ("world.rotor.battery_sag_frac", Ok(world::BATTERY_SAG_FRAC)),
    ("world.rotor.battery_pack_s", Ok(world::BATTERY_PACK_S)),
    (
        "world.rotor.speed_telemetry_quantum_rad_s",
        Ok(world::SPEED_TELEMETRY_QUANTUM_RAD_S),
    ),
    (
        "world.aero.rotor_drag_hover_1_s",
        Ok(world::ROTOR_DRAG_HOVER_1_S),
    ),
    ("world.aero.*_hub_height_m", Ok(world::HUB_HEIGHT_M)),
    ("world.wind.speed_min_m_s", Ok(world::WIND_SPEED_M_S)),
    ("world.wind.speed_max_m_s", Ok(world::WIND_SPEED_M_S)),
    ("world.wind.from_deg", Ok(world::WIND_FROM_DEG)),
    (
        "world.wind.turbulence_w20_m_s",
        Ok(world::TURBULENCE_W20_M_S),
    ),
    (
        "world.wind.turbulence_w20_min_m_s",
        Ok(world::TURBULENCE_W20_M_S),
    ),
    ("world.wind.gust_count", Ok(world::GUST_COUNT)),
    ("world.wind.gust_peak_max_m_s", Ok(world::GUST_PEAK_MAX_M_S)),
    ("world.wind.gust_duration_min_s", Ok(world::GUST_DURATION_S)),
    ("world.wind.gust_duration_max_s", Ok(world::GUST_DURATION_S)),
    ("world.drag.cda_horizontal_m2", Ok(world::CDA_M2)),
    ("world.drag.cda_vertical_m2", Ok(world::CDA_M2)),
    ("world.drag.air_density_kg_m3", Ok(world::AIR_DENSITY_KG_M3)),
    (
        "world.ground.static_deflection_m",
        Ok(world::STATIC_DEFLECTION_M),
    ),
    ("world.ground.damping_ratio", Ok(world::DAMPING_RATIO)),
    (
        "world.ground.friction_coefficient",
        Ok(world::FRICTION_COEFFICIENT),
    ),
    ("world.ground.foot_radius_m", Ok(world::FOOT_RADIUS_M)),
    (
        "world.ground.touchdown_speed_max_m_s",
        Ok(world::TOUCHDOWN_SPEED_MAX_M_S),
    ),
    ("world.ground.strike_tilt_rad", Ok(world::STRIKE_TILT_RAD)),
    (
        "world.sensors.position_sigma_m",
        Ok(world::POSITION_SIGMA_M),
    ),
    (
        "world.sensors.velocity_sigma_m_s",
        Ok(world::VELOCITY_SIGMA_M_S),
    ),
    (
        "world.sensors.attitude_sigma_rad",
        Ok(world::ATTITUDE_SIGMA_RAD),
    ),
    (
        "world.sensors.position_white_sigma_m",
        Ok(world::POSITION_SIGMA_M),
    ),
    (
        "world.sensors.velocity_white_sigma_m_s",
        Ok(world::VELOCITY_SIGMA_M_S),
    ),
    (
        "world.sensors.attitude_white_sigma_rad",
        Ok(world::ATTITUDE_SIGMA_RAD),
    ),
    ("world.sensors.*_correlation_s", Ok(world::CORRELATION_S)),
    (
        "world.sensors.attitude_bias_max_roll_pitch_rad",
        Ok(world::ATTITUDE_BIAS_ROLL_PITCH_RAD),
    ),
    (
        "world.sensors.attitude_bias_max_yaw_rad",
        Ok(world::ATTITUDE_BIAS_YAW_RAD),
    ),
    (
        "world.sensors.attitude_bias_walk_rad_sqrt_s",
        Ok(world::ATTITUDE_BIAS_WALK),
    ),
    (
        "world.sensors.rate_sigma_rad_s",
        Ok(world::RATE_SIGMA_RAD_S),
    ),
    (
        "world.sensors.rate_bias_max_rad_s",
        Ok(world::RATE_BIAS_MAX_RAD_S),
    ),
    (
        "world.sensors.rate_bias_walk_rad_s_sqrt_s",
        Ok(world::RATE_BIAS_WALK),
    ),
    (
        "world.sensors.rotor_speed_sigma_rad_s",
        Ok(world::ROTOR_SPEED_SIGMA_RAD_S),
    ),
    ("world.sensors.*_latency_frames", Ok(world::LATENCY_FRAMES)),
    ("metrics.settle_s", Ok(metrics::SETTLE_S)),
    ("metrics.recovery_band_m", Ok(metrics::RECOVERY_BAND_M)),
    (
        "metrics.recovery_band_factor",
        Ok(metrics::RECOVERY_BAND_FACTOR),
    ),
    (
        "metrics.recovery_peak_fraction",
        Ok(metrics::RECOVERY_PEAK_FRACTION),
    ),
    (
        "metrics.pre_fault_window_s",
        Ok(metrics::PRE_FAULT_WINDOW_S),
    ),
    (
        "output.timeseries_every_frames",
        Ok(runtime::TIMESERIES_EVERY_FRAMES),
    ),
    ("deadlines.*_us", Ok(runtime::DEADLINE_US)),
    ("supervision.max_restarts", Ok(runtime::MAX_RESTARTS)),
    (
        "supervision.restart_backoff_ms",
        Ok(runtime::RESTART_BACKOFF_MS),
    ),
    ("supervision.hang_frames", Ok(runtime::HANG_FRAMES)),
    ("stage_faults", Ok(runtime::STAGE_FAULT_COUNT)),
    ("stage_faults[].frame", Err("below the run's frame count")),
    ("stage_faults[].duration_ms", Ok(runtime::STALL_MS)),
    ("stage_faults[].duration_ms", Ok(runtime::DURATION_MS)),
];

/// `Ok` when `v` is within `bound`; else the [`super::FieldError`] of `field`.
pub fn check(field: &str, v: f64, bound: Bound) -> Result<(), super::FieldError> {
    bound
        .check(v)
        .map_err(|problem| super::FieldError::new(field, problem))
}

/// [`check`] for an integer.
pub fn check_int(field: &str, v: u64, bound: Bound) -> Result<(), super::FieldError> {
    bound
        .check_int(v)
        .map_err(|problem| super::FieldError::new(field, problem))
}
