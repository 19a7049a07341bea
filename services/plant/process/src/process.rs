//! The plant's process loop over the runtime (see `main.rs`).

use octo_flightlog::messages::StageTiming;
use octo_flightlog::record::Clocks;
use octo_flightlog::writer::{LogThread, McapLog, QueuePolicy};
use octo_flightlog::{Closing, FrameRecord, LogItem, RunInfo};
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use octo_plant::Plant;
use octo_plant::recorder::FlightRecorder;
use octo_plant::timeseries::TimeseriesWriter;
use octo_runtime::bus::{EventOutbox, Inbox, Outbox};
use octo_runtime::clock::{monotonic_ns, sleep_until_ns};
use octo_runtime::deadline::{attribute, delivery};
use octo_runtime::service::{ServiceContext, ServiceError};
use octo_runtime::spec::Mode;
use octo_runtime::spec::RunSpec;
use octo_runtime::stage::{Arrival, Guard, Injections, arrival};
use octo_runtime::wait::Flow;
use shared_types::flight::Flight;
use shared_types::messages::{
    Event, EventKind, INJECT_NOW, Injection, InjectionKind, Stage, Validate,
};
use shared_types::messages::{
    FaultEstimate, Framed, LifecycleState, MotorCommand, StateSample, VirtualInput, topics,
};
use shared_types::metrics::ComputeCost;
use shared_types::metrics::InjectionRecord;
use shared_types::run_folder::{PlantRecord, RunFolder, RunFolderError};
use shared_types::scenario::{FailureMode, Fault};

/// Lockstep: how long the plant waits for a frame's command before publishing its state again.
const REPUBLISH_AFTER_NS: u64 = 50_000_000;

/// Lockstep: how long the plant waits, once a frame's command has come, for that frame's
/// virtual input and estimate to reach it too. A publisher delivers to its subscribers one
/// after the other, so the allocator's copy can be answered before the plant's copy lands;
/// the record (and the flight log) would then hold the previous frame's. They are normally
/// there already; a stage that died is not waited for longer than this.
const INPUTS_GRACE_NS: u64 = 20_000_000;

/// The frame's inputs from the other stages, as last seen. The virtual input and the fault
/// estimate only feed the flight record (the allocator, which controls with them, refuses and
/// counts invalid ones); an invalid one is replaced by the last good one here without being
/// counted twice.
struct Inputs {
    cmd: Inbox<MotorCommand>,
    u: Inbox<VirtualInput>,
    e: Inbox<FaultEstimate>,
    last_u: VirtualInput,
    last_e: FaultEstimate,
    /// The newest virtual input and estimate at or before the frame, valid or not (what the
    /// flight log keeps: what was sent).
    raw_u: Option<VirtualInput>,
    raw_e: Option<FaultEstimate>,
    pending_cmd: Option<MotorCommand>,
    /// Lockstep: when the pending command was first seen waiting for its frame's other
    /// inputs ([`INPUTS_GRACE_NS`]).
    command_seen_ns: Option<u64>,
    injections: Inbox<Injection>,
    /// Injections waiting for their frame.
    pending_injections: Vec<Injection>,
}

impl Inputs {
    /// Drains the virtual inputs and estimates, keeping the newest at or before `frame`.
    fn catch_up(&mut self, frame: u64) -> Result<(), ServiceError> {
        while let Some(u) = self.u.next()? {
            if u.header.frame <= frame {
                self.raw_u = Some(u);
                if u.validate().is_ok() {
                    self.last_u = u;
                }
            }
        }
        while let Some(e) = self.e.next()? {
            if e.header.frame <= frame {
                self.raw_e = Some(e);
                if e.validate().is_ok() {
                    self.last_e = e;
                }
            }
        }
        Ok(())
    }

    /// True when the virtual input and the estimate of `frame` have come (drained by
    /// [`Inputs::catch_up`]).
    fn have_frame(&self, frame: u64) -> bool {
        self.raw_u.is_some_and(|u| u.header.frame == frame)
            && self.raw_e.is_some_and(|e| e.header.frame == frame)
    }

