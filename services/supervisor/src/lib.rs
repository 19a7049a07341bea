//! The supervisor: turns a scenario into a multi-process run.
//!
//! [`run`] creates the run's iceoryx2 namespace (its own root path and prefix) and run folder,
//! writes the run spec, spawns `octo-plant`, `octo-controller`, `octo-fdd` and
//! `octo-allocator` (found next to the supervisor's executable, or in `bin_dir`), waits until
//! all four report ready, starts them, watches them (exit of any child, failure reports,
//! SIGINT/SIGTERM), and when the plant has finished stops the others, collects their final
//! telemetry, completes the plant's record into `summary.json` with the `timing` section, and
//! removes every file of the namespace.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use octo_runtime::bus::{Bus, BusError, Inbox, Outbox, namespace_leftovers, remove_namespace};
use octo_runtime::clock::monotonic_ns;
use octo_runtime::spec::{Mode, Namespace, RunSpec, WaitStrategy};
use serde::Deserialize;
use shared_types::messages::{
    CONTROL_START, CONTROL_STOP, Control, STATUS_FAILED, STATUS_FINISHED, STATUS_READY, Stage,
    Status, Telemetry, service_names as names,
};
use shared_types::metrics::{Detection, StageTiming, Summary, Timing};
use shared_types::scenario::{Method, Scenario};

/// How long services get to report ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// How long services get to exit after the stop command before they are killed.
pub const STOP_TIMEOUT: Duration = Duration::from_secs(5);
/// The plant's record file (see `octo-plant`).
pub const PLANT_RECORD_FILE: &str = "plant-record.json";

/// A run to make.
#[derive(Debug, Clone)]
pub struct RunRequest {
    pub scenario: Scenario,
    pub method: Method,
    pub mode: Mode,
    /// The run folder (created).
    pub out_dir: PathBuf,
    /// Where the service binaries are (default: next to the current executable).
    pub bin_dir: Option<PathBuf>,
    /// Wait strategy (default: spin-and-yield in lockstep, block in real time).
    pub wait: Option<WaitStrategy>,
    /// SCHED_FIFO priority to request for the services.
    pub sched_fifo_priority: Option<i32>,
}

