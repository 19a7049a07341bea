//! `octo-supervisor`: one multi-process run from the command line (what `octo run` does,
//! without the readable summary). Prints the summary JSON on stdout.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Parser;
use octo_runtime::spec::{Mode, Wait};
use octo_supervisor::{RunRequest, SupervisorError, run};
use shared_types::scenario::{Method, Scenario};

/// Runs a scenario as five processes over iceoryx2 and prints the summary JSON.
#[derive(Debug, Parser)]
#[command(name = "octo-supervisor", version)]
struct Args {
    /// Scenario file (TOML).
    #[arg(long)]
    scenario: PathBuf,
    /// Control method; overrides the scenario's `method`.
    #[arg(long, value_enum)]
    method: Option<Method>,
    /// Lockstep (as fast as the chain allows) or real time at 1 kHz.
    #[arg(long, value_enum, default_value = "lockstep")]
    mode: Mode,
    /// How the stages wait for their inputs (default: spin in lockstep, block in real time).
    #[arg(long, value_enum)]
    wait: Option<Wait>,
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
    if let Some(method) = args.method {
        scenario.method = method;
    }
    let interrupt = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, Arc::clone(&interrupt)) {
            tracing::warn!("cannot watch signal {sig}: {e}");
        }
    }
    let request = RunRequest {
        scenario,
        mode: args.mode,
        out_dir: args.out,
        bin_dir: args.bin_dir,
        wait: args.wait,
        sched_fifo_priority: None,
        log: shared_types::run_folder::LogLevel::Full,
        services_stderr: None,
    };
    let outcome = run(&request, interrupt).unwrap_or_else(|e| {
        // An unsafe namespace root is bad input: nothing was started.
        let code = if matches!(e, SupervisorError::RunsRoot(_)) {
            2
        } else {
            1
        };
        fail(octo_runtime::service::error_chain(&e), code)
    });
    match serde_json::to_string_pretty(&outcome.summary) {
        Ok(json) => println!("{json}"),
        Err(e) => fail(format!("cannot write the summary as JSON: {e}"), 1),
    }
}
