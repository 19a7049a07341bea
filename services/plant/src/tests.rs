//! Accuracy of the integrator and the fault model.

use super::*;
use crate::world::PlantWorld;
use nalgebra::Vector3;
use shared_types::flight::Flight;
use shared_types::scenario::{FailureMode, Method, Scenario};

fn params() -> VehicleParams {
    VehicleParams::default()
}

fn plant(initial: PlantState, faults: &[Fault]) -> Plant {
    Plant::new(params(), initial, faults, 7).unwrap()
}

#[test]
fn free_fall_matches_the_closed_form() {
    // Rotors stopped and commanded to stay stopped: pure ballistic flight from 100 m with an
    // initial horizontal velocity. RK4 is exact for this quadratic, so the error is rounding.
    let mut init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 100.0]);
    init.rotor_speed_rad_s = [0.0; ROTOR_COUNT];
    init.velocity_m_s = Vector3::new(1.5, -0.5, 2.0);
    let mut p = plant(init, &[]);
    for _ in 0..3000 {
        p.step(&[0.0; ROTOR_COUNT]);
    }
    let t = 3.0;
    let s = p.state();
    let g = params().gravity_m_s2;
    assert!((s.position_m.x - 1.5 * t).abs() < 1e-9);
    assert!((s.position_m.y + 0.5 * t).abs() < 1e-9);
    assert!(
        (s.position_m.z - (100.0 + 2.0 * t - 0.5 * g * t * t)).abs() < 1e-9,
        "{}",
        s.position_m.z
    );
    assert!((s.velocity_m_s.z - (2.0 - g * t)).abs() < 1e-9);
}

#[test]
fn hover_is_an_equilibrium() {
    let init = PlantState::at_rest_in_hover(&params(), [1.0, 2.0, 3.0]);
    let hover = init.rotor_speed_rad_s;
    let mut p = plant(init, &[]);
    for _ in 0..10_000 {
        p.step(&hover);
    }
    let s = p.state();
    assert!(
        (s.position_m - Vector3::new(1.0, 2.0, 3.0)).norm() < 1e-6,
        "{}",
        s.position_m
    );
    assert!(s.velocity_m_s.norm() < 1e-6);
    assert!(s.tilt_rad() < 1e-9);
}

#[test]
fn torque_free_spin_conserves_angular_momentum_and_energy() {
    // An asymmetric body tumbling near its intermediate axis exercises ω × Iω fully.
    let p_asym = VehicleParams {
        inertia_kg_m2: [0.02, 0.035, 0.05],
        ..params()
    };
    let mut init = PlantState::at_rest_in_hover(&p_asym, [0.0, 0.0, 1000.0]);
    init.rotor_speed_rad_s = [0.0; ROTOR_COUNT];
    init.body_rate_rad_s = Vector3::new(0.3, 4.0, -0.7);
    let mut p = Plant::new(p_asym, init, &[], 0).unwrap();
    let l0 = init.angular_momentum_world(&p_asym);
    let energy = |s: &PlantState| {
        let i = Vector3::from(p_asym.inertia_kg_m2);
        0.5 * s.body_rate_rad_s.dot(&s.body_rate_rad_s.component_mul(&i))
    };
    let e0 = energy(&init);
    let mut max_axis_change: f64 = 0.0;
    for _ in 0..10_000 {
        p.step(&[0.0; ROTOR_COUNT]);
        let s = p.state();
        let l = s.angular_momentum_world(&p_asym);
        assert!(
            (l - l0).norm() < 1e-9 * l0.norm(),
            "momentum drifted: {l} vs {l0}"
        );
        assert!((energy(&s) - e0).abs() < 1e-9 * e0);
        max_axis_change = max_axis_change.max((s.body_rate_rad_s - init.body_rate_rad_s).norm());
    }
    // The test is only meaningful if the body really tumbled.
    assert!(max_axis_change > 1.0, "{max_axis_change}");
}

#[test]
fn plant_wrench_equals_the_allocators_effectiveness_matrix() {
    let b = octo_model::effectiveness::effectiveness_matrix(&params());
    let speeds = [600.0, 610.0, 620.0, 630.0, 640.0, 650.0, 660.0, 670.0];
    let (thrust, torque) = dynamics::wrench(&params(), &speeds, &ActuatorCondition::healthy());
    let v = nalgebra::SVector::<f64, 8>::from_fn(|i, _| speeds[i] * speeds[i]);
    let u = b * v;
    assert!((u[0] - thrust).abs() < 1e-9);
    for k in 0..3 {
        assert!((u[k + 1] - torque[k]).abs() < 1e-12);
    }
}

#[test]
fn motors_follow_a_first_order_lag_with_separate_up_and_down_constants() {
    let mut init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 100.0]);
    init.rotor_speed_rad_s = [500.0; ROTOR_COUNT];
    let mut p = plant(init, &[]);
    let mut cmd = [500.0; ROTOR_COUNT];
    cmd[0] = 600.0;
    cmd[1] = 400.0;
    for _ in 0..25 {
        p.step(&cmd);
    }
    let s = p.state();
    // After 25 ms: up by 1 − e^(−25/12.5), down by 1 − e^(−25/25). RK4's truncation error at
    // h/τ = 0.08 is about 1e-5 rad/s here.
    let up = 500.0 + 100.0 * (1.0 - (-2.0f64).exp());
    let down = 500.0 - 100.0 * (1.0 - (-1.0f64).exp());
    assert!(
        (s.rotor_speed_rad_s[0] - up).abs() < 1e-4,
        "{}",
        s.rotor_speed_rad_s[0]
    );
    assert!(
        (s.rotor_speed_rad_s[1] - down).abs() < 1e-4,
        "{}",
        s.rotor_speed_rad_s[1]
    );
}

