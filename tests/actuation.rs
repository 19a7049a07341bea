//! The realistic world's actuators are not driven rail to rail: on held-out fault-free flights
//! of the paper's helix, every method keeps its motor commands off the speed range's ends in
//! almost every frame, keeps its ESCs off their torque limit in most, and asks no motor for
//! more torque than it has.
//!
//! Figures printed with `cargo test --release -p octo-tests --test actuation -- --nocapture`.

use octo::sim::simulate_flight;
use octo_tests::workspace_root;
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};

/// Held out: neither the FDD calibration's seeds, the controllers' tuning seed (7) nor the
/// README campaigns' (1).
const HELD_OUT_SEED: u64 = 9;
/// Worlds flown per method.
const WORLDS: u64 = 3;
/// Seconds of the helix flown: past the take-off transient and a quarter of a helix turn.
const DURATION_S: f64 = 40.0;
/// Largest share of frames with some motor command at 0 or at the top of the speed range.
const RAIL_FRACTION_MAX: f64 = 0.05;
/// Largest share of frames with some motor at its torque limit: about twice the largest
/// measured, 0.082 (sta and hybrid, world 1; 0.007–0.082 over all fifteen flights). Before the
/// yaw loop compensated the rotors' reaction it was 0.77–0.97 for every method.
const TORQUE_LIMITED_FRACTION_MAX: f64 = 0.15;

/// Proves no method chatters rail to rail in the realistic world without faults: on
/// [`WORLDS`] held-out worlds each, every method's rail fraction stays at most
/// [`RAIL_FRACTION_MAX`], its torque-limited share at most [`TORQUE_LIMITED_FRACTION_MAX`] and
/// its largest motor torque within the drawn motors' limit. (With the rotor inertia behind an
/// unlimited torque, some motor sat on a rail in 62–100 % of the frames for every method; with
/// the torque limit but no reaction compensation, some ESC sat at its limit in 77–97 %.)
#[test]
fn fault_free_realistic_flights_keep_the_motors_off_the_rails() {
    let s = Scenario::load(&workspace_root().join("launch/campaigns/realistic-fault-free.toml"))
        .unwrap()
        .with_duration_s(DURATION_S)
        .unwrap();
    let flights: Vec<(Method, u64)> = Method::ALL
        .iter()
        .flat_map(|m| (0..WORLDS).map(move |k| (*m, k)))
        .collect();
    let results = octo_tests::map_on_two_threads(&flights, |&(method, k)| {
        let f = Flight::draw(&s, flight_seed(HELD_OUT_SEED, &s.name, k));
        let q_max = f
            .world
            .rotors
            .iter()
            .map(|r| r.torque_max_n_m)
            .fold(0.0, f64::max);
        let summary = simulate_flight(&f, method).unwrap().summary;
        (method, k, q_max, summary)
    });
    let mut failures = Vec::new();
    for (method, k, q_max, summary) in &results {
        let a = &summary.actuation;
        println!(
            "{method:<12} world {k}: rail {:.4}, torque-limited {:.4}, max torque {:.3} N·m (limit {q_max:.3}), \
             speed tracking rms {:.1} rad/s, max yaw rate {:.3} rad/s, max error {:.3} m",
            a.rail_fraction,
            a.torque_limited_fraction,
            a.max_motor_torque_n_m,
            a.rms_speed_tracking_rad_s,
            a.max_yaw_rate_rad_s,
            summary.tracking.max_error_m
        );
        if summary.crashed
            || a.rail_fraction > RAIL_FRACTION_MAX
            || a.torque_limited_fraction > TORQUE_LIMITED_FRACTION_MAX
            || a.max_motor_torque_n_m > q_max * (1.0 + 1e-9)
        {
            failures.push(format!(
                "{method} world {k}: {a:?}, crashed at {:?} s",
                summary.crash_t_s
            ));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}
