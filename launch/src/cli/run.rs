//! `octo run`: flies a scenario multi-process under the supervisor.

use std::path::PathBuf;

use octo_runtime::spec::{Mode, Wait};
use octo_supervisor::{RunRequest, SupervisorError};

use crate::output;

use super::{CliError, OrCli, ScenarioArgs, interrupt_flag};

/// Arguments of `octo run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Lockstep (default) or real time at 1 kHz.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// How the stages wait for their inputs (default: spin in lockstep, block in real time).
    #[arg(long, value_enum)]
    pub wait: Option<Wait>,
    /// Ask for SCHED_FIFO at this priority (1-99) and locked memory; refused requests are
    /// reported and the run goes on with normal scheduling.
    #[arg(long, value_name = "PRIO")]
    pub sched_fifo: Option<i32>,
    /// Folder of the service binaries (default: next to this executable).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
}

/// Runs the scenario through [`octo_supervisor::run`] until it ends or SIGINT/SIGTERM stops
/// it, then prints the summary.
pub fn run_multi(args: RunArgs) -> Result<(), CliError> {
    let scenario = args.common.load_scenario()?;
    if let Some(p) = args.sched_fifo
        && !(1..=99).contains(&p)
    {
        return Err(CliError::bad_input(format!(
            "--sched-fifo must be 1..=99, got {p}"
        )));
    }
    let method = scenario.method;
    let mode = args.mode;
    let request = RunRequest {
        out_dir: args.common.run_dir(&scenario),
        scenario,
        mode,
        bin_dir: args.bin_dir,
        wait: args.wait,
        sched_fifo_priority: args.sched_fifo,
        log: args.common.log,
    };
    let interrupt = interrupt_flag();
    tracing::info!(scenario = %request.scenario.name, %method, mode = mode.name(), "running multi-process");
    let outcome = match octo_supervisor::run(&request, interrupt) {
        Ok(outcome) => outcome,
        Err(e @ SupervisorError::Interrupted { .. }) => return Err(CliError::interrupted(e)),
        // An unsafe namespace root: refused before anything was started or written.
        Err(e @ SupervisorError::RunsRoot(_)) => return Err(e).or_bad_input(""),
        Err(e) => return Err(e).or_failure(""),
    };
    if !outcome.leftovers.is_empty() {
        tracing::warn!(leftovers = ?outcome.leftovers, "files of the run's namespace were left behind");
    }
    if args.common.json {
        let json = serde_json::to_string_pretty(&outcome.summary)
            .or_failure("cannot render the summary as JSON")?;
        println!("{json}");
    } else {
        println!("{}", output::render_summary(&outcome.summary));
        println!("run folder {}", outcome.run_dir.display());
    }
    Ok(())
}