#[test]
fn commands_beyond_the_speed_limit_are_clamped() {
    let mut p = plant(
        PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 100.0]),
        &[],
    );
    for _ in 0..1000 {
        p.step(&[5000.0; ROTOR_COUNT]);
    }
    let max = params().rotor_speed_max_rad_s;
    assert!(
        p.state()
            .rotor_speed_rad_s
            .iter()
            .all(|&w| w <= max + 1e-9 && w > max - 1e-3)
    );
}

#[test]
fn total_loss_removes_the_rotors_contribution_from_its_start_frame() {
    let fault = Fault {
        t_s: 0.5,
        motor: 3,
        loss: Some(1.0),
        noise_sigma_rad_s: None,
        mode: FailureMode::Effectiveness,
    };
    let init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 10.0]);
    let hover = init.rotor_speed_rad_s;
    let mut p = plant(init, &[fault]);
    for _ in 0..500 {
        p.step(&hover);
    }
    assert!(
        p.state().body_rate_rad_s.norm() < 1e-9,
        "no fault before 0.5 s"
    );
    p.step(&hover);
    assert_eq!(p.condition().effectiveness[2], 0.0);
    let w = p.state().body_rate_rad_s;
    // Motor 3 (rear right, clockwise) lost: roll rate goes positive (its B column has roll −),
    // pitch negative (pitch +), yaw negative (yaw +) — Table II's row (+, −, −).
    assert!(w.x > 0.0 && w.y < 0.0 && w.z < 0.0, "{w}");
}

#[test]
fn rotor_noise_is_seeded_and_starts_at_its_time() {
    let fault = Fault {
        t_s: 0.1,
        motor: 1,
        loss: None,
        noise_sigma_rad_s: Some(40.0),
        mode: FailureMode::Effectiveness,
    };
    let init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 10.0]);
    let hover = init.rotor_speed_rad_s;
    let run = |seed| {
        let mut p = Plant::new(params(), init, &[fault], seed).unwrap();
        let mut noise = Vec::new();
        for _ in 0..1000 {
            p.step(&hover);
            noise.push(p.condition().speed_noise_rad_s[0]);
        }
        noise
    };
    let a = run(1);
    assert!(a[..100].iter().all(|&n| n == 0.0));
    let tail = &a[100..];
    let mean = tail.iter().sum::<f64>() / tail.len() as f64;
    let sd = (tail.iter().map(|n| (n - mean).powi(2)).sum::<f64>() / tail.len() as f64).sqrt();
    assert!((sd - 40.0).abs() < 4.0, "sample sd {sd}");
    assert_eq!(a, run(1));
    assert_ne!(a, run(2));
}

/// The flight of a 20 s hover at (0, 0, 10) m with `extra` TOML (faults, `[world]`).
fn flight(extra: &str) -> Flight {
    let s = Scenario::from_toml_str(&format!(
        "name = \"w\"\nduration_s = 20.0\nseed = 3\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 10.0]\n{extra}"
    ))
    .unwrap();
    Flight::of(&s)
}

#[test]
fn sensor_noise_leaves_the_true_state_and_motor_noise_alone() {
    let init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 10.0]);
    let mut a = Plant::for_flight(&flight("[world.sensors]\nposition_sigma_m = 0.01\n")).unwrap();
    let mut b = Plant::new(params(), init, &[], 3).unwrap();
    let ma = a.measure();
    let mb = b.measure();
    assert_ne!(ma.position_m, mb.position_m);
    assert_eq!(mb.position_m, [0.0, 0.0, 10.0]);
    a.step(&init.rotor_speed_rad_s);
    b.step(&init.rotor_speed_rad_s);
    assert_eq!(a.state_array(), b.state_array());
}

/// An ideal-world flight integrates exactly the paper's equations, bit for bit.
#[test]
fn the_ideal_flight_is_the_nominal_plant() {
    let f = flight("[[faults]]\nt_s = 0.5\nmotor = 3\nloss = 0.6\n");
    let mut a = Plant::for_flight(&f).unwrap();
    let init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 10.0]);
    let mut b = plant(init, &f.faults);
    for k in 0..2000 {
        let cmd = [600.0 + (k % 7) as f64; ROTOR_COUNT];
        a.step(&cmd);
        b.step(&cmd);
    }
    assert_eq!(a.state_array(), b.state_array());
}

