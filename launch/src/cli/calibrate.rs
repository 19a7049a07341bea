//! `octo calibrate-fdd`: chooses the FDD thresholds on calibration flights, judges them on
//! held-out ones, writes `services/fdd/calibration.toml` and `docs/fdd-calibration.md`
//! (the procedure: [`crate::calibrate`]).

use std::path::PathBuf;

use shared_types::scenario::{Method, Scenario};

use crate::calibrate::{self, CalibrationPlan};

use super::{CliError, OrCli};

/// Arguments of `octo calibrate-fdd`.
#[derive(Debug, clap::Args)]
pub struct CalibrateArgs {
    /// Fault-free scenarios the thresholds are chosen on (and false alarms counted on, in
    /// held-out worlds).
    #[arg(long, value_name = "FILE", num_args = 1.., default_values = ["launch/campaigns/realistic-fault-free.toml", "launch/campaigns/realistic-motor-noise.toml"])]
    pub quiet: Vec<PathBuf>,
    /// Scenarios with a drawn single loss: the held-out detection delay and isolation rate.
    #[arg(long, value_name = "FILE", num_args = 1.., default_values = ["launch/campaigns/calibration-single-loss.toml"])]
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
    #[arg(long, value_name = "F", default_value_t = 1.5)]
    pub factor: f64,
    /// Factors of the ROC on the held-out flights.
    #[arg(long, value_name = "F", num_args = 1.., default_values_t = [0.75, 1.0, 1.25, 1.5, 2.0, 3.0])]
    pub roc: Vec<f64>,
    /// Consecutive frames above threshold that make a detection.
    #[arg(long, value_name = "N", default_value_t = 10)]
    pub persistence_frames: u32,
    /// The calibration file to write.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "services/fdd/calibration.toml"
    )]
    pub out: PathBuf,
    /// The Markdown report to write.
    #[arg(long, value_name = "FILE", default_value = "docs/fdd-calibration.md")]
    pub report: PathBuf,
}

fn load(paths: &[PathBuf]) -> Result<Vec<(String, Scenario)>, CliError> {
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
    let command = format!(
        "octo calibrate-fdd --flights {} --holdout-flights {} --seed {} --holdout-seed {} --factor {} --persistence-frames {}",
        args.flights,
        args.holdout_flights,
        args.seed,
        args.holdout_seed,
        args.factor,
        args.persistence_frames
    );
    let plan = CalibrationPlan {
        quiet: load(&args.quiet)?,
        faulty: load(&args.faulty)?,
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
    calibrate::write(&c, &args.out, &args.report).or_failure("")?;
    print!("{}", calibrate::report(&c));
    println!(
        "\nwritten: {} and {}",
        args.out.display(),
        args.report.display()
    );
    Ok(())
}
