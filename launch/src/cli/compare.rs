//! `octo compare`: every method through the paper's scenarios, the comparison written to a
//! folder and, on request, into the README's headline block and the full results block of
//! `docs/results.md`. With `--campaign DIR…` nothing is flown: the comparison and Table III
//! come from finished campaign folders (`octo campaign`), with 95 % intervals, paired against
//! a reference method, the ideal and realistic profiles side by side
//! ([`compare::montecarlo`]).

use std::fmt::Write as _;
use std::path::PathBuf;

use shared_types::scenario::Method;

use crate::compare::{self, COMPARISON_JSON, COMPARISON_MARKDOWN, montecarlo, readme, tables};
use crate::output;

use super::{CliError, OrCli};

/// Below this `--duration-s` the isolation campaign (faults at 40 s and 130 s) is skipped.
const ISOLATION_NEEDS_S: f64 = 135.0;

/// Arguments of `octo compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Folder for the comparison and the run folders (default: runs/compare-all-<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Folder holding fault-free.toml, partial-loss.toml, total-loss.toml, motor-noise.toml
    /// (default: the repository's launch/scenarios).
    #[arg(long, value_name = "DIR")]
    pub scenarios: Option<PathBuf>,
    /// Also replace the README's generated headline block (between its `octo compare
    /// headline` markers): the total-loss rows of the every-method table and the isolation
    /// campaign. E.g. README.md.
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Also replace the full results block of this file (between its `octo compare` markers)
    /// and write the figures it shows into figures/ next to it. E.g. docs/results.md (figures
    /// in docs/figures/).
    #[arg(long, value_name = "FILE")]
    pub results: Option<PathBuf>,
    /// Override every scenario's duration, s (faults after it are dropped).
    #[arg(
        long,
        value_name = "S",
        conflicts_with = "campaign",
        allow_negative_numbers = true
    )]
    pub duration_s: Option<f64>,
    /// Fly nothing: compare from these finished campaign folders (written by `octo campaign`
    /// or `octo campaign merge`), e.g. docs/campaign (realistic) and an ideal-profile campaign
    /// of launch/campaigns/ideal-*.toml. Every method's means and rates with 95 % intervals,
    /// paired differences against --reference, Table III scored on the means with ties
    /// flagged, each profile (the flights' `profile` column) side by side. Several may follow
    /// one flag or the flag may be repeated.
    #[arg(long, value_name = "DIR", num_args = 1.., action = clap::ArgAction::Append)]
    pub campaign: Vec<PathBuf>,
    /// With --campaign: the method the others are paired against (ignored without it).
    #[arg(long, value_enum, value_name = "M", default_value_t = montecarlo::DEFAULT_REFERENCE)]
    pub reference: Method,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Flies the comparison into `--out`, writes `comparison.md` and `comparison.json` there,
/// replaces the blocks asked for and prints the tables. Scenarios that cannot be loaded (or
/// cut to `--duration-s`) are bad input.
pub fn run_compare(args: CompareArgs) -> Result<(), CliError> {
    if !args.campaign.is_empty() {
        return run_compare_campaigns(&args);
    }
    let mut scenarios = compare::load_paper_scenarios(
        &args
            .scenarios
            .clone()
            .unwrap_or_else(|| crate::paths::shipped("launch/scenarios")),
    )
    .or_bad_input("")?;
    if let Some(d) = args.duration_s {
        scenarios = scenarios
            .into_iter()
            .map(|s| s.with_duration_s(d))
            .collect::<Result<_, _>>()
            .or_bad_input("--duration-s")?;
    }
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir("compare", "all"));
    let with_isolation = !args.duration_s.is_some_and(|d| d < ISOLATION_NEEDS_S);
    let comparison =
        compare::run_comparison(&scenarios, &out, with_isolation, args.quiet).or_failure("")?;
    let markdown = tables::comparison_markdown(&comparison);
    let md_path = out.join(COMPARISON_MARKDOWN);
    std::fs::write(&md_path, &markdown)
        .or_failure(format!("cannot write {}", md_path.display()))?;
    let json_path = out.join(COMPARISON_JSON);
    let json = tables::comparison_json(&comparison).or_failure("cannot render the comparison")?;
    std::fs::write(&json_path, json).or_failure(format!("cannot write {}", json_path.display()))?;
    let measured_with = readme::measured_with(&scenarios, args.duration_s);
    if let Some(results) = &args.results {
        readme::write_results(results, &out, &comparison, &measured_with).or_failure("")?;
    }
    if let Some(readme_file) = &args.readme {
        readme::write_headline(readme_file, &comparison, &measured_with).or_failure("")?;
    }
    println!("{markdown}");
    println!("comparison written to {}", out.display());
    Ok(())
}

/// `--campaign`: reads the campaign folders, writes `comparison.md` and `comparison.json`
/// into `--out`, replaces the blocks asked for with the campaign tables and prints them. A
/// folder that cannot be read as a campaign is bad input.
fn run_compare_campaigns(args: &CompareArgs) -> Result<(), CliError> {
    let c = montecarlo::compare_campaign_dirs(&args.campaign, args.reference)
        .or_bad_input("--campaign")?;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir("compare", "campaigns"));
    let markdown = montecarlo::campaign_markdown(&c);
    montecarlo::write_campaign_comparison(&out, &c, &markdown).or_failure("")?;
    let mut flags = String::new();
    if let Some(r) = &args.readme {
        let _ = write!(flags, " --readme {}", r.display());
    }
    if let Some(r) = &args.results {
        let _ = write!(flags, " --results {}", r.display());
    }
    let measured_with = montecarlo::campaign_measured_with(&c, &flags);
    if let Some(results) = &args.results {
        let block = format!("{measured_with}\n\n{markdown}");
        readme::splice_file(results, readme::RESULTS_BEGIN, readme::RESULTS_END, &block)
            .or_failure("")?;
    }
    if let Some(readme_file) = &args.readme {
        let block = format!(
            "{measured_with}\n\n{}",
            montecarlo::campaign_headline_markdown(&c)
        );
        readme::splice_file(
            readme_file,
            readme::HEADLINE_BEGIN,
            readme::HEADLINE_END,
            &block,
        )
        .or_failure("")?;
    }
    println!("{measured_with}\n\n{markdown}");
    println!("comparison written to {}", out.display());
    Ok(())
}
