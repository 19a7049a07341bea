//! The supervision policy: every decision the supervisor makes, as pure types and functions.
//!
//! No I/O, no clock, no iceoryx2. The supervisor's loop (module `supervise`) gathers an [`Observation`]
//! each turn (the clock as `now_ns`, the interrupt flag, what each service last reported,
//! the last frame each stage published, a child that exited) and hands it to
//! [`Supervision::step`], which updates the per-service state machine ([`ServiceState`]) and
//! answers with the [`Action`]s to carry out, in order: start, publish an incident, remove
//! dead nodes' resources, respawn, kill, end the run ([`Ending`]).
//!
//! The rules, in the order a turn applies them:
//! - Before the start: a child that exits, or a failure report, ends the run at once; when all
//!   four report ready the run starts ([`START_LEAD`] ahead); an interrupt stops it; after
//!   [`READY_TIMEOUT`] the first service not ready is named.
//! - Running: the plant reporting finished ends the run (success); a failure report from any
//!   service ends it; so does an interrupt. A child that exits is an incident: the plant's
//!   death ends the run (fail-stop); a controller, FDD or allocator is restarted after
//!   [`restart_delay`] (doubling, bounded), at most `max_restarts` times, then the supervisor
//!   gives up. A restarted service is sent the start command again. The first stage of the
//!   chain that is behind the plant and has been silent for longer than `hang_frames` ms of
//!   wall time the supervisor saw ([`HangWatch`]) is killed; its exit is an incident of kind
//!   `hung`. Silence for want of input is nobody's hang: while a stage the silent one takes
//!   input from ([`inputs_of`]) is down, the silent one's clock starts afresh.

use std::process::ExitStatus;
use std::time::Duration;

use shared_types::messages::{Event, EventKind, LifecycleState, RestartKind, Stage};
use shared_types::metrics::Incident;
use shared_types::metrics::{IncidentAction, IncidentKind};
use shared_types::scenario::SupervisionConfig;

use crate::error::SupervisorError;

mod hang;
#[cfg(test)]
mod tests;

pub use hang::{HangWatch, UNSEEN_GRACE};

/// How long services get to report ready.
pub const READY_TIMEOUT: Duration = Duration::from_secs(30);
/// How far ahead of the start command frame 0 begins, so every service has seen the command.
pub const START_LEAD: Duration = Duration::from_millis(20);
/// How often the event history is handed to new monitors and dead nodes that are not
/// children (a monitor, a tool) are cleaned up after.
pub const HOUSEKEEPING_PERIOD: Duration = Duration::from_millis(100);
/// The restart delay doubles at most this many times (the bound of the backoff).
pub const BACKOFF_DOUBLINGS_MAX: u32 = 10;

/// The stages that may hang and be restarted, in chain order (the plant is fail-stop).
pub const RESTARTABLE: [Stage; 3] = [Stage::Controller, Stage::Fdd, Stage::Allocator];

/// The restartable stages whose output `stage` waits for: the allocator joins the
/// controller's virtual input and the FDD's estimate; the controller and the FDD take the
/// plant's state only (the plant is fail-stop: while the run goes on, it runs).
pub fn inputs_of(stage: Stage) -> &'static [Stage] {
    match stage {
        Stage::Allocator => &[Stage::Controller, Stage::Fdd],
        Stage::Plant | Stage::Controller | Stage::Fdd => &[],
    }
}

/// True when every stage `stage` takes input from is running (by `state_of`): only then can
/// its silence be its own fault.
pub fn inputs_running(stage: Stage, state_of: impl Fn(Stage) -> ServiceState) -> bool {
    inputs_of(stage)
        .iter()
        .all(|s| state_of(*s) == ServiceState::Running)
}

/// What a service last reported on the status topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Report {
    /// The lifecycle state it reported.
    pub state: LifecycleState,
    /// The last frame the service handled.
    pub frame: u64,
}

/// A child process that has exited (waitpid).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Exit {
    pub stage: Stage,
    /// The dead process.
    pub pid: u32,
    pub status: ExitStatus,
}

