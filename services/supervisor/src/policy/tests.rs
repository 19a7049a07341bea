//! The policy driven by hand: observations with fake times, the actions checked one by one.

use std::os::unix::process::ExitStatusExt;
use std::process::ExitStatus;

use super::*;
use shared_types::messages::RestartKind;

/// An arbitrary, non-zero origin of the fake clock.
const T0_NS: u64 = 5_000_000_000;
const MS: u64 = 1_000_000;

fn config() -> SupervisionConfig {
    SupervisionConfig {
        max_restarts: 3,
        restart_backoff_ms: 20.0,
        hang_frames: 250,
        warm_restart: true,
    }
}

fn sigkill() -> ExitStatus {
    ExitStatus::from_raw(libc::SIGKILL)
}

fn exit_code(code: i32) -> ExitStatus {
    ExitStatus::from_raw(code << 8)
}

/// The loop, faked: holds what the services reported and published, and applies to them what
/// the real loop's actions do (a forgotten status is gone, a taken child is no longer seen).
struct Bench {
    policy: Supervision,
    seen: Observation,
}

impl Bench {
    /// Four services spawned at `T0_NS`, nothing reported yet.
    fn spawned(config: SupervisionConfig) -> Self {
        Self {
            policy: Supervision::new(config, T0_NS),
            seen: Observation {
                now_ns: T0_NS,
                interrupted: false,
                reports: [None; 4],
                output_frames: [None; 4],
                exit: None,
                restart_reports: [None; 4],
            },
        }
    }

    /// Started at `T0_NS` (all four ready), then all four running at frame 0 at 1 ms.
    fn running(config: SupervisionConfig) -> Self {
        let mut b = Self::spawned(config);
        for stage in Stage::ALL {
            b.report(stage, LifecycleState::Ready);
        }
        let actions = b.step_at_ns(T0_NS);
        assert!(matches!(actions[..], [Action::Start { first: true, .. }]));
        for stage in Stage::ALL {
            b.report(stage, LifecycleState::Running);
            b.seen.output_frames[stage as usize] = Some(0);
        }
        assert!(b.step_at_ms(1).is_empty());
        b
    }

    fn report(&mut self, stage: Stage, state: LifecycleState) {
        self.report_at_frame(stage, state, 0);
    }

    fn report_at_frame(&mut self, stage: Stage, state: LifecycleState, frame: u64) {
        self.seen.reports[stage as usize] = Some(Report { state, frame });
    }

    fn publish(&mut self, stage: Stage, frame: u64) {
        self.seen.output_frames[stage as usize] = Some(frame);
    }

    fn die(&mut self, stage: Stage, status: ExitStatus) {
        self.seen.exit = Some(Exit {
            stage,
            pid: 100 + stage as u32,
            status,
        });
    }

    fn state(&self, stage: Stage) -> ServiceState {
        self.policy.service(stage).state
    }

    fn step_at_ms(&mut self, t_ms: u64) -> Vec<Action> {
        self.step_at_ns(T0_NS + t_ms * MS)
    }

    fn step_at_ns(&mut self, now_ns: u64) -> Vec<Action> {
        self.seen.now_ns = now_ns;
        let actions = self.policy.step(&self.seen);
        for action in &actions {
            match action {
                Action::Incident { .. } => self.seen.exit = None,
                Action::Forget(stage) => self.seen.reports[*stage as usize] = None,
                _ => {}
            }
        }
        actions
    }

    /// Turns every ms from `from_ms` to `to_ms` (inclusive); at each, the stages in `live`
    /// publish the frame numbered like the turn's ms. Stops at the first turn with an action
    /// other than housekeeping: that turn's time and actions.
    fn turns(&mut self, from_ms: u64, to_ms: u64, live: &[Stage]) -> Option<(u64, Vec<Action>)> {
        for t_ms in from_ms..=to_ms {
            for stage in live {
                self.publish(*stage, t_ms);
            }
            let actions = self.step_at_ms(t_ms);
            if actions.iter().any(|a| !matches!(a, Action::Housekeep)) {
                return Some((t_ms, actions));
            }
        }
        None
    }
}

fn ending(actions: &[Action]) -> &Ending {
    match actions.last() {
        Some(Action::End(e)) => e,
        other => panic!("the run did not end: {other:?}"),
    }
}

fn respawns(actions: &[Action]) -> Vec<(Stage, u32, u64)> {
    actions
        .iter()
        .filter_map(|a| match a {
            Action::Respawn {
                stage,
                restarts,
                frame,
            } => Some((*stage, *restarts, *frame)),
            _ => None,
        })
        .collect()
}

fn incident_of(actions: &[Action]) -> (Stage, Event, Incident) {
    match actions.first() {
        Some(Action::Incident {
            stage,
            event,
            incident,
        }) => (*stage, *event, incident.clone()),
        other => panic!("no incident first: {other:?}"),
    }
}

// --- Backoff and the give-up point, as functions ---

/// Proves the restart delay is the configured backoff, doubled once per restart so far.
#[test]
fn the_restart_delay_doubles_with_each_restart() {
    let c = config();
    let delays_ms: Vec<u128> = (0..5).map(|n| restart_delay(&c, n).as_millis()).collect();
    assert_eq!(delays_ms, [20, 40, 80, 160, 320]);
}

