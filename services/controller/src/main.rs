//! `octo-controller`: the flight controller as a process — state in, virtual input out, once
//! per frame. Started by the supervisor with `--run <run folder>`.

use octo_controller::FlightController;
use octo_runtime::service::{ServiceContext, ServiceError, main_of};
use octo_runtime::stage::run_transform;
use shared_types::FRAME_PERIOD_S;
use shared_types::messages::{Stage, StateSample, service_names as names};

fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let s = &ctx.spec;
    let mut controller = FlightController::new(s.method, s.scenario.vehicle, s.scenario.trajectory);
    run_transform(
        ctx,
        names::STATE,
        names::VIRTUAL_INPUT,
        |state: &StateSample| controller.step(state, FRAME_PERIOD_S),
    )
}

fn main() {
    std::process::exit(main_of(Stage::Controller, run));
}
