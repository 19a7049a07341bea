//! Scratch: prints the FDD's health and residuals around a fault (development aid).
use octo_allocator::stage::AllocatorStage;
use octo_controller::FlightController;
use octo_fdd::{DetectorConfig, FaultDetector};
use octo_model::FRAME_PERIOD_S;
use octo_plant::Plant;
use shared_types::flight::Flight;
use shared_types::scenario::{Method, Scenario};

fn main() -> anyhow::Result<()> {
    let args: Vec<String> = std::env::args().collect();
    let s = Scenario::load(std::path::Path::new(&args[1]))?;
    let seed: u64 = args[2].parse()?;
    let method = Method::AftcOnline;
    let flight = Flight::draw(&s, seed);
    println!("faults {:?}", flight.faults);
    let p = s.vehicle;
    let mut plant = Plant::for_flight(&flight)?;
    let mut c = FlightController::new(method, p, s.trajectory);
    let mut f = FaultDetector::new(p, DetectorConfig::default());
    let mut a = AllocatorStage::for_method(method, &p)?;
    let t0 = flight.faults[0].t_s;
    for _ in 0..s.frames() {
        let m = plant.measure();
        let u = c.step(&m, FRAME_PERIOD_S);
        let e = f.step(&m, FRAME_PERIOD_S);
        let cmd = a.allocate(u.thrust_n, &u.torque_n_m, &e);
        let t = m.header.sim_time_s;
        let window = std::env::var("TRACE_S")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.8);
        let every: u64 = std::env::var("TRACE_EVERY")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(10);
        let from: f64 = std::env::var("TRACE_FROM")
            .ok()
            .and_then(|v| v.parse().ok())
            .unwrap_or(0.01);
        if t > t0 - from && t < t0 + window && m.header.frame % every == 0 {
            println!(
                "{:.3} r {:+.4} {:+.4} {:+.5} h {:?} fm {:02x} sm {:02x} z {:.2} att {:+.3} {:+.3} cmd {:?}",
                t - t0,
                e.residual_rad[0],
                e.residual_rad[1],
                e.residual_rad[2],
                e.health.map(|h| (h * 100.0).round() / 100.0),
                e.failed_mask,
                e.suspect_mask,
                m.position_m[2],
                m.attitude_rad[0],
                m.attitude_rad[1],
                cmd.map(|c| c.round() as i64)
            );
        }
        plant.step(&cmd);
    }
    Ok(())
}