/// The wrench of the world's rotors at hover speed, with and without the coaxial wake.
#[test]
fn the_lower_rotor_loses_its_wake_share_and_regains_it_when_the_upper_fails() {
    let p = params();
    let f =
        flight("[world.coaxial]\nlower_loss_at_hover = 0.15\nlower_torque_loss_at_hover = 0.05\n");
    let world = PlantWorld::drawn(&f.world, &p);
    let hover = [p.hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT];
    let mut c = ActuatorCondition::healthy();
    let forces = world.rotor_forces(&p, &hover, &c);
    let t_hover = p.mass_kg * p.gravity_m_s2 / 8.0;
    assert!(
        (forces[0].0 - t_hover).abs() < 1e-9,
        "upper keeps its thrust"
    );
    assert!(
        (forces[1].0 - 0.85 * t_hover).abs() < 1e-9,
        "{}",
        forces[1].0
    );
    assert!(
        (forces[1].1 / forces[0].1 - 0.95).abs() < 1e-12,
        "its own torque loss"
    );
    c.mode[0] = RotorMode::PropLost;
    c.effectiveness[0] = 0.0;
    let forces = world.rotor_forces(&p, &hover, &c);
    assert_eq!(forces[0].0, 0.0);
    assert!(
        (forces[1].0 - t_hover).abs() < 1e-9,
        "regained: {}",
        forces[1].0
    );
}

#[test]
fn a_lost_propeller_runs_its_motor_up_and_a_stopped_motor_spins_down_under_its_drag() {
    let f = flight(
        "[world.rotor]\ninertia_kg_m2 = 5e-5\n\
         [[faults]]\nt_s = 0.0\nmotor = 1\nmode = \"prop-loss\"\n\
         [[faults]]\nt_s = 0.0\nmotor = 2\nmode = \"motor-stop\"\n",
    );
    let mut p = Plant::for_flight(&f).unwrap();
    let w0 = p.state().rotor_speed_rad_s[1];
    let hover = p.state().rotor_speed_rad_s;
    for _ in 0..500 {
        p.step(&hover);
    }
    let s = p.state();
    // Prop lost: runs towards 1100 rad/s with τ_up = 12.5 ms (0.5 s = 40 τ).
    assert!(
        (s.rotor_speed_rad_s[0] - 1100.0).abs() < 1e-6,
        "{}",
        s.rotor_speed_rad_s[0]
    );
    // Stopped: J·Ω̇ = −Kt·Ω², so Ω(t) = Ω₀ / (1 + Ω₀·Kt·t/J).
    let kt = params().drag_coefficient_n_m_s2_rad2;
    let expected = w0 / (1.0 + w0 * kt * 0.5 / 5e-5);
    let got = s.rotor_speed_rad_s[1];
    assert!(
        (got - expected).abs() < 1e-3 * expected,
        "{got} vs {expected}"
    );
    assert!(got < 0.7 * w0, "it slowed down: {got}");
    // The others still follow their command.
    assert!((s.rotor_speed_rad_s[4] - hover[4]).abs() < 1e-9);
}

#[test]
fn rotor_inertia_gives_a_yaw_reaction_and_a_gyroscopic_torque() {
    let p = params();
    let f = flight("[world.rotor]\ninertia_kg_m2 = 5e-5\n");
    let world = PlantWorld::drawn(&f.world, &p);
    let mut s = PlantState::at_rest_in_hover(&p, [0.0, 0.0, 10.0]);
    let hover = s.rotor_speed_rad_s;
    let c = ActuatorCondition::healthy();
    let calm = Vector3::zeros();
    // Speed up motor 1 (CCW from above, yaw sign −1) alone: the body yaws the other way.
    let mut cmd = hover;
    cmd[0] += 100.0;
    let d = world.derivative(&p, &s.to_array(), &cmd, &c, &calm);
    let nominal = PlantWorld::nominal(&p).derivative(&p, &s.to_array(), &cmd, &c, &calm);
    let accel = 100.0 / p.motor_time_constant_up_s;
    let expected = -5e-5 * accel / p.inertia_kg_m2[2];
    assert!(
        (d[12] - nominal[12] - expected).abs() < 1e-9,
        "{} {}",
        d[12],
        expected
    );
    // Rolling at 1 rad/s with unequal rotor speeds (net rotor momentum about z): −ω × h
    // pitches the body.
    s.body_rate_rad_s = Vector3::new(1.0, 0.0, 0.0);
    let mut speeds = hover;
    speeds[0] += 50.0; // CCW rotor faster: h_z = +J·50
    s.rotor_speed_rad_s = speeds;
    let d = world.derivative(&p, &s.to_array(), &speeds, &c, &calm);
    let n = PlantWorld::nominal(&p).derivative(&p, &s.to_array(), &speeds, &c, &calm);
    // −(ω × h)_y = −(ω_z h_x − ω_x h_z) = ω_x·h_z = 1·5e-5·50
    let expected = 5e-5 * 50.0 / p.inertia_kg_m2[1];
    assert!(
        (d[11] - n[11] - expected).abs() < 1e-9,
        "{} vs {expected}",
        d[11] - n[11]
    );
}

#[test]
fn a_steady_wind_drags_the_vehicle_downwind() {
    let f = flight(
        "[world.wind]\nspeed_min_m_s = 5.0\nspeed_max_m_s = 5.0\nfrom_deg = 90.0\n\
         [world.drag]\ncda_horizontal_m2 = 0.05\ncda_vertical_m2 = 0.1\n",
    );
    let mut p = Plant::for_flight(&f).unwrap();
    let hover = p.state().rotor_speed_rad_s;
    p.step(&hover);
    // From the east: the air moves towards −x at 5 m/s; F = ½ρ·CdA·v² = 0.5·1.225·0.05·25.
    let a_x = p.state().velocity_m_s.x / FRAME_PERIOD_S;
    let expected = -0.5 * 1.225 * 0.05 * 25.0 / params().mass_kg;
    assert!(
        (a_x - expected).abs() < 1e-3 * expected.abs(),
        "{a_x} vs {expected}"
    );
    assert!((p.air_velocity_m_s() - Vector3::new(-5.0, 0.0, 0.0)).norm() < 1e-12);
}

