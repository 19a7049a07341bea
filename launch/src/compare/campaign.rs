//! The flights of `octo compare`: every (scenario, method) pair in parallel with its run folder
//! and figure ([`run_all`]), the isolation campaign ([`isolation_campaign`]), the per-frame
//! cost flown one flight at a time ([`measure_costs`]), and all of it gathered and scored in a
//! [`Comparison`] ([`run_comparison`]).

use std::path::Path;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use shared_types::metrics::Summary;
use shared_types::run_folder::RunFolder;
use shared_types::scenario::{Fault, Method, Scenario};

use super::scoring::{Score, score};
use crate::{figures, output, sim};

/// The paper's four scenarios, in table order.
pub const PAPER_SCENARIOS: [&str; 4] = ["fault-free", "partial-loss", "total-loss", "motor-noise"];
/// Times at which the isolation campaign fails each motor, s of the helix.
pub const ISOLATION_TIMES_S: [f64; 2] = [40.0, 130.0];
/// How many times [`measure_costs`] repeats each flight (it keeps the fastest).
pub const COST_REPEATS: usize = 3;
/// The scenario the scores and the cost measurement use.
pub const SCORED_SCENARIO: &str = "total-loss";
/// The helix the isolation campaign flies.
pub const ISOLATION_SCENARIO: &str = "fault-free";

/// One cell of the comparison: a scenario flown by a method.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    pub scenario: String,
    pub method: String,
    pub summary: Summary,
}

/// One flight of the isolation campaign: a single total loss on the helix.
#[derive(Debug, Clone, Serialize)]
pub struct IsolationRun {
    pub method: String,
    pub motor: u8,
    pub t_s: f64,
    pub isolated_motor: Option<u8>,
    pub detection_delay_s: Option<f64>,
    pub false_alarms: u32,
    pub crashed: bool,
}

/// Computation cost per frame of each stage of one method, µs.
#[derive(Debug, Clone, Serialize)]
pub struct Cost {
    pub method: String,
    pub plant_us: f64,
    pub controller_us: f64,
    pub fdd_us: f64,
    pub allocator_us: f64,
}

/// Everything `octo compare` measured.
#[derive(Debug, Clone, Serialize)]
pub struct Comparison {
    /// Every (scenario, method) flight, scenario by scenario.
    pub entries: Vec<Entry>,
    /// The isolation campaign (empty when it was skipped).
    pub isolation: Vec<IsolationRun>,
    /// The serially measured costs.
    pub costs: Vec<Cost>,
    /// The Table III scores on [`SCORED_SCENARIO`].
    pub scores: Vec<Score>,
}

fn progress(len: usize, quiet: bool, what: &str) -> ProgressBar {
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(len as u64)
    };
    let template = format!("{{bar:40}} {{pos}}/{{len}} {what} {{elapsed}} {{msg}}");
    bar.set_style(
        ProgressStyle::with_template(&template).unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar
}

/// Flies every method through `scenarios` into `out` (one run folder per flight), then the
/// isolation campaign on the fault-free helix (unless `with_isolation` is false) and the cost
/// measurement on the total-loss scenario, and scores them.
pub fn run_comparison(
    scenarios: &[Scenario],
    out: &Path,
    with_isolation: bool,
    quiet: bool,
) -> anyhow::Result<Comparison> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let entries = run_all(scenarios, &Method::ALL, out, quiet)?;
    let helix = scenarios
        .iter()
        .find(|s| s.name == ISOLATION_SCENARIO)
        .context("the fault-free scenario is needed for the isolation campaign")?;
    let isolation = if with_isolation {
        isolation_campaign(helix, quiet)?
    } else {
        Vec::new()
    };
    let scored = scenarios
        .iter()
        .find(|s| s.name == SCORED_SCENARIO)
        .context("the total-loss scenario is needed for the cost measurement and the scores")?;
    let costs = measure_costs(scored, quiet)?;
    let scores = score(&entries, SCORED_SCENARIO, &costs);
    Ok(Comparison {
        entries,
        isolation,
        costs,
        scores,
    })
}

