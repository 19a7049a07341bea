//! One flight: a scenario with everything random fixed — the drawn vehicle, wind and sensor
//! biases ([`DrawnWorld`]) and the fault schedule — from one seed. This is what the plant
//! flies and the metrics report; the stages never see it.
//!
//! Draws come from separate ChaCha8 streams of the flight seed, so enabling one source of
//! randomness never changes another: 1 rotor-speed noise and 2 sensors (the plant's), 3 the
//! world, 4 the fault schedule, 5 turbulence (the plant's). The world always draws the same
//! number of values whatever the settings (a fraction of 0 gives the nominal value exactly),
//! so changing one setting does not reshuffle the others.

use octo_model::ROTOR_COUNT;
use octo_model::params::VehicleParams;
use rand::SeedableRng;
use rand::distr::{Distribution, StandardUniform};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

use crate::scenario::world::{MAX_GUSTS, WorldModel};
use crate::scenario::{Fault, Scenario, UnitDraw};

/// Stream of the world draw.
pub const WORLD_STREAM: u64 = 3;
/// Stream of the fault-schedule draw.
pub const FAULT_STREAM: u64 = 4;
/// Stream of the turbulence (drawn by the plant as it flies).
pub const TURBULENCE_STREAM: u64 = 5;

/// One rotor of the drawn vehicle.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawnRotor {
    /// Its Kf over the nominal Kf.
    pub thrust_scale: f64,
    /// Its Kt over the nominal Kt.
    pub drag_scale: f64,
    /// Rising motor time constant, s.
    pub time_constant_up_s: f64,
    /// Falling motor time constant, s.
    pub time_constant_down_s: f64,
    /// Maximum speed, rad/s (with a full battery).
    pub speed_max_rad_s: f64,
    /// Most torque its motor gives, N·m (0: no limit).
    pub torque_max_n_m: f64,
}

/// One discrete 1−cos gust.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawnGust {
    pub start_s: f64,
    pub duration_s: f64,
    /// Peak air velocity, world frame, m/s.
    pub peak_m_s: [f64; 3],
}

/// The world of one flight, every value drawn.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DrawnWorld {
    /// The settings it was drawn from.
    pub model: WorldModel,
    /// The real vehicle: drawn mass and inertia; its Kf, Kt, time constants and maximum speed
    /// are the nominal ones, scaled per rotor by [`DrawnWorld::rotors`].
    pub vehicle: VehicleParams,
    pub rotors: [DrawnRotor; ROTOR_COUNT],
    /// Centre-of-mass offset from the geometric centre (x, y), body frame, m.
    pub com_offset_m: [f64; 2],
    /// Steady wind: the air's velocity, world frame, m/s.
    pub steady_wind_m_s: [f64; 3],
    pub gusts: Vec<DrawnGust>,
    /// Attitude measurement bias (roll, pitch, yaw), rad.
    pub attitude_bias_rad: [f64; 3],
    /// Initial body-rate measurement bias, rad/s.
    pub rate_bias_rad_s: [f64; 3],
}

/// A scenario made concrete for one flight.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Flight {
    /// The scenario as written (its `vehicle` is the nominal one the stages use).
    pub scenario: Scenario,
    /// The flight seed: every random stream of this flight.
    pub seed: u64,
    /// The fault schedule, by start time (stable: equal times keep file order).
    pub faults: Vec<Fault>,
    pub world: DrawnWorld,
}

impl UnitDraw for ChaCha8Rng {
    fn unit(&mut self) -> f64 {
        StandardUniform.sample(self)
    }
}

fn stream(seed: u64, stream: u64) -> ChaCha8Rng {
    let mut rng = ChaCha8Rng::seed_from_u64(seed);
    rng.set_stream(stream);
    rng
}

/// `nominal · (1 + frac·u)`, u uniform in [−1, 1).
fn disperse(rng: &mut ChaCha8Rng, nominal: f64, frac: f64) -> f64 {
    nominal * (1.0 + frac * (2.0 * rng.unit() - 1.0))
}

