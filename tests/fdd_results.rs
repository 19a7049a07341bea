//! The active-FTC acceptance runs: fault isolation for every motor, false alarms, and the
//! paper's successive total losses with the three FDD methods. In-process, full physics;
//! behaviour only, no wall-clock assertions.

use octo::sim::{SimConfig, simulate, simulate_with};
use octo_fdd::{DEFAULT_THRESHOLDS_RAD, DetectorConfig, ENVELOPE_RATE_RAD_S};
use octo_tests::scenario;
use shared_types::scenario::{Method, Scenario};

const FDD_METHODS: [Method; 3] = [Method::AftcOnline, Method::AftcOffline, Method::Hybrid];

fn helix_with_one_loss(motor: u8, t_s: f64) -> Scenario {
    octo::compare::single_loss(
        &Scenario::load(&scenario("fault-free")).unwrap(),
        motor,
        t_s,
    )
}

/// Proves that each of the 8 motors failing alone, at two different times on the helix, is
/// isolated correctly by every FDD method (48 flights), within 250 ms, with a median below
/// 100 ms — and that no other motor is ever declared failed.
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
        let median = (delays[7] + delays[8]) / 2.0;
        let max = delays[15];
        assert!(median < 0.100, "{method}: median delay {median}");
        assert!(max < 0.250, "{method}: max delay {max}");
        assert!(delays[0] > 0.0);
    }
}

/// Proves there is no false alarm over the 400 s fault-free and motor-noise flights, and that
/// the thresholds keep their stated margin of 3 over the residuals those flights produce.
#[test]
fn no_false_alarm_in_fault_free_and_motor_noise_flights() {
    let open = SimConfig {
        fdd: DetectorConfig {
            threshold_rad: [f64::INFINITY; 3],
            ..Default::default()
        },
        ..Default::default()
    };
    for name in ["fault-free", "motor-noise"] {
        let s = Scenario::load(&scenario(name)).unwrap();
        for method in FDD_METHODS {
            let r = simulate(&s, method).unwrap();
            assert_eq!(
                r.summary.false_alarms, 0,
                "{name} {method}: {:?}",
                r.detections
            );
            assert!(r.detections.is_empty());
            let peaks = simulate_with(&s, method, &open).unwrap();
            for row in peaks.timeseries.rows.iter().filter(|row| row.t_s() >= 1.0) {
                for (k, (r, th)) in row
                    .residual_rad()
                    .iter()
                    .zip(DEFAULT_THRESHOLDS_RAD)
                    .enumerate()
                {
                    assert!(
                        3.0 * r.abs() <= th,
                        "{name} {method} axis {k} at {} s",
                        row.t_s()
                    );
                }
            }
        }
    }
}

/// Proves the three FDD methods fly the paper's four successive total losses: not crashed,
/// every fault detected and isolated correctly, deviation under 25 cm after each — and that
/// the flight stays inside the envelope the observer's convergence proof assumes.
#[test]
fn fdd_methods_survive_the_successive_total_losses() {
    let s = Scenario::load(&scenario("total-loss")).unwrap();
    for method in FDD_METHODS {
        let r = simulate(&s, method).unwrap();
        assert!(!r.summary.crashed, "{method}");
        assert_eq!(r.summary.false_alarms, 0, "{method}: {:?}", r.detections);
        for f in &r.summary.faults {
            assert_eq!(f.isolated_motor, Some(f.motor), "{method}: {f:?}");
            assert!(f.max_deviation_m < 0.25, "{method}: {f:?}");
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
