//! `octo calibrate-fdd`: chooses the FDD thresholds on calibration flights, judges them on
//! held-out ones, writes the thresholds and the report into a folder of its own — or, with
//! `--write-shipped`, over `services/fdd/calibration.toml` and `docs/fdd-calibration.md`
//! (the procedure: [`crate::calibrate`]).

use std::path::PathBuf;

use shared_types::scenario::{Method, Scenario};

use crate::calibrate::{self, CalibrationPlan};

use super::{CliError, OrCli};

/// Arguments of `octo calibrate-fdd`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Fault-free scenarios the thresholds are chosen on (and false alarms counted on, in
    /// held-out worlds). Default: the repository's launch/campaigns/realistic-fault-free.toml
    /// and launch/campaigns/realistic-motor-noise.toml.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub quiet: Vec<PathBuf>,
    /// Scenarios with a drawn single loss: the held-out detection delay and isolation rate.
    /// Default: the repository's launch/campaigns/calibration-single-loss.toml.
    #[arg(long, value_name = "FILE", num_args = 1..)]
    pub faulty: Vec<PathBuf>,
    /// FDD methods flown (default: every method with an FDD).
    #[arg(long, value_enum, value_name = "M", num_args = 1..)]
    pub method: Vec<Method>,
    /// Calibration worlds per fault-free scenario.
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub flights: u32,
    /// Held-out worlds per scenario.
    #[arg(long, value_name = "N", default_value_t = 30)]
    pub holdout_flights: u32,
    /// Campaign seed of the calibration worlds.
    #[arg(long, value_name = "S", default_value_t = 1001)]
    pub seed: u64,
    /// Campaign seed of the held-out worlds.
    #[arg(long, value_name = "S", default_value_t = 1002)]
    pub holdout_seed: u64,
    /// Margin: thresholds = factor × the largest persistent residual peak of the calibration.
    #[arg(
        long,
        value_name = "F",
        default_value_t = 1.5,
        allow_negative_numbers = true
    )]
    pub factor: f64,
    /// Factors of the ROC on the held-out flights.
    #[arg(long, value_name = "F", num_args = 1.., default_values_t = [0.75, 1.0, 1.25, 1.5, 2.0, 3.0], allow_negative_numbers = true)]
    pub roc: Vec<f64>,
    /// Consecutive frames above threshold that make a detection.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub persistence_frames: u32,
    /// Folder to write the calibration into: calibration.toml (the thresholds) and
    /// fdd-calibration.md (the report). Default: runs/calibrate-fdd-<UTC time>/. Refused if it
    /// holds files (exit 2, nothing flown).
    #[arg(long, value_name = "DIR", conflicts_with = "write_shipped")]
    pub out: Option<PathBuf>,
    /// Replace the shipped files instead: services/fdd/calibration.toml (compiled into the
    /// FDD: rebuild to use it) and docs/fdd-calibration.md of the repository (the working
    /// directory's, or the one the executable was built in).
    #[arg(long)]
    pub write_shipped: bool,
}

/// The scenarios of `paths`, or of the shipped `defaults` when none was given.
fn load(paths: &[PathBuf], defaults: &[&str]) -> Result<Vec<(String, Scenario)>, CliError> {
    let shipped: Vec<PathBuf>;
    let paths = if paths.is_empty() {
        shipped = defaults.iter().map(crate::paths::shipped).collect();
        &shipped
    } else {
        paths
    };
    paths
        .iter()
        .map(|p| {
            Scenario::load(p)
                .map(|s| (p.display().to_string(), s))
                .or_bad_input(format!("{}", p.display()))
        })
        .collect()
}

/// Runs the calibration and writes its two files.
pub fn run_calibrate(args: CalibrateArgs) -> Result<(), CliError> {
    if !(args.factor.is_finite() && args.factor > 0.0)
        || args.roc.iter().any(|f| !(f.is_finite() && *f > 0.0))
    {
        return Err(CliError::bad_input("--factor and --roc must be positive"));
    }
    if let Some(m) = args.method.iter().find(|m| !m.has_fdd()) {
        return Err(CliError::bad_input(format!(
            "--method {m}: this method has no FDD"
        )));
    }
    if args.seed == args.holdout_seed {
        return Err(CliError::bad_input(
            "--holdout-seed must differ from --seed: held-out worlds are other worlds",
        ));
    }
    if args.flights == 0 || args.holdout_flights == 0 || args.persistence_frames == 0 {
        return Err(CliError::bad_input(
            "--flights, --holdout-flights and --persistence-frames must be at least 1",
        ));
    }
    let (toml_path, report_path) = targets(&args)?;
    let command = format!(
        "octo calibrate-fdd --flights {} --holdout-flights {} --seed {} --holdout-seed {} --factor {} --persistence-frames {}{}",
        args.flights,
        args.holdout_flights,
        args.seed,
        args.holdout_seed,
        args.factor,
        args.persistence_frames,
        if args.write_shipped {
            " --write-shipped"
        } else {
            ""
        }
    );
    let plan = CalibrationPlan {
        quiet: load(
            &args.quiet,
            &[
                "launch/campaigns/realistic-fault-free.toml",
                "launch/campaigns/realistic-motor-noise.toml",
            ],
        )?,
        faulty: load(
            &args.faulty,
            &["launch/campaigns/calibration-single-loss.toml"],
        )?,
        methods: if args.method.is_empty() {
            Method::ALL.into_iter().filter(|m| m.has_fdd()).collect()
        } else {
            args.method.clone()
        },
        flights: args.flights,
        holdout_flights: args.holdout_flights,
        seed: args.seed,
        holdout_seed: args.holdout_seed,
        factor: args.factor,
        roc_factors: args.roc,
        persistence_frames: args.persistence_frames,
        command,
    };
    let c = calibrate::calibrate(&plan).or_failure("calibration")?;
    calibrate::write(&c, &toml_path, &report_path).or_failure("")?;
    print!("{}", calibrate::report(&c));
    println!(
        "\nwritten: {} and {}",
        toml_path.display(),
        report_path.display()
    );
    Ok(())
}

/// Where the two files go, checked before anything is flown: the shipped paths with
/// `--write-shipped` (which must exist: the working directory is the repository), else
/// `--out` or a fresh folder under runs/, which must be absent or empty.
fn targets(args: &CalibrateArgs) -> Result<(PathBuf, PathBuf), CliError> {
    if args.write_shipped {
        let (toml_path, report_path) = calibrate::default_paths();
        let (toml_path, report_path) = (
            crate::paths::shipped(toml_path),
            crate::paths::shipped(report_path),
        );
        if !toml_path.is_file() {
            return Err(CliError::bad_input(format!(
                "--write-shipped: {} not found (no repository here or beside the executable)",
                toml_path.display()
            )));
        }
        return Ok((toml_path, report_path));
    }
    let dir = args
        .out
        .clone()
        .unwrap_or_else(|| crate::output::default_run_dir("calibrate", "fdd"));
    crate::campaign::folder::check_out(&dir).map_err(CliError::bad_input)?;
    Ok((
        dir.join(calibrate::TOML_NAME),
        dir.join(calibrate::REPORT_NAME),
    ))
}
