//! The active-FTC acceptance runs: fault isolation for every motor, false alarms, and the
//! paper's successive total losses with the three FDD methods. In-process, full physics;
//! behaviour only, no wall-clock assertions.

use octo::sim::simulate;
use octo_fdd::{DEFAULT_THRESHOLDS_RAD, ENVELOPE_RATE_RAD_S};
use octo_tests::scenario;
use shared_types::scenario::{Method, Scenario};

#[path = "fdd_flights.rs"]
mod fdd_flights;

const FDD_METHODS: [Method; 3] = [Method::AftcOnline, Method::AftcOffline, Method::Hybrid];

fn helix_with_one_loss(motor: u8, t_s: f64) -> Scenario {
    octo::compare::single_loss(
        &Scenario::load(&scenario("fault-free")).unwrap(),
        motor,
        t_s,
    )
}

/// Proves that each of the 8 motors failing alone, at two different times on the helix, is
/// isolated correctly by every FDD method (48 flights) within 100 ms — and that no other
/// motor is ever declared failed.
#[test]
fn every_single_total_loss_is_isolated_quickly_and_correctly() {
    for method in FDD_METHODS {
        let mut delays = Vec::new();
        for motor in 1..=8u8 {
            for t_s in [40.0, 130.0] {
                let r = simulate(&helix_with_one_loss(motor, t_s), method).unwrap();
                let f = &r.summary.faults[0];
                assert!(!r.summary.crashed, "{method} motor {motor} at {t_s}");
                assert_eq!(
                    f.isolated_motor,
                    Some(motor),
                    "{method} motor {motor} at {t_s}: {:?}",
                    r.detections
                );
                assert_eq!(
                    r.summary.false_alarms, 0,
                    "{method} motor {motor} at {t_s}: {:?}",
                    r.detections
                );
                delays.push(f.detection_delay_s.unwrap());
            }
        }
        delays.sort_by(f64::total_cmp);
        let (min, max) = (delays[0], delays[15]);
        // measured 51 ms for every motor and time (aftc-online, aftc-offline), 48 ms (hybrid)
        // (octo sim, fault-free helix, seed 1); bound 100 ms ≈ 2×.
        assert!(max < 0.100, "{method}: max delay {max}");
        assert!(min > 0.0, "{method}: min delay {min}");
    }
}

/// Smallest margin threshold / peak |residual| the thresholds must keep over the held-out
/// flights. Measured (every frame from 1 s, `cargo test --release -p octo-tests --test
/// fdd_results`, printed on failure): roll 2.73, pitch 2.73 (motor-noise seed 6, hybrid), yaw
/// 2.69 (motor-noise seed 6, aftc-online); the largest 3.62. The thresholds are 3 × the
/// calibration flights' peaks (rounded up), so those flights give 3.0 by construction; on new
/// noise draws the margin is 2.7–3.6, not 3. The bound asks for a factor of 2.
const HELD_OUT_MARGIN: f64 = 2.0;

/// Proves the thresholds raise no false alarm and keep a margin of [`HELD_OUT_MARGIN`] over
/// the residuals of flights no calibration saw (`fdd_flights::evaluation_flights`: the
/// motor-noise scenario with the evaluation seeds, a hover and another helix, fault-free and
/// with a noisy motor), flown by every FDD method and checked on every frame.
#[test]
fn the_thresholds_keep_a_margin_of_2_over_held_out_flights_without_a_false_alarm() {
    let flights = fdd_flights::evaluation_flights();
    for s in &flights {
        assert!(
            !fdd_flights::CALIBRATION_SEEDS.contains(&s.seed) || s.faults.is_empty(),
            "{} is flown with a calibration seed",
            s.name
        );
    }
    let worst = std::thread::scope(|scope| {
        let runs: Vec<_> = FDD_METHODS
            .map(|method| {
                let flights = &flights;
                scope.spawn(move || {
                    let mut worst: [(f64, String); 3] = Default::default();
                    for w in &mut worst {
                        w.0 = f64::INFINITY;
                    }
                    for s in flights {
                        let mut s = s.clone();
                        s.output.timeseries_every_frames = 1;
                        let r = simulate(&s, method).unwrap();
                        assert_eq!(r.summary.false_alarms, 0, "{} {method}", s.name);
                        assert!(
                            r.detections.is_empty(),
                            "{} {method}: {:?}",
                            s.name,
                            r.detections
                        );
                        for row in r.timeseries.rows.iter().filter(|row| row.t_s() >= 1.0) {
                            for (k, (r, th)) in row
                                .residual_rad()
                                .iter()
                                .zip(DEFAULT_THRESHOLDS_RAD)
                                .enumerate()
                            {
                                let margin = th / r.abs();
                                if margin < worst[k].0 {
                                    worst[k] =
                                        (margin, format!("{} {method} at {} s", s.name, row.t_s()));
                                }
                            }
                        }
                    }
                    worst
                })
            })
            .into_iter()
            .collect();
        runs.into_iter()
            .map(|h| h.join().unwrap())
            .collect::<Vec<_>>()
    });
    for (k, axis) in ["roll", "pitch", "yaw"].iter().enumerate() {
        let (margin, at) = worst
            .iter()
            .map(|w| &w[k])
            .min_by(|a, b| a.0.total_cmp(&b.0))
            .unwrap();
        assert!(
            *margin >= HELD_OUT_MARGIN,
            "{axis}: margin {margin:.3} ({at})"
        );
        println!("{axis}: smallest margin {margin:.3} ({at})");
    }
}

