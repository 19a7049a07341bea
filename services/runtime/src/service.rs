//! The lifecycle shared by every service: join the run, report ready, wait for the start
//! command, heartbeat, stop on command or SIGINT/SIGTERM, publish the final telemetry.
//!
//! A service never outlives its supervisor (its parent, whose pid is the spec's
//! `supervisor_pid`): first thing, it asks the kernel for SIGTERM when the parent dies
//! (`PR_SET_PDEATHSIG`, handled like any SIGTERM: a clean stop); once the spec is read it
//! checks that its parent is still that supervisor (one that died before the request was made
//! is not covered by it); and every [`SUPERVISOR_CHECK_POLLS`] polls of
//! [`ServiceContext::stop_requested`] it compares its parent with the supervisor again (one
//! `getppid`, no allocation), so it stops within a second even if the signal were lost.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::ipc;
use shared_types::messages::{
    Control, ControlCommand, LifecycleState, RestartKind, Stage, Status, Telemetry, topics,
};

use shared_types::run_folder::RunFolderError;

use crate::bus::{Bus, BusError, Inbox, Outbox, quiet_iceoryx2_logs};
use crate::clock::monotonic_ns;
use crate::realtime::{RealtimeRequest, apply, die_with_parent};
use crate::spec::{RunSpec, SpecError};
use crate::timing::LoopTiming;
use crate::wait::{Flow, WaitError, run_loop};

/// Heartbeat and telemetry period, ns.
const REPORT_PERIOD_NS: u64 = 100_000_000;

/// How many polls of [`ServiceContext::stop_requested`] pass between two checks that the
/// supervisor is still the parent. A stage polls at least every [`crate::wait::BLOCK_TIMEOUT`]
/// (10 ms) while idle and about once a frame while busy (the plant's real-time loop: once per
/// 1 ms tick), so a dead supervisor is seen within 64 × 10 ms.
pub const SUPERVISOR_CHECK_POLLS: u32 = 64;

/// Set (to anything) in a service's environment, it leaves out the parent-death signal, so that
/// only the parent checks stop the service: for the test that proves they do on their own.
pub const NO_PDEATHSIG_ENV: &str = "OCTO_TEST_NO_PDEATHSIG";

/// Asks for SIGTERM on the parent's death, unless [`NO_PDEATHSIG_ENV`] is set.
fn ask_for_parent_death_signal() -> std::io::Result<()> {
    if std::env::var_os(NO_PDEATHSIG_ENV).is_some() {
        return Ok(());
    }
    die_with_parent()
}

/// True while the process's parent is `supervisor_pid` (after the parent's death the process
/// is re-parented to init or a subreaper).
fn supervised_by(supervisor_pid: u32) -> bool {
    std::os::unix::process::parent_id() == supervisor_pid
}

/// Why a service could not run.
#[derive(Debug, thiserror::Error)]
pub enum ServiceError {
    #[error(transparent)]
    Spec(#[from] SpecError),
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error(transparent)]
    Wait(#[from] WaitError),
    /// A file of the run folder could not be written.
    #[error(transparent)]
    RunFolder(#[from] RunFolderError),
    /// The stage's algorithm could not be built from the run's scenario (e.g. an allocator
    /// for rotors that cannot control the vehicle).
    #[error("cannot build the {stage} stage")]
    Build {
        stage: Stage,
        #[source]
        source: Box<dyn std::error::Error + Send + Sync>,
    },
    /// [`ServiceContext::run`] was called from inside its own loop.
    #[error("the service loop was entered twice")]
    NestedRunLoop,
    /// The supervisor named by the run spec is not (or no longer) this process's parent: it
    /// died before the service could join, or the service was started by another process.
    #[error(
        "the run's supervisor (pid {supervisor_pid}) is not this process's parent (pid {parent_pid}): it has died, or this service was not started by it; not joining the run"
    )]
    SupervisorGone {
        supervisor_pid: u32,
        parent_pid: u32,
    },
}

impl ServiceError {
    /// The stage `stage` could not be built: `source` says why.
    pub fn build(stage: Stage, source: impl std::error::Error + Send + Sync + 'static) -> Self {
        ServiceError::Build {
            stage,
            source: Box::new(source),
        }
    }

    /// The process exit code: 2 for bad input (no run, bad spec, another message version),
    /// 1 otherwise.
    pub fn exit_code(&self) -> i32 {
        match self {
            ServiceError::Spec(_) | ServiceError::Bus(BusError::IncompatibleType { .. }) => 2,
            _ => 1,
        }
    }
}

/// A service's connection to its run.
pub struct ServiceContext {
    pub spec: RunSpec,
    pub stage: Stage,
    /// Which process of the stage this is in the run: 0 the first, n its n-th restart (the
    /// supervisor's `--incarnation`).
    pub incarnation: u32,
    pub bus: Bus,
    pub timing: LoopTiming,
    status: Outbox<Status>,
    telemetry: Outbox<Telemetry>,
    control: Inbox<Control>,
    wake: Option<Listener<ipc::Service>>,
    signalled: Arc<AtomicBool>,
    stop: bool,
    /// Polls of [`ServiceContext::stop_requested`] since the last supervisor check.
    polls_since_check: u32,
    start_stamp_ns: u64,
    last_report_ns: u64,
    frame: u64,
}