impl DrawnWorld {
    /// Draws the world of a flight from `model` around the nominal `vehicle`.
    pub fn draw(model: &WorldModel, vehicle: &VehicleParams, duration_s: f64, seed: u64) -> Self {
        let rng = &mut stream(seed, WORLD_STREAM);
        let d = &model.dispersion;
        let mut real = *vehicle;
        real.mass_kg = disperse(rng, vehicle.mass_kg, d.mass_frac);
        for (i, nominal) in vehicle.inertia_kg_m2.iter().enumerate() {
            real.inertia_kg_m2[i] = disperse(rng, *nominal, d.inertia_frac);
        }
        let rotors = std::array::from_fn(|_| DrawnRotor {
            thrust_scale: disperse(rng, 1.0, d.thrust_coefficient_frac),
            drag_scale: disperse(rng, 1.0, d.drag_coefficient_frac),
            time_constant_up_s: disperse(
                rng,
                vehicle.motor_time_constant_up_s,
                d.motor_time_constant_frac,
            ),
            time_constant_down_s: disperse(
                rng,
                vehicle.motor_time_constant_down_s,
                d.motor_time_constant_frac,
            ),
            speed_max_rad_s: disperse(rng, vehicle.rotor_speed_max_rad_s, d.rotor_speed_max_frac),
            torque_max_n_m: model.rotor.motor_torque_max_n_m,
        });
        let com_offset_m = [
            d.com_offset_max_m * (2.0 * rng.unit() - 1.0),
            d.com_offset_max_m * (2.0 * rng.unit() - 1.0),
        ];
        let w = &model.wind;
        let speed = w.speed_min_m_s + (w.speed_max_m_s - w.speed_min_m_s) * rng.unit();
        let drawn_from = rng.unit() * 360.0;
        let from_deg = if w.from_deg < 0.0 {
            drawn_from
        } else {
            w.from_deg
        };
        let steady_wind_m_s = blowing_from(from_deg, speed);
        let mut gusts = Vec::new();
        for k in 0..MAX_GUSTS {
            let start_s = rng.unit() * duration_s;
            let duration_s = w.gust_duration_min_s
                + (w.gust_duration_max_s - w.gust_duration_min_s) * rng.unit();
            let peak = w.gust_peak_max_m_s * rng.unit();
            let from = rng.unit() * 360.0;
            if k < w.gust_count && peak > 0.0 {
                gusts.push(DrawnGust {
                    start_s,
                    duration_s,
                    peak_m_s: blowing_from(from, peak),
                });
            }
        }
        gusts.sort_by(|a, b| a.start_s.total_cmp(&b.start_s));
        let s = &model.sensors;
        let bias_max = [
            s.attitude_bias_max_roll_pitch_rad,
            s.attitude_bias_max_roll_pitch_rad,
            s.attitude_bias_max_yaw_rad,
        ];
        let attitude_bias_rad = bias_max.map(|b| b * (2.0 * rng.unit() - 1.0));
        let rate_bias_rad_s = [0; 3].map(|_| s.rate_bias_max_rad_s * (2.0 * rng.unit() - 1.0));
        // Drawn last, so that the draws above are those of a world without motor limits.
        let mut rotors = rotors;
        for r in &mut rotors {
            r.torque_max_n_m = disperse(
                rng,
                model.rotor.motor_torque_max_n_m,
                d.motor_torque_max_frac,
            );
        }
        Self {
            model: *model,
            vehicle: real,
            rotors,
            com_offset_m,
            steady_wind_m_s,
            gusts,
            attitude_bias_rad,
            rate_bias_rad_s,
        }
    }
}

/// The air velocity of a wind of `speed_m_s` blowing from `from_deg` (clockwise from north =
/// world +y; world x = east): a wind from the north moves the air towards −y.
pub fn blowing_from(from_deg: f64, speed_m_s: f64) -> [f64; 3] {
    let (s, c) = from_deg.to_radians().sin_cos();
    [-speed_m_s * s, -speed_m_s * c, 0.0]
}

impl Flight {
    /// The flight of `scenario` with seed `seed`: its world and fault schedule drawn.
    /// `octo sim` and `octo run` fly `Flight::draw(&s, s.seed)`; a campaign flies
    /// [`flight_seed`]`(campaign seed, name, k)`.
    pub fn draw(scenario: &Scenario, seed: u64) -> Self {
        let model = scenario.world.resolve();
        let world = DrawnWorld::draw(&model, &scenario.vehicle, scenario.duration_s, seed);
        let rng = &mut stream(seed, FAULT_STREAM);
        let mut faults: Vec<Fault> = scenario.faults.iter().map(|f| f.draw(rng)).collect();
        faults.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        Self {
            scenario: scenario.clone(),
            seed,
            faults,
            world,
        }
    }

    /// The flight of a scenario with its own seed (what `octo sim` and `octo run` fly).
    pub fn of(scenario: &Scenario) -> Self {
        Self::draw(scenario, scenario.seed)
    }

    /// A hash of everything drawn (world and faults): equal for every method flying the
    /// same scenario and flight.
    pub fn world_digest(&self) -> String {
        let mut h = blake3::Hasher::new();
        let text = serde_json::to_string(&(&self.world, &self.faults)).unwrap_or_default();
        h.update(text.as_bytes());
        h.finalize().to_hex()[..16].to_string()
    }
}

