//! `octo campaign`: flies a Monte Carlo campaign (or one shard of it) into a campaign folder,
//! and `octo campaign merge` joins the shards of one campaign into the whole.

use std::io::IsTerminal as _;
use std::path::PathBuf;
use std::sync::atomic::Ordering;

use clap::{ArgAction, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};
use shared_types::scenario::Method;

use crate::campaign::folder::{CampaignFile, FLIGHTS_DIR, REPORT_MD, campaign_json};
use crate::campaign::{self, CampaignSpec, MergeError, Shard, check_out, report};

use super::{CliError, OrCli, interrupt_flag};

/// Arguments of `octo campaign`: the campaign to fly, or the `merge` subcommand.
#[derive(Debug, clap::Args)]
#[command(args_conflicts_with_subcommands = true, subcommand_negates_reqs = true)]
pub struct CampaignArgs {
    #[command(subcommand)]
    pub command: Option<CampaignCommand>,
    #[command(flatten)]
    pub fly: FlyArgs,
}

/// The subcommands of `octo campaign`.
#[derive(Debug, Subcommand)]
pub enum CampaignCommand {
    /// Join the shard folders of one campaign (every shard 1..N of the same scenarios,
    /// methods, flights, seed and duration, each complete) into the whole campaign: its
    /// flights.csv and faults.csv are byte for byte those of the campaign flown unsharded.
    /// Nothing is written when the shards do not fit together (exit code 2). Per-flight time
    /// series (--timeseries) stay in the shard folders.
    Merge(MergeArgs),
    /// Recompute a campaign folder's statistics, campaign.json, report.md and figures from its
    /// flights.csv and faults.csv (the flights are not flown again), e.g. after an update of
    /// octo's statistics; with --readme also the README's campaign block.
    Report(ReportArgs),
}

/// Arguments of `octo campaign report`.
#[derive(Debug, clap::Args)]
pub struct ReportArgs {
    /// The campaign folder (written by `octo campaign` or `octo campaign merge`).
    #[arg(value_name = "DIR")]
    pub dir: PathBuf,
    /// Print campaign.json on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Also replace the generated campaign block of this file (between its `octo campaign`
    /// markers), e.g. README.md.
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
}

/// What `octo campaign` flies.
#[derive(Debug, clap::Args)]
pub struct FlyArgs {
    /// Scenario files (TOML), e.g. launch/campaigns/random-fault.toml; several may follow one
    /// flag or the flag may be repeated. Names must differ.
    #[arg(long, short = 's', value_name = "FILE", num_args = 1.., action = ArgAction::Append, required = true)]
    pub scenario: Vec<PathBuf>,
    /// Methods flying every world, in table order: `--method sta hybrid` or
    /// `--method sta --method hybrid`.
    #[arg(long, short = 'm', value_enum, value_name = "M", num_args = 1.., action = ArgAction::Append, required = true)]
    pub method: Vec<Method>,
    /// Flights (worlds) per scenario, each flown by every method; of the whole campaign, all
    /// shards together.
    #[arg(long, value_name = "N", required = true, value_parser = parse_flights)]
    pub flights: Option<u64>,
    /// Campaign seed: flight k of scenario s flies the world drawn from
    /// flight_seed(seed, s, k).
    #[arg(long, value_name = "S", default_value_t = 1)]
    pub seed: u64,
    /// Worker threads (default: the available parallelism). The results do not depend on it.
    #[arg(long, value_name = "J", value_parser = parse_jobs)]
    pub jobs: Option<usize>,
    /// Fly only shard K of N (1-based): the flights k with k mod N = K − 1, every method of a
    /// world in the same shard. `octo campaign merge` joins the N shard folders.
    #[arg(long, value_name = "K/N", value_parser = parse_shard)]
    pub shard: Option<Shard>,
    /// Override every scenario's duration, s (faults after it are dropped).
    #[arg(long, value_name = "D", allow_negative_numbers = true)]
    pub duration_s: Option<f64>,
    /// Also write each flight's time series, as flights/SCENARIO-METHOD-K/timeseries.csv (K:
    /// the flight index).
    #[arg(long)]
    pub timeseries: bool,
    /// What each flight writes besides the campaign's rows: `none` (default), `summary` (as
    /// --timeseries), `full` (also flights/SCENARIO-METHOD-K/flight.mcap, for Foxglove and
    /// `octo replay`; about 0.3 kB per frame).
    #[arg(long, value_enum, default_value = "none")]
    pub log: shared_types::run_folder::LogLevel,
    /// Campaign folder to write; created, and refused if it exists and is not empty.
    #[arg(long, value_name = "DIR", required = true)]
    pub out: Option<PathBuf>,
    /// Print campaign.json (identity, completeness, statistics) on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// No progress bar (there is none either when stderr is not a terminal).
    #[arg(long)]
    pub quiet: bool,
    /// Also replace the generated campaign block of this file (between its `octo campaign`
    /// markers) with the campaign's headline tables, e.g. README.md.
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
}

