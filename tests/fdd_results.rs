//! The active-FTC acceptance runs: fault isolation for every motor, false alarms, and the
//! paper's successive total losses with the three FDD methods. In-process, full physics;
//! behaviour only, no wall-clock assertions.

use octo::sim::simulate;
use octo_fdd::ENVELOPE_RATE_RAD_S;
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

/// Proves the three FDD methods fly the paper's four successive total losses: not crashed,
/// every fault detected and isolated correctly, deviation after each within 2× the measured
/// figure — and that the flight stays inside the envelope the observer's convergence proof
/// assumes (measured largest body rate 1.46 rad/s aftc-*, 1.55 rad/s hybrid; envelope 2).
#[test]
fn fdd_methods_survive_the_successive_total_losses() {
    let s = Scenario::load(&scenario("total-loss")).unwrap();
    for method in FDD_METHODS {
        // measured largest deviation after a loss 19.92 mm (aftc-online; 13.8–19.9 mm),
        // 21.71 mm (aftc-offline; 15.1–21.7 mm) and 42.65 mm (hybrid; 8.4 mm after the first,
        // 42.7 mm after the second, 19.4–31.8 mm after the last two) (octo sim, total-loss,
        // seed 1, the FDD with speed tracking and the rotors' momentum, thresholds calibrated
        // for the realistic world); bound 2×.
        let bound_m = match method {
            Method::Hybrid => 0.085,
            Method::AftcOnline => 0.040,
            _ => 0.044,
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

/// Documents (and guards) what partial losses do in the ideal world with the thresholds
/// calibrated for the realistic one: the 20 % and 40 % losses stay below them (the
/// controller flies through), the 60 and 80 % losses are detected and isolated to the right
/// motor. (With the ideal world's former thresholds, 40 % was isolated too: the price of
/// thresholds that hold under noise.)
#[test]
fn partial_losses_from_60_percent_are_isolated() {
    let s = Scenario::load(&scenario("partial-loss")).unwrap();
    for method in FDD_METHODS {
        let r = simulate(&s, method).unwrap();
        assert!(!r.summary.crashed);
        assert_eq!(r.summary.false_alarms, 0, "{method}");
        let f = &r.summary.faults;
        assert_eq!(f[0].isolated_motor, None, "{method}: 20 % on motor 1");
        assert_eq!(f[1].isolated_motor, None, "{method}: 40 % on motor 5");
        for fault in &f[2..] {
            assert_eq!(
                fault.isolated_motor,
                Some(fault.motor),
                "{method}: {fault:?}"
            );
        }
    }
}

/// Held-out flights of the realistic world: campaign seed [`HELD_OUT_SEED`] — neither the FDD
/// calibration's seeds (`services/fdd/calibration.toml`), the controllers' tuning seed (7) nor the README campaigns' (1).
const HELD_OUT_SEED: u64 = 9;

/// Flies `flights` worlds of the shipped campaign scenario `name` (seed [`HELD_OUT_SEED`])
/// with `method`, in parallel, and returns the summaries.
fn held_out(name: &str, method: Method, flights: u64) -> Vec<shared_types::metrics::Summary> {
    let path = octo_tests::workspace_root().join(format!("launch/campaigns/{name}.toml"));
    let s = Scenario::load(&path).unwrap();
    let worlds: Vec<u64> = (0..flights).collect();
    octo_tests::map_on_two_threads(&worlds, |&k| {
        let seed = shared_types::flight::flight_seed(HELD_OUT_SEED, &s.name, k);
        let f = shared_types::flight::Flight::draw(&s, seed);
        octo::sim::simulate_flight(&f, method).unwrap().summary
    })
}

/// What a set of single-fault flights measured.
#[derive(Debug, Default)]
struct Figures {
    faults: u32,
    isolated: u32,
    wrong: u32,
    /// Of the wrong isolations, those that named the coaxial partner.
    wrong_partner: u32,
    withheld: u32,
    /// Of the correct isolations, those reached by revising a wrong one (the partner first).
    revised: u32,
    crashed: u32,
    /// Fault to correct isolation, s (a revised one's revision), of the correct isolations.
    delays_s: Vec<f64>,
    /// |ε̂ − ε| of the correct isolations.
    loss_errors: Vec<f64>,
}

fn figures(summaries: &[shared_types::metrics::Summary]) -> Figures {
    let mut f = Figures::default();
    for s in summaries {
        f.crashed += u32::from(s.crashed);
        for fault in s.faults.iter().filter(|x| x.can_be_detected()) {
            f.faults += 1;
            if fault.withheld_motors.is_some() {
                f.withheld += 1;
            }
            match fault.isolated_motor {
                Some(m) if m == fault.motor => {
                    f.isolated += 1;
                    let correct_s = match fault.revised_from_motor {
                        Some(_) => {
                            f.revised += 1;
                            fault.revised_s.unwrap()
                        }
                        None => fault.isolated_s.unwrap(),
                    };
                    f.delays_s.push(correct_s - fault.t_s);
                    if let (Some(e), Some(l)) = (fault.loss_estimate, fault.loss) {
                        f.loss_errors.push((e - l).abs());
                    }
                }
                Some(m) => {
                    f.wrong += 1;
                    if m == shared_types::metrics::recorder::coaxial_partner(fault.motor) {
                        f.wrong_partner += 1;
                    }
                }
                None => {}
            }
        }
    }
    f.delays_s.sort_by(f64::total_cmp);
    f.loss_errors.sort_by(f64::total_cmp);
    f
}

/// The q-quantile (nearest rank) of sorted values.
fn quantile(sorted: &[f64], q: f64) -> f64 {
    sorted[((sorted.len() - 1) as f64 * q).round() as usize]
}

/// Proves, on held-out realistic worlds (seed 9), what docs/campaigns.md and docs/fdd.md
/// state of a single random total loss and of a partial loss for the FDD methods, guarded
/// near the measured figures (printed by the test; measured with `cargo test --release -p octo-tests --test
/// fdd_results held_out -- --nocapture`): see the constants.
#[test]
fn held_out_realistic_single_losses_are_isolated_and_estimated() {
    let mut failures = Vec::new();
    for method in [Method::AftcOnline, Method::Hybrid] {
        let total = figures(&held_out("random-total-loss", method, 40));
        let partial = figures(&held_out("random-partial-loss", method, 40));
        println!("{method} total {total:?}");
        println!("{method} partial {partial:?}");
        let p95 = quantile(&total.delays_s, 0.95);
        let median_error = quantile(&partial.loss_errors, 0.5);
        println!(
            "{method}: total isolated {}/{} (revised {}) wrong {} (partner {}) withheld {} crashed {} p95 {:.3} s; partial isolated {}/{} median |ε̂−ε| {:.3}",
            total.isolated,
            total.faults,
            total.revised,
            total.wrong,
            total.wrong_partner,
            total.withheld,
            total.crashed,
            p95,
            partial.isolated,
            partial.faults,
            median_error
        );
        if total.isolated * 100 < TOTAL_ISOLATED_PERCENT_MIN * total.faults
            || p95 > TOTAL_P95_MAX_S
            || partial.isolated * 100 < PARTIAL_ISOLATED_PERCENT_MIN * partial.faults
            || median_error > PARTIAL_MEDIAN_ERROR_MAX
        {
            failures.push(format!("{method}: total {total:?}, partial {partial:?}"));
        }
    }
    assert!(failures.is_empty(), "{failures:#?}");
}

/// Proves the FDD raises few false alarms on held-out realistic fault-free flights (seed 9):
/// at most [`FALSE_ALARMS_MAX`] over 10 flights of 400 s per method.
#[test]
fn held_out_realistic_fault_free_flights_raise_few_false_alarms() {
    for method in FDD_METHODS {
        let runs = held_out("realistic-fault-free", method, 10);
        let alarms: u32 = runs.iter().map(|s| s.false_alarms).sum();
        println!("{method}: {alarms} false alarms in 10 flights");
        assert!(alarms <= FALSE_ALARMS_MAX, "{method}: {alarms}");
    }
}

// Bounds of the held-out tests. Measured (40 worlds per scenario and method, seed 9, the
// shipped calibration, the FDD with speed tracking, the rotors' momentum in the observer and
// revisable declarations): total losses isolated correctly 39/40 by aftc-online (6 of them
// after revising a wrong partner) and 38/40 by hybrid (4 revised); 1 and 2 wrong partners left;
// 4 and 15 of the flights crash; fault to correct isolation p95 0.146 s and 0.238 s; partial
// 40–80 % losses isolated 36/40 and 38/40, median |ε̂ − ε| 0.101 and 0.117; 0 false alarms in
// 10 fault-free 400 s flights per FDD method. Before speed tracking and revision the same test
// measured 23/40 and 19/40 total (every wrong one a partner, never revised), 23/40 and 25/40
// partial. Bounds: the isolated shares about two binomial standard deviations (≈ 7 points at
// 95 %) below the smaller measured ones, rounded down; the p95 and the median error 2× the
// larger.
const TOTAL_ISOLATED_PERCENT_MIN: u32 = 85;
const TOTAL_P95_MAX_S: f64 = 0.48;
const PARTIAL_ISOLATED_PERCENT_MIN: u32 = 80;
const PARTIAL_MEDIAN_ERROR_MAX: f64 = 0.24;
const FALSE_ALARMS_MAX: u32 = 2;
