use super::observer::*;
use super::*;
use nalgebra::Matrix2;
use octo_controller::FlightController;
use octo_model::FRAME_PERIOD_S;
use octo_model::trajectory::TrajectorySpec;
use octo_plant::{Plant, PlantState};
use shared_types::messages::{FaultEstimate, StateSample};
use shared_types::scenario::{Fault, Method};

/// Proves `lyapunov_2x2` solves Aᵀ P + P A = −I with P positive definite.
#[test]
fn lyapunov_solution_satisfies_the_equation() {
    let (k1, k2) = riccati_gains(7.0);
    let a = Matrix2::new(-k1, 1.0, -k2, 0.0);
    let p = lyapunov_2x2(&a).unwrap();
    let residual = a.transpose() * p + p * a + Matrix2::identity();
    assert!(residual.norm() < 1e-12, "{residual}");
    assert!(p.symmetric_eigenvalues().min() > 0.0);
}

/// Proves the observer gains (k₁, k₂) = (√2·ω, ω²) are the steady-state Riccati gains.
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

/// Proves the shipped attitude bandwidth meets Thau's condition for the gyroscopic terms'
/// Lipschitz constant over the flight envelope.
#[test]
fn default_gains_meet_thaus_condition_over_the_flight_envelope() {
    // Envelope: body rates up to 2 rad/s (tests/fdd_results.rs checks the total-loss flights
    // stay inside it).
    let p = VehicleParams::default();
    let gamma = gyroscopic_lipschitz(&p, ENVELOPE_RATE_RAD_S);
    let bound = thau_lipschitz_bound(ObserverGains::default().attitude_omega_rad_s);
    assert!(gamma < bound, "Lipschitz {gamma} vs bound {bound}");
}

/// Proves isolation names the motor whose Table II row the residual signs match, for all 8.
#[test]
fn isolation_picks_the_motor_whose_table_ii_row_matches() {
    let d = FaultDetector::new(VehicleParams::default(), DetectorConfig::default());
    let th = crate::calibration::calibrated().detector.threshold_rad;
    for (i, row) in octo_model::effectiveness::PAPER_TABLE_II.iter().enumerate() {
        let r: [f64; 3] = std::array::from_fn(|k| f64::from(row[k]) * 3.0 * th[k]);
        assert_eq!(d.isolate(&r), Some(i), "motor {}", i + 1);
    }
}

/// Frame of the faults of the hover tests: after the detector arms.
const HOVER_FAULT_FRAME: u64 = 1500;

/// Flies a hover at 50 m under the STA with fixed allocation (which ignores the estimate, so
/// the flight is the same whatever the detector decides) for `frames`, with `faults` (from
/// [`HOVER_FAULT_FRAME`]), in the ideal world or, with `realistic_seed`, a realistic one drawn
/// from that seed; returns every frame's estimate. The detector is not told the commands, so
/// its speed tracking stays off: these flights test the airframe observer alone.
fn hover(
    faults: &[Fault],
    config: DetectorConfig,
    frames: u64,
    realistic_seed: Option<u64>,
) -> Vec<FaultEstimate> {
    let params = VehicleParams::default();
    let alloc = octo_allocator::FixedAllocator::new(&params).unwrap();
    let hover_at = TrajectorySpec::Hover {
        position_m: [0.0, 0.0, 50.0],
    };
    let mut plant = match realistic_seed {
        None => {
            let init = PlantState::at_rest_in_hover(&params, [0.0, 0.0, 50.0]);
            Plant::new(params, init, faults, 0).unwrap()
        }
        Some(seed) => {
            let mut text = String::from(
                "name = \"h\"\nduration_s = 8.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 50.0]\n[world]\nprofile = \"realistic\"\n",
            );
            for f in faults {
                text.push_str(&format!(
                    "[[faults]]\nt_s = {}\nmotor = {}\nloss = {}\n",
                    f.t_s,
                    f.motor,
                    f.loss.unwrap_or(0.0)
                ));
            }
            let s = shared_types::scenario::Scenario::from_toml_str(&text).unwrap();
            Plant::for_flight(&shared_types::flight::Flight::draw(&s, seed)).unwrap()
        }
    };
    let mut ctrl = FlightController::new(Method::Sta, params, hover_at);
    let mut fdd = FaultDetector::new(params, config);
    let mut out = Vec::with_capacity(frames as usize);
    for _ in 0..frames {
        let y = plant.measure();
        let u = ctrl.step(&y, FRAME_PERIOD_S);
        out.push(fdd.step(&y, FRAME_PERIOD_S));
        plant.step(&alloc.allocate(u.thrust_n, &u.torque_n_m));
    }
    out
}

