//! The monitor's connection to a live run and its output loops (text/JSON lines, or the TUI).

use std::io::Write as _;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use octo_runtime::bus::{Bus, BusError, Inbox};
use octo_runtime::clock::monotonic_ns;
use octo_supervisor::LiveRun;
use ratatui::crossterm::event;
use shared_types::messages::{
    Event, FaultEstimate, MotorCommand, StateSample, Status, Telemetry, VirtualInput, topics,
};

use super::state::MonitorState;
use super::text::{render_json, render_text};
use super::tui::{Action, UiState, action_for, draw};

/// Subscribers to everything the monitor shows. Read-only: it publishes nothing, and every
/// topic drops the oldest sample of a full queue, so a slow or stopped monitor holds no stage
/// back. Dropping it detaches.
pub struct Source {
    status: Inbox<Status>,
    telemetry: Inbox<Telemetry>,
    state: Inbox<StateSample>,
    virtual_input: Inbox<VirtualInput>,
    fault_estimate: Inbox<FaultEstimate>,
    motor_command: Inbox<MotorCommand>,
    events: Inbox<Event>,
    _bus: Bus,
}

impl Source {
    /// Joins the run's namespace as one more iceoryx2 node and subscribes.
    pub fn attach(run: &LiveRun) -> Result<Self, BusError> {
        octo_runtime::bus::quiet_iceoryx2_logs();
        let bus = Bus::join(&run.namespace, "octo-monitor")?;
        Ok(Self {
            status: bus.inbox(topics::STATUS)?,
            telemetry: bus.inbox(topics::TELEMETRY)?,
            state: bus.inbox(topics::STATE)?,
            virtual_input: bus.inbox(topics::VIRTUAL_INPUT)?,
            fault_estimate: bus.inbox(topics::FAULT_ESTIMATE)?,
            motor_command: bus.inbox(topics::MOTOR_COMMAND)?,
            events: bus.inbox(topics::EVENTS)?,
            _bus: bus,
        })
    }

    /// Feeds everything that arrived into `m`: every status, telemetry and event sample, and
    /// the newest of each frame topic.
    pub fn poll(&self, m: &mut MonitorState) -> Result<(), BusError> {
        m.set_time(monotonic_ns());
        while let Some(s) = self.status.next()? {
            m.status(&s);
        }
        while let Some(t) = self.telemetry.next()? {
            m.telemetry(&t);
        }
        while let Some(e) = self.events.next()? {
            m.event(&e);
        }
        if let Some(s) = self.state.latest()? {
            m.state(&s);
        }
        if let Some(x) = self.virtual_input.latest()? {
            m.virtual_input(&x);
        }
        if let Some(x) = self.fault_estimate.latest()? {
            m.fault_estimate(&x);
        }
        if let Some(x) = self.motor_command.latest()? {
            m.motor_command(&x);
        }
        Ok(())
    }
}

/// A new app state for `run`.
pub fn state_for(run: &LiveRun) -> MonitorState {
    let mut m = MonitorState::new(&run.run_id, &run.scenario, &run.method, &run.mode);
    m.set_rotor_speed_max(run.rotor_speed_max_rad_s);
    m
}

/// Heartbeats come every 100 ms: the first snapshot waits this long to have them all.
const WARM_UP: Duration = Duration::from_millis(350);

/// Prints snapshots (text or one JSON object per line) every `interval`, or one with `once`,
/// until the run ends, `interrupt` is set or stdout is closed.
pub fn print(
    run: &LiveRun,
    once: bool,
    json: bool,
    interval: Duration,
    interrupt: &AtomicBool,
) -> anyhow::Result<()> {
    match print_until_done(run, once, json, interval, interrupt) {
        // The reader went away (`octo monitor --follow --json | head -1`): detach quietly.
        Err(e)
            if e.downcast_ref::<std::io::Error>()
                .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe) =>
        {
            Ok(())
        }
        other => other,
    }
}

fn print_until_done(
    run: &LiveRun,
    once: bool,
    json: bool,
    interval: Duration,
    interrupt: &AtomicBool,
) -> anyhow::Result<()> {
    let source = Source::attach(run)?;
    let mut m = state_for(run);
    let mut next_print = Instant::now() + if once { WARM_UP } else { interval.max(WARM_UP) };
    let mut stdout = std::io::stdout().lock();
    loop {
        source.poll(&mut m)?;
        let done = m.finished() || !run.is_alive() || interrupt.load(Ordering::Relaxed);
        if Instant::now() >= next_print || done {
            next_print += interval;
            let snap = m.snapshot();
            if json {
                writeln!(stdout, "{}", render_json(&snap)?)?;
            } else {
                writeln!(stdout, "{}", render_text(&snap))?;
            }
            stdout.flush()?;
            if once || done {
                return Ok(());
            }
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The full-screen TUI, redrawn every `interval`, until `q` (or `interrupt`). When the run
/// ends the monitor detaches and keeps the last picture on screen.
pub fn tui(run: &LiveRun, interval: Duration, interrupt: &AtomicBool) -> anyhow::Result<()> {
    let mut source = Some(Source::attach(run)?);
    let mut m = state_for(run);
    let mut terminal = ratatui::try_init()?;
    let result = (|| -> anyhow::Result<()> {
        let mut ui = UiState::default();
        let mut snap = m.snapshot();
        let mut next_draw = Instant::now() + WARM_UP.min(interval);
        let mut last_alive_check = Instant::now();
        loop {
            if let Some(s) = &source {
                s.poll(&mut m)?;
                let gone = last_alive_check.elapsed() >= Duration::from_secs(1) && {
                    last_alive_check = Instant::now();
                    !run.is_alive()
                };
                if m.finished() || gone {
                    ui.ended = Some(if m.finished() {
                        "run over, detached · q to quit".to_string()
                    } else {
                        "supervisor gone, detached · q to quit".to_string()
                    });
                    source = None;
                    next_draw = Instant::now();
                }
            }
            if Instant::now() >= next_draw {
                if !ui.paused || source.is_none() {
                    snap = m.snapshot();
                }
                terminal.draw(|f| draw(f, &snap, &ui))?;
                next_draw = Instant::now() + interval;
            }
            if event::poll(Duration::from_millis(20))?
                && let event::Event::Key(key) = event::read()?
            {
                match action_for(key) {
                    Action::Quit => return Ok(()),
                    Action::TogglePause => {
                        ui.paused = !ui.paused;
                        next_draw = Instant::now();
                    }
                    Action::Nothing => {}
                }
            }
            if interrupt.load(Ordering::Relaxed) {
                return Ok(());
            }
        }
    })();
    ratatui::restore();
    result
}