#[test]
fn a_centre_of_mass_offset_turns_equal_thrust_into_a_torque() {
    let p = params();
    let mut f = flight("");
    f.world.com_offset_m = [0.004, -0.003];
    let mut w = PlantWorld::drawn(&f.world, &p);
    w.nominal = false;
    let hover = [p.hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT];
    let (thrust, torque) = w.wrench(&p, &hover, &ActuatorCondition::healthy());
    // τ = Σ (rᵢ − r_cg) × Tᵢẑ = −r_cg × T ẑ = (−y_cg·T, x_cg·T, ·)
    assert!((torque.x - 0.003 * thrust).abs() < 1e-12, "{}", torque.x);
    assert!((torque.y - 0.004 * thrust).abs() < 1e-12, "{}", torque.y);
}

#[test]
fn euler_rates_match_a_numerical_derivative() {
    let mut init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 100.0]);
    init.attitude = UnitQuaternion::from_euler_angles(0.2, -0.3, 0.5);
    init.body_rate_rad_s = Vector3::new(0.4, -0.2, 0.3);
    init.rotor_speed_rad_s = [0.0; ROTOR_COUNT];
    let mut p = plant(init, &[]);
    let e0 = init.euler_rad();
    let rates = init.euler_rate_rad_s();
    p.step(&[0.0; ROTOR_COUNT]);
    let e1 = p.state().euler_rad();
    for k in 0..3 {
        let numeric = (e1[k] - e0[k]) / FRAME_PERIOD_S;
        assert!(
            (numeric - rates[k]).abs() < 2e-3,
            "axis {k}: {numeric} vs {}",
            rates[k]
        );
    }
}

#[test]
fn faults_are_due_exactly_at_their_start_frame_once() {
    let fault = |t_s, motor| Fault {
        t_s,
        motor,
        loss: Some(1.0),
        noise_sigma_rad_s: None,
        mode: FailureMode::Effectiveness,
    };
    let init = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, 10.0]);
    let hover = init.rotor_speed_rad_s;
    // Given out of order; two at the same time.
    let mut p = plant(init, &[fault(0.005, 2), fault(0.003, 1), fault(0.005, 7)]);
    let mut seen = Vec::new();
    for _ in 0..10 {
        for (start, f) in p.faults_due() {
            assert_eq!(*start, p.frame(), "due only at its start frame");
            seen.push((p.frame(), f.motor));
        }
        p.step(&hover);
    }
    assert_eq!(seen, [(3, 1), (5, 2), (5, 7)]);
}

/// The drawn world of [`flight`] with `extra`, and its plant-side form.
fn world_of(extra: &str) -> (Flight, PlantWorld) {
    let f = flight(extra);
    let w = PlantWorld::drawn(&f.world, &params());
    (f, w)
}

/// A torque-limited motor spins up at (Q_max − Q_aero)/J: J·Ω̇ = Q_max − k_Q·Ω², whose
/// solution is Ω(t) = a·tanh(a·k_Q·t/J + atanh(Ω₀/a)), a = √(Q_max/k_Q). The body feels
/// Q_max on that rotor's yaw axis.
#[test]
fn a_torque_limited_motor_spins_up_at_its_torque_limit() {
    let p = params();
    let (j, q_max) = (5e-5, 0.2);
    let f = flight(&format!(
        "[world.rotor]\ninertia_kg_m2 = {j}\nmotor_torque_max_n_m = {q_max}\n"
    ));
    let mut plant = Plant::for_flight(&f).unwrap();
    let hover = plant.state().rotor_speed_rad_s;
    let w0 = hover[0];
    let mut cmd = hover;
    cmd[0] = 1000.0;
    let steps = 10;
    for _ in 0..steps {
        plant.step(&cmd);
    }
    let kq = p.drag_coefficient_n_m_s2_rad2;
    let a = (q_max / kq).sqrt();
    let t = steps as f64 * FRAME_PERIOD_S;
    let expected = a * (a * kq * t / j + (w0 / a).atanh()).tanh();
    let got = plant.state().rotor_speed_rad_s[0];
    assert!(
        (got - expected).abs() < 1e-6 * expected,
        "{got} vs {expected}"
    );
    // Unlimited, the lag would have covered 1 − e^(−10/12.5) = 55 % of the step.
    let lag = w0 + (1000.0 - w0) * (1.0 - (-t / p.motor_time_constant_up_s).exp());
    assert!(got < w0 + 0.5 * (lag - w0), "{got} against the lag's {lag}");
    assert_eq!(plant.motor_torque_n_m()[0], q_max);
    assert!((plant.motor_torque_n_m()[1] - kq * hover[1] * hover[1]).abs() < 1e-12);
    // The metric's flag: limited during the spin-up, not while every rotor holds hover.
    assert!(plant.motor_torque_limited());
    let mut holding = Plant::for_flight(&f).unwrap();
    holding.step(&hover);
    assert!(!holding.motor_torque_limited());
}

