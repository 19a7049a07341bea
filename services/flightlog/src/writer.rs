//! Writing `flight.mcap`: [`McapLog`] writes records into the file; [`LogThread`] runs it on a
//! thread of its own behind a bounded queue, so a run's loop only copies a record.

use std::collections::BTreeMap;
use std::fs::File;
use std::io::BufWriter;
use std::path::{Path, PathBuf};
use std::sync::mpsc::{Receiver, SyncSender, sync_channel};
use std::thread::JoinHandle;

use foxglove::Encode;
use octo_model::params::VehicleParams;
use octo_model::trajectory::TrajectorySpec;
use shared_types::messages::{EventKind, Header};

use crate::messages::{self, ChannelSpec, LogEvent};
use crate::record::{Closing, FrameRecord, LogItem, RunInfo};
use crate::scene;

/// Why the log could not be written.
#[derive(Debug, thiserror::Error)]
pub enum WriteError {
    /// The file could not be created.
    #[error("cannot create the flight log {path}: {source}")]
    Create {
        path: PathBuf,
        source: std::io::Error,
    },
    /// The MCAP writer failed (disk full, …).
    #[error("cannot write the flight log {path}: {source}")]
    Mcap {
        path: PathBuf,
        source: mcap::McapError,
    },
    /// A message could not be encoded.
    #[error("cannot encode a {topic} message: {detail}")]
    Encode { topic: &'static str, detail: String },
    /// The log's thread died.
    #[error("the flight log's thread stopped unexpectedly")]
    ThreadDied,
}

/// Chunk size: 4 MiB of messages before compression.
const CHUNK_BYTES: u64 = 4 << 20;

/// What a finished log reports.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct LogStats {
    /// Frames written.
    pub frames: u64,
    /// Messages written (every channel).
    pub messages: u64,
    /// Frames the run's loop could not queue (real time only: the log never holds the
    /// vehicle back; 0 in lockstep and in-process, which wait).
    pub dropped_frames: u64,
    /// Size of the file, bytes.
    pub bytes: u64,
}

/// An open `flight.mcap`.
pub struct McapLog {
    path: PathBuf,
    writer: mcap::Writer<BufWriter<File>>,
    ids: BTreeMap<&'static str, u16>,
    sequence: u32,
    buf: Vec<u8>,
    info: RunInfo,
    params: VehicleParams,
    trajectory: TrajectorySpec,
    duration_s: f64,
    wall_clock: bool,
    last_effectiveness: Option<[f64; octo_model::ROTOR_COUNT]>,
    last_scene_frame: u64,
    stats: LogStats,
}

impl McapLog {
    /// Creates `path` (replacing it) for the run `info` of the vehicle `params` flying
    /// `trajectory` for `duration_s`. `wall_clock`: log times are Unix wall-clock times (real
    /// time) instead of simulated time.
    pub fn create(
        path: &Path,
        info: RunInfo,
        params: VehicleParams,
        trajectory: TrajectorySpec,
        duration_s: f64,
        wall_clock: bool,
    ) -> Result<Self, WriteError> {
        let file = File::create(path).map_err(|source| WriteError::Create {
            path: path.to_path_buf(),
            source,
        })?;
        let mcap_err = |source| WriteError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        // No per-message index: readers find messages through the chunk index (Foxglove,
        // PlotJuggler and the Python `mcap` reader do), and the index would be a quarter of
        // the file (16 bytes a message, eight messages a frame, uncompressed).
        let mut writer = mcap::WriteOptions::new()
            .compression(Some(mcap::Compression::Zstd))
            // Level 1: the flight's noisy doubles hardly compress better at higher levels
            // (128 against 131 MB for the 400 s total-loss flight) and cost a third more time.
            .compression_level(1)
            // Compressed on the log's own thread: the writer's default (one zstd worker
            // thread per core, created anew for every chunk) made a real-time plant start and
            // end threads all flight long, each inheriting its creator's scheduling and, with
            // locked memory, holding its stack resident — the one-off RSS steps of the soak.
            .compression_threads(0)
            .emit_message_indexes(false)
            .chunk_size(Some(CHUNK_BYTES))
            .profile("")
            .library(format!("octoftc {}", crate::build_id()))
            .create(BufWriter::new(file))
            .map_err(mcap_err)?;
        let mut ids = BTreeMap::new();
        let specs: BTreeMap<&str, &ChannelSpec> =
            messages::CHANNELS.iter().map(|c| (c.topic, c)).collect();
        for (topic, schema) in messages::expected_schemas() {
            let sid = writer
                .add_schema(&schema.name, &schema.encoding, &schema.data)
                .map_err(mcap_err)?;
            let mut meta = BTreeMap::new();
            if let Some(c) = specs.get(topic) {
                meta.insert("description".to_string(), c.what.to_string());
            }
            let cid = writer
                .add_channel(sid, topic, "protobuf", &meta)
                .map_err(mcap_err)?;
            ids.insert(topic, cid);
        }
        Ok(Self {
            path: path.to_path_buf(),
            writer,
            ids,
            sequence: 0,
            buf: Vec::with_capacity(4096),
            info,
            params,
            trajectory,
            duration_s,
            wall_clock,
            last_effectiveness: None,
            last_scene_frame: 0,
            stats: LogStats::default(),
        })
    }

