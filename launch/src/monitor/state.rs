//! The monitor's reducer: [`MonitorState`] is fed sample by sample (and a clock reading) and is
//! pure otherwise; [`MonitorState::snapshot`] says what it shows ([`Snapshot`], in
//! [`super::snapshot`]). Wire codes are read through their typed enums; an unknown one is
//! refused (events) or ignored (status, telemetry of no known stage).

use octo_model::FRAME_PERIOD_S;
use shared_types::messages::{
    Event, EventKind, FaultEstimate, IncidentAction, LifecycleState, MotorCommand, NOT_DETECTED,
    Stage, StateSample, Status, Telemetry, Validate, VirtualInput,
};
use shared_types::metrics::distance;
use std::collections::VecDeque;

use super::snapshot::{
    EventClass, EventView, MAX_EVENTS, Snapshot, StageState, StageView, VehicleView, action_phrase,
    fault_phrase,
};

/// A stage without a heartbeat for this long is shown as `silent`, ns.
pub const SILENT_AFTER_NS: u64 = 1_000_000_000;

#[derive(Debug, Clone)]
struct StageTrack {
    stage: Stage,
    view: StageView,
    last_seen_ns: u64,
    last_rate_sample: Option<(u64, u64)>,
    /// [`StageState::Restarting`] or [`StageState::Dead`], from the supervisor, until a process
    /// other than `dead_pid` reports.
    override_state: Option<StageState>,
    dead_pid: u32,
}

/// The monitor's app state: fed with samples and a clock reading, pure otherwise.
#[derive(Debug, Clone, Default)]
pub struct MonitorState {
    header: Snapshot,
    /// One per stage, in [`Stage::ALL`] order.
    stages: Vec<StageTrack>,
    vehicle: VehicleView,
    events: VecDeque<EventView>,
    rejected_events: u64,
    /// A fault estimate has been seen (isolations after it are seen as they happen).
    seen_estimate: bool,
    now_ns: u64,
}

impl MonitorState {
    /// A state for the run described by the arguments.
    pub fn new(run_id: &str, scenario: &str, method: &str, mode: &str) -> Self {
        let header = Snapshot {
            run_id: run_id.to_string(),
            scenario: scenario.to_string(),
            method: method.to_string(),
            mode: mode.to_string(),
            ..Snapshot::default()
        };
        let stages = Stage::ALL
            .into_iter()
            .map(|stage| StageTrack {
                stage,
                view: StageView {
                    name: stage.name().to_string(),
                    ..StageView::default()
                },
                last_seen_ns: 0,
                last_rate_sample: None,
                override_state: None,
                dead_pid: 0,
            })
            .collect();
        Self {
            header,
            stages,
            vehicle: VehicleView {
                rotor_speed_max_rad_s: octo_model::params::VehicleParams::default()
                    .rotor_speed_max_rad_s,
                ..VehicleView::default()
            },
            ..Self::default()
        }
    }

    fn track(&self, stage: Stage) -> Option<&StageTrack> {
        self.stages.iter().find(|t| t.stage == stage)
    }

    fn track_mut(&mut self, stage: Stage) -> Option<&mut StageTrack> {
        self.stages.iter_mut().find(|t| t.stage == stage)
    }

    /// Sets the rotor bars' full scale, rad/s.
    pub fn set_rotor_speed_max(&mut self, rotor_speed_max_rad_s: f64) {
        if rotor_speed_max_rad_s.is_finite() && rotor_speed_max_rad_s > 0.0 {
            self.vehicle.rotor_speed_max_rad_s = rotor_speed_max_rad_s;
        }
    }

    /// Adds an event in frame order (history from several publishers arrives publisher by
    /// publisher), dropping the oldest beyond [`MAX_EVENTS`].
    fn push_event(&mut self, e: EventView) {
        let at = self
            .events
            .iter()
            .rposition(|x| x.frame <= e.frame)
            .map_or(0, |i| i + 1);
        self.events.insert(at, e);
        if self.events.len() > MAX_EVENTS {
            self.events.pop_front();
        }
    }

