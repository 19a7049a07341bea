//! The loops of the event-driven stages.
//!
//! - [`run_transform`]: one input, one output per frame (the controller: state → virtual
//!   input; the FDD: state → fault estimate).
//! - [`run_join`]: two inputs of the same frame, one output (the allocator: virtual input +
//!   fault estimate → motor command).
//!
//! Both take every incoming sample through a [`Receiver`]: one of a frame beyond the run is
//! refused and counted; one that fails [`Validate`] (NaN, infinity, a value out of its sanity
//! range, a bad header) is refused, counted in the telemetry and replaced by the last good
//! value (re-stamped with the new frame), so it never travels further down the chain. Both honour the run's injected stage faults (stall, NaN,
//! exit) for the deadline tests.

use std::path::PathBuf;

use iceoryx2::prelude::ZeroCopySend;
use octo_model::FRAME_PERIOD_S;
use shared_types::messages::checkpoint::{self, Checkpoint, Checkpointed, run_tag};
use shared_types::messages::topics::Topic;
use shared_types::messages::{Framed, Header, LifecycleState, RestartKind, Stage, Validate};
use shared_types::scenario::{StageFaultKind, StageFaultSpec};

use crate::bus::checkpoints::CheckpointSlots;
use crate::bus::{BusError, Outbox};
use crate::clock::{monotonic_ns, yield_now};
use crate::service::{ServiceContext, ServiceError};
use crate::spec::Mode;
use crate::wait::Flow;

/// Exit code of a process that exits because a test injected it.
pub const INJECTED_EXIT_CODE: i32 = 3;
/// In real-time mode, how long the allocator waits for the FDD's estimate of a frame after
/// the state of that frame was published, ns; then it uses the last estimate it has.
pub const JOIN_WAIT_NS: u64 = 500_000;

/// The run folder's sub-folder of fired-fault markers (see [`Injections`]).
pub const FIRED_DIR: &str = shared_types::run_folder::RunFolder::FIRED;

/// Removes the fired-fault markers an earlier run left in `run_dir` (a run folder used again):
/// the supervisor calls it before it starts the services.
pub fn clear_fired_markers(run_dir: &std::path::Path) -> std::io::Result<()> {
    match std::fs::remove_dir_all(run_dir.join(FIRED_DIR)) {
        Err(e) if e.kind() != std::io::ErrorKind::NotFound => Err(e),
        _ => Ok(()),
    }
}

/// Injected faults of one stage, consumed in frame order; each fires once per run.
///
/// A fault fires at the first frame this process sees at or after the fault's frame — a
/// real-time stage that takes the newest state may skip the exact frame — but only if the
/// process was already running before that frame: a stage restarted after a fault's frame
/// does not fire it again. A fault that fired leaves a marker file (`fired/<stage>-<n>` in
/// the run folder, [`FIRED_DIR`]) before it acts, so that a restarted process that reaches the same frame
/// again (an `exit` in lockstep) does not fire it a second time.
#[derive(Debug, Clone, Default)]
pub struct Injections {
    faults: Vec<StageFaultSpec>,
    next: usize,
    /// The first frame this process applied injections for.
    first_frame: Option<u64>,
    /// Where fired faults leave their markers (none: not recorded, e.g. unit tests).
    markers: Option<PathBuf>,
}

impl Injections {
    /// The injections of `ctx`'s stage, recorded in the run folder.
    pub fn of(ctx: &ServiceContext) -> Self {
        Self {
            markers: Some(ctx.spec.run_dir.join(FIRED_DIR)),
            ..Self::new(ctx.spec.faults_of(ctx.stage))
        }
    }

    /// Injections of `faults` (in frame order), not recorded.
    pub fn new(faults: Vec<StageFaultSpec>) -> Self {
        Self {
            faults,
            next: 0,
            first_frame: None,
            markers: None,
        }
    }

    /// Records that fault `index` fires now; false when an earlier process of the run fired it
    /// already. A marker that cannot be written is logged and the fault fires (a repeat is
    /// then possible, a silent skip is not).
    fn first_firing(&self, index: usize, f: &StageFaultSpec) -> bool {
        let Some(dir) = &self.markers else {
            return true;
        };
        let marker = dir.join(format!("{}-{index}", f.stage.name()));
        if marker.exists() {
            tracing::info!(
                frame = f.frame,
                "injected stage fault already fired in an earlier process of the run: skipped"
            );
            return false;
        }
        if let Err(e) = std::fs::create_dir_all(dir).and_then(|()| std::fs::write(&marker, b"")) {
            tracing::warn!(
                marker = %marker.display(),
                "cannot record the injected stage fault ({e}); a restarted process may fire it again"
            );
        }
        true
    }

