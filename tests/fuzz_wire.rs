//! Property tests of what the stages receive: every wire message type built from random bit
//! patterns and adversarial values (NaN, ±inf, subnormals, huge values, frames from the past,
//! beyond the run or at u64::MAX, unknown codes), fed into the receive paths the stage loops
//! use ([`Receiver::frame`] and [`Receiver::admit`] of the controller, the FDD and the
//! allocator, [`arrival`] and [`Guard::admit`] of the plant, [`Validate`] of the supervisor and
//! monitor topics, [`Injection::check_for_run`] of the plant's injections).
//!
//! - Never a panic.
//! - A refused sample is counted, exactly once.
//! - What passes [`Validate`] is finite and within its sanity limits.
//! - Through the whole chain (plant → controller, FDD → allocator → plant) with samples
//!   corrupted at every hop: the allocator only ever emits finite commands within the motor
//!   limits that the plant accepts, and the plant's state stays finite.
//!
//! Cases: `PROPTEST_CASES` (default 512 for single messages, 48 for the chain).

use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_fdd::{DetectorConfig, FaultDetector};
use octo_model::{FRAME_PERIOD_S, FrameGap, ROTOR_COUNT};
use octo_plant::Plant;
use octo_runtime::stage::{Arrival, Guard, Receiver, Skip, arrival};
use proptest::prelude::*;
use shared_types::messages::validate::limits;
use shared_types::messages::*;
use shared_types::scenario::{Method, Scenario};

use octo_tests::{proptest_cases as cases, proptest_config as config};

/// Frames of the runs the chain flies (0.2 s): frames beyond them are easy to reach.
const RUN_FRAMES: u64 = 200;

/// An adversarial float: any bit pattern, the special values, subnormals, huge and ordinary.
fn float() -> impl Strategy<Value = f64> {
    prop_oneof![
        3 => any::<u64>().prop_map(f64::from_bits),
        1 => proptest::sample::select(vec![
            f64::NAN,
            -f64::NAN,
            f64::from_bits(0x7ff0_0000_0000_0001), // a signalling NaN
            f64::INFINITY,
            f64::NEG_INFINITY,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            -0.0,
            0.0,
            1e300,
            -1e300,
            1e6 + 1.0,
            1e5 + 1.0,
            -1.0,
            1.0 + f64::EPSILON,
        ]),
        1 => (1u64..(1 << 52)).prop_map(f64::from_bits), // subnormals
        3 => -1e3..1e3f64,
        1 => -1.0..2.0f64,
    ]
}

/// An adversarial frame number for a chain at frame `k`.
fn frame(k: u64) -> impl Strategy<Value = u64> {
    prop_oneof![
        Just(k),
        Just(k.saturating_sub(1)),
        Just(0),
        Just(k + 1),
        Just(RUN_FRAMES - 1),
        Just(RUN_FRAMES),
        Just(limits::MAX_FRAME),
        Just(limits::MAX_FRAME + 1),
        Just(u64::MAX),
        Just(NOT_DETECTED - 1),
        any::<u64>(),
    ]
}

fn header() -> impl Strategy<Value = Header> {
    (
        frame(0),
        prop_oneof![Just(None), float().prop_map(Some)],
        any::<u64>(),
        any::<u64>(),
    )
        .prop_map(|(frame, time, origin, publish)| Header {
            frame,
            sim_time_s: time.unwrap_or(frame as f64 * FRAME_PERIOD_S),
            origin_stamp_ns: origin,
            publish_stamp_ns: publish,
        })
}

fn floats<const N: usize>() -> impl Strategy<Value = [f64; N]> {
    proptest::collection::vec(float(), N).prop_map(|v| v.try_into().expect("N floats"))
}

fn code() -> impl Strategy<Value = u32> {
    prop_oneof![0u32..6, any::<u32>()]
}

