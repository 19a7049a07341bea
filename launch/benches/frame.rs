//! What one in-process frame costs against the compute of its four stages, measured in the
//! same run: the overhead of the simulator's loop (recorder, digest, metrics, time series,
//! the per-stage timers) over the stages' own work.
//!
//! ```text
//! cargo bench -p octo --bench frame                              # prints the table
//! OCTO_README=docs/runtime.md cargo bench -p octo --bench frame  # and updates docs/runtime.md
//! ```
//!
//! One flight of the 400 s total-loss scenario with method `hybrid` (the one that runs all four
//! stages) is flown by `octo::sim::simulate` and timed as a whole; every frame's stage inputs
//! are kept. Each stage is then timed alone, a fresh instance fed the recorded inputs of every
//! frame in order: the plant its motor commands (it flies the same trajectory: checked), the
//! controller and the FDD the measured states, the allocator the virtual inputs and fault
//! estimates. Each timing is the best of three passes, alternating, so that a machine that
//! drifts during the run moves all rows alike.

use std::hint::black_box;
use std::path::PathBuf;
use std::time::Instant;

use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_fdd::FaultDetector;
use octo_model::FRAME_PERIOD_S;
use octo_plant::Plant;
use shared_types::flight::Flight;
use shared_types::messages::{FaultEstimate, StateSample, VirtualInput};
use shared_types::scenario::{Method, Scenario};

const PASSES: usize = 3;

/// One frame's stage inputs.
struct Inputs {
    measured: StateSample,
    virtual_input: VirtualInput,
    estimate: FaultEstimate,
    command: [f64; 8],
}

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let mut scenario = Scenario::load(&root.join("launch/scenarios/total-loss.toml"))
        .expect("total-loss scenario");
    let method = Method::Hybrid;
    scenario.method = method;
    let flight = Flight::of(&scenario);
    let params = scenario.vehicle;

    let mut frames: Vec<Inputs> = Vec::with_capacity(scenario.frames() as usize);
    octo::sim::simulate_flight_observing(&flight, method, &octo::sim::SimConfig::default(), |o| {
        frames.push(Inputs {
            measured: *o.measured,
            virtual_input: *o.virtual_input,
            estimate: *o.estimate,
            command: o.command.rotor_speed_cmd_rad_s,
        });
    })
    .expect("recording flight");
    let n = frames.len() as f64;
    let per_frame_us = |t: Instant| t.elapsed().as_secs_f64() * 1e6 / n;

    let mut loop_us = f64::INFINITY;
    let mut stage_us = [f64::INFINITY; 4];
    let mut same_flight = true;
    for _ in 0..PASSES {
        let t = Instant::now();
        let sim = octo::sim::simulate(&scenario, method).expect("simulation");
        loop_us = loop_us.min(per_frame_us(t));
        black_box(&sim);

        let mut plant = Plant::for_flight(&flight).expect("plant");
        let t = Instant::now();
        for f in &frames {
            black_box(plant.measure());
            plant.step(&f.command);
        }
        stage_us[0] = stage_us[0].min(per_frame_us(t));
        let end = plant.state().position_m;
        same_flight &= plant.frame() as usize == frames.len()
            && sim.summary.final_state.get(..3) == Some(&[end.x, end.y, end.z][..]);

        let mut controller = FlightController::with_gains(
            method,
            params,
            scenario.trajectory,
            octo::sim::SimConfig::default().gains,
        )
        .with_world(scenario.stage_world());
        let t = Instant::now();
        for f in &frames {
            black_box(controller.step(&f.measured, FRAME_PERIOD_S));
        }
        stage_us[1] = stage_us[1].min(per_frame_us(t));

        let mut fdd = FaultDetector::new(params, octo::sim::SimConfig::default().fdd);
        let t = Instant::now();
        for f in &frames {
            black_box(fdd.step(&f.measured, FRAME_PERIOD_S));
        }
        stage_us[2] = stage_us[2].min(per_frame_us(t));

        let mut allocator = AllocatorStage::for_method(method, &params).expect("allocator");
        let t = Instant::now();
        for f in &frames {
            let u = &f.virtual_input;
            black_box(allocator.allocate(u.thrust_n, &u.torque_n_m, &f.estimate));
        }
        stage_us[3] = stage_us[3].min(per_frame_us(t));
    }
    assert!(
        same_flight,
        "the plant fed the recorded commands must fly the recorded flight"
    );
    let sum_us: f64 = stage_us.iter().sum();
    let table = format!(
        "| per frame | µs | share of the frame |\n|---|---|---|\n\
         | plant (measure + step) | {:.3} | {:.0} % |\n\
         | controller | {:.3} | {:.0} % |\n\
         | FDD | {:.3} | {:.0} % |\n\
         | allocator | {:.3} | {:.0} % |\n\
         | sum of the four stages | {sum_us:.3} | {:.0} % |\n\
         | in-process frame (`octo::sim::simulate`) | {loop_us:.3} | 100 % |\n\
         | **frame / sum of stages** | **{:.2}** (target ≤ 1.3) | |\n",
        stage_us[0],
        100.0 * stage_us[0] / loop_us,
        stage_us[1],
        100.0 * stage_us[1] / loop_us,
        stage_us[2],
        100.0 * stage_us[2] / loop_us,
        stage_us[3],
        100.0 * stage_us[3] / loop_us,
        100.0 * sum_us / loop_us,
        loop_us / sum_us,
    );
    println!("{table}");
    let cpus = std::thread::available_parallelism().map_or(0, |c| c.get());
    let block = format!(
        "Measured with `OCTO_README=docs/runtime.md cargo bench -p octo --bench frame` (400 s total-loss, method hybrid, {} frames; each row the best of {PASSES} passes, alternating; this machine, {cpus} logical CPUs):\n\n{table}",
        frames.len()
    );
    match octo::compare::update_readme_from_env(BEGIN, END, &block) {
        Ok(Some(path)) => eprintln!("updated {}", path.display()),
        Ok(None) => {}
        Err(e) => eprintln!("cannot update the frame block: {e:#}"),
    }
}

/// Markers of the block in `docs/runtime.md` ("The in-process frame").
const BEGIN: &str = "<!-- bench frame: begin (generated, do not edit) -->";
const END: &str = "<!-- bench frame: end -->";