    /// An event of the run (plant, supervisor). A malformed one (a non-finite value, an
    /// unknown kind or stage) is counted and dropped.
    pub fn event(&mut self, e: &Event) {
        let (Ok(()), Ok(kind), Ok(stage)) = (e.validate(), e.kind(), e.stage()) else {
            self.rejected_events += 1;
            return;
        };
        let motor_event = |class: EventClass, origin: &str| {
            let what = match e.injection_kind() {
                Ok(k) => fault_phrase(e.motor, k, e.value),
                Err(_) => format!("motor {}", e.motor),
            };
            (
                class,
                None,
                u8::try_from(e.motor).ok().filter(|m| (1..=8).contains(m)),
                format!("{what} ({origin})"),
            )
        };
        let (class, stage_name, motor, text) = match kind {
            EventKind::Injection => motor_event(EventClass::Injection, "injected"),
            EventKind::Fault => motor_event(EventClass::Fault, "scenario"),
            EventKind::Incident => {
                let action = e.action();
                if let Some(t) = self.track_mut(stage) {
                    t.override_state = Some(if action == Ok(IncidentAction::Restart) {
                        StageState::Restarting
                    } else {
                        StageState::Dead
                    });
                    t.dead_pid = e.pid;
                    // Restarts before this failure (a monitor that attached late may not have
                    // seen their events).
                    t.view.restarts = t.view.restarts.max(e.count);
                }
                let phrase = action.map_or("?", action_phrase);
                (
                    EventClass::Incident,
                    Some(stage.name()),
                    None,
                    format!("{stage} {} → {phrase}", e.text()),
                )
            }
            EventKind::Restart => {
                if let Some(t) = self.track_mut(stage) {
                    t.view.restarts = t.view.restarts.max(e.count);
                }
                (
                    EventClass::Restart,
                    Some(stage.name()),
                    None,
                    format!("{stage} restarted (pid {}, restart {})", e.pid, e.count),
                )
            }
        };
        self.push_event(EventView {
            t_s: e.frame as f64 * FRAME_PERIOD_S,
            frame: e.frame,
            kind: class,
            stage: stage_name.map(str::to_string),
            motor,
            text,
        });
    }

    /// Advances the monitor's clock (monotonic ns).
    pub fn set_time(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
    }

    /// A status report (of no known stage: ignored; an unknown state shows as `starting`).
    pub fn status(&mut self, s: &Status) {
        let now = self.now_ns;
        let Some(t) = s.stage().ok().and_then(|stage| self.track_mut(stage)) else {
            return;
        };
        if t.override_state.is_some() {
            if s.pid == t.dead_pid {
                // A heartbeat the dead process sent before it died.
                return;
            }
            t.override_state = None;
        }
        if t.view.pid != s.pid {
            t.last_rate_sample = None;
            t.view.rate_hz = 0.0;
        }
        let state = s.state();
        t.view.pid = s.pid;
        t.view.state = state.map_or(StageState::Starting, StageState::from);
        if let Some((f0, t0)) = t.last_rate_sample
            && s.stamp_ns > t0
            && s.frame >= f0
        {
            t.view.rate_hz = (s.frame - f0) as f64 / ((s.stamp_ns - t0) as f64 / 1e9);
        }
        // Rates only between heartbeats of a running loop: a (re)started stage's first
        // report carries frame 0 and would count its catch-up as speed.
        t.last_rate_sample =
            (state == Ok(LifecycleState::Running) && s.frame > 0).then_some((s.frame, s.stamp_ns));
        t.view.frame = s.frame;
        t.last_seen_ns = now;
    }