fn state_sample() -> impl Strategy<Value = StateSample> {
    (
        header(),
        floats::<3>(),
        floats::<3>(),
        floats::<3>(),
        floats::<3>(),
        floats::<3>(),
        floats::<8>(),
    )
        .prop_map(|(header, p, v, a, e, b, w)| StateSample {
            header,
            position_m: p,
            velocity_m_s: v,
            attitude_rad: a,
            euler_rate_rad_s: e,
            body_rate_rad_s: b,
            rotor_speed_rad_s: w,
        })
}

fn virtual_input() -> impl Strategy<Value = VirtualInput> {
    (
        header(),
        float(),
        floats::<3>(),
        floats::<3>(),
        floats::<3>(),
    )
        .prop_map(
            |(header, thrust_n, torque_n_m, position_ref_m, attitude_ref_rad)| VirtualInput {
                header,
                thrust_n,
                torque_n_m,
                position_ref_m,
                attitude_ref_rad,
            },
        )
}

fn fault_estimate() -> impl Strategy<Value = FaultEstimate> {
    (
        header(),
        floats::<3>(),
        floats::<3>(),
        floats::<8>(),
        any::<[u8; 6]>(),
        frame(0),
        float(),
        floats::<8>(),
        float(),
    )
        .prop_map(
            |(header, r, t, health, masks, detected_frame, c, speed, speed_th)| FaultEstimate {
                header,
                residual_rad: r,
                threshold_rad: t,
                health,
                failed_mask: masks[0],
                suspect_mask: masks[1],
                withheld_mask: masks[2],
                revised_mask: masks[3],
                stopped_mask: masks[4],
                runaway_mask: masks[5],
                detected_frame,
                isolation_confidence: c,
                speed_residual_rad_s: speed,
                speed_threshold_rad_s: speed_th,
            },
        )
}

fn motor_command() -> impl Strategy<Value = MotorCommand> {
    (header(), floats::<8>(), floats::<4>(), any::<u8>()).prop_map(|(header, w, a, mask)| {
        MotorCommand {
            header,
            rotor_speed_cmd_rad_s: w,
            achieved_thrust_n: a[0],
            achieved_torque_n_m: [a[1], a[2], a[3]],
            saturated_mask: mask,
        }
    })
}

fn percentiles() -> impl Strategy<Value = Percentiles> {
    (any::<u64>(), floats::<4>()).prop_map(|(count, p)| Percentiles {
        count,
        p50_us: p[0],
        p99_us: p[1],
        p999_us: p[2],
        max_us: p[3],
    })
}

fn all_finite(values: &[f64]) -> bool {
    values.iter().all(|v| v.is_finite())
}

fn within(values: &[f64], limit: f64) -> bool {
    values.iter().all(|v| v.is_finite() && v.abs() <= limit)
}

/// The header of an accepted frame sample is a run's frame with that frame's time.
fn sane_header(h: &Header) -> bool {
    h.frame <= limits::MAX_FRAME
        && h.sim_time_s.is_finite()
        && (h.sim_time_s - h.frame as f64 * FRAME_PERIOD_S).abs() <= 0.5 * FRAME_PERIOD_S
}

