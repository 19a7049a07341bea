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

use octo_runtime::bus::{
    Bus, BusError, EventOutbox, Inbox, Outbox, namespace_leftovers, reap_dead_nodes,
    remove_namespace,
};
use octo_runtime::clock::monotonic_ns;
use octo_runtime::spec::{Mode, Namespace, RunSpec, WaitStrategy};
use serde::Deserialize;
use shared_types::messages::{
    ACTION_FAIL_STOP, ACTION_GAVE_UP, ACTION_RESTART, CONTROL_START, CONTROL_STOP, Control,
    EVENT_INCIDENT, EVENT_RESTART, Event, FaultEstimate, MotorCommand, STATUS_FAILED,
    STATUS_FINISHED, STATUS_READY, STATUS_RUNNING, Stage, StateSample, Status, Telemetry,
    VirtualInput, service_names as names,
};
use shared_types::metrics::{Detection, Incident, StageTiming, Summary, Timing};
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
    #[error(
        "{service} died during the run ({status}) at frame {frame}; the plant is fail-stop, so the run ends here"
    )]
    PlantDied {
        service: &'static str,
        status: String,
        frame: u64,
    },
    #[error("{service} failed {restarts} times; gave up restarting it at frame {frame}")]
    GaveUp {
        service: &'static str,
        restarts: u32,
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

/// File of a live run's discovery record, inside its namespace root (removed with it).
pub const DISCOVERY_FILE: &str = "octo-run.json";

/// What tools (`octo inject`, monitors) find of a live run.
#[derive(Debug, Clone, serde::Serialize, Deserialize)]
pub struct LiveRun {
    pub run_id: String,
    pub run_dir: PathBuf,
    pub namespace: Namespace,
    pub scenario: String,
    pub method: String,
    pub mode: String,
    pub supervisor_pid: u32,
    /// The vehicle's highest rotor speed, rad/s (the monitor's bar scale).
    #[serde(default = "default_rotor_speed_max_rad_s")]
    pub rotor_speed_max_rad_s: f64,
}

fn default_rotor_speed_max_rad_s() -> f64 {
    octo_model::params::VehicleParams::default().rotor_speed_max_rad_s
}

impl LiveRun {
    /// True while the run's supervisor process exists.
    pub fn is_alive(&self) -> bool {
        // SAFETY: kill with signal 0 only checks that the process exists.
        #[allow(unsafe_code)]
        let alive = unsafe { libc::kill(self.supervisor_pid as i32, 0) } == 0;
        alive
    }
}

/// The runs alive on this machine (their supervisor still running), oldest first.
pub fn live_runs() -> Vec<LiveRun> {
    let mut runs: Vec<LiveRun> = std::fs::read_dir("/tmp/octoftc")
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| std::fs::read_to_string(e.path().join(DISCOVERY_FILE)).ok())
        .filter_map(|text| serde_json::from_str::<LiveRun>(&text).ok())
        .filter(LiveRun::is_alive)
        .collect();
    runs.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    runs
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

/// One supervised service process.
struct Service {
    stage: Stage,
    path: PathBuf,
    child: Option<Child>,
    restarts: u32,
    /// When a restart is due.
    restart_at: Option<Instant>,
    /// Set when the supervisor killed it for hanging.
    hung: bool,
    /// Index of the incident whose outage is still open, with the last frame output before.
    open_outage: Option<(usize, u64)>,
}

/// The spawned services; kills whatever is still running when dropped.
struct Children {
    procs: Vec<Service>,
    run_dir: PathBuf,
}

impl Children {
    fn spawn(path: &Path, run_dir: &Path, stage: Stage) -> Result<Child, SupervisorError> {
        Command::new(path)
            .arg("--run")
            .arg(run_dir)
            .stdin(Stdio::null())
            .spawn()
            .map_err(|source| SupervisorError::Spawn {
                service: stage.binary(),
                source,
            })
    }

    fn start_all(binaries: &[(Stage, PathBuf)], run_dir: &Path) -> Result<Self, SupervisorError> {
        let mut children = Children {
            procs: Vec::new(),
            run_dir: run_dir.to_path_buf(),
        };
        for (stage, path) in binaries {
            let child = Self::spawn(path, run_dir, *stage)?;
            children.procs.push(Service {
                stage: *stage,
                path: path.clone(),
                child: Some(child),
                restarts: 0,
                restart_at: None,
                hung: false,
                open_outage: None,
            });
        }
        Ok(children)
    }

    fn pid(&self, stage: Stage) -> u32 {
        self.procs
            .iter()
            .find(|s| s.stage == stage)
            .and_then(|s| s.child.as_ref())
            .map_or(0, Child::id)
    }

    /// The first running child that has exited, with its status (the child is taken).
    fn exited(&mut self) -> Option<(Stage, std::process::ExitStatus, u32)> {
        for s in &mut self.procs {
            if let Some(child) = s.child.as_mut()
                && let Ok(Some(status)) = child.try_wait()
            {
                let pid = child.id();
                s.child = None;
                return Some((s.stage, status, pid));
            }
        }
        None
    }

    /// Waits up to `timeout` for all to exit, then kills the rest.
    fn reap(&mut self, timeout: Duration) {
        let deadline = Instant::now() + timeout;
        for s in &mut self.procs {
            let Some(child) = s.child.as_mut() else {
                continue;
            };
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
        for s in &mut self.procs {
            if let Some(child) = s.child.as_mut() {
                let _ = child.kill();
                let _ = child.wait();
            }
        }
    }
}

/// The bus side of the supervisor.
struct Link {
    control: Outbox<Control>,
    status: Inbox<Status>,
    telemetry: Inbox<Telemetry>,
    outputs: Outputs,
    seq: u64,
    last_status: BTreeMap<u32, Status>,
    last_telemetry: BTreeMap<u32, Telemetry>,
    /// Telemetry of service instances that died (their counts still belong to the run).
    lost_telemetry: Vec<Telemetry>,
    /// Incidents and restarts, for monitors.
    events: EventOutbox,
}

/// The supervisor's view of each stage's output: the last frame it published.
struct Outputs {
    state: Inbox<StateSample>,
    virtual_input: Inbox<VirtualInput>,
    fault_estimate: Inbox<FaultEstimate>,
    motor_command: Inbox<MotorCommand>,
    last_frame: [Option<u64>; 4],
}

impl Outputs {
    fn drain(&mut self) -> Result<(), BusError> {
        let frames = [
            self.state.latest()?.map(|s| s.header.frame),
            self.virtual_input.latest()?.map(|s| s.header.frame),
            self.fault_estimate.latest()?.map(|s| s.header.frame),
            self.motor_command.latest()?.map(|s| s.header.frame),
        ];
        for (last, new) in self.last_frame.iter_mut().zip(frames) {
            if let Some(f) = new {
                *last = Some(last.map_or(f, |l| l.max(f)));
            }
        }
        Ok(())
    }

    fn frame(&self, stage: Stage) -> Option<u64> {
        self.last_frame[stage as usize]
    }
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
        self.outputs.drain()
    }

    /// Keeps the counts of a dead instance of `stage` and forgets its status.
    fn forget(&mut self, stage: Stage) {
        if let Some(t) = self.last_telemetry.remove(&(stage as u32)) {
            self.lost_telemetry.push(t);
        }
        self.last_status.remove(&(stage as u32));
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
    let live = LiveRun {
        run_id: spec.run_id.clone(),
        run_dir: spec.run_dir.clone(),
        namespace: spec.namespace.clone(),
        scenario: spec.scenario.name.clone(),
        method: spec.method.name().to_string(),
        mode: spec.mode.name().to_string(),
        supervisor_pid: std::process::id(),
        rotor_speed_max_rad_s: spec.scenario.vehicle.rotor_speed_max_rad_s,
    };
    let _ = std::fs::write(
        spec.namespace.root_path.join(DISCOVERY_FILE),
        serde_json::to_string_pretty(&live).unwrap_or_default(),
    );
    let mut link = Link {
        control: bus.outbox(names::CONTROL)?,
        status: bus.inbox(names::STATUS)?,
        telemetry: bus.inbox(names::TELEMETRY)?,
        outputs: Outputs {
            state: bus.inbox(names::STATE)?,
            virtual_input: bus.inbox(names::VIRTUAL_INPUT)?,
            fault_estimate: bus.inbox(names::FAULT_ESTIMATE)?,
            motor_command: bus.inbox(names::MOTOR_COMMAND)?,
            last_frame: [None; 4],
        },
        seq: 0,
        last_status: BTreeMap::new(),
        last_telemetry: BTreeMap::new(),
        lost_telemetry: Vec::new(),
        events: EventOutbox::open(&bus)?,
    };
    let mut children = Children::start_all(binaries, &spec.run_dir)?;
    tracing::info!(run = %spec.run_id, "spawned the four services");

    // Ready.
    let ready_deadline = Instant::now() + READY_TIMEOUT;
    loop {
        link.drain()?;
        if let Some((stage, status, _)) = children.exited() {
            return Err(SupervisorError::ExitedEarly {
                service: stage.binary(),
                status: status.to_string(),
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
    let mut incidents: Vec<Incident> = Vec::new();
    let policy = spec.scenario.supervision;
    let mut last_output: [(Option<u64>, Instant); 4] = [(None, Instant::now()); 4];
    let mut last_loop = Instant::now();
    let mut last_dead_check = Instant::now();
    let outcome = loop {
        link.drain()?;
        let plant_frame = link.outputs.frame(Stage::Plant).unwrap_or(0);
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
        if interrupt.load(Ordering::Relaxed) {
            break Err(SupervisorError::Interrupted { frame: plant_frame });
        }
        // A service that exited or was killed.
        if let Some((stage, status, pid)) = children.exited() {
            let service = children
                .procs
                .iter_mut()
                .find(|s| s.stage == stage)
                .ok_or_else(|| SupervisorError::Failed {
                    service: stage.binary(),
                    frame: plant_frame,
                })?;
            let kind = if service.hung {
                "hung"
            } else if status.code().is_none() {
                "killed"
            } else {
                "exited"
            };
            service.hung = false;
            let fail_stop = stage == Stage::Plant;
            let give_up = !fail_stop && service.restarts >= policy.max_restarts;
            let action = if fail_stop {
                "fail-stop"
            } else if give_up {
                "gave-up"
            } else {
                "restarted"
            };
            tracing::warn!(service = stage.binary(), %status, kind, action, frame = plant_frame, "service failure");
            link.events.publish(
                Event {
                    kind: EVENT_INCIDENT,
                    stage: stage as u32,
                    frame: plant_frame,
                    code: if fail_stop {
                        ACTION_FAIL_STOP
                    } else if give_up {
                        ACTION_GAVE_UP
                    } else {
                        ACTION_RESTART
                    },
                    pid,
                    count: service.restarts,
                    ..Event::default()
                }
                .with_text(&format!("{kind}: {status}")),
            );
            incidents.push(Incident {
                t_s: plant_frame as f64 * octo_model::FRAME_PERIOD_S,
                frame: plant_frame,
                service: stage.binary().to_string(),
                kind: kind.to_string(),
                detail: status.to_string(),
                action: action.to_string(),
                outage_frames: None,
            });
            // Remove what the dead process left in shared memory: iceoryx2 sees its node dead
            // (the owner's lock is gone) and removes its ports and segments.
            match reap_dead_nodes(&spec.namespace) {
                Ok(dead) => tracing::debug!(?dead, "removed the resources of dead nodes"),
                Err(e) => tracing::warn!("cannot list dead nodes: {e}"),
            }
            link.forget(stage);
            if fail_stop {
                break Err(SupervisorError::PlantDied {
                    service: stage.binary(),
                    status: status.to_string(),
                    frame: plant_frame,
                });
            }
            if give_up {
                break Err(SupervisorError::GaveUp {
                    service: stage.binary(),
                    restarts: service.restarts,
                    frame: plant_frame,
                });
            }
            let backoff = policy.restart_backoff_ms * f64::from(1u32 << service.restarts.min(10));
            service.restart_at = Some(Instant::now() + Duration::from_secs_f64(backoff / 1000.0));
            service.open_outage =
                Some((incidents.len() - 1, link.outputs.frame(stage).unwrap_or(0)));
        }
        // Dead iceoryx2 nodes that are not our children (a monitor, a tool): clean up after
        // them too, every 100 ms.
        if last_dead_check.elapsed() >= Duration::from_millis(100) {
            last_dead_check = Instant::now();
            // Monitors that attached since get the event history.
            link.events.update_connections();
            if let Ok(dead) = reap_dead_nodes(&spec.namespace)
                && !dead.is_empty()
            {
                tracing::info!(?dead, "removed the resources of dead nodes");
            }
        }
        // Restarts that are due; a restarted service needs the start command again.
        for service in &mut children.procs {
            if service.restart_at.is_some_and(|t| Instant::now() >= t) {
                service.restart_at = None;
                service.restarts += 1;
                service.child = Some(Children::spawn(
                    &service.path,
                    &children.run_dir,
                    service.stage,
                )?);
                last_output[service.stage as usize].1 = Instant::now();
                link.events.publish(Event {
                    kind: EVENT_RESTART,
                    stage: service.stage as u32,
                    frame: plant_frame,
                    pid: service.child.as_ref().map_or(0, Child::id),
                    count: service.restarts,
                    ..Event::default()
                });
                tracing::info!(
                    service = service.stage.binary(),
                    restarts = service.restarts,
                    "restarted"
                );
            }
        }
        if Stage::ALL.iter().any(|s| link.state_of(*s) == STATUS_READY) {
            link.command(CONTROL_START, start_ns)?;
        }
        // Outages end with the first output after a restart.
        for service in &mut children.procs {
            if let Some((incident, before)) = service.open_outage
                && link.state_of(service.stage) == STATUS_RUNNING
                && let Some(now_frame) = link.outputs.frame(service.stage).filter(|f| *f > before)
            {
                incidents[incident].outage_frames = Some(now_frame - before);
                service.open_outage = None;
            }
        }
        // Hangs: the earliest stage in the chain that is behind the plant and has published
        // nothing for `hang_frames` ms of wall time. Wall time, not frames: after a stall of
        // the whole machine the plant runs ahead catching up while the stages are healthy.
        let now = Instant::now();
        // Silence only counts while the supervisor was watching: when this loop itself was
        // held up (the machine stalled), the gap is taken off every stage's silence.
        let own_gap = now.duration_since(last_loop);
        last_loop = now;
        let unseen = own_gap.saturating_sub(Duration::from_millis(5));
        for stage in Stage::ALL {
            let frame = link.outputs.frame(stage);
            let entry = &mut last_output[stage as usize];
            if frame != entry.0 {
                *entry = (frame, now);
            } else {
                entry.1 = (entry.1 + unseen).min(now);
            }
        }
        let lag_limit = policy.hang_frames;
        for stage in [Stage::Controller, Stage::Fdd, Stage::Allocator] {
            let lag = plant_frame.saturating_sub(link.outputs.frame(stage).unwrap_or(0));
            let silent_ms = now
                .duration_since(last_output[stage as usize].1)
                .as_secs_f64()
                * 1000.0;
            let hung = lag >= 1 && silent_ms > lag_limit as f64;
            let Some(service) = children.procs.iter_mut().find(|s| s.stage == stage) else {
                continue;
            };
            if hung
                && link.state_of(stage) == STATUS_RUNNING
                && service.child.is_some()
                && !service.hung
            {
                tracing::warn!(
                    service = stage.binary(),
                    lag,
                    "no output for too long: killing it"
                );
                service.hung = true;
                if let Some(child) = service.child.as_mut() {
                    let _ = child.kill();
                }
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(1));
    };
    link.command(CONTROL_STOP, 0)?;
    children.reap(STOP_TIMEOUT);
    link.drain()?;
    if let Err(e) = outcome {
        tracing::error!("{e}");
        let report = serde_json::json!({ "error": e.to_string(), "incidents": incidents });
        let _ = std::fs::write(
            spec.run_dir.join("failure.json"),
            serde_json::to_string_pretty(&report).unwrap_or_default() + "\n",
        );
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
    summary.incidents = incidents;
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
    let plant = link
        .last_telemetry
        .get(&(Stage::Plant as u32))
        .copied()
        .unwrap_or_default();
    let mut stages = BTreeMap::new();
    let mut rejected = 0;
    for stage in Stage::ALL {
        let t = link
            .last_telemetry
            .get(&(stage as u32))
            .copied()
            .unwrap_or_default();
        // Refusals of instances that died still belong to the run.
        let lost: u64 = link
            .lost_telemetry
            .iter()
            .filter(|l| l.stage == stage as u32)
            .map(|l| l.rejected_samples)
            .sum();
        rejected += t.rejected_samples + lost;
        stages.insert(
            stage.name().to_string(),
            StageTiming {
                pid: children.pid(stage),
                frames: t.frames,
                exec_us: t.exec,
                period_us: t.period,
                latency_us: t.latency,
                deadline_misses: plant.attributed_misses[stage as usize],
                rejected_samples: t.rejected_samples + lost,
            },
        );
    }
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
        wakeup_lateness_us: (spec.mode == Mode::Realtime).then_some(plant.wakeup),
        overruns: plant.overruns,
        deadline_misses: plant.attributed_misses.iter().sum(),
        commands_held: plant.deadline_misses,
        rejected_samples: rejected,
        stages,
    }
}