    /// The motor command of `frame` if it has come (older ones are dropped; one of a frame
    /// not reached yet is refused and counted in `rejected`).
    fn command_for(
        &mut self,
        frame: u64,
        rejected: &mut u64,
    ) -> Result<Option<MotorCommand>, ServiceError> {
        while let Some(c) = self.cmd.next()? {
            match arrival(frame, c.header.frame) {
                Arrival::Due => self.pending_cmd = Some(c),
                Arrival::Late => {}
                Arrival::Ahead => {
                    *rejected += 1;
                    tracing::warn!(
                        frame,
                        command_frame = c.header.frame,
                        "refused a motor command of a frame not reached yet"
                    );
                }
            }
        }
        Ok(self.pending_cmd.take_if(|c| c.header.frame == frame))
    }
}

/// The plant's state between frames.
struct Flying {
    plant: Plant,
    recorder: FlightRecorder,
    state_out: Outbox<StateSample>,
    guard: Guard<MotorCommand>,
    hold: [f64; ROTOR_COUNT],
    injections: Injections,
    published_ns: u64,
    last_state: StateSample,
    frames: u64,
    done: bool,
    /// Real time: every deadline miss, up to [`LEDGER_CAPACITY`], to `deadline-misses.csv`.
    ledger: MissLedger,
    /// Injections applied, up to [`MAX_INJECTIONS`].
    injected: Vec<InjectionRecord>,
    /// Events for monitors: injections applied and the scenario's faults as they begin.
    events: EventOutbox,
    /// The flight log (`--log full`), and the run's events it records (every stage's, the
    /// supervisor's incidents and restarts, and this process's own).
    log: Option<LogThread>,
    events_in: Inbox<Event>,
    telemetry_in: Inbox<shared_types::messages::Telemetry>,
    /// `timeseries.csv`, written as the run flies (`--log summary` and `full`): the recorder
    /// keeps no rows ([`FlightRecorder::keep_bounded`]).
    timeseries: Option<TimeseriesWriter>,
}

/// Most injections one run takes.
const MAX_INJECTIONS: usize = 64;

/// Deadline misses listed individually in `deadline-misses.csv` (counts are never capped).
const LEDGER_CAPACITY: usize = 100_000;

impl Flying {
    /// Starts frame k: hashes it, checks for a crash, publishes its state.
    fn begin(&mut self, ctx: &mut ServiceContext) -> Result<(), ServiceError> {
        if self.plant.frame() >= self.frames || !self.recorder.begin_frame(&self.plant) {
            self.done = true;
            return Ok(());
        }
        // The scenario's faults that begin with this frame's step, for monitors.
        for (start, f) in self.plant.faults_due() {
            let base = Event {
                kind: EventKind::Fault.code(),
                stage: Stage::Plant.code(),
                frame: *start,
                motor: u32::from(f.motor),
                ..Event::default()
            };
            if let Some(l) = f.loss {
                self.events.publish(Event {
                    code: InjectionKind::Loss.code(),
                    value: l,
                    ..base
                });
            }
            if let Some(n) = f.noise_sigma_rad_s {
                self.events.publish(Event {
                    code: InjectionKind::Noise.code(),
                    value: n,
                    ..base
                });
            }
        }
        // Hand the event history to monitors that attached since (every 100 ms of run time).
        if self.plant.frame().is_multiple_of(100) {
            self.events.update_connections();
        }
        let mut y = self.plant.measure();
        if self.injections.apply(self.plant.frame()) {
            y.poison();
        }
        let now = monotonic_ns();
        y.header.origin_stamp_ns = now;
        y.header.publish_stamp_ns = now;
        self.published_ns = now;
        self.last_state = y;
        self.state_out.send(y)?;
        ctx.tick(self.plant.frame());
        Ok(())
    }

