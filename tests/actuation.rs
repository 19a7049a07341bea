//! The realistic world's actuators are not driven rail to rail: on held-out fault-free flights
//! of the paper's helix, every method keeps its motor commands off the speed range's ends in
//! almost every frame, keeps its ESCs off their torque limit in most, and asks no motor for
//! more torque than it has. And the take-off from the gear is clean: every method leaves the
//! ground once, without tipping back onto a foot or an alarm.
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
/// measured, 0.031 (sta and hybrid, world 1; 0.0001–0.031 over all fifteen flights). Before
/// the velocity filter it was up to 0.082; before the yaw loop compensated the rotors'
/// reaction, 0.77–0.97 for every method.
const TORQUE_LIMITED_FRACTION_MAX: f64 = 0.06;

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

/// Worlds of the take-off test per method.
const TAKEOFF_WORLDS: u64 = 20;
/// Seconds of the take-off test: the gear unloads within about 0.1 s, the position loop has
/// its full authority (0.25 m up) at about 2.5 s.
const TAKEOFF_S: f64 = 6.0;

/// Largest roll or pitch residual of the FDD's observer from 0.1 s to the end of the take-off
/// test, rad: the ground's push on a vehicle that pivots on a foot shows there. Measured with
/// the take-off phase: at most 0.033 over the 60 FDD flights; flown with the helix's tilt
/// reference from the first frame, 0.059–0.070 (so the bound sits between them).
const TAKEOFF_RESIDUAL_MAX_RAD: f64 = 0.045;
/// The gear settles in the first frames (the flight starts with the gear uncompressed and the
/// rotors at hover speed) and the observer's filter with it, s.
const SETTLING_S: f64 = 0.1;

/// Proves a flight that starts on its gear takes off cleanly: on [`TAKEOFF_WORLDS`] held-out
/// realistic worlds, every method lifts off without a crash or a false alarm, and the FDD's
/// observer sees no push of the ground (roll and pitch residuals at most
/// [`TAKEOFF_RESIDUAL_MAX_RAD`]). A foot may brush the ground as the vehicle tilts into the
/// wind at lift-off (a touchdown rising, listed in the summary); only a strike or a hard one
/// is a crash. (Flown with the helix's tilt reference from
/// the first frame, the vehicle pivoted on a foot, the residuals reached 0.059–0.070 rad and
/// `hybrid` crashed 6 of 200 campaign flights between 2.0 and 3.6 s; with the horizontal loop
/// off until the altitude had risen 5 cm, a vehicle light on its gear in a strong wind slid a
/// metre and struck a propeller at lift-off.)
#[test]
fn a_flight_that_starts_on_its_gear_lifts_off_cleanly() {
    let s = Scenario::load(&workspace_root().join("launch/campaigns/realistic-fault-free.toml"))
        .unwrap()
        .with_duration_s(TAKEOFF_S)
        .unwrap();
    assert!(s.stage_world().starts_landed);
    let header = octo_plant::timeseries::header();
    let column = |name: &str| header.iter().position(|h| h == name).unwrap();
    let (t, r_roll, r_pitch) = (column("t_s"), column("r_roll_rad"), column("r_pitch_rad"));
    let flights: Vec<(Method, u64)> = Method::ALL
        .iter()
        .flat_map(|m| (0..TAKEOFF_WORLDS).map(move |k| (*m, k)))
        .collect();
    let results = octo_tests::map_on_two_threads(&flights, |&(method, k)| {
        let f = Flight::draw(&s, flight_seed(HELD_OUT_SEED, "takeoff", k));
        let r = simulate_flight(&f, method).unwrap();
        let residual = r
            .timeseries
            .rows
            .iter()
            .filter(|row| row.0[t] >= SETTLING_S)
            .map(|row| row.0[r_roll].abs().max(row.0[r_pitch].abs()))
            .fold(0.0, f64::max);
        (method, k, residual, r.summary)
    });
    let worst = results.iter().map(|r| r.2).fold(0.0, f64::max);
    println!("largest roll/pitch residual after {SETTLING_S} s: {worst:.4} rad");
    let failures: Vec<String> = results
        .iter()
        .filter(|(_, _, residual, s)| {
            s.crashed || s.false_alarms > 0 || *residual > TAKEOFF_RESIDUAL_MAX_RAD
        })
        .map(|(method, k, residual, s)| {
            format!(
                "{method} world {k}: residual {residual:.4} rad, crashed {:?}, touchdowns {:?}, \
                 false alarms {}",
                s.crash_t_s, s.touchdowns, s.false_alarms
            )
        })
        .collect();
    assert!(failures.is_empty(), "{failures:#?}");
}
