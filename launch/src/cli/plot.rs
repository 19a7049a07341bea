//! `octo plot`: draws (again) a run folder's figure from its own files.

use std::path::PathBuf;

use crate::figures;

use super::{CliError, OrCli};

/// Arguments of `octo plot`.
#[derive(Debug, clap::Args)]
pub struct PlotArgs {
    /// The run folder (written by `octo sim` or `octo run`; needs summary.json and
    /// timeseries.csv, i.e. not `--log none`).
    #[arg(value_name = "RUN_DIR")]
    pub dir: PathBuf,
}

/// Writes RUN_DIR/figure.svg and prints its path; a folder without the files is bad input.
pub fn run_plot(args: PlotArgs) -> Result<(), CliError> {
    let path = figures::plot_run_folder(&args.dir).or_bad_input("")?;
    println!("figure {}", path.display());
    Ok(())
}
