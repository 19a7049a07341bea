//! `octo-fdd`: the Thau-observer fault detector as a process — state in, fault estimate out,
//! once per frame. For methods without FDD it publishes the "all healthy" estimate, so every
//! method runs the same four processes. It reads the allocator's motor commands too (the
//! newest, the previous frame's: what the plant applied), its speed tracking's input.
//! Started by the supervisor with `--run <run folder>`.

use octo_fdd::{DetectorConfig, FaultDetector};
use octo_model::FRAME_PERIOD_S;
use octo_runtime::service::{ServiceContext, ServiceError, main_of};
use octo_runtime::stage::{Fed, Transform, run_transform_fed};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{FaultEstimate, MotorCommand, Stage, StateSample, topics};

/// The detector, none for methods without FDD.
#[derive(Debug, Clone)]
struct Task(Option<FaultDetector>);

impl Transform<StateSample, FaultEstimate> for Task {
    fn step(&mut self, state: &StateSample) -> FaultEstimate {
        match self.0.as_mut() {
            Some(d) => d.step(state, FRAME_PERIOD_S),
            None => FaultEstimate::default(),
        }
    }
}

/// The allocator's last motor command: what the plant applies up to the next state sample.
impl Fed<MotorCommand> for Task {
    fn feedback(&mut self, applied: &MotorCommand) {
        if let Some(d) = self.0.as_mut() {
            d.note_command(&applied.rotor_speed_cmd_rad_s);
        }
    }
}

impl Checkpointed for Task {
    fn save(&self, w: &mut StateWriter<'_>) {
        if let Some(d) = &self.0 {
            d.save(w);
        }
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        match &mut self.0 {
            Some(d) => d.load(r),
            None => Ok(()),
        }
    }
}

fn run(ctx: &mut ServiceContext) -> Result<(), ServiceError> {
    let s = &ctx.spec;
    let config = s
        .brief
        .fdd_settings(&DetectorConfig::default())
        .map_err(|e| ServiceError::Build {
            stage: Stage::Fdd,
            source: Box::new(e),
        })?;
    let mut task = Task(
        s.brief
            .method
            .has_fdd()
            .then(|| FaultDetector::new(s.brief.vehicle, config).with_world(s.brief.stage_world)),
    );
    run_transform_fed(
        ctx,
        topics::STATE,
        topics::MOTOR_COMMAND,
        topics::FAULT_ESTIMATE,
        &mut task,
    )
}

fn main() {
    std::process::exit(main_of(Stage::Fdd, run));
}