    /// A telemetry report (of no known stage, or with non-finite timings: ignored).
    pub fn telemetry(&mut self, t: &Telemetry) {
        let (Ok(()), Ok(stage)) = (t.validate(), t.stage()) else {
            return;
        };
        if stage == Stage::Plant {
            // Indexed by stage code, i.e. in `Stage::ALL` order.
            for (stage, misses) in Stage::ALL.into_iter().zip(t.attributed_misses) {
                if let Some(track) = self.track_mut(stage) {
                    track.view.deadline_misses = misses;
                }
            }
        }
        if let Some(track) = self.track_mut(stage) {
            let v = &mut track.view;
            v.period_p50_us = t.period.p50_us;
            v.period_p99_us = t.period.p99_us;
            v.period_max_us = t.period.max_us;
            v.exec_p50_us = t.exec.p50_us;
            v.exec_p99_us = t.exec.p99_us;
            v.rejected_samples = t.rejected_samples;
        }
    }

    /// The latest state sample (an invalid one is ignored).
    pub fn state(&mut self, s: &StateSample) {
        if s.validate().is_err() {
            return;
        }
        let v = &mut self.vehicle;
        v.frame = s.header.frame;
        v.t_s = s.header.frame as f64 * FRAME_PERIOD_S;
        v.position_m = s.position_m;
        v.attitude_rad = s.attitude_rad;
        v.rotor_speed_rad_s = s.rotor_speed_rad_s;
        v.error_m = distance(&v.position_m, &v.position_ref_m);
    }

    /// The latest virtual input (it carries the reference; an invalid one is ignored).
    pub fn virtual_input(&mut self, u: &VirtualInput) {
        if u.validate().is_err() {
            return;
        }
        self.vehicle.position_ref_m = u.position_ref_m;
        self.vehicle.attitude_ref_rad = u.attitude_ref_rad;
        self.vehicle.error_m = distance(&self.vehicle.position_m, &u.position_ref_m);
    }

    /// The latest fault estimate.
    pub fn fault_estimate(&mut self, e: &FaultEstimate) {
        if e.validate().is_err() {
            return;
        }
        self.vehicle.residual_rad = e.residual_rad;
        self.vehicle.threshold_rad = e.threshold_rad;
        let failed: Vec<u8> = (0..8u8)
            .filter(|i| e.failed_mask & (1 << i) != 0)
            .map(|i| i + 1)
            .collect();
        let new: Vec<u8> = failed
            .iter()
            .copied()
            .filter(|m| !self.vehicle.failed_motors.contains(m))
            .collect();
        // The frame of the FDD's latest isolation (the estimate's own frame if it has none).
        let frame = if e.detected_frame == NOT_DETECTED {
            e.header.frame
        } else {
            e.detected_frame
        };
        if !self.seen_estimate && !new.is_empty() {
            // Attached late: the isolations happened before; only the latest one's frame is
            // known.
            let list: Vec<String> = new.iter().map(|m| m.to_string()).collect();
            self.push_event(EventView {
                t_s: frame as f64 * FRAME_PERIOD_S,
                frame,
                kind: EventClass::Isolation,
                stage: None,
                motor: (new.len() == 1).then(|| new[0]),
                text: format!(
                    "FDD had declared motor {} failed before the monitor attached (latest at this time)",
                    list.join(", ")
                ),
            });
        } else {
            for m in new {
                self.push_event(EventView {
                    t_s: frame as f64 * FRAME_PERIOD_S,
                    frame,
                    kind: EventClass::Isolation,
                    stage: None,
                    motor: Some(m),
                    text: format!("FDD declared motor {m} failed"),
                });
            }
        }
        let cleared: Vec<String> = self
            .vehicle
            .failed_motors
            .iter()
            .filter(|m| !failed.contains(m))
            .map(|m| m.to_string())
            .collect();
        if !cleared.is_empty() {
            // The FDD no longer declares them (its process restarted from scratch).
            self.push_event(EventView {
                t_s: e.header.frame as f64 * FRAME_PERIOD_S,
                frame: e.header.frame,
                kind: EventClass::Reset,
                stage: Some(Stage::Fdd.name().to_string()),
                motor: None,
                text: format!(
                    "FDD no longer declares motor {} failed (its estimate restarted)",
                    cleared.join(", ")
                ),
            });
        }
        self.seen_estimate = true;
        self.vehicle.failed_motors = failed;
    }