    /// Applies the injections due at this frame boundary (the step from k to k+1 flies with
    /// them) and records them.
    fn apply_injections(
        &mut self,
        ctx: &mut ServiceContext,
        inputs: &mut Inputs,
    ) -> Result<(), ServiceError> {
        while let Some(i) = inputs.injections.next()? {
            // The same check `octo inject` made: an unknown kind, a motor out of range or a
            // frame beyond the run is refused and counted, never truncated or taken for
            // "clear".
            if let Err(e) = i.check_for_run(self.frames) {
                ctx.timing.rejected_samples += 1;
                tracing::warn!(seq = i.seq, "refused an injection: {e}");
                continue;
            }
            if inputs.pending_injections.len() < MAX_INJECTIONS {
                inputs.pending_injections.push(i);
            }
        }
        let k = self.plant.frame();
        let mut idx = 0;
        while idx < inputs.pending_injections.len() {
            let i = inputs.pending_injections[idx];
            if i.at_frame != INJECT_NOW && i.at_frame > k {
                idx += 1;
                continue;
            }
            inputs.pending_injections.swap_remove(idx);
            // Checked on receipt: the kind is known and the motor is 1..=8.
            let (Ok(kind), Ok(index)) = (i.kind(), i.motor_index()) else {
                continue;
            };
            let motor = (index + 1) as u8;
            let (loss, noise) = match kind {
                InjectionKind::Loss => (Some(i.value), None),
                InjectionKind::Noise => (None, Some(i.value)),
                InjectionKind::Clear => (None, None),
            };
            self.plant.inject(motor, loss, noise);
            self.events.publish(Event {
                kind: EventKind::Injection.code(),
                stage: Stage::Plant.code(),
                frame: k,
                motor: u32::from(motor),
                code: kind.code(),
                value: i.value,
                ..Event::default()
            });
            tracing::info!(
                frame = k,
                motor,
                kind = kind.name(),
                value = i.value,
                "applied an injected fault"
            );
            if self.injected.len() < MAX_INJECTIONS {
                self.injected.push(InjectionRecord {
                    requested_t_s: (i.at_frame != INJECT_NOW)
                        .then_some(i.at_frame as f64 * FRAME_PERIOD_S),
                    applied_frame: k,
                    motor,
                    kind,
                    value: if kind == InjectionKind::Clear {
                        0.0
                    } else {
                        i.value
                    },
                });
            }
        }
        Ok(())
    }

    /// Lockstep: publishes the current frame's state again when its command is overdue by
    /// [`REPUBLISH_AFTER_NS`], so a restarted stage (which only sees samples sent after it
    /// subscribed) can pick the frame up. Stages that handled the frame ignore the copy.
    fn republish_if_stuck(&mut self) -> Result<(), ServiceError> {
        let now = monotonic_ns();
        if now.saturating_sub(self.published_ns) >= REPUBLISH_AFTER_NS {
            self.published_ns = now;
            self.state_out.send(self.last_state)?;
        }
        Ok(())
    }

    /// Ends frame k with `cmd` (None: missed, hold the last good command) and steps to k+1.
    fn end(
        &mut self,
        ctx: &mut ServiceContext,
        inputs: &mut Inputs,
        cmd: Option<MotorCommand>,
    ) -> Result<(), ServiceError> {
        let k = self.plant.frame();
        let t0 = monotonic_ns();
        match cmd.and_then(|c| self.guard.admit(c, &mut ctx.timing.rejected_samples)) {
            Some(c) => {
                ctx.timing.latency.record_ns(
                    c.header
                        .publish_stamp_ns
                        .saturating_sub(c.header.origin_stamp_ns),
                );
                self.hold = c.rotor_speed_cmd_rad_s;
            }
            None => ctx.timing.deadline_misses += u64::from(cmd.is_none()),
        }
        inputs.catch_up(k)?;
        self.apply_injections(ctx, inputs)?;
        let mut missed = 0u32;
        if ctx.spec.mode == Mode::Realtime {
            let charged = attribute(
                k,
                self.published_ns,
                t0,
                delivery(&inputs.last_u),
                delivery(&inputs.last_e),
                cmd.as_ref().and_then(delivery),
                &ctx.spec.brief.deadlines,
            );
            for (stage, charged) in Stage::ALL.into_iter().zip(charged) {
                if charged {
                    missed |= 1 << stage.code();
                    ctx.timing.attributed_misses[stage as usize] += 1;
                    let total: u64 = ctx.timing.attributed_misses.iter().sum();
                    self.ledger.push(k, stage);
                    if total <= 5 || total.is_power_of_two() {
                        tracing::warn!(
                            frame = k,
                            stage = stage.name(),
                            misses = total,
                            "deadline miss"
                        );
                    }
                }
            }
        }
        self.recorder
            .record(&self.plant, &inputs.last_u, &inputs.last_e, &self.hold);
        for row in self.recorder.take_rows() {
            if let Some(w) = self.timeseries.as_mut() {
                w.push(row);
            }
        }
        if self.log.is_some() {
            self.log_frame(ctx, inputs, cmd.as_ref(), t0, missed)?;
        }
        self.plant.step(&self.hold);
        ctx.timing.exec.record_ns(monotonic_ns() - t0);
        Ok(())
    }

