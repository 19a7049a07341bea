//! How the FDD thresholds of `services/fdd/src/lib.rs` were chosen — rerun it to check:
//!
//! ```text
//! cargo run --release --example calibrate_fdd
//! ```
//!
//! Flies the calibration flights — the 400 s fault-free and motor-noise scenarios with the
//! calibration seeds, `CALIBRATION_SEEDS` of `tests/fdd_flights.rs` — with every FDD method,
//! with detection disabled (infinite thresholds, so no reallocation changes the flight), and
//! prints the largest |residual| per axis (time-series rows, 100 Hz, from 1 s); the thresholds
//! are three times the largest over all of them, rounded up. Only these flights: the held-out
//! flights of the same file (`evaluation_flights`) are what `tests/fdd_results.rs` judges the
//! thresholds on, so none of them may be used here.

use octo::sim::{SimConfig, simulate_with};
use octo_fdd::DetectorConfig;
use shared_types::scenario::Method;

// The evaluation set in this file is the test's, not ours.
#[allow(dead_code)]
#[path = "../../tests/fdd_flights.rs"]
mod fdd_flights;

fn main() -> anyhow::Result<()> {
    let config = SimConfig {
        fdd: DetectorConfig {
            threshold_rad: [f64::INFINITY; 3],
            ..Default::default()
        },
        ..Default::default()
    };
    let mut overall = [0.0f64; 3];
    for scenario in fdd_flights::calibration_flights() {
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
                "{:19} {:13} peak |r| roll {:.3e} pitch {:.3e} yaw {:.3e} rad",
                scenario.name,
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
