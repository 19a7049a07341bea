//! Reading `flight.mcap` back: checks that it is a whole octoftc log of this build and message
//! version, and decodes what each stage received and sent, frame by frame (what `octo replay`
//! feeds a stage and compares it with).

use std::borrow::Cow;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use octo_model::ROTOR_COUNT;
use prost_reflect::{DescriptorPool, DynamicMessage, MessageDescriptor, Value};
use shared_types::messages::{FaultEstimate, Header, MotorCommand, StateSample, VirtualInput};

use crate::messages::{self, LogEvent};
use crate::record::RunInfo;

/// Name of the log's metadata record.
pub const METADATA_NAME: &str = "octoftc";

const MAGIC: &[u8] = b"\x89MCAP0\r\n";

/// Why a log cannot be read or replayed. Every one is bad input (exit 2).
#[derive(Debug, thiserror::Error)]
pub enum ReadError {
    /// The file cannot be read.
    #[error("cannot read {path}: {source}")]
    Io {
        path: PathBuf,
        source: std::io::Error,
    },
    /// Not an MCAP file at all.
    #[error("{path} is not an MCAP file (it does not start with the MCAP magic bytes)")]
    NotMcap { path: PathBuf },
    /// An MCAP file cut short (the run was killed while writing, or a partial copy).
    #[error("{path} is truncated: {detail}")]
    Truncated { path: PathBuf, detail: String },
    /// Damaged inside.
    #[error("{path} is damaged: {detail}")]
    Corrupt { path: PathBuf, detail: String },
    /// An MCAP file, but not an octoftc flight log.
    #[error("{path} is an MCAP file but not an octoftc flight log: {detail}")]
    Foreign { path: PathBuf, detail: String },
    /// Written by a build whose stages may differ.
    #[error(
        "{path} was written by build {found}, this is build {expected}: a replay would compare \
         other stages (rebuild at that commit, or pass --any-build to replay anyway)"
    )]
    Build {
        path: PathBuf,
        found: String,
        expected: String,
    },
    /// A channel recorded with another version of its message.
    #[error(
        "{path}: channel {topic} holds another version of {schema} than this build reads ({detail})"
    )]
    MessageVersion {
        path: PathBuf,
        topic: String,
        schema: String,
        detail: String,
    },
    /// A message that does not decode.
    #[error("{path}: a {topic} message does not decode: {detail}")]
    Decode {
        path: PathBuf,
        topic: String,
        detail: String,
    },
}

/// What the log holds of one frame's stage inputs and outputs.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct LoggedFrame {
    /// The true state (for plots: nothing is replayed from it).
    pub truth: Option<StateSample>,
    /// Each rotor's effectiveness in force.
    pub effectiveness: Option<[f64; ROTOR_COUNT]>,
    pub measurement: Option<StateSample>,
    pub virtual_input: Option<VirtualInput>,
    pub estimate: Option<FaultEstimate>,
    pub command: Option<MotorCommand>,
    /// The commands the plant applied over the step k → k+1.
    pub applied_rad_s: Option<[f64; ROTOR_COUNT]>,
}

/// An event as logged.
#[derive(Debug, Clone, PartialEq)]
pub struct LoggedEvent {
    pub frame: u64,
    pub kind: String,
    pub stage: String,
    pub motor: u32,
    pub what: String,
    pub value: f64,
}

/// A decoded flight log.
#[derive(Debug, Clone)]
pub struct FlightLog {
    /// The `octoftc` metadata record.
    pub metadata: BTreeMap<String, String>,
    /// The run (rebuilt from the metadata).
    pub info: RunInfo,
    /// Frame k at index k.
    pub frames: Vec<LoggedFrame>,
    /// Every event, in order.
    pub events: Vec<LoggedEvent>,
    /// Messages per topic.
    pub counts: BTreeMap<String, u64>,
}

/// Whether a log of another build is refused.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum BuildCheck {
    /// Refuse it ([`ReadError::Build`]).
    Strict,
    /// Read it anyway.
    Any,
}

fn field<'a>(m: &'a DynamicMessage, name: &str) -> Result<Cow<'a, Value>, String> {
    m.get_field_by_name(name)
        .ok_or_else(|| format!("no field {name}"))
}

fn f64_of(m: &DynamicMessage, name: &str) -> Result<f64, String> {
    field(m, name)?
        .as_f64()
        .ok_or_else(|| format!("{name} is not a double"))
}

fn u64_of(m: &DynamicMessage, name: &str) -> Result<u64, String> {
    field(m, name)?
        .as_u64()
        .ok_or_else(|| format!("{name} is not a uint64"))
}

fn u32_of(m: &DynamicMessage, name: &str) -> Result<u32, String> {
    field(m, name)?
        .as_u32()
        .ok_or_else(|| format!("{name} is not a uint32"))
}