/// Arguments of `octo campaign merge`.
#[derive(Debug, clap::Args)]
pub struct MergeArgs {
    /// The shard folders (each written by `octo campaign --shard K/N`), in any order.
    #[arg(value_name = "DIR", required = true, num_args = 1..)]
    pub shards: Vec<PathBuf>,
    /// Folder for the merged campaign; created, refused if it exists and is not empty or is
    /// one of the shards.
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print the merged campaign.json on stdout instead of the tables.
    #[arg(long)]
    pub json: bool,
    /// Also replace the generated campaign block of this file (between its `octo campaign`
    /// markers) with the merged campaign's headline tables, e.g. README.md.
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
}

/// Markers of the campaign block in the README.
const README_BEGIN: &str = "<!-- octo campaign: begin (generated, do not edit) -->";
const README_END: &str = "<!-- octo campaign: end -->";

/// Checks before anything is flown that `readme` can take the block (readable, with markers).
fn check_readme(readme: Option<&PathBuf>) -> Result<(), CliError> {
    let Some(path) = readme else { return Ok(()) };
    let text = std::fs::read_to_string(path)
        .map_err(|e| CliError::bad_input(format!("--readme {}: {e}", path.display())))?;
    crate::compare::readme::splice_between(&text, README_BEGIN, README_END, "")
        .map(|_| ())
        .map_err(|e| CliError::bad_input(format!("--readme {}: {e}", path.display())))
}

/// Replaces the campaign block of `readme` with the headline of `file` (written to `out`),
/// linking the full report when `out` lies under the README's folder.
fn update_readme(
    readme: Option<&PathBuf>,
    file: &CampaignFile,
    out: &std::path::Path,
) -> Result<(), CliError> {
    let Some(path) = readme else { return Ok(()) };
    let base = path
        .canonicalize()
        .ok()
        .and_then(|p| p.parent().map(std::path::Path::to_path_buf));
    let report = out.canonicalize().ok().map(|o| o.join(REPORT_MD));
    let link = match (base, report) {
        (Some(b), Some(r)) => r.strip_prefix(&b).ok().map(|rel| rel.display().to_string()),
        _ => None,
    };
    let block = report::headline(file, link.as_deref());
    crate::compare::readme::splice_file(path, README_BEGIN, README_END, &block)
        .or_failure(format!("cannot update {}", path.display()))?;
    eprintln!("updated {}", path.display());
    Ok(())
}

fn parse_flights(s: &str) -> Result<u64, String> {
    let n: u64 = s
        .parse()
        .map_err(|_| format!("expected a whole number of flights, got {s:?}"))?;
    if !(1..=campaign::spec::MAX_FLIGHTS).contains(&n) {
        return Err(format!(
            "must be within 1..={}, got {n}",
            campaign::spec::MAX_FLIGHTS
        ));
    }
    Ok(n)
}

fn parse_jobs(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(n) if n >= 1 => Ok(n),
        _ => Err(format!("expected at least 1 worker, got {s:?}")),
    }
}

fn parse_shard(s: &str) -> Result<Shard, String> {
    s.parse()
}

/// Runs `octo campaign` or `octo campaign merge`.
pub fn run_campaign(args: CampaignArgs) -> Result<(), CliError> {
    match args.command {
        Some(CampaignCommand::Merge(m)) => run_merge(m),
        Some(CampaignCommand::Report(r)) => run_report(r),
        None => run_fly(args.fly),
    }
}