/// Proves the held-out flights are held out: none of them is a calibration flight, and the
/// two seed sets are disjoint.
#[test]
fn no_evaluation_flight_is_a_calibration_flight() {
    let calibration = fdd_flights::calibration_flights();
    assert!(!calibration.is_empty());
    for s in fdd_flights::evaluation_flights() {
        assert!(
            !calibration.contains(&s),
            "{} is a calibration flight",
            s.name
        );
    }
    for seed in fdd_flights::EVALUATION_SEEDS {
        assert!(
            !fdd_flights::CALIBRATION_SEEDS.contains(&seed),
            "seed {seed}"
        );
    }
}

/// Proves the three FDD methods fly the paper's four successive total losses: not crashed,
/// every fault detected and isolated correctly, deviation after each within 2× the measured
/// figure — and that the flight stays inside the envelope the observer's convergence proof
/// assumes (measured largest body rate 1.46 rad/s aftc-*, 1.79 rad/s hybrid; envelope 2).
#[test]
fn fdd_methods_survive_the_successive_total_losses() {
    let s = Scenario::load(&scenario("total-loss")).unwrap();
    for method in FDD_METHODS {
        // measured largest deviation after a loss 8.37 mm (aftc-online, aftc-offline; the four
        // losses 6.9–8.4 mm) and 1.81 mm (hybrid; 1.68–1.81 mm) (octo sim, total-loss,
        // seed 1); bound 2×.
        let bound_m = if method == Method::Hybrid {
            0.0036
        } else {
            0.0167
        };
        let r = simulate(&s, method).unwrap();
        assert!(!r.summary.crashed, "{method}");
        assert_eq!(r.summary.false_alarms, 0, "{method}: {:?}", r.detections);
        for f in &r.summary.faults {
            assert_eq!(f.isolated_motor, Some(f.motor), "{method}: {f:?}");
            assert!(f.max_deviation_m < bound_m, "{method}: {f:?}");
        }
        let max_rate = r
            .timeseries
            .rows
            .iter()
            .flat_map(|row| row.body_rate_rad_s().map(f64::abs))
            .fold(0.0, f64::max);
        assert!(
            max_rate < ENVELOPE_RATE_RAD_S,
            "{method}: body rate {max_rate} rad/s"
        );
    }
}

/// Documents (and guards) what partial losses do: the 20 % loss stays below the thresholds,
/// the 40, 60 and 80 % losses are detected and isolated to the right motor.
#[test]
fn partial_losses_from_40_percent_are_isolated() {
    let s = Scenario::load(&scenario("partial-loss")).unwrap();
    for method in FDD_METHODS {
        let r = simulate(&s, method).unwrap();
        assert!(!r.summary.crashed);
        assert_eq!(r.summary.false_alarms, 0, "{method}");
        let f = &r.summary.faults;
        assert_eq!(f[0].isolated_motor, None, "{method}: 20 % on motor 1");
        for fault in &f[1..] {
            assert_eq!(
                fault.isolated_motor,
                Some(fault.motor),
                "{method}: {fault:?}"
            );
        }
    }
}
