//! The plant's process loop over the runtime (see `main.rs`).

use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use octo_plant::Plant;
use octo_plant::recorder::FlightRecorder;
use octo_runtime::bus::{EventOutbox, Inbox, Outbox};
use octo_runtime::clock::{monotonic_ns, sleep_until_ns};
use octo_runtime::deadline::{attribute, delivery};
use octo_runtime::service::{ServiceContext, ServiceError};
use octo_runtime::spec::Mode;
use octo_runtime::stage::{Arrival, Guard, Injections, arrival};
use octo_runtime::wait::Flow;
use shared_types::messages::{
    Event, EventKind, INJECT_NOW, Injection, InjectionKind, Stage, Validate,
};
use shared_types::messages::{
    FaultEstimate, Framed, LifecycleState, MotorCommand, StateSample, VirtualInput, topics,
};
use shared_types::metrics::ComputeCost;
use shared_types::metrics::InjectionRecord;
use shared_types::run_folder::{PlantRecord, RunFolder};
use shared_types::scenario::{FailureMode, Fault};

/// Lockstep: how long the plant waits for a frame's command before publishing its state again.
const REPUBLISH_AFTER_NS: u64 = 50_000_000;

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
    pending_cmd: Option<MotorCommand>,
    injections: Inbox<Injection>,
    /// Injections waiting for their frame.
    pending_injections: Vec<Injection>,
}

impl Inputs {
    /// Drains the virtual inputs and estimates, keeping the newest at or before `frame`.
    fn catch_up(&mut self, frame: u64) -> Result<(), ServiceError> {
        while let Some(u) = self.u.next()? {
            if u.header.frame <= frame && u.validate().is_ok() {
                self.last_u = u;
            }
        }
        while let Some(e) = self.e.next()? {
            if e.header.frame <= frame && e.validate().is_ok() {
                self.last_e = e;
            }
        }
        Ok(())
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
    /// Real time: (frame, stage) of every deadline miss, up to [`LEDGER_CAPACITY`].
    ledger: Vec<(u64, Stage)>,
    /// Injections applied, up to [`MAX_INJECTIONS`].
    injected: Vec<InjectionRecord>,
    /// Events for monitors: injections applied and the scenario's faults as they begin.
    events: EventOutbox,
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
                    ctx.timing.attributed_misses[stage as usize] += 1;
                    let total: u64 = ctx.timing.attributed_misses.iter().sum();
                    if self.ledger.len() < self.ledger.capacity() {
                        self.ledger.push((k, stage));
                    }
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
        self.plant.step(&self.hold);
        ctx.timing.exec.record_ns(monotonic_ns() - t0);
        Ok(())
    }
}

/// The plant process: see the crate's `main.rs`.
pub fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let spec = ctx.spec.clone();
    let drawn = RunFolder::at(&spec.run_dir).read_flight()?;
    let scenario = &drawn.scenario;
    let plant = Plant::for_flight(&drawn).map_err(|e| ServiceError::build(Stage::Plant, e))?;
    let mut flight = Flying {
        hold: plant.state().rotor_speed_rad_s,
        plant,
        recorder: FlightRecorder::new(scenario),
        state_out: ctx.bus.outbox(topics::STATE)?,
        guard: Guard::default(),
        injections: Injections::of(ctx),
        published_ns: 0,
        last_state: StateSample::default(),
        ledger: Vec::with_capacity(if spec.mode == Mode::Realtime {
            LEDGER_CAPACITY
        } else {
            0
        }),
        injected: Vec::with_capacity(MAX_INJECTIONS),
        events: EventOutbox::open(&ctx.bus)?,
        frames: scenario.frames(),
        done: false,
    };
    let mut inputs = Inputs {
        cmd: ctx.bus.inbox(topics::MOTOR_COMMAND)?,
        u: ctx.bus.inbox(topics::VIRTUAL_INPUT)?,
        e: ctx.bus.inbox(topics::FAULT_ESTIMATE)?,
        last_u: VirtualInput::default(),
        last_e: FaultEstimate::default(),
        pending_cmd: None,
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
    let folder = RunFolder::at(&spec.run_dir);
    folder.write_timeseries(|out| record.timeseries.write_csv(out))?;
    if spec.mode == Mode::Realtime {
        folder.write_deadline_misses(flight.ledger.iter().copied())?;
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
    let period_ns = (FRAME_PERIOD_S * 1e9) as u64;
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
