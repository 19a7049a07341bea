//! How the default gains of `services/controller/src/gains.rs` were chosen — rerun it to check.
//!
//! ```text
//! cargo run --release --example tune -- sta
//! cargo run --release --example tune -- pid
//! ```
//!
//! Both methods get the same treatment: a grid over their gains, two short test flights
//! (30 s of fault-free helix; the paper's four total losses of motors 1, 5, 3, 7 compressed to
//! 8, 16, 24, 32 s of a 40 s helix), and one rule: among the settings that do not crash and
//! whose fault-free rotor commands vary by at most `SMOOTHNESS_LIMIT` rad/s per second of
//! flight (no chattering), take the one with the smallest deviation after the losses.

use anyhow::Context;
use octo::sim::simulate_with_gains;
use octo_controller::gains::Gains;
use octo_controller::pid::PidGains;
use rayon::prelude::*;
use shared_types::scenario::{Method, Scenario};

/// Fault-free command total variation allowed, rad/s per second of flight.
const SMOOTHNESS_LIMIT: f64 = 600.0;

const FAULT_FREE: &str =
    "name = 'tune-fault-free'\nduration_s = 30.0\n[trajectory]\nkind = 'helix'\n";
const TOTAL_LOSS: &str = "name = 'tune-total-loss'\nduration_s = 40.0\n[trajectory]\nkind = 'helix'\n\
    [[faults]]\nt_s = 8.0\nmotor = 1\nloss = 1.0\n[[faults]]\nt_s = 16.0\nmotor = 5\nloss = 1.0\n\
    [[faults]]\nt_s = 24.0\nmotor = 3\nloss = 1.0\n[[faults]]\nt_s = 32.0\nmotor = 7\nloss = 1.0\n";

fn candidates(method: Method) -> Vec<(String, Gains)> {
    let mut out = Vec::new();
    match method {
        Method::Sta => {
            for alpha_z in [10.0, 20.0] {
                for alpha_att in [8.0, 12.0, 16.0] {
                    for gamma1 in [120.0, 200.0] {
                        for gamma2 in [200.0, 400.0] {
                            for smoothing in [0.5, 1.0] {
                                let mut g = Gains::default();
                                for (axis, s) in g.sta.iter_mut().enumerate() {
                                    s.alpha = if axis == 0 { alpha_z } else { alpha_att };
                                    s.gamma1 = gamma1;
                                    s.gamma2 = gamma2;
                                    s.smoothing = smoothing;
                                }
                                let name = format!(
                                    "alpha_z {alpha_z} alpha_att {alpha_att} gamma1 {gamma1} gamma2 {gamma2} delta {smoothing}"
                                );
                                out.push((name, g));
                            }
                        }
                    }
                }
            }
        }
        // The PID baseline (main accepts only `sta` and `pid`).
        _ => {
            for omega_z in [2.0, 4.0, 6.0] {
                for omega_att in [6.0, 10.0, 15.0, 20.0, 25.0, 30.0] {
                    let mut g = Gains::default();
                    g.pid[0] = PidGains::triple_pole(omega_z);
                    for p in &mut g.pid[1..] {
                        *p = PidGains::triple_pole(omega_att);
                    }
                    out.push((format!("omega_z {omega_z} omega_att {omega_att}"), g));
                }
            }
        }
    }
    out
}

fn main() -> anyhow::Result<()> {
    // The method's command-line name, parsed by its `ValueEnum` (as `octo --method` does).
    let method = std::env::args()
        .nth(1)
        .and_then(|arg| <Method as clap::ValueEnum>::from_str(&arg, false).ok());
    let method = match method {
        Some(m @ (Method::Sta | Method::Pid)) => m,
        _ => anyhow::bail!("usage: tune sta|pid"),
    };
    let fault_free = Scenario::from_toml_str(FAULT_FREE)?;
    let total_loss = Scenario::from_toml_str(TOTAL_LOSS)?;
    let mut rows = candidates(method)
        .into_par_iter()
        .map(|(name, g)| -> anyhow::Result<_> {
            let a = simulate_with_gains(&fault_free, method, g)
                .context("fault-free")?
                .summary;
            let b = simulate_with_gains(&total_loss, method, g)
                .context("total-loss")?
                .summary;
            let tv = a.smoothness.rotor_cmd_total_variation_rad_s / fault_free.duration_s;
            let ok = !a.crashed && !b.crashed && tv <= SMOOTHNESS_LIMIT;
            Ok((ok, b.tracking.max_error_m, tv, b.crashed, name))
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    rows.sort_by(|x, y| y.0.cmp(&x.0).then(x.1.total_cmp(&y.1)));
    println!("eligible  max deviation (m)  fault-free command TV (rad/s/s)  crashed  gains");
    for (ok, dev, tv, crashed, name) in &rows {
        println!("{ok:8}  {dev:17.4}  {tv:31.0}  {crashed:7}  {name}");
    }
    let best = rows
        .first()
        .filter(|r| r.0)
        .context("no eligible setting")?;
    println!(
        "\nchosen for {method}: {} (max deviation {:.4} m)",
        best.4, best.1
    );
    Ok(())
}