    /// Hands frame k to the flight log: what the stages sent for it, their timing, the
    /// events since the last frame. Copies only: the log's thread encodes and writes.
    fn log_frame(
        &mut self,
        ctx: &ServiceContext,
        inputs: &Inputs,
        cmd: Option<&MotorCommand>,
        t0: u64,
        missed: u32,
    ) -> Result<(), ServiceError> {
        let Some(log) = self.log.as_mut() else {
            return Ok(());
        };
        let realtime = ctx.spec.mode == Mode::Realtime;
        let mono_ns = monotonic_ns();
        let wall_ns = if realtime { wall_clock_ns() } else { 0 };
        while let Some(e) = self.events_in.next()? {
            log.send(LogItem::Event(e, wall_ns));
        }
        while let Some(t) = self.telemetry_in.next()? {
            log.send(LogItem::Telemetry(t, wall_ns));
        }
        let k = self.plant.frame();
        let state_ns = self.last_state.header.publish_stamp_ns;
        let since = |h: &shared_types::messages::Header, from_ns: u64| {
            if h.frame == k && h.publish_stamp_ns >= from_ns {
                (h.publish_stamp_ns - from_ns) as f64 / 1e3
            } else {
                f64::NAN
            }
        };
        let u = inputs.raw_u.unwrap_or_default();
        let e = inputs.raw_e.unwrap_or_default();
        let timing = StageTiming {
            controller_us: since(&u.header, state_ns),
            fdd_us: since(&e.header, state_ns),
            allocator_us: cmd.map_or(f64::NAN, |c| {
                since(
                    &c.header,
                    u.header.publish_stamp_ns.max(e.header.publish_stamp_ns),
                )
            }),
            state_to_command_us: cmd.map_or(f64::NAN, |c| since(&c.header, state_ns)),
            plant_exec_us: mono_ns.saturating_sub(t0) as f64 / 1e3,
            missed_mask: missed,
            header: shared_types::messages::Header::default(),
        };
        let record = FrameRecord::of(
            &self.plant,
            &self.last_state,
            inputs.raw_u.as_ref(),
            inputs.raw_e.as_ref(),
            cmd,
            &self.hold,
            Some(timing),
            Clocks { wall_ns, mono_ns },
        );
        log.send(LogItem::Frame(record));
        Ok(())
    }
}