    fn write<T: Encode>(
        &mut self,
        channel: ChannelSpec,
        msg: &T,
        log_ns: u64,
        publish_ns: u64,
    ) -> Result<(), WriteError> {
        self.buf.clear();
        msg.encode(&mut self.buf).map_err(|e| WriteError::Encode {
            topic: channel.topic,
            detail: e.to_string(),
        })?;
        let Some(&channel_id) = self.ids.get(channel.topic) else {
            return Err(WriteError::Encode {
                topic: channel.topic,
                detail: "not a registered channel".to_string(),
            });
        };
        self.sequence = self.sequence.wrapping_add(1);
        self.writer
            .write_to_known_channel(
                &mcap::records::MessageHeader {
                    channel_id,
                    sequence: self.sequence,
                    log_time: log_ns,
                    publish_time: publish_ns,
                },
                &self.buf,
            )
            .map_err(|source| WriteError::Mcap {
                path: self.path.clone(),
                source,
            })?;
        self.stats.messages += 1;
        Ok(())
    }

    /// The log time of a frame: simulated time, or the wall clock in real time.
    fn log_ns(&self, r: &FrameRecord) -> u64 {
        if self.wall_clock && r.clocks.wall_ns != 0 {
            r.clocks.wall_ns
        } else {
            scene::sim_time_ns(r.truth.header.frame)
        }
    }

    /// The publish time of a sample: its frame's simulated time, or in real time the wall
    /// clock of its publication (its monotonic stamp moved by the record's clock offset).
    fn publish_ns(&self, r: &FrameRecord, h: &Header) -> u64 {
        if self.wall_clock && r.clocks.wall_ns != 0 && h.publish_stamp_ns != 0 {
            let offset = i128::from(r.clocks.wall_ns) - i128::from(r.clocks.mono_ns);
            (i128::from(h.publish_stamp_ns) + offset).clamp(0, i128::from(u64::MAX)) as u64
        } else {
            scene::sim_time_ns(h.frame.min(r.truth.header.frame))
        }
    }

    /// Writes frame `r`.
    pub fn frame(&mut self, r: &FrameRecord) -> Result<(), WriteError> {
        let t = self.log_ns(r);
        let k = r.truth.header.frame;
        self.write(messages::TRUTH, &r.truth, t, t)?;
        let pm = self.publish_ns(r, &r.measurement.header);
        self.write(messages::MEASUREMENT, &r.measurement, t, pm)?;
        if let Some(u) = &r.virtual_input {
            let pu = self.publish_ns(r, &u.header);
            self.write(messages::REFERENCE, &messages::reference_of(u), t, pu)?;
            self.write(messages::VIRTUAL_INPUT, u, t, pu)?;
        }
        if let Some(e) = &r.estimate {
            let pe = self.publish_ns(r, &e.header);
            self.write(messages::FAULT_ESTIMATE, e, t, pe)?;
        }
        if let Some(c) = &r.command {
            let pc = self.publish_ns(r, &c.header);
            self.write(messages::MOTOR_COMMAND, c, t, pc)?;
        }
        self.write(messages::ROTORS, &messages::rotors_of(r), t, t)?;
        if let Some(timing) = &r.timing {
            self.write(messages::TIMING, timing, t, t)?;
        }
        if k.is_multiple_of(messages::TF_EVERY_FRAMES) {
            let tf = scene::transform(t, r.truth.position_m, r.attitude_wxyz);
            self.write(messages::TF, &tf, t, t)?;
        }
        // The scene: at the start, when a rotor's condition changes, and once a second (a
        // viewer that seeks finds one close by).
        let changed = self.last_effectiveness != Some(r.effectiveness);
        if changed || k >= self.last_scene_frame + 1000 {
            let vehicle = scene::vehicle(t, &self.params, &r.effectiveness);
            self.write(messages::SCENE, &vehicle, t, t)?;
            self.last_effectiveness = Some(r.effectiveness);
            self.last_scene_frame = k;
        }
        // The reference path (the whole run's, 2 points a second): at the start and every 10 s.
        if k.is_multiple_of(10_000) {
            let path = scene::reference_path(t, self.trajectory, self.duration_s);
            self.write(messages::SCENE, &path, t, t)?;
        }
        self.stats.frames += 1;
        Ok(())
    }

