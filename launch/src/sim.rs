//! The in-process simulator: the plant, controller, FDD and allocator libraries composed in
//! one process, in the frame order of `docs/runtime.md` ("One frame") — the reference result every multi-process
//! run is compared with.

use std::time::Instant;

use octo_allocator::AllocatorError;
use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_controller::gains::Gains;
use octo_fdd::{DetectorConfig, FaultDetector};
use octo_model::FRAME_PERIOD_S;
use octo_plant::recorder::FlightRecorder;
use octo_plant::timeseries::Timeseries;
use octo_plant::{Plant, PlantError};
use shared_types::flight::Flight;
use shared_types::messages::{FaultEstimate, MotorCommand, StateSample, VirtualInput};
use shared_types::metrics::{ComputeCost, Detection, Summary};
use shared_types::scenario::{Method, Scenario};
use shared_types::settings::{SettingsError, overlay};

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The plant refused the scenario.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The allocator could not be built for these vehicle parameters.
    #[error("allocator: {0}")]
    Allocator(#[from] AllocatorError),
    /// The scenario's stage settings do not apply.
    #[error(transparent)]
    Settings(#[from] SettingsError),
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub summary: Summary,
    pub timeseries: Timeseries,
    /// Every FDD decision, in order.
    pub detections: Vec<Detection>,
}

/// The stage settings a run flies with ([`SimConfig::of`] a scenario; default: the shipped
/// gains and FDD settings).
#[derive(Debug, Clone, Copy, Default)]
pub struct SimConfig {
    pub gains: Gains,
    pub fdd: DetectorConfig,
}

impl SimConfig {
    /// The settings `scenario` flies with: the shipped gains and detector settings with its
    /// `[controller]` and `[fdd]` keys over them ([`overlay`]); a key they do not have is
    /// refused, naming it.
    pub fn of(scenario: &Scenario) -> Result<Self, SettingsError> {
        Ok(Self {
            gains: overlay(
                "controller",
                &Gains::default(),
                scenario.controller.as_ref(),
            )?,
            fdd: overlay("fdd", &DetectorConfig::default(), scenario.fdd.as_ref())?,
        })
    }
}

/// Runs `scenario` with `method` to the end (or to a crash), in the flight of its own seed,
/// with the scenario's settings ([`SimConfig::of`]).
pub fn simulate(scenario: &Scenario, method: Method) -> Result<SimResult, SimError> {
    simulate_with(scenario, method, &SimConfig::of(scenario)?)
}

/// Flies `flight` with `method` (a campaign's flight; [`simulate`] flies [`Flight::of`]),
/// with its scenario's settings.
pub fn simulate_flight(flight: &Flight, method: Method) -> Result<SimResult, SimError> {
    simulate_flight_with(flight, method, &SimConfig::of(&flight.scenario)?)
}

/// [`simulate`] with explicit controller gains.
pub fn simulate_with_gains(
    scenario: &Scenario,
    method: Method,
    gains: Gains,
) -> Result<SimResult, SimError> {
    simulate_with(
        scenario,
        method,
        &SimConfig {
            gains,
            ..SimConfig::of(scenario)?
        },
    )
}

/// [`simulate`] with explicit gains and FDD settings.
pub fn simulate_with(
    scenario: &Scenario,
    method: Method,
    config: &SimConfig,
) -> Result<SimResult, SimError> {
    simulate_flight_with(&Flight::of(scenario), method, config)
}

/// [`simulate_flight`] with explicit gains and FDD settings. The stages get the nominal
/// vehicle (`scenario.vehicle`) and the reference only; the plant gets the flight.
pub fn simulate_flight_with(
    flight: &Flight,
    method: Method,
    config: &SimConfig,
) -> Result<SimResult, SimError> {
    simulate_flight_inspecting(flight, method, config, |_| {})
}

/// [`simulate_flight_with`], handing every frame's fault estimate to `inspect` (the FDD
/// calibration reads the residual of every frame, not only the time series' rows).
pub fn simulate_flight_inspecting(
    flight: &Flight,
    method: Method,
    config: &SimConfig,
    mut inspect: impl FnMut(&FaultEstimate),
) -> Result<SimResult, SimError> {
    simulate_flight_observing(flight, method, config, |o| inspect(o.estimate))
}

/// The in-process loop times its stages on one frame in this many (the summary's `compute`
/// is their mean over those frames).
pub const COST_SAMPLE_EVERY: u64 = 16;

/// Nanoseconds from `a` to `b`, 0 on an untimed frame.
fn span_ns(a: Option<Instant>, b: Option<Instant>) -> u128 {
    match (a, b) {
        (Some(a), Some(b)) => (b - a).as_nanos(),
        _ => 0,
    }
}

/// One frame of an in-process flight, seen before the plant steps: what each stage received
/// and sent (stamped with the frame's header, as the runtime stamps them).
#[derive(Debug, Clone, Copy)]
pub struct Observation<'a> {
    pub plant: &'a Plant,
    pub measured: &'a StateSample,
    pub virtual_input: &'a VirtualInput,
    pub estimate: &'a FaultEstimate,
    pub command: &'a MotorCommand,
}

