//! `octo compare`: every method over the paper's scenarios, in parallel, plus the isolation
//! campaign, the comparison tables, the Table III-style scoring and the figures — all built
//! from measured summaries.
//!
//! **Scoring rule** (the paper's Table III asserts its weights; here they are computed). On
//! the total-loss scenario, for each measured criterion — lower is better for all of them —
//! a method scores 1 + 2·(worst − value)/(worst − best), rounded to the nearest integer, so 3
//! is the best method, 1 the worst, 2 the middle third; when every method measures the same,
//! all score 3. A crashed method scores 0 on every criterion. Criteria:
//! - **actuator behaviour**: total variation of the rotor commands (smoothness);
//! - **computation cost**: controller + FDD + allocator time per frame, measured flight by
//!   flight ([`measure_costs`]);
//! - **FDD burden**: FDD time per frame (0 without FDD);
//! - **recovery time**: mean `recovery_s` over the four faults (a never-recovered fault counts
//!   as the rest of its window);
//! - **deviation**: mean `max_deviation_m` over the four faults;
//! - **control effort**: ∫|τφ| + ∫|τθ| + ∫|τψ|.
//!
//! The paper's "design simplicity" is a judgement, not a measurement; it is left out.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use rayon::prelude::*;
use serde::Serialize;
use shared_types::metrics::Summary;
use shared_types::scenario::{FaultSpec, Method, Scenario};

use crate::{figures, output, sim};

/// The paper's four scenarios, in table order.
pub const PAPER_SCENARIOS: [&str; 4] = ["fault-free", "partial-loss", "total-loss", "motor-noise"];
/// Times at which the isolation campaign fails each motor, s of the helix.
pub const ISOLATION_TIMES_S: [f64; 2] = [40.0, 130.0];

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

/// How many times [`measure_costs`] repeats each flight (it keeps the fastest).
pub const COST_REPEATS: usize = 3;

/// Measures the per-frame cost of each stage, one flight at a time (no other flight competes
/// for the cores): `scenario` cut to 80 s (so the first fault, at 75 s, is in it), flown
/// [`COST_REPEATS`] times per method, the fastest mean per stage kept.
pub fn measure_costs(scenario: &Scenario, quiet: bool) -> anyhow::Result<Vec<Cost>> {
    let mut s = scenario.clone();
    s.duration_s = s.duration_s.min(80.0);
    s.faults.retain(|f| f.t_s <= s.duration_s);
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

/// The costs as a Markdown table.
pub fn cost_table(costs: &[Cost]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| method | plant (µs) | controller (µs) | FDD (µs) | allocator (µs) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|");
    for c in costs {
        let _ = writeln!(
            t,
            "| {} | {:.3} | {:.3} | {:.3} | {:.3} |",
            c.method, c.plant_us, c.controller_us, c.fdd_us, c.allocator_us
        );
    }
    t
}

/// Scores of one method (see the module doc).
#[derive(Debug, Clone, Serialize)]
pub struct Score {
    pub method: String,
    pub actuator_behaviour: u32,
    pub computation_cost: u32,
    pub fdd_burden: u32,
    pub recovery_time: u32,
    pub deviation: u32,
    pub control_effort: u32,
    pub total: u32,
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

/// Runs every (scenario, method) pair, writing each run folder (with `figure.svg`) under
/// `out`, with a progress bar on stderr unless `quiet`.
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
            let dir = out.join(format!("{}-{}", scenario.name, method));
            output::write_run_folder(&dir, &result.summary, &result.timeseries)?;
            let title = format!("{} — {}", scenario.name, method);
            figures::write_run_figure(
                &dir.join("figure.svg"),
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

/// The isolation campaign's flight: `helix` with one total loss of `motor` at `t_s`, flown
/// 3 s past it.
pub fn single_loss(helix: &Scenario, motor: u8, t_s: f64) -> Scenario {
    let mut s = helix.clone();
    s.name = format!("isolation-m{motor}-{t_s}");
    s.duration_s = t_s + 3.0;
    s.faults = vec![FaultSpec {
        t_s,
        motor,
        loss: Some(1.0),
        noise_sigma_rad_s: None,
    }];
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
            bar.inc(1);
            Ok(IsolationRun {
                method: method.name().to_string(),
                motor,
                t_s,
                isolated_motor: r.faults[0].isolated_motor,
                detection_delay_s: r.faults[0].detection_delay_s,
                false_alarms: r.false_alarms,
                crashed: r.crashed,
            })
        })
        .collect::<anyhow::Result<Vec<_>>>()?;
    bar.finish_and_clear();
    Ok(runs)
}

fn mm(v: f64) -> String {
    format!("{:.2}", v * 1000.0)
}

fn fmt_opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("—".to_string(), f)
}

