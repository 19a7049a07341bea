//! The `octo` command line: [`Cli`] and its [`Command`]s, the flags `octo sim` and `octo run`
//! share ([`ScenarioArgs`]), and [`run()`], which hands each subcommand to its module and turns
//! its [`CliError`] into the exit code.
//!
//! # Layout
//! One module per subcommand, each holding its `Args` and its `run_*`:
//! [`sim`], [`mod@run`], [`compare`], [`campaign`], [`monitor`], [`inject`], [`clean`],
//! [`diff`], [`plot`], [`replay`], [`calibrate`], [`alloc_table`]; [`error`] holds
//! [`CliError`].

pub mod alloc_table;
pub mod calibrate;
pub mod campaign;
pub mod clean;
pub mod compare;
pub mod diff;
pub mod error;
pub mod inject;
pub mod monitor;
pub mod plot;
pub mod replay;
pub mod run;
pub mod sim;

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::{Parser, Subcommand};
use shared_types::run_folder::LogLevel;
use shared_types::scenario::{Method, Scenario};

pub use alloc_table::AllocTableArgs;
pub use calibrate::CalibrateArgs;
pub use campaign::CampaignArgs;
pub use clean::CleanArgs;
pub use compare::CompareArgs;
pub use diff::DiffArgs;
pub use error::{CliError, OrCli};
pub use inject::InjectArgs;
pub use monitor::MonitorArgs;
pub use plot::PlotArgs;
pub use replay::ReplayArgs;
pub use run::RunArgs;
pub use sim::SimArgs;

/// octoftc: fault-tolerant flight control for a coaxial octorotor.
///
/// Flies scenarios (the seed paper's four in launch/scenarios/, Monte Carlo campaigns in
/// launch/campaigns/) with one of five methods — pid, sta (passive super-twisting),
/// aftc-online and aftc-offline (FDD and reallocation), hybrid — in-process (`sim`) or as
/// separate processes over shared memory (`run`), and writes a run folder: summary.json,
/// timeseries.csv and the flight log flight.mcap. docs/cli.md is the reference.
#[derive(Debug, Parser)]
#[command(name = "octo", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario in-process (one process, as fast as possible: the reference result).
    Sim(SimArgs),
    /// Choose the FDD thresholds on calibration flights of the realistic world and judge them
    /// on held-out worlds (a ROC over the threshold factor); writes calibration.toml and
    /// fdd-calibration.md into a folder under runs/, or with --write-shipped over
    /// services/fdd/calibration.toml (compiled into the FDD) and docs/fdd-calibration.md.
    CalibrateFdd(CalibrateArgs),
    /// Run a scenario multi-process: plant, controller, FDD and allocator as separate
    /// processes over iceoryx2 shared memory, under the supervisor.
    Run(RunArgs),
    /// Fly every method through the paper's four scenarios in-process (in parallel) and write
    /// the comparison table (Markdown and JSON) with each run's folder.
    Compare(CompareArgs),
    /// Fly Monte Carlo campaigns: every scenario in N drawn worlds, each world by every method
    /// (paired), in parallel or as one shard of a cluster job; writes flights.csv, faults.csv,
    /// campaign.json (statistics), report.md and figures. `octo campaign merge` joins shards.
    ///
    /// Exit codes: 2 bad input (nothing is written), 1 failure, 130 interrupted by SIGINT or
    /// SIGTERM (the finished flights are written and campaign.json says `complete: false`).
    Campaign(CampaignArgs),
    /// Attach read-only to a live run: every stage's health, the vehicle's state and the recent
    /// injections, faults and incidents.
    ///
    /// On a terminal it opens a full-screen view refreshed every interval (keys: q quit,
    /// p pause/resume); with --once, --follow or --json, or when stdout is not a terminal, it
    /// prints snapshots instead. The JSON fields are listed in docs/monitor.md ("The JSON
    /// snapshot"). Exit code 1 when there is no live run to attach to.
    Monitor(MonitorArgs),
    /// Inject an actuator fault into a running run (`octo run`, lockstep or real time): the
    /// plant applies it at a frame boundary and records it in the summary's `injections`.
    Inject(InjectArgs),
    /// Re-simulate one stage from a flight log (RUN_DIR/flight.mcap): feed it, frame by frame,
    /// the inputs it received and compare its outputs with the logged ones bit for bit; with
    /// --with-params, rerun it with other settings and report what changes.
    ///
    /// Exit codes: 0 no difference (or the --with-params report made), 1 differences (the
    /// first differing frame and field are printed), 2 bad input (a truncated or foreign file,
    /// a log of another build or message version). Of a real-time log only the plant replays
    /// exactly (the other stages skip inputs the log does not show): their differences are
    /// noted and exit 0, unless --strict.
    Replay(ReplayArgs),
    /// Remove what dead runs left behind: the namespaces (folder under the namespace root and
    /// /dev/shm segments) of runs whose supervisor died without removing them.
    ///
    /// Looks only under this user's namespace root: $XDG_RUNTIME_DIR/octoftc, or
    /// /tmp/octoftc-<uid> when XDG_RUNTIME_DIR is unset (or unusable). A run is dead when none
    /// of its iceoryx2 nodes is alive (their owners' locks are released) and its supervisor
    /// process is gone; a live run is never touched. `octo run` does the same at its start.
    ///
    /// Exit codes: 0 done (also when there was nothing to remove), 1 something could not be
    /// removed (listed), 2 the namespace root is unsafe (a symbolic link, another user's, or
    /// open to group or others; the message says how to fix it).
    Clean(CleanArgs),
    /// Compare the trajectories of two run folders: largest position difference over the
    /// frames both recorded (e.g. a real-time run against its lockstep twin).
    Diff(DiffArgs),
    /// Draw a run folder's figure.svg (trajectory against the reference, errors, rotor speeds
    /// and commands, FDD residuals, torques) from its summary.json and timeseries.csv: what
    /// `octo sim` and `octo run` draw after a run, again.
    Plot(PlotArgs),
    /// Regenerate the offline allocation table (all 256 failed-motor subsets) for the
    /// reference vehicle, or check that the stored one is current.
    AllocTable(AllocTableArgs),
}