/// [`simulate_flight_with`], handing every frame to `observe` (the flight log writes it).
pub fn simulate_flight_observing(
    flight: &Flight,
    method: Method,
    config: &SimConfig,
    mut observe: impl FnMut(&Observation<'_>),
) -> Result<SimResult, SimError> {
    let scenario = &flight.scenario;
    let params = scenario.vehicle;
    let mut plant = Plant::for_flight(flight)?;
    let mut controller =
        FlightController::with_gains(method, params, scenario.trajectory, config.gains)
            .with_world(scenario.stage_world());
    let mut fdd = method
        .has_fdd()
        .then(|| FaultDetector::new(params, config.fdd).with_world(scenario.stage_world()));
    let mut allocator = AllocatorStage::for_method(method, &params)?;

    let frames = scenario.frames();
    let mut recorder = FlightRecorder::new(scenario);
    let mut cost_ns = [0u128; 4];
    let mut timed_frames = 0u64;
    let mut estimate = FaultEstimate::default();
    let mut applied: Option<MotorCommand> = None;

    for k in 0..frames {
        if !recorder.begin_frame(&plant) {
            break;
        }
        // The stages' compute is timed on every COST_SAMPLE_EVERY-th frame only: a clock read
        // cost about 100 ns on the development VM (half the controller's step), and eight of
        // them a frame were a seventh of the frame (`cargo bench -p octo --bench frame`).
        let timed = k.is_multiple_of(COST_SAMPLE_EVERY);
        timed_frames += u64::from(timed);
        let now = || timed.then(Instant::now);
        let t0 = now();
        let measured = plant.measure();
        let t1 = now();
        // The allocator's report of the previous frame, as the controller process reads it.
        if let Some(applied) = &applied {
            controller.note_applied(applied);
        }
        let mut u = controller.step(&measured, FRAME_PERIOD_S);
        let t2 = now();
        if let Some(fdd) = fdd.as_mut() {
            // The commands the plant applied up to this sample, as the FDD process reads them.
            if let Some(applied) = &applied {
                fdd.note_command(&applied.rotor_speed_cmd_rad_s);
            }
            estimate = fdd.step(&measured, FRAME_PERIOD_S);
        }
        let t3 = now();
        let mut command = allocator.command(&u, &estimate);
        let t4 = now();
        // Stamped as the runtime stamps what a stage publishes: the header of its input.
        u.header = measured.header;
        estimate.header = measured.header;
        command.header = measured.header;
        observe(&Observation {
            plant: &plant,
            measured: &measured,
            virtual_input: &u,
            estimate: &estimate,
            command: &command,
        });
        let cmd = command.rotor_speed_cmd_rad_s;
        applied = Some(command);
        recorder.record(&plant, &u, &estimate, &cmd);
        let t5 = now();
        plant.step(&cmd);
        let t6 = now();
        cost_ns[0] += span_ns(t0, t1) + span_ns(t5, t6);
        cost_ns[1] += span_ns(t1, t2);
        if fdd.is_some() {
            cost_ns[2] += span_ns(t2, t3);
        }
        cost_ns[3] += span_ns(t3, t4);
    }
    let per_frame_us = |ns: u128| ns as f64 / timed_frames.max(1) as f64 / 1000.0;
    let compute = ComputeCost {
        plant_us: per_frame_us(cost_ns[0]),
        controller_us: per_frame_us(cost_ns[1]),
        fdd_us: per_frame_us(cost_ns[2]),
        allocator_us: per_frame_us(cost_ns[3]),
    };
    let record = recorder.finish(flight, method, &plant, compute);
    Ok(SimResult {
        summary: record.summary,
        timeseries: record.timeseries,
        detections: record.detections,
    })
}