/// The first estimate that declares a motor failed.
fn first_isolation(estimates: &[FaultEstimate]) -> Option<&FaultEstimate> {
    estimates.iter().find(|e| e.failed_mask != 0)
}

/// Proves a total loss of each of the eight motors, in hover under the STA with fixed
/// allocation, is detected on its coaxial pair, isolated as that motor and no other, after the
/// fault, with its loss estimated. Measured (ideal world, the shipped calibration): detected
/// 69–70 frames after the loss, isolated 30 frames later (`resolve_min_frames`: no noise, so
/// the first look at the yaw evidence decides), ε̂ = 0.9998; bounds about 1.4× and 2×, ε̂
/// within 0.02.
#[test]
fn every_motor_failing_in_closed_loop_hover_is_isolated() {
    let t_s = HOVER_FAULT_FRAME as f64 * FRAME_PERIOD_S;
    for motor in 1..=8u8 {
        let e = hover(
            &[Fault::loss(t_s, motor, 1.0)],
            DetectorConfig::default(),
            2500,
            None,
        );
        let first = first_isolation(&e).unwrap_or_else(|| panic!("motor {motor} not isolated"));
        let bit = 1 << (motor - 1);
        assert_eq!(
            first.failed_mask, bit,
            "motor {motor}: {:#010b}",
            first.failed_mask
        );
        let detected = first.detected_frame;
        assert!(detected >= HOVER_FAULT_FRAME, "detected before the fault");
        assert!(
            detected < HOVER_FAULT_FRAME + 100,
            "motor {motor} detected at frame {detected}"
        );
        let isolated = first.header.frame;
        assert!(
            isolated < detected + 60,
            "motor {motor} isolated at frame {isolated}"
        );
        let last = e.last().unwrap();
        assert_eq!(last.failed_mask, bit, "motor {motor}: later decisions");
        let loss = 1.0 - last.health[usize::from(motor - 1)];
        assert!((loss - 1.0).abs() < 0.02, "motor {motor}: ε̂ = {loss}");
        // The partner got its health back.
        let partner = usize::from(motor - 1) ^ 1;
        assert_eq!(last.health[partner], 1.0, "motor {motor}'s partner");
    }
}

/// Proves a partial loss is estimated, not declared total: 40 % and 70 % losses of motor 3 and
/// motor 6 in hover, ε̂ after 1.5 s within 0.05 of the loss (measured 0.402 and 0.701), and
/// the estimate the allocator
/// reads is the health 1 − ε̂. The thresholds are set for this noise-free world (the shipped
/// ones are calibrated on the realistic world, `calibration.toml`): the test is of the
/// estimate, not of the calibration.
#[test]
fn a_partial_loss_is_estimated() {
    let t_s = HOVER_FAULT_FRAME as f64 * FRAME_PERIOD_S;
    let config = DetectorConfig {
        threshold_rad: [3e-3, 3e-3, 1e-3],
        ..DetectorConfig::default()
    };
    for (motor, loss) in [(3u8, 0.4), (6, 0.7)] {
        let e = hover(&[Fault::loss(t_s, motor, loss)], config, 3000, None);
        let last = e.last().unwrap();
        assert_eq!(last.failed_mask, 1 << (motor - 1), "motor {motor}");
        let estimate = 1.0 - last.health[usize::from(motor - 1)];
        assert!(
            (estimate - loss).abs() < 0.05,
            "motor {motor}: ε̂ {estimate} for {loss}"
        );
    }
}