    /// Applies the faults due at `frame` (stall: sleeps; exit: exits the process); returns
    /// true when the output of this frame must be poisoned.
    pub fn apply(&mut self, frame: u64) -> bool {
        let first = *self.first_frame.get_or_insert(frame);
        let mut poison = false;
        while let Some(f) = self.faults.get(self.next).copied() {
            if f.frame > frame {
                break;
            }
            let index = self.next;
            self.next += 1;
            if f.frame < first || !self.first_firing(index, &f) {
                // Due before this process started, or fired by an earlier process.
                continue;
            }
            match f.kind {
                StageFaultKind::Stall => {
                    std::thread::sleep(std::time::Duration::from_secs_f64(f.duration_ms / 1000.0))
                }
                StageFaultKind::Nan => poison = true,
                StageFaultKind::Exit => std::process::exit(INJECTED_EXIT_CODE),
            }
        }
        poison
    }
}

/// Keeps the last valid sample; refuses invalid ones.
#[derive(Debug, Clone)]
pub struct Guard<T> {
    last_good: Option<T>,
}

impl<T> Default for Guard<T> {
    fn default() -> Self {
        Self { last_good: None }
    }
}

impl<T: Framed + Validate> Guard<T> {
    /// The sample to use for `sample`'s frame: itself when valid, else the last good one
    /// re-stamped (None when there is none yet). `rejected` counts refusals.
    pub fn admit(&mut self, sample: T, rejected: &mut u64) -> Option<T> {
        if sample.validate().is_ok() {
            self.last_good = Some(sample);
            return Some(sample);
        }
        *rejected += 1;
        if *rejected <= 5 || rejected.is_power_of_two() {
            tracing::warn!(
                frame = sample.header().frame,
                refused = *rejected,
                "refused a sample (non-finite, out of range or a bad header); using the last good one"
            );
        }
        // The last good values, stamped with the refused sample's frame (and that frame's
        // time: the refused header's own time may be what was wrong with it).
        let header = Header {
            sim_time_s: sample.header().frame as f64 * FRAME_PERIOD_S,
            ..*sample.header()
        };
        self.last_good.map(|mut g| {
            *g.header_mut() = header;
            g
        })
    }

    /// The last good sample.
    pub fn last(&self) -> Option<&T> {
        self.last_good.as_ref()
    }
}

/// Why a received sample gives a stage nothing to act on.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Skip {
    /// A frame already handled (the plant published it again, or the stage has taken a newer
    /// one): dropped, not counted.
    Stale,
    /// A frame the run does not have (at or beyond its frame count): refused and counted.
    Impossible,
}

/// What a stage does with a sample it received before acting on it — first the frame
/// ([`Receiver::frame`]), then the values ([`Receiver::admit`]). Pure (no bus, no clock): the
/// stage loops call exactly these, and tests feed them anything.
#[derive(Debug, Clone)]
pub struct Receiver<T> {
    guard: Guard<T>,
    next_frame: u64,
    frames: u64,
}

impl<T: Framed + Validate> Receiver<T> {
    /// A receiver for a run of `frames` frames.
    pub fn new(frames: u64) -> Self {
        Self {
            guard: Guard::default(),
            next_frame: 0,
            frames,
        }
    }

    /// True when `sample`'s frame is one of the run's; else counts it in `rejected`.
    pub fn possible(&self, sample: &T, rejected: &mut u64) -> bool {
        let frame = sample.header().frame;
        if frame < self.frames {
            return true;
        }
        *rejected += 1;
        if *rejected <= 5 || rejected.is_power_of_two() {
            tracing::warn!(
                frame,
                frames = self.frames,
                refused = *rejected,
                "refused a sample of a frame beyond the run"
            );
        }
        false
    }

    /// The frame to handle `sample` as: a frame of the run not handled yet (it becomes the
    /// last handled), else why not.
    pub fn frame(&mut self, sample: &T, rejected: &mut u64) -> Result<u64, Skip> {
        if !self.possible(sample, rejected) {
            return Err(Skip::Impossible);
        }
        let frame = sample.header().frame;
        if frame < self.next_frame {
            return Err(Skip::Stale);
        }
        // frame < frames <= u64::MAX: no overflow.
        self.next_frame = frame + 1;
        Ok(frame)
    }

