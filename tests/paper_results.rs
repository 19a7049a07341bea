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

/// Proves the STA tracks the fault-free helix within 3.7 mm from 5 s. The largest error is
/// the end of the take-off transient at 5 s, left by the lag-aware gains and the PID position
/// loop (`docs/controller.md`); after it the error is far smaller. (Before the lag-aware
/// retuning: 0.073 mm — gains that crash in the realistic world.)
#[test]
fn sta_tracks_the_fault_free_helix_within_3_7_mm() {
    let s = run("fault-free", Method::Sta);
    assert!(!s.crashed);
    // measured 1.829 mm (octo sim, fault-free, sta, seed 1); bound 2×.
    assert!(s.tracking.max_error_m < 0.0037, "{:?}", s.tracking);
}

/// Proves the STA survives the four successive total losses (motors 1, 5, 3, 7), deviating
/// less than 4.3 cm after each and returning into the recovery band within 8.4 s every time.
/// (With the anti-windup and the yaw reaction compensator the poles could be stiffer again
/// (`docs/controller.md`): the previous gains deviated about 48 mm here.)
#[test]
fn sta_survives_four_successive_total_losses() {
    let s = run("total-loss", Method::Sta);
    assert!(!s.crashed, "crashed at {:?}", s.crash_t_s);
    assert_eq!(s.faults.len(), 4);
    for f in &s.faults {
        // measured 20.80, 20.89, 21.11, 21.31 mm (octo sim, total-loss, sta, seed 1); bound 2×.
        assert!(f.max_deviation_m < 0.043, "{f:?}");
        // measured 4.225, 4.229, 4.183, 4.187 s (the band relative to each loss's own peak);
        // bound 2×.
        let recovery = f
            .recovery_s
            .unwrap_or_else(|| panic!("never recovered: {f:?}"));
        assert!(recovery < 8.4, "{f:?}");
    }
    // The faults really happened: the deviations are well above fault-free tracking
    // (1.8 mm at most, at the take-off transient); bound half the measured 20.8 mm.
    assert!(
        s.faults.iter().all(|f| f.max_deviation_m > 0.0104),
        "{:?}",
        s.faults
    );
}

/// Proves the STA stays within 2.7 cm through the partial losses and, once the motor turns
/// noisy, within 1.3 mm.
#[test]
fn sta_stays_within_2_7_cm_under_partial_loss_and_1_3_mm_under_motor_noise() {
    // measured 13.29 mm (partial-loss, the whole flight from 5 s) and 0.63 mm (motor-noise,
    // from the noise's start) (octo sim, sta, seed 1); bounds 2×.
    let partial = run("partial-loss", Method::Sta);
    assert!(!partial.crashed);
    assert!(
        partial.tracking.max_error_m < 0.027,
        "{:?}",
        partial.tracking
    );
    let noise = run("motor-noise", Method::Sta);
    assert!(!noise.crashed);
    assert!(
        noise.faults[0].max_deviation_m < 0.0013,
        "{:?}",
        noise.faults
    );
}

/// Proves the errata of `docs/paper-errata.md` §7: with the paper's gains (γ₁ = γ₂ = 5,
/// α = diag(42, 26, 26, 26), δ = 0.05) the reference vehicle does not survive the first total
/// loss (at 75 s) — which is why this project tunes its own gains.
#[test]
fn the_papers_gains_lose_the_vehicle_after_a_total_loss() {
    let s = Scenario::load(&scenario("total-loss")).unwrap();
    let s = s.with_duration_s(90.0).unwrap();
    let mut g = Gains::default();
    for (axis, sta) in g.sta.iter_mut().enumerate() {
        sta.alpha = if axis == 0 { 42.0 } else { 26.0 };
        sta.gamma1 = 5.0;
        sta.gamma2 = 5.0;
        sta.smoothing = 0.05;
        // The paper's law has no linear term (Moreno's k₃ of the shipped law).
        sta.linear_gain_1_s = 0.0;
    }
    let r = simulate_with_gains(&s, Method::Sta, g).unwrap().summary;
    assert!(r.crashed, "{:?}", r.faults);
    let t = r.crash_t_s.unwrap();
    assert!(t > 75.0, "crashed at {t} s, before the fault");
    // measured 75.681 s, 0.681 s after the loss (octo sim, total-loss cut to 90 s, sta);
    // bound 2× the time after the loss.
    assert!(t < 75.0 + 1.36, "crashed at {t} s");
}