fn u8_of(m: &DynamicMessage, name: &str) -> Result<u8, String> {
    u8::try_from(u32_of(m, name)?).map_err(|_| format!("{name} is out of range"))
}

fn string_of(m: &DynamicMessage, name: &str) -> Result<String, String> {
    field(m, name)?
        .as_str()
        .map(str::to_string)
        .ok_or_else(|| format!("{name} is not a string"))
}

fn array_of<const N: usize>(m: &DynamicMessage, name: &str) -> Result<[f64; N], String> {
    let v = field(m, name)?;
    let list = v.as_list().ok_or_else(|| format!("{name} is not a list"))?;
    if list.len() != N {
        return Err(format!("{name} has {} values, not {N}", list.len()));
    }
    let mut out = [0.0; N];
    for (o, x) in out.iter_mut().zip(list) {
        *o = x
            .as_f64()
            .ok_or_else(|| format!("{name} holds a non-double"))?;
    }
    Ok(out)
}

fn header_of(m: &DynamicMessage) -> Result<Header, String> {
    let v = field(m, "header")?;
    let h = v.as_message().ok_or("header is not a message")?;
    Ok(Header {
        frame: u64_of(h, "frame")?,
        sim_time_s: f64_of(h, "sim_time_s")?,
        origin_stamp_ns: u64_of(h, "origin_stamp_ns")?,
        publish_stamp_ns: u64_of(h, "publish_stamp_ns")?,
    })
}

/// A message type the reader decodes.
trait Decoded: Sized {
    fn decode(m: &DynamicMessage) -> Result<Self, String>;
}

impl Decoded for StateSample {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(StateSample {
            header: header_of(m)?,
            position_m: array_of(m, "position_m")?,
            velocity_m_s: array_of(m, "velocity_m_s")?,
            attitude_rad: array_of(m, "attitude_rad")?,
            euler_rate_rad_s: array_of(m, "euler_rate_rad_s")?,
            body_rate_rad_s: array_of(m, "body_rate_rad_s")?,
            rotor_speed_rad_s: array_of(m, "rotor_speed_rad_s")?,
        })
    }
}

impl Decoded for VirtualInput {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(VirtualInput {
            header: header_of(m)?,
            thrust_n: f64_of(m, "thrust_n")?,
            torque_n_m: array_of(m, "torque_n_m")?,
            position_ref_m: array_of(m, "position_ref_m")?,
            attitude_ref_rad: array_of(m, "attitude_ref_rad")?,
        })
    }
}

impl Decoded for MotorCommand {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(MotorCommand {
            header: header_of(m)?,
            rotor_speed_cmd_rad_s: array_of(m, "rotor_speed_cmd_rad_s")?,
            achieved_thrust_n: f64_of(m, "achieved_thrust_n")?,
            achieved_torque_n_m: array_of(m, "achieved_torque_n_m")?,
            saturated_mask: u8_of(m, "saturated_mask")?,
        })
    }
}

impl Decoded for FaultEstimate {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(FaultEstimate {
            header: header_of(m)?,
            residual_rad: array_of(m, "residual_rad")?,
            threshold_rad: array_of(m, "threshold_rad")?,
            health: array_of(m, "health")?,
            failed_mask: u8_of(m, "failed_mask")?,
            suspect_mask: u8_of(m, "suspect_mask")?,
            withheld_mask: u8_of(m, "withheld_mask")?,
            revised_mask: u8_of(m, "revised_mask")?,
            stopped_mask: u8_of(m, "stopped_mask")?,
            runaway_mask: u8_of(m, "runaway_mask")?,
            detected_frame: u64_of(m, "detected_frame")?,
            isolation_confidence: f64_of(m, "isolation_confidence")?,
            speed_residual_rad_s: array_of(m, "speed_residual_rad_s")?,
            speed_threshold_rad_s: f64_of(m, "speed_threshold_rad_s")?,
        })
    }
}

/// The rotors' record: only what replay needs (the applied commands).
struct Applied([f64; ROTOR_COUNT], [f64; ROTOR_COUNT]);

impl Decoded for Applied {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(Applied(
            array_of(m, "applied_rad_s")?,
            array_of(m, "effectiveness")?,
        ))
    }
}

impl Decoded for LoggedEvent {
    fn decode(m: &DynamicMessage) -> Result<Self, String> {
        Ok(LoggedEvent {
            frame: u64_of(m, "frame")?,
            kind: string_of(m, "kind")?,
            stage: string_of(m, "stage")?,
            motor: u32_of(m, "motor")?,
            what: string_of(m, "what")?,
            value: f64_of(m, "value")?,
        })
    }
}

