//! What `octo monitor` shows at one moment ([`Snapshot`]), and every label it shows for a
//! wire code, in one place: a stage's [`StageState`], an event's [`EventClass`], the phrases
//! for an incident's action and a fault's kind. The JSON field names and values are an
//! interface (`docs/monitor.md`, "The JSON snapshot").

use serde::Serialize;
use shared_types::messages::{IncidentAction, InjectionKind, LifecycleState};

/// A stage's state as the monitor shows it.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum StageState {
    /// Not heard from yet.
    #[default]
    Starting,
    /// Reported ready (ports open, waiting for the start).
    Ready,
    /// Reported running.
    Running,
    /// Reported the end of the run.
    Finished,
    /// Reported a failure.
    Failed,
    /// Died; the supervisor restarts it.
    Restarting,
    /// Died for good (restart limit, or the fail-stop plant).
    Dead,
    /// Running, but no heartbeat for [`super::state::SILENT_AFTER_NS`].
    Silent,
}

impl StageState {
    /// The label (`starting`, `ready`, …): the JSON value and the text.
    pub fn name(self) -> &'static str {
        match self {
            StageState::Starting => "starting",
            StageState::Ready => "ready",
            StageState::Running => "running",
            StageState::Finished => "finished",
            StageState::Failed => "failed",
            StageState::Restarting => "restarting",
            StageState::Dead => "dead",
            StageState::Silent => "silent",
        }
    }
}

impl From<LifecycleState> for StageState {
    fn from(state: LifecycleState) -> Self {
        match state {
            LifecycleState::Ready => StageState::Ready,
            LifecycleState::Running => StageState::Running,
            LifecycleState::Finished => StageState::Finished,
            LifecycleState::Failed => StageState::Failed,
        }
    }
}

impl std::fmt::Display for StageState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What kind of event the monitor shows.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum EventClass {
    /// A fault sent by `octo inject`.
    #[default]
    Injection,
    /// A fault planned by the scenario.
    Fault,
    /// A service failed.
    Incident,
    /// The supervisor restarted a service.
    Restart,
    /// The FDD declared a motor failed.
    Isolation,
    /// The FDD no longer declares motors failed (it restarted).
    Reset,
}

impl EventClass {
    /// The label (`injection`, `fault`, …): the JSON value and the text.
    pub fn name(self) -> &'static str {
        match self {
            EventClass::Injection => "injection",
            EventClass::Fault => "fault",
            EventClass::Incident => "incident",
            EventClass::Restart => "restart",
            EventClass::Isolation => "isolation",
            EventClass::Reset => "reset",
        }
    }
}

impl std::fmt::Display for EventClass {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// What the supervisor does about an incident, as the event text says it.
pub fn action_phrase(action: IncidentAction) -> &'static str {
    match action {
        IncidentAction::Restart => "restarting",
        IncidentAction::GaveUp => "gave up (restart limit)",
        IncidentAction::FailStop => "fail-stop",
    }
}

/// A motor fault (injected or planned) as the event text says it; `value` is the loss or σ.
pub fn fault_phrase(motor: u32, kind: InjectionKind, value: f64) -> String {
    match kind {
        InjectionKind::Loss => format!("motor {motor} loss {value:.2}"),
        InjectionKind::Noise => format!("motor {motor} noise σ {value:.1} rad/s"),
        InjectionKind::Clear => format!("motor {motor} faults cleared"),
    }
}

/// One stage as the monitor sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StageView {
    /// `plant`, `controller`, `fdd`, `allocator`.
    pub name: String,
    /// As the stage reports itself, or what the supervisor and the heartbeats say of it.
    pub state: StageState,
    pub pid: u32,
    /// Last frame it reported.
    pub frame: u64,
    /// Frames per second over the last two heartbeats.
    pub rate_hz: f64,
    pub period_p50_us: f64,
    pub period_p99_us: f64,
    pub period_max_us: f64,
    pub exec_p50_us: f64,
    pub exec_p99_us: f64,
    /// Real time: deadline misses charged to it (from the plant's telemetry).
    pub deadline_misses: u64,
    pub rejected_samples: u64,
    /// Restarts by the supervisor.
    pub restarts: u32,
}

/// The vehicle as the monitor sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct VehicleView {
    pub frame: u64,
    pub t_s: f64,
    pub position_m: [f64; 3],
    pub position_ref_m: [f64; 3],
    /// ‖p − p_ref‖ of the measured position, m.
    pub error_m: f64,
    pub attitude_rad: [f64; 3],
    pub attitude_ref_rad: [f64; 3],
    pub rotor_speed_rad_s: [f64; 8],
    pub rotor_cmd_rad_s: [f64; 8],
    pub residual_rad: [f64; 3],
    pub threshold_rad: [f64; 3],
    /// Motors the FDD has declared failed.
    pub failed_motors: Vec<u8>,
    /// The vehicle's highest rotor speed, rad/s (scale of the rotor bars).
    pub rotor_speed_max_rad_s: f64,
}

/// Something that happened to the run, as the monitor shows it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct EventView {
    /// Simulation time, s.
    pub t_s: f64,
    /// The plant's frame.
    pub frame: u64,
    /// What kind of event.
    pub kind: EventClass,
    /// The stage concerned (incidents, restarts, resets).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub stage: Option<String>,
    /// The motor concerned (injections, faults, isolations).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motor: Option<u8>,
    /// What happened, readable.
    pub text: String,
}

/// What `octo monitor` shows at one moment.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct Snapshot {
    pub run_id: String,
    pub scenario: String,
    pub method: String,
    pub mode: String,
    pub stages: Vec<StageView>,
    pub vehicle: VehicleView,
    /// The most recent events, oldest first (up to [`MAX_EVENTS`]).
    pub events: Vec<EventView>,
    /// Events that were malformed (a non-finite value, an unknown code) and dropped.
    pub rejected_events: u64,
}

/// Events a snapshot keeps.
pub const MAX_EVENTS: usize = 32;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn labels_are_the_json_values() {
        for s in [
            StageState::Starting,
            StageState::Ready,
            StageState::Running,
            StageState::Finished,
            StageState::Failed,
            StageState::Restarting,
            StageState::Dead,
            StageState::Silent,
        ] {
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
        for k in [
            EventClass::Injection,
            EventClass::Fault,
            EventClass::Incident,
            EventClass::Restart,
            EventClass::Isolation,
            EventClass::Reset,
        ] {
            assert_eq!(serde_json::to_value(k).unwrap(), k.name());
        }
    }
}
