use super::observer::*;
use super::*;
use nalgebra::Matrix2;
use octo_controller::FlightController;
use octo_model::FRAME_PERIOD_S;
use octo_model::trajectory::TrajectorySpec;
use octo_plant::{Plant, PlantState};
use shared_types::scenario::{FaultSpec, Method, SensorNoise};

#[test]
fn lyapunov_solution_satisfies_the_equation() {
    let (k1, k2) = riccati_gains(7.0);
    let a = Matrix2::new(-k1, 1.0, -k2, 0.0);
    let p = lyapunov_2x2(&a).unwrap();
    let residual = a.transpose() * p + p * a + Matrix2::identity();
    assert!(residual.norm() < 1e-12, "{residual}");
    assert!(p.symmetric_eigenvalues().min() > 0.0);
}

#[test]
fn riccati_gains_solve_the_observer_riccati_equation() {
    // A P + P Aᵀ − P Cᵀ C P / r + diag(0, q) = 0 with ω⁴ = q / r.
    let (omega, r) = (9.0_f64, 0.01);
    let q = omega.powi(4) * r;
    let (k1, k2) = riccati_gains(omega);
    // P = K·r for the C = [1 0] column; p22 from the off-diagonal equation.
    let (p11, p12) = (k1 * r, k2 * r);
    let p22 = p11 * p12 / r;
    let p = Matrix2::new(p11, p12, p12, p22);
    let a = Matrix2::new(0.0, 1.0, 0.0, 0.0);
    let c = nalgebra::RowVector2::new(1.0, 0.0);
    let are =
        a * p + p * a.transpose() - p * c.transpose() * c * p / r + Matrix2::new(0.0, 0.0, 0.0, q);
    assert!(are.norm() < 1e-9 * q, "{are}");
}

#[test]
fn default_gains_meet_thaus_condition_over_the_flight_envelope() {
    // Envelope: body rates up to 2 rad/s (tests/fdd_results.rs checks the total-loss flights
    // stay inside it).
    let p = VehicleParams::default();
    let gamma = gyroscopic_lipschitz(&p, ENVELOPE_RATE_RAD_S);
    let bound = thau_lipschitz_bound(ObserverGains::default().attitude_omega_rad_s);
    assert!(gamma < bound, "Lipschitz {gamma} vs bound {bound}");
}

#[test]
fn isolation_picks_the_motor_whose_table_ii_row_matches() {
    let d = FaultDetector::new(VehicleParams::default(), DetectorConfig::default());
    let th = DEFAULT_THRESHOLDS_RAD;
    for (i, row) in octo_model::effectiveness::PAPER_TABLE_II.iter().enumerate() {
        let r: [f64; 3] = std::array::from_fn(|k| f64::from(row[k]) * 3.0 * th[k]);
        assert_eq!(d.isolate(&r), Some(i), "motor {}", i + 1);
    }
}

/// Hover under the STA with fixed allocation, fail one motor, and check the detector names
/// it — for all eight.
#[test]
fn every_motor_failing_in_closed_loop_hover_is_isolated() {
    let params = VehicleParams::default();
    let alloc = octo_allocator::FixedAllocator::new(&params).unwrap();
    for motor in 1..=8u8 {
        let hover_at = TrajectorySpec::Hover {
            position_m: [0.0, 0.0, 50.0],
        };
        let init = PlantState::at_rest_in_hover(&params, [0.0, 0.0, 50.0]);
        let fault = FaultSpec {
            t_s: 0.5,
            motor,
            loss: Some(1.0),
            noise_sigma_rad_s: None,
        };
        let mut plant = Plant::new(params, init, &[fault], SensorNoise::default(), 0).unwrap();
        let mut ctrl = FlightController::new(Method::Sta, params, hover_at);
        let mut fdd = FaultDetector::new(params, DetectorConfig::default());
        let mut detected = None;
        for _ in 0..1500 {
            let y = plant.measure();
            let u = ctrl.step(&y, FRAME_PERIOD_S);
            let e = fdd.step(&y, FRAME_PERIOD_S);
            if e.failed_mask != 0 && detected.is_none() {
                detected = Some((e.failed_mask, e.detected_frame));
            }
            plant.step(&alloc.allocate(u.thrust_n, &u.torque_n_m));
        }
        let (mask, frame) = detected.unwrap_or_else(|| panic!("motor {motor} not detected"));
        assert_eq!(
            mask,
            1 << (motor - 1),
            "motor {motor} isolated as mask {mask:#010b}"
        );
        assert!(frame >= 500, "detected before the fault");
    }
}

