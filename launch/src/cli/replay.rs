//! `octo replay`: re-simulates one stage from a flight log and compares its outputs bit for bit.

use std::io::Write as _;
use std::path::PathBuf;

use octo_flightlog::reader::{BuildCheck, FlightLog};
use shared_types::messages::Stage;

use crate::replay::{self, Overrides, ReplayReport};

use super::{CliError, OrCli};

/// The stage to replay.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum ReplayStage {
    /// Fed the measurements; compared: the virtual inputs.
    Controller,
    /// Fed the measurements; compared: the fault estimates.
    Fdd,
    /// Fed the virtual inputs and fault estimates; compared: the motor commands.
    Allocator,
    /// Fed the applied commands and injections; compared: the measurements.
    Plant,
}

impl From<ReplayStage> for Stage {
    fn from(s: ReplayStage) -> Self {
        match s {
            ReplayStage::Controller => Stage::Controller,
            ReplayStage::Fdd => Stage::Fdd,
            ReplayStage::Allocator => Stage::Allocator,
            ReplayStage::Plant => Stage::Plant,
        }
    }
}

/// Arguments of `octo replay`.
#[derive(Debug, clap::Args)]
pub struct ReplayArgs {
    /// The flight log (RUN_DIR/flight.mcap, written by `octo sim` or `octo run`).
    #[arg(value_name = "FLIGHT_MCAP")]
    pub log: PathBuf,
    /// The stage to re-simulate.
    #[arg(long, value_enum)]
    pub stage: ReplayStage,
    /// Rerun the stage with these settings instead of the run's (a TOML file whose keys
    /// override them: the FDD's detector settings, e.g. `threshold_rad = [0.02, 0.02, 0.02]`,
    /// or the controller's gains) and report what changes.
    #[arg(long, value_name = "FILE")]
    pub with_params: Option<PathBuf>,
    /// Replay a log written by another build (its stages may differ: differences are then
    /// expected).
    #[arg(long)]
    pub any_build: bool,
    /// Print the report as JSON.
    #[arg(long)]
    pub json: bool,
    /// Exit 1 on differences even where the replay is not exact by design (the controller, the
    /// FDD or the allocator of a real-time log: they skip inputs the log does not show).
    #[arg(long)]
    pub strict: bool,
}

/// Replays the stage; exit 0 when its outputs equal the logged ones (or, with
/// `--with-params`, when the report is made, or the stage does not replay exactly from this
/// log and `--strict` is not given: a note says so), 1 when they differ, 2 for bad input.
pub fn run_replay(args: ReplayArgs) -> Result<(), CliError> {
    let overrides = match &args.with_params {
        None => Overrides(None),
        Some(path) => {
            let text = std::fs::read_to_string(path)
                .or_bad_input(format!("cannot read --with-params {}", path.display()))?;
            let table: toml::Table = toml::from_str(&text).or_bad_input(format!(
                "--with-params {} is not valid TOML",
                path.display()
            ))?;
            Overrides(Some(table))
        }
    };
    let check = if args.any_build {
        BuildCheck::Any
    } else {
        BuildCheck::Strict
    };
    let log = FlightLog::open(&args.log, check).or_bad_input("")?;
    let report = replay::replay(&log, args.stage.into(), &overrides).or_bad_input("")?;
    let text = if args.json {
        serde_json::to_string_pretty(&report).or_failure("cannot render the report")?
    } else {
        render(&report, overrides.0.is_some())
    };
    // A reader that went away (`octo replay … | head`) is no failure of the replay.
    let _ = writeln!(std::io::stdout().lock(), "{text}");
    if report.differing_frames > 0 && overrides.0.is_none() {
        let differs = format!(
            "the {} replayed differs from the log in {} of {} frames",
            report.stage, report.differing_frames, report.frames
        );
        if report.exact || args.strict {
            return Err(CliError::failure(differs));
        }
        eprintln!(
            "note: {differs}, as expected: the {} of a real-time log does not replay exactly (in real time it takes the newest inputs and skips others, and the log holds only what the plant saw); --strict makes this exit 1",
            report.stage
        );
    }
    Ok(())
}

/// The readable report.
pub fn render(r: &ReplayReport, with_params: bool) -> String {
    let mut out = format!(
        "{}: {} frames, {} differences",
        r.stage, r.frames, r.differing_frames
    );
    if let Some(d) = &r.first_difference {
        out.push_str(&format!(
            "\nfirst difference: frame {} field {}: logged {}, replayed {}",
            d.frame, d.field, d.logged, d.replayed
        ));
    }
    if let Some((logged, replayed)) = &r.decisions
        && (with_params || logged != replayed)
    {
        let list = |v: &[replay::Decision]| {
            if v.is_empty() {
                return "  none".to_string();
            }
            v.iter()
                .map(|d| {
                    format!(
                        "  t = {:.3} s (frame {}): failed {:?}, suspect {:?}, withheld {:?}",
                        d.t_s, d.frame, d.failed, d.suspect, d.withheld
                    )
                })
                .collect::<Vec<_>>()
                .join("\n")
        };
        out.push_str(&format!(
            "\ndecisions in the log:\n{}\ndecisions replayed:\n{}",
            list(logged),
            list(replayed)
        ));
    }
    out
}
