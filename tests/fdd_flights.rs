//! The flights the FDD thresholds (`octo_fdd::DEFAULT_THRESHOLDS_RAD`) are calibrated on, and
//! the held-out flights they are judged on — defined once, for
//! `launch/examples/calibrate_fdd.rs` (which flies only [`calibration_flights`]) and
//! `tests/fdd_results.rs` (which checks the thresholds' margin on [`evaluation_flights`]
//! only). Both include this file by path; it needs nothing but `shared-types`.
//!
//! Fault-free flights without sensor noise are deterministic whatever the seed, so the
//! held-out set varies the seed of the noisy motor (new noise draws) and the trajectory.

use shared_types::scenario::Scenario;

/// Seeds of the calibration flights: the shipped `fault-free` and `motor-noise` scenarios'.
pub const CALIBRATION_SEEDS: [u64; 1] = [1];

/// Seeds of the held-out flights. None of them is a calibration seed.
pub const EVALUATION_SEEDS: [u64; 5] = [2, 3, 4, 5, 6];

const FAULT_FREE: &str = include_str!("../launch/scenarios/fault-free.toml");
const MOTOR_NOISE: &str = include_str!("../launch/scenarios/motor-noise.toml");

/// A 400 s hover at 5 m.
const HOVER: &str = "name = \"hover\"\nduration_s = 400.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 5.0]\n";

/// A 400 s helix of another radius, centre and rate than the paper's (its reference
/// accelerations are 2.4 times the paper helix's).
const OTHER_HELIX: &str = "name = \"helix-r3\"\nduration_s = 400.0\n[trajectory]\nkind = \"helix\"\nradius_m = 3.0\ncenter_m = [-2.0, 4.0]\nangular_rate_rad_s = 0.1\n";

fn parse(text: &str) -> Scenario {
    Scenario::from_toml_str(text).unwrap_or_else(|e| panic!("built-in scenario: {e}"))
}

/// `text` with motor `motor` noisy (σ = 100 rad/s, the shipped motor-noise scenario's) from
/// 200 s, seeded `seed`, named `name`.
fn with_noisy_motor(text: &str, motor: u8, seed: u64, name: &str) -> Scenario {
    let mut s = parse(&format!(
        "{text}[[faults]]\nt_s = 200.0\nmotor = {motor}\nnoise_sigma_rad_s = 100.0\n"
    ));
    s.seed = seed;
    s.name = name.to_string();
    s
}

/// The flights `calibrate_fdd` takes the residual peaks of: the shipped fault-free and
/// motor-noise scenarios, with each calibration seed.
pub fn calibration_flights() -> Vec<Scenario> {
    CALIBRATION_SEEDS
        .iter()
        .flat_map(|&seed| {
            [FAULT_FREE, MOTOR_NOISE].map(|text| {
                let mut s = parse(text);
                s.seed = seed;
                s.name = format!("{}-seed-{seed}", s.name);
                s
            })
        })
        .collect()
}

/// The held-out flights: the shipped motor-noise scenario with each evaluation seed; 100 s of
/// the fault-free hover and other helix; the hover with motor 1 noisy and the other helix with
/// motor 6 noisy (the coaxial partner of another arm), on the first two evaluation seeds.
pub fn evaluation_flights() -> Vec<Scenario> {
    let mut flights: Vec<Scenario> = EVALUATION_SEEDS
        .iter()
        .map(|&seed| {
            let mut s = parse(MOTOR_NOISE);
            s.seed = seed;
            s.name = format!("motor-noise-seed-{seed}");
            s
        })
        .collect();
    // Fault-free, 100 s is enough: the residual of a healthy vehicle stays at its floor
    // (≤ 7e-7 rad on the paper's helix) and the other helix turns 1.6 times round.
    for text in [HOVER, OTHER_HELIX] {
        let mut s = parse(text);
        s.duration_s = 100.0;
        flights.push(s);
    }
    let [a, b, ..] = EVALUATION_SEEDS;
    flights.push(with_noisy_motor(
        HOVER,
        1,
        a,
        &format!("hover-motor-1-noise-seed-{a}"),
    ));
    flights.push(with_noisy_motor(
        OTHER_HELIX,
        6,
        b,
        &format!("helix-r3-motor-6-noise-seed-{b}"),
    ));
    flights
}