/// Commanded down, a braking ESC pulls the rotor back with −Q_max; one without active
/// braking lets it coast under its drag alone (J·Ω̇ = −Q_aero).
#[test]
fn a_braking_esc_slows_the_rotor_faster_than_a_coasting_one() {
    let p = params();
    let s = PlantState::at_rest_in_hover(&p, [0.0, 0.0, 10.0]);
    let mut cmd = s.rotor_speed_rad_s;
    cmd[2] = 100.0;
    let c = ActuatorCondition::healthy();
    let calm = Vector3::zeros();
    let rotor = "[world.rotor]\ninertia_kg_m2 = 5e-5\nmotor_torque_max_n_m = 0.2\n";
    let (_, braking) = world_of(rotor);
    let (_, coasting) = world_of(&format!("{rotor}esc_active_braking = false\n"));
    let w = s.rotor_speed_rad_s[2];
    let q_aero = p.drag_coefficient_n_m_s2_rad2 * w * w;
    let b = braking.rotor_loads(&p, &s.rotor_speed_rad_s, &cmd, &c);
    assert_eq!(b.motor_torque_n_m[2], -0.2);
    assert!((b.accel_rad_s2[2] - (-0.2 - q_aero) / 5e-5).abs() < 1e-6);
    let k = coasting.rotor_loads(&p, &s.rotor_speed_rad_s, &cmd, &c);
    assert_eq!(k.motor_torque_n_m[2], 0.0);
    assert!((k.accel_rad_s2[2] + q_aero / 5e-5).abs() < 1e-6);
    // The body's yaw acceleration is the motor torques over I_zz (rotor 3 spins CW: +1).
    let d = braking.derivative(&p, &s.to_array(), &cmd, &c, &calm);
    let expected = octo_model::params::ROTORS
        .iter()
        .zip(b.motor_torque_n_m)
        .map(|(r, q)| r.spin.yaw_torque_sign() * q)
        .sum::<f64>()
        / p.inertia_kg_m2[2];
    assert!((d[12] - expected).abs() < 1e-9, "{} vs {expected}", d[12]);
}

/// The rotor drag of a hovering vehicle in a steady wind: Σ Hᵢ = −d·m·v (d the
/// mass-normalised coefficient, all rotors at hover speed), and with hubs above and below
/// the centre of mass it pitches the body: τ_y = (F/8)·Σ zᵢ.
#[test]
fn rotor_drag_is_linear_in_airspeed_and_acts_at_the_hubs() {
    let p = params();
    let (_, w) = world_of(
        "[world.aero]\nrotor_drag_hover_1_s = 0.3\nupper_hub_height_m = 0.06\nlower_hub_height_m = -0.02\n",
    );
    let s = PlantState::at_rest_in_hover(&p, [0.0, 0.0, 10.0]);
    let c = ActuatorCondition::healthy();
    let zero = Vector3::zeros();
    for v in [1.0, 4.0] {
        let air = Vector3::new(v, 0.0, 0.0);
        // The air moves at +x: relative to the vehicle, it blows at +x too.
        let (force, torque) = w.rotor_drag(&p, &s.rotor_speed_rad_s, &c, &air, &zero);
        let expected = -0.3 * p.mass_kg * v;
        assert!(
            (force.x - expected).abs() < 1e-9,
            "{} vs {expected}",
            force.x
        );
        assert_eq!(force.z, 0.0);
        let pitch = force.x / 8.0 * (4.0 * 0.06 - 4.0 * 0.02);
        assert!((torque.y - pitch).abs() < 1e-9, "{} vs {pitch}", torque.y);
        assert!(torque.z.abs() < 1e-12);
        // In the integrator: the vehicle at rest in air moving at −v is pushed towards −x.
        let d = w.derivative(&p, &s.to_array(), &s.rotor_speed_rad_s, &c, &(-air));
        assert!((d[3] - expected / p.mass_kg).abs() < 1e-9, "{}", d[3]);
    }
}

/// A yawing vehicle drags each rotor sideways through the air at r·ℓ: the rotor drag
/// damps the yaw with τ_z = −d·m·ℓ²·r (all rotors at hover speed, ℓ the arm).
#[test]
fn rotor_drag_damps_a_yaw_rate() {
    let p = params();
    let (_, w) = world_of("[world.aero]\nrotor_drag_hover_1_s = 0.3\n");
    let s = PlantState::at_rest_in_hover(&p, [0.0, 0.0, 10.0]);
    let c = ActuatorCondition::healthy();
    let r = 2.0;
    let (force, torque) = w.rotor_drag(
        &p,
        &s.rotor_speed_rad_s,
        &c,
        &Vector3::zeros(),
        &Vector3::new(0.0, 0.0, r),
    );
    let expected = -0.3 * p.mass_kg * p.arm_length_m.powi(2) * r;
    assert!(
        (torque.z - expected).abs() < 1e-9,
        "{} vs {expected}",
        torque.z
    );
    assert!(force.norm() < 1e-9, "the sideways forces cancel: {force}");
}