/// What the loop saw in one turn.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Observation {
    /// The monotonic clock, ns.
    pub now_ns: u64,
    /// SIGINT or SIGTERM arrived.
    pub interrupted: bool,
    /// Each stage's last status report (by `Stage as usize`), none since its start or restart.
    pub reports: [Option<Report>; 4],
    /// The last frame each stage published (by `Stage as usize`), none yet.
    pub output_frames: [Option<u64>; 4],
    /// The first child found exited, if any.
    pub exit: Option<Exit>,
    /// Restart reports since the last turn (by `Stage as usize`): how a restarted service
    /// began, and the checkpoint's frame of a warm restart.
    pub restart_reports: [Option<(RestartKind, u64)>; 4],
}

/// Where one supervised service is.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum ServiceState {
    /// Its process is alive and has not reported ready (spawned or respawned).
    Starting,
    /// It reported ready and waits for the start command.
    Ready,
    /// It reported running.
    Running,
    /// It reported the run over (the plant, once its record is written).
    Finished,
    /// It reported a failure (the run ends).
    Failed,
    /// The supervisor killed it for hanging; its exit is awaited.
    Hung,
    /// It died; it is respawned at `due_ns`.
    Restarting { due_ns: u64 },
    /// It died once more than `max_restarts` allows (the run ends).
    GaveUp,
    /// It died and is not restarted: the plant (fail-stop), or any service before the start.
    Dead,
}

impl ServiceState {
    /// The state of a live process that last reported `report`.
    pub fn reported(report: Option<Report>) -> Self {
        match report.map(|r| r.state) {
            Some(LifecycleState::Ready) => Self::Ready,
            Some(LifecycleState::Running) => Self::Running,
            Some(LifecycleState::Finished) => Self::Finished,
            Some(LifecycleState::Failed) => Self::Failed,
            None => Self::Starting,
        }
    }

    /// True while the state follows what the process reports (alive, not being killed).
    pub fn follows_reports(self) -> bool {
        matches!(
            self,
            Self::Starting | Self::Ready | Self::Running | Self::Finished | Self::Failed
        )
    }
}

/// The incident that opened an outage, and the stage's last output frame before it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Outage {
    /// Index into [`Supervision::incidents`].
    pub incident: usize,
    pub last_frame: u64,
}

/// One supervised service.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Service {
    pub stage: Stage,
    pub state: ServiceState,
    /// Restarts so far.
    pub restarts: u32,
    /// Open until the restarted service publishes again.
    pub outage: Option<Outage>,
    /// The incident of its last restart (index into [`Supervision::incidents`]).
    pub last_restart: Option<usize>,
}

/// What a death of `stage` calls for after `restarts` restarts: the plant is fail-stop; any
/// other stage is restarted until `max_restarts`, then the supervisor gives up.
pub fn remedy_for_death(stage: Stage, restarts: u32, max_restarts: u32) -> IncidentAction {
    if stage == Stage::Plant {
        IncidentAction::FailStop
    } else if restarts >= max_restarts {
        IncidentAction::GaveUp
    } else {
        IncidentAction::Restart
    }
}

/// How the run ends, and what the loop does about the services.
#[derive(Debug)]
pub enum Ending {
    /// Before the start: return the error at once (dropping the children kills them); nothing
    /// is written.
    Abandon(SupervisorError),
    /// Interrupted before the start: stop the services, return the error; nothing is written.
    Cancel(SupervisorError),
    /// The run ended: stop the services, then complete the summary (`Ok`) or write the
    /// failure report (`Err`).
    Stop(Result<(), SupervisorError>),
}

/// What the loop carries out, in the order given.
#[derive(Debug)]
pub enum Action {
    /// Send the start command: frame 0 begins at `start_ns`. `first`: the run starts now
    /// (otherwise a restarted service needs the command again).
    Start { start_ns: u64, first: bool },
    /// `stage` died: take its exited process, publish `event`, log `incident` (already in
    /// [`Supervision::incidents`]).
    Incident {
        stage: Stage,
        event: Event,
        incident: Incident,
    },
    /// Remove what dead processes left in shared memory.
    ReapDeadNodes,
    /// Forget the dead instance's status (keep its telemetry counts).
    Forget(Stage),
    /// Hand the event history to new monitors; clean up after dead nodes that are not
    /// children.
    Housekeep,
    /// Spawn `stage` again (its `restarts`-th restart, at the plant's `frame`) and publish
    /// [`restart_event`].
    Respawn {
        stage: Stage,
        restarts: u32,
        frame: u64,
    },
    /// Kill `stage`: it is hung, `lag_frames` behind the plant.
    Kill { stage: Stage, lag_frames: u64 },
    /// The run is over.
    End(Ending),
}