/// What `octo sim` and `octo run` share: the scenario, the method, the output.
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML), e.g. launch/scenarios/total-loss.toml.
    #[arg(long, short = 's', value_name = "FILE")]
    pub scenario: PathBuf,
    /// Control method; overrides the scenario's `method`.
    #[arg(long, short = 'm', value_enum)]
    pub method: Option<Method>,
    /// Print only the summary JSON on stdout (logs stay on stderr).
    #[arg(long)]
    pub json: bool,
    /// Run folder to write (default: runs/<scenario>-<method>-<UTC time>/). A folder that
    /// holds files already is refused (exit 2, nothing flown) unless --force.
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Write into an --out folder that holds files: the files of an earlier run there
    /// (summary.json, timeseries.csv, flight.mcap, logs/, …) are removed first, anything
    /// else is left alone.
    #[arg(long)]
    pub force: bool,
    /// Override the scenario's duration, s (faults after it are dropped).
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// What the run folder gets: `summary` (the default: summary.json and timeseries.csv,
    /// about 36 MB for the 400 s flight), `full` adds flight.mcap (every frame of every
    /// stream, for Foxglove, PlotJuggler and `octo replay`; about 137 MB more for 400 s),
    /// `none` writes summary.json only.
    #[arg(long, value_enum, default_value = "summary")]
    pub log: LogLevel,
    /// `svg` draws figure.svg into the run folder after the run (trajectory against the
    /// reference, errors, rotor speeds, FDD residuals, torques; from the time series, so not
    /// with `--log none`); `none` skips it. `octo plot RUN_DIR` draws it again.
    #[arg(long, value_enum, default_value = "svg")]
    pub figure: FigureKind,
    /// Print the stage settings the scenario flies with — the controller's gains and the
    /// FDD's detector settings, shipped values with the scenario's [controller] and [fdd]
    /// keys over them — as TOML, and exit: nothing is flown or written.
    #[arg(long)]
    pub print_config: bool,
    /// No live progress line on stderr (it is drawn only when stderr is a terminal: time
    /// flown, frames/s, tracking error, motors declared, misses, restarts).
    #[arg(long)]
    pub quiet: bool,
}

/// Whether a run draws its figure (`--figure`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum FigureKind {
    /// figure.svg in the run folder.
    Svg,
    /// No figure.
    None,
}

impl ScenarioArgs {
    /// True when the run draws figure.svg: asked for, and the time series it is drawn from
    /// is written.
    pub fn draws_figure(&self) -> bool {
        self.figure == FigureKind::Svg && self.log.writes_timeseries()
    }

    /// The readable summary's last line: the run folder, and the figure when one was drawn.
    pub fn folder_line(dir: &std::path::Path, figure: Option<&std::path::Path>) -> String {
        match figure {
            Some(f) => format!("run folder {} · figure {}", dir.display(), f.display()),
            None => format!("run folder {}", dir.display()),
        }
    }

    /// The scenario to fly: loaded and validated, `--duration-s` and `--method` applied (the
    /// method is resolved here, once: fly `scenario.method`).
    pub fn load_scenario(&self) -> Result<Scenario, CliError> {
        let mut scenario = Scenario::load(&self.scenario).or_bad_input("")?;
        if let Some(d) = self.duration_s {
            scenario = scenario.with_duration_s(d).or_bad_input("--duration-s")?;
        }
        if let Some(method) = self.method {
            scenario.method = method;
        }
        crate::sim::SimConfig::of(&scenario)
            .or_bad_input(format!("invalid scenario {}", self.scenario.display()))?;
        Ok(scenario)
    }

