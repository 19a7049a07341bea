//! The seed paper's Section 3 experiments, run in-process on the full 400 s scenarios, with
//! the acceptance bounds of the foundation issue. These assert flight behaviour (deviations,
//! crashes), never wall-clock time.

use octo::sim::{simulate, simulate_with_gains};
use octo_controller::gains::Gains;
use octo_tests::scenario;
use shared_types::metrics::Summary;
use shared_types::scenario::{Method, Scenario};

fn run(name: &str, method: Method) -> Summary {
    let s = Scenario::load(&scenario(name)).unwrap();
    simulate(&s, method).unwrap().summary
}

/// Proves the STA tracks the fault-free helix within 2 cm after the take-off transient.
#[test]
fn sta_tracks_the_fault_free_helix_within_2_cm() {
    let s = run("fault-free", Method::Sta);
    assert!(!s.crashed);
    assert!(s.tracking.max_error_m < 0.02, "{:?}", s.tracking);
}

/// Proves the STA survives the four successive total losses (motors 1, 5, 3, 7), deviating
/// less than 25 cm after each and returning into the recovery band every time.
#[test]
fn sta_survives_four_successive_total_losses() {
    let s = run("total-loss", Method::Sta);
    assert!(!s.crashed, "crashed at {:?}", s.crash_t_s);
    assert_eq!(s.faults.len(), 4);
    for f in &s.faults {
        assert!(f.max_deviation_m < 0.25, "{f:?}");
        assert!(f.recovery_s.is_some(), "never recovered: {f:?}");
    }
    // The faults really happened: the deviations are visible above fault-free tracking.
    assert!(
        s.faults.iter().all(|f| f.max_deviation_m > 0.005),
        "{:?}",
        s.faults
    );
}

/// Proves the STA stays within 15 cm through partial losses and a noisy motor.
#[test]
fn sta_stays_within_15_cm_under_partial_loss_and_motor_noise() {
    for name in ["partial-loss", "motor-noise"] {
        let s = run(name, Method::Sta);
        assert!(!s.crashed, "{name}");
        assert!(s.tracking.max_error_m < 0.15, "{name}: {:?}", s.tracking);
    }
}

/// Proves the errata of `docs/paper-errata.md` §7: with the paper's gains (γ₁ = γ₂ = 5,
/// α = diag(42, 26, 26, 26), δ = 0.05) the reference vehicle does not survive the first total
/// loss — which is why this project tunes its own gains.
#[test]
fn the_papers_gains_lose_the_vehicle_after_a_total_loss() {
    let mut s = Scenario::load(&scenario("total-loss")).unwrap();
    s.duration_s = 90.0;
    s.faults.retain(|f| f.t_s < 90.0);
    let mut g = Gains::default();
    for (axis, sta) in g.sta.iter_mut().enumerate() {
        sta.alpha = if axis == 0 { 42.0 } else { 26.0 };
        sta.gamma1 = 5.0;
        sta.gamma2 = 5.0;
        sta.smoothing = 0.05;
    }
    let r = simulate_with_gains(&s, Method::Sta, g).unwrap().summary;
    assert!(r.crashed, "{:?}", r.faults);
    let t = r.crash_t_s.unwrap();
    assert!(t > 75.0, "crashed at {t} s, before the fault");
}

/// Proves the in-process simulator is deterministic: two runs of a noisy scenario produce
/// identical summaries (apart from measured compute time) and digests.
#[test]
fn in_process_runs_replay_bit_for_bit() {
    let mut s = Scenario::load(&scenario("motor-noise")).unwrap();
    s.duration_s = 205.0;
    s.sensors.position_sigma_m = 0.001;
    let mut a = simulate(&s, Method::Sta).unwrap().summary;
    let mut b = simulate(&s, Method::Sta).unwrap().summary;
    a.compute = Default::default();
    b.compute = Default::default();
    assert_eq!(a, b);
    s.seed += 1;
    let c = simulate(&s, Method::Sta).unwrap().summary;
    assert_ne!(
        a.trajectory_digest, c.trajectory_digest,
        "the seed reaches the noise"
    );
}
