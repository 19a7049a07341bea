//! Scratch: when does the persistent residual peak occur?
use octo::calibrate::PersistentPeak;
use octo::sim::{SimConfig, simulate_flight_inspecting};
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};
fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let s = Scenario::load(std::path::Path::new(&a[1]))?;
    for k in 0..3 {
        let f = Flight::draw(&s, flight_seed(1001, &s.name, k));
        let mut c = SimConfig::default();
        c.fdd.threshold_rad = [f64::INFINITY; 3];
        let mut p = PersistentPeak::new(10);
        let (mut best, mut at, mut frame) = (0.0, 0u64, 0u64);
        let mut hist = [0u64; 8];
        simulate_flight_inspecting(&f, Method::AftcOnline, &c, |e| {
            frame += 1;
            p.push(e.residual_rad[0].abs().max(e.residual_rad[1].abs()));
            if p.peak() > best {
                best = p.peak();
                at = frame;
            }
            let r = e.residual_rad[0].abs().max(e.residual_rad[1].abs());
            let b = ((r / 0.002) as usize).min(7);
            hist[b] += 1;
        })?;
        println!(
            "flight {k}: peak {best:.4} at {:.3} s; |r| histogram (0.002 bins) {hist:?}",
            at as f64 / 1000.0
        );
    }
    Ok(())
}
