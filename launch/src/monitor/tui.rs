//! The terminal UI of `octo monitor` (ratatui): draws a [`Snapshot`] and maps keys to actions.
//! Both are pure functions of their inputs, so the screen is tested on ratatui's test backend;
//! the terminal loop that feeds them lives in [`super::attach`].

use ratatui::Frame;
use ratatui::crossterm::event::{KeyCode, KeyEvent, KeyEventKind, KeyModifiers};
use ratatui::layout::{Constraint, Layout, Rect};
use ratatui::style::{Color, Modifier, Style};
use ratatui::text::{Line, Span};
use ratatui::widgets::{Block, Cell, List, ListItem, Paragraph, Row, Table};

use super::snapshot::{EventClass, Snapshot, StageState, StageView};

/// What the UI shows besides the snapshot.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct UiState {
    /// The display is frozen (the monitor stays attached and keeps reading).
    pub paused: bool,
    /// Set when the run is over: why.
    pub ended: Option<String>,
}

/// What a key press asks for.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Action {
    Quit,
    TogglePause,
    Nothing,
}

/// The action of a key: `q`, Esc or Ctrl-C quit; `p` or space pause and resume.
pub fn action_for(key: KeyEvent) -> Action {
    if key.kind != KeyEventKind::Press {
        return Action::Nothing;
    }
    match key.code {
        KeyCode::Char('q') | KeyCode::Esc => Action::Quit,
        KeyCode::Char('c') if key.modifiers.contains(KeyModifiers::CONTROL) => Action::Quit,
        KeyCode::Char('p') | KeyCode::Char(' ') => Action::TogglePause,
        _ => Action::Nothing,
    }
}

/// The keys line at the bottom of the screen.
pub const KEYS: &str = " q quit   p pause/resume ";

fn state_style(state: StageState) -> Style {
    match state {
        StageState::Running | StageState::Finished => Style::new().fg(Color::Green),
        StageState::Ready | StageState::Starting | StageState::Restarting => {
            Style::new().fg(Color::Yellow)
        }
        StageState::Failed | StageState::Dead | StageState::Silent => {
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD)
        }
    }
}

fn stage_row(s: &StageView) -> Row<'static> {
    let misses = Cell::from(s.deadline_misses.to_string()).style(if s.deadline_misses > 0 {
        Style::new().fg(Color::Yellow)
    } else {
        Style::new()
    });
    let restarts = Cell::from(s.restarts.to_string()).style(if s.restarts > 0 {
        Style::new().fg(Color::Yellow)
    } else {
        Style::new()
    });
    Row::new(vec![
        Cell::from(s.name.clone()),
        Cell::from(s.state.name()).style(state_style(s.state)),
        Cell::from(s.pid.to_string()),
        Cell::from(s.frame.to_string()),
        Cell::from(format!("{:.0}", s.rate_hz)),
        Cell::from(format!("{:.0}", s.period_p50_us)),
        Cell::from(format!("{:.0}", s.period_p99_us)),
        Cell::from(format!("{:.0}", s.period_max_us)),
        Cell::from(format!("{:.1}", s.exec_p50_us)),
        Cell::from(format!("{:.1}", s.exec_p99_us)),
        misses,
        Cell::from(s.rejected_samples.to_string()),
        restarts,
    ])
}

fn stages_table(snap: &Snapshot) -> Table<'static> {
    let header = Row::new(vec![
        "stage", "state", "pid", "frame", "Hz", "period", "p99", "max", "exec p50", "p99",
        "misses", "refused", "restarts",
    ])
    .style(Style::new().add_modifier(Modifier::BOLD));
    let widths = [
        Constraint::Length(10),
        Constraint::Length(10),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(5),
        Constraint::Length(7),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(8),
        Constraint::Length(6),
        Constraint::Length(6),
        Constraint::Length(7),
        Constraint::Length(8),
    ];
    Table::new(snap.stages.iter().map(stage_row), widths)
        .header(header)
        .block(Block::bordered().title(" stages · period p50/p99/max and execution time in µs "))
}

/// A horizontal bar of `width` cells filled to `fraction` (clamped to 0..=1).
pub fn bar(fraction: f64, width: usize) -> String {
    let f = if fraction.is_finite() {
        fraction.clamp(0.0, 1.0)
    } else {
        0.0
    };
    let filled = (f * width as f64).round() as usize;
    let mut s = "█".repeat(filled);
    s.push_str(&"░".repeat(width - filled));
    s
}

