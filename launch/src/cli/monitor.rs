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
    /// Serve the run to Foxglove instead: the flight log's channels (measurement, reference,
    /// virtual input, fault estimate, motor command, events, 3-D transform and scene) over the
    /// Foxglove WebSocket protocol on 127.0.0.1 (open ws://127.0.0.1:PORT in Foxglove; the
    /// layout docs/foxglove-layout.json reads only these). Prints `foxglove ws://127.0.0.1:PORT run
    /// ID` once listening; ends with the run or on SIGINT. A port in use is exit 2.
    #[arg(long, conflicts_with_all = ["once", "follow", "json"])]
    pub foxglove: bool,
    /// The port of --foxglove (0: any free port).
    #[arg(
        long,
        value_name = "PORT",
        default_value_t = 8765,
        requires = "foxglove"
    )]
    pub port: u16,
}

/// Attaches to the run and shows it until it ends, the user quits or SIGINT/SIGTERM. No live
/// run to attach to is a failure (exit 1), not bad input; an unsafe namespace root is bad
/// input (exit 2).
pub fn run_monitor(args: MonitorArgs) -> Result<(), CliError> {
    let run = pick_run(args.run.as_deref()).map_err(|e| e.into_cli("", false))?;
    let interrupt = interrupt_flag();
    if args.foxglove {
        use crate::monitor::foxglove::{LiveViewError, serve};
        return match serve(&run, args.port, &interrupt, |port| {
            println!("foxglove ws://127.0.0.1:{port} run {}", run.run_id);
        }) {
            Ok(()) => Ok(()),
            Err(e @ LiveViewError::Bind { .. }) => Err(e).or_bad_input(""),
            Err(e) => Err(e).or_failure(""),
        };
    }
    let interval = Duration::from_millis(args.interval_ms.max(50));
    let scripted = args.once || args.follow || args.json || !std::io::stdout().is_terminal();
    let result = if scripted {
        crate::monitor::attach::print(&run, args.once, args.json, interval, &interrupt)
    } else {
        crate::monitor::attach::tui(&run, interval, &interrupt)
    };
    result.or_failure(format!("cannot follow run {}", run.run_id))
}
