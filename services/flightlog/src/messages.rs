//! The log-only messages and the channel table.
//!
//! The frame samples ([`StateSample`], [`VirtualInput`], [`FaultEstimate`], [`MotorCommand`])
//! are logged as they are on the wire: their protobuf schema is derived from the same
//! `#[repr(C)]` definitions (`shared-types`' `log` feature), so what `octo replay` decodes is
//! what the stages exchanged. The messages here exist only in the log.

use foxglove::Encode;
use octo_model::ROTOR_COUNT;
use shared_types::messages::{
    Event, EventKind, FaultEstimate, Header, IncidentAction, InjectionKind, MotorCommand, Stage,
    StateSample, VirtualInput,
};

use crate::record::FrameRecord;

/// The reference the controller tracked at a frame.
#[derive(Debug, Clone, Copy, Default, PartialEq, Encode)]
pub struct Reference {
    pub header: Header,
    /// Position reference, m.
    pub position_ref_m: [f64; 3],
    /// Attitude reference (roll and pitch from the position loop, yaw), rad.
    pub attitude_ref_rad: [f64; 3],
}

/// The rotors at a frame: true speeds, the commands applied, and the faults in force.
#[derive(Debug, Clone, Copy, Default, PartialEq, Encode)]
pub struct Rotors {
    pub header: Header,
    /// True rotor speeds, rad/s, motor 1 first.
    pub speed_rad_s: [f64; ROTOR_COUNT],
    /// The commands the plant applied over the step (held when late), rad/s.
    pub applied_rad_s: [f64; ROTOR_COUNT],
    /// Effectiveness 1 − ε in force.
    pub effectiveness: [f64; ROTOR_COUNT],
    /// Speed-noise σ in force, rad/s.
    pub speed_noise_rad_s: [f64; ROTOR_COUNT],
    /// 0 driven, 1 propeller lost, 2 stopped.
    pub mode: [u8; ROTOR_COUNT],
}

/// Timing of one frame of a multi-process run, from the samples' stamps (monotonic clock); NaN
/// when the stage's sample of this frame had not reached the plant.
#[derive(Debug, Clone, Copy, Default, PartialEq, Encode)]
pub struct StageTiming {
    /// The frame (set by [`crate::FrameRecord::of`]).
    pub header: Header,
    /// Publication of the state → of the controller's virtual input, µs.
    pub controller_us: f64,
    /// Publication of the state → of the FDD's estimate, µs.
    pub fdd_us: f64,
    /// The later of the allocator's two inputs → its motor command, µs.
    pub allocator_us: f64,
    /// Publication of the state → of the motor command (end-to-end latency), µs.
    pub state_to_command_us: f64,
    /// The plant's own work of the frame (end of frame k and start of k+1), µs.
    pub plant_exec_us: f64,
    /// Stages charged with a deadline miss at this frame: bit 0 plant, 1 controller, 2 FDD,
    /// 3 allocator.
    pub missed_mask: u32,
}

/// A run event, readable: injections applied, planned faults begun, incidents, restarts.
#[derive(Debug, Clone, Default, PartialEq, Encode)]
pub struct LogEvent {
    pub frame: u64,
    pub sim_time_s: f64,
    /// `injection`, `fault`, `incident`, `restart` (or `unknown`).
    pub kind: String,
    /// The stage concerned.
    pub stage: String,
    /// Motor 1..=8, 0 when none.
    pub motor: u32,
    /// Injections and faults: `loss`, `noise`, `clear`; incidents: `restart`, `gave-up`, …
    pub what: String,
    /// The injection's or fault's value (loss fraction, noise σ rad/s).
    pub value: f64,
    /// The process concerned.
    pub pid: u32,
    /// Restarts: how many so far.
    pub count: u32,
    /// Incidents: what happened.
    pub text: String,
}

