//! `octo-supervisor`: one multi-process run from the command line (what `octo run` does,
//! without the readable summary). Prints the summary JSON on stdout.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use octo_runtime::spec::Mode;
use octo_supervisor::{RunRequest, run};
use shared_types::scenario::{Method, Scenario};

/// Runs a scenario as five processes over iceoryx2 and prints the summary JSON.
#[derive(Debug, Parser)]
#[command(name = "octo-supervisor", version)]
struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Method (pid, sta, aftc-online, aftc-offline, hybrid); default: the scenario's.
    #[arg(long)]
    method: Option<String>,
    /// lockstep or realtime.
    #[arg(long, default_value = "lockstep")]
    mode: String,
    /// Run folder.
    #[arg(long)]
    out: PathBuf,
    /// Folder of the service binaries (default: next to this executable).
    #[arg(long)]
    bin_dir: Option<PathBuf>,
}

fn main() {
    octo_runtime::logging::init("octo-supervisor", None);
    let args = Args::parse();
    let fail = |msg: String, code: i32| -> ! {
        eprintln!("octo-supervisor: {msg}");
        std::process::exit(code)
    };
    let mut scenario = Scenario::load(&args.scenario).unwrap_or_else(|e| fail(e.to_string(), 2));
    let method = match args.method.as_deref() {
        None => scenario.method,
        Some(m) => Method::ALL
            .into_iter()
            .find(|x| x.name() == m)
            .unwrap_or_else(|| fail(format!("unknown method {m}"), 2)),
    };
    scenario.method = method;
    let mode = match args.mode.as_str() {
        "lockstep" => Mode::Lockstep,
        "realtime" => Mode::Realtime,
        other => fail(format!("unknown mode {other} (lockstep or realtime)"), 2),
    };
    let interrupt = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, Arc::clone(&interrupt));
    }
    let request = RunRequest {
        scenario,
        method,
        mode,
        out_dir: args.out,
        bin_dir: args.bin_dir,
        wait: None,
        sched_fifo_priority: None,
    };
    let outcome = run(&request, interrupt).unwrap_or_else(|e| fail(e.to_string(), 1));
    match serde_json::to_string_pretty(&outcome.summary) {
        Ok(json) => println!("{json}"),
        Err(e) => fail(format!("cannot write the summary as JSON: {e}"), 1),
    }
}
