//! Throughput of the multi-process chain against the in-process simulator and a raw iceoryx2
//! two-process ping-pong, measured in the same benchmark run.
//!
//! ```text
//! launch/bench-throughput.sh                 # builds the binaries, prints the table
//! OCTO_README=docs/runtime.md launch/bench-throughput.sh   # and updates docs/runtime.md
//! ```
//!
//! - in-process: `octo sim`'s loop on the 400 s total-loss scenario (method `sta`), timed
//!   around the call (the time series is kept in memory, not written);
//! - lockstep: the same scenario as five processes (`octo run --mode lockstep`), frames per
//!   second as the plant measures it from frame 0 to its last frame;
//! - raw hop: `octo-pingpong`, the same ports, notifications and wait loop with nothing else
//!   to do; one hop is half a round trip;
//! - bare chain: `octo-pingpong --chain`, the lockstep frame's four processes and five
//!   notifications with no work: what the topology costs on this machine's cores;
//! - placement: the bare chain pinned two and two, and all on one CPU; the ping-pong on one
//!   CPU (`--cpus`): what sharing a core costs a hop.
//!
//! A lockstep frame crosses three serial hops (plant → controller and FDD in parallel →
//! allocator → plant); the table compares the measured per-frame overhead with 3 × hop (the
//! issue's budget) and with the bare chain (what four processes on these cores cost with
//! nothing to compute).

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Instant;

use octo_runtime::spec::Mode;
use shared_types::scenario::{Method, Scenario};

