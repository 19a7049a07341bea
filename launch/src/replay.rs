//! `octo replay`: one stage fed, frame by frame, the inputs it received in a flight log, its
//! outputs compared bit for bit with the logged ones — or, with other parameters, what they
//! change (the FDD engineer's tuning loop on recorded flights).
//!
//! | stage | fed | compared with |
//! |---|---|---|
//! | `controller` | `/measurement` | `/controller/virtual_input` |
//! | `fdd` | `/measurement` | `/fdd/fault_estimate` |
//! | `allocator` | `/controller/virtual_input`, `/fdd/fault_estimate` | `/allocator/motor_command` |
//! | `plant` | the commands applied (`/plant/rotors`), `/injections` | `/measurement` |
//!
//! Each stage is rebuilt from the log's metadata (the flight, the method, the gains and FDD
//! settings the run used) and receives its inputs through the runtime's guard, as in a
//! multi-process run (a refused NaN sample is replaced by the last good one). Compared: every
//! payload field and the header's frame and simulated time, not the clock stamps.

use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_controller::gains::Gains;
use octo_fdd::{DetectorConfig, FaultDetector};
use octo_flightlog::reader::{FlightLog, LoggedFrame};
use octo_model::{FRAME_PERIOD_S, FrameGap};
use octo_plant::Plant;
use octo_runtime::stage::Guard;
use serde::Serialize;
use shared_types::flight::Flight;
use shared_types::messages::{
    FaultEstimate, Framed, Header, InjectionKind, MotorCommand, Stage, StateSample, VirtualInput,
};
use shared_types::scenario::{Method, StageFaultKind};

/// Why a replay cannot run (bad input: exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The log's metadata does not rebuild the run.
    #[error("the log's {what} metadata does not read: {detail}")]
    Metadata { what: &'static str, detail: String },
    /// The parameters file is not valid for the stage.
    #[error("{0}")]
    Params(String),
    /// The stage cannot be built.
    #[error("cannot build the {stage}: {detail}")]
    Build { stage: &'static str, detail: String },
    /// The log holds none of the stage's inputs.
    #[error("the log holds no frame with the {stage}'s inputs and outputs")]
    Empty { stage: &'static str },
}

/// The first field that differs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Difference {
    pub frame: u64,
    pub field: String,
    pub logged: String,
    pub replayed: String,
}

/// A decision of the FDD: a change of its declared, suspected or withheld motors.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Decision {
    pub frame: u64,
    pub t_s: f64,
    pub failed: Vec<u8>,
    pub suspect: Vec<u8>,
    pub withheld: Vec<u8>,
}

/// What a replay found.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ReplayReport {
    pub stage: String,
    /// Frames fed and compared.
    pub frames: u64,
    /// Frames whose output differs.
    pub differing_frames: u64,
    /// The first difference.
    pub first_difference: Option<Difference>,
    /// Frames the stage was fed whose output the log does not hold (the plant had not
    /// received it), first ten.
    pub unlogged_frames: Vec<u64>,
    /// How many.
    pub unlogged_count: usize,
    /// Whether this stage replays exactly from a log of this mode ([`replays_exactly`]):
    /// when false, differences are expected and are not a fault of the stage.
    pub exact: bool,
    /// FDD only: its decisions in the log and in the replay.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub decisions: Option<(Vec<Decision>, Vec<Decision>)>,
}

/// Parameters that replace the run's for a replay (`--with-params`): a TOML table whose keys
/// override the run's settings of that stage (FDD: `DetectorConfig`; controller: `Gains`).
#[derive(Debug, Clone, Default)]
pub struct Overrides(pub Option<toml::Table>);