    /// The latest motor command (an invalid one is ignored).
    pub fn motor_command(&mut self, c: &MotorCommand) {
        if c.validate().is_err() {
            return;
        }
        self.vehicle.rotor_cmd_rad_s = c.rotor_speed_cmd_rad_s;
    }

    /// What to show now.
    pub fn snapshot(&self) -> Snapshot {
        let mut snap = self.header.clone();
        snap.stages = self
            .stages
            .iter()
            .map(|t| {
                let mut v = t.view.clone();
                let silent = t.last_seen_ns == 0
                    || self.now_ns.saturating_sub(t.last_seen_ns) > SILENT_AFTER_NS;
                if let Some(o) = t.override_state {
                    v.state = o;
                } else if silent && v.state == StageState::Running {
                    v.state = StageState::Silent;
                }
                v
            })
            .collect();
        snap.vehicle = self.vehicle.clone();
        snap.events = self.events.iter().cloned().collect();
        snap.rejected_events = self.rejected_events;
        snap
    }

    /// True once the plant reported the end of the run or died.
    pub fn finished(&self) -> bool {
        self.track(Stage::Plant).is_some_and(|t| {
            matches!(t.view.state, StageState::Finished | StageState::Failed)
                || t.override_state == Some(StageState::Dead)
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::messages::InjectionKind;

    fn status(stage: Stage, state: LifecycleState, pid: u32, frame: u64, stamp_ns: u64) -> Status {
        Status {
            stage: stage.code(),
            state: state.code(),
            pid,
            restart: 0,
            frame,
            stamp_ns,
        }
    }

    #[test]
    fn rates_come_from_successive_heartbeats() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.set_time(1);
        let beat = |pid, frame, stamp_ns| {
            status(
                Stage::Controller,
                LifecycleState::Running,
                pid,
                frame,
                stamp_ns,
            )
        };
        let rate = |m: &MonitorState| m.snapshot().stages[Stage::Controller as usize].rate_hz;
        m.status(&beat(10, 1000, 1_000_000_000));
        m.status(&beat(10, 1100, 1_100_000_000));
        assert!((rate(&m) - 1000.0).abs() < 1e-6, "{}", rate(&m));
        // A new process starts a new rate measurement (no rate across two processes, none
        // from its start report at frame 0 to its first heartbeat after catching up).
        m.status(&beat(11, 0, 1_150_000_000));
        m.status(&beat(11, 1500, 1_200_000_000));
        assert_eq!(rate(&m), 0.0);
        m.status(&beat(11, 1550, 1_300_000_000));
        assert!((rate(&m) - 500.0).abs() < 1e-6, "{}", rate(&m));
    }

    fn incident(stage: Stage, pid: u32, action: IncidentAction) -> Event {
        Event {
            kind: EventKind::Incident.code(),
            stage: stage.code(),
            frame: 2500,
            code: action.code(),
            pid,
            ..Event::default()
        }
        .with_text("killed: signal: 9 (SIGKILL)")
    }

    #[test]
    fn an_incident_shows_restarting_until_the_new_process_reports() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.set_time(1);
        m.status(&status(Stage::Fdd, LifecycleState::Running, 10, 2400, 1));
        m.event(&incident(Stage::Fdd, 10, IncidentAction::Restart));
        // A heartbeat the dead process sent before dying changes nothing.
        m.status(&status(Stage::Fdd, LifecycleState::Running, 10, 2450, 2));
        let s = m.snapshot();
        assert_eq!(s.stages[Stage::Fdd as usize].state, StageState::Restarting);
        assert_eq!(s.events.len(), 1);
        assert_eq!(s.events[0].kind, EventClass::Incident);
        assert_eq!(s.events[0].stage.as_deref(), Some("fdd"));
        assert!(s.events[0].text.contains("SIGKILL"), "{:?}", s.events[0]);
        assert!(s.events[0].text.contains("restarting"), "{:?}", s.events[0]);
        m.event(&Event {
            kind: EventKind::Restart.code(),
            stage: Stage::Fdd.code(),
            frame: 2600,
            pid: 11,
            count: 1,
            ..Event::default()
        });
        m.status(&status(Stage::Fdd, LifecycleState::Ready, 11, 0, 3));
        let s = m.snapshot();
        assert_eq!(s.stages[Stage::Fdd as usize].state, StageState::Ready);
        assert_eq!(s.stages[Stage::Fdd as usize].restarts, 1);
        assert_eq!(s.events[1].kind, EventClass::Restart);
        assert!(!m.finished());
        // Attached late: the incident's count tells the restarts before it.
        m.event(&Event {
            count: 2,
            ..incident(Stage::Allocator, 20, IncidentAction::Restart)
        });
        assert_eq!(m.snapshot().stages[Stage::Allocator as usize].restarts, 2);
    }

    #[test]
    fn a_dead_plant_ends_the_run() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.status(&status(Stage::Plant, LifecycleState::Running, 7, 10, 1));
        assert!(!m.finished());
        m.event(&incident(Stage::Plant, 7, IncidentAction::FailStop));
        assert_eq!(
            m.snapshot().stages[Stage::Plant as usize].state,
            StageState::Dead
        );
        assert!(m.finished());
    }