/// Where the run is.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Phase {
    /// Spawned; waiting until all four report ready, until `deadline_ns`.
    Starting { deadline_ns: u64 },
    /// Started: frame 0 began at `start_ns`.
    Running {
        start_ns: u64,
        next_housekeeping_ns: u64,
        watch: HangWatch,
    },
    /// Ended: nothing more is decided.
    Over,
}

/// The wait before the restart of a service restarted `restarts` times so far:
/// `restart_backoff_ms` × 2^`restarts`, the doubling bounded at [`BACKOFF_DOUBLINGS_MAX`].
pub fn restart_delay(config: &SupervisionConfig, restarts: u32) -> Duration {
    let factor = f64::from(1u32 << restarts.min(BACKOFF_DOUBLINGS_MAX));
    // Saturating conversion: a negative or NaN backoff (refused by the scenario) is no wait.
    let delay_ns = config.restart_backoff_ms * factor * 1e6;
    Duration::from_nanos(delay_ns as u64)
}

/// The event that tells monitors `stage` was restarted (`pid`: the new process).
pub fn restart_event(stage: Stage, frame: u64, pid: u32, restarts: u32) -> Event {
    Event {
        kind: EventKind::Restart.code(),
        stage: stage as u32,
        frame,
        pid,
        count: restarts,
        ..Event::default()
    }
}

fn ns(d: Duration) -> u64 {
    u64::try_from(d.as_nanos()).unwrap_or(u64::MAX)
}

/// The first stage (in frame order) whose report has state `state`.
fn first_reporting(
    reports: &[Option<Report>; 4],
    state: LifecycleState,
) -> Option<(Stage, Report)> {
    Stage::ALL.into_iter().find_map(|s| {
        reports[s as usize]
            .filter(|r| r.state == state)
            .map(|r| (s, r))
    })
}

/// The supervision of one run: the services' state machine, the incidents, the phase.
#[derive(Debug, Clone, PartialEq)]
pub struct Supervision {
    config: SupervisionConfig,
    services: [Service; 4],
    incidents: Vec<Incident>,
    phase: Phase,
}

impl Supervision {
    /// A run whose four services were spawned at `now_ns`.
    pub fn new(config: SupervisionConfig, now_ns: u64) -> Self {
        Self {
            config,
            services: Stage::ALL.map(|stage| Service {
                stage,
                state: ServiceState::Starting,
                restarts: 0,
                outage: None,
                last_restart: None,
            }),
            incidents: Vec::new(),
            phase: Phase::Starting {
                deadline_ns: now_ns.saturating_add(ns(READY_TIMEOUT)),
            },
        }
    }

    /// The supervisor's view of `stage`.
    pub fn service(&self, stage: Stage) -> &Service {
        &self.services[stage as usize]
    }

    /// Every incident so far, in order.
    pub fn incidents(&self) -> &[Incident] {
        &self.incidents
    }

    /// Where the run is.
    pub fn phase(&self) -> &Phase {
        &self.phase
    }

    /// Every incident, in order, for the summary or the failure report.
    pub fn into_incidents(self) -> Vec<Incident> {
        self.incidents
    }

    /// One turn: what to do about `seen`.
    pub fn step(&mut self, seen: &Observation) -> Vec<Action> {
        for service in &mut self.services {
            if service.state.follows_reports() {
                service.state = ServiceState::reported(seen.reports[service.stage as usize]);
            }
        }
        match self.phase {
            Phase::Starting { deadline_ns } => self.await_ready(seen, deadline_ns),
            Phase::Running { .. } => self.watch(seen),
            Phase::Over => Vec::new(),
        }
    }

    fn end(&mut self, mut actions: Vec<Action>, ending: Ending) -> Vec<Action> {
        self.phase = Phase::Over;
        actions.push(Action::End(ending));
        actions
    }