    /// Writes an event on `/events` and on its own channel.
    pub fn event(
        &mut self,
        e: &shared_types::messages::Event,
        log_ns: u64,
    ) -> Result<(), WriteError> {
        let msg = LogEvent::of(e);
        let t = if self.wall_clock && log_ns != 0 {
            log_ns
        } else {
            scene::sim_time_ns(e.frame)
        };
        self.write(messages::EVENTS, &msg, t, t)?;
        let own = match EventKind::try_from(e.kind) {
            Ok(EventKind::Injection) => Some(messages::INJECTIONS),
            Ok(EventKind::Fault) => Some(messages::FAULTS),
            Ok(EventKind::Incident | EventKind::Restart) => Some(messages::INCIDENTS),
            Err(_) => None,
        };
        if let Some(channel) = own {
            self.write(channel, &msg, t, t)?;
        }
        Ok(())
    }

    /// Writes a stage's telemetry report, at the time of the last frame written (simulated
    /// time) or at `wall_ns` (real time).
    pub fn telemetry(
        &mut self,
        t: &shared_types::messages::Telemetry,
        wall_ns: u64,
    ) -> Result<(), WriteError> {
        let at = if self.wall_clock && wall_ns != 0 {
            wall_ns
        } else {
            scene::sim_time_ns(self.stats.frames.saturating_sub(1))
        };
        self.write(messages::TELEMETRY, t, at, at)
    }

    /// Writes the metadata (the run, and what only its end knows) and closes the file.
    pub fn finish(
        mut self,
        closing: &Closing,
        dropped_frames: u64,
    ) -> Result<LogStats, WriteError> {
        let mcap_err = |path: &Path, source| WriteError::Mcap {
            path: path.to_path_buf(),
            source,
        };
        let info = &self.info;
        let metadata: BTreeMap<String, String> = [
            ("format_version", crate::LOG_FORMAT_VERSION.to_string()),
            ("build", crate::build_id()),
            ("mode", info.mode.clone()),
            (
                "clock",
                if self.wall_clock { "wall" } else { "sim" }.to_string(),
            ),
            ("method", info.method.clone()),
            ("scenario", info.scenario.clone()),
            ("seed", info.seed.to_string()),
            ("digest", closing.digest.clone()),
            ("frames", closing.frames.to_string()),
            ("dropped_frames", dropped_frames.to_string()),
            ("flight", info.flight_json.clone()),
            ("fdd", info.fdd_toml.clone()),
            ("gains", info.gains_toml.clone()),
        ]
        .into_iter()
        .map(|(k, v)| (k.to_string(), v))
        .collect();
        self.writer
            .write_metadata(&mcap::records::Metadata {
                name: crate::reader::METADATA_NAME.to_string(),
                metadata,
            })
            .map_err(|e| mcap_err(&self.path, e))?;
        self.writer.finish().map_err(|e| mcap_err(&self.path, e))?;
        drop(self.writer);
        self.stats.dropped_frames = dropped_frames;
        self.stats.bytes = std::fs::metadata(&self.path).map_or(0, |m| m.len());
        Ok(self.stats)
    }
}

/// Whether a full queue waits or drops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum QueuePolicy {
    /// Wait for room (in-process and lockstep: the log is complete, the run slower).
    Wait,
    /// Drop the frame and count it (real time: the vehicle is never held back).
    Drop,
}

/// Items per batch: the run's loop hands the log's thread one batch at a time (one wake-up
/// per 64 frames, not per frame).
const BATCH_ITEMS: usize = 64;
/// Batches in circulation (about 2 s of flight at 1 kHz), allocated once at the start.
const BATCHES: usize = 32;