/// Fields of a sample, as bits (NaN compared by its bits, −0 apart from +0).
type Fields = Vec<(&'static str, Vec<u64>, Vec<f64>)>;

fn bits(name: &'static str, v: &[f64]) -> (&'static str, Vec<u64>, Vec<f64>) {
    (name, v.iter().map(|x| x.to_bits()).collect(), v.to_vec())
}

fn header_fields(h: &Header) -> Fields {
    vec![
        ("header.frame", vec![h.frame], vec![h.frame as f64]),
        bits("header.sim_time_s", &[h.sim_time_s]),
    ]
}

fn state_fields(s: &StateSample) -> Fields {
    let mut f = header_fields(&s.header);
    f.extend([
        bits("position_m", &s.position_m),
        bits("velocity_m_s", &s.velocity_m_s),
        bits("attitude_rad", &s.attitude_rad),
        bits("euler_rate_rad_s", &s.euler_rate_rad_s),
        bits("body_rate_rad_s", &s.body_rate_rad_s),
        bits("rotor_speed_rad_s", &s.rotor_speed_rad_s),
    ]);
    f
}

fn virtual_input_fields(u: &VirtualInput) -> Fields {
    let mut f = header_fields(&u.header);
    f.extend([
        bits("thrust_n", &[u.thrust_n]),
        bits("torque_n_m", &u.torque_n_m),
        bits("position_ref_m", &u.position_ref_m),
        bits("attitude_ref_rad", &u.attitude_ref_rad),
    ]);
    f
}

fn estimate_fields(e: &FaultEstimate) -> Fields {
    let mut f = header_fields(&e.header);
    let mask = |name, m: u8| (name, vec![u64::from(m)], vec![f64::from(m)]);
    f.extend([
        bits("residual_rad", &e.residual_rad),
        bits("threshold_rad", &e.threshold_rad),
        bits("health", &e.health),
        mask("failed_mask", e.failed_mask),
        mask("suspect_mask", e.suspect_mask),
        mask("withheld_mask", e.withheld_mask),
        mask("revised_mask", e.revised_mask),
        mask("stopped_mask", e.stopped_mask),
        mask("runaway_mask", e.runaway_mask),
        bits("speed_residual_rad_s", &e.speed_residual_rad_s),
        bits("speed_threshold_rad_s", &[e.speed_threshold_rad_s]),
        (
            "detected_frame",
            vec![e.detected_frame],
            vec![e.detected_frame as f64],
        ),
        bits("isolation_confidence", &[e.isolation_confidence]),
    ]);
    f
}

fn command_fields(c: &MotorCommand) -> Fields {
    let mut f = header_fields(&c.header);
    f.extend([
        bits("rotor_speed_cmd_rad_s", &c.rotor_speed_cmd_rad_s),
        bits("achieved_thrust_n", &[c.achieved_thrust_n]),
        bits("achieved_torque_n_m", &c.achieved_torque_n_m),
        (
            "saturated_mask",
            vec![u64::from(c.saturated_mask)],
            vec![f64::from(c.saturated_mask)],
        ),
    ]);
    f
}

/// The first differing field of two samples' fields.
fn first_difference(frame: u64, logged: &Fields, replayed: &Fields) -> Option<Difference> {
    for ((name, a_bits, a), (_, b_bits, b)) in logged.iter().zip(replayed) {
        if a_bits != b_bits {
            let i = a_bits
                .iter()
                .zip(b_bits)
                .position(|(x, y)| x != y)
                .unwrap_or(0);
            let field = if a.len() > 1 {
                format!("{name}[{i}]")
            } else {
                (*name).to_string()
            };
            return Some(Difference {
                frame,
                field,
                logged: format!("{:?}", a.get(i).copied().unwrap_or(f64::NAN)),
                replayed: format!("{:?}", b.get(i).copied().unwrap_or(f64::NAN)),
            });
        }
    }
    None
}

/// Tallies the differences of a replay.
#[derive(Default)]
struct Tally {
    frames: u64,
    differing: u64,
    first: Option<Difference>,
    /// Frames the stage was fed whose output the log lacks.
    unlogged: Vec<u64>,
}

impl Tally {
    fn compare(&mut self, frame: u64, logged: Fields, replayed: Fields) {
        self.frames += 1;
        if let Some(d) = first_difference(frame, &logged, &replayed) {
            self.differing += 1;
            self.first.get_or_insert(d);
        }
    }
}

fn flight_of(log: &FlightLog) -> Result<Flight, ReplayError> {
    serde_json::from_str(&log.info.flight_json).map_err(|e| ReplayError::Metadata {
        what: "flight",
        detail: e.to_string(),
    })
}

fn method_of(log: &FlightLog) -> Result<Method, ReplayError> {
    Method::from_name(&log.info.method).ok_or_else(|| ReplayError::Metadata {
        what: "method",
        detail: format!("unknown method `{}`", log.info.method),
    })
}

/// The run's settings of type `T` (TOML in the log), with `overrides` applied.
fn settings<T: serde::de::DeserializeOwned>(
    logged_toml: &str,
    what: &'static str,
    overrides: &Overrides,
) -> Result<T, ReplayError> {
    let mut base: toml::Table = toml::from_str(logged_toml).map_err(|e| ReplayError::Metadata {
        what,
        detail: e.to_string(),
    })?;
    let Some(table) = &overrides.0 else {
        return toml::Value::Table(base)
            .try_into()
            .map_err(|e: toml::de::Error| ReplayError::Metadata {
                what,
                detail: e.to_string(),
            });
    };
    shared_types::settings::merge(&mut base, table);
    toml::Value::Table(base)
        .try_into()
        .map_err(|e: toml::de::Error| ReplayError::Params(format!("--with-params: {e}")))
}

/// The frames at which the stage's scenario poisons its output (`stage_faults`, kind `nan`).
fn poisoned_frames(flight: &Flight, stage: Stage) -> Vec<u64> {
    flight
        .scenario
        .stage_faults
        .iter()
        .filter(|f| f.stage == stage && f.kind == StageFaultKind::Nan)
        .map(|f| f.frame)
        .collect()
}

fn mask_motors(mask: u8) -> Vec<u8> {
    (0..8u8)
        .filter(|i| mask & (1 << i) != 0)
        .map(|i| i + 1)
        .collect()
}

fn decisions(estimates: &[(u64, FaultEstimate)]) -> Vec<Decision> {
    let mut out = Vec::new();
    let mut last = (0u8, 0u8, 0u8);
    for (frame, e) in estimates {
        let now = (e.failed_mask, e.suspect_mask, e.withheld_mask);
        if now != last {
            out.push(Decision {
                frame: *frame,
                t_s: *frame as f64 * FRAME_PERIOD_S,
                failed: mask_motors(now.0),
                suspect: mask_motors(now.1),
                withheld: mask_motors(now.2),
            });
            last = now;
        }
    }
    out
}

/// Replays `stage` on `log`, with `overrides` for its settings (controller and FDD only).
pub fn replay(
    log: &FlightLog,
    stage: Stage,
    overrides: &Overrides,
) -> Result<ReplayReport, ReplayError> {
    let flight = flight_of(log)?;
    let method = method_of(log)?;
    let nominal = flight.scenario.vehicle;
    if overrides.0.is_some() && !matches!(stage, Stage::Controller | Stage::Fdd) {
        return Err(ReplayError::Params(format!(
            "--with-params applies to the controller (gains) and the FDD (detector settings), not the {stage}"
        )));
    }
    let realtime = log.info.mode == "realtime";
    let poisoned = poisoned_frames(&flight, stage);
    let poison = |frame: u64| poisoned.contains(&frame);
    let mut tally = Tally::default();
    let mut rejected = 0u64;
    let mut fdd_decisions = None;
    let frames = log.frames.iter().enumerate().map(|(k, f)| (k as u64, f));
    match stage {
        Stage::Controller => {
            let gains: Gains = settings(&log.info.gains_toml, "gains", overrides)?;
            let mut controller =
                FlightController::with_gains(method, nominal, flight.scenario.trajectory, gains)
                    .with_world(flight.scenario.stage_world());
            let mut guard = Guard::<StateSample>::default();
            let mut applied_guard = Guard::<MotorCommand>::default();
            let mut gap = FrameGap::default();
            // The allocator's command of the frame before, as the process read it on the side.
            let mut previous_command: Option<MotorCommand> = None;
            for (k, f) in frames {
                let applied = std::mem::replace(&mut previous_command, f.command);
                let Some(y) = f.measurement else { continue };
                // Real time: the stage took the newest state and skipped others — fed only the
                // frames it answered. Lockstep and in-process: every frame.
                if realtime && f.virtual_input.is_none() {
                    continue;
                }
                let Some(value) = guard.admit(y, &mut rejected) else {
                    continue;
                };
                if let Some(c) = applied.and_then(|c| applied_guard.admit(c, &mut rejected)) {
                    controller.note_applied(&c);
                }
                let mut out = controller.step(&value, gap.dt_s(y.header.frame));
                *out.header_mut() = y.header;
                if poison(y.header.frame) {
                    out.poison();
                }
                match f.virtual_input {
                    Some(logged) => {
                        tally.compare(k, virtual_input_fields(&logged), virtual_input_fields(&out))
                    }
                    None => tally.unlogged.push(k),
                }
            }
        }
        Stage::Fdd => {
            let config: DetectorConfig = settings(&log.info.fdd_toml, "fdd", overrides)?;
            let mut detector = method.has_fdd().then(|| {
                FaultDetector::new(nominal, config).with_world(flight.scenario.stage_world())
            });
            let mut guard = Guard::<StateSample>::default();
            let mut command_guard = Guard::<MotorCommand>::default();
            // The allocator's command of the frame before, as the process read it on the side.
            let mut previous_command: Option<MotorCommand> = None;
            let (mut logged_all, mut replayed_all) = (Vec::new(), Vec::new());
            for (k, f) in frames {
                let applied = std::mem::replace(&mut previous_command, f.command);
                let Some(y) = f.measurement else { continue };
                if realtime && f.estimate.is_none() {
                    continue;
                }
                let Some(value) = guard.admit(y, &mut rejected) else {
                    continue;
                };
                if let Some(c) = applied.and_then(|c| command_guard.admit(c, &mut rejected))
                    && let Some(d) = detector.as_mut()
                {
                    d.note_command(&c.rotor_speed_cmd_rad_s);
                }
                let mut out = match detector.as_mut() {
                    Some(d) => d.step(&value, FRAME_PERIOD_S),
                    None => FaultEstimate::default(),
                };
                *out.header_mut() = y.header;
                if poison(y.header.frame) {
                    out.poison();
                }
                let Some(logged) = f.estimate else {
                    tally.unlogged.push(k);
                    continue;
                };
                tally.compare(k, estimate_fields(&logged), estimate_fields(&out));
                logged_all.push((k, logged));
                replayed_all.push((k, out));
            }
            fdd_decisions = Some((decisions(&logged_all), decisions(&replayed_all)));
        }
        Stage::Allocator => {
            let mut allocator =
                AllocatorStage::for_method(method, &nominal).map_err(|e| ReplayError::Build {
                    stage: "allocator",
                    detail: e.to_string(),
                })?;
            let mut u_guard = Guard::<VirtualInput>::default();
            let mut e_guard = Guard::<FaultEstimate>::default();
            for (k, f) in frames {
                let (Some(u), Some(e), Some(logged)) = (f.virtual_input, f.estimate, f.command)
                else {
                    continue;
                };
                let Some(u_value) = u_guard.admit(u, &mut rejected) else {
                    continue;
                };
                let e_value = e_guard.admit(e, &mut rejected).unwrap_or_default();
                let mut out = allocator.command(&u_value, &e_value);
                out.header = u.header;
                if poison(u.header.frame) {
                    out.poison();
                }
                tally.compare(k, command_fields(&logged), command_fields(&out));
            }
        }
        Stage::Plant => {
            let mut plant = Plant::for_flight(&flight).map_err(|e| ReplayError::Build {
                stage: "plant",
                detail: e.to_string(),
            })?;
            let mut injections = log
                .events
                .iter()
                .filter(|e| e.kind == "injection")
                .peekable();
            for (k, f) in frames {
                let (Some(logged), Some(applied)) = (f.measurement, f.applied_rad_s) else {
                    break;
                };
                if plant.frame() != k {
                    break;
                }
                let mut y = plant.measure();
                if poison(k) {
                    y.poison();
                }
                y.header.origin_stamp_ns = logged.header.origin_stamp_ns;
                y.header.publish_stamp_ns = logged.header.publish_stamp_ns;
                tally.compare(k, state_fields(&logged), state_fields(&y));
                while let Some(i) = injections.next_if(|i| i.frame <= k) {
                    let (loss, noise) = match i.what.as_str() {
                        w if w == InjectionKind::Loss.name() => (Some(i.value), None),
                        w if w == InjectionKind::Noise.name() => (None, Some(i.value)),
                        _ => (None, None),
                    };
                    plant.inject(u8::try_from(i.motor).unwrap_or(0), loss, noise);
                }
                plant.step(&applied);
            }
        }
    }
    if tally.frames == 0 {
        return Err(ReplayError::Empty {
            stage: stage.name(),
        });
    }
    Ok(ReplayReport {
        stage: stage.name().to_string(),
        frames: tally.frames,
        differing_frames: tally.differing,
        first_difference: tally.first,
        unlogged_count: tally.unlogged.len(),
        unlogged_frames: tally.unlogged.iter().take(10).copied().collect(),
        exact: replays_exactly(&log.info.mode, stage),
        decisions: fdd_decisions,
    })
}

/// Whether `stage` replays bit for bit from a log written in `mode`: always in-process and in
/// lockstep; in real time only the plant. There the other stages take the newest input and
/// skip others, and the log holds only the newest sample the plant had received at each frame:
/// the controller and the FDD answered states the log does not show, and the allocator may
/// have paired a frame's virtual input with an earlier estimate than the one logged.
pub fn replays_exactly(mode: &str, stage: Stage) -> bool {
    mode != "realtime" || stage == Stage::Plant
}

/// The frames of a log that carry every input and output of `stage`.
pub fn frames_with(log: &FlightLog, stage: Stage) -> usize {
    log.frames
        .iter()
        .filter(|f: &&LoggedFrame| match stage {
            Stage::Controller => f.measurement.is_some() && f.virtual_input.is_some(),
            Stage::Fdd => f.measurement.is_some() && f.estimate.is_some(),
            Stage::Allocator => {
                f.virtual_input.is_some() && f.estimate.is_some() && f.command.is_some()
            }
            Stage::Plant => f.measurement.is_some() && f.applied_rad_s.is_some(),
        })
        .count()
}

#[cfg(test)]
mod tests {
    /// Proves the rule of docs/flightlog.md, "Where replay is exact".
    #[test]
    fn of_a_real_time_log_only_the_plant_is_exact() {
        use super::replays_exactly;
        use shared_types::messages::Stage;
        for stage in Stage::ALL {
            assert!(replays_exactly("lockstep", stage), "{stage}");
            assert!(replays_exactly("in-process", stage), "{stage}");
            let exact = replays_exactly("realtime", stage);
            assert_eq!(exact, stage == Stage::Plant, "{stage}");
        }
    }

    use super::*;

    /// Proves a difference is reported at the first differing element, NaN compared by bits.
    #[test]
    fn the_first_differing_field_and_element_are_named() {
        let a = MotorCommand::default();
        let mut b = a;
        b.rotor_speed_cmd_rad_s[3] = f64::from_bits(1);
        let d = first_difference(7, &command_fields(&a), &command_fields(&b));
        assert_eq!(
            d.map(|d| (d.frame, d.field)),
            Some((7, "rotor_speed_cmd_rad_s[3]".to_string()))
        );
        let mut n = a;
        n.rotor_speed_cmd_rad_s[0] = f64::NAN;
        assert!(first_difference(0, &command_fields(&n), &command_fields(&n)).is_none());
    }

    /// Proves an override changes only the keys it names and an unknown key is refused.
    #[test]
    fn overrides_replace_named_keys_and_refuse_unknown_ones() {
        let logged = toml::to_string(&DetectorConfig::default()).unwrap_or_default();
        let over: toml::Table = toml::from_str("arming_frames = 5").unwrap_or_default();
        let c: DetectorConfig =
            settings(&logged, "fdd", &Overrides(Some(over))).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(c.arming_frames, 5);
        assert_eq!(c.observer, DetectorConfig::default().observer);
        let bad: toml::Table = toml::from_str("no_such_key = 1").unwrap_or_default();
        let e = settings::<DetectorConfig>(&logged, "fdd", &Overrides(Some(bad)));
        assert!(matches!(e, Err(ReplayError::Params(m)) if m.contains("no_such_key")));
    }
}
