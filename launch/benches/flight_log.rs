//! The flight log's size and cost: the 400 s total-loss flight (launch/scenarios/total-loss.toml,
//! hybrid) in-process with `--log none` against `--log full` (flight.mcap), in one run and
//! alternating (none, full, none, full; the faster of each kept), so the ratio survives a
//! machine whose speed drifts.
//!
//! ```text
//! cargo bench -p octo --bench flight_log                    # prints the table
//! OCTO_README=docs/flightlog.md cargo bench -p octo --bench flight_log   # and its block there
//! ```

use std::path::PathBuf;
use std::time::Instant;

use octo::sim::SimConfig;
use shared_types::flight::Flight;
use shared_types::scenario::{Method, Scenario};

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let scenario =
        Scenario::load(&root.join("launch/scenarios/total-loss.toml")).expect("scenario");
    let method = Method::Hybrid;
    let flight = Flight::of(&scenario);
    let dir = std::env::temp_dir().join(format!("octo-bench-log-{}", std::process::id()));
    let mut best = [f64::INFINITY; 2];
    let mut bytes = 0;
    let mut messages = 0;
    let mut digests = Vec::new();
    for round in 0..4 {
        let full = round % 2 == 1;
        let t = Instant::now();
        let summary = if full {
            let (r, stats) =
                octo::flight_log::simulate_logged(&flight, method, &SimConfig::default(), &dir)
                    .expect("logged flight");
            bytes = stats.bytes;
            messages = stats.messages;
            r.summary
        } else {
            octo::sim::simulate_flight(&flight, method)
                .expect("flight")
                .summary
        };
        best[usize::from(full)] = best[usize::from(full)].min(t.elapsed().as_secs_f64());
        digests.push(summary.trajectory_digest);
    }
    let _ = std::fs::remove_dir_all(&dir);
    assert!(
        digests.windows(2).all(|w| w[0] == w[1]),
        "logging changed the flight"
    );
    let frames = scenario.frames() as f64;
    let table = format!(
        "| measurement | value |\n|---|---|\n\
         | flight.mcap of the 400 s flight | {:.1} MB ({:.0} bytes per frame, {:.1} messages per frame) |\n\
         | `--log none` | {:.2} s ({:.2} µs per frame) |\n\
         | `--log full` | {:.2} s ({:.2} µs per frame) |\n\
         | slowdown of `full` over `none` | {:.1}× |\n",
        bytes as f64 / 1e6,
        bytes as f64 / frames,
        messages as f64 / frames,
        best[0],
        best[0] * 1e6 / frames,
        best[1],
        best[1] * 1e6 / frames,
        best[1] / best[0],
    );
    println!("{table}");
    let block = format!(
        "Measured with `OCTO_README=docs/flightlog.md cargo bench -p octo --bench flight_log` (total-loss, \
         hybrid, 400 s in-process; best of two runs each, alternating, this machine, {} logical \
         CPUs; the same trajectory digest with and without the log):\n\n{table}",
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    );
    match octo::compare::update_readme_from_env(BEGIN, END, &block) {
        Ok(Some(path)) => eprintln!("updated {}", path.display()),
        Ok(None) => {}
        Err(e) => eprintln!("cannot update the flight-log block: {e:#}"),
    }
}

/// Markers of the block in docs/flightlog.md ("Size and cost").
const BEGIN: &str = "<!-- bench flight-log: begin (generated, do not edit) -->";
const END: &str = "<!-- bench flight-log: end -->";