/// The lower rotor's losses follow the inflow ratio ρ = √(T_upper/T_lower): at hover ρ = 1
/// (the losses at hover), with the upper rotor at 1.2× speed ρ = 1.2, the thrust and torque
/// losses apart; never more than twice the hover loss.
#[test]
fn the_wake_loss_follows_the_inflow_ratio() {
    let p = params();
    let (_, w) = world_of(
        "[world.coaxial]\nlower_loss_at_hover = 0.15\nlower_torque_loss_at_hover = 0.05\n",
    );
    let c = ActuatorCondition::healthy();
    let hover = p.hover_rotor_speed_rad_s(ROTOR_COUNT);
    let t_hover = p.thrust_coefficient_n_s2_rad2 * hover * hover;
    let q_hover = p.drag_coefficient_n_m_s2_rad2 * hover * hover;
    for (upper, rho) in [(1.0f64, 1.0f64), (1.2, 1.2), (3.0, 3.0)] {
        let mut speeds = [hover; ROTOR_COUNT];
        speeds[0] = upper * hover;
        let f = w.rotor_forces(&p, &speeds, &c);
        let (kt, kq) = ((0.15 * rho).min(0.3), (0.05 * rho).min(0.1));
        assert!(
            (f[1].0 - (1.0 - kt) * t_hover).abs() < 1e-9,
            "{upper}: {}",
            f[1].0
        );
        assert!(
            (f[1].1 - (1.0 - kq) * q_hover).abs() < 1e-12,
            "{upper}: {}",
            f[1].1
        );
    }
    assert_eq!(crate::world::wake_inflow_ratio(0.0, 4.0), 0.0);
    assert_eq!(crate::world::wake_inflow_ratio(4.0, 0.0), 0.0);
}

/// The Dryden intensity follows the drawn steady wind, floored at the calm-air value, or is
/// the fixed setting when it does not follow the wind.
#[test]
fn turbulence_intensity_follows_the_drawn_wind() {
    let (f, _) = world_of(
        "[world.wind]\nspeed_min_m_s = 3.0\nspeed_max_m_s = 3.0\nturbulence_from_wind = true\nturbulence_w20_min_m_s = 1.0\n",
    );
    assert!((crate::world::turbulence_w20_m_s(&f.world) - 3.0).abs() < 1e-12);
    let (f, _) = world_of(
        "[world.wind]\nspeed_min_m_s = 0.2\nspeed_max_m_s = 0.2\nturbulence_from_wind = true\nturbulence_w20_min_m_s = 1.0\n",
    );
    assert_eq!(crate::world::turbulence_w20_m_s(&f.world), 1.0);
    let (f, _) = world_of(
        "[world.wind]\nspeed_min_m_s = 3.0\nspeed_max_m_s = 3.0\nturbulence_from_wind = false\nturbulence_w20_m_s = 7.7\n",
    );
    assert_eq!(crate::world::turbulence_w20_m_s(&f.world), 7.7);
}

/// The battery sags linearly over its pack: a full command reaches (1 − sag·t/pack) of the
/// maximum speed, then holds.
#[test]
fn the_battery_sag_lowers_the_reachable_speed() {
    let f = flight("[world.rotor]\nbattery_sag_frac = 0.1\nbattery_pack_s = 4.0\n");
    let mut plant = Plant::for_flight(&f).unwrap();
    let max = params().rotor_speed_max_rad_s;
    for _ in 0..2000 {
        plant.step(&[2000.0; ROTOR_COUNT]);
    }
    // After 2 s the limit is 0.95·max.
    let got = plant.state().rotor_speed_rad_s[3];
    // It trails the falling limit by its rate times τ: 0.025·max/s · 12.5 ms ≈ 3·10⁻⁴·max.
    assert!((got - 0.95 * max).abs() < 1e-3 * max, "{got}");
    for _ in 0..4000 {
        plant.step(&[2000.0; ROTOR_COUNT]);
    }
    let got = plant.state().rotor_speed_rad_s[3];
    assert!((got - 0.9 * max).abs() < 1e-6 * max, "held at 0.9: {got}");
}

/// The measured rotor speeds come in steps of the telemetry's resolution.
#[test]
fn rotor_speed_telemetry_is_quantised() {
    let f = flight("[world.rotor]\nspeed_telemetry_quantum_rad_s = 1.5\n");
    let mut plant = Plant::for_flight(&f).unwrap();
    plant.step(&[633.3; ROTOR_COUNT]);
    let truth = plant.state().rotor_speed_rad_s;
    let m = plant.measure();
    for (y, w) in m.rotor_speed_rad_s.iter().zip(truth) {
        assert_eq!((y / 1.5).round() * 1.5, *y);
        assert!((y - w).abs() <= 0.75 + 1e-12, "{y} vs {w}");
    }
    assert_ne!(m.rotor_speed_rad_s[0], truth[0]);
}

/// Integrates the ground world `w` from `s` with the rotors stopped for `seconds`, calling
/// `each` on every state.
fn on_the_ground(
    w: &PlantWorld,
    s: PlantState,
    seconds: f64,
    mut each: impl FnMut(&PlantState),
) -> PlantState {
    let p = params();
    let c = ActuatorCondition::healthy();
    let calm = Vector3::zeros();
    let mut x = s.to_array();
    for _ in 0..(seconds / FRAME_PERIOD_S).round() as usize {
        x = w.rk4_step(&p, &x, &[0.0; ROTOR_COUNT], &c, &calm, FRAME_PERIOD_S);
        each(&PlantState::from_array(&x));
    }
    PlantState::from_array(&x)
}