    /// The values to act on for `sample`: see [`Guard::admit`].
    pub fn admit(&mut self, sample: T, rejected: &mut u64) -> Option<T> {
        self.guard.admit(sample, rejected)
    }

    /// The last good sample.
    pub fn last(&self) -> Option<&T> {
        self.guard.last()
    }
}

/// How a sample of frame `frame` stands to a stage waiting for frame `due`'s.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Arrival {
    /// The awaited frame's.
    Due,
    /// An earlier frame's (late, superseded): dropped, not counted.
    Late,
    /// A frame not reached yet: no stage can have produced it; refused and counted.
    Ahead,
}

/// See [`Arrival`].
pub fn arrival(due: u64, frame: u64) -> Arrival {
    match frame.cmp(&due) {
        std::cmp::Ordering::Equal => Arrival::Due,
        std::cmp::Ordering::Less => Arrival::Late,
        std::cmp::Ordering::Greater => Arrival::Ahead,
    }
}

/// A stage's checkpoints: writes its state after every frame and, in a restarted process,
/// resumes from what the earlier process left.
#[derive(Debug)]
pub struct Handover {
    stage: Stage,
    slots: Option<CheckpointSlots>,
    incarnation: u32,
    run_tag: u64,
    scratch: Checkpoint,
    /// Set once the first frame decided between a warm and a cold start.
    resumed: bool,
    /// Set once a state did not fit in a checkpoint (logged once).
    overflowed: bool,
}

impl Handover {
    /// Opens `ctx`'s stage's checkpoint store; without one (a stage run outside a supervisor
    /// that made it), the stage runs without checkpoints and says so.
    pub fn open(ctx: &ServiceContext) -> Self {
        let slots = match CheckpointSlots::open(&ctx.bus, ctx.stage, ctx.incarnation) {
            Ok(s) => Some(s),
            Err(e) => {
                tracing::warn!(
                    service = ctx.stage.binary(),
                    "no checkpoint store ({}); a restart will be cold",
                    crate::service::error_chain(&e)
                );
                None
            }
        };
        Self {
            stage: ctx.stage,
            slots,
            incarnation: ctx.incarnation,
            run_tag: run_tag(&ctx.spec.run_id),
            scratch: Checkpoint::default(),
            resumed: false,
            overflowed: false,
        }
    }

    /// Before the first frame a process handles (`first`): a restarted process loads the
    /// newest valid checkpoint its predecessors left into `task` (warm) or keeps `task` as it
    /// was built (cold), logs which and reports it to the supervisor. Does nothing after the
    /// first call, or in the run's first process.
    pub fn resume<T: Checkpointed + Clone>(
        &mut self,
        ctx: &mut ServiceContext,
        task: &mut T,
        first: u64,
    ) {
        if std::mem::replace(&mut self.resumed, true) || self.incarnation == 0 {
            return;
        }
        if !ctx.spec.brief.supervision.warm_restart {
            tracing::info!(
                service = ctx.stage.binary(),
                first_frame = first,
                "cold restart: [supervision] warm_restart = false"
            );
            ctx.report_restart(RestartKind::Cold, first);
            return;
        }
        let inherited = self.slots.as_ref().map_or(&[][..], |s| s.inherited());
        let outcome = checkpoint::choose(inherited, ctx.stage, self.run_tag, first).and_then(|c| {
            let cold = task.clone();
            checkpoint::load(task, c)
                .map(|()| c.frame)
                .inspect_err(|_| *task = cold)
        });
        match outcome {
            Ok(frame) => {
                tracing::info!(
                    service = ctx.stage.binary(),
                    checkpoint_frame = frame,
                    first_frame = first,
                    "warm restart from the checkpoint"
                );
                ctx.report_restart(RestartKind::Warm, frame);
            }
            Err(e) => {
                tracing::warn!(
                    service = ctx.stage.binary(),
                    first_frame = first,
                    "cold restart: checkpoint refused ({e})"
                );
                ctx.report_restart(RestartKind::Cold, first);
            }
        }
    }

    /// Writes `task`'s state after `frame` into the store.
    pub fn save(&mut self, task: &impl Checkpointed, frame: u64) {
        let Some(slots) = &self.slots else {
            return;
        };
        if checkpoint::save(task, self.stage, self.run_tag, frame, &mut self.scratch).is_some() {
            slots.write(self.scratch);
        } else {
            self.overflow();
        }
    }

