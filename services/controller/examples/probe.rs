//! Scratch: probe one setting. probe METHOD WZ WATT SHARE EPS_Z EPS_ATT FLIGHTS SECONDS
use octo::sim::{SimConfig, simulate_flight_with};
use octo_controller::gains::Gains;
use octo_controller::pid::PidGains;
use octo_controller::sta::StaGains;
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};
fn main() -> anyhow::Result<()> {
    let a: Vec<String> = std::env::args().collect();
    let method = <Method as clap::ValueEnum>::from_str(&a[1], false).map_err(anyhow::Error::msg)?;
    let f = |i: usize| a[i].parse::<f64>().unwrap_or(0.0);
    let (wz, wa, share, ez, ea, n, secs) = (f(2), f(3), f(4), f(5), f(6), f(7) as u64, f(8));
    let mut g = Gains::default();
    let sz = StaGains::triple_pole(wz, share, ez);
    let sa = StaGains::triple_pole(wa, share, ea);
    g.sta = [sz, sa, sa, sa];
    g.pid = [PidGains::triple_pole(wz), PidGains::triple_pole(wa), PidGains::triple_pole(wa), PidGains::triple_pole(wa)];
    g.pd = [PidGains::double_pole(wz), PidGains::double_pole(wa), PidGains::double_pole(wa), PidGains::double_pole(wa)];
    let cfg = SimConfig { gains: g, ..SimConfig::default() };
    println!("{:?}", sa);
    let tl = Scenario::load(std::path::Path::new("launch/scenarios/total-loss.toml"))?;
    let s = simulate_flight_with(&Flight::of(&tl), method, &cfg)?.summary;
    println!("ideal 1537: crashed {} {:?} max {:.2} mm", s.crashed, s.crash_t_s, s.tracking.max_error_m * 1e3);
    let r = Scenario::load(std::path::Path::new("launch/campaigns/realistic-fault-free.toml"))?.with_duration_s(secs)?;
    for k in 0..n {
        let fl = Flight::draw(&r, flight_seed(7, "tune-realistic-fault-free", k));
        let s = simulate_flight_with(&fl, method, &cfg)?.summary;
        println!("realistic {k}: crashed {} {:?} max {:.3} m rms {:.3}", s.crashed, s.crash_t_s, s.tracking.max_error_m, s.tracking.rms_error_m);
    }
    Ok(())
}