/// The mean of `values`, or `None` when empty.
fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

/// The comparison as a Markdown table (positions in mm).
pub fn markdown_table(entries: &[Entry]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | method | crashed | RMS error (mm) | max error (mm) | worst fault deviation (mm) | slowest recovery (s) | detection delay mean / max (ms) | isolated correctly | effort τφ / τθ / τψ (N·m·s) | command variation (krad/s) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|---|");
    for e in entries {
        let s = &e.summary;
        let losses: Vec<_> = s
            .faults
            .iter()
            .filter(|f| f.loss.is_some_and(|l| l > 0.0))
            .collect();
        let worst = s.faults.iter().map(|f| f.max_deviation_m).reduce(f64::max);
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
        let fdd = Method::ALL
            .iter()
            .any(|m| m.name() == e.method && m.has_fdd());
        let (delay, isolated) = if fdd && !losses.is_empty() {
            let delays: Vec<f64> = losses.iter().filter_map(|f| f.detection_delay_s).collect();
            let correct = losses
                .iter()
                .filter(|f| f.isolated_motor == Some(f.motor))
                .count();
            let d = match (
                mean(delays.iter().copied()),
                delays.iter().copied().reduce(f64::max),
            ) {
                (Some(m), Some(x)) => format!("{:.0} / {:.0}", m * 1000.0, x * 1000.0),
                _ => "—".to_string(),
            };
            (d, format!("{correct}/{}", losses.len()))
        } else {
            ("—".to_string(), "—".to_string())
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {:.1} / {:.1} / {:.2} | {:.0} |",
            e.scenario,
            e.method,
            s.crash_t_s
                .map_or("no".to_string(), |t| format!("yes, at {t:.2} s")),
            mm(s.tracking.rms_error_m),
            mm(s.tracking.max_error_m),
            fmt_opt(worst, mm),
            recovery,
            delay,
            isolated,
            s.effort.roll_n_m_s,
            s.effort.pitch_n_m_s,
            s.effort.yaw_n_m_s,
            s.smoothness.rotor_cmd_total_variation_rad_s / 1000.0,
        );
    }
    t
}

/// The isolation campaign as a Markdown table, one row per method.
pub fn isolation_table(runs: &[IsolationRun]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| method | flights | isolated correctly | false alarms | crashed | detection delay min / median / max (ms) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|");
    for method in Method::ALL.into_iter().filter(|m| m.has_fdd()) {
        let mine: Vec<_> = runs.iter().filter(|r| r.method == method.name()).collect();
        if mine.is_empty() {
            continue;
        }
        let correct = mine
            .iter()
            .filter(|r| r.isolated_motor == Some(r.motor))
            .count();
        let mut delays: Vec<f64> = mine.iter().filter_map(|r| r.detection_delay_s).collect();
        delays.sort_by(f64::total_cmp);
        let stats = if delays.is_empty() {
            "—".to_string()
        } else {
            let n = delays.len();
            let median = if n.is_multiple_of(2) {
                (delays[n / 2 - 1] + delays[n / 2]) / 2.0
            } else {
                delays[n / 2]
            };
            format!(
                "{:.0} / {:.1} / {:.0}",
                delays[0] * 1000.0,
                median * 1000.0,
                delays[n - 1] * 1000.0
            )
        };
        let _ = writeln!(
            t,
            "| {} | {} | {correct}/{} | {} | {} | {stats} |",
            method.name(),
            mine.len(),
            mine.len(),
            mine.iter().map(|r| r.false_alarms).sum::<u32>(),
            mine.iter().filter(|r| r.crashed).count(),
        );
    }
    t
}

fn criteria(s: &Summary, cost: Option<&Cost>) -> [f64; 6] {
    let (total_us, fdd_us) = cost.map_or(
        (
            s.compute.controller_us + s.compute.fdd_us + s.compute.allocator_us,
            s.compute.fdd_us,
        ),
        |c| (c.controller_us + c.fdd_us + c.allocator_us, c.fdd_us),
    );
    let windows: Vec<f64> = {
        let mut starts: Vec<f64> = s.faults.iter().map(|f| f.t_s).collect();
        starts.push(s.duration_s);
        starts.windows(2).map(|w| w[1] - w[0]).collect()
    };
    let recovery = mean(
        s.faults
            .iter()
            .zip(&windows)
            .map(|(f, w)| f.recovery_s.unwrap_or(*w)),
    )
    .unwrap_or(0.0);
    let deviation = mean(s.faults.iter().map(|f| f.max_deviation_m)).unwrap_or(0.0);
    [
        s.smoothness.rotor_cmd_total_variation_rad_s,
        total_us,
        fdd_us,
        recovery,
        deviation,
        s.effort.roll_n_m_s + s.effort.pitch_n_m_s + s.effort.yaw_n_m_s,
    ]
}