fn deg(rad: f64) -> f64 {
    rad.to_degrees()
}

fn vehicle_lines(snap: &Snapshot, width: u16) -> Vec<Line<'static>> {
    let v = &snap.vehicle;
    let p = v.position_m;
    let r = v.position_ref_m;
    let a = v.attitude_rad;
    let ar = v.attitude_ref_rad;
    let failed = if v.failed_motors.is_empty() {
        Span::styled("none", Style::new().fg(Color::Green))
    } else {
        let list: Vec<String> = v.failed_motors.iter().map(|m| format!("M{m}")).collect();
        Span::styled(
            list.join(" "),
            Style::new().fg(Color::Red).add_modifier(Modifier::BOLD),
        )
    };
    let mut lines = vec![
        Line::from(vec![
            Span::raw("position error "),
            Span::styled(
                format!("{:.2} mm", v.error_m * 1000.0),
                Style::new().add_modifier(Modifier::BOLD),
            ),
        ]),
        Line::raw(format!(
            "position  {:>7.3} {:>7.3} {:>7.3} m",
            p[0], p[1], p[2]
        )),
        Line::raw(format!(
            "reference {:>7.3} {:>7.3} {:>7.3} m",
            r[0], r[1], r[2]
        )),
        Line::raw(format!(
            "attitude  {:>7.2} {:>7.2} {:>7.2} °",
            deg(a[0]),
            deg(a[1]),
            deg(a[2])
        )),
        Line::raw(format!(
            "reference {:>7.2} {:>7.2} {:>7.2} °",
            deg(ar[0]),
            deg(ar[1]),
            deg(ar[2])
        )),
        Line::from(vec![Span::raw("declared failed "), failed]),
        Line::raw("FDD residual / threshold (rad):"),
    ];
    let bar_width = usize::from(width.saturating_sub(38)).clamp(4, 30);
    for (axis, (res, th)) in ["roll ", "pitch", "yaw  "]
        .iter()
        .zip(v.residual_rad.iter().zip(v.threshold_rad.iter()))
    {
        let ratio = if *th > 0.0 { res.abs() / th } else { 0.0 };
        let over = ratio > 1.0;
        let style = if over {
            Style::new().fg(Color::Red)
        } else {
            Style::new().fg(Color::Cyan)
        };
        lines.push(Line::from(vec![
            Span::raw(format!(" {axis} {res:>+9.1e} / {th:<8.1e} ")),
            Span::styled(bar(ratio, bar_width), style),
            Span::styled(if over { " over" } else { "" }, style),
        ]));
    }
    lines
}

fn rotor_lines(snap: &Snapshot, width: u16) -> Vec<Line<'static>> {
    let v = &snap.vehicle;
    let bar_width = usize::from(width.saturating_sub(30)).clamp(4, 40);
    (0..8)
        .map(|i| {
            let motor = i as u8 + 1;
            let failed = v.failed_motors.contains(&motor);
            let w = v.rotor_speed_rad_s[i];
            let style = if failed {
                Style::new().fg(Color::Red)
            } else {
                Style::new().fg(Color::Green)
            };
            Line::from(vec![
                Span::raw(format!("M{motor} ")),
                Span::styled(bar(w / v.rotor_speed_max_rad_s, bar_width), style),
                Span::raw(format!(" {w:>5.0} cmd {:>5.0}", v.rotor_cmd_rad_s[i])),
                Span::styled(
                    if failed { " FAILED" } else { "" },
                    style.add_modifier(Modifier::BOLD),
                ),
            ])
        })
        .collect()
}

fn event_items(snap: &Snapshot, rows: usize) -> Vec<ListItem<'static>> {
    if snap.events.is_empty() {
        return vec![ListItem::new("no injections, faults or incidents yet")];
    }
    snap.events
        .iter()
        .rev()
        .take(rows)
        .map(|e| {
            let style = match e.kind {
                EventClass::Incident => Style::new().fg(Color::Red),
                EventClass::Restart | EventClass::Isolation => Style::new().fg(Color::Yellow),
                EventClass::Injection | EventClass::Fault | EventClass::Reset => {
                    Style::new().fg(Color::Magenta)
                }
            };
            ListItem::new(Line::from(vec![
                Span::raw(format!("{:>10.3} s  ", e.t_s)),
                Span::styled(format!("{:<10}", e.kind.name()), style),
                Span::raw(e.text.clone()),
            ]))
        })
        .collect()
}