impl std::fmt::Debug for ServiceContext {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("ServiceContext")
            .field("stage", &self.stage)
            .finish_non_exhaustive()
    }
}

impl ServiceContext {
    /// Joins the run named by the process's `--run DIR` argument.
    pub fn join(stage: Stage) -> Result<Self, ServiceError> {
        // Before anything else, so that the window in which a dying supervisor leaves this
        // process behind is as short as it can be (the parent check in `join_spec` closes it).
        let pdeathsig = ask_for_parent_death_signal();
        let run_dir = RunSpec::run_dir_from_args(std::env::args().skip(1))?;
        let incarnation = RunSpec::incarnation_from_args(std::env::args().skip(1))?;
        let spec = RunSpec::load(&run_dir)?;
        let mut ctx = Self::join_spec(stage, spec)?;
        ctx.incarnation = incarnation;
        if let Err(e) = pdeathsig {
            tracing::warn!(
                service = stage.binary(),
                "cannot ask for a signal on the supervisor's death ({e}); the periodic check remains"
            );
        }
        Ok(ctx)
    }

    /// Joins the run described by `spec`, as a child of its supervisor.
    pub fn join_spec(stage: Stage, spec: RunSpec) -> Result<Self, ServiceError> {
        crate::logging::init(stage.binary(), Some(&spec.run_dir));
        quiet_iceoryx2_logs();
        // Set again (a no-op after `join`): a supervisor that dies from here on sends SIGTERM;
        // one that died before is caught by the parent check below.
        let _ = ask_for_parent_death_signal();
        if !supervised_by(spec.supervisor_pid) {
            return Err(ServiceError::SupervisorGone {
                supervisor_pid: spec.supervisor_pid,
                parent_pid: std::os::unix::process::parent_id(),
            });
        }
        let signalled = Arc::new(AtomicBool::new(false));
        for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
            let _ = signal_hook::flag::register(sig, Arc::clone(&signalled));
        }
        let refused = apply(&RealtimeRequest {
            fifo_priority: spec
                .sched_fifo_priority
                .map(|p| crate::realtime::stage_priority(p, stage)),
            lock_memory: spec.sched_fifo_priority.is_some(),
            cpu: None,
        });
        // At info: the supervisor warns once for the run, with what every service got.
        for r in refused {
            tracing::info!(service = stage.binary(), "real-time setup: {r}");
        }
        let bus = Bus::join(&spec.namespace, stage.binary())?;
        let status = bus.outbox(topics::STATUS)?;
        let telemetry = bus.outbox(topics::TELEMETRY)?;
        let control = bus.inbox(topics::CONTROL)?;
        let wake = Some(bus.wake_listener(stage)?);
        tracing::info!(service = stage.binary(), run = %spec.run_id, "joined the run");
        Ok(Self {
            spec,
            stage,
            incarnation: 0,
            bus,
            timing: LoopTiming::default(),
            status,
            telemetry,
            control,
            wake,
            signalled,
            stop: false,
            polls_since_check: 0,
            start_stamp_ns: 0,
            last_report_ns: 0,
            frame: 0,
        })
    }

    /// Publishes the lifecycle `state` with the last frame handled.
    pub fn report(&self, state: LifecycleState) {
        let _ = self.status.send(Status {
            stage: self.stage.code(),
            state: state.code(),
            pid: std::process::id(),
            restart: 0,
            frame: self.frame,
            stamp_ns: monotonic_ns(),
        });
    }

    /// Tells the supervisor how this restarted process began: a `kind` report whose frame is
    /// `frame` (the checkpoint's, for a warm restart), which then becomes the last frame
    /// handled.
    pub fn report_restart(&mut self, kind: RestartKind, frame: u64) {
        let _ = self.status.send(Status {
            stage: self.stage.code(),
            state: LifecycleState::Running.code(),
            pid: std::process::id(),
            restart: kind.code(),
            frame,
            stamp_ns: monotonic_ns(),
        });
        self.frame = frame;
    }

    /// Notes the frame being handled and, at most every 100 ms, publishes a heartbeat and the
    /// telemetry so far. Cheap enough for every frame (one clock read).
    pub fn tick(&mut self, frame: u64) {
        self.frame = frame;
        let now = monotonic_ns();
        if now.saturating_sub(self.last_report_ns) >= REPORT_PERIOD_NS {
            self.last_report_ns = now;
            self.report(LifecycleState::Running);
            let _ = self
                .telemetry
                .send(self.timing.telemetry(self.stage, false));
        }
    }

    /// Reads new control commands and the signal flag, and every [`SUPERVISOR_CHECK_POLLS`]
    /// calls checks that the supervisor is still the parent; true once a stop was requested
    /// (by the supervisor, a signal, or the supervisor's death).
    pub fn stop_requested(&mut self) -> bool {
        if self.stop {
            return true;
        }
        if self.signalled.load(Ordering::Relaxed) {
            self.stop = true;
            if !supervised_by(self.spec.supervisor_pid) {
                self.supervisor_died("SIGTERM");
            }
            return true;
        }
        self.polls_since_check += 1;
        if self.polls_since_check >= SUPERVISOR_CHECK_POLLS {
            self.polls_since_check = 0;
            if !supervised_by(self.spec.supervisor_pid) {
                self.stop = true;
                self.supervisor_died("parent check");
                return true;
            }
        }
        while let Ok(Some(c)) = self.control.next() {
            match c.command() {
                Ok(ControlCommand::Stop) => self.stop = true,
                Ok(ControlCommand::Start) => self.start_stamp_ns = c.start_stamp_ns,
                Ok(ControlCommand::None) => {}
                // An unknown command is refused and counted, like a NaN in a sample.
                Err(_) => self.timing.rejected_samples += 1,
            }
        }
        self.stop
    }

    /// Logged once, when the service stops because its supervisor is gone, `noticed` by the
    /// parent-death signal or the periodic parent check.
    #[cold]
    fn supervisor_died(&self, noticed: &'static str) {
        tracing::warn!(
            service = self.stage.binary(),
            supervisor = self.spec.supervisor_pid,
            frame = self.frame,
            noticed,
            "the supervisor is gone: stopping"
        );
    }

    /// Real time: when the state of the next frame is due — the plant publishes frame k's at
    /// the start stamp + k ms — counting from the last frame handled (frame 0 before any).
    /// None in lockstep or before the start.
    pub fn next_state_due_ns(&self) -> Option<u64> {
        let next = if self.timing.frames == 0 {
            0
        } else {
            self.frame + 1
        };
        (self.spec.mode == crate::spec::Mode::Realtime && self.start_stamp_ns != 0)
            .then(|| self.start_stamp_ns + next * octo_model::FRAME_PERIOD_NS)
    }

    /// Reports ready and waits for the start command. Returns the start stamp (monotonic ns,
    /// frame 0 of a real-time run), or `None` when stopped before starting.
    pub fn wait_for_start(&mut self) -> Result<Option<u64>, ServiceError> {
        self.report(LifecycleState::Ready);
        let mut last_ready = monotonic_ns();
        let mut started = None;
        self.run(|ctx| {
            if ctx.stop_requested() {
                return Flow::Stop;
            }
            if ctx.start_stamp_ns != 0 {
                started = Some(ctx.start_stamp_ns);
                return Flow::Stop;
            }
            // Repeat the ready report: the supervisor may have subscribed after the first.
            let now = monotonic_ns();
            if now - last_ready > 50_000_000 {
                last_ready = now;
                ctx.report(LifecycleState::Ready);
            }
            Flow::Idle
        })?;
        if started.is_some() {
            tracing::info!(service = self.stage.binary(), "started");
            self.report(LifecycleState::Running);
        }
        Ok(started)
    }

    /// Runs `work` in the event-driven loop of [`crate::wait::run_loop`] with the run's wait
    /// strategy.
    pub fn run(&mut self, mut work: impl FnMut(&mut Self) -> Flow) -> Result<(), ServiceError> {
        let wake = self.wake.take().ok_or(ServiceError::NestedRunLoop)?;
        let strategy = self.spec.wait;
        let result = run_loop(&wake, strategy, self, |ctx| work(ctx));
        self.wake = Some(wake);
        Ok(result?)
    }

    /// Publishes the final telemetry and the final `state`.
    pub fn finish(&mut self, state: LifecycleState) {
        let _ = self.telemetry.send(self.timing.telemetry(self.stage, true));
        self.report(state);
        tracing::info!(
            service = self.stage.binary(),
            frames = self.timing.frames,
            "finished"
        );
    }

    /// Reports failure and logs `error`.
    pub fn fail(&mut self, error: &ServiceError) {
        tracing::error!(service = self.stage.binary(), "{error}");
        self.finish(LifecycleState::Failed);
    }
}

/// `error` and its causes, `: `-separated (each cause adds what its parent does not say).
pub fn error_chain(error: &dyn std::error::Error) -> String {
    let mut text = error.to_string();
    let mut source = error.source();
    while let Some(cause) = source {
        let cause_text = cause.to_string();
        if !text.contains(&cause_text) {
            text.push_str(": ");
            text.push_str(&cause_text);
        }
        source = cause.source();
    }
    text
}

/// The standard `main` of a service: join, run `body`, map errors to a clear message on
/// stderr naming the service and an exit code.
pub fn main_of(
    stage: Stage,
    body: impl FnOnce(&mut ServiceContext) -> Result<(), ServiceError>,
) -> i32 {
    let mut ctx = match ServiceContext::join(stage) {
        Ok(c) => c,
        Err(e) => {
            eprintln!("{}: {}", stage.binary(), error_chain(&e));
            return e.exit_code();
        }
    };
    let span = tracing::info_span!("service", name = stage.binary(), run = %ctx.spec.run_id);
    let _entered = span.enter();
    match body(&mut ctx) {
        Ok(()) => 0,
        Err(e) => {
            ctx.fail(&e);
            eprintln!("{}: {}", stage.binary(), error_chain(&e));
            e.exit_code()
        }
    }
}
