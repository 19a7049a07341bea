//! The supervision loop: I/O only. Each turn it gathers an [`Observation`] (bus samples,
//! waitpid, the clock, the interrupt flag), feeds it to the [`Supervision`] policy, and carries
//! out the [`Action`]s it returns; when the policy ends the run it stops the services and
//! completes the summary or writes the failure report.

use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use octo_runtime::bus::checkpoints::CheckpointStore;
use octo_runtime::bus::{Bus, reap_dead_nodes};
use octo_runtime::clock::monotonic_ns;
use octo_runtime::spec::RunSpec;
use shared_types::messages::{ControlCommand, Stage};
use shared_types::metrics::{Detection, Incident, Scheduling, Summary};

use crate::children::Children;
use crate::discovery::LiveRun;
use crate::error::SupervisorError;
use crate::link::Link;
use crate::policy::{Action, Ending, Observation, RESTARTABLE, Supervision, restart_event};
use crate::summary;

/// How long services get to exit after the stop command before they are killed.
pub const STOP_TIMEOUT: Duration = Duration::from_secs(5);

/// The supervisor's turn period.
const TURN_PERIOD: Duration = Duration::from_millis(1);

/// Supervises the run `spec` of `binaries` until it ends; `interrupt` is polled.
pub(crate) fn supervise(
    spec: &RunSpec,
    binaries: &[(Stage, PathBuf)],
    interrupt: &AtomicBool,
    services_stderr: Option<&str>,
) -> Result<(Summary, Vec<Detection>), SupervisorError> {
    let bus = Bus::join(&spec.namespace, "octo-supervisor")?;
    LiveRun::of(spec).announce();
    // Before the services start: the stores outlive any one process of a stage.
    let incarnations = spec.brief.supervision.max_restarts + 1;
    let _stores = RESTARTABLE
        .into_iter()
        .map(|stage| CheckpointStore::create(&bus, stage, incarnations))
        .collect::<Result<Vec<_>, _>>()?;
    let mut io = Io {
        spec,
        link: Link::open(&bus)?,
        children: Children::start_all(binaries, &spec.run_dir, services_stderr)?,
        scheduling: None,
    };
    tracing::info!(run = %spec.run_id, "spawned the four services");
    let mut policy = Supervision::new(spec.brief.supervision, monotonic_ns());
    let ending = 'run: loop {
        io.link.drain()?;
        let seen = Observation {
            now_ns: monotonic_ns(),
            interrupted: interrupt.load(Ordering::Relaxed),
            reports: io.link.reports(),
            output_frames: io.link.output_frames(),
            exit: io.children.exited(),
            restart_reports: io.link.take_restart_reports(),
        };
        for action in policy.step(&seen) {
            if let Some(ending) = io.carry_out(action)? {
                break 'run ending;
            }
        }
        std::thread::sleep(TURN_PERIOD);
    };
    io.finish(ending, policy.into_incidents())
}

/// What the loop acts on. The children come first: they are dropped (killed, if still
/// running) before the supervisor's ports close.
struct Io<'a> {
    children: Children,
    link: Link,
    spec: &'a RunSpec,
    /// What the services got, read when the run started.
    scheduling: Option<Scheduling>,
}

impl Io<'_> {
    /// Carries out `action`; the run's ending when it is one.
    fn carry_out(&mut self, action: Action) -> Result<Option<Ending>, SupervisorError> {
        match action {
            Action::Start { start_ns, first } => {
                self.link.command(ControlCommand::Start, start_ns)?;
                if first {
                    tracing::info!(mode = self.spec.mode.name(), "started the run");
                    // All four are ready: their real-time setup is done.
                    let scheduling = self.children.scheduling(self.spec.sched_fifo_priority);
                    if scheduling.got_what_was_asked() {
                        tracing::info!("scheduling: {}", scheduling.describe());
                    } else {
                        tracing::warn!(
                            "SCHED_FIFO and locked memory were asked but not granted to \
                             every service (root, or CAP_SYS_NICE and CAP_IPC_LOCK, or rtprio \
                             and memlock limits are needed; the services' logs say why; \
                             --sched-other asks for nothing); running with: {}",
                            scheduling.describe()
                        );
                    }
                    self.scheduling = Some(scheduling);
                }
            }
            Action::Incident {
                stage,
                event,
                incident: i,
            } => {
                self.children.take(stage);
                tracing::warn!(service = %i.service, status = %i.detail, kind = i.kind.name(),
                    action = i.action.name(), frame = i.frame, "service failure");
                self.link.events.publish(event);
            }
            // Remove what the dead process left in shared memory: iceoryx2 sees its node dead
            // (the owner's lock is gone) and removes its ports and segments.
            Action::ReapDeadNodes => match reap_dead_nodes(&self.spec.namespace) {
                Ok(dead) => tracing::debug!(?dead, "removed the resources of dead nodes"),
                Err(e) => tracing::warn!("cannot list dead nodes: {e}"),
            },
            Action::Forget(stage) => self.link.forget(stage),
            // Monitors that attached since get the event history; dead iceoryx2 nodes that are
            // not our children (a monitor, a tool) are cleaned up after too.
            Action::Housekeep => {
                self.link.events.update_connections();
                if let Ok(dead) = reap_dead_nodes(&self.spec.namespace)
                    && !dead.is_empty()
                {
                    tracing::info!(?dead, "removed the resources of dead nodes");
                }
            }
            Action::Respawn {
                stage,
                restarts,
                frame,
            } => {
                let pid = self.children.respawn(stage, restarts)?;
                let event = restart_event(stage, frame, pid, restarts);
                self.link.events.publish(event);
                tracing::info!(service = stage.binary(), restarts, "restarted");
            }
            Action::Kill { stage, lag_frames } => {
                tracing::warn!(
                    service = stage.binary(),
                    lag = lag_frames,
                    "no output for too long: killing it"
                );
                self.children.kill(stage);
            }
            Action::End(ending) => return Ok(Some(ending)),
        }
        Ok(None)
    }

    /// Ends the run as `ending` says: stops the services, then completes the summary or
    /// writes the failure report.
    fn finish(
        mut self,
        ending: Ending,
        incidents: Vec<Incident>,
    ) -> Result<(Summary, Vec<Detection>), SupervisorError> {
        let result = match ending {
            Ending::Abandon(e) => return Err(e),
            Ending::Cancel(e) => {
                self.link.command(ControlCommand::Stop, 0)?;
                self.children.reap(STOP_TIMEOUT);
                return Err(e);
            }
            Ending::Stop(result) => result,
        };
        self.link.command(ControlCommand::Stop, 0)?;
        self.children.reap(STOP_TIMEOUT);
        self.link.drain()?;
        if let Err(e) = result {
            tracing::error!("{e}");
            summary::write_failure(self.spec, &e, &incidents);
            return Err(e);
        }
        summary::complete(
            self.spec,
            &self.link,
            &self.children,
            self.scheduling,
            incidents,
        )
    }
}