/// Proves the doubling is bounded: after ten doublings (1024 × the backoff) the delay stays
/// there, however many restarts, without overflowing.
#[test]
fn the_restart_delay_stops_doubling_after_ten_doublings() {
    let c = config();
    let bound = Duration::from_millis(20 * 1024);
    assert_eq!(restart_delay(&c, BACKOFF_DOUBLINGS_MAX - 1), bound / 2);
    assert_eq!(restart_delay(&c, BACKOFF_DOUBLINGS_MAX), bound);
    assert_eq!(restart_delay(&c, BACKOFF_DOUBLINGS_MAX + 1), bound);
    assert_eq!(restart_delay(&c, u32::MAX), bound);
}

/// Proves a zero backoff means an immediate restart, and a fractional one is kept to the ns.
#[test]
fn a_zero_backoff_restarts_at_once_and_a_fractional_one_is_exact() {
    let mut c = config();
    c.restart_backoff_ms = 0.0;
    assert_eq!(restart_delay(&c, 3), Duration::ZERO);
    c.restart_backoff_ms = 0.5;
    assert_eq!(restart_delay(&c, 1), Duration::from_micros(1000));
}

/// Proves the remedy for a death: the plant is always fail-stop, another stage is restarted
/// while it has had fewer than `max_restarts` restarts, then given up on.
#[test]
fn the_remedy_is_fail_stop_for_the_plant_and_restart_until_the_limit_for_the_others() {
    assert_eq!(
        remedy_for_death(Stage::Plant, 0, 3),
        IncidentAction::FailStop
    );
    for stage in RESTARTABLE {
        assert_eq!(remedy_for_death(stage, 0, 3), IncidentAction::Restart);
        assert_eq!(remedy_for_death(stage, 2, 3), IncidentAction::Restart);
        assert_eq!(remedy_for_death(stage, 3, 3), IncidentAction::GaveUp);
        assert_eq!(remedy_for_death(stage, 0, 0), IncidentAction::GaveUp);
    }
    let names: Vec<_> = [
        IncidentAction::Restart,
        IncidentAction::GaveUp,
        IncidentAction::FailStop,
    ]
    .map(|r| (r.name(), r.code()))
    .into();
    assert_eq!(
        names,
        [
            ("restarted", IncidentAction::Restart.code()),
            ("gave-up", IncidentAction::GaveUp.code()),
            ("fail-stop", IncidentAction::FailStop.code())
        ]
    );
}

// --- Before the start ---

/// Proves the services start out `Starting` and follow their reports to `Ready`, and that
/// nothing is decided while any of the four is not ready.
#[test]
fn spawned_services_are_starting_until_they_report_ready() {
    let mut b = Bench::spawned(config());
    assert!(b.step_at_ms(1).is_empty());
    assert!(
        Stage::ALL
            .iter()
            .all(|s| b.state(*s) == ServiceState::Starting)
    );
    for stage in [Stage::Plant, Stage::Controller, Stage::Fdd] {
        b.report(stage, LifecycleState::Ready);
    }
    assert!(b.step_at_ms(2).is_empty(), "three of four ready: no start");
    assert_eq!(b.state(Stage::Fdd), ServiceState::Ready);
    assert_eq!(b.state(Stage::Allocator), ServiceState::Starting);
    assert!(matches!(b.policy.phase(), Phase::Starting { .. }));
}

/// Proves the run starts when all four report ready: one start command, frame 0 20 ms after
/// the turn that saw them ready, and the phase becomes `Running`.
#[test]
fn the_run_starts_when_all_four_report_ready_with_frame_zero_twenty_ms_ahead() {
    let mut b = Bench::spawned(config());
    for stage in Stage::ALL {
        b.report(stage, LifecycleState::Ready);
    }
    let actions = b.step_at_ms(7);
    let expected_ns = T0_NS + 27 * MS;
    assert!(
        matches!(actions[..], [Action::Start { start_ns, first: true }] if start_ns == expected_ns),
        "{actions:?}"
    );
    assert!(
        matches!(b.policy.phase(), Phase::Running { start_ns, .. } if *start_ns == expected_ns)
    );
}

