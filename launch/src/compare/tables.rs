//! The comparison rendered: Markdown tables (positions in mm) and the JSON file.

use std::fmt::Write as _;

use shared_types::scenario::Method;

use super::campaign::{
    COST_REPEATS, Comparison, Cost, Entry, ISOLATION_TIMES_S, IsolationRun, SCORED_SCENARIO,
};
use super::scoring::{RULE_SOURCE, Score, mean};

fn mm(v: f64) -> String {
    format!("{:.2}", v * 1000.0)
}

fn fmt_opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("—".to_string(), f)
}

/// Every table of the comparison, with its headings: what `comparison.md` holds, `octo
/// compare` prints and the results block shows.
pub fn comparison_markdown(c: &Comparison) -> String {
    format!(
        "### Every method, every scenario\n\n{}\n{}\n### Computation cost per frame (in-process, one flight at a time, fastest of {})\n\n{}\n### Table III, measured (rule in `{RULE_SOURCE}`)\n\n{}",
        markdown_table(&c.entries),
        isolation_section(&c.isolation),
        COST_REPEATS,
        cost_table(&c.costs),
        score_table(&c.scores),
    )
}

/// The headline: the [`SCORED_SCENARIO`] rows of the every-method table (with its header)
/// and the isolation campaign.
pub fn headline_markdown(c: &Comparison) -> String {
    let scored: Vec<Entry> = c
        .entries
        .iter()
        .filter(|e| e.scenario == SCORED_SCENARIO)
        .cloned()
        .collect();
    format!(
        "{}\n{}",
        markdown_table(&scored),
        isolation_section(&c.isolation)
    )
}

/// The isolation campaign's heading and table.
pub fn isolation_section(runs: &[IsolationRun]) -> String {
    format!(
        "### Isolation campaign: each motor fails alone (total loss) at {} s and {} s of the helix\n\n{}",
        ISOLATION_TIMES_S[0],
        ISOLATION_TIMES_S[1],
        isolation_table(runs),
    )
}

/// The comparison as JSON (`entries`, `isolation`, `costs`, `scores`), pretty, with a final
/// newline.
pub fn comparison_json(c: &Comparison) -> serde_json::Result<String> {
    let json = serde_json::json!({
        "entries": c.entries,
        "isolation": c.isolation,
        "costs": c.costs,
        "scores": c.scores,
    });
    Ok(serde_json::to_string_pretty(&json)? + "\n")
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
        let fdd = Method::from_name(&e.method).is_some_and(Method::has_fdd);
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

/// The scores as a Markdown table.
pub fn score_table(scores: &[Score]) -> String {
    let mut t = String::new();
    let _ = write!(t, "| criterion ({SCORED_SCENARIO}) |");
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