/// [`McapLog`] on a thread of its own, fed in batches through a bounded queue. The batches
/// are allocated once and circulate between the two threads, so queuing never allocates.
pub struct LogThread {
    tx: Option<SyncSender<Message>>,
    empty: Receiver<Vec<LogItem>>,
    batch: Option<Vec<LogItem>>,
    handle: Option<JoinHandle<Result<LogStats, WriteError>>>,
    policy: QueuePolicy,
    dropped: u64,
}

enum Message {
    Batch(Vec<LogItem>),
    Finish(Closing, u64),
}

impl LogThread {
    /// Starts the log `log` behind a queue with `policy`.
    pub fn start(log: McapLog, policy: QueuePolicy) -> Self {
        let (tx, rx) = sync_channel(BATCHES + 1);
        let (empty_tx, empty) = sync_channel(BATCHES);
        for _ in 0..BATCHES {
            let _ = empty_tx.send(Vec::with_capacity(BATCH_ITEMS));
        }
        let handle = std::thread::Builder::new()
            .name("flight-log".to_string())
            .spawn(move || drain(log, rx, empty_tx))
            .ok();
        Self {
            tx: handle.is_some().then_some(tx),
            empty,
            batch: None,
            handle,
            policy,
            dropped: 0,
        }
    }

    /// Queues `item`. Never blocks with [`QueuePolicy::Drop`]; never allocates.
    pub fn send(&mut self, item: LogItem) {
        if self.tx.is_none() {
            self.count_drop(&item);
            return;
        }
        if self.batch.is_none() {
            self.batch = match self.policy {
                QueuePolicy::Wait => self.empty.recv().ok(),
                QueuePolicy::Drop => self.empty.try_recv().ok(),
            };
        }
        let Some(batch) = self.batch.as_mut() else {
            self.count_drop(&item);
            return;
        };
        batch.push(item);
        if batch.len() >= BATCH_ITEMS {
            self.flush_batch();
        }
    }

    fn count_drop(&mut self, item: &LogItem) {
        if matches!(item, LogItem::Frame(_)) {
            self.dropped += 1;
        }
    }

    /// Hands the current batch to the log's thread.
    fn flush_batch(&mut self) {
        let (Some(batch), Some(tx)) = (self.batch.take(), self.tx.as_ref()) else {
            return;
        };
        let frames = batch
            .iter()
            .filter(|i| matches!(i, LogItem::Frame(_)))
            .count() as u64;
        let sent = match self.policy {
            QueuePolicy::Wait => tx.send(Message::Batch(batch)).is_ok(),
            QueuePolicy::Drop => tx.try_send(Message::Batch(batch)).is_ok(),
        };
        if !sent {
            self.dropped += frames;
        }
    }

    /// Frames dropped so far.
    pub fn dropped_frames(&self) -> u64 {
        self.dropped
    }

    /// Writes what is queued and the closing metadata, closes the file and waits for the
    /// thread.
    pub fn finish(mut self, closing: Closing) -> Result<LogStats, WriteError> {
        if let Some(batch) = self.batch.take()
            && let Some(tx) = self.tx.as_ref()
        {
            // Waits even in real time: the run is over.
            let _ = tx.send(Message::Batch(batch));
        }
        if let Some(tx) = self.tx.take() {
            // A thread that already failed has hung up: its own error is the one to report.
            let _ = tx.send(Message::Finish(closing, self.dropped));
        }
        let handle = self.handle.take().ok_or(WriteError::ThreadDied)?;
        handle.join().map_err(|_| WriteError::ThreadDied)?
    }
}

fn drain(
    mut log: McapLog,
    rx: Receiver<Message>,
    empty: SyncSender<Vec<LogItem>>,
) -> Result<LogStats, WriteError> {
    while let Ok(message) = rx.recv() {
        match message {
            Message::Batch(mut batch) => {
                for item in &batch {
                    match item {
                        LogItem::Frame(r) => log.frame(r)?,
                        LogItem::Event(e, wall_ns) => log.event(e, *wall_ns)?,
                        LogItem::Telemetry(t, wall_ns) => log.telemetry(t, *wall_ns)?,
                    }
                }
                batch.clear();
                let _ = empty.try_send(batch);
            }
            Message::Finish(closing, dropped) => return log.finish(&closing, dropped),
        }
    }
    Err(WriteError::ThreadDied)
}