/// The plant process: see the crate's `main.rs`.
pub fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let spec = ctx.spec.clone();
    let drawn = RunFolder::at(&spec.run_dir).read_flight()?;
    let scenario = &drawn.scenario;
    let plant = Plant::for_flight(&drawn).map_err(|e| ServiceError::build(Stage::Plant, e))?;
    let folder = RunFolder::at(&spec.run_dir);
    // Bounded memory however long the run: the time series is written as it comes, the
    // per-frame errors the fault reports need are spilled to an unlinked scratch file.
    let mut recorder = FlightRecorder::new(scenario);
    recorder.keep_bounded(scratch_file(&spec.run_dir));
    let timeseries = if spec.log.writes_timeseries() {
        let path = folder.file(RunFolder::TIMESERIES);
        Some(
            TimeseriesWriter::create(&path).map_err(|source| RunFolderError::Io {
                action: "create",
                path,
                source,
            })?,
        )
    } else {
        None
    };
    let mut flight = Flying {
        hold: plant.state().rotor_speed_rad_s,
        plant,
        recorder,
        state_out: ctx.bus.outbox(topics::STATE)?,
        guard: Guard::default(),
        injections: Injections::of(ctx),
        published_ns: 0,
        last_state: StateSample::default(),
        ledger: if spec.mode == Mode::Realtime {
            let path = folder.file(RunFolder::DEADLINE_MISSES);
            MissLedger::create(&path).map_err(|source| RunFolderError::Io {
                action: "create",
                path,
                source,
            })?
        } else {
            MissLedger::default()
        },
        injected: Vec::with_capacity(MAX_INJECTIONS),
        events: EventOutbox::open(&ctx.bus)?,
        log: open_log(&spec, &drawn),
        events_in: ctx.bus.inbox(topics::EVENTS)?,
        telemetry_in: ctx.bus.inbox(topics::TELEMETRY)?,
        frames: scenario.frames(),
        done: false,
        timeseries,
    };
    // The writers' threads run at normal priority: SCHED_FIFO is the loop's alone.
    if spec.sched_fifo_priority.is_some() {
        for r in octo_runtime::realtime::demote_other_threads() {
            tracing::warn!("real-time setup: {r}");
        }
    }
    let mut inputs = Inputs {
        cmd: ctx.bus.inbox(topics::MOTOR_COMMAND)?,
        u: ctx.bus.inbox(topics::VIRTUAL_INPUT)?,
        e: ctx.bus.inbox(topics::FAULT_ESTIMATE)?,
        last_u: VirtualInput::default(),
        last_e: FaultEstimate::default(),
        raw_u: None,
        raw_e: None,
        pending_cmd: None,
        command_seen_ns: None,
        injections: ctx.bus.inbox(topics::INJECTION)?,
        pending_injections: Vec::with_capacity(MAX_INJECTIONS),
    };
    let Some(start_ns) = ctx.wait_for_start()? else {
        ctx.finish(LifecycleState::Finished);
        return Ok(());
    };
    let stopped = match spec.mode {
        Mode::Lockstep => {
            sleep_until_ns(start_ns);
            lockstep(ctx, &mut flight, &mut inputs)?
        }
        Mode::Realtime => realtime(ctx, &mut flight, &mut inputs, start_ns)?,
    };
    let wall_s = monotonic_ns().saturating_sub(start_ns) as f64 / 1e9;
    if stopped {
        tracing::warn!(
            frame = flight.plant.frame(),
            "stopped before the end of the run"
        );
    }
    let injected_faults: Vec<Fault> = flight
        .injected
        .iter()
        .filter(|i| i.kind != InjectionKind::Clear)
        .map(|i| Fault {
            t_s: i.applied_frame as f64 * FRAME_PERIOD_S,
            motor: i.motor,
            loss: (i.kind == InjectionKind::Loss).then_some(i.value),
            noise_sigma_rad_s: (i.kind == InjectionKind::Noise).then_some(i.value),
            mode: FailureMode::Effectiveness,
        })
        .collect();
    let mut record = flight.recorder.finish_with(
        &drawn,
        spec.brief.method,
        &flight.plant,
        ComputeCost::default(),
        &injected_faults,
    );
    record.summary.injections = flight.injected.clone();
    if let Some(log) = flight.log.take() {
        match log.finish(Closing {
            digest: record.summary.trajectory_digest.clone(),
            frames: flight.plant.frame(),
        }) {
            Ok(stats) => tracing::info!(
                frames = stats.frames,
                dropped = stats.dropped_frames,
                bytes = stats.bytes,
                "wrote flight.mcap"
            ),
            Err(e) => tracing::error!("the flight log is incomplete: {e}"),
        }
    }
    if let Some(w) = flight.timeseries.take() {
        w.finish().map_err(|e| RunFolderError::Timeseries {
            path: folder.file(RunFolder::TIMESERIES),
            source: Box::new(e),
        })?;
    }
    if spec.mode == Mode::Realtime {
        let path = folder.file(RunFolder::DEADLINE_MISSES);
        std::mem::take(&mut flight.ledger)
            .finish()
            .map_err(|source| RunFolderError::Io {
                action: "write",
                path,
                source,
            })?;
    }
    folder.write_plant_record(&PlantRecord {
        summary: record.summary,
        detections: record.detections,
        wall_s,
    })?;
    ctx.finish(LifecycleState::Finished);
    Ok(())
}

