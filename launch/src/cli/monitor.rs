//! `octo monitor`: attaches read-only to a live run (full-screen view, or text/JSON
//! snapshots).

use std::io::IsTerminal as _;
use std::time::Duration;

use super::{CliError, OrCli, interrupt_flag, pick_run};

/// Arguments of `octo monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// The run (its id, as listed when several are live).
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
    /// Print one snapshot and exit.
    #[arg(long, conflicts_with = "follow")]
    pub once: bool,
    /// Print a snapshot every interval until the run ends (instead of the full-screen view).
    #[arg(long)]
    pub follow: bool,
    /// JSON (one object per snapshot, one line each with --follow) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Interval between snapshots or screen refreshes, ms (at least 50).
    #[arg(long, value_name = "MS", default_value_t = 250)]
    pub interval_ms: u64,
}

/// Attaches to the run and shows it until it ends, the user quits or SIGINT/SIGTERM. No live
/// run to attach to is a failure (exit 1), not bad input; an unsafe namespace root is bad
/// input (exit 2).
pub fn run_monitor(args: MonitorArgs) -> Result<(), CliError> {
    let run = pick_run(args.run.as_deref()).map_err(|e| e.into_cli("", false))?;
    let interrupt = interrupt_flag();
    let interval = Duration::from_millis(args.interval_ms.max(50));
    let scripted = args.once || args.follow || args.json || !std::io::stdout().is_terminal();
    let result = if scripted {
        crate::monitor::attach::print(&run, args.once, args.json, interval, &interrupt)
    } else {
        crate::monitor::attach::tui(&run, interval, &interrupt)
    };
    result.or_failure(format!("cannot follow run {}", run.run_id))
}
