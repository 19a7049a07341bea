//! `octo monitor`: attach read-only to a live run and report every stage's health and the
//! vehicle's state.
//!
//! The monitor is one more iceoryx2 node in the run's namespace: it subscribes to the status,
//! telemetry and frame topics (every topic drops the oldest sample of a full queue, so a slow
//! or stopped monitor never holds a stage back) and publishes nothing. [`MonitorState`] is the
//! app state, fed sample by sample and pure; [`Snapshot`] is what it shows, rendered as JSON
//! or as text by separate functions.

use std::collections::BTreeMap;

use serde::Serialize;
use shared_types::FRAME_PERIOD_S;
use shared_types::messages::{
    FaultEstimate, MotorCommand, STATUS_FAILED, STATUS_FINISHED, STATUS_READY, STATUS_RUNNING,
    Stage, StateSample, Status, Telemetry, VirtualInput,
};
use shared_types::metrics::distance;

/// One stage as the monitor sees it.
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct StageView {
    /// `plant`, `controller`, `fdd`, `allocator`.
    pub name: String,
    /// `starting`, `ready`, `running`, `finished`, `failed`, or `silent` (no heartbeat for a
    /// second: dead or restarting).
    pub state: String,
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
    /// Process restarts seen (its pid changed).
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
}

#[derive(Debug, Clone, Default)]
struct StageTrack {
    view: StageView,
    last_seen_ns: u64,
    last_rate_sample: Option<(u64, u64)>,
}

/// The monitor's app state: fed with samples and a clock reading, pure otherwise.
#[derive(Debug, Clone, Default)]
pub struct MonitorState {
    header: Snapshot,
    stages: BTreeMap<u32, StageTrack>,
    vehicle: VehicleView,
    now_ns: u64,
}

fn state_name(state: u32) -> &'static str {
    match state {
        STATUS_READY => "ready",
        STATUS_RUNNING => "running",
        STATUS_FINISHED => "finished",
        STATUS_FAILED => "failed",
        _ => "starting",
    }
}

/// A stage without a heartbeat for this long is shown as `silent`, ns.
pub const SILENT_AFTER_NS: u64 = 1_000_000_000;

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
        let mut stages = BTreeMap::new();
        for s in Stage::ALL {
            let view = StageView {
                name: s.name().to_string(),
                state: "starting".to_string(),
                ..StageView::default()
            };
            stages.insert(
                s as u32,
                StageTrack {
                    view,
                    ..StageTrack::default()
                },
            );
        }
        Self {
            header,
            stages,
            ..Self::default()
        }
    }

    /// Advances the monitor's clock (monotonic ns).
    pub fn set_time(&mut self, now_ns: u64) {
        self.now_ns = now_ns;
    }

    /// A status report.
    pub fn status(&mut self, s: &Status) {
        let now = self.now_ns;
        if let Some(t) = self.stages.get_mut(&s.stage) {
            if t.view.pid != 0 && t.view.pid != s.pid {
                t.view.restarts += 1;
                t.last_rate_sample = None;
            }
            t.view.pid = s.pid;
            t.view.state = state_name(s.state).to_string();
            if let Some((f0, t0)) = t.last_rate_sample
                && s.stamp_ns > t0
                && s.frame >= f0
            {
                t.view.rate_hz = (s.frame - f0) as f64 / ((s.stamp_ns - t0) as f64 / 1e9);
            }
            t.last_rate_sample = Some((s.frame, s.stamp_ns));
            t.view.frame = s.frame;
            t.last_seen_ns = now;
        }
    }

    /// A telemetry report.
    pub fn telemetry(&mut self, t: &Telemetry) {
        if t.stage == Stage::Plant as u32 {
            for (stage, misses) in t.attributed_misses.iter().enumerate() {
                if let Some(track) = self.stages.get_mut(&(stage as u32)) {
                    track.view.deadline_misses = *misses;
                }
            }
        }
        if let Some(track) = self.stages.get_mut(&t.stage) {
            let v = &mut track.view;
            v.period_p50_us = t.period.p50_us;
            v.period_p99_us = t.period.p99_us;
            v.period_max_us = t.period.max_us;
            v.exec_p50_us = t.exec.p50_us;
            v.exec_p99_us = t.exec.p99_us;
            v.rejected_samples = t.rejected_samples;
        }
    }

    /// The latest state sample.
    pub fn state(&mut self, s: &StateSample) {
        let v = &mut self.vehicle;
        v.frame = s.header.frame;
        v.t_s = s.header.frame as f64 * FRAME_PERIOD_S;
        v.position_m = s.position_m;
        v.attitude_rad = s.attitude_rad;
        v.rotor_speed_rad_s = s.rotor_speed_rad_s;
        v.error_m = distance(&v.position_m, &v.position_ref_m);
    }

    /// The latest virtual input (it carries the reference).
    pub fn virtual_input(&mut self, u: &VirtualInput) {
        self.vehicle.position_ref_m = u.position_ref_m;
        self.vehicle.attitude_ref_rad = u.attitude_ref_rad;
        self.vehicle.error_m = distance(&self.vehicle.position_m, &u.position_ref_m);
    }

    /// The latest fault estimate.
    pub fn fault_estimate(&mut self, e: &FaultEstimate) {
        self.vehicle.residual_rad = e.residual_rad;
        self.vehicle.threshold_rad = e.threshold_rad;
        self.vehicle.failed_motors = (0..8u8)
            .filter(|i| e.failed_mask & (1 << i) != 0)
            .map(|i| i + 1)
            .collect();
    }

    /// The latest motor command.
    pub fn motor_command(&mut self, c: &MotorCommand) {
        self.vehicle.rotor_cmd_rad_s = c.rotor_speed_cmd_rad_s;
    }

    /// What to show now.
    pub fn snapshot(&self) -> Snapshot {
        let mut snap = self.header.clone();
        snap.stages = self
            .stages
            .values()
            .map(|t| {
                let mut v = t.view.clone();
                let silent = t.last_seen_ns == 0
                    || self.now_ns.saturating_sub(t.last_seen_ns) > SILENT_AFTER_NS;
                if silent && v.state == "running" {
                    v.state = "silent".to_string();
                }
                v
            })
            .collect();
        snap.vehicle = self.vehicle.clone();
        snap
    }

    /// True once the plant reported the end of the run.
    pub fn finished(&self) -> bool {
        self.stages
            .get(&(Stage::Plant as u32))
            .is_some_and(|t| t.view.state == "finished" || t.view.state == "failed")
    }
}

