//! A [`Snapshot`] as output lines: readable text ([`render_text`]) or one JSON object
//! ([`render_json`]); the full-screen view renders it in [`super::tui`].

use std::fmt::Write as _;

use super::snapshot::Snapshot;

/// The snapshot as readable text: the run, a table of the stages, the vehicle, the five most
/// recent events (newest first).
pub fn render_text(s: &Snapshot) -> String {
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
            st.state.name(),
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
    for e in s.events.iter().rev().take(5) {
        let _ = writeln!(out, "{:>10.3} s  {:<10} {}", e.t_s, e.kind.name(), e.text);
    }
    out
}

/// The snapshot as one line of JSON (the fields of `docs/monitor.md`, "The JSON snapshot").
pub fn render_json(s: &Snapshot) -> serde_json::Result<String> {
    serde_json::to_string(s)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::snapshot::{EventClass, EventView, StageState, StageView, VehicleView};

    fn snapshot() -> Snapshot {
        Snapshot {
            run_id: "r1".to_string(),
            scenario: "total-loss".to_string(),
            method: "hybrid".to_string(),
            mode: "realtime".to_string(),
            stages: vec![StageView {
                name: "fdd".to_string(),
                state: StageState::Restarting,
                pid: 42,
                ..StageView::default()
            }],
            vehicle: VehicleView {
                error_m: 0.003,
                failed_motors: vec![1, 3],
                ..VehicleView::default()
            },
            events: vec![EventView {
                t_s: 75.0,
                frame: 75_000,
                kind: EventClass::Fault,
                motor: Some(1),
                text: "motor 1 loss 1.00 (scenario)".to_string(),
                ..EventView::default()
            }],
            rejected_events: 0,
        }
    }

    #[test]
    fn the_text_shows_the_run_the_stages_the_vehicle_and_the_events() {
        let text = render_text(&snapshot());
        assert!(
            text.starts_with("run r1 · total-loss · hybrid · realtime\n"),
            "{text}"
        );
        assert!(text.contains("fdd        restarting      42"), "{text}");
        assert!(
            text.contains("error 3.0 mm, failed motors [1, 3]"),
            "{text}"
        );
        assert!(
            text.contains("75.000 s  fault      motor 1 loss 1.00 (scenario)"),
            "{text}"
        );
    }

    #[test]
    fn the_json_is_one_line_with_the_labels_as_strings() {
        let json = render_json(&snapshot()).unwrap();
        assert!(!json.contains('\n'));
        let v: serde_json::Value = serde_json::from_str(&json).unwrap();
        assert_eq!(v["stages"][0]["state"], "restarting");
        assert_eq!(v["events"][0]["kind"], "fault");
        assert_eq!(v["events"][0]["motor"], 1);
        assert!(v["events"][0].get("stage").is_none());
    }
}