    /// With `--print-config`: prints the stage settings `scenario` flies with (TOML, the
    /// shipped values with the scenario's keys over them) and returns true: the caller flies
    /// nothing and writes nothing.
    pub fn print_config(&self, scenario: &Scenario) -> Result<bool, CliError> {
        if !self.print_config {
            return Ok(false);
        }
        let config = crate::sim::SimConfig::of(scenario).or_bad_input("")?;
        #[derive(serde::Serialize)]
        struct Resolved<'a> {
            controller: &'a octo_controller::gains::Gains,
            fdd: &'a octo_fdd::DetectorConfig,
        }
        let text = toml::to_string(&Resolved {
            controller: &config.gains,
            fdd: &config.fdd,
        })
        .or_failure("cannot render the settings as TOML")?;
        println!(
            "# The stage settings of {} flown by {}: the shipped values, with the scenario's\n# [controller] and [fdd] keys over them (docs/scenarios.md, \"Stage settings\").\n{text}",
            scenario.name, scenario.method
        );
        Ok(true)
    }

    /// The run folder: `--out`, or `runs/<scenario>-<method>-<UTC time>/`, checked before
    /// anything is flown: one that holds files is refused unless `--force`, which removes
    /// the earlier run's files ([`RunFolder::prepare_new`]).
    ///
    /// [`RunFolder::prepare_new`]: shared_types::run_folder::RunFolder::prepare_new
    pub fn run_dir(&self, scenario: &Scenario) -> Result<PathBuf, CliError> {
        let dir = self.out.clone().unwrap_or_else(|| {
            crate::output::default_run_dir(&scenario.name, scenario.method.name())
        });
        shared_types::run_folder::RunFolder::prepare_new(&dir, self.force).or_bad_input("--out")?;
        Ok(dir)
    }
}

/// Runs the command line; returns the process exit code. A failed subcommand prints its error
/// chain once on stderr (`error: …`, or the interruption alone).
pub fn run(cli: Cli) -> i32 {
    let result = match cli.command {
        Command::Sim(args) => sim::run_sim(args),
        Command::Run(args) => run::run_multi(args),
        Command::Compare(args) => compare::run_compare(args),
        Command::Campaign(args) => campaign::run_campaign(args),
        Command::AllocTable(args) => alloc_table::run_alloc_table(args),
        Command::CalibrateFdd(args) => calibrate::run_calibrate(args),
        Command::Diff(args) => diff::run_diff(args),
        Command::Plot(args) => plot::run_plot(args),
        Command::Inject(args) => inject::run_inject(args),
        Command::Monitor(args) => monitor::run_monitor(args),
        Command::Replay(args) => replay::run_replay(args),
        Command::Clean(args) => clean::run_clean(args),
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            match e {
                CliError::Interrupted { .. } => eprintln!("{}", e.report()),
                _ => eprintln!("error: {}", e.report()),
            }
            e.exit_code()
        }
    }
}

/// Why no single live run could be picked.
#[derive(Debug, thiserror::Error)]
pub enum PickRunError {
    /// `--run ID` names no live run.
    #[error("no live run {0}")]
    NoSuchRun(String),
    /// No run is live.
    #[error("no live run (start one with `octo run`)")]
    NoRun,
    /// Several are live and no `--run` was given; the listing names them.
    #[error("several live runs; pick one with --run ID:\n{0}")]
    Several(String),
    /// The namespace root is unsafe: no run is looked for in it.
    #[error(transparent)]
    Root(#[from] octo_runtime::runs_root::RunsRootError),
}

impl PickRunError {
    /// As a [`CliError`] after `message`: an unsafe root is always bad input (exit 2); not
    /// finding the run is bad input when `missing_is_bad_input`, else a failure (exit 1).
    pub fn into_cli(self, message: &str, missing_is_bad_input: bool) -> CliError {
        let bad_input = missing_is_bad_input || matches!(self, PickRunError::Root(_));
        let message = message.to_string();
        let source: Option<error::BoxError> = Some(Box::new(self));
        if bad_input {
            CliError::BadInput { message, source }
        } else {
            CliError::Failure { message, source }
        }
    }
}

/// The live run named by `id`, or the only one, under this user's namespace root.
pub fn pick_run(id: Option<&str>) -> Result<octo_supervisor::LiveRun, PickRunError> {
    let mut runs = octo_supervisor::find_live_runs()?;
    if let Some(id) = id {
        return runs
            .into_iter()
            .find(|r| r.run_id == id)
            .ok_or_else(|| PickRunError::NoSuchRun(id.to_string()));
    }
    match runs.len() {
        0 => Err(PickRunError::NoRun),
        1 => runs.pop().ok_or(PickRunError::NoRun),
        _ => {
            let list: Vec<String> = runs
                .iter()
                .map(|r| format!("  {}  {} {} {}", r.run_id, r.scenario, r.method, r.mode))
                .collect();
            Err(PickRunError::Several(list.join("\n")))
        }
    }
}

/// A flag set by SIGINT and SIGTERM (a refused registration leaves the default handler).
pub fn interrupt_flag() -> Arc<AtomicBool> {
    let interrupt = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        if let Err(e) = signal_hook::flag::register(sig, Arc::clone(&interrupt)) {
            tracing::warn!(signal = sig, error = %e, "cannot handle the signal; it will kill octo");
        }
    }
    interrupt
}