#[test]
fn no_detection_in_fault_free_open_loop_hover() {
    let params = VehicleParams::default();
    let init = PlantState::at_rest_in_hover(&params, [0.0, 0.0, 50.0]);
    let hover = init.rotor_speed_rad_s;
    let mut plant = Plant::new(params, init, &[], SensorNoise::default(), 0).unwrap();
    let mut fdd = FaultDetector::new(params, DetectorConfig::default());
    for _ in 0..5000 {
        let e = fdd.step(&plant.measure(), FRAME_PERIOD_S);
        assert_eq!(e.failed_mask, 0);
        assert!(
            e.residual_rad.iter().all(|r| r.abs() < 1e-6),
            "{:?}",
            e.residual_rad
        );
        plant.step(&hover);
    }
}

/// Flies the fault-free helix (STA, fixed allocation) for `frames` frames, with a total loss of
/// `fault` at `fault_t_s` if given, showing the detector only the frames `seen` lets through —
/// as in real time, where a stage that fell behind takes the newest sample and skips the rest.
/// Returns the first (mask, frame) detected, or with `check_residuals` (0, frame) of the first
/// roll or pitch residual above its threshold.
fn fly_with_gaps(
    frames: u64,
    fault: Option<(u8, f64)>,
    seen: impl Fn(u64) -> bool,
    check_residuals: bool,
) -> Option<(u8, u64)> {
    let mut scenario = shared_types::scenario::Scenario::from_toml_str(include_str!(
        "../../../launch/scenarios/fault-free.toml"
    ))
    .unwrap();
    if let Some((motor, t_s)) = fault {
        scenario.faults.push(FaultSpec {
            t_s,
            motor,
            loss: Some(1.0),
            noise_sigma_rad_s: None,
        });
    }
    let params = scenario.vehicle;
    let alloc = octo_allocator::FixedAllocator::new(&params).unwrap();
    let mut plant = Plant::for_scenario(&scenario).unwrap();
    let mut ctrl = FlightController::new(Method::Sta, params, scenario.trajectory);
    let mut fdd = FaultDetector::new(params, DetectorConfig::default());
    for k in 0..frames {
        let y = plant.measure();
        let u = ctrl.step(&y, FRAME_PERIOD_S);
        if seen(k) {
            let e = fdd.step(&y, FRAME_PERIOD_S);
            let th = DEFAULT_THRESHOLDS_RAD;
            if check_residuals
                && (e.residual_rad[0].abs() > th[0] || e.residual_rad[1].abs() > th[1])
            {
                return Some((0, k));
            }
            if e.failed_mask != 0 {
                return Some((e.failed_mask, e.detected_frame));
            }
        }
        plant.step(&alloc.allocate(u.thrust_n, &u.torque_n_m));
    }
    None
}

#[test]
fn skipped_frames_raise_no_false_alarm() {
    // One gap of 150 frames during the take-off (a host stall while the plant catches up),
    // one of 40 later, and two frames skipped out of every seven for a second.
    let skipped = |k: u64| {
        (150..300).contains(&k)
            || (5000..5040).contains(&k)
            || ((8000..9000).contains(&k) && k % 7 < 2)
    };
    let seen = |k: u64| !skipped(k);
    // Not even a residual above threshold: the jump across a gap is not taken for a fault.
    assert_eq!(fly_with_gaps(12_000, None, seen, true), None);
}

#[test]
fn a_fault_after_skipped_frames_is_still_isolated() {
    let skipped =
        |k: u64| (150..300).contains(&k) || ((2000..2100).contains(&k) && k.is_multiple_of(3));
    let seen = |k: u64| !skipped(k);
    let (mask, frame) = fly_with_gaps(12_000, Some((6, 3.0)), seen, false).expect("not detected");
    assert_eq!(mask, 1 << 5);
    assert!(frame >= 3000, "{frame}");
    // A fault that begins inside a long gap is found after it, as the right motor.
    for motor in [1, 4, 6, 7] {
        let skipped = |k: u64| (2950..3100).contains(&k);
        let (mask, frame) = fly_with_gaps(12_000, Some((motor, 3.0)), |k| !skipped(k), false)
            .unwrap_or_else(|| panic!("motor {motor} not detected"));
        assert_eq!(mask, 1 << (motor - 1), "motor {motor}");
        assert!(frame >= 3100, "{frame}");
    }
}