/// The seed of flight `k` of scenario `name` in a campaign seeded `campaign_seed`: depends on
/// these three only, so every method, job count and shard flies the same worlds.
pub fn flight_seed(campaign_seed: u64, name: &str, k: u64) -> u64 {
    let mut h = blake3::Hasher::new();
    h.update(b"octoftc flight seed v1\0");
    h.update(&campaign_seed.to_le_bytes());
    h.update(name.as_bytes());
    h.update(b"\0");
    h.update(&k.to_le_bytes());
    let bytes = h.finalize();
    let mut first = [0u8; 8];
    first.copy_from_slice(&bytes.as_bytes()[..8]);
    u64::from_le_bytes(first)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario::world::{Profile, WorldSpec};
    use crate::scenario::{FailureMode, Scenario};

    fn scenario(extra: &str) -> Scenario {
        Scenario::from_toml_str(&format!(
            "name = \"w\"\nduration_s = 100.0\nseed = 3\n[trajectory]\nkind = \"helix\"\n{extra}"
        ))
        .unwrap()
    }

    #[test]
    fn the_ideal_world_is_the_nominal_vehicle_and_keeps_the_faults() {
        let s = scenario("[[faults]]\nt_s = 75.0\nmotor = 1\nloss = 0.2\n");
        let f = Flight::of(&s);
        assert_eq!(f.world.vehicle, s.vehicle);
        assert!(f.world.rotors.iter().all(|r| r.thrust_scale == 1.0
            && r.drag_scale == 1.0
            && r.time_constant_up_s == s.vehicle.motor_time_constant_up_s
            && r.speed_max_rad_s == s.vehicle.rotor_speed_max_rad_s));
        assert_eq!(f.world.steady_wind_m_s, [0.0, 0.0, 0.0]);
        assert!(f.world.gusts.is_empty());
        assert_eq!(f.faults, vec![Fault::loss(75.0, 1, 0.2)]);
        assert_eq!(f.seed, 3);
    }

    #[test]
    fn a_realistic_world_is_drawn_within_its_ranges_and_only_from_its_seed() {
        let mut s = scenario(
            "[[faults]]\nt_s = [10.0, 90.0]\nmotor = \"any\"\nmode = \"any\"\nloss = [0.3, 1.0]\n",
        );
        s.world = WorldSpec::profile(Profile::Realistic);
        let a = Flight::draw(&s, 11);
        assert_eq!(a, Flight::draw(&s, 11));
        assert_ne!(a.world_digest(), Flight::draw(&s, 12).world_digest());
        let m = s.vehicle.mass_kg;
        assert!((a.world.vehicle.mass_kg - m).abs() <= 0.1 * m);
        assert_ne!(a.world.vehicle.mass_kg, m);
        let speed = a.world.steady_wind_m_s[0].hypot(a.world.steady_wind_m_s[1]);
        assert!(speed <= 5.0);
        assert!(a.world.gusts.len() <= 2);
        let f = a.faults[0];
        assert!((10.0..=90.0).contains(&f.t_s) && (1..=8).contains(&f.motor));
        if f.mode == FailureMode::Effectiveness {
            assert!((0.3..=1.0).contains(&f.loss.unwrap()));
        }
        // The seed, not the method or anything else, decides the draw.
        let mut other_method = s.clone();
        other_method.method = crate::scenario::Method::Hybrid;
        assert_eq!(
            Flight::draw(&other_method, 11).world_digest(),
            a.world_digest()
        );
    }

    #[test]
    fn changing_one_setting_leaves_the_other_draws_alone() {
        let mut s = scenario("");
        s.world = WorldSpec::profile(Profile::Realistic);
        let a = Flight::draw(&s, 5);
        s.world.wind.speed_max_m_s = Some(1.0);
        let b = Flight::draw(&s, 5);
        assert_eq!(a.world.vehicle, b.world.vehicle);
        assert_eq!(a.world.rotors, b.world.rotors);
        assert_eq!(a.world.attitude_bias_rad, b.world.attitude_bias_rad);
        assert_ne!(a.world.steady_wind_m_s, b.world.steady_wind_m_s);
    }

    #[test]
    fn flight_seeds_depend_on_campaign_seed_name_and_index() {
        let s = flight_seed(1, "total-loss", 0);
        assert_eq!(s, flight_seed(1, "total-loss", 0));
        assert_ne!(s, flight_seed(2, "total-loss", 0));
        assert_ne!(s, flight_seed(1, "fault-free", 0));
        assert_ne!(s, flight_seed(1, "total-loss", 1));
    }

    #[test]
    fn wind_from_the_north_blows_south() {
        let [x, y, _] = blowing_from(0.0, 2.0);
        assert!(x.abs() < 1e-12 && (y + 2.0).abs() < 1e-12);
        let [x, y, _] = blowing_from(90.0, 2.0);
        assert!((x + 2.0).abs() < 1e-12 && y.abs() < 1e-12);
    }
}
