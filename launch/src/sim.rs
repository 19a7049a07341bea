//! The in-process simulator: the plant, controller, FDD and allocator libraries composed in
//! one process, in the frame order of design.md §6 — the reference result every multi-process
//! run is compared with.

use std::time::Instant;

use octo_allocator::AllocatorError;
use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_controller::gains::Gains;
use octo_fdd::{DetectorConfig, FaultDetector};
use octo_plant::{Plant, PlantError, PlantState};
use shared_types::messages::FaultEstimate;
use shared_types::metrics::{
    ComputeCost, Detection, FrameRecord, MetricsRecorder, Summary, TrajectoryDigest,
    attribute_detections, is_crashed,
};
use shared_types::scenario::{Method, Scenario};
use shared_types::{FRAME_PERIOD_S, ROTOR_COUNT};

use crate::timeseries::{Timeseries, TimeseriesRow};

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

/// Runs `scenario` with `method` to the end (or to a crash).
pub fn simulate(scenario: &Scenario, method: Method) -> Result<SimResult, SimError> {
    simulate_with(scenario, method, &SimConfig::default())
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
    let params = scenario.vehicle;
    let start = PlantState::at_rest_in_hover(
        &params,
        octo_controller::reference::Trajectory::new(scenario.trajectory)
            .at(0.0)
            .position_m,
    );
    let mut plant = Plant::new(
        params,
        start,
        &scenario.faults,
        scenario.sensors,
        scenario.seed,
    )?;
    let mut controller =
        FlightController::with_gains(method, params, scenario.trajectory, config.gains);
    let mut fdd = method
        .has_fdd()
        .then(|| FaultDetector::new(params, config.fdd));
    let allocator = AllocatorStage::for_method(method, &params)?;

    let frames = scenario.frames();
    let every = u64::from(scenario.output.timeseries_every_frames);
    let mut metrics = MetricsRecorder::new(scenario);
    let mut digest = TrajectoryDigest::default();
    let mut timeseries = Timeseries::with_capacity((frames / every + 1) as usize);
    let mut detections = Vec::with_capacity(ROTOR_COUNT);
    let mut crash_t_s = None;
    let mut cost_ns = [0u128; 4];
    let mut estimate = FaultEstimate::default();

    for k in 0..frames {
        let truth = plant.state();
        digest.update(plant.state_array());
        if is_crashed(truth.position_m.z, truth.tilt_rad()) {
            crash_t_s = Some(k as f64 * FRAME_PERIOD_S);
            break;
        }
        let t0 = Instant::now();
        let measured = plant.measure();
        let t1 = Instant::now();
        let u = controller.step(&measured, FRAME_PERIOD_S);
        let t2 = Instant::now();
        if let Some(fdd) = fdd.as_mut() {
            let previous = estimate.failed_mask;
            estimate = fdd.step(&measured, FRAME_PERIOD_S);
            cost_ns[2] += t2.elapsed().as_nanos();
            let new = estimate.failed_mask & !previous;
            for i in 0..ROTOR_COUNT as u8 {
                if new & (1 << i) != 0 {
                    detections.push(Detection {
                        frame: k,
                        motor: i + 1,
                    });
                }
            }
        }
        let t3 = Instant::now();
        let cmd = allocator.allocate(u.thrust_n, &u.torque_n_m, &estimate);
        let t4 = Instant::now();
        metrics.record(&FrameRecord {
            position_m: &truth.position_m.into(),
            position_ref_m: &u.position_ref_m,
            thrust_n: u.thrust_n,
            torque_n_m: &u.torque_n_m,
            rotor_cmd_rad_s: &cmd,
            rotor_speed_rad_s: &truth.rotor_speed_rad_s,
        });
        if k % every == 0 {
            let error = metrics.errors_m().last().copied().unwrap_or(0.0);
            timeseries.push(TimeseriesRow::new(
                k,
                &truth,
                &u,
                &cmd,
                plant.condition(),
                &estimate,
                error,
            ));
        }
        let t5 = Instant::now();
        plant.step(&cmd);
        let t6 = Instant::now();
        cost_ns[0] += (t1 - t0 + (t6 - t5)).as_nanos();
        cost_ns[1] += (t2 - t1).as_nanos();
        cost_ns[3] += (t4 - t3).as_nanos();
    }
    let steps = plant.frame();
    if crash_t_s.is_none() {
        digest.update(plant.state_array());
        let truth = plant.state();
        if is_crashed(truth.position_m.z, truth.tilt_rad()) {
            crash_t_s = Some(steps as f64 * FRAME_PERIOD_S);
        }
    }
    let per_frame_us = |ns: u128| {
        if steps > 0 {
            ns as f64 / steps as f64 / 1000.0
        } else {
            0.0
        }
    };
    let mut faults = metrics.fault_reports(&scenario.faults);
    let false_alarms = attribute_detections(&mut faults, &detections);
    let summary = Summary {
        scenario: scenario.name.clone(),
        method: method.name().to_string(),
        seed: scenario.seed,
        duration_s: scenario.duration_s,
        steps,
        crashed: crash_t_s.is_some(),
        crash_t_s,
        tracking: metrics.tracking(),
        faults,
        effort: metrics.effort(),
        smoothness: metrics.smoothness(),
        false_alarms,
        compute: ComputeCost {
            plant_us: per_frame_us(cost_ns[0]),
            controller_us: per_frame_us(cost_ns[1]),
            fdd_us: per_frame_us(cost_ns[2]),
            allocator_us: per_frame_us(cost_ns[3]),
        },
        final_state: plant.state().summary_vector().to_vec(),
        trajectory_digest: digest.hex(),
    };
    Ok(SimResult {
        summary,
        timeseries,
        detections,
    })
}