    #[cold]
    fn overflow(&mut self) {
        if !std::mem::replace(&mut self.overflowed, true) {
            tracing::error!(
                "the stage's state does not fit in a checkpoint: restarts will be cold"
            );
        }
    }
}

/// Stamps `out` with the frame of `input`, poisons it when a test asked for it, publishes it,
/// and records the frame's execution time (since `t0`) and latency (since the state of the
/// frame was published); returns what it sent.
fn publish<O>(
    ctx: &mut ServiceContext,
    output: &Outbox<O>,
    mut out: O,
    input: &Header,
    poison: bool,
    t0: u64,
) -> Result<O, BusError>
where
    O: Framed + std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    *out.header_mut() = Header {
        publish_stamp_ns: monotonic_ns(),
        ..*input
    };
    if poison {
        out.poison();
    }
    output.send(out)?;
    let t1 = monotonic_ns();
    ctx.timing.exec.record_ns(t1 - t0);
    ctx.timing
        .latency
        .record_ns(t1.saturating_sub(input.origin_stamp_ns));
    ctx.tick(input.frame);
    Ok(out)
}

/// A one-input stage's algorithm (the controller, the FDD): its step and its state.
pub trait Transform<I, O>: Checkpointed + Clone {
    /// The output of the frame of `input`.
    fn step(&mut self, input: &I) -> O;
}

/// A two-input stage's algorithm (the allocator): its step and its state.
pub trait Join<A, B, O>: Checkpointed + Clone {
    /// The output of the frame of `a`, with the `b` of the same frame (or the last one).
    fn step(&mut self, a: &A, b: &B) -> O;
}

/// A one-input stage that also reads a feedback topic (the controller, the allocator's
/// report): it takes note of the newest valid feedback sample before each step.
pub trait Fed<F> {
    /// Takes note of `feedback`, the newest valid sample of the feedback topic.
    fn feedback(&mut self, feedback: &F);
}

/// Runs a one-input stage: for every new `I` (newest first when several queued), `task`
/// computes the `O` of the same frame, which is published after its state was checkpointed.
pub fn run_transform<I, O>(
    ctx: &mut ServiceContext,
    input_topic: Topic<I>,
    output_topic: Topic<O>,
    task: &mut impl Transform<I, O>,
) -> Result<(), ServiceError>
where
    I: Framed + Validate + std::fmt::Debug + ZeroCopySend + 'static,
    O: Framed + std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    transform_loop(
        ctx,
        input_topic,
        None::<Topic<I>>,
        output_topic,
        task,
        |_, _| {},
    )
}

/// [`run_transform`] for a stage with a feedback topic: before each step the newest sample
/// of `feedback_topic` that came since the last (none when nothing came: the task keeps what
/// it noted) goes to [`Fed::feedback`], once checked like every sample (an invalid one is
/// refused and counted, the last good one stands). Not a wake-up: the stage still runs on its
/// input. In lockstep the feedback of frame k − 1 has been published before the input of
/// frame k, so the task sees exactly that one, as the in-process loop hands it.
pub fn run_transform_fed<I, F, O, T>(
    ctx: &mut ServiceContext,
    input_topic: Topic<I>,
    feedback_topic: Topic<F>,
    output_topic: Topic<O>,
    task: &mut T,
) -> Result<(), ServiceError>
where
    I: Framed + Validate + std::fmt::Debug + ZeroCopySend + 'static,
    F: Framed + Validate + std::fmt::Debug + ZeroCopySend + Copy + 'static,
    O: Framed + std::fmt::Debug + ZeroCopySend + Copy + 'static,
    T: Transform<I, O> + Fed<F>,
{
    transform_loop(
        ctx,
        input_topic,
        Some(feedback_topic),
        output_topic,
        task,
        |t, f| t.feedback(f),
    )
}