fn main() {
    let root = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("..");
    let bin_dir = std::env::var_os("CARGO_TARGET_DIR")
        .map_or_else(|| root.join("target"), PathBuf::from)
        .join("release");
    let mut scenario = Scenario::load(&root.join("launch/scenarios/total-loss.toml"))
        .expect("total-loss scenario");
    scenario.method = Method::Sta;
    let frames = scenario.frames() as f64;

    let t = Instant::now();
    let sim = octo::sim::simulate(&scenario, scenario.method).expect("simulation");
    let in_process_fps = frames / t.elapsed().as_secs_f64();

    let out_dir = std::env::temp_dir().join(format!("octo-bench-{}", std::process::id()));
    let request = octo_supervisor::RunRequest {
        scenario: scenario.clone(),
        mode: Mode::Lockstep,
        out_dir: out_dir.clone(),
        bin_dir: Some(bin_dir.clone()),
        wait: None,
        sched_fifo_priority: None,
        log: shared_types::run_folder::LogLevel::None,
        services_stderr: None,
    };
    let outcome = octo_supervisor::run(&request, Arc::new(AtomicBool::new(false)))
        .expect("lockstep run (build the binaries first: launch/bench-throughput.sh)");
    let _ = std::fs::remove_dir_all(&out_dir);
    assert_eq!(
        outcome.summary.trajectory_digest, sim.summary.trajectory_digest,
        "lockstep must equal in-process"
    );
    let lockstep_fps = outcome
        .summary
        .timing
        .as_ref()
        .map_or(0.0, |t| t.frames_per_s);

    let pingpong = |args: &[&str]| -> PingPong {
        let out = std::process::Command::new(bin_dir.join("octo-pingpong"))
            .args(args)
            .output()
            .expect("octo-pingpong");
        let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("ping-pong JSON");
        let f = |k: &str| v[k].as_f64().unwrap_or(0.0);
        PingPong {
            mean_us: f("rtt_mean_us"),
            p50_us: f("rtt_p50_us"),
            p99_us: f("rtt_p99_us"),
        }
    };
    let pair = pingpong(&["--round-trips", "200000"]);
    let pair_one_core = pingpong(&["--round-trips", "50000", "--cpus", "0,0"]);
    let chain = pingpong(&["--round-trips", "100000", "--chain"]);
    let chain_pinned = pingpong(&["--round-trips", "100000", "--chain", "--cpus", "0,0,1,1"]);
    let chain_one_core = pingpong(&["--round-trips", "50000", "--chain", "--cpus", "0,0,0,0"]);
    let hop_us = pair.mean_us / 2.0;

    let frame_in_us = 1e6 / in_process_fps;
    let frame_mp_us = 1e6 / lockstep_fps;
    let overhead_us = frame_mp_us - frame_in_us;
    let budget_us = 3.0 * hop_us;
    let wake = |stage: &str| {
        outcome
            .summary
            .timing
            .as_ref()
            .and_then(|t| t.stages.get(stage))
            .map_or(0.0, |s| s.wakeup_us.p50_us)
    };
    let serial_wake_us = wake("controller").max(wake("fdd")) + wake("allocator");
    let table = format!(
        "| measurement | value |\n|---|---|\n\
         | in-process, frames/s | {in_process_fps:.0} ({frame_in_us:.2} µs per frame) |\n\
         | lockstep multi-process, frames/s | {lockstep_fps:.0} ({frame_mp_us:.2} µs per frame; the 400 s mission in {:.2} s) |\n\
         | multi-process overhead per frame | {overhead_us:.2} µs |\n\
         | lockstep wake-ups p50: controller / FDD / allocator | {:.2} / {:.2} / {:.2} µs (serial: {serial_wake_us:.2} µs) |\n\
         | raw iceoryx2 ping-pong, 2 processes, round trip mean / p50 / p99 | {:.2} / {:.2} / {:.2} µs (one hop {hop_us:.2} µs) |\n\
         | 3 serial hops × raw hop | {budget_us:.2} µs (**overhead / hop budget = {:.1}**, target ≤ 1.5) |\n\
         | bare chain: the frame's 4 processes, 3 hops, 5 notifications, no work; mean / p50 / p99 | {:.2} / {:.2} / {:.2} µs (= {:.1} × hop budget) |\n\
         | overhead / bare chain | {:.2} |\n\
         | placement: bare chain pinned plant+controller on CPU 0, FDD+allocator on CPU 1 | {:.2} µs mean ({:.2} × unpinned) |\n\
         | placement: bare chain, all 4 on CPU 0 | {:.2} µs mean ({:.2} × on two CPUs) |\n\
         | placement: ping-pong, both on CPU 0 | {:.2} µs round trip mean ({:.2} × on two CPUs) |\n",
        frames / lockstep_fps,
        wake("controller"),
        wake("fdd"),
        wake("allocator"),
        pair.mean_us,
        pair.p50_us,
        pair.p99_us,
        overhead_us / budget_us,
        chain.mean_us,
        chain.p50_us,
        chain.p99_us,
        chain.mean_us / budget_us,
        overhead_us / chain.mean_us,
        chain_pinned.mean_us,
        chain_pinned.mean_us / chain.mean_us,
        chain_one_core.mean_us,
        chain_one_core.mean_us / chain.mean_us,
        pair_one_core.mean_us,
        pair_one_core.mean_us / pair.mean_us,
    );
    println!("{table}");
    let cpus = std::thread::available_parallelism().map_or(0, |n| n.get());
    let block = format!(
        "Measured with `OCTO_README=docs/runtime.md launch/bench-throughput.sh` (400 s total-loss, method sta, this machine, {cpus} logical CPUs, one run; the ping-pong and bare-chain rows time 50 000 to 200 000 round trips each):\n\n{table}"
    );
    match octo::compare::update_readme_from_env(BEGIN, END, &block) {
        Ok(Some(path)) => eprintln!("updated {}", path.display()),
        Ok(None) => {}
        Err(e) => eprintln!("cannot update the throughput block: {e:#}"),
    }
}

/// Round-trip statistics of one `octo-pingpong` run, µs.
struct PingPong {
    mean_us: f64,
    p50_us: f64,
    p99_us: f64,
}

/// Markers of the block in `docs/runtime.md` ("Throughput").
const BEGIN: &str = "<!-- bench throughput: begin (generated, do not edit) -->";
const END: &str = "<!-- bench throughput: end -->";