/// Draws the whole screen.
pub fn draw(frame: &mut Frame, snap: &Snapshot, ui: &UiState) {
    let [title, stages, middle, events, keys] = Layout::vertical([
        Constraint::Length(1),
        Constraint::Length(7),
        Constraint::Length(12),
        Constraint::Min(3),
        Constraint::Length(1),
    ])
    .areas(frame.area());
    let header = format!(
        " octo monitor · run {} · {} · {} · {} · t = {:.3} s",
        snap.run_id, snap.scenario, snap.method, snap.mode, snap.vehicle.t_s
    );
    frame.render_widget(
        Paragraph::new(header).style(Style::new().add_modifier(Modifier::BOLD)),
        title,
    );
    frame.render_widget(stages_table(snap), stages);
    let [left, right]: [Rect; 2] =
        Layout::horizontal([Constraint::Percentage(50), Constraint::Percentage(50)]).areas(middle);
    frame.render_widget(
        Paragraph::new(vehicle_lines(snap, left.width)).block(Block::bordered().title(" vehicle ")),
        left,
    );
    frame.render_widget(
        Paragraph::new(rotor_lines(snap, right.width))
            .block(Block::bordered().title(" rotor speed (rad/s) ")),
        right,
    );
    let rows = usize::from(events.height.saturating_sub(2));
    frame.render_widget(
        List::new(event_items(snap, rows))
            .block(Block::bordered().title(" recent injections, faults and incidents ")),
        events,
    );
    let mut footer = vec![Span::styled(
        KEYS,
        Style::new().add_modifier(Modifier::REVERSED),
    )];
    if ui.paused {
        footer.push(Span::styled(
            "  PAUSED (still attached)",
            Style::new().fg(Color::Yellow).add_modifier(Modifier::BOLD),
        ));
    }
    if let Some(why) = &ui.ended {
        footer.push(Span::styled(
            format!("  {why}"),
            Style::new().fg(Color::Cyan).add_modifier(Modifier::BOLD),
        ));
    }
    frame.render_widget(Paragraph::new(Line::from(footer)), keys);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::monitor::snapshot::{EventView, VehicleView};
    use ratatui::Terminal;
    use ratatui::backend::TestBackend;

    /// The screen as lines of text.
    fn screen(snap: &Snapshot, ui: &UiState, width: u16, height: u16) -> Vec<String> {
        let mut terminal = Terminal::new(TestBackend::new(width, height)).unwrap();
        terminal.draw(|f| draw(f, snap, ui)).unwrap();
        let buffer = terminal.backend().buffer().clone();
        (0..height)
            .map(|y| {
                (0..width)
                    .map(|x| buffer[(x, y)].symbol().to_string())
                    .collect::<String>()
            })
            .collect()
    }

    fn line_with<'a>(lines: &'a [String], needle: &str) -> &'a str {
        lines
            .iter()
            .find(|l| l.contains(needle))
            .unwrap_or_else(|| panic!("no line with {needle:?} in\n{}", lines.join("\n")))
    }

    fn snapshot() -> Snapshot {
        let stage = |name: &str, state: StageState, misses: u64, restarts: u32| StageView {
            name: name.to_string(),
            state,
            pid: 4242,
            frame: 12_345,
            rate_hz: 1000.0,
            period_p50_us: 1000.0,
            period_p99_us: 1850.0,
            period_max_us: 66_000.0,
            exec_p50_us: 3.5,
            exec_p99_us: 9.25,
            deadline_misses: misses,
            rejected_samples: 0,
            restarts,
        };
        let mut rotor = [500.0; 8];
        rotor[2] = 0.0;
        Snapshot {
            run_id: "20261212-1-abc".to_string(),
            scenario: "total-loss".to_string(),
            method: "hybrid".to_string(),
            mode: "realtime".to_string(),
            stages: vec![
                stage("plant", StageState::Running, 3, 0),
                stage("controller", StageState::Restarting, 17, 1),
                stage("fdd", StageState::Running, 0, 0),
                stage("allocator", StageState::Running, 0, 0),
            ],
            vehicle: VehicleView {
                frame: 12_345,
                t_s: 12.345,
                error_m: 0.0042,
                rotor_speed_rad_s: rotor,
                rotor_speed_max_rad_s: 1000.0,
                residual_rad: [0.02, -0.001, 0.0],
                threshold_rad: [0.0096, 0.0096, 0.00042],
                failed_motors: vec![3],
                ..VehicleView::default()
            },
            events: vec![
                EventView {
                    t_s: 10.0,
                    frame: 10_000,
                    kind: EventClass::Injection,
                    motor: Some(3),
                    text: "motor 3 loss 1.00 (injected)".to_string(),
                    ..EventView::default()
                },
                EventView {
                    t_s: 10.051,
                    frame: 10_051,
                    kind: EventClass::Isolation,
                    motor: Some(3),
                    text: "FDD declared motor 3 failed".to_string(),
                    ..EventView::default()
                },
            ],
            rejected_events: 0,
        }
    }

    #[test]
    fn the_screen_shows_every_stage_with_its_figures() {
        let lines = screen(&snapshot(), &UiState::default(), 120, 40);
        assert!(line_with(&lines, "octo monitor").contains("t = 12.345 s"));
        for name in ["plant", "controller", "fdd", "allocator"] {
            let row = line_with(&lines, &format!("│{name} "));
            assert!(row.contains("12345"), "{row}");
            assert!(row.contains("1850"), "{row}");
            assert!(row.contains("66000"), "{row}");
        }
        let controller = line_with(&lines, "│controller");
        assert!(controller.contains("restarting"), "{controller}");
        assert!(controller.contains(" 17 "), "{controller}");
    }

    #[test]
    fn failed_motors_are_marked_and_rotor_bars_scale_with_speed() {
        let lines = screen(&snapshot(), &UiState::default(), 120, 40);
        let m3 = line_with(&lines, "M3 ");
        assert!(m3.contains("FAILED"), "{m3}");
        assert!(!m3.contains('█'), "a stopped rotor has an empty bar: {m3}");
        let m1 = line_with(&lines, "M1 ");
        assert!(!m1.contains("FAILED"), "{m1}");
        let full = m1.matches('█').count();
        let empty = m1.matches('░').count();
        assert_eq!(full, empty, "500 of 1000 rad/s is half a bar: {m1}");
        assert!(line_with(&lines, "declared failed").contains("M3"));
    }

    #[test]
    fn residuals_over_their_threshold_are_flagged() {
        let lines = screen(&snapshot(), &UiState::default(), 120, 40);
        assert!(line_with(&lines, " roll ").contains("over"));
        assert!(!line_with(&lines, " pitch ").contains("over"));
    }

    #[test]
    fn recent_events_come_newest_first_and_keys_are_shown() {
        let lines = screen(&snapshot(), &UiState::default(), 120, 40);
        let injection = lines
            .iter()
            .position(|l| l.contains("loss 1.00 (injected)"));
        let isolation = lines
            .iter()
            .position(|l| l.contains("declared motor 3 failed"));
        assert!(isolation.unwrap() < injection.unwrap());
        let keys = line_with(&lines, "q quit");
        assert!(keys.contains("p pause"));
        assert!(!keys.contains("PAUSED"));
    }

    #[test]
    fn pause_and_end_of_run_are_shown() {
        let ui = UiState {
            paused: true,
            ended: Some("run finished".to_string()),
        };
        let lines = screen(&snapshot(), &ui, 120, 40);
        let keys = line_with(&lines, "q quit");
        assert!(keys.contains("PAUSED"), "{keys}");
        assert!(keys.contains("run finished"), "{keys}");
    }

    #[test]
    fn a_small_terminal_does_not_panic() {
        for (w, h) in [(20, 5), (80, 24), (1, 1)] {
            let _ = screen(&snapshot(), &UiState::default(), w, h);
        }
    }

    #[test]
    fn keys_map_to_actions() {
        let key = |code| KeyEvent::new(code, KeyModifiers::NONE);
        assert_eq!(action_for(key(KeyCode::Char('q'))), Action::Quit);
        assert_eq!(action_for(key(KeyCode::Esc)), Action::Quit);
        assert_eq!(
            action_for(KeyEvent::new(KeyCode::Char('c'), KeyModifiers::CONTROL)),
            Action::Quit
        );
        assert_eq!(action_for(key(KeyCode::Char('p'))), Action::TogglePause);
        assert_eq!(action_for(key(KeyCode::Char('x'))), Action::Nothing);
        let mut release = key(KeyCode::Char('q'));
        release.kind = KeyEventKind::Release;
        assert_eq!(action_for(release), Action::Nothing);
    }

    #[test]
    fn bars_fill_in_proportion_and_survive_bad_values() {
        assert_eq!(bar(0.5, 4), "██░░");
        assert_eq!(bar(2.0, 3), "███");
        assert_eq!(bar(f64::NAN, 2), "░░");
        assert_eq!(bar(-1.0, 2), "░░");
    }
}
