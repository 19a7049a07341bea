//! `octo`, the octoftc command line, as a library so tests drive it directly.
//!
//! # Layout
//! - [`cli`]: the command-line interface (clap) and the dispatch of each subcommand.
//! - [`sim`]: the in-process simulator — plant, controller and allocator libraries composed in
//!   the frame order of `docs/runtime.md` ("One frame").
//! - [`timeseries`]: the per-run time series (re-exported from the plant crate).
//! - [`compare`]: every method over the paper's scenarios and the comparison table.
//! - [`figures`]: SVG figures of a run (trajectory, errors, rotors, torques, residuals).
//! - [`monitor`]: `octo monitor`: app state (pure), the TUI (ratatui) and the attach loops.
//! - [`output`]: run folders (`summary.json`, `timeseries.csv`) and the readable summary.
//!
//! The algorithms live in `services/*` (pure libraries); the definitions shared by every run
//! (scenario, parameters, metrics, summary) in `shared-types`.

pub mod cli;
pub mod compare;
pub mod figures;
pub mod monitor;
pub mod output;
pub mod sim;

pub use octo_plant::timeseries;

/// Exit code for bad input (a malformed scenario, a bad argument): nothing was started.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a failure while running.
pub const EXIT_FAILURE: i32 = 1;
/// Exit code of a run stopped by SIGINT/SIGTERM (after a clean shutdown).
pub const EXIT_INTERRUPTED: i32 = 130;