/// Measures the per-frame cost of each stage, one flight at a time (no other flight competes
/// for the cores): `scenario` cut to 80 s (so the first fault, at 75 s, is in it), flown
/// [`COST_REPEATS`] times per method, the fastest mean per stage kept.
pub fn measure_costs(scenario: &Scenario, quiet: bool) -> anyhow::Result<Vec<Cost>> {
    let s = scenario
        .clone()
        .with_duration_s(scenario.duration_s.min(80.0))?;
    let bar = progress(Method::ALL.len() * COST_REPEATS, quiet, "cost flights");
    let mut costs = Vec::new();
    for method in Method::ALL {
        let mut best = [f64::INFINITY; 4];
        for _ in 0..COST_REPEATS {
            let c = sim::simulate(&s, method)?.summary.compute;
            for (b, v) in
                best.iter_mut()
                    .zip([c.plant_us, c.controller_us, c.fdd_us, c.allocator_us])
            {
                *b = b.min(v);
            }
            bar.inc(1);
        }
        costs.push(Cost {
            method: method.name().to_string(),
            plant_us: best[0],
            controller_us: best[1],
            fdd_us: best[2],
            allocator_us: best[3],
        });
    }
    bar.finish_and_clear();
    Ok(costs)
}

/// Runs every (scenario, method) pair, writing each run folder (with its
/// [`RunFolder::FIGURE`]) under `out` as `<scenario>-<method>`, with a progress bar on stderr
/// unless `quiet`.
pub fn run_all(
    scenarios: &[Scenario],
    methods: &[Method],
    out: &Path,
    quiet: bool,
) -> anyhow::Result<Vec<Entry>> {
    let jobs: Vec<(&Scenario, Method)> = scenarios
        .iter()
        .flat_map(|s| methods.iter().map(move |&m| (s, m)))
        .collect();
    let bar = progress(jobs.len(), quiet, "flights");
    let entries = jobs
        .par_iter()
        .map(|(scenario, method)| -> anyhow::Result<Entry> {
            let result = sim::simulate(scenario, *method)
                .with_context(|| format!("{} with {method}", scenario.name))?;
            let folder = run_folder(out, &scenario.name, *method);
            output::write_run_folder(
                folder.dir(),
                &result.summary,
                &result.timeseries,
                shared_types::run_folder::LogLevel::Summary,
            )?;
            let title = figures::run_title(&scenario.name, method.name());
            figures::write_run_figure(
                &folder.file(RunFolder::FIGURE),
                &title,
                &result.timeseries,
                method.has_fdd(),
            )?;
            bar.inc(1);
            bar.set_message(format!("{} {method}", scenario.name));
            Ok(Entry {
                scenario: scenario.name.clone(),
                method: method.name().to_string(),
                summary: result.summary,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    bar.finish_and_clear();
    Ok(entries)
}

/// The run folder of `scenario` flown by `method` under the comparison folder `out`.
pub fn run_folder(out: &Path, scenario: &str, method: Method) -> RunFolder {
    RunFolder::at(out.join(format!("{scenario}-{method}")))
}

/// The isolation campaign's flight: `helix` with one total loss of `motor` at `t_s`, flown
/// 3 s past it.
pub fn single_loss(helix: &Scenario, motor: u8, t_s: f64) -> Scenario {
    let mut s = helix.clone();
    s.name = format!("isolation-m{motor}-{t_s}");
    s.duration_s = t_s + 3.0;
    s.faults = vec![Fault::loss(t_s, motor, 1.0).into()];
    s
}

/// Fails each motor alone (total loss) at each of [`ISOLATION_TIMES_S`] on `helix` and flies
/// 3 s past it, with every FDD method.
pub fn isolation_campaign(helix: &Scenario, quiet: bool) -> anyhow::Result<Vec<IsolationRun>> {
    let jobs: Vec<(Method, u8, f64)> = Method::ALL
        .into_iter()
        .filter(|m| m.has_fdd())
        .flat_map(|m| (1..=8u8).flat_map(move |motor| ISOLATION_TIMES_S.map(|t| (m, motor, t))))
        .collect();
    let bar = progress(jobs.len(), quiet, "isolation flights");
    let runs = jobs
        .par_iter()
        .map(|&(method, motor, t_s)| -> anyhow::Result<IsolationRun> {
            let s = single_loss(helix, motor, t_s);
            let r = sim::simulate(&s, method)?.summary;
            let fault = r
                .faults
                .first()
                .with_context(|| format!("{} with {method} reports no fault", s.name))?;
            bar.inc(1);
            Ok(IsolationRun {
                method: method.name().to_string(),
                motor,
                t_s,
                isolated_motor: fault.isolated_motor,
                detection_delay_s: fault.detection_delay_s,
                false_alarms: r.false_alarms,
                crashed: r.crashed,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    bar.finish_and_clear();
    Ok(runs)
}

/// Loads the paper's scenarios ([`PAPER_SCENARIOS`]) from `dir`.
pub fn load_paper_scenarios(
    dir: &Path,
) -> Result<Vec<Scenario>, shared_types::scenario::ScenarioError> {
    PAPER_SCENARIOS
        .iter()
        .map(|name| Scenario::load(&dir.join(format!("{name}.toml"))))
        .collect()
}