impl LogEvent {
    /// The readable form of a wire event.
    pub fn of(e: &Event) -> Self {
        let kind = EventKind::try_from(e.kind).ok();
        let what = match kind {
            Some(EventKind::Injection | EventKind::Fault) => InjectionKind::try_from(e.code)
                .map(|k| k.name().to_string())
                .unwrap_or_default(),
            Some(EventKind::Incident) => IncidentAction::try_from(e.code)
                .map(|a| a.name().to_string())
                .unwrap_or_default(),
            _ => String::new(),
        };
        LogEvent {
            frame: e.frame,
            sim_time_s: e.frame as f64 * octo_model::FRAME_PERIOD_S,
            kind: match kind {
                Some(EventKind::Injection) => "injection",
                Some(EventKind::Fault) => "fault",
                Some(EventKind::Incident) => "incident",
                Some(EventKind::Restart) => "restart",
                None => "unknown",
            }
            .to_string(),
            stage: Stage::try_from(e.stage)
                .map(|s| s.name().to_string())
                .unwrap_or_default(),
            motor: e.motor,
            what,
            value: e.value,
            pid: e.pid,
            count: e.count,
            text: e.text().to_string(),
        }
    }
}

/// One channel of the log.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChannelSpec {
    /// The topic.
    pub topic: &'static str,
    /// What it carries.
    pub what: &'static str,
}

macro_rules! channels {
    ($($name:ident = $topic:literal : $what:literal;)*) => {
        $(
            #[doc = $what]
            pub const $name: ChannelSpec = ChannelSpec { topic: $topic, what: $what };
        )*
        /// Every channel of a log, in the order they are registered.
        pub const CHANNELS: &[ChannelSpec] = &[$($name),*];
    };
}

channels! {
    TRUTH = "/plant/truth": "the true state of every frame (noise-free; rotor speeds included)";
    MEASUREMENT = "/measurement": "the measurement of every frame, as the controller and FDD received it";
    REFERENCE = "/reference": "the reference the controller tracked, every frame";
    VIRTUAL_INPUT = "/controller/virtual_input": "the controller's virtual input, every frame, as received";
    FAULT_ESTIMATE = "/fdd/fault_estimate": "the FDD's estimate (residuals, thresholds, declared motors, loss estimate), every frame, as received";
    MOTOR_COMMAND = "/allocator/motor_command": "the allocator's motor command, every frame, as the plant received it";
    ROTORS = "/plant/rotors": "true rotor speeds, the commands applied, the faults in force, every frame";
    TIMING = "/timing": "multi-process runs: each stage's latency, the plant's work and deadline misses, every frame";
    TELEMETRY = "/telemetry": "multi-process runs: each stage's execution time, period and latency percentiles, misses and refused samples, as its process reports them (every 100 ms and at its end)";
    INJECTIONS = "/injections": "faults injected into the running vehicle (octo inject), as applied";
    FAULTS = "/faults": "the scenario's planned faults, as they begin";
    EVENTS = "/events": "every run event (injections, faults, incidents, restarts)";
    INCIDENTS = "/incidents": "incidents and restarts of the stages' processes";
    TF = "/tf": "the world → body transform (3-D panel), every 10 frames";
    SCENE = "/scene": "the vehicle's rotors (failed ones red) and the reference path (3-D panel)";
}

/// Frames between two world → body transforms (100 Hz: the 3-D panel needs no more).
pub const TF_EVERY_FRAMES: u64 = 10;

/// The reference of a frame's virtual input.
pub fn reference_of(u: &VirtualInput) -> Reference {
    Reference {
        header: u.header,
        position_ref_m: u.position_ref_m,
        attitude_ref_rad: u.attitude_ref_rad,
    }
}

/// The rotors of a frame.
pub fn rotors_of(r: &FrameRecord) -> Rotors {
    Rotors {
        header: r.truth.header,
        speed_rad_s: r.truth.rotor_speed_rad_s,
        applied_rad_s: r.applied_rad_s,
        effectiveness: r.effectiveness,
        speed_noise_rad_s: r.speed_noise_rad_s,
        mode: r.rotor_mode,
    }
}

/// The schema (name, encoding, data) of a message type.
pub fn schema_of<T: Encode>() -> foxglove::Schema {
    T::get_schema()
        .unwrap_or_else(|| foxglove::Schema::new("unknown", "protobuf", Vec::<u8>::new()))
}