/// Table III-style scores from the entries of `scenario` and the serially measured `costs`
/// (see the module doc for the rule).
pub fn score(entries: &[Entry], scenario: &str, costs: &[Cost]) -> Vec<Score> {
    let mine: Vec<&Entry> = entries.iter().filter(|e| e.scenario == scenario).collect();
    let values: Vec<[f64; 6]> = mine
        .iter()
        .map(|e| criteria(&e.summary, costs.iter().find(|c| c.method == e.method)))
        .collect();
    let flying: Vec<usize> = (0..mine.len())
        .filter(|&i| !mine[i].summary.crashed)
        .collect();
    let points = |i: usize, k: usize| -> u32 {
        if mine[i].summary.crashed {
            return 0;
        }
        let best = flying
            .iter()
            .map(|&j| values[j][k])
            .fold(f64::INFINITY, f64::min);
        let worst = flying
            .iter()
            .map(|&j| values[j][k])
            .fold(f64::NEG_INFINITY, f64::max);
        if worst - best <= 1e-12 * worst.abs().max(1e-300) {
            return 3;
        }
        (1.0 + 2.0 * (worst - values[i][k]) / (worst - best)).round() as u32
    };
    (0..mine.len())
        .map(|i| {
            let p: [u32; 6] = std::array::from_fn(|k| points(i, k));
            Score {
                method: mine[i].method.clone(),
                actuator_behaviour: p[0],
                computation_cost: p[1],
                fdd_burden: p[2],
                recovery_time: p[3],
                deviation: p[4],
                control_effort: p[5],
                total: p.iter().sum(),
            }
        })
        .collect()
}

/// The scores as a Markdown table.
pub fn score_table(scores: &[Score]) -> String {
    let mut t = String::new();
    let _ = write!(t, "| criterion (total-loss) |");
    for s in scores {
        let _ = write!(t, " {} |", s.method);
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "|---|{}", "---|".repeat(scores.len()));
    type Criterion = (&'static str, fn(&Score) -> u32);
    let rows: [Criterion; 7] = [
        ("actuator behaviour (smoother)", |s| s.actuator_behaviour),
        ("computation cost (less)", |s| s.computation_cost),
        ("FDD burden (less)", |s| s.fdd_burden),
        ("recovery time (less)", |s| s.recovery_time),
        ("deviation after faults (less)", |s| s.deviation),
        ("control effort (less)", |s| s.control_effort),
        ("**total**", |s| s.total),
    ];
    for (name, get) in rows {
        let _ = write!(t, "| {name} |");
        for s in scores {
            let _ = write!(t, " {} |", get(s));
        }
        let _ = writeln!(t);
    }
    t
}

/// Markers of the generated block in the README.
pub const README_BEGIN: &str = "<!-- octo compare: begin (generated, do not edit) -->";
/// End marker.
pub const README_END: &str = "<!-- octo compare: end -->";

/// Replaces the block between the `octo compare` markers of `readme` with `block`.
pub fn splice_readme(readme: &str, block: &str) -> anyhow::Result<String> {
    splice_between(readme, README_BEGIN, README_END, block)
}

/// Replaces what stands between the markers `begin` and `end` of `text` with `block`.
pub fn splice_between(
    text: &str,
    begin_marker: &str,
    end_marker: &str,
    block: &str,
) -> anyhow::Result<String> {
    let begin = text
        .find(begin_marker)
        .with_context(|| format!("no marker {begin_marker}"))?;
    let end = text
        .find(end_marker)
        .with_context(|| format!("no marker {end_marker}"))?;
    anyhow::ensure!(
        begin < end,
        "markers {begin_marker} and {end_marker} are out of order"
    );
    Ok(format!(
        "{}{begin_marker}\n{block}{}",
        &text[..begin],
        &text[end..]
    ))
}

/// When the environment variable `OCTO_README` names a README (relative to the workspace
/// root), replaces its block between `begin` and `end` with `block` — how the benchmarks put
/// their measured tables into the README. Returns the file updated, if any.
pub fn update_readme_from_env(
    begin: &str,
    end: &str,
    block: &str,
) -> anyhow::Result<Option<PathBuf>> {
    let Ok(readme) = std::env::var("OCTO_README") else {
        return Ok(None);
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("..")
        .join(readme);
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    std::fs::write(&path, splice_between(&text, begin, end, block)?)
        .with_context(|| format!("cannot write {}", path.display()))?;
    Ok(Some(path))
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