/// Proves a child that exits before the start abandons the run at once (nothing stopped,
/// nothing written), naming it with its exit status, and the service is `Dead`.
#[test]
fn a_child_that_exits_before_the_start_abandons_the_run() {
    let mut b = Bench::spawned(config());
    b.report(Stage::Plant, LifecycleState::Ready);
    b.die(Stage::Fdd, exit_code(2));
    let actions = b.step_at_ms(3);
    assert_eq!(actions.len(), 1);
    match ending(&actions) {
        Ending::Abandon(SupervisorError::ExitedEarly { service, status }) => {
            assert_eq!(*service, "octo-fdd");
            assert_eq!(status.code(), Some(2));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(b.state(Stage::Fdd), ServiceState::Dead);
    assert_eq!(*b.policy.phase(), Phase::Over);
}

/// Proves a failure report before the start abandons the run at frame 0, naming the first
/// failed service in frame order, even when all the others are ready.
#[test]
fn a_failure_report_before_the_start_abandons_the_run_at_frame_zero() {
    let mut b = Bench::spawned(config());
    for stage in Stage::ALL {
        b.report(stage, LifecycleState::Ready);
    }
    b.report_at_frame(Stage::Allocator, LifecycleState::Failed, 9);
    b.report_at_frame(Stage::Controller, LifecycleState::Failed, 9);
    let actions = b.step_at_ms(1);
    assert!(matches!(
        ending(&actions),
        Ending::Abandon(SupervisorError::Failed {
            service: "octo-controller",
            frame: 0
        })
    ));
    assert_eq!(b.state(Stage::Controller), ServiceState::Failed);
}

/// Proves an interrupt before the start cancels the run (the services are stopped, nothing is
/// written) with frame 0.
#[test]
fn an_interrupt_before_the_start_cancels_the_run_at_frame_zero() {
    let mut b = Bench::spawned(config());
    b.report(Stage::Plant, LifecycleState::Ready);
    b.seen.interrupted = true;
    let actions = b.step_at_ms(1);
    assert!(matches!(
        ending(&actions),
        Ending::Cancel(SupervisorError::Interrupted { frame: 0 })
    ));
}

/// Proves services not all ready by the ready timeout abandon the run, naming the first one
/// (in frame order) that is not ready; one ns earlier nothing happens.
#[test]
fn services_not_ready_in_time_abandon_the_run_naming_the_first_late_one() {
    let mut b = Bench::spawned(config());
    for stage in [Stage::Plant, Stage::Controller, Stage::Allocator] {
        b.report(stage, LifecycleState::Ready);
    }
    let deadline_ns = T0_NS + ns(READY_TIMEOUT);
    assert!(b.step_at_ns(deadline_ns - 1).is_empty());
    let actions = b.step_at_ns(deadline_ns);
    assert!(
        matches!(
            ending(&actions),
            Ending::Abandon(SupervisorError::NotReady {
                service: "octo-fdd",
                seconds: 30
            })
        ),
        "{actions:?}"
    );
}

// --- Running: reports, interrupt, precedence ---

/// Proves the services follow their reports to `Running` after the start, and that a
/// restarted service that reports ready is sent the start command again (same frame 0), not
/// as a new start.
#[test]
fn running_services_follow_reports_and_a_ready_one_is_sent_the_start_again() {
    let mut b = Bench::running(config());
    assert!(
        Stage::ALL
            .iter()
            .all(|s| b.state(*s) == ServiceState::Running)
    );
    let Phase::Running { start_ns, .. } = *b.policy.phase() else {
        panic!("not running");
    };
    b.report(Stage::Allocator, LifecycleState::Ready);
    let actions = b.step_at_ms(2);
    assert_eq!(b.state(Stage::Allocator), ServiceState::Ready);
    assert!(
        matches!(actions[..], [Action::Start { start_ns: s, first: false }] if s == start_ns),
        "{actions:?}"
    );
}

/// Proves the plant reporting finished ends the run successfully and the plant is `Finished`.
#[test]
fn a_plant_that_reports_finished_ends_the_run_successfully() {
    let mut b = Bench::running(config());
    b.report(Stage::Plant, LifecycleState::Finished);
    let actions = b.step_at_ms(2);
    assert!(matches!(actions[..], [Action::End(Ending::Stop(Ok(())))]));
    assert_eq!(b.state(Stage::Plant), ServiceState::Finished);
    assert!(
        b.step_at_ms(3).is_empty(),
        "nothing is decided after the end"
    );
}

/// Proves a failure report while running ends the run (stopped, reported) naming the first
/// failed service in frame order, at the frame it reported.
#[test]
fn a_failure_report_while_running_ends_the_run_at_the_reported_frame() {
    let mut b = Bench::running(config());
    b.report_at_frame(Stage::Allocator, LifecycleState::Failed, 77);
    b.report_at_frame(Stage::Fdd, LifecycleState::Failed, 55);
    let actions = b.step_at_ms(2);
    assert!(
        matches!(
            ending(&actions),
            Ending::Stop(Err(SupervisorError::Failed {
                service: "octo-fdd",
                frame: 55
            }))
        ),
        "{actions:?}"
    );
}

/// Proves a failure report that arrives after its process's death was seen (and a restart
/// scheduled) still ends the run as a failure, rather than being restarted away.
#[test]
fn a_failure_report_arriving_after_the_death_still_ends_the_run() {
    let mut b = Bench::running(config());
    b.die(Stage::Controller, exit_code(1));
    let actions = b.step_at_ms(2);
    assert!(matches!(
        b.state(Stage::Controller),
        ServiceState::Restarting { .. }
    ));
    assert_eq!(incident_of(&actions).2.kind, IncidentKind::Exited);
    b.report_at_frame(Stage::Controller, LifecycleState::Failed, 3);
    let actions = b.step_at_ms(3);
    assert!(matches!(
        ending(&actions),
        Ending::Stop(Err(SupervisorError::Failed {
            service: "octo-controller",
            frame: 3
        }))
    ));
}

/// Proves an interrupt while running stops the run at the plant's last published frame.
#[test]
fn an_interrupt_while_running_stops_the_run_at_the_plants_frame() {
    let mut b = Bench::running(config());
    b.publish(Stage::Plant, 1234);
    b.seen.interrupted = true;
    let actions = b.step_at_ms(2);
    assert!(matches!(
        actions[..],
        [Action::End(Ending::Stop(Err(
            SupervisorError::Interrupted { frame: 1234 }
        )))]
    ));
}

/// Proves the order of a turn: the plant's finish, then failure reports, then an interrupt
/// come before a death seen in the same turn (which is then not an incident).
#[test]
fn finish_failure_and_interrupt_take_precedence_over_a_death_in_the_same_turn() {
    let mut b = Bench::running(config());
    b.die(Stage::Controller, sigkill());
    b.seen.interrupted = true;
    b.report_at_frame(Stage::Fdd, LifecycleState::Failed, 5);
    b.report(Stage::Plant, LifecycleState::Finished);
    let actions = b.step_at_ms(2);
    assert!(matches!(actions[..], [Action::End(Ending::Stop(Ok(())))]));

    let mut b = Bench::running(config());
    b.die(Stage::Controller, sigkill());
    b.seen.interrupted = true;
    b.report_at_frame(Stage::Fdd, LifecycleState::Failed, 5);
    let actions = b.step_at_ms(2);
    assert!(matches!(
        actions[..],
        [Action::End(Ending::Stop(Err(
            SupervisorError::Failed { .. }
        )))]
    ));

    let mut b = Bench::running(config());
    b.die(Stage::Controller, sigkill());
    b.seen.interrupted = true;
    let actions = b.step_at_ms(2);
    assert!(matches!(
        actions[..],
        [Action::End(Ending::Stop(Err(
            SupervisorError::Interrupted { .. }
        )))]
    ));
    assert!(b.policy.incidents().is_empty());
}

/// Proves housekeeping (event history for monitors, dead nodes of others) comes once every
/// 100 ms of the clock, not every turn.
#[test]
fn housekeeping_comes_every_hundred_ms() {
    let mut b = Bench::running(config());
    let turns: Vec<u64> = (2..=350)
        .filter(|t| {
            b.step_at_ms(*t)
                .iter()
                .any(|a| matches!(a, Action::Housekeep))
        })
        .collect();
    assert_eq!(turns, [100, 200, 300]);
}

// --- Deaths, restarts, give-up, fail-stop ---

/// Proves a killed controller is an incident (kind `killed`, action `restarted`, at the
/// plant's frame and time, its status as detail), published with the dead pid and the restart
/// count, followed by removing dead nodes and forgetting its status; it is `Restarting`.
#[test]
fn a_killed_stage_is_an_incident_and_is_scheduled_for_restart() {
    let mut b = Bench::running(config());
    b.publish(Stage::Plant, 2500);
    b.publish(Stage::Controller, 2497);
    b.die(Stage::Controller, sigkill());
    let actions = b.step_at_ms(10);
    let (stage, event, incident) = incident_of(&actions);
    assert_eq!(stage, Stage::Controller);
    assert!(matches!(
        actions[1..],
        [Action::ReapDeadNodes, Action::Forget(Stage::Controller)]
    ));
    assert_eq!(
        incident,
        Incident {
            t_s: 2.5,
            frame: 2500,
            service: "octo-controller".to_string(),
            kind: IncidentKind::Killed,
            detail: "signal: 9 (SIGKILL)".to_string(),
            action: IncidentAction::Restart,
            outage_frames: None,
            restart: None,
            checkpoint_frame: None,
        }
    );
    assert_eq!(event.kind, EventKind::Incident.code());
    assert_eq!(event.stage, Stage::Controller as u32);
    assert_eq!(event.frame, 2500);
    assert_eq!(event.code, IncidentAction::Restart.code());
    assert_eq!(event.pid, 101);
    assert_eq!(event.count, 0);
    assert_eq!(event.text(), "killed: signal: 9 (SIGKILL)");
    assert_eq!(
        b.state(Stage::Controller),
        ServiceState::Restarting {
            due_ns: T0_NS + 30 * MS
        }
    );
    assert_eq!(b.policy.incidents(), [incident]);
    let outage = b.policy.service(Stage::Controller).outage;
    assert_eq!(
        outage,
        Some(Outage {
            incident: 0,
            last_frame: 2497
        })
    );
}

/// Proves a dead stage's last report is forgotten within the turn that saw the death: a
/// stage that dies while ready is not sent the start command for that report.
#[test]
fn a_dead_stages_report_is_forgotten_in_the_turn_of_its_death() {
    let mut b = Bench::running(config());
    b.report(Stage::Controller, LifecycleState::Ready);
    b.die(Stage::Controller, sigkill());
    let actions = b.step_at_ms(2);
    assert!(
        matches!(
            actions[..],
            [
                Action::Incident { .. },
                Action::ReapDeadNodes,
                Action::Forget(Stage::Controller)
            ]
        ),
        "{actions:?}"
    );
}

/// Proves a service that ends by itself (an exit code) is an incident of kind `exited`.
#[test]
fn a_stage_that_exits_by_itself_is_an_incident_of_kind_exited() {
    let mut b = Bench::running(config());
    b.die(Stage::Allocator, exit_code(3));
    let (_, event, incident) = incident_of(&b.step_at_ms(2));
    assert_eq!(incident.kind, IncidentKind::Exited);
    assert_eq!(incident.detail, "exit status: 3");
    assert_eq!(event.text(), "exited: exit status: 3");
}

/// Proves the respawn comes when the backoff has passed, not a ns before, with the restart
/// count and the plant's frame; the service is `Starting` again.
#[test]
fn a_dead_stage_is_respawned_when_its_backoff_has_passed() {
    let mut b = Bench::running(config());
    b.die(Stage::Fdd, sigkill());
    b.step_at_ms(10);
    b.publish(Stage::Plant, 42);
    assert!(respawns(&b.step_at_ns(T0_NS + 30 * MS - 1)).is_empty());
    assert_eq!(
        respawns(&b.step_at_ms(30)),
        [(Stage::Fdd, 1, 42)],
        "restart 1 at the plant's frame"
    );
    assert_eq!(b.state(Stage::Fdd), ServiceState::Starting);
    assert_eq!(b.policy.service(Stage::Fdd).restarts, 1);
    assert!(respawns(&b.step_at_ms(31)).is_empty(), "respawned once");
}

/// Proves a respawned service follows its reports again (`Starting` → `Ready` → `Running`).
#[test]
fn a_respawned_stage_follows_its_reports_again() {
    let mut b = Bench::running(config());
    b.die(Stage::Fdd, sigkill());
    b.step_at_ms(10);
    b.step_at_ms(30);
    b.report(Stage::Fdd, LifecycleState::Ready);
    b.step_at_ms(31);
    assert_eq!(b.state(Stage::Fdd), ServiceState::Ready);
    b.report(Stage::Fdd, LifecycleState::Running);
    b.step_at_ms(32);
    assert_eq!(b.state(Stage::Fdd), ServiceState::Running);
}

/// Proves each further death of the same service waits twice as long before the respawn:
/// 20, 40, then 80 ms after the death is seen.
#[test]
fn successive_deaths_of_one_stage_wait_twice_as_long_each_time() {
    let mut b = Bench::running(config());
    let mut waits_ms = Vec::new();
    let mut t_ms = 10;
    for _ in 0..3 {
        b.die(Stage::Controller, sigkill());
        b.step_at_ms(t_ms);
        let died_ms = t_ms;
        t_ms = (died_ms + 1..died_ms + 1000)
            .find(|t| !respawns(&b.step_at_ms(*t)).is_empty())
            .expect("never respawned");
        waits_ms.push(t_ms - died_ms);
        b.report(Stage::Controller, LifecycleState::Running);
        t_ms += 5;
        b.step_at_ms(t_ms);
    }
    assert_eq!(waits_ms, [20, 40, 80]);
}

/// Proves a service is restarted `max_restarts` times and its next death gives up: the run
/// ends naming it and its restarts, the incident says `gave-up` (event code `IncidentAction::GaveUp.code()`,
/// count 3), and the service is `GaveUp`.
#[test]
fn the_death_after_max_restarts_gives_up_and_ends_the_run() {
    let mut b = Bench::running(config());
    let mut t_ms = 10;
    for n in 1..=3 {
        b.die(Stage::Allocator, sigkill());
        b.step_at_ms(t_ms);
        t_ms += 1000;
        assert_eq!(respawns(&b.step_at_ms(t_ms)), [(Stage::Allocator, n, 0)]);
        t_ms += 10;
    }
    b.publish(Stage::Plant, 3100);
    b.die(Stage::Allocator, sigkill());
    let actions = b.step_at_ms(t_ms);
    let (_, event, incident) = incident_of(&actions);
    assert_eq!(incident.action, IncidentAction::GaveUp);
    assert_eq!(
        (event.code, event.count),
        (IncidentAction::GaveUp.code(), 3)
    );
    assert!(matches!(
        actions[1..],
        [
            Action::ReapDeadNodes,
            Action::Forget(Stage::Allocator),
            Action::End(Ending::Stop(Err(SupervisorError::GaveUp {
                service: "octo-allocator",
                restarts: 3,
                frame: 3100
            })))
        ]
    ));
    assert_eq!(b.state(Stage::Allocator), ServiceState::GaveUp);
    assert_eq!(b.policy.incidents().len(), 4);
}

/// Proves with `max_restarts = 0` the first death gives up.
#[test]
fn with_no_restarts_allowed_the_first_death_gives_up() {
    let mut b = Bench::running(SupervisionConfig {
        max_restarts: 0,
        ..config()
    });
    b.die(Stage::Controller, sigkill());
    let actions = b.step_at_ms(2);
    assert!(matches!(
        ending(&actions),
        Ending::Stop(Err(SupervisorError::GaveUp { restarts: 0, .. }))
    ));
}

/// Proves restart counts are per service: the FDD's restarts do not bring the controller
/// closer to giving up.
#[test]
fn restart_counts_are_kept_per_stage() {
    let mut b = Bench::running(SupervisionConfig {
        max_restarts: 1,
        ..config()
    });
    b.die(Stage::Fdd, sigkill());
    b.step_at_ms(2);
    b.step_at_ms(100);
    b.die(Stage::Controller, sigkill());
    let actions = b.step_at_ms(200);
    assert_eq!(incident_of(&actions).2.action, IncidentAction::Restart);
    assert!(!matches!(actions.last(), Some(Action::End(_))));
}

/// Proves the plant's death is fail-stop even with restarts left: an incident with action
/// `fail-stop` (event code `IncidentAction::FailStop.code()`), then the run ends naming the plant, its status
/// and the frame; the plant is `Dead` and never respawned.
#[test]
fn the_plants_death_is_fail_stop_and_ends_the_run() {
    let mut b = Bench::running(config());
    b.publish(Stage::Plant, 800);
    b.die(Stage::Plant, sigkill());
    let actions = b.step_at_ms(2);
    let (stage, event, incident) = incident_of(&actions);
    assert_eq!(stage, Stage::Plant);
    assert_eq!(incident.action, IncidentAction::FailStop);
    assert_eq!(event.code, IncidentAction::FailStop.code());
    assert!(matches!(
        actions[1..],
        [
            Action::ReapDeadNodes,
            Action::Forget(Stage::Plant),
            Action::End(_)
        ]
    ));
    match ending(&actions) {
        Ending::Stop(Err(SupervisorError::PlantDied {
            service,
            status,
            frame,
        })) => {
            assert_eq!((*service, *frame), ("octo-plant", 800));
            assert_eq!(status.signal(), Some(libc::SIGKILL));
        }
        other => panic!("{other:?}"),
    }
    assert_eq!(b.state(Stage::Plant), ServiceState::Dead);
    assert!(b.step_at_ms(10_000).is_empty(), "never respawned");
}

/// Proves the outage of a restarted service ends with its first output after the restart,
/// and only once it reports running: `outage_frames` is the frames between its last output
/// before the death and that one.
#[test]
fn the_outage_closes_with_the_first_output_after_the_restart() {
    let mut b = Bench::running(config());
    b.publish(Stage::Controller, 1000);
    b.die(Stage::Controller, sigkill());
    b.step_at_ms(2);
    b.step_at_ms(22);
    b.report(Stage::Controller, LifecycleState::Ready);
    b.publish(Stage::Controller, 1040);
    b.step_at_ms(23);
    assert_eq!(
        b.policy.incidents()[0].outage_frames,
        None,
        "not running yet"
    );
    b.report(Stage::Controller, LifecycleState::Running);
    b.publish(Stage::Controller, 1000);
    b.step_at_ms(24);
    assert_eq!(b.policy.incidents()[0].outage_frames, None, "no new output");
    b.publish(Stage::Controller, 1048);
    b.step_at_ms(25);
    assert_eq!(b.policy.incidents()[0].outage_frames, Some(48));
    assert_eq!(b.policy.service(Stage::Controller).outage, None);
    b.publish(Stage::Controller, 1100);
    b.step_at_ms(26);
    assert_eq!(
        b.policy.incidents()[0].outage_frames,
        Some(48),
        "closed once"
    );
}

/// Proves a restarted service's report of how it began lands in its restart's incident
/// (warm with the checkpoint's frame; cold without one), once: a later report changes nothing,
/// and a report from a service that was never restarted is ignored.
#[test]
fn the_restart_report_records_warm_or_cold_in_the_incident() {
    let mut b = Bench::running(config());
    b.seen.restart_reports[Stage::Fdd as usize] = Some((RestartKind::Warm, 5));
    b.step_at_ms(1);
    b.seen.restart_reports = [None; 4];
    b.publish(Stage::Controller, 1000);
    b.die(Stage::Controller, sigkill());
    b.step_at_ms(2);
    b.step_at_ms(22);
    b.report(Stage::Controller, LifecycleState::Ready);
    b.seen.restart_reports[Stage::Controller as usize] = Some((RestartKind::Warm, 999));
    b.step_at_ms(23);
    b.seen.restart_reports = [None; 4];
    let i = &b.policy.incidents()[0];
    assert_eq!(
        (i.restart, i.checkpoint_frame),
        (Some(RestartKind::Warm), Some(999))
    );
    b.seen.restart_reports[Stage::Controller as usize] = Some((RestartKind::Cold, 1001));
    b.step_at_ms(24);
    let i = &b.policy.incidents()[0];
    assert_eq!(
        (i.restart, i.checkpoint_frame),
        (Some(RestartKind::Warm), Some(999)),
        "once"
    );
    assert_eq!(
        b.policy.incidents().len(),
        1,
        "the FDD's report made no incident"
    );

    let mut b = Bench::running(config());
    b.die(Stage::Allocator, sigkill());
    b.step_at_ms(2);
    b.step_at_ms(22);
    b.seen.restart_reports[Stage::Allocator as usize] = Some((RestartKind::Cold, 1));
    b.step_at_ms(23);
    let i = &b.policy.incidents()[0];
    assert_eq!(
        (i.restart, i.checkpoint_frame),
        (Some(RestartKind::Cold), None)
    );
}

// --- Hangs ---

const ALL_BUT_FDD: [Stage; 3] = [Stage::Plant, Stage::Controller, Stage::Allocator];
const ALL_BUT_ALLOCATOR: [Stage; 3] = [Stage::Plant, Stage::Controller, Stage::Fdd];

fn kill_of(actions: &[Action]) -> (Stage, u64) {
    match actions {
        [Action::Kill { stage, lag_frames }] => (*stage, *lag_frames),
        other => panic!("not one kill: {other:?}"),
    }
}

/// Proves a stage behind the plant that publishes nothing is killed as hung once it has been
/// silent for more than `hang_frames` ms (251 ms, not at exactly 250), with its lag, and only
/// once; it is `Hung`, and its exit is then an incident of kind `hung`, restarted.
#[test]
fn a_stage_behind_the_plant_and_silent_too_long_is_killed_as_hung() {
    let mut b = Bench::running(config());
    // The FDD last published frame 0 at 1 ms.
    let (t_ms, actions) = b
        .turns(2, 1000, &ALL_BUT_FDD)
        .expect("the FDD was never taken as hung");
    assert_eq!(t_ms, 252, "silent 251 ms > 250 ms");
    assert_eq!(kill_of(&actions), (Stage::Fdd, 252));
    assert_eq!(b.state(Stage::Fdd), ServiceState::Hung);
    assert!(b.turns(253, 400, &ALL_BUT_FDD).is_none(), "killed once");
    b.die(Stage::Fdd, sigkill());
    let (stage, _, incident) = incident_of(&b.step_at_ms(401));
    assert_eq!(stage, Stage::Fdd);
    assert_eq!(
        (incident.kind.name(), incident.action.name()),
        ("hung", "restarted")
    );
}

/// Proves the limit is the scenario's `hang_frames`: with 100 the same silence is judged
/// after 101 ms.
#[test]
fn the_hang_limit_is_the_scenarios() {
    let mut b = Bench::running(SupervisionConfig {
        hang_frames: 100,
        ..config()
    });
    let (t_ms, _) = b.turns(2, 1000, &ALL_BUT_FDD).expect("never hung");
    assert_eq!(t_ms, 102);
}

/// Proves a silent stage level with the plant is not hung: when nobody publishes (the plant
/// waits too), silence alone is no hang.
#[test]
fn a_silent_stage_level_with_the_plant_is_not_hung() {
    let mut b = Bench::running(config());
    assert!(b.turns(2, 2000, &[]).is_none());
}

/// Proves a stall of the whole machine is not taken for a hung stage: the supervisor's own
/// turn comes 1 s late, the plant has run ahead catching up while the FDD is still behind,
/// and the FDD, which catches up 10 ms later, is never killed — only 5 ms of the 1 s gap
/// count as silence.
#[test]
fn a_stall_of_the_whole_machine_is_not_taken_for_a_hung_stage() {
    let mut b = Bench::running(config());
    assert!(b.turns(2, 100, &Stage::ALL).is_none());
    // The supervisor's next turn comes at 1100 ms: the plant is at frame 1100, the FDD still
    // at 100.
    assert!(b.turns(1100, 1109, &ALL_BUT_FDD).is_none());
    let Phase::Running { watch, .. } = b.policy.phase() else {
        panic!("not running");
    };
    assert_eq!(watch.silence_ns(Stage::Fdd, T0_NS + 1109 * MS), 14 * MS);
    assert!(b.turns(1110, 3000, &Stage::ALL).is_none());
}

/// Proves silence after a stall of the whole machine is counted again from where the
/// supervisor resumed watching: an FDD that stays silent is killed once the supervisor has
/// itself seen more than the limit (251 ms after the 5 ms it is charged for the stall).
#[test]
fn a_stage_still_silent_after_a_machine_stall_is_killed_after_the_observed_limit() {
    let mut b = Bench::running(config());
    assert!(b.turns(2, 100, &Stage::ALL).is_none());
    let (t_ms, actions) = b.turns(1100, 3000, &ALL_BUT_FDD).expect("never hung");
    assert_eq!(t_ms, 1346, "5 ms charged at 1100, then 246 ms watched");
    assert_eq!(kill_of(&actions), (Stage::Fdd, 1346 - 100));
}

/// Proves the watch's arithmetic: gaps up to the 5 ms grace count in full, longer ones only
/// for the grace; a new frame starts the silence afresh.
#[test]
fn a_gap_between_looks_counts_only_up_to_the_grace() {
    let frames = |f: u64| [Some(f); 4];
    let mut w = HangWatch::new(T0_NS);
    w.look(T0_NS, &frames(0));
    w.look(T0_NS + 4 * MS, &frames(0));
    assert_eq!(
        w.silence_ns(Stage::Fdd, T0_NS + 4 * MS),
        4 * MS,
        "within the grace"
    );
    w.look(T0_NS + 14 * MS, &frames(0));
    assert_eq!(
        w.silence_ns(Stage::Fdd, T0_NS + 14 * MS),
        9 * MS,
        "4 + 5 of 10"
    );
    w.look(T0_NS + 15 * MS, &frames(1));
    assert_eq!(w.silence_ns(Stage::Fdd, T0_NS + 15 * MS), 0, "new output");
    assert!(
        !w.is_hung(Stage::Fdd, T0_NS + 15 * MS, &frames(1), 0),
        "level with the plant"
    );
}

/// Proves only the earliest hung stage of the chain is killed per turn, and never one that
/// waits for a stage being killed: with the controller, FDD and allocator all silent, the
/// controller goes first, then the FDD, one turn each; the allocator, whose inputs are the
/// two being killed, is left alone.
#[test]
fn only_the_earliest_hung_stage_of_the_chain_is_killed_per_turn() {
    let mut b = Bench::running(config());
    let mut kills = Vec::new();
    let mut from_ms = 2;
    while let Some((t_ms, actions)) = b.turns(from_ms, 1000, &[Stage::Plant]) {
        kills.push((t_ms, kill_of(&actions).0));
        from_ms = t_ms + 1;
    }
    assert_eq!(kills, [(252, Stage::Controller), (253, Stage::Fdd)]);
}

/// Proves a stage silent because its input is down is not taken for hung (the soak's first
/// crash: an allocator waiting for a restarting controller was killed): the controller dies at
/// 10 ms and is respawned at 30 ms but reports running only at 600 ms; the allocator, silent
/// since 1 ms, is not killed through the outage, and its silence is counted from the turn the
/// controller was last seen down (599 ms) — killed 251 ms later when it still publishes nothing.
#[test]
fn a_stage_waiting_for_a_restarting_input_is_not_hung() {
    let mut b = Bench::running(config());
    let fdd_and_plant = [Stage::Plant, Stage::Fdd];
    b.die(Stage::Controller, sigkill());
    let (t_ms, _) = b.turns(10, 10, &fdd_and_plant).expect("the death");
    assert_eq!(t_ms, 10);
    let (t_ms, actions) = b.turns(11, 100, &fdd_and_plant).expect("no respawn");
    assert_eq!(
        (t_ms, respawns(&actions)),
        (30, vec![(Stage::Controller, 1, 30)])
    );
    assert!(
        b.turns(31, 599, &fdd_and_plant).is_none(),
        "the allocator was killed while the controller was down"
    );
    b.report(Stage::Controller, LifecycleState::Running);
    let (t_ms, actions) = b.turns(600, 2000, &ALL_BUT_ALLOCATOR).expect("never hung");
    assert_eq!(
        t_ms,
        599 + 251,
        "silent 251 ms after the last turn without the controller"
    );
    assert_eq!(kill_of(&actions).0, Stage::Allocator);
}

/// Proves which stages wait for which: only the allocator has restartable inputs, and it
/// may be judged only while both run.
#[test]
fn the_allocator_is_judged_only_while_its_inputs_run() {
    assert_eq!(inputs_of(Stage::Allocator), [Stage::Controller, Stage::Fdd]);
    for stage in [Stage::Plant, Stage::Controller, Stage::Fdd] {
        assert!(inputs_of(stage).is_empty());
        assert!(inputs_running(stage, |_| ServiceState::Dead));
    }
    let all_running = |_| ServiceState::Running;
    assert!(inputs_running(Stage::Allocator, all_running));
    for down in [
        ServiceState::Starting,
        ServiceState::Ready,
        ServiceState::Hung,
        ServiceState::Restarting { due_ns: 0 },
    ] {
        assert!(!inputs_running(Stage::Allocator, |s| if s == Stage::Fdd {
            down
        } else {
            ServiceState::Running
        }));
    }
}

/// Proves a respawn starts the restarted stage's silence afresh: an FDD that died at 10 ms
/// and was respawned at 30 ms, running but silent, is killed 251 ms after the respawn, not
/// after its last output before the death.
#[test]
fn a_respawn_starts_the_stages_silence_afresh() {
    let mut b = Bench::running(config());
    assert!(b.turns(2, 9, &Stage::ALL).is_none());
    b.die(Stage::Fdd, sigkill());
    let (t_ms, _) = b.turns(10, 10, &ALL_BUT_FDD).expect("the death");
    assert_eq!(t_ms, 10);
    let (t_ms, actions) = b.turns(11, 100, &ALL_BUT_FDD).expect("no respawn");
    assert_eq!((t_ms, respawns(&actions)), (30, vec![(Stage::Fdd, 1, 30)]));
    b.report(Stage::Fdd, LifecycleState::Running);
    let (t_ms, actions) = b.turns(31, 1000, &ALL_BUT_FDD).expect("never hung");
    assert_eq!(t_ms, 281);
    assert_eq!(kill_of(&actions), (Stage::Fdd, 281 - 9));
}

/// Proves a stage that is not running (respawned, not yet reported running, or only ready)
/// is never killed as hung, however long it is silent.
#[test]
fn a_stage_that_has_not_reported_running_is_never_killed_as_hung() {
    let mut b = Bench::running(config());
    b.die(Stage::Fdd, sigkill());
    assert!(b.turns(2, 2, &ALL_BUT_FDD).is_some());
    let (t_ms, _) = b.turns(3, 100, &ALL_BUT_FDD).expect("no respawn");
    assert_eq!(t_ms, 22);
    assert!(b.turns(23, 1000, &ALL_BUT_FDD).is_none(), "starting");
    b.report(Stage::Fdd, LifecycleState::Ready);
    let (_, actions) = b.turns(1001, 1001, &ALL_BUT_FDD).expect("the start again");
    assert!(matches!(actions[..], [Action::Start { first: false, .. }]));
    // A report with an unknown state never gets this far: the link refuses it (counted) and
    // keeps the last valid one; shared-types tests the refusal.
}