fn resting(z_m: f64) -> PlantState {
    let mut s = PlantState::at_rest_in_hover(&params(), [0.0, 0.0, z_m]);
    s.rotor_speed_rad_s = [0.0; ROTOR_COUNT];
    s
}

/// At rest on the gear with no thrust, the vehicle settles where its weight compresses the
/// four feet by the static deflection: 4k·δ = m·g, z = −δ, level.
#[test]
fn the_gear_carries_the_weight_at_its_static_deflection() {
    let (_, w) = world_of("[world.ground]\ncontact = true\nstatic_deflection_m = 0.01\n");
    assert!(!w.nominal);
    let s = on_the_ground(&w, resting(0.0), 3.0, |_| {});
    assert!((s.position_m.z + 0.01).abs() < 1e-6, "{}", s.position_m.z);
    assert!(s.velocity_m_s.norm() < 1e-6 && s.tilt_rad() < 1e-9);
}

/// Dropped from h, the vehicle touches down at √(2gh): the gear survives 0.15 m (1.72 m/s)
/// and breaks from 0.25 m (2.21 m/s) against its 2 m/s limit.
#[test]
fn a_touchdown_faster_than_the_gear_survives_is_a_crash() {
    let (_, w) = world_of("[world.ground]\ncontact = true\ntouchdown_speed_max_m_s = 2.0\n");
    for (h, crash) in [(0.15, false), (0.25, true)] {
        let mut hard = false;
        on_the_ground(&w, resting(h), 1.0, |s| {
            hard |= w
                .ground()
                .crashed(&s.position_m, &s.velocity_m_s, &s.attitude, s.tilt_rad());
        });
        assert_eq!(hard, crash, "dropped from {h} m");
    }
    // Without contact the plane holds nothing: the vehicle falls through it.
    let (_, open) = world_of("[world.ground]\ncontact = false\n");
    let s = on_the_ground(&open, resting(0.0), 0.5, |_| {});
    assert!(s.position_m.z < -1.0, "{}", s.position_m.z);
}

/// Over a ground that holds the vehicle up, the air allows any tilt short of upside down,
/// the ground none past the strike tilt (a propeller meets it); where the ground holds
/// nothing up the rule without a ground applies (60°).
#[test]
fn a_tilt_is_a_crash_past_90_degrees_in_the_air_and_past_the_strike_tilt_on_the_ground() {
    let (_, w) = world_of("[world.ground]\ncontact = true\nstrike_tilt_rad = 0.5\n");
    let g = w.ground();
    let tilted = |a: f64| UnitQuaternion::from_euler_angles(a, 0.0, 0.0);
    let still = Vector3::zeros();
    let up = |z: f64| Vector3::new(0.0, 0.0, z);
    let crashed = |z: f64, a: f64| g.crashed(&up(z), &still, &tilted(a), a);
    assert!(!crashed(2.0, 1.2), "70° two metres up flies on");
    assert!(crashed(2.0, 1.6), "past 90° in the air");
    // Tilted on the ground: a foot 0.2 m out at the tilt touches the plane.
    assert!(!crashed(0.0, 0.4));
    assert!(crashed(0.0, 0.6), "past the strike tilt on the ground");
    let (_, open) = world_of("[world.ground]\ncontact = false\n");
    let og = open.ground();
    assert!(
        og.crashed(&up(2.0), &still, &tilted(1.1), 1.1),
        "60° without a ground"
    );
    assert!(!og.crashed(&up(2.0), &still, &tilted(1.0), 1.0));
}

/// A vehicle sliding on its gear slows at μ·g (Coulomb friction): from 1 m/s it stops after
/// v²/(2μg) = 0.102 m with μ = 0.5.
#[test]
fn a_sliding_vehicle_stops_within_the_coulomb_distance() {
    let (_, w) = world_of("[world.ground]\ncontact = true\nfriction_coefficient = 0.5\n");
    let settled = on_the_ground(&w, resting(0.0), 1.0, |_| {});
    let mut s = settled;
    s.velocity_m_s = Vector3::new(1.0, 0.0, 0.0);
    let end = on_the_ground(&w, s, 2.0, |_| {});
    let slid = end.position_m.x;
    let expected = 1.0 / (2.0 * 0.5 * params().gravity_m_s2);
    // The regularised friction below 5 cm/s adds a few millimetres at the end.
    assert!(
        slid > expected && slid < expected + 0.01,
        "{slid} m against {expected} m"
    );
    assert!(end.velocity_m_s.norm() < 1e-3 && end.tilt_rad() < 0.01);
}

