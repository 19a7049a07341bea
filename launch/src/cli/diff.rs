//! `octo diff`: how far the trajectories of two run folders are apart.

use std::path::PathBuf;

use super::{CliError, OrCli};

/// Arguments of `octo diff`.
#[derive(Debug, clap::Args)]
pub struct DiffArgs {
    /// First run folder (holds timeseries.csv).
    pub a: PathBuf,
    /// Second run folder.
    pub b: PathBuf,
}

/// Prints the frames both recorded and the largest and mean position difference. A run folder
/// that cannot be read is bad input (exit 2).
pub fn run_diff(args: DiffArgs) -> Result<(), CliError> {
    let d = crate::output::trajectory_difference(&args.a, &args.b).or_bad_input("")?;
    println!(
        "{} frames in common; largest position difference {:.6} m at t = {:.3} s; mean {:.6} m",
        d.frames, d.max_m, d.max_at_s, d.mean_m
    );
    Ok(())
}