/// The loop of [`run_transform`] and [`run_transform_fed`].
fn transform_loop<I, F, O, T>(
    ctx: &mut ServiceContext,
    input_topic: Topic<I>,
    feedback_topic: Option<Topic<F>>,
    output_topic: Topic<O>,
    task: &mut T,
    mut on_feedback: impl FnMut(&mut T, &F),
) -> Result<(), ServiceError>
where
    I: Framed + Validate + std::fmt::Debug + ZeroCopySend + 'static,
    F: Framed + Validate + std::fmt::Debug + ZeroCopySend + Copy + 'static,
    O: Framed + std::fmt::Debug + ZeroCopySend + Copy + 'static,
    T: Transform<I, O>,
{
    let input = ctx.bus.inbox(input_topic)?;
    let feedback = feedback_topic.map(|t| ctx.bus.inbox(t)).transpose()?;
    let mut feedback_guard = Guard::<F>::default();
    let output = ctx.bus.outbox(output_topic)?;
    let mut injections = Injections::of(ctx);
    let mut handover = Handover::open(ctx);
    let mut receiver = Receiver::<I>::new(ctx.spec.brief.frames());
    let mut last_sent: Option<O> = None;
    let mut failure = None;
    if ctx.wait_for_start()?.is_none() {
        ctx.finish(LifecycleState::Finished);
        return Ok(());
    }
    ctx.run(|ctx| {
        if ctx.stop_requested() {
            return Flow::Stop;
        }
        let sample = match input.latest() {
            Ok(Some(s)) => s,
            Ok(None) => return ctx.next_state_due_ns().map_or(Flow::Idle, Flow::IdleUntil),
            Err(e) => {
                failure = Some(e);
                return Flow::Stop;
            }
        };
        let frame = match receiver.frame(&sample, &mut ctx.timing.rejected_samples) {
            Ok(frame) => frame,
            Err(Skip::Stale) => {
                // Lockstep: the plant sends the pending frame again when the chain is stuck
                // after it — a restarted allocator subscribed after this stage's output of the
                // frame went out. Send that output again, so the allocator can take it up.
                if let Some(o) = last_sent.filter(|o| o.header().frame == sample.header().frame)
                    && let Err(e) = output.send(o)
                {
                    failure = Some(e);
                    return Flow::Stop;
                }
                return Flow::Idle;
            }
            Err(Skip::Impossible) => return Flow::Idle,
        };
        handover.resume(ctx, task, frame);
        let t0 = monotonic_ns();
        ctx.timing.start_frame(t0);
        ctx.timing
            .wakeup
            .record_ns(t0.saturating_sub(sample.header().publish_stamp_ns));
        let poison = injections.apply(frame);
        let Some(value) = receiver.admit(sample, &mut ctx.timing.rejected_samples) else {
            return Flow::Worked;
        };
        if let Some(inbox) = &feedback {
            match inbox.latest() {
                Ok(Some(f)) => {
                    if let Some(f) = feedback_guard.admit(f, &mut ctx.timing.rejected_samples) {
                        on_feedback(task, &f);
                    }
                }
                Ok(None) => {}
                Err(e) => {
                    failure = Some(e);
                    return Flow::Stop;
                }
            }
        }
        let out = task.step(&value);
        handover.save(task, frame);
        // The admitted value's header: the sample's own, or (refused) its frame re-stamped.
        match publish(ctx, &output, out, value.header(), poison, t0) {
            Ok(sent) => {
                last_sent = Some(sent);
                Flow::Worked
            }
            Err(e) => {
                failure = Some(e);
                Flow::Stop
            }
        }
    })?;
    if let Some(e) = failure {
        return Err(e.into());
    }
    ctx.finish(LifecycleState::Finished);
    Ok(())
}