/// Proves the recorder reports touchdowns as physics gives them: dropped with its motors cut
/// from a hover at h, the vehicle touches down at about √(2gh) (less the motors' spin-down
/// impulse, g·τ_down/2 ≈ 0.12 m/s), level and without sliding; from 0.1 m (1.40 m/s) that is
/// a touchdown the 2 m/s gear survives, from 10 m (14.0 m/s) a hard one that ends the flight.
/// A flight that stays in the air has none.
#[test]
fn the_recorder_reports_each_touchdown_with_its_speeds_and_tilt() {
    use crate::recorder::FlightRecorder;
    use shared_types::messages::{FaultEstimate, VirtualInput};
    for (h, hard) in [(0.1, false), (10.0, true)] {
        let f = Flight::of(
            &Scenario::from_toml_str(&format!(
                "name = \"drop\"\nduration_s = 3.0\n[trajectory]\nkind = \"hover\"\n\
                 position_m = [0.0, 0.0, {h}]\n[world.ground]\ncontact = true\n\
                 touchdown_speed_max_m_s = 2.0\n"
            ))
            .unwrap(),
        );
        let mut plant = Plant::for_flight(&f).unwrap();
        let mut recorder = FlightRecorder::new(&f.scenario);
        for _ in 0..f.scenario.frames() {
            if !recorder.begin_frame(&plant) {
                break;
            }
            let cut = [0.0; ROTOR_COUNT];
            recorder.record(
                &plant,
                &VirtualInput::default(),
                &FaultEstimate::default(),
                &cut,
            );
            plant.step(&cut);
        }
        let s = recorder
            .finish(&f, Method::Sta, &plant, Default::default())
            .summary;
        let expected = (2.0 * params().gravity_m_s2 * h).sqrt();
        let t = s.touchdowns.first().copied().expect("a touchdown");
        assert!(
            t.vertical_speed_m_s < expected && t.vertical_speed_m_s > expected - 0.3,
            "from {h} m: {t:?}, √(2gh) = {expected}"
        );
        assert!(t.horizontal_speed_m_s < 1e-9 && t.tilt_rad < 1e-9, "{t:?}");
        assert_eq!(t.hard, hard, "from {h} m: {t:?}");
        assert_eq!(s.crashed, hard);
        assert_eq!(s.touchdowns.len(), 1, "{:?}", s.touchdowns);
    }
    // Hovering on commanded hover speeds: never on the ground, no touchdown.
    let f = flight("[world.ground]\ncontact = true\n");
    let mut plant = Plant::for_flight(&f).unwrap();
    let mut recorder = FlightRecorder::new(&f.scenario);
    let hover = [params().hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT];
    for _ in 0..2000 {
        assert!(recorder.begin_frame(&plant));
        recorder.record(
            &plant,
            &VirtualInput::default(),
            &FaultEstimate::default(),
            &hover,
        );
        plant.step(&hover);
    }
    let s = recorder
        .finish(&f, Method::Sta, &plant, Default::default())
        .summary;
    assert!(s.touchdowns.is_empty(), "{:?}", s.touchdowns);
}

/// Proves the recorder turns a revised declaration into what faults.csv reports: a total loss
/// of motor 5 at 1 s, the estimate declaring motor 6 at 1.10 s (detected at 1.08 s), then
/// motor 5 instead at 1.20 s as a runaway (motor 6 in the revised mask) — one fault isolated
/// as motor 5, revised from motor 6 at 1.2 s, mode prop-loss, and no false alarm.
#[test]
fn the_recorder_reports_a_revised_declaration_on_its_fault() {
    use crate::recorder::FlightRecorder;
    use shared_types::messages::{FaultEstimate, VirtualInput};
    use shared_types::scenario::FailureMode;
    let f = flight("[[faults]]\nt_s = 1.0\nmotor = 5\nloss = 1.0\n");
    let mut plant = Plant::for_flight(&f).unwrap();
    let mut recorder = FlightRecorder::new(&f.scenario);
    let hover = [params().hover_rotor_speed_rad_s(ROTOR_COUNT); ROTOR_COUNT];
    for k in 0..1500u64 {
        if !recorder.begin_frame(&plant) {
            break;
        }
        let mut e = FaultEstimate {
            health: [1.0; ROTOR_COUNT],
            ..FaultEstimate::default()
        };
        if k >= 1100 {
            e.detected_frame = 1080;
            e.health[5] = 0.0;
            e.failed_mask = 1 << 5;
            e.isolation_confidence = 0.99;
        }
        if k >= 1200 {
            e.detected_frame = 1200;
            e.health = [1.0; ROTOR_COUNT];
            e.health[4] = 0.0;
            e.failed_mask = 1 << 4;
            e.revised_mask = 1 << 5;
            e.runaway_mask = 1 << 4;
            e.isolation_confidence = 1.0;
        }
        recorder.record(&plant, &VirtualInput::default(), &e, &hover);
        plant.step(&hover);
    }
    let s = recorder
        .finish(&f, Method::AftcOnline, &plant, Default::default())
        .summary;
    assert_eq!(s.false_alarms, 0, "{:?}", s.faults);
    let r = &s.faults[0];
    assert_eq!(r.isolated_motor, Some(5), "{r:?}");
    assert_eq!(r.revised_from_motor, Some(6), "{r:?}");
    assert!((r.revised_s.unwrap() - 1.2).abs() < 1e-9, "{r:?}");
    assert!(
        (r.isolated_s.unwrap() - 1.1).abs() < 1e-9,
        "the first decision: {r:?}"
    );
    assert_eq!(r.mode_estimate, Some(FailureMode::PropLoss));
    assert!(!r.isolated_pair);
}
