//! How the FDD thresholds of `services/fdd/src/lib.rs` were chosen — rerun it to check:
//!
//! ```text
//! cargo run --release --example calibrate_fdd
//! ```
//!
//! Flies the 400 s fault-free and motor-noise scenarios with every FDD method, with detection
//! disabled (infinite thresholds, so no reallocation changes the flight), and prints the largest
//! |residual| per axis; the thresholds are three times the largest over all of them.

use anyhow::Context;
use octo::sim::{SimConfig, simulate_with};
use octo_fdd::DetectorConfig;
use shared_types::scenario::{Method, Scenario};

fn main() -> anyhow::Result<()> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("scenarios");
    let config = SimConfig {
        fdd: DetectorConfig {
            threshold_rad: [f64::INFINITY; 3],
            ..Default::default()
        },
        ..Default::default()
    };
    let mut overall = [0.0f64; 3];
    for name in ["fault-free", "motor-noise"] {
        let scenario = Scenario::load(&root.join(format!("{name}.toml"))).context("scenario")?;
        for method in Method::ALL.into_iter().filter(|m| m.has_fdd()) {
            let r = simulate_with(&scenario, method, &config)?;
            let mut peak = [0.0f64; 3];
            // Skip the take-off second.
            for row in r.timeseries.rows.iter().filter(|row| row.t_s() >= 1.0) {
                for (p, r) in peak.iter_mut().zip(row.residual_rad()) {
                    *p = p.max(r.abs());
                }
            }
            println!(
                "{name:12} {:13} peak |r| roll {:.3e} pitch {:.3e} yaw {:.3e} rad",
                method.name(),
                peak[0],
                peak[1],
                peak[2]
            );
            for k in 0..3 {
                overall[k] = overall[k].max(peak[k]);
            }
        }
    }
    println!(
        "thresholds (3 × peak): roll {:.3e} pitch {:.3e} yaw {:.3e} rad",
        3.0 * overall[0],
        3.0 * overall[1],
        3.0 * overall[2]
    );
    Ok(())
}
