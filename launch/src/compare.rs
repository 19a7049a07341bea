//! `octo compare`: every method over the paper's scenarios, in parallel, and the comparison
//! table built from the measured summaries.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use shared_types::metrics::Summary;
use shared_types::scenario::{Method, Scenario};

use crate::{output, sim};

/// The paper's four scenarios, in table order.
pub const PAPER_SCENARIOS: [&str; 4] = ["fault-free", "partial-loss", "total-loss", "motor-noise"];

/// One cell of the comparison: a scenario flown by a method.
#[derive(Debug, Clone, Serialize)]
pub struct Entry {
    pub scenario: String,
    pub method: String,
    pub summary: Summary,
}

/// Runs every (scenario, method) pair, writing each run folder under `out`, with a progress
/// bar on stderr unless `quiet`.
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
    let bar = if quiet {
        ProgressBar::hidden()
    } else {
        ProgressBar::new(jobs.len() as u64)
    };
    bar.set_style(
        ProgressStyle::with_template("{bar:40} {pos}/{len} runs {elapsed} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let entries = jobs
        .par_iter()
        .map(|(scenario, method)| -> anyhow::Result<Entry> {
            let result = sim::simulate(scenario, *method)
                .with_context(|| format!("{} with {method}", scenario.name))?;
            let dir = out.join(format!("{}-{}", scenario.name, method));
            output::write_run_folder(&dir, &result.summary, &result.timeseries)?;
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

fn mm(v: f64) -> String {
    format!("{:.2}", v * 1000.0)
}

/// The comparison as a Markdown table (positions in mm).
pub fn markdown_table(entries: &[Entry]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | method | crashed | RMS error (mm) | max error (mm) | worst fault deviation (mm) | slowest recovery (s) | effort roll / pitch / yaw (N·m·s) | command total variation (krad/s) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|");
    for e in entries {
        let s = &e.summary;
        let worst = s
            .faults
            .iter()
            .map(|f| f.max_deviation_m)
            .fold(None, |a: Option<f64>, d| Some(a.map_or(d, |a| a.max(d))));
        let recovery = if s.faults.is_empty() {
            "—".to_string()
        } else if s.faults.iter().any(|f| f.recovery_s.is_none()) {
            "never".to_string()
        } else {
            format!(
                "{:.2}",
                s.faults
                    .iter()
                    .filter_map(|f| f.recovery_s)
                    .fold(0.0, f64::max)
            )
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {:.1} / {:.1} / {:.1} | {:.0} |",
            e.scenario,
            e.method,
            if s.crashed {
                format!("yes, at {:.2} s", s.crash_t_s.unwrap_or(0.0))
            } else {
                "no".to_string()
            },
            mm(s.tracking.rms_error_m),
            mm(s.tracking.max_error_m),
            worst.map_or("—".to_string(), mm),
            recovery,
            s.effort.roll_n_m_s,
            s.effort.pitch_n_m_s,
            s.effort.yaw_n_m_s,
            s.smoothness.rotor_cmd_total_variation_rad_s / 1000.0,
        );
    }
    t
}

/// Markers of the generated block in the README.
pub const README_BEGIN: &str = "<!-- octo compare: begin (generated, do not edit) -->";
/// End marker.
pub const README_END: &str = "<!-- octo compare: end -->";

/// Replaces the block between the markers of `readme` with `block`.
pub fn splice_readme(readme: &str, block: &str) -> anyhow::Result<String> {
    let begin = readme
        .find(README_BEGIN)
        .context("README has no begin marker")?;
    let end = readme
        .find(README_END)
        .context("README has no end marker")?;
    anyhow::ensure!(begin < end, "README markers are out of order");
    Ok(format!(
        "{}{README_BEGIN}\n{block}{}",
        &readme[..begin],
        &readme[end..]
    ))
}

/// Loads the paper's scenarios from `dir`.
pub fn load_paper_scenarios(dir: &Path) -> anyhow::Result<Vec<Scenario>> {
    PAPER_SCENARIOS
        .iter()
        .map(|name| {
            let path: PathBuf = dir.join(format!("{name}.toml"));
            Scenario::load(&path).map_err(anyhow::Error::from)
        })
        .collect()
}