/// Documents and guards a limit: in realistic worlds (dispersed vehicle, wind, rotor inertia,
/// noisy and late sensors), with the STA and the *fixed* allocation (nothing reallocates, the
/// controller's yaw loop chases the lost rotor's torque with every rotor), a detector that is
/// neither told the commands (no speed tracking) nor the rotor inertia (no momentum terms),
/// and that cannot be contradicted (the fixed allocation keeps the declared rotor spinning, so
/// roll and pitch are explained either way), the first decision on a total loss of each motor
/// in hover picks the partner in 7 of 16 flights (two worlds, seeds 11 and 12), each at a
/// stated confidence of 0.991–1.000: the yaw evidence alone is not a reliable upper/lower
/// decision, and its noise model overstates the confidence. (The FDD methods, with speed
/// tracking and revision, isolate 38–39 of 40 held-out total losses correctly:
/// `tests/fdd_results.rs`.) Bound: at most 8 wrong, and no decision before the fault.
#[test]
fn in_a_realistic_world_the_pair_is_told_apart_or_withheld() {
    const MAX_WRONG: usize = 8;
    // After the drawn vehicle has settled on its nominal-model hover (the first seconds of a
    // dispersed vehicle started at the nominal hover speeds are no place for a fault).
    let t_s = 4.0;
    let (mut correct, mut withheld, mut wrong) = (0, 0, Vec::new());
    for seed in [11u64, 12] {
        for motor in 1..=8u8 {
            let e = hover(
                &[Fault::loss(t_s, motor, 1.0)],
                DetectorConfig::default(),
                6000,
                Some(seed),
            );
            let last = e
                .iter()
                .find(|e| e.failed_mask != 0 || e.withheld_mask != 0)
                .unwrap_or_else(|| panic!("seed {seed} motor {motor}: no decision"));
            assert!(
                last.header.frame >= 4000,
                "seed {seed} motor {motor}: a decision before the fault"
            );
            let bit = 1u8 << (motor - 1);
            let pair = bit | if motor % 2 == 1 { bit << 1 } else { bit >> 1 };
            if last.failed_mask == bit {
                correct += 1;
            } else if (last.failed_mask, last.withheld_mask) == (0, pair) {
                withheld += 1;
            } else {
                wrong.push((seed, motor, last.failed_mask, last.isolation_confidence));
            }
        }
    }
    assert!(
        wrong.len() <= MAX_WRONG,
        "{correct} correct, {withheld} withheld, wrong {wrong:?}"
    );
}

/// Proves an isolation is withheld rather than guessed when the yaw evidence cannot decide:
/// with the decision's noise floor raised far above the yaw residual, a total loss of motor 5
/// ends with the pair (5, 6) withheld, neither declared, the loss shared between them.
#[test]
fn an_undecidable_pair_is_withheld() {
    let config = DetectorConfig {
        min_yaw_noise_rad: 1.0,
        resolve_max_frames: 500,
        ..DetectorConfig::default()
    };
    let t_s = HOVER_FAULT_FRAME as f64 * FRAME_PERIOD_S;
    let e = hover(&[Fault::loss(t_s, 5, 1.0)], config, 2500, None);
    let last = e.last().unwrap();
    assert_eq!(last.failed_mask, 0);
    assert_eq!(last.withheld_mask, 0b0011_0000);
    let (h5, h6) = (last.health[4], last.health[5]);
    assert!((h5 - h6).abs() < 1e-12, "{h5} {h6}");
    assert!(h5 < 0.75, "the pair carries the loss: {h5}");
    assert!(last.isolation_confidence < config.isolation_confidence);
}

/// Proves a transient that is not a failure is withdrawn: a 60 ms roll disturbance of the
/// measured attitude in an otherwise exact hover is detected, its loss estimate falls back
/// under `min_loss`, and the suspicion is dropped — nothing declared, every health 1.
#[test]
fn a_transient_is_withdrawn() {
    let params = VehicleParams::default();
    let mut fdd = FaultDetector::new(params, DetectorConfig::default());
    let hover_speed = params.hover_rotor_speed_rad_s(8);
    let mut suspected = false;
    let mut last = FaultEstimate::default();
    for k in 0..3000u64 {
        let mut s = StateSample::default();
        s.header.frame = k;
        s.position_m = [0.0, 0.0, 50.0];
        s.rotor_speed_rad_s = [hover_speed; 8];
        if (1500..1560).contains(&k) {
            s.attitude_rad[0] = 0.05;
        }
        last = fdd.step(&s, FRAME_PERIOD_S);
        suspected |= last.suspect_mask != 0;
    }
    assert!(suspected, "the disturbance was not even detected");
    assert_eq!(
        (last.failed_mask, last.suspect_mask, last.withheld_mask),
        (0, 0, 0)
    );
    assert_eq!(last.health, [1.0; 8]);
}