/// The frame a sample belongs to, checked against the frames a log can hold.
fn slot(frames: &mut Vec<LoggedFrame>, frame: u64, max_frames: u64) -> Option<&mut LoggedFrame> {
    if frame >= max_frames {
        return None;
    }
    let i = usize::try_from(frame).ok()?;
    if frames.len() <= i {
        frames.resize(i + 1, LoggedFrame::default());
    }
    frames.get_mut(i)
}

/// Reads the run's metadata and checks a log's format without decoding its messages.
pub fn read_metadata(path: &Path) -> Result<BTreeMap<String, String>, ReadError> {
    let data = read_file(path)?;
    metadata_of(path, &data)
}

fn read_file(path: &Path) -> Result<Vec<u8>, ReadError> {
    let data = std::fs::read(path).map_err(|source| ReadError::Io {
        path: path.to_path_buf(),
        source,
    })?;
    if data.len() < MAGIC.len() || &data[..MAGIC.len()] != MAGIC {
        return Err(ReadError::NotMcap {
            path: path.to_path_buf(),
        });
    }
    if data.len() < 2 * MAGIC.len() || &data[data.len() - MAGIC.len()..] != MAGIC {
        return Err(ReadError::Truncated {
            path: path.to_path_buf(),
            detail: format!(
                "{} bytes and no closing MCAP magic: the writer did not finish the file",
                data.len()
            ),
        });
    }
    Ok(data)
}

fn metadata_of(path: &Path, data: &[u8]) -> Result<BTreeMap<String, String>, ReadError> {
    let corrupt = |detail: String| ReadError::Corrupt {
        path: path.to_path_buf(),
        detail,
    };
    let summary = mcap::Summary::read(data)
        .map_err(|e| corrupt(format!("its summary does not read: {e}")))?
        .ok_or_else(|| ReadError::Truncated {
            path: path.to_path_buf(),
            detail: "it has no summary section".to_string(),
        })?;
    let index = summary
        .metadata_indexes
        .iter()
        .find(|i| i.name == METADATA_NAME)
        .ok_or_else(|| ReadError::Foreign {
            path: path.to_path_buf(),
            detail: format!("it has no `{METADATA_NAME}` metadata record"),
        })?;
    let record = mcap::read::metadata(data, index)
        .map_err(|e| corrupt(format!("its metadata does not read: {e}")))?;
    let m = record.metadata;
    let version = m.get("format_version").map(String::as_str).unwrap_or("");
    if version != crate::LOG_FORMAT_VERSION {
        return Err(ReadError::Foreign {
            path: path.to_path_buf(),
            detail: format!(
                "log format version `{version}`, this build reads version {}",
                crate::LOG_FORMAT_VERSION
            ),
        });
    }
    Ok(m)
}

