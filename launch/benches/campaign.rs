//! Campaign throughput: flights per core-second and the speed-up of two workers over one, in
//! one run on the same campaign (so the ratio survives a machine whose speed drifts), plus
//! the realistic world's frame cost against the ideal one's.
//!
//! ```text
//! cargo bench -p octo --bench campaign                    # prints the table
//! OCTO_README=docs/performance.md cargo bench -p octo --bench campaign   # and its block there
//! ```
//!
//! The campaign: `launch/campaigns/random-fault.toml` cut to 40 s (a random single fault at
//! 20–40 s in the realistic world), methods sta and aftc-online, 12 worlds: 24 flights. Each
//! job count is flown twice, alternating (1, 2, 1, 2), and the faster of each is kept; the
//! rows of every run must be identical (the result does not depend on the job count).

use std::path::PathBuf;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use indicatif::ProgressBar;
use octo::campaign::{CampaignSpec, Shard};
use shared_types::scenario::{Method, Scenario};

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let file = root.join("launch/campaigns/random-fault.toml");
    let duration_s = 40.0;
    let flights = 12;
    let methods = [Method::Sta, Method::AftcOnline];
    let spec = |jobs| {
        CampaignSpec::new(
            std::slice::from_ref(&file),
            &methods,
            flights,
            1,
            Some(duration_s),
            Shard::WHOLE,
            jobs,
        )
        .expect("campaign spec")
    };
    let interrupt = AtomicBool::new(false);
    let fly = |jobs| {
        let t = Instant::now();
        let r = octo::campaign::run_campaign(&spec(jobs), &interrupt, &ProgressBar::hidden())
            .expect("campaign");
        (t.elapsed().as_secs_f64(), r)
    };
    let mut best = [f64::INFINITY; 2];
    let mut reference = None;
    for round in 0..4 {
        let jobs = 1 + round % 2;
        let (wall_s, r) = fly(jobs);
        best[jobs - 1] = best[jobs - 1].min(wall_s);
        let rows = (r.flights.clone(), r.faults.clone());
        match &reference {
            None => reference = Some(rows),
            Some(first) => assert_eq!(first, &rows, "the rows depend on the job count"),
        }
    }
    let n = (flights as usize * methods.len()) as f64;
    let per_core_1 = n / best[0];
    let per_core_2 = n / (best[1] * 2.0);
    let speedup = best[0] / best[1];

    // The frame cost of one flight of the same scenario, ideal against realistic world.
    let mut realistic = Scenario::load(&file).expect("scenario");
    realistic = realistic.with_duration_s(duration_s).expect("duration");
    let mut ideal = realistic.clone();
    ideal.world = Default::default();
    let frame_us = |s: &Scenario| {
        let t = Instant::now();
        let r = octo::sim::simulate(s, Method::Sta).expect("flight");
        t.elapsed().as_secs_f64() * 1e6 / r.summary.steps.max(1) as f64
    };
    let (ideal_us, realistic_us) = (frame_us(&ideal), frame_us(&realistic));

    let table = format!(
        "| measurement | value |\n|---|---|\n\
         | campaign, 1 worker | {:.2} s for {n:.0} flights of {duration_s:.0} s: {per_core_1:.1} flights per core-second |\n\
         | campaign, 2 workers | {:.2} s: {per_core_2:.1} flights per core-second |\n\
         | speed-up of 2 workers over 1 | {speedup:.2}× |\n\
         | one in-process frame, sta, ideal / realistic world | {ideal_us:.2} / {realistic_us:.2} µs ({:.2}×) |\n",
        best[0],
        best[1],
        realistic_us / ideal_us,
    );
    println!("{table}");
    let block = format!(
        "Measured with `OCTO_README=docs/performance.md cargo bench -p octo --bench campaign` (random-fault \
         cut to {duration_s:.0} s, sta and aftc-online, {flights} worlds; best of two runs per \
         worker count, this machine, {} logical CPUs; identical rows for both):\n\n{table}",
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    );
    match octo::compare::update_readme_from_env(BEGIN, END, &block) {
        Ok(Some(path)) => eprintln!("updated {}", path.display()),
        Ok(None) => {}
        Err(e) => eprintln!("cannot update the campaign throughput block: {e:#}"),
    }
}

/// Markers of the block in docs/performance.md ("Campaign throughput").
const BEGIN: &str = "<!-- bench campaign: begin (generated, do not edit) -->";
const END: &str = "<!-- bench campaign: end -->";