proptest! {
    #![proptest_config(config(cases(512)))]

    /// Proves a state sample that passes validation is finite and within the sanity limits.
    #[test]
    fn a_state_sample_passes_only_when_sane(s in state_sample()) {
        if s.validate().is_ok() {
            prop_assert!(sane_header(&s.header));
            prop_assert!(within(&s.position_m, limits::POSITION_M));
            prop_assert!(within(&s.velocity_m_s, limits::VELOCITY_M_S));
            prop_assert!(within(&s.attitude_rad, limits::ANGLE_RAD));
            prop_assert!(within(&s.euler_rate_rad_s, limits::RATE_RAD_S));
            prop_assert!(within(&s.body_rate_rad_s, limits::RATE_RAD_S));
            prop_assert!(within(&s.rotor_speed_rad_s, limits::ROTOR_SPEED_RAD_S));
        }
    }

    /// Proves the frame samples (virtual input, fault estimate, motor command) pass validation
    /// only when sane; a motor command also only when no speed is negative.
    #[test]
    fn frame_samples_pass_only_when_sane(
        u in virtual_input(),
        e in fault_estimate(),
        c in motor_command(),
    ) {
        if u.validate().is_ok() {
            prop_assert!(sane_header(&u.header));
            prop_assert!(within(&[u.thrust_n], limits::THRUST_N));
            prop_assert!(within(&u.torque_n_m, limits::TORQUE_N_M));
            prop_assert!(within(&u.position_ref_m, limits::POSITION_M));
            prop_assert!(within(&u.attitude_ref_rad, limits::ANGLE_RAD));
        }
        if e.validate().is_ok() {
            prop_assert!(sane_header(&e.header));
            prop_assert!(within(&e.residual_rad, limits::ANGLE_RAD));
            prop_assert!(e.health.iter().all(|h| (0.0..=1.0).contains(h)));
            prop_assert!((0.0..=1.0).contains(&e.isolation_confidence));
            prop_assert!(e.threshold_rad.iter().all(|t| (0.0..=limits::ANGLE_RAD).contains(t)));
            prop_assert!(e.detected_frame == NOT_DETECTED || e.detected_frame <= e.header.frame);
        }
        if c.validate().is_ok() {
            prop_assert!(sane_header(&c.header));
            prop_assert!(c.rotor_speed_cmd_rad_s.iter().all(|w| (0.0..=limits::ROTOR_SPEED_RAD_S).contains(w)));
        }
    }

    /// Proves the supervisor's and the monitors' topics (status, telemetry, control, events)
    /// and the plant's injections pass validation only with known codes and sane values, and
    /// that reading an accepted one (its codes, its text) cannot fail.
    #[test]
    fn lifecycle_events_and_injections_pass_only_when_known(
        codes in proptest::collection::vec(code(), 8),
        words in any::<[u64; 4]>(),
        value in float(),
        p in proptest::collection::vec(percentiles(), 5),
        text in any::<[u8; EVENT_TEXT_BYTES]>(),
        at_frame in frame(0),
    ) {
        let status = Status { stage: codes[0], state: codes[1], pid: codes[2], restart: codes[3], frame: words[0], stamp_ns: words[1] };
        if status.validate().is_ok() {
            prop_assert!(status.stage().is_ok() && status.state().is_ok() && status.restart().is_ok());
        }
        let telemetry = Telemetry {
            stage: codes[0],
            pid: codes[2],
            frames: words[0],
            exec: p[0], period: p[1], latency: p[2], lateness: p[3], wakeup: p[4],
            deadline_misses: words[1],
            rejected_samples: words[2],
            overruns: words[3],
            attributed_misses: words,
            final_report: codes[4],
            reserved: codes[5],
        };
        if telemetry.validate().is_ok() {
            prop_assert!(telemetry.stage().is_ok());
            for q in &p {
                prop_assert!(all_finite(&[q.p50_us, q.p99_us, q.p999_us, q.max_us]));
                prop_assert!(q.p50_us >= 0.0 && q.max_us >= 0.0);
            }
        }
        let control = Control { seq: words[0], command: codes[1], reserved: codes[2], start_stamp_ns: words[1] };
        if control.validate().is_ok() {
            prop_assert!(control.command().is_ok());
        }
        let event = Event {
            seq: words[0], kind: codes[0], stage: codes[1], frame: words[1], motor: codes[2],
            code: codes[3], value, pid: codes[4], count: codes[5], text_bytes: text,
        };
        let _ = event.text();
        let _ = (event.action(), event.injection_kind());
        if event.validate().is_ok() {
            prop_assert!(event.kind().is_ok() && event.stage().is_ok() && value.is_finite());
        }
        let injection = Injection { seq: words[0], motor: codes[6], kind: codes[7], value, at_frame };
        match injection.check_for_run(RUN_FRAMES) {
            Ok(kind) => {
                prop_assert!(injection.validate().is_ok());
                let index = injection.motor_index();
                prop_assert!(matches!(index, Ok(i) if i < ROTOR_COUNT));
                prop_assert!(at_frame == INJECT_NOW || at_frame < RUN_FRAMES);
                match kind {
                    InjectionKind::Loss => prop_assert!((0.0..=1.0).contains(&value)),
                    InjectionKind::Noise => prop_assert!(value.is_finite() && value >= 0.0),
                    InjectionKind::Clear => {}
                }
            }
            Err(_) => prop_assert!(
                injection.validate().is_err() || (at_frame != INJECT_NOW && at_frame >= RUN_FRAMES)
            ),
        }
    }

    /// Proves a receiver refuses and counts exactly the samples it must — a frame beyond the
    /// run, or a new frame whose values fail validation — drops stale frames uncounted, and
    /// only ever hands on a valid sample (itself, or the last good one re-stamped with a sane
    /// header).
    #[test]
    fn a_receiver_counts_every_refusal_once_and_hands_on_only_valid_samples(
        samples in proptest::collection::vec(state_sample(), 1..40),
    ) {
        let mut rx = Receiver::<StateSample>::new(RUN_FRAMES);
        let mut rejected = 0u64;
        let mut next = 0u64;
        for s in samples {
            let before = rejected;
            let frame = s.header.frame;
            match rx.frame(&s, &mut rejected) {
                Err(Skip::Impossible) => {
                    prop_assert!(frame >= RUN_FRAMES);
                    prop_assert_eq!(rejected, before + 1);
                }
                Err(Skip::Stale) => {
                    prop_assert!(frame < next);
                    prop_assert_eq!(rejected, before);
                }
                Ok(f) => {
                    prop_assert!(f == frame && f >= next && f < RUN_FRAMES);
                    next = f + 1;
                    let valid = s.validate().is_ok();
                    let admitted = rx.admit(s, &mut rejected);
                    prop_assert_eq!(rejected, before + u64::from(!valid));
                    if let Some(v) = admitted {
                        prop_assert!(v.validate().is_ok(), "handed on an invalid sample: {v:?}");
                        prop_assert_eq!(v.header.frame, frame);
                    }
                }
            }
        }
    }

    /// Proves the plant takes only the awaited frame's command, refuses and counts one from a
    /// frame it has not reached, and never holds a non-finite or negative command.
    #[test]
    fn the_plant_holds_only_valid_commands(
        commands in proptest::collection::vec((motor_command(), 0u64..RUN_FRAMES), 1..40),
    ) {
        let mut guard = Guard::<MotorCommand>::default();
        let mut rejected = 0u64;
        let mut hold = [0.0; ROTOR_COUNT];
        for (c, due) in commands {
            let before = rejected;
            match arrival(due, c.header.frame) {
                Arrival::Due => {
                    let valid = c.validate().is_ok();
                    if let Some(c) = guard.admit(c, &mut rejected) {
                        hold = c.rotor_speed_cmd_rad_s;
                    }
                    prop_assert_eq!(rejected, before + u64::from(!valid));
                }
                Arrival::Late => prop_assert!(c.header.frame < due),
                Arrival::Ahead => prop_assert!(c.header.frame > due),
            }
            prop_assert!(hold.iter().all(|w| w.is_finite() && *w >= 0.0), "{hold:?}");
        }
    }

    /// Proves the allocator's output is finite and within the motor limits (or 0 for a motor
    /// switched off) for every method and any input at all — even the NaN, infinite and huge
    /// ones the receivers refuse.
    #[test]
    fn the_allocator_never_commands_a_non_finite_or_out_of_range_speed(
        method in proptest::sample::select(Method::ALL.to_vec()),
        inputs in proptest::collection::vec((virtual_input(), fault_estimate()), 1..8),
    ) {
        let vehicle = octo_model::params::VehicleParams::default();
        let mut allocator = AllocatorStage::for_method(method, &vehicle).unwrap();
        for (u, e) in inputs {
            let w = allocator.allocate(u.thrust_n, &u.torque_n_m, &e);
            for x in w {
                prop_assert!(
                    x == 0.0 || (vehicle.rotor_speed_min_rad_s..=vehicle.rotor_speed_max_rad_s).contains(&x),
                    "{method}: {w:?} for {u:?}, {e:?}"
                );
            }
        }
    }
}