impl FlightLog {
    /// Opens and decodes the log at `path`.
    pub fn open(path: &Path, build: BuildCheck) -> Result<Self, ReadError> {
        let data = read_file(path)?;
        let metadata = metadata_of(path, &data)?;
        let found = metadata.get("build").cloned().unwrap_or_default();
        if build == BuildCheck::Strict && found != crate::build_id() {
            return Err(ReadError::Build {
                path: path.to_path_buf(),
                found,
                expected: crate::build_id(),
            });
        }
        let get = |k: &str| metadata.get(k).cloned().unwrap_or_default();
        let info = RunInfo {
            mode: get("mode"),
            method: get("method"),
            flight_json: get("flight"),
            scenario: get("scenario"),
            seed: get("seed").parse().unwrap_or(0),
            fdd_toml: get("fdd"),
            gains_toml: get("gains"),
        };
        let max_frames: u64 = get("frames").parse::<u64>().unwrap_or(0).saturating_add(1);
        let expected: BTreeMap<&str, foxglove::Schema> =
            messages::expected_schemas().into_iter().collect();
        let mut descriptors: BTreeMap<u16, MessageDescriptor> = BTreeMap::new();
        let mut frames = Vec::new();
        let mut events = Vec::new();
        let mut counts: BTreeMap<String, u64> = BTreeMap::new();
        let mut current = 0u64;
        let stream = mcap::MessageStream::new(&data).map_err(|e| ReadError::Corrupt {
            path: path.to_path_buf(),
            detail: e.to_string(),
        })?;
        for message in stream {
            let message = message.map_err(|e| ReadError::Corrupt {
                path: path.to_path_buf(),
                detail: e.to_string(),
            })?;
            let topic = message.channel.topic.as_str();
            *counts.entry(topic.to_string()).or_default() += 1;
            let decode_err = |detail: String| ReadError::Decode {
                path: path.to_path_buf(),
                topic: topic.to_string(),
                detail,
            };
            let Some(want) = expected.get(topic) else {
                continue;
            };
            let id = message.channel.id;
            if let std::collections::btree_map::Entry::Vacant(slot) = descriptors.entry(id) {
                let schema = message
                    .channel
                    .schema
                    .as_ref()
                    .ok_or_else(|| decode_err("its channel has no schema".to_string()))?;
                if schema.name != want.name || schema.data.as_ref() != want.data.as_ref() {
                    return Err(ReadError::MessageVersion {
                        path: path.to_path_buf(),
                        topic: topic.to_string(),
                        schema: want.name.clone(),
                        detail: format!(
                            "recorded as `{}` with a {}-byte schema, this build's is {} bytes",
                            schema.name,
                            schema.data.len(),
                            want.data.len()
                        ),
                    });
                }
                let pool = DescriptorPool::decode(schema.data.as_ref())
                    .map_err(|e| decode_err(format!("its schema: {e}")))?;
                let d = pool
                    .get_message_by_name(&schema.name)
                    .ok_or_else(|| decode_err(format!("no message {}", schema.name)))?;
                slot.insert(d);
            }
            let wanted = matches!(
                topic,
                t if t == messages::TRUTH.topic
                    || t == messages::MEASUREMENT.topic
                    || t == messages::VIRTUAL_INPUT.topic
                    || t == messages::FAULT_ESTIMATE.topic
                    || t == messages::MOTOR_COMMAND.topic
                    || t == messages::ROTORS.topic
                    || t == messages::EVENTS.topic
            );
            if !wanted {
                continue;
            }
            let Some(d) = descriptors.get(&id) else {
                continue;
            };
            let m = DynamicMessage::decode(d.clone(), message.data.as_ref())
                .map_err(|e| decode_err(e.to_string()))?;
            let out_of_range = |frame: u64| {
                decode_err(format!(
                    "frame {frame} is beyond the {} frames the log says it holds",
                    max_frames.saturating_sub(1)
                ))
            };
            // A frame's messages are written together, the truth first: every sample is filed
            // under the plant frame it was logged at (the frame it was received for).
            let f = current;
            if topic == messages::TRUTH.topic {
                let s = StateSample::decode(&m).map_err(decode_err)?;
                current = s.header.frame;
                slot(&mut frames, current, max_frames)
                    .ok_or_else(|| out_of_range(current))?
                    .truth = Some(s);
            } else if topic == messages::MEASUREMENT.topic {
                let s = StateSample::decode(&m).map_err(decode_err)?;
                slot(&mut frames, f, max_frames)
                    .ok_or_else(|| out_of_range(f))?
                    .measurement = Some(s);
            } else if topic == messages::VIRTUAL_INPUT.topic {
                let s = VirtualInput::decode(&m).map_err(decode_err)?;
                // Filed under the frame it was computed for (in real time the plant may have
                // received it a frame late, or twice).
                let f = if s.header.frame < max_frames {
                    s.header.frame
                } else {
                    f
                };
                slot(&mut frames, f, max_frames)
                    .ok_or_else(|| out_of_range(f))?
                    .virtual_input = Some(s);
            } else if topic == messages::FAULT_ESTIMATE.topic {
                let s = FaultEstimate::decode(&m).map_err(decode_err)?;
                // Filed under the frame it was computed for (in real time the plant may have
                // received it a frame late, or twice).
                let f = if s.header.frame < max_frames {
                    s.header.frame
                } else {
                    f
                };
                slot(&mut frames, f, max_frames)
                    .ok_or_else(|| out_of_range(f))?
                    .estimate = Some(s);
            } else if topic == messages::MOTOR_COMMAND.topic {
                let s = MotorCommand::decode(&m).map_err(decode_err)?;
                // Filed under the frame it was computed for (in real time the plant may have
                // received it a frame late, or twice).
                let f = if s.header.frame < max_frames {
                    s.header.frame
                } else {
                    f
                };
                slot(&mut frames, f, max_frames)
                    .ok_or_else(|| out_of_range(f))?
                    .command = Some(s);
            } else if topic == messages::ROTORS.topic {
                let Applied(applied, effectiveness) = Applied::decode(&m).map_err(decode_err)?;
                let slot = slot(&mut frames, f, max_frames).ok_or_else(|| out_of_range(f))?;
                slot.applied_rad_s = Some(applied);
                slot.effectiveness = Some(effectiveness);
            } else {
                events.push(LoggedEvent::decode(&m).map_err(decode_err)?);
            }
        }
        Ok(Self {
            metadata,
            info,
            frames,
            events,
            counts,
        })
    }
}

/// The readable form of an event channel message (for tools listing a log).
pub fn describe_event(e: &LogEvent) -> String {
    format!(
        "frame {} {} {} motor {} {}",
        e.frame, e.kind, e.what, e.motor, e.value
    )
}
