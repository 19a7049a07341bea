//! `octo`, the octoftc command line, as a library so tests, benches and examples drive it
//! directly: the subcommands (`sim`, `run`, `compare`, `monitor`, `inject`, `diff`,
//! `alloc-table`), the in-process simulator every multi-process run is compared with, the
//! comparison of the five methods and the attach monitor.
//!
//! # Layout
//! - [`cli`]: the command-line interface (clap): `cli/mod.rs` holds [`cli::Cli`], the
//!   dispatch [`cli::run()`] and the shared flags; one module per subcommand holds its `Args` and
//!   its `run_*`; [`cli::CliError`] maps every failure to its exit code.
//! - [`sim`]: the in-process simulator — plant, controller, FDD and allocator libraries
//!   composed in the frame order of `docs/runtime.md` ("One frame").
//! - [`timeseries`]: the per-run time series (re-exported from the plant crate).
//! - [`compare`]: every method over the paper's scenarios — the flights (`campaign`), the
//!   Table III rule (`scoring`), the Markdown and JSON (`tables`), the generated blocks of the
//!   documentation (`readme`).
//! - [`campaign`]: `octo campaign`: Monte Carlo campaigns over drawn worlds, paired across
//!   methods, sharded and merged, with their statistics, report and figures.
//! - [`figures`]: SVG figures of a run (trajectory, errors, rotors, torques, residuals).
//! - [`monitor`]: `octo monitor`: the reducer (`state`, pure), what it shows (`snapshot`), its
//!   text and JSON (`text`), the TUI (`tui`, ratatui) and the attach loops (`attach`).
//! - [`flight_log`]: `flight.mcap` of in-process runs (through `octo-flightlog`).
//! - [`replay`]: `octo replay`: a stage fed its logged inputs, its outputs compared bit for bit.
//! - [`paths`]: where the shipped scenarios and data files are found from any working
//!   directory.
//! - [`output`]: run folders (through `shared_types::run_folder::RunFolder`), the readable
//!   summary, the difference of two trajectories.
//!
//! # Dependencies
//! The top of the crate graph: it may depend on every workspace crate — `octo-model`,
//! `shared-types` (with its `clap` feature), the algorithm libraries (`octo-plant`,
//! `octo-controller`, `octo-fdd`, `octo-allocator`), `octo-runtime` and `octo-supervisor` —
//! and on the CLI, terminal, plotting and reporting crates (clap, ratatui, plotters,
//! indicatif, rayon, csv, serde_json, jiff, signal-hook, tracing). No other workspace crate
//! depends on it except the end-to-end tests (`tests/`). The algorithms live in `services/*`
//! (pure libraries); the definitions shared by every run (scenario, parameters, messages,
//! metrics, summary, run folder) in `shared-types`.

pub mod calibrate;
pub mod campaign;
pub mod cli;
pub mod compare;
pub mod figures;
pub mod flight_log;
pub mod monitor;
pub mod output;
pub mod paths;
pub mod progress;
pub mod replay;
pub mod sim;

pub use octo_plant::timeseries;

/// Exit code for bad input (a malformed scenario, a bad argument): nothing was started.
pub const EXIT_BAD_INPUT: i32 = 2;
/// Exit code for a failure while running.
pub const EXIT_FAILURE: i32 = 1;
/// Exit code of a run stopped by SIGINT/SIGTERM (after a clean shutdown).
pub const EXIT_INTERRUPTED: i32 = 130;