    fn await_ready(&mut self, seen: &Observation, deadline_ns: u64) -> Vec<Action> {
        if let Some(exit) = seen.exit {
            self.services[exit.stage as usize].state = ServiceState::Dead;
            let error = SupervisorError::ExitedEarly {
                service: exit.stage.binary(),
                status: exit.status,
            };
            return self.end(Vec::new(), Ending::Abandon(error));
        }
        if let Some((stage, _)) = first_reporting(&seen.reports, LifecycleState::Failed) {
            let error = SupervisorError::Failed {
                service: stage.binary(),
                frame: 0,
            };
            return self.end(Vec::new(), Ending::Abandon(error));
        }
        // Every lifecycle state comes at or after ready.
        let ready = |s: &Stage| seen.reports[*s as usize].is_some();
        if Stage::ALL.iter().all(ready) {
            let start_ns = seen.now_ns.saturating_add(ns(START_LEAD));
            self.phase = Phase::Running {
                start_ns,
                next_housekeeping_ns: seen.now_ns.saturating_add(ns(HOUSEKEEPING_PERIOD)),
                watch: HangWatch::new(seen.now_ns),
            };
            return vec![Action::Start {
                start_ns,
                first: true,
            }];
        }
        if seen.interrupted {
            let error = SupervisorError::Interrupted { frame: 0 };
            return self.end(Vec::new(), Ending::Cancel(error));
        }
        if seen.now_ns >= deadline_ns {
            let late = Stage::ALL
                .into_iter()
                .find(|s| !ready(s))
                .unwrap_or(Stage::Plant);
            let error = SupervisorError::NotReady {
                service: late.binary(),
                seconds: READY_TIMEOUT.as_secs(),
            };
            return self.end(Vec::new(), Ending::Abandon(error));
        }
        Vec::new()
    }

    fn watch(&mut self, seen: &Observation) -> Vec<Action> {
        let now_ns = seen.now_ns;
        let plant_frame = seen.output_frames[Stage::Plant as usize].unwrap_or(0);
        let mut reports = seen.reports;
        if reports[Stage::Plant as usize].is_some_and(|r| r.state == LifecycleState::Finished) {
            return self.end(Vec::new(), Ending::Stop(Ok(())));
        }
        if let Some((stage, report)) = first_reporting(&reports, LifecycleState::Failed) {
            let error = SupervisorError::Failed {
                service: stage.binary(),
                frame: report.frame,
            };
            return self.end(Vec::new(), Ending::Stop(Err(error)));
        }
        if seen.interrupted {
            let error = SupervisorError::Interrupted { frame: plant_frame };
            return self.end(Vec::new(), Ending::Stop(Err(error)));
        }
        let mut actions = Vec::new();
        // A death; the link forgets the dead instance's report, so does this turn.
        if let Some(exit) = seen.exit {
            reports[exit.stage as usize] = None;
            let last_frame = seen.output_frames[exit.stage as usize].unwrap_or(0);
            if let Some(error) = self.on_death(exit, plant_frame, last_frame, now_ns, &mut actions)
            {
                return self.end(actions, Ending::Stop(Err(error)));
            }
        }
        let Phase::Running {
            start_ns,
            next_housekeeping_ns,
            watch,
        } = &mut self.phase
        else {
            return actions;
        };
        if now_ns >= *next_housekeeping_ns {
            *next_housekeeping_ns = now_ns.saturating_add(ns(HOUSEKEEPING_PERIOD));
            actions.push(Action::Housekeep);
        }
        // Restarts that are due; a respawned stage's silence starts afresh.
        for service in &mut self.services {
            if let ServiceState::Restarting { due_ns } = service.state
                && now_ns >= due_ns
            {
                service.state = ServiceState::Starting;
                service.restarts += 1;
                watch.restarted(service.stage, now_ns);
                actions.push(Action::Respawn {
                    stage: service.stage,
                    restarts: service.restarts,
                    frame: plant_frame,
                });
            }
        }
        // A restarted service needs the start command again.
        if reports
            .iter()
            .flatten()
            .any(|r| r.state == LifecycleState::Ready)
        {
            actions.push(Action::Start {
                start_ns: *start_ns,
                first: false,
            });
        }
        // A restarted service says how it began: the incident of its restart records it.
        for service in &self.services {
            let (Some((kind, frame)), Some(i)) = (
                seen.restart_reports[service.stage as usize],
                service.last_restart,
            ) else {
                continue;
            };
            let incident = &mut self.incidents[i];
            if incident.restart.is_none() {
                incident.restart = Some(kind);
                incident.checkpoint_frame = (kind == RestartKind::Warm).then_some(frame);
            }
        }
        // Outages end with the first output after a restart.
        for service in &mut self.services {
            let stage = service.stage as usize;
            if let Some(outage) = service.outage
                && reports[stage].is_some_and(|r| r.state == LifecycleState::Running)
                && let Some(frame) = seen.output_frames[stage].filter(|f| *f > outage.last_frame)
            {
                self.incidents[outage.incident].outage_frames = Some(frame - outage.last_frame);
                service.outage = None;
            }
        }
        // Hangs: the earliest running stage of the chain that is behind the plant and silent
        // for too long, one per turn. A stage whose input comes from a stage that is down
        // (dead, restarting, being killed) is silent for want of input: its silence starts
        // afresh until every stage it listens to runs again.
        watch.look(now_ns, &seen.output_frames);
        for stage in RESTARTABLE {
            if !inputs_running(stage, |s| self.services[s as usize].state) {
                watch.restarted(stage, now_ns);
            }
        }
        let limit_ns = self.config.hang_frames.saturating_mul(1_000_000);
        let hung = RESTARTABLE.into_iter().find(|s| {
            self.services[*s as usize].state == ServiceState::Running
                && watch.is_hung(*s, now_ns, &seen.output_frames, limit_ns)
        });
        if let Some(stage) = hung {
            self.services[stage as usize].state = ServiceState::Hung;
            let lag_frames =
                plant_frame.saturating_sub(seen.output_frames[stage as usize].unwrap_or(0));
            actions.push(Action::Kill { stage, lag_frames });
        }
        actions
    }