proptest! {
    #![proptest_config(config(cases(256)))]

    /// Proves `octo monitor`'s state takes any samples and events at all without a panic, and
    /// its snapshot still renders as text and as JSON without a null (a NaN) in it.
    #[test]
    fn the_monitor_takes_anything_and_still_renders(
        states in proptest::collection::vec(state_sample(), 0..4),
        inputs in proptest::collection::vec(virtual_input(), 0..4),
        estimates in proptest::collection::vec(fault_estimate(), 0..4),
        commands in proptest::collection::vec(motor_command(), 0..4),
        p in proptest::collection::vec(percentiles(), 5),
        codes in proptest::collection::vec(code(), 8),
        words in any::<[u64; 4]>(),
        value in float(),
    ) {
        let mut m = octo::monitor::state::MonitorState::new("r", "s", "hybrid", "realtime");
        m.set_time(words[3]);
        m.status(&Status { stage: codes[0], state: codes[1], pid: codes[2], restart: 0, frame: words[0], stamp_ns: words[1] });
        m.status(&Status { stage: codes[0], state: codes[1], pid: codes[2], restart: 0, frame: words[2], stamp_ns: words[3] });
        m.telemetry(&Telemetry {
            stage: codes[3], exec: p[0], period: p[1], latency: p[2], lateness: p[3], wakeup: p[4],
            attributed_misses: words, ..Default::default()
        });
        m.event(&Event { kind: codes[4], stage: codes[5], motor: codes[6], code: codes[7], value, frame: words[0], ..Default::default() });
        for s in &states { m.state(s); }
        for u in &inputs { m.virtual_input(u); }
        for e in &estimates { m.fault_estimate(e); }
        for c in &commands { m.motor_command(c); }
        let snapshot = m.snapshot();
        let _ = octo::monitor::text::render_text(&snapshot);
        let json = octo::monitor::text::render_json(&snapshot).unwrap();
        let parsed: serde_json::Value = serde_json::from_str(&json).unwrap();
        let vehicle = parsed["vehicle"].to_string();
        prop_assert!(!vehicle.contains("null"), "a non-finite value reached the snapshot: {vehicle}");
    }
}