    #[test]
    fn injections_faults_and_isolations_become_events_and_bad_ones_are_counted() {
        let mut m = MonitorState::new("r", "s", "hybrid", "realtime");
        m.event(&Event {
            kind: EventKind::Fault.code(),
            frame: 100_000,
            motor: 1,
            code: InjectionKind::Loss.code(),
            value: 1.0,
            ..Event::default()
        });
        m.event(&Event {
            kind: EventKind::Injection.code(),
            frame: 120_000,
            motor: 3,
            code: InjectionKind::Noise.code(),
            value: 20.0,
            ..Event::default()
        });
        m.event(&Event {
            kind: EventKind::Injection.code(),
            value: f64::NAN,
            ..Event::default()
        });
        m.event(&Event {
            kind: 99,
            ..Event::default()
        });
        m.fault_estimate(&FaultEstimate::default());
        let mut e = FaultEstimate {
            failed_mask: 0b0000_0001,
            detected_frame: 100_051,
            ..Default::default()
        };
        e.header.frame = 100_060;
        e.header.sim_time_s = 100.06;
        m.fault_estimate(&e);
        // The same mask again is not a new isolation.
        m.fault_estimate(&e);
        let s = m.snapshot();
        let kinds: Vec<&str> = s.events.iter().map(|e| e.kind.name()).collect();
        assert_eq!(kinds, ["fault", "isolation", "injection"]);
        assert_eq!(s.events[0].text, "motor 1 loss 1.00 (scenario)");
        assert_eq!(s.events[2].text, "motor 3 noise σ 20.0 rad/s (injected)");
        assert_eq!(s.events[2].motor, Some(3));
        assert!((s.events[1].t_s - 100.051).abs() < 1e-9);
        assert_eq!(s.events[1].text, "FDD declared motor 1 failed");
        assert_eq!(s.rejected_events, 2);
    }