/// Lockstep: each frame waits for its motor command. Returns true when stopped early.
fn lockstep(
    ctx: &mut ServiceContext,
    flight: &mut Flying,
    inputs: &mut Inputs,
) -> Result<bool, ServiceError> {
    let mut failure = None;
    let mut stopped = false;
    flight.begin(ctx)?;
    ctx.timing.start_frame(monotonic_ns());
    ctx.run(|ctx| {
        if flight.done {
            return Flow::Stop;
        }
        if ctx.stop_requested() {
            stopped = true;
            return Flow::Stop;
        }
        let mut step = || -> Result<bool, ServiceError> {
            let k = flight.plant.frame();
            let Some(cmd) = inputs.command_for(k, &mut ctx.timing.rejected_samples)? else {
                flight.republish_if_stuck()?;
                return Ok(false);
            };
            inputs.catch_up(k)?;
            if !inputs.have_frame(k) {
                let now = monotonic_ns();
                let since = *inputs.command_seen_ns.get_or_insert(now);
                if now.saturating_sub(since) < INPUTS_GRACE_NS {
                    inputs.pending_cmd = Some(cmd);
                    return Ok(false);
                }
            }
            inputs.command_seen_ns = None;
            flight.end(ctx, inputs, Some(cmd))?;
            ctx.timing.start_frame(monotonic_ns());
            flight.begin(ctx)?;
            Ok(true)
        };
        match step() {
            Ok(true) => Flow::Worked,
            Ok(false) => Flow::Idle,
            Err(e) => {
                failure = Some(e);
                Flow::Stop
            }
        }
    })?;
    failure.map_or(Ok(stopped), Err)
}

/// Real time: frame k+1 starts at `start_ns + (k+1)·1 ms` whatever happened; the command of
/// frame k must have come by then. Returns true when stopped early.
fn realtime(
    ctx: &mut ServiceContext,
    flight: &mut Flying,
    inputs: &mut Inputs,
    start_ns: u64,
) -> Result<bool, ServiceError> {
    let period_ns = octo_model::FRAME_PERIOD_NS;
    sleep_until_ns(start_ns);
    ctx.timing.start_frame(monotonic_ns());
    flight.begin(ctx)?;
    while !flight.done {
        if ctx.stop_requested() {
            return Ok(true);
        }
        let k = flight.plant.frame();
        let deadline = start_ns + (k + 1) * period_ns;
        let sleeps = monotonic_ns() < deadline;
        sleep_until_ns(deadline);
        let woke = monotonic_ns();
        let late = woke.saturating_sub(deadline);
        ctx.timing.lateness.record_ns(late);
        if sleeps {
            ctx.timing.wakeup.record_ns(late);
        } else {
            ctx.timing.overruns += 1;
        }
        ctx.timing.start_frame(woke);
        let cmd = inputs.command_for(k, &mut ctx.timing.rejected_samples)?;
        flight.end(ctx, inputs, cmd)?;
        flight.begin(ctx)?;
    }
    Ok(false)
}

/// Real time: `deadline-misses.csv` (a `frame,stage` row per miss, the first
/// [`LEDGER_CAPACITY`]) written as the misses come, so that no list grows in memory. Dropped
/// unfinished (a run that failed), it removes the partial file. The default writes nothing.
#[derive(Default)]
struct MissLedger {
    out: Option<std::io::BufWriter<std::fs::File>>,
    rows: usize,
    path: std::path::PathBuf,
    error: Option<std::io::Error>,
}

