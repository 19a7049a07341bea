//! `octo-allocator`: the method's allocation as a process — virtual input and fault estimate
//! of a frame in, rotor commands of that frame out. Started by the supervisor with
//! `--run <run folder>`.

use octo_allocator::stage::AllocatorStage;
use octo_runtime::service::{ServiceContext, ServiceError, main_of};
use octo_runtime::stage::{Join, run_join};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{FaultEstimate, MotorCommand, Stage, VirtualInput, topics};

/// The method's allocation.
#[derive(Debug, Clone)]
struct Task(AllocatorStage);

impl Join<VirtualInput, FaultEstimate, MotorCommand> for Task {
    fn step(&mut self, u: &VirtualInput, e: &FaultEstimate) -> MotorCommand {
        self.0.command(u, e)
    }
}

impl Checkpointed for Task {
    fn save(&self, w: &mut StateWriter<'_>) {
        self.0.save(w);
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        self.0.load(r)
    }
}

fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let allocator = AllocatorStage::for_method(ctx.spec.brief.method, &ctx.spec.brief.vehicle)
        .map_err(|e| ServiceError::build(Stage::Allocator, e))?;
    run_join(
        ctx,
        topics::VIRTUAL_INPUT,
        topics::FAULT_ESTIMATE,
        topics::MOTOR_COMMAND,
        &mut Task(allocator),
    )
}

fn main() {
    std::process::exit(main_of(Stage::Allocator, run));
}