/// Proves the in-process simulator is deterministic: two runs of a noisy scenario produce
/// identical summaries (apart from measured compute time) and digests.
#[test]
fn in_process_runs_replay_bit_for_bit() {
    let mut s = Scenario::load(&scenario("motor-noise")).unwrap();
    s.duration_s = 205.0;
    s.world.sensors.position_sigma_m = Some(0.001);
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

/// Column `name` of the time series.
fn column(name: &str) -> usize {
    octo::timeseries::header()
        .iter()
        .position(|h| h == name)
        .unwrap_or_else(|| panic!("no column {name}"))
}

/// |ρ̇| per frame and inner axis (z, φ, θ, ψ) of the STA flight `r` of `scenario`, recorded
/// every frame; m/s³ for z, rad/s³ for the angles. ρ is the perturbation of the sliding
/// variable's dynamics ṡ = −w + ρ, with w = γ₁|s|^½ sign(s) + γ₂∫sign(s) the STA's action,
/// reconstructed as the controller sees it: s = ė + αe from the state and the reference
/// (e = x₁d − x₁; the attitude references taken as constant, as the controller does), w = v −
/// αė − ẍ₁d from the commanded acceleration v recovered from the commanded thrust and torques
/// through the model inversion, then ρₖ = (sₖ₊₁ − sₖ)/dt + wₖ and |ρ̇ₖ| = |ρₖ₊₁ − ρₖ|/dt.
/// ρ collects everything the controller's model leaves out: the fault, the motor lag, the
/// allocation, the gyroscopic and kinematic terms it approximates, the reference's motion.
fn sta_perturbation_rates(scenario: &Scenario, r: &octo::sim::SimResult) -> Vec<[f64; 4]> {
    let gains = Gains::default();
    let p = scenario.vehicle;
    let [ixx, iyy, izz] = p.inertia_kg_m2;
    let trajectory = octo_model::trajectory::Trajectory::new(scenario.trajectory);
    let c = |n: &str| column(n);
    let (z, vz, roll, pitch, yaw) = (
        c("z_m"),
        c("vz_m_s"),
        c("roll_rad"),
        c("pitch_rad"),
        c("yaw_rad"),
    );
    let (roll_ref, pitch_ref, yaw_ref) = (c("roll_ref_rad"), c("pitch_ref_rad"), c("yaw_ref_rad"));
    let (p_rate, thrust, tau_roll) = (c("p_rad_s"), c("thrust_n"), c("tau_roll_n_m"));
    let (t_col, frame_col) = (c("t_s"), c("frame"));
    let dt = octo_model::FRAME_PERIOD_S;
    let mut s = Vec::with_capacity(r.timeseries.rows.len());
    let mut w = Vec::with_capacity(r.timeseries.rows.len());
    for (k, row) in r.timeseries.rows.iter().enumerate() {
        let x = &row.0;
        assert_eq!(x[frame_col] as usize, k, "one row per frame");
        let att = [x[roll], x[pitch], x[yaw]];
        let body = [x[p_rate], x[p_rate + 1], x[p_rate + 2]];
        let rate = octo_fdd::observer::euler_rates(&att, &body);
        let reference = trajectory.at(x[t_col]);
        // z: e = z_ref − z, ė = ż_ref − ż; the inversion thrust = m(v + g)/max(cosφcosθ, ½).
        let (e, e_dot) = (
            reference.position_m[2] - x[z],
            reference.velocity_m_s[2] - x[vz],
        );
        let alpha = gains.sta[0].alpha;
        let v = x[thrust] * (att[0].cos() * att[1].cos()).max(0.5) / p.mass_kg - p.gravity_m_s2;
        let mut sk = [e_dot + alpha * e, 0.0, 0.0, 0.0];
        let mut wk = [
            v - alpha * e_dot - reference.acceleration_m_s2[2],
            0.0,
            0.0,
            0.0,
        ];
        // Attitude: e = ref − angle (yaw wrapped), ė = −rate; τ = I·v − gyroscopic term.
        let gyro = [
            (iyy - izz) * rate[1] * rate[2],
            (izz - ixx) * rate[0] * rate[2],
            (ixx - iyy) * rate[0] * rate[1],
        ];
        let refs = [x[roll_ref], x[pitch_ref], x[yaw_ref]];
        for ax in 0..3 {
            let alpha = gains.sta[ax + 1].alpha;
            let e = octo_fdd::observer::wrap_angle(refs[ax] - att[ax]);
            let v = (x[tau_roll + ax] + gyro[ax]) / p.inertia_kg_m2[ax];
            sk[ax + 1] = -rate[ax] + alpha * e;
            wk[ax + 1] = v + alpha * rate[ax];
        }
        s.push(sk);
        w.push(wk);
    }
    let rho: Vec<[f64; 4]> = (0..s.len() - 1)
        .map(|k| std::array::from_fn(|ax| (s[k + 1][ax] - s[k][ax]) / dt + w[k][ax]))
        .collect();
    rho.windows(2)
        .map(|pair| std::array::from_fn(|ax| (pair[1][ax] - pair[0][ax]).abs() / dt))
        .collect()
}

/// The bound on |ρ̇| per inner axis (z, φ, θ, ψ) outside the first 0.5 s after a total loss:
/// 2× the measured 10.7 m/s³, 105.4, 106.7 and 24.2 rad/s³ (octo sim, total-loss, sta, seed 1,
/// every frame from 5 s, the shipped regularised GSTA). `services/controller/src/gains.rs`
/// documents the largest β Levant's condition allows for the shipped γ₁, γ₂ (0.11 m/s³,
/// 0.57 rad/s³): far below these.
const STA_BETA: [f64; 4] = [21.4, 211.0, 213.0, 48.4];

/// Measures the perturbation rate the STA's γ₂ condition of `docs/paper-errata.md` §3 is
/// about — γ₂ > β, β bounding the rate of the perturbation ρ of the sliding variable's
/// dynamics — on the worst shipped fault, the total loss, and documents that the shipped
/// (lag-limited) gains do NOT satisfy it: outside the first 0.5 s after each loss |ρ̇| stays
/// below [`STA_BETA`] but above γ₂ on every axis (γ₂ = 0.1125 m/s³ on z, 0.6125 rad/s³ on the
/// attitude; the motor lag caps the slope at the origin and with it γ₂ ≤ K²ε/8). The
/// vehicle still recovers (`sta_survives_four_successive_total_losses`): the linear terms of
/// the GSTA carry it, not the finite-time theorem. In the first 0.5 s after a loss |ρ̇|
/// reaches 22.0 m/s³, 677 rad/s³ (roll, pitch) and 50.9 rad/s³ (yaw) (measured); bounds 2×.
#[test]
fn the_sta_perturbation_rate_on_the_total_losses_is_measured() {
    let mut s = Scenario::load(&scenario("total-loss")).unwrap();
    s.output.timeseries_every_frames = 1;
    let r = simulate(&s, Method::Sta).unwrap();
    assert!(!r.summary.crashed);
    let rates = sta_perturbation_rates(&s, &r);
    let gamma2 = Gains::default().sta.map(|g| g.gamma2);
    let losses: Vec<usize> = shared_types::flight::Flight::of(&s)
        .faults
        .iter()
        .map(|f| f.start_frame() as usize)
        .collect();
    assert_eq!(losses.len(), 4);
    let transient_frames = 500;
    let mut outside = [0.0f64; 4];
    let mut transient = [0.0f64; 4];
    // From 5 s (after the take-off transient, like the tracking metrics' settle_s). The rate
    // at frame F − 1 spans the loss's step and is left out.
    for (k, rate) in rates.iter().enumerate().skip(5000) {
        if losses.iter().any(|&f| k + 1 == f) {
            continue;
        }
        let after = losses
            .iter()
            .any(|&f| (f..f + transient_frames).contains(&k));
        for ax in 0..4 {
            if after {
                transient[ax] = transient[ax].max(rate[ax]);
            } else {
                outside[ax] = outside[ax].max(rate[ax]);
            }
        }
    }
    println!("|ρ̇| outside {outside:?}, in the transients {transient:?}, γ₂ {gamma2:?}");
    for ax in 0..4 {
        assert!(
            outside[ax] < STA_BETA[ax],
            "axis {ax}: |ρ̇| {} > {}",
            outside[ax],
            STA_BETA[ax]
        );
        // The condition γ₂ > β does not hold for the shipped gains (documented above).
        assert!(
            outside[ax] > gamma2[ax],
            "axis {ax}: |ρ̇| {} ≤ γ₂ {}: update the documentation",
            outside[ax],
            gamma2[ax]
        );
        let bound = [43.9, 1355.0, 1354.0, 101.7][ax];
        assert!(
            transient[ax] < bound,
            "axis {ax}: transient {}",
            transient[ax]
        );
    }
}