/// Runs a two-input stage: when an `A` and a `B` of the same frame are there, `step` computes
/// the `O` of that frame. In real-time mode an `A` whose `B` has not come [`JOIN_WAIT_NS`]
/// after the frame's state was published is joined with the last `B` (a deadline miss of the
/// stage producing `B`). Checkpointed like [`run_transform`].
pub fn run_join<A, B, O>(
    ctx: &mut ServiceContext,
    a_topic: Topic<A>,
    b_topic: Topic<B>,
    output_topic: Topic<O>,
    task: &mut impl Join<A, B, O>,
) -> Result<(), ServiceError>
where
    A: Framed + Validate + std::fmt::Debug + ZeroCopySend + 'static,
    B: Framed + Validate + Default + std::fmt::Debug + ZeroCopySend + 'static,
    O: Framed + std::fmt::Debug + ZeroCopySend + Copy + 'static,
{
    let a_in = ctx.bus.inbox(a_topic)?;
    let b_in = ctx.bus.inbox(b_topic)?;
    let output = ctx.bus.outbox(output_topic)?;
    let mut injections = Injections::of(ctx);
    let mut handover = Handover::open(ctx);
    let frames = ctx.spec.brief.frames();
    let mut a_rx = Receiver::<A>::new(frames);
    let mut b_rx = Receiver::<B>::new(frames);
    let mut pending_a: Option<A> = None;
    let mut latest_b: Option<B> = None;
    let realtime = ctx.spec.mode == Mode::Realtime;
    let mut failure = None;
    if ctx.wait_for_start()?.is_none() {
        ctx.finish(LifecycleState::Finished);
        return Ok(());
    }
    ctx.run(|ctx| {
        if ctx.stop_requested() {
            return Flow::Stop;
        }
        match (a_in.latest(), b_in.latest()) {
            (Ok(a), Ok(b)) => {
                let rejected = &mut ctx.timing.rejected_samples;
                if let Some(a) = a.filter(|a| a_rx.frame(a, rejected).is_ok()) {
                    pending_a = Some(a);
                }
                if let Some(b) = b.filter(|b| b_rx.possible(b, rejected)) {
                    latest_b = Some(b);
                }
            }
            (Err(e), _) | (_, Err(e)) => {
                failure = Some(e);
                return Flow::Stop;
            }
        }
        let Some(a) = pending_a else {
            return Flow::Idle;
        };
        let frame = a.header().frame;
        let b_ready = latest_b.is_some_and(|b| b.header().frame >= frame);
        if !b_ready {
            let waited = monotonic_ns().saturating_sub(a.header().origin_stamp_ns);
            if !(realtime && waited > JOIN_WAIT_NS) {
                if realtime {
                    // Sub-millisecond wait: yield and poll rather than block.
                    yield_now();
                    return Flow::Worked;
                }
                return Flow::Idle;
            }
            ctx.timing.deadline_misses += 1;
        }
        pending_a = None;
        handover.resume(ctx, task, frame);
        let t0 = monotonic_ns();
        ctx.timing.start_frame(t0);
        // Woken by the later of the two inputs (the only one, when B is late).
        let later_input_ns = match latest_b {
            Some(b) if b_ready => a.header().publish_stamp_ns.max(b.header().publish_stamp_ns),
            _ => a.header().publish_stamp_ns,
        };
        ctx.timing
            .wakeup
            .record_ns(t0.saturating_sub(later_input_ns));
        let poison = injections.apply(frame);
        let Some(a_value) = a_rx.admit(a, &mut ctx.timing.rejected_samples) else {
            return Flow::Worked;
        };
        let b_value = match latest_b {
            Some(b) if b.header().frame == frame || !b_ready => b_rx
                .admit(b, &mut ctx.timing.rejected_samples)
                .unwrap_or_default(),
            _ => b_rx.last().copied().unwrap_or_default(),
        };
        let out = task.step(&a_value, &b_value);
        handover.save(task, frame);
        match publish(ctx, &output, out, a_value.header(), poison, t0) {
            Ok(_) => Flow::Worked,
            Err(e) => {
                failure = Some(e);
                Flow::Stop
            }
        }
    })?;
    if let Some(e) = failure {
        return Err(e.into());
    }
    ctx.finish(LifecycleState::Finished);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn nan_at(frame: u64) -> StageFaultSpec {
        StageFaultSpec {
            stage: shared_types::messages::Stage::Fdd,
            frame,
            kind: StageFaultKind::Nan,
            duration_ms: 0.0,
        }
    }

    /// Proves a fault fires once, at its frame in lockstep and at the first frame after it
    /// when a real-time stage skipped its frame, and not in a process started after it.
    #[test]
    fn a_fault_fires_once_even_when_its_frame_is_skipped_but_not_after_a_restart() {
        let mut exact = Injections::new(vec![nan_at(10)]);
        let fired: Vec<u64> = (0..20).filter(|&k| exact.apply(k)).collect();
        assert_eq!(fired, [10]);
        let mut skipping = Injections::new(vec![nan_at(10)]);
        let fired: Vec<u64> = [3, 7, 12, 13, 20]
            .into_iter()
            .filter(|&k| skipping.apply(k))
            .collect();
        assert_eq!(fired, [12]);
        let mut restarted = Injections::new(vec![nan_at(10), nan_at(30)]);
        let fired: Vec<u64> = (15..40).filter(|&k| restarted.apply(k)).collect();
        assert_eq!(fired, [30]);
    }
}