impl MissLedger {
    /// Creates the file at `path` with its header.
    fn create(path: &std::path::Path) -> std::io::Result<Self> {
        use std::io::Write as _;
        let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
        out.write_all(b"frame,stage\n")?;
        Ok(Self {
            out: Some(out),
            rows: 0,
            path: path.to_path_buf(),
            error: None,
        })
    }

    /// Adds a miss of `stage` at frame `k` (up to [`LEDGER_CAPACITY`]).
    fn push(&mut self, k: u64, stage: Stage) {
        use std::io::Write as _;
        if self.rows >= LEDGER_CAPACITY {
            return;
        }
        self.rows += 1;
        if let Some(out) = self.out.as_mut()
            && let Err(e) = writeln!(out, "{k},{}", stage.name())
        {
            self.error = Some(e);
            self.out = None;
        }
    }

    /// Flushes and closes the file; the first write error if there was one.
    fn finish(mut self) -> std::io::Result<()> {
        use std::io::Write as _;
        if let Some(e) = self.error.take() {
            return Err(e);
        }
        match self.out.take() {
            Some(mut out) => out.flush(),
            None => Ok(()),
        }
    }
}

impl Drop for MissLedger {
    fn drop(&mut self) {
        if self.out.take().is_some() {
            let _ = std::fs::remove_file(&self.path);
        }
    }
}

/// A scratch file for the recorder's per-frame errors, in the run folder and unlinked at once
/// (nothing is left of it, even after a SIGKILL); None (the errors stay in memory) when it
/// cannot be made.
fn scratch_file(run_dir: &std::path::Path) -> Option<std::fs::File> {
    let path = run_dir.join(".plant-errors.scratch");
    let made = std::fs::File::options()
        .read(true)
        .write(true)
        .create(true)
        .truncate(true)
        .open(&path)
        .and_then(|f| std::fs::remove_file(&path).map(|()| f));
    match made {
        Ok(f) => Some(f),
        Err(e) => {
            tracing::warn!("no scratch file for the tracking errors ({e}); keeping them in memory");
            None
        }
    }
}

/// The wall clock (Unix time), ns; 0 before 1970.
fn wall_clock_ns() -> u64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| u64::try_from(d.as_nanos()).unwrap_or(u64::MAX))
}

/// Opens the flight log of a multi-process run (`--log full`), or None (a log that cannot be
/// created is reported and the run flies without it).
fn open_log(spec: &RunSpec, drawn: &Flight) -> Option<LogThread> {
    if !spec.log.writes_mcap() {
        return None;
    }
    let scenario = &drawn.scenario;
    let info = RunInfo {
        mode: spec.mode.name().to_string(),
        method: spec.brief.method.name().to_string(),
        flight_json: serde_json::to_string(drawn).unwrap_or_default(),
        scenario: scenario.name.clone(),
        seed: scenario.seed,
        // The settings the stage processes run with: the shipped ones with the scenario's
        // keys over them (checked before the run started; the defaults if they do not apply).
        fdd_toml: toml::to_string(
            &spec
                .brief
                .fdd_settings(&octo_fdd::DetectorConfig::default())
                .unwrap_or_default(),
        )
        .unwrap_or_default(),
        gains_toml: toml::to_string(
            &spec
                .brief
                .gains(&octo_controller::gains::Gains::default())
                .unwrap_or_default(),
        )
        .unwrap_or_default(),
    };
    let path = RunFolder::at(&spec.run_dir).file(RunFolder::FLIGHT_LOG);
    let realtime = spec.mode == Mode::Realtime;
    match McapLog::create(
        &path,
        info,
        scenario.vehicle,
        scenario.trajectory,
        scenario.duration_s,
        realtime,
    ) {
        Ok(log) => Some(LogThread::start(
            log,
            if realtime {
                QueuePolicy::Drop
            } else {
                QueuePolicy::Wait
            },
        )),
        Err(e) => {
            tracing::error!("no flight log: {e}");
            None
        }
    }
}