/// Rotor commands that set the vehicle, from hover, rolling, pitching and yawing at once: the
/// clockwise rotors 60 rad/s faster and the counter-clockwise ones 60 rad/s slower (yaw),
/// the left rotors (y > 0) 3 rad/s up and the right ones 3 rad/s down (roll), the rear ones
/// 1.5 rad/s up and the front ones 1.5 rad/s down (pitch). Open loop, over 1.2 s the body rates grow to about
/// (0.97, 1.24, 1.26) rad/s — inside the 2 rad/s envelope of the Thau condition — and the
/// vehicle tilts by 0.87 rad in roll and yaws by 0.93 rad, so the gyroscopic coupling and
/// the Euler kinematics W(η) matter.
fn tumbling_commands(params: &VehicleParams, hover_rad_s: f64) -> [f64; 8] {
    std::array::from_fn(|i| {
        let [x, y] = params.rotor_position_m(i);
        hover_rad_s + 60.0 * octo_model::params::ROTORS[i].spin.yaw_torque_sign() + 3.0 * y.signum()
            - 1.5 * x.signum()
    })
}

/// Largest |a − b| over three components.
fn largest_difference(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|k| (a[k] - b[k]).abs()).fold(0.0, f64::max)
}

/// Proves the observer converges on a vehicle that moves: started from a wrong estimate
/// (attitude off by 0.05 rad, body rates by 0.5 rad/s, velocity by 0.3 m/s) on the tumbling
/// vehicle of [`tumbling_commands`], its estimate reaches the true state and stays there while
/// the rates grow, and a detector started on the true state raises nothing. Fails if the
/// observer's model were wrong (checked by breaking it): a mis-signed or missing gyroscopic
/// term leaves an attitude error of 3.9e-3 or 1.8e-3 rad, Euler kinematics taken as η̇ = ω
/// 7.1e-3 rad, a thrust direction that ignores the attitude a velocity error of 1.26 m/s.
/// Measured: over 0.6–1.2 s attitude error 5.05e-6 rad and body-rate error 1.25e-3
/// rad/s, at 1.2 s velocity error 1.08e-3 m/s (the slower position channel); the detector's
/// largest |residual| 1.01e-5 rad (its thresholds: 9.6e-3, 4.2e-4). Bounds 2×.
#[test]
fn the_observer_converges_from_a_wrong_start_on_a_tumbling_vehicle() {
    let params = VehicleParams::default();
    let init = PlantState::at_rest_in_hover(&params, [0.0, 0.0, 50.0]);
    let cmd = tumbling_commands(&params, init.rotor_speed_rad_s[0]);
    let mut plant = Plant::new(params, init, &[], 0).unwrap();
    let healthy = [1.0; 8];
    let mut observer = ThauObserver::new(params, ObserverGains::default());
    let mut detector = FaultDetector::new(params, DetectorConfig::default());
    let mut wrong = plant.measure();
    detector.step(&wrong, FRAME_PERIOD_S);
    wrong.attitude_rad = [0.05, -0.04, 0.03];
    wrong.body_rate_rad_s = [0.5, -0.4, 0.3];
    wrong.velocity_m_s = [0.3, -0.2, 0.1];
    observer.step(&wrong, &healthy, FRAME_PERIOD_S);
    plant.step(&cmd);
    let (mut attitude, mut rate, mut residual) = (0.0f64, 0.0f64, 0.0f64);
    let mut velocity = 0.0;
    let mut first_error = 0.0;
    for k in 1..1200 {
        let y = plant.measure();
        observer.step(&y, &healthy, FRAME_PERIOD_S);
        let e = detector.step(&y, FRAME_PERIOD_S);
        assert_eq!(e.failed_mask, 0, "frame {k}: {e:?}");
        residual = residual.max(e.residual_rad.iter().map(|r| r.abs()).fold(0.0, f64::max));
        let x = observer.state();
        if k == 1 {
            first_error = largest_difference(&x.attitude_rad, &y.attitude_rad);
        }
        if k >= 600 {
            attitude = attitude.max(largest_difference(&x.attitude_rad, &y.attitude_rad));
            rate = rate.max(largest_difference(&x.body_rate_rad_s, &y.body_rate_rad_s));
        }
        velocity = largest_difference(&x.velocity_m_s, &y.velocity_m_s);
        plant.step(&cmd);
    }
    let y = plant.measure();
    assert!(first_error > 0.04, "started wrong: {first_error}");
    assert!(
        y.body_rate_rad_s
            .iter()
            .all(|r| r.abs() < ENVELOPE_RATE_RAD_S)
    );
    assert!(
        y.body_rate_rad_s.iter().all(|r| r.abs() > 0.9),
        "{:?}",
        y.body_rate_rad_s
    );
    assert!(attitude < 1.0e-5, "attitude error {attitude} rad");
    assert!(rate < 2.5e-3, "body-rate error {rate} rad/s");
    assert!(velocity < 2.2e-3, "velocity error {velocity} m/s");
    assert!(residual < 2.0e-5, "detector residual {residual} rad");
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
        scenario.faults.push(Fault::loss(t_s, motor, 1.0).into());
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
            let th = crate::calibration::calibrated().detector.threshold_rad;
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

/// Proves frames skipped as in real time (a 150-frame gap in the take-off, a 40-frame gap,
/// two of every seven frames for a second) raise no residual above its threshold.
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

/// Proves a fault after skipped frames, or beginning inside a long gap, is isolated — the
/// right motor — after the fault and after the gap. Measured: motor 6 after the gaps at frame
/// 3076 (76 after the loss); motors 1, 4, 6, 7 failing inside the gap at frame 3155 (55 after
/// it ends); bounds 2× the delays. (Before the yaw loop compensated the rotors' reaction and
/// the integrators held on saturation, motors 4 and 6 were declared as their coaxial partners
/// after the gap: the upper/lower decision rests on the yaw evidence, which the gap upset.)
#[test]
fn a_fault_after_skipped_frames_is_still_isolated() {
    let skipped =
        |k: u64| (150..300).contains(&k) || ((2000..2100).contains(&k) && k.is_multiple_of(3));
    let seen = |k: u64| !skipped(k);
    let (mask, frame) = fly_with_gaps(12_000, Some((6, 3.0)), seen, false).expect("not detected");
    assert_eq!(mask, 1 << 5);
    assert!(frame >= 3000, "{frame}");
    assert!(frame < 3000 + 150, "{frame}");
    // A fault that begins inside a long gap is found after it, on the right arm.
    for motor in [1u8, 4, 6, 7] {
        let skipped = |k: u64| (2950..3100).contains(&k);
        let (mask, frame) = fly_with_gaps(12_000, Some((motor, 3.0)), |k| !skipped(k), false)
            .unwrap_or_else(|| panic!("motor {motor} not detected"));
        assert_eq!(mask, 1 << (motor - 1), "motor {motor}");
        assert!(frame >= 3100, "{frame}");
        assert!(frame < 3100 + 112, "motor {motor}: {frame}");
    }
}

/// Flies a realistic hover at 50 m (world drawn from `seed`) under `method` with the whole
/// chain as `octo sim` composes it — the controller told of the applied commands, the FDD
/// given them, the allocator reconfigured on the estimate — for `frames`, with the fault
/// table `faults_toml` (`[[faults]]` entries). `intervene` sees the detector before each
/// frame's step (a test can force a decision). Returns every frame's estimate.
fn realistic_hover(
    method: Method,
    faults_toml: &str,
    seed: u64,
    frames: u64,
    config: DetectorConfig,
    mut intervene: impl FnMut(u64, &mut FaultDetector),
) -> Vec<FaultEstimate> {
    let text = format!(
        "name = \"h\"\nduration_s = {}\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 50.0]\n[world]\nprofile = \"realistic\"\n{faults_toml}",
        frames as f64 * FRAME_PERIOD_S
    );
    let s = shared_types::scenario::Scenario::from_toml_str(&text).unwrap();
    let params = s.vehicle;
    let mut plant = Plant::for_flight(&shared_types::flight::Flight::draw(&s, seed)).unwrap();
    let mut ctrl = FlightController::new(method, params, s.trajectory).with_world(s.stage_world());
    let mut fdd = FaultDetector::new(params, config).with_world(s.stage_world());
    let mut alloc = octo_allocator::stage::AllocatorStage::for_method(method, &params).unwrap();
    let mut applied: Option<shared_types::messages::MotorCommand> = None;
    let mut estimate = FaultEstimate::default();
    let mut out = Vec::with_capacity(frames as usize);
    for k in 0..frames {
        let y = plant.measure();
        if let Some(a) = &applied {
            ctrl.note_applied(a);
            fdd.note_command(&a.rotor_speed_cmd_rad_s);
        }
        let u = ctrl.step(&y, FRAME_PERIOD_S);
        if method.has_fdd() {
            intervene(k, &mut fdd);
            estimate = fdd.step(&y, FRAME_PERIOD_S);
        }
        out.push(estimate);
        let command = alloc.command(&u, &estimate);
        plant.step(&command.rotor_speed_cmd_rad_s);
        applied = Some(command);
    }
    out
}

/// A fault table of one fault of `motor` at 4 s (after a drawn vehicle has settled) in `mode`.
fn one_fault(motor: u8, mode: &str) -> String {
    format!("[[faults]]\nt_s = 4.0\nmotor = {motor}\nmode = \"{mode}\"\n")
}

/// Proves a stopped motor is isolated on its speed tracking: in a realistic hover under
/// aftc-online, motor 3 stops driving at 4 s (its rotor coasts down while commanded, which
/// the airframe residual, fed the measured speeds, cannot see) and is declared failed — that
/// motor and no other — as stopped — and stays so. Measured (seed 21, the shipped speed
/// threshold 8.5 rad/s): declared 44 (motor 3) and 31 (motor 6) frames after the stop, the
/// time a drag-only coast-down takes to leave the tolerance band; bound 90 frames.
#[test]
fn a_stopped_motor_in_hover_is_isolated() {
    for motor in [3u8, 6] {
        let e = realistic_hover(
            Method::AftcOnline,
            &one_fault(motor, "motor-stop"),
            21,
            5000,
            DetectorConfig::default(),
            |_, _| {},
        );
        let first = first_isolation(&e).unwrap_or_else(|| panic!("motor {motor}: not isolated"));
        let bit = 1u8 << (motor - 1);
        assert_eq!(
            first.failed_mask, bit,
            "motor {motor}: {:#010b}",
            first.failed_mask
        );
        assert_eq!(first.stopped_mask, bit, "motor {motor}");
        let after = first.header.frame as i64 - 4000;
        eprintln!("motor {motor}: stopped declared {after} frames after the stop");
        assert!((0..=90).contains(&after), "motor {motor}: {after} frames");
        assert_eq!(
            e.last().unwrap().failed_mask,
            bit,
            "motor {motor}: revised away"
        );
    }
}

/// Proves a lost propeller is isolated on its speed tracking as a runaway: the unloaded motor
/// runs up beyond what its command gives. Measured (seed 22): declared 16 frames after the
/// loss; bound 35 frames.
#[test]
fn a_lost_propeller_in_hover_is_isolated_as_a_runaway() {
    let motor = 6u8;
    let e = realistic_hover(
        Method::Hybrid,
        &one_fault(motor, "prop-loss"),
        22,
        5000,
        DetectorConfig::default(),
        |_, _| {},
    );
    let first = first_isolation(&e).expect("not isolated");
    let bit = 1u8 << (motor - 1);
    assert_eq!(first.failed_mask, bit, "{:#010b}", first.failed_mask);
    assert_eq!(first.runaway_mask, bit);
    let after = first.header.frame as i64 - 4000;
    eprintln!("prop-loss declared {after} frames after the loss");
    assert!((0..=35).contains(&after), "{after} frames");
}

/// Flies the wrong declaration of the revision tests: a realistic hover under aftc-online
/// (seed 23) with a total effectiveness loss of motor 5, the detector forced, as soon as it
/// suspects the pair (5, 6), to declare motor 6 at 0.99. The allocator then switches the
/// healthy rotor off and leans on the dead one. Returns the frame of the forced declaration
/// and every frame's estimate.
fn forced_wrong_declaration(config: DetectorConfig) -> (u64, Vec<FaultEstimate>) {
    let fault = "[[faults]]\nt_s = 4.0\nmotor = 5\nloss = 1.0\n";
    let mut forced_at = None;
    let e = realistic_hover(Method::AftcOnline, fault, 23, 5000, config, |k, fdd| {
        if forced_at.is_none() && matches!(fdd.phase, Phase::Resolving) {
            fdd.declare(5, 0.99);
            fdd.phase = Phase::Settling { since: k, above: 0 };
            forced_at = Some(k);
        }
    });
    let forced = forced_at.expect("the pair was never suspected");
    let wrong = e
        .iter()
        .find(|x| x.header.frame >= forced)
        .expect("no estimate after the forced declaration");
    assert_eq!(
        wrong.failed_mask, 0b0010_0000,
        "the forced declaration did not take"
    );
    (forced, e)
}

/// The first estimate that declares motor 5, checked to be a revision of motor 6 that stands
/// to the end; returns it and the frames it came after the forced declaration.
fn revision_to_motor_5(forced: u64, e: &[FaultEstimate]) -> (FaultEstimate, u64) {
    let revised = *e
        .iter()
        .find(|x| x.failed_mask & 0b0001_0000 != 0)
        .expect("never revised to motor 5");
    assert_eq!(
        revised.failed_mask, 0b0001_0000,
        "{:#010b}",
        revised.failed_mask
    );
    assert_eq!(revised.revised_mask, 0b0010_0000);
    assert_eq!(
        e.last().unwrap().failed_mask,
        0b0001_0000,
        "the revision stands"
    );
    (revised, revised.header.frame - forced)
}

/// Proves a wrong declaration is revised on the airframe's evidence alone (speed tracking
/// off): the roll/pitch residual the dead rotor leaves once the allocator leans on it
/// contradicts the declaration (its pair asks for more loss than the declared rotor can carry,
/// then the declared rotor stops spinning), and the partner is declared instead. Fails on a
/// detector that cannot revise. Measured: revised 75 frames after the forced declaration
/// (`revise_after_frames` 20, the residual's rise, `persistence_frames` 10); bound 150.
#[test]
fn a_wrong_declaration_is_revised_on_the_airframe_residual() {
    let (forced, e) = forced_wrong_declaration(DetectorConfig {
        speed_threshold_rad_s: 0.0,
        ..DetectorConfig::default()
    });
    let (revised, after) = revision_to_motor_5(forced, &e);
    eprintln!("airframe: revised {after} frames after the forced declaration");
    assert_eq!(
        revised.runaway_mask, 0,
        "speed tracking was off: {revised:?}"
    );
    assert!(after <= 150, "{after} frames");
}

/// Proves the same wrong declaration is revised sooner with speed tracking: a rotor that
/// lost its effectiveness lost its drag torque too and runs up beyond what its command gives,
/// which names it directly. Measured: revised 30 frames after the forced declaration; bound
/// 60.
#[test]
fn a_wrong_declaration_is_revised_on_speed_tracking() {
    let (forced, e) = forced_wrong_declaration(DetectorConfig::default());
    let (revised, after) = revision_to_motor_5(forced, &e);
    eprintln!("speed: revised {after} frames after the forced declaration");
    assert_eq!(revised.runaway_mask, 0b0001_0000);
    assert!(after <= 60, "{after} frames");
}

/// Proves both rotors of a pair end up declared when both are lost: in the ideal hover with
/// the fixed allocation, motors 1 and 2 lose their effectiveness together. Without noise the
/// first look at the yaw evidence names one of them; the roll/pitch residual then asks for
/// more loss than one rotor can carry, which revises the declaration (the partner first, then
/// the whole pair). (No vehicle hovers without an arm: only the decisions of the first half
/// second are checked.) Measured: both declared 273 frames after the loss; bound 550 frames.
#[test]
fn a_lost_pair_is_declared_as_two_motors() {
    let t_s = HOVER_FAULT_FRAME as f64 * FRAME_PERIOD_S;
    let e = hover(
        &[Fault::loss(t_s, 1, 1.0), Fault::loss(t_s, 2, 1.0)],
        DetectorConfig::default(),
        HOVER_FAULT_FRAME + 700,
        None,
    );
    assert!(
        e.iter().all(|x| x.failed_mask & !0b11 == 0),
        "a motor of another pair declared"
    );
    let both = e
        .iter()
        .find(|x| x.failed_mask == 0b11)
        .unwrap_or_else(|| panic!("never both: last {:#010b}", e.last().unwrap().failed_mask));
    let after = both.header.frame - HOVER_FAULT_FRAME;
    eprintln!("pair declared {after} frames after the loss");
    assert!(after <= 550, "{after} frames");
    assert_eq!(&both.health[..2], &[0.0, 0.0]);
}
