//! `octo-controller`: the flight controller as a process — state in, virtual input out, once
//! per frame, with the allocator's last motor command read on the side (its saturation
//! report). Started by the supervisor with `--run <run folder>`.

use octo_controller::FlightController;
use octo_controller::gains::Gains;
use octo_model::FrameGap;
use octo_runtime::service::{ServiceContext, ServiceError, main_of};
use octo_runtime::stage::{Fed, Transform, run_transform_fed};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{MotorCommand, Stage, StateSample, VirtualInput, topics};

/// The controller and the frame gap its integrators step over. In real time the controller
/// may skip frames (it takes the newest state); in lockstep every step is one frame.
#[derive(Debug, Clone)]
struct Task {
    controller: FlightController,
    gap: FrameGap,
}

impl Transform<StateSample, VirtualInput> for Task {
    fn step(&mut self, state: &StateSample) -> VirtualInput {
        let dt_s = self.gap.dt_s(state.header.frame);
        self.controller.step(state, dt_s)
    }
}

/// The allocator's report of what it applied (its last motor command) holds the inner
/// integrators on a saturated axis.
impl Fed<MotorCommand> for Task {
    fn feedback(&mut self, applied: &MotorCommand) {
        self.controller.note_applied(applied);
    }
}

impl Checkpointed for Task {
    fn save(&self, w: &mut StateWriter<'_>) {
        self.controller.save(w);
        w.bool(self.gap.last().is_some());
        w.u64(self.gap.last().unwrap_or(0));
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        self.controller.load(r)?;
        let some = r.bool()?;
        let last = r.u64()?;
        self.gap = FrameGap::resume(some.then_some(last));
        Ok(())
    }
}

fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let s = &ctx.spec;
    let gains = s
        .brief
        .gains(&Gains::default())
        .map_err(|e| ServiceError::Build {
            stage: Stage::Controller,
            source: Box::new(e),
        })?;
    let mut task = Task {
        controller: FlightController::with_gains(
            s.brief.method,
            s.brief.vehicle,
            s.brief.trajectory,
            gains,
        )
        .with_world(s.brief.stage_world),
        gap: FrameGap::default(),
    };
    run_transform_fed(
        ctx,
        topics::STATE,
        topics::MOTOR_COMMAND,
        topics::VIRTUAL_INPUT,
        &mut task,
    )
}

fn main() {
    std::process::exit(main_of(Stage::Controller, run));
}