/// One corruption of a sample travelling between two stages.
#[derive(Debug, Clone)]
enum Corrupt {
    /// Unchanged.
    None,
    /// One float (by index, modulo the sample's floats) replaced.
    Value(usize, f64),
    /// The frame replaced (the time kept: a frame/time mismatch, or a plausible other frame).
    Frame(u64, bool),
    /// The time replaced.
    Time(f64),
}

fn corrupt(k: u64) -> impl Strategy<Value = Corrupt> {
    prop_oneof![
        6 => Just(Corrupt::None),
        3 => (0..64usize, float()).prop_map(|(i, v)| Corrupt::Value(i, v)),
        1 => (frame(k), any::<bool>()).prop_map(|(f, t)| Corrupt::Frame(f, t)),
        1 => float().prop_map(Corrupt::Time),
    ]
}

/// The floats of a sample, to corrupt one.
trait Floats {
    fn floats(&mut self) -> Vec<&mut f64>;
    fn header_mut(&mut self) -> &mut Header;
}

impl Floats for StateSample {
    fn floats(&mut self) -> Vec<&mut f64> {
        self.position_m
            .iter_mut()
            .chain(&mut self.velocity_m_s)
            .chain(&mut self.attitude_rad)
            .chain(&mut self.euler_rate_rad_s)
            .chain(&mut self.body_rate_rad_s)
            .chain(&mut self.rotor_speed_rad_s)
            .collect()
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

impl Floats for VirtualInput {
    fn floats(&mut self) -> Vec<&mut f64> {
        std::iter::once(&mut self.thrust_n)
            .chain(&mut self.torque_n_m)
            .chain(&mut self.position_ref_m)
            .chain(&mut self.attitude_ref_rad)
            .collect()
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

impl Floats for FaultEstimate {
    fn floats(&mut self) -> Vec<&mut f64> {
        self.residual_rad
            .iter_mut()
            .chain(&mut self.threshold_rad)
            .chain(&mut self.health)
            .chain(std::iter::once(&mut self.isolation_confidence))
            .collect()
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

impl Floats for MotorCommand {
    fn floats(&mut self) -> Vec<&mut f64> {
        let mut f: Vec<&mut f64> = self.rotor_speed_cmd_rad_s.iter_mut().collect();
        f.push(&mut self.achieved_thrust_n);
        f.extend(self.achieved_torque_n_m.iter_mut());
        f
    }
    fn header_mut(&mut self) -> &mut Header {
        &mut self.header
    }
}

fn apply<T: Floats>(mut sample: T, c: &Corrupt) -> T {
    match *c {
        Corrupt::None => {}
        Corrupt::Value(i, v) => {
            let mut f = sample.floats();
            let n = f.len();
            *f[i % n] = v;
        }
        Corrupt::Frame(frame, keep_time) => {
            let h = sample.header_mut();
            h.frame = frame;
            if !keep_time {
                h.sim_time_s = frame as f64 * FRAME_PERIOD_S;
            }
        }
        Corrupt::Time(t) => sample.header_mut().sim_time_s = t,
    }
    sample
}

/// What one frame of the chain suffers: a corruption on each of its four hops.
fn hops() -> impl Strategy<Value = Vec<[Corrupt; 5]>> {
    proptest::collection::vec(
        [corrupt(0), corrupt(0), corrupt(0), corrupt(0), corrupt(0)],
        20..60,
    )
}

/// Counts a receiver's refusal of `sample` as the stage loops do, and checks it is counted
/// exactly when it must be. Returns the value to act on (with its frame).
fn receive<T: shared_types::messages::Framed + Validate + std::fmt::Debug>(
    rx: &mut Receiver<T>,
    sample: T,
    rejected: &mut u64,
) -> Result<Option<T>, TestCaseError> {
    let before = *rejected;
    let frame = sample.header().frame;
    match rx.frame(&sample, rejected) {
        Err(Skip::Impossible) => {
            prop_assert!(frame >= RUN_FRAMES && *rejected == before + 1);
            Ok(None)
        }
        Err(Skip::Stale) => {
            prop_assert_eq!(*rejected, before);
            Ok(None)
        }
        Ok(_) => {
            let valid = sample.validate().is_ok();
            let v = rx.admit(sample, rejected);
            prop_assert_eq!(*rejected, before + u64::from(!valid));
            if let Some(v) = &v {
                prop_assert!(v.validate().is_ok(), "handed on {v:?}");
            }
            Ok(v)
        }
    }
}

proptest! {
    #![proptest_config(config(cases(48)))]

    /// Proves the whole chain survives corruption at every hop: plant → controller and FDD →
    /// allocator → plant, each receiving through the stage loops' own receive path. The
    /// allocator's command is always finite, within the motor limits and accepted by the
    /// plant; the plant's state stays finite; every refusal is counted once.
    #[test]
    fn corrupted_samples_never_reach_the_plant(
        method in proptest::sample::select(Method::ALL.to_vec()),
        scenario in proptest::sample::select(vec!["fault-free", "total-loss"]),
        hops in hops(),
    ) {
        let path = octo_tests::scenario(scenario);
        let s = Scenario::load(&path).unwrap().with_duration_s(RUN_FRAMES as f64 * FRAME_PERIOD_S).unwrap();
        let vehicle = s.vehicle;
        let mut plant = Plant::for_scenario(&s).unwrap();
        let mut controller = FlightController::new(method, vehicle, s.trajectory)
            .with_world(s.stage_world());
        let mut detector = FaultDetector::new(vehicle, DetectorConfig::default());
        let mut allocator = AllocatorStage::for_method(method, &vehicle).unwrap();
        let mut gap = FrameGap::default();
        let (mut c_rx, mut f_rx) = (Receiver::new(RUN_FRAMES), Receiver::new(RUN_FRAMES));
        let (mut u_rx, mut e_rx) = (Receiver::<VirtualInput>::new(RUN_FRAMES), Receiver::<FaultEstimate>::new(RUN_FRAMES));
        let mut cmd_guard = Guard::<MotorCommand>::default();
        let mut rejected = [0u64; 4];
        let mut hold = plant.state().rotor_speed_rad_s;
        let mut last_e: Option<FaultEstimate> = None;
        for hop in &hops {
            let k = plant.frame();
            if k >= RUN_FRAMES {
                break;
            }
            let y = plant.measure();
            // Controller and FDD: state in (each its own copy, corrupted on its own hop).
            let u = receive(&mut c_rx, apply(y, &hop[0]), &mut rejected[1])?
                .map(|v| {
                    let mut u = controller.step(&v, gap.dt_s(v.header.frame));
                    u.header = v.header;
                    u
                });
            let e = receive(&mut f_rx, apply(y, &hop[1]), &mut rejected[2])?
                .map(|v| {
                    let mut e = detector.step(&v, FRAME_PERIOD_S);
                    e.header = v.header;
                    e
                });
            // Allocator: virtual input and fault estimate of the frame in, command out.
            let e = e.map(|e| apply(e, &hop[3]));
            if let Some(e) = e.filter(|e| e_rx.possible(e, &mut rejected[3])) {
                last_e = Some(e);
            }
            let cmd = match u.map(|u| apply(u, &hop[2])) {
                Some(u) => match receive(&mut u_rx, u, &mut rejected[3])? {
                    Some(a) => {
                        let b = match last_e {
                            Some(b) if b.header.frame == a.header.frame => {
                                e_rx.admit(b, &mut rejected[3]).unwrap_or_default()
                            }
                            _ => e_rx.last().copied().unwrap_or_default(),
                        };
                        let c = allocator.command(&a, &b);
                        let w = c.rotor_speed_cmd_rad_s;
                        for x in w {
                            prop_assert!(
                                x == 0.0 || (vehicle.rotor_speed_min_rad_s..=vehicle.rotor_speed_max_rad_s).contains(&x),
                                "{method}: {w:?}"
                            );
                        }
                        prop_assert!(c.validate().is_ok(), "the allocator emitted {c:?}");
                        Some(c)
                    }
                    None => None,
                },
                None => None,
            };
            // Plant: the frame's command, if it came, else hold the last good one.
            if let Some(c) = cmd.map(|c| apply(c, &hop[4])) {
                match arrival(k, c.header.frame) {
                    Arrival::Due => {
                        if let Some(c) = cmd_guard.admit(c, &mut rejected[0]) {
                            hold = c.rotor_speed_cmd_rad_s;
                        }
                    }
                    Arrival::Late => {}
                    Arrival::Ahead => rejected[0] += 1,
                }
            }
            plant.step(&hold);
            prop_assert!(
                plant.state_array().iter().all(|x| x.is_finite()),
                "{method}: the plant's state went non-finite at frame {k}"
            );
        }
    }
}