    /// Records the death of `exit.stage` (whose last output was `last_frame`) as an incident
    /// and decides about the service; returns why the run ends, if it does.
    fn on_death(
        &mut self,
        exit: Exit,
        plant_frame: u64,
        last_frame: u64,
        now_ns: u64,
        actions: &mut Vec<Action>,
    ) -> Option<SupervisorError> {
        let service = &mut self.services[exit.stage as usize];
        let kind = if service.state == ServiceState::Hung {
            IncidentKind::Hung
        } else if exit.status.code().is_none() {
            IncidentKind::Killed
        } else {
            IncidentKind::Exited
        };
        let remedy = remedy_for_death(exit.stage, service.restarts, self.config.max_restarts);
        let incident = Incident {
            t_s: plant_frame as f64 * octo_model::FRAME_PERIOD_S,
            frame: plant_frame,
            service: exit.stage.binary().to_string(),
            kind,
            detail: exit.status.to_string(),
            action: remedy,
            outage_frames: None,
            restart: None,
            checkpoint_frame: None,
        };
        let event = Event {
            kind: EventKind::Incident.code(),
            stage: exit.stage.code(),
            frame: plant_frame,
            code: remedy.code(),
            pid: exit.pid,
            count: service.restarts,
            ..Event::default()
        }
        .with_text(&format!("{}: {}", kind.name(), exit.status));
        self.incidents.push(incident.clone());
        actions.push(Action::Incident {
            stage: exit.stage,
            event,
            incident,
        });
        actions.push(Action::ReapDeadNodes);
        actions.push(Action::Forget(exit.stage));
        match remedy {
            IncidentAction::FailStop => {
                service.state = ServiceState::Dead;
                Some(SupervisorError::PlantDied {
                    service: exit.stage.binary(),
                    status: exit.status,
                    frame: plant_frame,
                })
            }
            IncidentAction::GaveUp => {
                service.state = ServiceState::GaveUp;
                Some(SupervisorError::GaveUp {
                    service: exit.stage.binary(),
                    restarts: service.restarts,
                    frame: plant_frame,
                })
            }
            IncidentAction::Restart => {
                let delay = restart_delay(&self.config, service.restarts);
                service.state = ServiceState::Restarting {
                    due_ns: now_ns.saturating_add(ns(delay)),
                };
                service.outage = Some(Outage {
                    incident: self.incidents.len() - 1,
                    last_frame,
                });
                service.last_restart = Some(self.incidents.len() - 1);
                None
            }
        }
    }
}
