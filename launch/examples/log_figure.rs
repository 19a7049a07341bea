//! Draws a flight from its log alone: decodes RUN_DIR/flight.mcap with `octo-flightlog`'s
//! reader and renders it with the project's figure (trajectory in 3-D against the reference,
//! position errors, rotor speeds, torques, FDD residuals against thresholds), and prints the
//! log's channels with their message counts.
//!
//! `cargo run --release -p octo --example log_figure -- RUN_DIR/flight.mcap OUT.svg`

use std::path::PathBuf;

use octo_flightlog::reader::{BuildCheck, FlightLog};

fn main() -> anyhow::Result<()> {
    let mut args = std::env::args_os().skip(1).map(PathBuf::from);
    let (Some(log_path), Some(out)) = (args.next(), args.next()) else {
        anyhow::bail!("usage: log_figure RUN_DIR/flight.mcap OUT.svg");
    };
    let log = FlightLog::open(&log_path, BuildCheck::Any)?;
    for (topic, count) in &log.counts {
        println!("{topic:28} {count:>9} messages");
    }
    let timeseries = octo::flight_log::timeseries_of(&log);
    let title = format!(
        "{} · {} · {} (from flight.mcap)",
        log.info.scenario, log.info.method, log.info.mode
    );
    let has_fdd = log.info.method != "sta" && log.info.method != "pid";
    octo::figures::write_run_figure(&out, &title, &timeseries, has_fdd)?;
    println!("wrote {}", out.display());
    Ok(())
}
