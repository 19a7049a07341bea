//! `octo-allocator`: the method's allocation as a process — virtual input and fault estimate
//! of a frame in, rotor commands of that frame out. Started by the supervisor with
//! `--run <run folder>`.

use octo_allocator::stage::AllocatorStage;
use octo_runtime::service::{ServiceContext, ServiceError, main_of};
use octo_runtime::stage::run_join;
use shared_types::messages::{
    FaultEstimate, MotorCommand, Stage, VirtualInput, service_names as names,
};

fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let allocator = AllocatorStage::for_method(ctx.spec.method, &ctx.spec.scenario.vehicle)
        .map_err(|e| ServiceError::Stage(e.to_string()))?;
    run_join(
        ctx,
        names::VIRTUAL_INPUT,
        names::FAULT_ESTIMATE,
        names::MOTOR_COMMAND,
        |u: &VirtualInput, e: &FaultEstimate| MotorCommand {
            header: u.header,
            rotor_speed_cmd_rad_s: allocator.allocate(u.thrust_n, &u.torque_n_m, e),
        },
    )
}

fn main() {
    std::process::exit(main_of(Stage::Allocator, run));
}