    #[test]
    fn events_are_kept_in_frame_order_and_late_isolations_say_so() {
        let mut m = MonitorState::new("r", "s", "hybrid", "realtime");
        // History arrives per publisher: the supervisor's, then the plant's.
        m.event(&incident(Stage::Controller, 5, IncidentAction::Restart));
        m.event(&Event {
            kind: EventKind::Fault.code(),
            frame: 75_000,
            motor: 1,
            code: InjectionKind::Loss.code(),
            value: 1.0,
            ..Event::default()
        });
        m.event(&Event {
            kind: EventKind::Injection.code(),
            frame: 1_000,
            motor: 6,
            code: InjectionKind::Noise.code(),
            value: 20.0,
            ..Event::default()
        });
        // The first estimate seen already has motors 1 and 5 failed.
        let mut e = FaultEstimate {
            failed_mask: 0b0001_0001,
            detected_frame: 150_048,
            ..Default::default()
        };
        e.header.frame = 160_000;
        e.header.sim_time_s = 160.0;
        m.fault_estimate(&e);
        let s = m.snapshot();
        let frames: Vec<u64> = s.events.iter().map(|e| e.frame).collect();
        assert_eq!(frames, [1_000, 2_500, 75_000, 150_048]);
        // A restarted FDD forgets its isolations: said as a reset, not silently.
        let mut fresh = FaultEstimate::default();
        fresh.header.frame = 170_000;
        fresh.header.sim_time_s = 170.0;
        m.fault_estimate(&fresh);
        let s2 = m.snapshot();
        let last = s2.events.last().unwrap();
        assert_eq!(last.kind, EventClass::Reset);
        assert_eq!(last.stage.as_deref(), Some("fdd"));
        assert!(last.text.contains("motor 1, 5"), "{last:?}");
        assert!(s2.vehicle.failed_motors.is_empty());
        let late = &s.events[3];
        assert_eq!(late.motor, None);
        assert!(late.text.contains("motor 1, 5"), "{late:?}");
        assert!(
            late.text.contains("before the monitor attached"),
            "{late:?}"
        );
    }

    #[test]
    fn the_event_list_keeps_the_most_recent() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        for k in 0..(MAX_EVENTS as u64 + 5) {
            m.event(&Event {
                kind: EventKind::Injection.code(),
                frame: k,
                motor: 2,
                code: InjectionKind::Clear.code(),
                ..Event::default()
            });
        }
        let s = m.snapshot();
        assert_eq!(s.events.len(), MAX_EVENTS);
        assert_eq!(s.events[0].frame, 5);
        assert_eq!(s.events[MAX_EVENTS - 1].frame, MAX_EVENTS as u64 + 4);
    }

    #[test]
    fn a_stage_without_heartbeat_shows_silent() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.set_time(5);
        m.status(&status(Stage::Fdd, LifecycleState::Running, 3, 10, 5));
        assert_eq!(
            m.snapshot().stages[Stage::Fdd as usize].state,
            StageState::Running
        );
        m.set_time(5 + 2 * SILENT_AFTER_NS);
        assert_eq!(
            m.snapshot().stages[Stage::Fdd as usize].state,
            StageState::Silent
        );
    }

    #[test]
    fn the_vehicle_view_follows_the_samples() {
        let mut m = MonitorState::new("r", "s", "hybrid", "realtime");
        m.virtual_input(&VirtualInput {
            position_ref_m: [1.0, 0.0, 2.0],
            ..Default::default()
        });
        m.state(&StateSample {
            position_m: [1.0, 0.0, 2.003],
            ..Default::default()
        });
        m.fault_estimate(&FaultEstimate {
            failed_mask: 0b0000_0101,
            ..Default::default()
        });
        let v = m.snapshot().vehicle;
        assert!((v.error_m - 0.003).abs() < 1e-12);
        assert_eq!(v.failed_motors, vec![1, 3]);
    }

    #[test]
    fn plant_telemetry_charges_deadline_misses_to_each_stage() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.telemetry(&Telemetry {
            stage: Stage::Plant.code(),
            attributed_misses: [1, 2, 3, 4],
            ..Default::default()
        });
        let misses: Vec<u64> = m
            .snapshot()
            .stages
            .iter()
            .map(|s| s.deadline_misses)
            .collect();
        assert_eq!(misses, vec![1, 2, 3, 4]);
    }
}
