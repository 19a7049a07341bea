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

/// Why a simulation could not start.
#[derive(Debug, thiserror::Error)]
pub enum SimError {
    /// The plant refused the scenario.
    #[error("plant: {0}")]
    Plant(#[from] PlantError),
    /// The allocator could not be built for these vehicle parameters.
    #[error("allocator: {0}")]
    Allocator(#[from] AllocatorError),
}

/// Everything a run produces.
#[derive(Debug, Clone)]
pub struct SimResult {
    pub summary: Summary,
    pub timeseries: Timeseries,
    /// Every FDD decision, in order.
    pub detections: Vec<Detection>,
}

/// Settings of a run besides the scenario (defaults: the shipped gains and FDD settings).
#[derive(Debug, Clone, Copy, Default)]
pub struct SimConfig {
    pub gains: Gains,
    pub fdd: DetectorConfig,
}

/// Runs `scenario` with `method` to the end (or to a crash), in the flight of its own seed.
pub fn simulate(scenario: &Scenario, method: Method) -> Result<SimResult, SimError> {
    simulate_with(scenario, method, &SimConfig::default())
}

/// Flies `flight` with `method` (a campaign's flight; [`simulate`] flies [`Flight::of`]).
pub fn simulate_flight(flight: &Flight, method: Method) -> Result<SimResult, SimError> {
    simulate_flight_with(flight, method, &SimConfig::default())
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
            ..SimConfig::default()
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
        FlightController::with_gains(method, params, scenario.trajectory, config.gains);
    let mut fdd = method
        .has_fdd()
        .then(|| FaultDetector::new(params, config.fdd));
    let mut allocator = AllocatorStage::for_method(method, &params)?;

    let frames = scenario.frames();
    let mut recorder = FlightRecorder::new(scenario);
    let mut cost_ns = [0u128; 4];
    let mut estimate = FaultEstimate::default();

    for _ in 0..frames {
        if !recorder.begin_frame(&plant) {
            break;
        }
        let t0 = Instant::now();
        let measured = plant.measure();
        let t1 = Instant::now();
        let mut u = controller.step(&measured, FRAME_PERIOD_S);
        let t2 = Instant::now();
        if let Some(fdd) = fdd.as_mut() {
            estimate = fdd.step(&measured, FRAME_PERIOD_S);
            cost_ns[2] += t2.elapsed().as_nanos();
        }
        let t3 = Instant::now();
        let cmd = allocator.allocate(u.thrust_n, &u.torque_n_m, &estimate);
        let t4 = Instant::now();
        // Stamped as the runtime stamps what a stage publishes: the header of its input.
        u.header = measured.header;
        estimate.header = measured.header;
        observe(&Observation {
            plant: &plant,
            measured: &measured,
            virtual_input: &u,
            estimate: &estimate,
            command: &MotorCommand {
                header: measured.header,
                rotor_speed_cmd_rad_s: cmd,
            },
        });
        recorder.record(&plant, &u, &estimate, &cmd);
        let t5 = Instant::now();
        plant.step(&cmd);
        let t6 = Instant::now();
        cost_ns[0] += (t1 - t0 + (t6 - t5)).as_nanos();
        cost_ns[1] += (t2 - t1).as_nanos();
        cost_ns[3] += (t4 - t3).as_nanos();
    }
    let steps = plant.frame().max(1);
    let per_frame_us = |ns: u128| ns as f64 / steps as f64 / 1000.0;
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