/// Why a run failed. Every variant says which service and what happened.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    #[error("cannot prepare the run folder {path}: {source}")]
    RunDir {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "service binary {path} not found (build with `cargo build --release`, or point --bin-dir at it)"
    )]
    MissingBinary { path: String },
    #[error("cannot start {service}: {source}")]
    Spawn {
        service: &'static str,
        source: std::io::Error,
    },
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{service} exited before it was ready ({status})")]
    ExitedEarly {
        service: &'static str,
        status: String,
    },
    #[error("{service} did not report ready within {seconds} s")]
    NotReady { service: &'static str, seconds: u64 },
    #[error("{service} died during the run ({status}) at frame {frame}")]
    Died {
        service: &'static str,
        status: String,
        frame: u64,
    },
    #[error("{service} reported a failure at frame {frame}; see its log in the run folder")]
    Failed { service: &'static str, frame: u64 },
    #[error("interrupted: stopped the run at frame {frame}")]
    Interrupted { frame: u64 },
    #[error("the plant's record {path} is missing or malformed: {message}")]
    Record { path: String, message: String },
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub summary: Summary,
    pub detections: Vec<Detection>,
    pub run_dir: PathBuf,
    /// Files of the namespace still present after cleanup (empty when clean).
    pub leftovers: Vec<String>,
}

#[derive(Debug, Deserialize)]
struct PlantRecord {
    summary: Summary,
    detections: Vec<Detection>,
    wall_s: f64,
}

/// A fresh namespace for one run: a unique prefix (pid and clock) and its own root folder
/// under /tmp/octoftc. Kept short on purpose: iceoryx2 places unix sockets in the root
/// folder, and a socket path may not exceed 107 bytes.
pub fn fresh_namespace() -> (String, Namespace) {
    let id = format!("{}-{:x}", std::process::id(), monotonic_ns() & 0xffff_ffff);
    let prefix = format!("octo_{}_", id.replace('-', "_"));
    let root_path = PathBuf::from("/tmp/octoftc").join(&id);
    (id, Namespace { root_path, prefix })
}

/// The spawned services; kills whatever is still running when dropped.
struct Children {
    procs: Vec<(Stage, Child)>,
}

impl Children {
    fn pid(&self, stage: Stage) -> u32 {
        self.procs
            .iter()
            .find(|(s, _)| *s == stage)
            .map_or(0, |(_, c)| c.id())
    }

    /// The first child that has exited, with its status.
    fn exited(&mut self) -> Option<(Stage, String)> {
        for (stage, child) in &mut self.procs {
            if let Ok(Some(status)) = child.try_wait() {
                return Some((*stage, status.to_string()));
            }
        }
        None
    }

    /// Waits up to `timeout` for all to exit, then kills the rest.
    fn reap(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for (_, child) in &mut self.procs {
            loop {
                match child.try_wait() {
                    Ok(Some(_)) | Err(_) => break,
                    Ok(None) if Instant::now() >= deadline => {
                        let _ = child.kill();
                        let _ = child.wait();
                        break;
                    }
                    Ok(None) => std::thread::sleep(Duration::from_millis(2)),
                }
            }
        }
    }
}

impl Drop for Children {
    fn drop(&mut self) {
        for (_, child) in &mut self.procs {
            let _ = child.kill();
            let _ = child.wait();
        }
    }
}

/// The bus side of the supervisor.
struct Link {
    control: Outbox<Control>,
    status: Inbox<Status>,
    telemetry: Inbox<Telemetry>,
    seq: u64,
    last_status: BTreeMap<u32, Status>,
    last_telemetry: BTreeMap<u32, Telemetry>,
}

impl Link {
    fn command(&mut self, command: u32, start_stamp_ns: u64) -> Result<(), BusError> {
        self.seq += 1;
        self.control.send(Control {
            seq: self.seq,
            command,
            reserved: 0,
            start_stamp_ns,
        })
    }

    fn drain(&mut self) -> Result<(), BusError> {
        while let Some(s) = self.status.next()? {
            self.last_status.insert(s.stage, s);
        }
        while let Some(t) = self.telemetry.next()? {
            self.last_telemetry.insert(t.stage, t);
        }
        Ok(())
    }

    fn state_of(&self, stage: Stage) -> u32 {
        self.last_status.get(&(stage as u32)).map_or(0, |s| s.state)
    }

    fn frame_of(&self, stage: Stage) -> u64 {
        self.last_status.get(&(stage as u32)).map_or(0, |s| s.frame)
    }
}

fn binary_path(bin_dir: &Path, stage: Stage) -> Result<PathBuf, SupervisorError> {
    let p = bin_dir.join(stage.binary());
    if p.is_file() {
        Ok(p)
    } else {
        Err(SupervisorError::MissingBinary {
            path: p.display().to_string(),
        })
    }
}

/// Makes the run described by `request`; `interrupt` is polled (set it from a signal handler
/// to stop the run cleanly).
pub fn run(
    request: &RunRequest,
    interrupt: Arc<AtomicBool>,
) -> Result<RunOutcome, SupervisorError> {
    let out_dir = &request.out_dir;
    std::fs::create_dir_all(out_dir).map_err(|source| SupervisorError::RunDir {
        path: out_dir.display().to_string(),
        source,
    })?;
    let out_dir = out_dir
        .canonicalize()
        .map_err(|source| SupervisorError::RunDir {
            path: out_dir.display().to_string(),
            source,
        })?;
    let bin_dir = match &request.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    let binaries: Vec<(Stage, PathBuf)> = Stage::ALL
        .iter()
        .map(|s| binary_path(&bin_dir, *s).map(|p| (*s, p)))
        .collect::<Result<_, _>>()?;

    let (run_id, namespace) = fresh_namespace();
    let spec = RunSpec {
        run_id: run_id.clone(),
        run_dir: out_dir.clone(),
        namespace: namespace.clone(),
        scenario: request.scenario.clone(),
        method: request.method,
        mode: request.mode,
        wait: request.wait.unwrap_or(match request.mode {
            Mode::Lockstep => WaitStrategy::SpinYield { spin_us: 20_000 },
            Mode::Realtime => WaitStrategy::Block,
        }),
        sched_fifo_priority: request.sched_fifo_priority,
        supervisor_pid: std::process::id(),
    };
    spec.store().map_err(|source| SupervisorError::RunDir {
        path: out_dir.display().to_string(),
        source,
    })?;
    let result = supervise(&spec, &binaries, &interrupt);
    // The node is gone once `supervise` returns; remove what the run left.
    let _ = remove_namespace(&namespace);
    let leftovers = namespace_leftovers(&namespace);
    let (summary, detections) = result?;
    Ok(RunOutcome {
        summary,
        detections,
        run_dir: out_dir,
        leftovers,
    })
}

fn supervise(
    spec: &RunSpec,
    binaries: &[(Stage, PathBuf)],
    interrupt: &AtomicBool,
) -> Result<(Summary, Vec<Detection>), SupervisorError> {
    let bus = Bus::join(&spec.namespace, "octo-supervisor")?;
    let mut link = Link {
        control: bus.outbox(names::CONTROL)?,
        status: bus.inbox(names::STATUS)?,
        telemetry: bus.inbox(names::TELEMETRY)?,
        seq: 0,
        last_status: BTreeMap::new(),
        last_telemetry: BTreeMap::new(),
    };
    let mut children = Children { procs: Vec::new() };
    for (stage, path) in binaries {
        let child = Command::new(path)
            .arg("--run")
            .arg(&spec.run_dir)
            .stdin(Stdio::null())
            .spawn()
            .map_err(|source| SupervisorError::Spawn {
                service: stage.binary(),
                source,
            })?;
        children.procs.push((*stage, child));
    }
    tracing::info!(run = %spec.run_id, "spawned the four services");

    // Ready.
    let ready_deadline = Instant::now() + READY_TIMEOUT;
    loop {
        link.drain()?;
        if let Some((stage, status)) = children.exited() {
            return Err(SupervisorError::ExitedEarly {
                service: stage.binary(),
                status,
            });
        }
        if let Some(stage) = Stage::ALL
            .iter()
            .find(|s| link.state_of(**s) == STATUS_FAILED)
        {
            return Err(SupervisorError::Failed {
                service: stage.binary(),
                frame: 0,
            });
        }
        if Stage::ALL.iter().all(|s| link.state_of(*s) >= STATUS_READY) {
            break;
        }
        if interrupt.load(Ordering::Relaxed) {
            link.command(CONTROL_STOP, 0)?;
            children.reap(STOP_TIMEOUT);
            return Err(SupervisorError::Interrupted { frame: 0 });
        }
        if Instant::now() >= ready_deadline {
            let late = Stage::ALL
                .iter()
                .find(|s| link.state_of(**s) < STATUS_READY)
                .copied()
                .unwrap_or(Stage::Plant);
            return Err(SupervisorError::NotReady {
                service: late.binary(),
                seconds: READY_TIMEOUT.as_secs(),
            });
        }
        std::thread::sleep(Duration::from_millis(1));
    }

    // Start: frame 0 begins a little ahead so every service has seen the command.
    let start_ns = monotonic_ns() + 20_000_000;
    link.command(CONTROL_START, start_ns)?;
    tracing::info!(mode = spec.mode.name(), "started the run");
    let outcome = loop {
        link.drain()?;
        if link.state_of(Stage::Plant) == STATUS_FINISHED {
            break Ok(());
        }
        if let Some(stage) = Stage::ALL
            .iter()
            .find(|s| link.state_of(**s) == STATUS_FAILED)
        {
            break Err(SupervisorError::Failed {
                service: stage.binary(),
                frame: link.frame_of(*stage),
            });
        }
        if let Some((stage, status)) = children.exited() {
            break Err(SupervisorError::Died {
                service: stage.binary(),
                status,
                frame: link.frame_of(Stage::Plant),
            });
        }
        if interrupt.load(Ordering::Relaxed) {
            break Err(SupervisorError::Interrupted {
                frame: link.frame_of(Stage::Plant),
            });
        }
        std::thread::sleep(Duration::from_millis(2));
    };
    link.command(CONTROL_STOP, 0)?;
    children.reap(STOP_TIMEOUT);
    link.drain()?;
    if let Err(e) = outcome {
        tracing::error!("{e}");
        return Err(e);
    }

    let path = spec.run_dir.join(PLANT_RECORD_FILE);
    let text = std::fs::read_to_string(&path).map_err(|e| SupervisorError::Record {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let record: PlantRecord = serde_json::from_str(&text).map_err(|e| SupervisorError::Record {
        path: path.display().to_string(),
        message: e.to_string(),
    })?;
    let mut summary = record.summary;
    summary.timing = Some(timing(spec, &link, &children, record.wall_s, summary.steps));
    let _ = std::fs::remove_file(&path);
    let json = serde_json::to_string_pretty(&summary).unwrap_or_default();
    std::fs::write(spec.run_dir.join("summary.json"), json + "\n").map_err(|source| {
        SupervisorError::RunDir {
            path: spec.run_dir.display().to_string(),
            source,
        }
    })?;
    Ok((summary, record.detections))
}

fn timing(spec: &RunSpec, link: &Link, children: &Children, wall_s: f64, steps: u64) -> Timing {
    let mut stages = BTreeMap::new();
    let mut misses = 0;
    let mut rejected = 0;
    for stage in Stage::ALL {
        let t = link
            .last_telemetry
            .get(&(stage as u32))
            .copied()
            .unwrap_or_default();
        misses += t.deadline_misses;
        rejected += t.rejected_samples;
        stages.insert(
            stage.name().to_string(),
            StageTiming {
                pid: children.pid(stage),
                frames: t.frames,
                exec_us: t.exec,
                period_us: t.period,
                latency_us: t.latency,
                deadline_misses: t.deadline_misses,
                rejected_samples: t.rejected_samples,
            },
        );
    }
    let plant = link
        .last_telemetry
        .get(&(Stage::Plant as u32))
        .copied()
        .unwrap_or_default();
    Timing {
        mode: spec.mode.name().to_string(),
        wall_s,
        frames_per_s: if wall_s > 0.0 {
            steps as f64 / wall_s
        } else {
            0.0
        },
        end_to_end_us: plant.latency,
        tick_lateness_us: (spec.mode == Mode::Realtime).then_some(plant.lateness),
        overruns: plant.overruns,
        deadline_misses: misses,
        rejected_samples: rejected,
        stages,
    }
}