fn progress_bar(quiet: bool) -> ProgressBar {
    if quiet || !std::io::stderr().is_terminal() {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(0);
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} flights {elapsed} (eta {eta}) {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Prints campaign.json (`--json`) or the tables and where the folder is.
fn print_result(file: &CampaignFile, out: &std::path::Path, json: bool) -> Result<(), CliError> {
    if json {
        print!(
            "{}",
            campaign_json(file).or_failure("cannot render campaign.json")?
        );
    } else {
        println!("{}", report::tables(file));
        println!(
            "{} of {} flights; campaign written to {} (see {})",
            file.flights_done,
            file.flights_planned,
            out.display(),
            out.join(REPORT_MD).display()
        );
    }
    Ok(())
}

/// Refuses the campaign seeds the shipped FDD calibration was chosen and judged on: an
/// evaluation must fly worlds the calibration never saw.
fn held_out(seed: u64) -> Result<(), CliError> {
    let p = &octo_fdd::calibration::calibrated().provenance;
    if seed == p.campaign_seed || seed == p.holdout_seed {
        return Err(CliError::bad_input(format!(
            "--seed {seed} is a seed of the FDD calibration (calibration {}, held-out {}; \
             services/fdd/calibration.toml): an evaluation campaign must fly other worlds",
            p.campaign_seed, p.holdout_seed
        )));
    }
    Ok(())
}

/// Validates everything (scenarios, methods, flights, shard, `--out`) before writing
/// anything, flies the campaign, writes the folder. Interrupted (SIGINT/SIGTERM): the flights
/// not started are skipped, the finished ones written, campaign.json says `complete: false`,
/// exit code 130.
fn run_fly(args: FlyArgs) -> Result<(), CliError> {
    let (Some(flights), Some(out)) = (args.flights, args.out.clone()) else {
        return Err(CliError::bad_input("--flights and --out are required"));
    };
    held_out(args.seed)?;
    let jobs = args.jobs.unwrap_or_else(|| {
        std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
    });
    let mut spec = CampaignSpec::new(
        &args.scenario,
        &args.method,
        flights,
        args.seed,
        args.duration_s,
        args.shard.unwrap_or(Shard::WHOLE),
        jobs,
    )
    .or_bad_input("")?;
    check_out(&out).map_err(CliError::bad_input)?;
    check_readme(args.readme.as_ref())?;
    if args.timeseries || args.log.writes_timeseries() {
        spec.timeseries_dir = Some(out.join(FLIGHTS_DIR));
    }
    spec.flight_logs = args.log.writes_mcap();
    std::fs::create_dir_all(&out).or_failure(format!("cannot create {}", out.display()))?;
    let interrupt = interrupt_flag();
    tracing::info!(
        scenarios = spec.scenarios.len(),
        methods = spec.methods.len(),
        flights,
        shard = %spec.shard,
        jobs,
        "flying the campaign"
    );
    let bar = progress_bar(args.quiet);
    let result = campaign::run_campaign(&spec, &interrupt, &bar).or_failure("campaign failed")?;
    bar.finish_and_clear();
    let file = campaign::write_campaign(&out, &result, &[]).or_failure("")?;
    print_result(&file, &out, args.json)?;
    if result.complete() {
        update_readme(args.readme.as_ref(), &file, &out)?;
    }
    if !result.complete() {
        let why = if interrupt.load(Ordering::Relaxed) {
            "interrupted"
        } else {
            "stopped"
        };
        return Err(CliError::interrupted(format!(
            "{why}: {} of {} flights flown; they are written to {} (campaign.json says \
             complete: false)",
            result.flights.len(),
            result.planned,
            out.display()
        )));
    }
    Ok(())
}

/// Merges the shard folders into `--out`.
fn run_merge(args: MergeArgs) -> Result<(), CliError> {
    check_readme(args.readme.as_ref())?;
    let file = campaign::merge(&args.shards, &args.out).map_err(|e| match e {
        MergeError::BadInput(m) => CliError::bad_input(m),
        MergeError::Failure(e) => CliError::Failure {
            message: "merge failed".to_string(),
            source: Some(e.into()),
        },
    })?;
    print_result(&file, &args.out, args.json)?;
    update_readme(args.readme.as_ref(), &file, &args.out)
}

/// Rewrites the statistics, report and figures of a campaign folder from its rows.
fn run_report(args: ReportArgs) -> Result<(), CliError> {
    check_readme(args.readme.as_ref())?;
    let folder = campaign::read_campaign(&args.dir).or_bad_input("")?;
    let merged_from: Vec<PathBuf> = folder.file.merged_from.iter().map(PathBuf::from).collect();
    let file = campaign::write_campaign(&args.dir, &folder.result, &merged_from).or_failure("")?;
    print_result(&file, &args.dir, args.json)?;
    update_readme(args.readme.as_ref(), &file, &args.dir)
}