/// The schema names and data this build writes, by topic: what a reader checks a log against.
pub fn expected_schemas() -> Vec<(&'static str, foxglove::Schema)> {
    vec![
        (TRUTH.topic, schema_of::<StateSample>()),
        (MEASUREMENT.topic, schema_of::<StateSample>()),
        (REFERENCE.topic, schema_of::<Reference>()),
        (VIRTUAL_INPUT.topic, schema_of::<VirtualInput>()),
        (FAULT_ESTIMATE.topic, schema_of::<FaultEstimate>()),
        (MOTOR_COMMAND.topic, schema_of::<MotorCommand>()),
        (ROTORS.topic, schema_of::<Rotors>()),
        (TIMING.topic, schema_of::<StageTiming>()),
        (
            TELEMETRY.topic,
            schema_of::<shared_types::messages::Telemetry>(),
        ),
        (INJECTIONS.topic, schema_of::<LogEvent>()),
        (FAULTS.topic, schema_of::<LogEvent>()),
        (EVENTS.topic, schema_of::<LogEvent>()),
        (INCIDENTS.topic, schema_of::<LogEvent>()),
        (TF.topic, schema_of::<foxglove::messages::FrameTransforms>()),
        (SCENE.topic, schema_of::<foxglove::messages::SceneUpdate>()),
    ]
}

#[cfg(test)]
mod tests {
    use std::collections::BTreeMap;

    use super::*;

    /// Every `value` path of a JSON value (the layout's plot series), recursively.
    fn paths(v: &serde_json::Value, out: &mut Vec<String>) {
        match v {
            serde_json::Value::Object(m) => {
                for (k, x) in m {
                    match (k.as_str(), x) {
                        ("value" | "topicPath", serde_json::Value::String(s)) => {
                            out.push(s.clone())
                        }
                        _ => paths(x, out),
                    }
                }
            }
            serde_json::Value::Array(a) => a.iter().for_each(|x| paths(x, out)),
            _ => {}
        }
    }

    /// Proves the shipped Foxglove layout (docs/foxglove-layout.json) plots only channels the
    /// log has and fields their messages have: a renamed field or topic fails here, not in a
    /// user's Foxglove.
    #[test]
    fn the_shipped_layout_names_existing_channels_and_fields() {
        let text = include_str!("../../../docs/foxglove-layout.json");
        let layout: serde_json::Value = serde_json::from_str(text).unwrap_or_default();
        let mut found = Vec::new();
        paths(&layout, &mut found);
        assert!(found.len() > 20, "the layout plots {} paths", found.len());
        let schemas: BTreeMap<_, _> = expected_schemas().into_iter().collect();
        for path in &found {
            let (topic, field) = match path.split_once('.') {
                Some((t, f)) => (t, Some(f.split('[').next().unwrap_or(f))),
                None => (path.as_str(), None),
            };
            let schema = schemas
                .get(topic)
                .unwrap_or_else(|| panic!("{path}: no channel {topic}"));
            if let Some(field) = field {
                let pool = prost_reflect::DescriptorPool::decode(schema.data.as_ref())
                    .unwrap_or_else(|e| panic!("{topic}: {e}"));
                let message = pool
                    .get_message_by_name(&schema.name)
                    .unwrap_or_else(|| panic!("{topic}: no message {}", schema.name));
                assert!(
                    message.get_field_by_name(field).is_some(),
                    "{path}: {} has no field {field}",
                    schema.name
                );
            }
        }
    }

    /// Proves every channel of the table has a schema, once.
    #[test]
    fn every_channel_has_one_schema() {
        let schemas = expected_schemas();
        assert_eq!(schemas.len(), CHANNELS.len());
        for (c, (topic, s)) in CHANNELS.iter().zip(&schemas) {
            assert_eq!(c.topic, *topic);
            assert_eq!(s.encoding, "protobuf");
            assert!(!s.data.is_empty(), "{topic} has an empty schema");
        }
    }
}