/// The snapshot as readable text.
pub fn render_text(s: &Snapshot) -> String {
    use std::fmt::Write as _;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "run {} · {} · {} · {}",
        s.run_id, s.scenario, s.method, s.mode
    );
    let _ = writeln!(
        out,
        "{:<11}{:<10}{:>8}{:>10}{:>9}{:>10}{:>10}{:>10}{:>9}{:>8}{:>9}",
        "stage",
        "state",
        "pid",
        "frame",
        "rate Hz",
        "per p50",
        "per p99",
        "exec p99",
        "misses",
        "refused",
        "restarts"
    );
    for st in &s.stages {
        let _ = writeln!(
            out,
            "{:<11}{:<10}{:>8}{:>10}{:>9.0}{:>10.1}{:>10.1}{:>10.1}{:>9}{:>8}{:>9}",
            st.name,
            st.state,
            st.pid,
            st.frame,
            st.rate_hz,
            st.period_p50_us,
            st.period_p99_us,
            st.exec_p99_us,
            st.deadline_misses,
            st.rejected_samples,
            st.restarts
        );
    }
    let v = &s.vehicle;
    let _ = writeln!(
        out,
        "t = {:.3} s, error {:.1} mm, failed motors {:?}",
        v.t_s,
        v.error_m * 1000.0,
        v.failed_motors
    );
    let _ = writeln!(
        out,
        "rotors (rad/s): {}",
        v.rotor_speed_rad_s
            .iter()
            .map(|w| format!("{w:.0}"))
            .collect::<Vec<_>>()
            .join(" ")
    );
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(stage: Stage, state: u32, pid: u32, frame: u64, stamp_ns: u64) -> Status {
        Status {
            stage: stage as u32,
            state,
            pid,
            reserved: 0,
            frame,
            stamp_ns,
        }
    }

    #[test]
    fn rates_come_from_successive_heartbeats_and_restarts_from_pid_changes() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.set_time(1);
        m.status(&status(
            Stage::Controller,
            STATUS_RUNNING,
            10,
            1000,
            1_000_000_000,
        ));
        m.status(&status(
            Stage::Controller,
            STATUS_RUNNING,
            10,
            1100,
            1_100_000_000,
        ));
        let c = &m.snapshot().stages[Stage::Controller as usize];
        assert!((c.rate_hz - 1000.0).abs() < 1e-6, "{c:?}");
        assert_eq!(c.restarts, 0);
        m.status(&status(
            Stage::Controller,
            STATUS_READY,
            11,
            1150,
            1_200_000_000,
        ));
        assert_eq!(m.snapshot().stages[Stage::Controller as usize].restarts, 1);
    }

    #[test]
    fn a_stage_without_heartbeat_shows_silent() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.set_time(5);
        m.status(&status(Stage::Fdd, STATUS_RUNNING, 3, 10, 5));
        assert_eq!(m.snapshot().stages[Stage::Fdd as usize].state, "running");
        m.set_time(5 + 2 * SILENT_AFTER_NS);
        assert_eq!(m.snapshot().stages[Stage::Fdd as usize].state, "silent");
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
        assert!(render_text(&m.snapshot()).contains("failed motors [1, 3]"));
    }

    #[test]
    fn plant_telemetry_charges_deadline_misses_to_each_stage() {
        let mut m = MonitorState::new("r", "s", "sta", "realtime");
        m.telemetry(&Telemetry {
            stage: Stage::Plant as u32,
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
