//! `octo compare --campaign DIR…`: the comparison and Table III from the rows of finished
//! Monte Carlo campaigns (`octo campaign`) instead of single flights, the ideal and the
//! realistic profile side by side ([`compare_campaigns`]).
//!
//! # What is compared
//! A flight's paper scenario is its campaign scenario's name without the profile prefix
//! (`realistic-total-loss` and `ideal-total-loss` are both `total-loss`; [`paper_scenario`]);
//! its profile is the `profile` column of `flights.csv`. For every (profile, scenario, method)
//! a [`MethodCell`] holds, over the campaign's worlds:
//! - **survival** and **kept track** (survived with max error ≤ 1 m): proportions with their
//!   95 % Wilson interval, over every flight;
//! - **max error**, **worst fault deviation** (largest `max_deviation_m` over the faults that
//!   struck) and **recovery** (mean `recovery_s` over the faults that struck, a fault never
//!   recovered counting as the rest of its window up to the next fault or the end, as in the
//!   single-flight rule of [`super::scoring`]): means with their 95 % Student-t interval over
//!   the **surviving** flights. A crash truncates a flight's errors, so crashed flights are
//!   left out of every mean and counted by survival alone; a cell with no survivor has no
//!   mean ("—");
//! - for the methods with FDD, **detection** and **isolation** rates over the detectable
//!   faults that struck (Wilson), the mean detection delay and the **false alarms per hour**:
//!   the mean (t-interval) of each flight's false alarms over its simulated time.
//!
//! Every method flies the same worlds of a campaign, so each method is also compared with a
//! reference method world by world ([`PairedCell`]): worlds matched by flight index and equal
//! `world_digest`; survival by the exact McNemar test on the discordant worlds; max error,
//! deviation and recovery by the mean and t-interval of the per-world difference over the
//! worlds both survived.
//!
//! # Table III from campaigns ([`score_scenario`])
//! Criteria: survival (more is better), kept track (more), worst fault deviation (less),
//! recovery (less), detection (more), isolation (more), false alarms per hour (less). On each,
//! among the methods with a value, a method scores 1 + 2·(value − worst)/(best − worst) on
//! the **mean**, rounded (3 the best, 1 the worst); 3 for all when every value is equal; 0
//! without a value (no survivor for a mean over survivors, no FDD for the FDD criteria). A
//! score is **statistically supported** only against the methods whose 95 % interval does
//! not overlap its own: each score lists the methods scored differently whose interval
//! overlaps (`ties_with`, shown as "tie"), a mean of a single flight having no interval and
//! so overlapping every other.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use octo_model::FRAME_PERIOD_S;
use serde::Serialize;
use shared_types::scenario::Method;

use super::campaign::{PAPER_SCENARIOS, SCORED_SCENARIO};
use crate::campaign::folder::read_campaign;
use crate::campaign::report::{p_value, sig};
use crate::campaign::rows::{FaultRow, FlightRow};
use crate::campaign::stats::{self, MeanInterval, Rate, TRACK_BOUND_M};

/// The reference method of the paired differences unless `--reference` names another: the
/// passive FTC (STA), the paper's baseline without FDD.
pub const DEFAULT_REFERENCE: Method = Method::Sta;

/// Profiles in table order (others follow in the order met).
pub const PROFILES: [&str; 2] = ["ideal", "realistic"];

/// Where the rule is written down (the generated tables point at it).
pub const CAMPAIGN_RULE_SOURCE: &str = "launch/src/compare/montecarlo.rs";

/// A campaign folder that was read.
#[derive(Debug, Clone, Serialize)]
pub struct Source {
    /// The folder, as given.
    pub dir: String,
    /// The command that flies it again (from its campaign.json).
    pub command: String,
    /// Flights (worlds) per scenario.
    pub flights_per_scenario: u64,
    pub seed: u64,
    pub complete: bool,
    pub octo_version: String,
}

/// The rows of every campaign read, with where they came from.
#[derive(Debug, Clone, Default)]
pub struct Rows {
    pub sources: Vec<Source>,
    pub flights: Vec<FlightRow>,
    pub faults: Vec<FaultRow>,
}

/// Reads the campaign folders `dirs` (each written by `octo campaign` or `octo campaign
/// merge`). A campaign scenario may come from one folder only (its flight indices would
/// collide).
pub fn read_campaigns(dirs: &[PathBuf]) -> anyhow::Result<Rows> {
    let mut rows = Rows::default();
    let mut from: BTreeMap<String, String> = BTreeMap::new();
    for dir in dirs {
        let folder = read_campaign(dir)?;
        for name in folder.file.campaign.scenario_names() {
            if let Some(other) = from.insert(name.clone(), dir.display().to_string()) {
                anyhow::bail!(
                    "scenario {name} is in two campaign folders, {other} and {}",
                    dir.display()
                );
            }
        }
        rows.sources.push(Source {
            dir: dir.display().to_string(),
            command: folder.file.command.clone(),
            flights_per_scenario: folder.file.campaign.flights,
            seed: folder.file.campaign.seed,
            complete: folder.file.complete,
            octo_version: folder.file.campaign.octo_version.clone(),
        });
        rows.flights.extend(folder.result.flights);
        rows.faults.extend(folder.result.faults);
    }
    anyhow::ensure!(
        !rows.flights.is_empty(),
        "the campaign folders hold no flight"
    );
    Ok(rows)
}

/// The paper scenario of a campaign scenario: its name without the `<profile>-` prefix.
pub fn paper_scenario(name: &str, profile: &str) -> String {
    name.strip_prefix(profile)
        .and_then(|rest| rest.strip_prefix('-'))
        .filter(|rest| !rest.is_empty())
        .unwrap_or(name)
        .to_string()
}

/// A mean or a rate with its 95 % interval (none for a mean of one value).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    pub value: f64,
    pub ci95: Option<[f64; 2]>,
}

impl Estimate {
    fn of_rate(r: &Option<Rate>) -> Option<Self> {
        r.map(|r| Self {
            value: r.rate,
            ci95: Some(r.ci95),
        })
    }

    fn of_mean(m: &Option<MeanInterval>) -> Option<Self> {
        m.map(|m| Self {
            value: m.mean,
            ci95: m.ci95,
        })
    }

    /// True when the two intervals share a point (a missing interval overlaps everything).
    pub fn overlaps(&self, other: &Self) -> bool {
        match (self.ci95, other.ci95) {
            (Some([a_lo, a_hi]), Some([b_lo, b_hi])) => a_lo <= b_hi && b_lo <= a_hi,
            _ => true,
        }
    }
}

/// One scenario flown by one method in one profile, over the worlds of its campaign (see the
/// module doc).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodCell {
    pub profile: String,
    /// The paper scenario ([`paper_scenario`]).
    pub scenario: String,
    /// The campaign scenario it was flown as.
    pub campaign_scenario: String,
    pub method: Method,
    pub flights: u64,
    pub crashed: u64,
    pub survival: Option<Rate>,
    pub kept_track: Option<Rate>,
    /// Survivors only, m.
    pub max_error_m: Option<MeanInterval>,
    /// Survivors whose flight had a fault that struck, m.
    pub worst_fault_deviation_m: Option<MeanInterval>,
    /// Survivors whose flight had a fault that struck, s.
    pub recovery_s: Option<MeanInterval>,
    /// FDD only.
    pub detection: Option<Rate>,
    /// FDD only.
    pub isolation: Option<Rate>,
    /// FDD only: over the detected detectable faults, s.
    pub detection_delay_s: Option<MeanInterval>,
    /// FDD only: per flight, false alarms over its simulated time.
    pub false_alarms_per_h: Option<MeanInterval>,
}

/// A method against the reference on the same worlds: `method − reference`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedCell {
    pub profile: String,
    pub scenario: String,
    pub method: Method,
    pub reference: Method,
    pub worlds: u64,
    pub unpaired_worlds: u64,
    pub both_survived: u64,
    pub only_method_survived: u64,
    pub only_reference_survived: u64,
    pub survival_mcnemar_p: f64,
    pub max_error_diff_m: Option<MeanInterval>,
    pub worst_fault_deviation_diff_m: Option<MeanInterval>,
    pub recovery_diff_s: Option<MeanInterval>,
}

/// Which way a criterion is better.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "kebab-case")]
pub enum Better {
    More,
    Less,
}

/// A Table III criterion measured from campaign rows.
pub struct Criterion {
    pub key: &'static str,
    pub label: &'static str,
    pub better: Better,
    pub value: fn(&MethodCell) -> Option<Estimate>,
}

/// The criteria of the campaign Table III, in table order.
pub const CRITERIA: [Criterion; 7] = [
    Criterion {
        key: "survival",
        label: "survival (more)",
        better: Better::More,
        value: |c| Estimate::of_rate(&c.survival),
    },
    Criterion {
        key: "kept_track",
        label: "kept track, ≤ 1 m (more)",
        better: Better::More,
        value: |c| Estimate::of_rate(&c.kept_track),
    },
    Criterion {
        key: "deviation",
        label: "worst fault deviation (less)",
        better: Better::Less,
        value: |c| Estimate::of_mean(&c.worst_fault_deviation_m),
    },
    Criterion {
        key: "recovery",
        label: "recovery time (less)",
        better: Better::Less,
        value: |c| Estimate::of_mean(&c.recovery_s),
    },
    Criterion {
        key: "detection",
        label: "detection (more)",
        better: Better::More,
        value: |c| Estimate::of_rate(&c.detection),
    },
    Criterion {
        key: "isolation",
        label: "isolation (more)",
        better: Better::More,
        value: |c| Estimate::of_rate(&c.isolation),
    },
    Criterion {
        key: "false_alarms",
        label: "false alarms per hour (less)",
        better: Better::Less,
        value: |c| Estimate::of_mean(&c.false_alarms_per_h),
    },
];

/// The criteria only a method with FDD can score.
pub const FDD_CRITERIA: [&str; 3] = ["detection", "isolation", "false_alarms"];

/// One method's score on one criterion.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CriterionScore {
    pub criterion: &'static str,
    pub value: Option<Estimate>,
    pub points: u32,
    /// Methods scored differently whose interval overlaps this one: the difference in points
    /// is not statistically supported.
    pub ties_with: Vec<Method>,
}

/// A method's campaign Table III on one (profile, scenario).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct CampaignScore {
    pub profile: String,
    pub scenario: String,
    pub method: Method,
    pub criteria: Vec<CriterionScore>,
    pub total: u32,
    /// Over the criteria every method can score (survival, kept track, deviation, recovery):
    /// the total without the FDD criteria, where a method without FDD scores 0.
    pub total_without_fdd: u32,
}

/// Everything `octo compare --campaign` computed.
#[derive(Debug, Clone, Serialize)]
pub struct CampaignComparison {
    pub sources: Vec<Source>,
    pub reference: Method,
    pub profiles: Vec<String>,
    /// Paper scenarios in table order.
    pub scenarios: Vec<String>,
    pub methods: Vec<Method>,
    /// Scenario by scenario, method by method, profile by profile.
    pub cells: Vec<MethodCell>,
    pub paired: Vec<PairedCell>,
    pub scores: Vec<CampaignScore>,
}

impl CampaignComparison {
    /// The cell of (profile, scenario, method).
    pub fn cell(&self, profile: &str, scenario: &str, method: Method) -> Option<&MethodCell> {
        self.cells
            .iter()
            .find(|c| c.profile == profile && c.scenario == scenario && c.method == method)
    }

    /// The score of (profile, scenario, method).
    pub fn score(&self, profile: &str, scenario: &str, method: Method) -> Option<&CampaignScore> {
        self.scores
            .iter()
            .find(|c| c.profile == profile && c.scenario == scenario && c.method == method)
    }
}

/// Per flight, mean `recovery_s` over its faults that struck (a never-recovered fault counts
/// as the rest of its window: to the next fault that struck or the flight's end).
fn recovery_of(flight: &FlightRow, faults: &[&FaultRow]) -> Option<f64> {
    let mut struck: Vec<&&FaultRow> = faults.iter().filter(|f| f.struck).collect();
    struck.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
    let end = flight.duration_s;
    let values: Vec<f64> = struck
        .iter()
        .enumerate()
        .map(|(i, f)| {
            let next = struck.get(i + 1).map_or(end, |g| g.t_s.min(end));
            f.recovery_s.unwrap_or((next - f.t_s).max(0.0))
        })
        .collect();
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// A flight's simulated time, h.
fn hours(f: &FlightRow) -> f64 {
    f.steps as f64 * FRAME_PERIOD_S / 3600.0
}

/// The cell of one (profile, campaign scenario, method) from its rows.
pub fn method_cell(
    profile: &str,
    campaign_scenario: &str,
    method: Method,
    flights: &[&FlightRow],
    faults: &[&FaultRow],
) -> MethodCell {
    let base = stats::cell(campaign_scenario, method, flights, faults);
    let faults_of = |f: &FlightRow| -> Vec<&FaultRow> {
        faults
            .iter()
            .copied()
            .filter(|r| r.flight == f.flight)
            .collect()
    };
    let survivors: Vec<&FlightRow> = flights.iter().copied().filter(|f| !f.crashed).collect();
    let mean_of = |v: Vec<f64>| MeanInterval::of(&v);
    let fdd = method.has_fdd();
    MethodCell {
        profile: profile.to_string(),
        scenario: paper_scenario(campaign_scenario, profile),
        campaign_scenario: campaign_scenario.to_string(),
        method,
        flights: base.flights,
        crashed: base.crashed,
        survival: base.survival,
        kept_track: base.kept_track,
        max_error_m: mean_of(survivors.iter().map(|f| f.max_error_m).collect()),
        worst_fault_deviation_m: mean_of(
            survivors
                .iter()
                .filter_map(|f| f.worst_fault_deviation_m)
                .collect(),
        ),
        recovery_s: mean_of(
            survivors
                .iter()
                .filter_map(|f| recovery_of(f, &faults_of(f)))
                .collect(),
        ),
        detection: base.detection,
        isolation: base.isolation,
        detection_delay_s: fdd
            .then(|| {
                mean_of(
                    faults
                        .iter()
                        .filter(|f| f.to_detect())
                        .filter_map(|f| f.detection_delay_s)
                        .collect(),
                )
            })
            .flatten(),
        false_alarms_per_h: fdd
            .then(|| {
                mean_of(
                    flights
                        .iter()
                        .filter(|f| hours(f) > 0.0)
                        .map(|f| f64::from(f.false_alarms) / hours(f))
                        .collect(),
                )
            })
            .flatten(),
    }
}

/// `method − reference` on the same worlds (see the module doc).
pub fn paired_cell(
    profile: &str,
    scenario: &str,
    (method, a, a_faults): (Method, &[&FlightRow], &[&FaultRow]),
    (reference, b, b_faults): (Method, &[&FlightRow], &[&FaultRow]),
) -> PairedCell {
    let p = stats::paired(scenario, (method, a), (reference, b));
    let by_flight: BTreeMap<u64, &FlightRow> = b.iter().map(|r| (r.flight, *r)).collect();
    let mut a_sorted: Vec<&FlightRow> = a.to_vec();
    a_sorted.sort_by_key(|r| r.flight);
    fn faults_of<'a>(rows: &[&'a FaultRow], k: u64) -> Vec<&'a FaultRow> {
        rows.iter().copied().filter(|r| r.flight == k).collect()
    }
    let (mut deviation, mut recovery) = (Vec::new(), Vec::new());
    for ra in a_sorted {
        let Some(rb) = by_flight.get(&ra.flight) else {
            continue;
        };
        if ra.world_digest != rb.world_digest || ra.crashed || rb.crashed {
            continue;
        }
        if let (Some(x), Some(y)) = (ra.worst_fault_deviation_m, rb.worst_fault_deviation_m) {
            deviation.push(x - y);
        }
        let ka = recovery_of(ra, &faults_of(a_faults, ra.flight));
        let kb = recovery_of(rb, &faults_of(b_faults, rb.flight));
        if let (Some(x), Some(y)) = (ka, kb) {
            recovery.push(x - y);
        }
    }
    PairedCell {
        profile: profile.to_string(),
        scenario: paper_scenario(scenario, profile),
        method,
        reference,
        worlds: p.worlds,
        unpaired_worlds: p.unpaired_worlds,
        both_survived: p.both_survived,
        only_method_survived: p.only_a_survived,
        only_reference_survived: p.only_b_survived,
        survival_mcnemar_p: p.survival_mcnemar_p,
        max_error_diff_m: p.max_error_diff_m,
        worst_fault_deviation_diff_m: MeanInterval::of(&deviation),
        recovery_diff_s: MeanInterval::of(&recovery),
    }
}

/// The campaign Table III of one (profile, scenario): `cells` are its methods' cells (see the
/// module doc for the rule).
pub fn score_scenario(cells: &[&MethodCell]) -> Vec<CampaignScore> {
    let per_criterion: Vec<Vec<CriterionScore>> = CRITERIA
        .iter()
        .map(|criterion| {
            let values: Vec<Option<Estimate>> =
                cells.iter().map(|c| (criterion.value)(c)).collect();
            let present = values.iter().flatten().map(|e| e.value);
            let (lo, hi) = present.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
                (lo.min(v), hi.max(v))
            });
            let (best, worst) = match criterion.better {
                Better::More => (hi, lo),
                Better::Less => (lo, hi),
            };
            let points: Vec<u32> = values
                .iter()
                .map(|v| match v {
                    None => 0,
                    Some(_) if (best - worst).abs() <= 1e-12 * best.abs().max(1e-300) => 3,
                    Some(e) => (1.0 + 2.0 * (e.value - worst) / (best - worst)).round() as u32,
                })
                .collect();
            (0..cells.len())
                .map(|i| CriterionScore {
                    criterion: criterion.key,
                    value: values[i],
                    points: points[i],
                    ties_with: match values[i] {
                        None => Vec::new(),
                        Some(e) => (0..cells.len())
                            .filter(|&j| {
                                j != i
                                    && points[j] != points[i]
                                    && values[j].is_some_and(|f| e.overlaps(&f))
                            })
                            .map(|j| cells[j].method)
                            .collect(),
                    },
                })
                .collect()
        })
        .collect();
    cells
        .iter()
        .enumerate()
        .map(|(i, c)| {
            let criteria: Vec<CriterionScore> = per_criterion
                .iter()
                .map(|scores| scores[i].clone())
                .collect();
            CampaignScore {
                profile: c.profile.clone(),
                scenario: c.scenario.clone(),
                method: c.method,
                total: criteria.iter().map(|s| s.points).sum(),
                total_without_fdd: criteria
                    .iter()
                    .filter(|s| !FDD_CRITERIA.contains(&s.criterion))
                    .map(|s| s.points)
                    .sum(),
                criteria,
            }
        })
        .collect()
}

fn push_new<T: PartialEq>(v: &mut Vec<T>, x: T) {
    if !v.contains(&x) {
        v.push(x);
    }
}

/// The comparison of the campaigns' rows, methods paired against `reference` (skipped when
/// the reference did not fly a scenario).
pub fn compare_campaigns(rows: &Rows, reference: Method) -> CampaignComparison {
    let mut profiles: Vec<String> = PROFILES.iter().map(|p| p.to_string()).collect();
    let mut scenarios: Vec<String> = PAPER_SCENARIOS.iter().map(|s| s.to_string()).collect();
    // (profile, paper scenario) → campaign scenario, in the order met.
    let mut groups: Vec<(String, String, String)> = Vec::new();
    for f in &rows.flights {
        push_new(&mut profiles, f.profile.clone());
        let paper = paper_scenario(&f.scenario, &f.profile);
        push_new(&mut scenarios, paper.clone());
        push_new(&mut groups, (f.profile.clone(), paper, f.scenario.clone()));
    }
    profiles.retain(|p| groups.iter().any(|g| &g.0 == p));
    scenarios.retain(|s| groups.iter().any(|g| &g.1 == s));
    let methods: Vec<Method> = Method::ALL
        .into_iter()
        .filter(|m| rows.flights.iter().any(|f| f.method == *m))
        .collect();
    let mut cells = Vec::new();
    let mut paired = Vec::new();
    let mut scores = Vec::new();
    for scenario in &scenarios {
        for profile in &profiles {
            for (_, _, name) in groups
                .iter()
                .filter(|g| &g.0 == profile && &g.1 == scenario)
            {
                let flights_of = |m: Method| -> Vec<&FlightRow> {
                    rows.flights
                        .iter()
                        .filter(|r| &r.scenario == name && &r.profile == profile && r.method == m)
                        .collect()
                };
                let faults_of = |m: Method| -> Vec<&FaultRow> {
                    rows.faults
                        .iter()
                        .filter(|r| &r.scenario == name && r.method == m)
                        .collect()
                };
                let here: Vec<MethodCell> = methods
                    .iter()
                    .filter(|&&m| !flights_of(m).is_empty())
                    .map(|&m| method_cell(profile, name, m, &flights_of(m), &faults_of(m)))
                    .collect();
                scores.extend(score_scenario(&here.iter().collect::<Vec<_>>()));
                let reference_flights = flights_of(reference);
                if !reference_flights.is_empty() {
                    for c in here.iter().filter(|c| c.method != reference) {
                        paired.push(paired_cell(
                            profile,
                            name,
                            (c.method, &flights_of(c.method), &faults_of(c.method)),
                            (reference, &reference_flights, &faults_of(reference)),
                        ));
                    }
                }
                cells.extend(here);
            }
        }
    }
    // Cells and scores scenario by scenario, method by method, profile by profile.
    let order = |scenario: &str, method: Method, profile: &str| {
        (
            scenarios.iter().position(|s| s == scenario),
            methods.iter().position(|m| *m == method),
            profiles.iter().position(|p| p == profile),
        )
    };
    cells.sort_by_key(|c| order(&c.scenario, c.method, &c.profile));
    scores.sort_by_key(|c| order(&c.scenario, c.method, &c.profile));
    paired.sort_by_key(|c| order(&c.scenario, c.method, &c.profile));
    CampaignComparison {
        sources: rows.sources.clone(),
        reference,
        profiles,
        scenarios,
        methods,
        cells,
        paired,
        scores,
    }
}

// ---- Rendering ----

fn rate(r: &Option<Rate>) -> String {
    r.map_or("—".to_string(), |r| {
        format!(
            "{:.1} % [{:.1}, {:.1}]",
            100.0 * r.rate,
            100.0 * r.ci95[0],
            100.0 * r.ci95[1]
        )
    })
}

fn mean(m: &Option<MeanInterval>, scale: f64) -> String {
    match m {
        None => "—".to_string(),
        Some(m) => match m.ci95 {
            Some([lo, hi]) => format!(
                "{} [{}, {}]",
                sig(m.mean * scale),
                sig(lo * scale),
                sig(hi * scale)
            ),
            None => format!("{} (n = 1)", sig(m.mean * scale)),
        },
    }
}

/// The method table: every scenario, every method, the profiles on adjacent rows.
pub fn campaign_method_table(c: &CampaignComparison, scenarios: &[String]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | method | profile | flights | survived (95 % CI) | kept track, ≤ {TRACK_BOUND_M} m | max error, survivors (m) | worst fault deviation, survivors (m) | recovery, survivors (s) | detected | isolated correctly | detection delay (ms) | false alarms per hour |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for cell in c.cells.iter().filter(|x| scenarios.contains(&x.scenario)) {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            cell.scenario,
            cell.method,
            cell.profile,
            cell.flights,
            rate(&cell.survival),
            rate(&cell.kept_track),
            mean(&cell.max_error_m, 1.0),
            mean(&cell.worst_fault_deviation_m, 1.0),
            mean(&cell.recovery_s, 1.0),
            rate(&cell.detection),
            rate(&cell.isolation),
            mean(&cell.detection_delay_s, 1000.0),
            mean(&cell.false_alarms_per_h, 1.0),
        );
    }
    t
}

/// The paired differences against the reference.
pub fn campaign_paired_table(c: &CampaignComparison, scenarios: &[String]) -> String {
    let mut t = String::new();
    let r = c.reference;
    let _ = writeln!(
        t,
        "| scenario | method − {r} | profile | paired worlds | both survived | only the method / only {r} survived (McNemar p) | Δ max error (m) | Δ worst fault deviation (m) | Δ recovery (s) |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|");
    for p in c.paired.iter().filter(|x| scenarios.contains(&x.scenario)) {
        let unpaired = if p.unpaired_worlds > 0 {
            format!(" ({} unpaired)", p.unpaired_worlds)
        } else {
            String::new()
        };
        let _ = writeln!(
            t,
            "| {} | {} | {} | {}{unpaired} | {} | {} / {} (p = {}) | {} | {} | {} |",
            p.scenario,
            p.method,
            p.profile,
            p.worlds,
            p.both_survived,
            p.only_method_survived,
            p.only_reference_survived,
            p_value(p.survival_mcnemar_p),
            mean(&p.max_error_diff_m, 1.0),
            mean(&p.worst_fault_deviation_diff_m, 1.0),
            mean(&p.recovery_diff_s, 1.0),
        );
    }
    t
}

fn points_cell(s: &CriterionScore) -> String {
    if s.ties_with.is_empty() {
        s.points.to_string()
    } else {
        let names: Vec<&str> = s.ties_with.iter().map(|m| m.name()).collect();
        format!("{} (tie: {})", s.points, names.join(", "))
    }
}

/// The campaign Table III of `scenario`, the profiles on adjacent rows.
pub fn campaign_score_table(c: &CampaignComparison, scenario: &str) -> String {
    let mut t = String::new();
    let _ = write!(t, "| criterion ({scenario}) | profile |");
    for m in &c.methods {
        let _ = write!(t, " {m} |");
    }
    let _ = writeln!(t);
    let _ = writeln!(t, "|---|---|{}", "---|".repeat(c.methods.len()));
    let labels = CRITERIA.iter().map(|k| (k.key, k.label)).chain([
        ("total_without_fdd", "total without the FDD criteria"),
        ("total", "**total**"),
    ]);
    for (key, label) in labels {
        for profile in &c.profiles {
            if !c
                .methods
                .iter()
                .any(|&m| c.score(profile, scenario, m).is_some())
            {
                continue;
            }
            let _ = write!(t, "| {label} | {profile} |");
            for &m in &c.methods {
                let cell = match c.score(profile, scenario, m) {
                    None => "—".to_string(),
                    Some(s) if key == "total" => format!("**{}**", s.total),
                    Some(s) if key == "total_without_fdd" => s.total_without_fdd.to_string(),
                    Some(s) => s
                        .criteria
                        .iter()
                        .find(|x| x.criterion == key)
                        .map_or("—".to_string(), points_cell),
                };
                let _ = write!(t, " {cell} |");
            }
            let _ = writeln!(t);
        }
    }
    t
}

/// How the campaign Table III is scored, in one paragraph (the tables quote it).
pub fn rule_note(c: &CampaignComparison) -> String {
    format!(
        "Scored on the means over the campaign's worlds (rule in `{CAMPAIGN_RULE_SOURCE}`): on each criterion 3 is the best method, 1 the worst, 2 the middle third, 0 no value (no survivor, or no FDD: the total without the FDD criteria leaves detection, isolation and false alarms out); crashed flights count in survival and kept track only. \"tie: m\" means the 95 % interval overlaps that of m although m scored differently: that rank is not statistically supported. Paired differences are method − {} on the same worlds (equal `world_digest`), over the worlds both survived.\n",
        c.reference
    )
}

/// Every table: the method table, the paired differences, Table III per scenario.
pub fn campaign_markdown(c: &CampaignComparison) -> String {
    let mut md = format!(
        "### Every method, every scenario, over the campaign worlds (mean [95 % CI])\n\n{}\n### Paired differences against {} on the same worlds\n\n{}\n",
        campaign_method_table(c, &c.scenarios),
        c.reference,
        campaign_paired_table(c, &c.scenarios),
    );
    for s in &c.scenarios {
        let _ = write!(
            md,
            "### Table III from the campaigns: {s}\n\n{}\n",
            campaign_score_table(c, s)
        );
    }
    md.push_str(&rule_note(c));
    md
}

/// The headline: Table III and the method rows of [`SCORED_SCENARIO`] (or of the first
/// scenario when it was not flown).
pub fn campaign_headline_markdown(c: &CampaignComparison) -> String {
    let scenario = c
        .scenarios
        .iter()
        .find(|s| s.as_str() == SCORED_SCENARIO)
        .or(c.scenarios.first())
        .cloned()
        .unwrap_or_default();
    format!(
        "### Table III from the campaigns: {scenario}\n\n{}\n{}\n{}",
        campaign_score_table(c, &scenario),
        campaign_method_table(c, std::slice::from_ref(&scenario)),
        rule_note(c),
    )
}

/// The comparison as JSON, pretty, with a final newline.
pub fn campaign_json(c: &CampaignComparison) -> serde_json::Result<String> {
    Ok(serde_json::to_string_pretty(c)? + "\n")
}

/// The first line of the campaign blocks: the command and the campaigns read.
pub fn campaign_measured_with(c: &CampaignComparison, extra_flags: &str) -> String {
    let mut command = "octo compare".to_string();
    for s in &c.sources {
        let _ = write!(command, " --campaign {}", s.dir);
    }
    if c.reference != DEFAULT_REFERENCE {
        let _ = write!(command, " --reference {}", c.reference);
    }
    command.push_str(extra_flags);
    let campaigns: Vec<String> = c
        .sources
        .iter()
        .map(|s| {
            format!(
                "`{}`: {} worlds per scenario, seed {}{}",
                s.dir,
                s.flights_per_scenario,
                s.seed,
                if s.complete { "" } else { ", incomplete" }
            )
        })
        .collect();
    format!(
        "Measured with `{command}` (octo {}; campaigns {}):",
        env!("CARGO_PKG_VERSION"),
        campaigns.join("; ")
    )
}

/// Reads the campaign folders and compares them ([`read_campaigns`], [`compare_campaigns`]).
pub fn compare_campaign_dirs(
    dirs: &[PathBuf],
    reference: Method,
) -> anyhow::Result<CampaignComparison> {
    let rows = read_campaigns(dirs)?;
    Ok(compare_campaigns(&rows, reference))
}

/// Writes `comparison.md` and `comparison.json` of `c` into `out` (created if needed).
pub fn write_campaign_comparison(
    out: &Path,
    c: &CampaignComparison,
    markdown: &str,
) -> anyhow::Result<()> {
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let md = out.join(super::COMPARISON_MARKDOWN);
    std::fs::write(&md, markdown).with_context(|| format!("cannot write {}", md.display()))?;
    let json = out.join(super::COMPARISON_JSON);
    std::fs::write(&json, campaign_json(c)?)
        .with_context(|| format!("cannot write {}", json.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn flight(profile: &str, method: Method, k: u64, dev: f64, crashed: bool) -> FlightRow {
        FlightRow {
            scenario: format!("{profile}-total-loss"),
            method,
            flight: k,
            seed: k,
            world_digest: format!("{profile}-w{k}"),
            crashed,
            rms_error_m: dev / 4.0,
            max_error_m: dev,
            faults: 1,
            faults_detected: 0,
            faults_isolated: 0,
            false_alarms: 0,
            worst_fault_deviation_m: Some(dev),
            trajectory_digest: String::new(),
            profile: profile.into(),
            detectable_faults: 1,
            crash_t_s: crashed.then_some(50.0),
            steps: 100_000,
            duration_s: 100.0,
            rail_fraction: 0.0,
            torque_limited_fraction: 0.0,
            max_motor_torque_n_m: 0.0,
            max_yaw_rate_rad_s: 0.0,
        }
    }

    /// Built from JSON, so that a column added to faults.csv (an `Option`, absent here)
    /// does not break these tests.
    fn fault(profile: &str, method: Method, k: u64, t_s: f64, recovery: Option<f64>) -> FaultRow {
        serde_json::from_value(serde_json::json!({
            "scenario": format!("{profile}-total-loss"),
            "method": method,
            "flight": k,
            "motor": 1,
            "mode": shared_types::scenario::FailureMode::Effectiveness,
            "t_s": t_s,
            "loss": 1.0,
            "detected_s": null,
            "detection_delay_s": null,
            "isolated_motor": null,
            "max_deviation_m": 0.1,
            "recovery_s": recovery,
            "noise_sigma_rad_s": null,
            "detectable": true,
            "struck": true,
        }))
        .unwrap()
    }

    #[test]
    fn the_paper_scenario_drops_the_profile_prefix_only() {
        assert_eq!(
            paper_scenario("realistic-total-loss", "realistic"),
            "total-loss"
        );
        assert_eq!(paper_scenario("ideal-total-loss", "ideal"), "total-loss");
        assert_eq!(paper_scenario("random-fault", "realistic"), "random-fault");
        assert_eq!(paper_scenario("ideal-", "ideal"), "ideal-");
        assert_eq!(paper_scenario("idealish", "ideal"), "idealish");
    }

    /// Never recovered counts as the rest of the window (to the next fault, to the end).
    #[test]
    fn recovery_counts_a_never_recovered_fault_as_its_window() {
        let f = flight("ideal", Method::Sta, 0, 1.0, false);
        let a = fault("ideal", Method::Sta, 0, 60.0, None);
        let b = fault("ideal", Method::Sta, 0, 20.0, Some(2.0));
        let c = FaultRow {
            struck: false,
            ..fault("ideal", Method::Sta, 0, 30.0, None)
        };
        // (2 + (100 − 60)) / 2; the fault that did not strike is left out.
        assert_eq!(recovery_of(&f, &[&a, &b, &c]), Some(21.0));
        let d = fault("ideal", Method::Sta, 0, 90.0, None);
        // b: 2; a: until d at 90 → 30; d: 10.
        assert_eq!(recovery_of(&f, &[&a, &b, &d]), Some(14.0));
        assert_eq!(recovery_of(&f, &[&c]), None);
    }

    /// Crashed flights are out of the means and in survival; scores follow the means, and a
    /// difference whose intervals overlap is flagged as a tie.
    #[test]
    fn cells_scores_and_ties_follow_the_rule() {
        let mut rows = Rows::default();
        // pid: deviations 1, 2, 3 and a crash; sta: 1.1, 2.1, 3.1, 4.1 (overlapping pid's);
        // hybrid: 0.010, 0.011, 0.012, 0.013 (far below both).
        for k in 0..4 {
            let kf = k as f64;
            rows.flights
                .push(flight("ideal", Method::Pid, k, 1.0 + kf, k == 3));
            rows.flights
                .push(flight("ideal", Method::Sta, k, 1.1 + kf, false));
            rows.flights.push(flight(
                "ideal",
                Method::Hybrid,
                k,
                0.010 + 0.001 * kf,
                false,
            ));
            for m in [Method::Pid, Method::Sta, Method::Hybrid] {
                rows.faults.push(fault("ideal", m, k, 40.0, Some(1.0)));
            }
        }
        let c = compare_campaigns(&rows, Method::Sta);
        assert_eq!(c.profiles, ["ideal"]);
        assert_eq!(c.scenarios, ["total-loss"]);
        assert_eq!(c.methods, [Method::Pid, Method::Sta, Method::Hybrid]);
        let pid = c.cell("ideal", "total-loss", Method::Pid).unwrap();
        assert_eq!((pid.flights, pid.crashed), (4, 1));
        assert_eq!(pid.survival.unwrap().successes, 3);
        let d = pid.worst_fault_deviation_m.unwrap();
        assert_eq!((d.n, d.mean), (3, 2.0));
        let score = |m: Method, key: &str| -> CriterionScore {
            c.score("ideal", "total-loss", m)
                .unwrap()
                .criteria
                .iter()
                .find(|s| s.criterion == key)
                .unwrap()
                .clone()
        };
        // Deviation: hybrid best (3); sta worst (mean 2.6, 1); pid 2.0 → 1 + 2·0.6/2.59 ≈ 1.46 → 1.
        assert_eq!(score(Method::Hybrid, "deviation").points, 3);
        assert_eq!(score(Method::Sta, "deviation").points, 1);
        assert_eq!(score(Method::Pid, "deviation").points, 1);
        // Only three survivors for pid: its t-interval is wide and reaches hybrid's, so hybrid's
        // 3 against pid's 1 is not supported; against sta's it is.
        assert_eq!(score(Method::Hybrid, "deviation").ties_with, [Method::Pid]);
        assert!(score(Method::Sta, "deviation").ties_with.is_empty());
        // Survival: sta and hybrid 4/4 (3), pid 3/4 (1): the Wilson intervals overlap.
        assert_eq!(score(Method::Pid, "survival").points, 1);
        assert_eq!(
            score(Method::Pid, "survival").ties_with,
            [Method::Sta, Method::Hybrid]
        );
        assert_eq!(score(Method::Sta, "survival").ties_with, [Method::Pid]);
        // No FDD, no detection: 0 for pid and sta; hybrid detected none of its faults, but
        // alone with a value it is the best and the worst (3, as when every method is equal).
        assert_eq!(score(Method::Pid, "detection").points, 0);
        assert!(score(Method::Sta, "detection").value.is_none());
        assert_eq!(score(Method::Hybrid, "detection").value.unwrap().value, 0.0);
        let hybrid = c.score("ideal", "total-loss", Method::Hybrid).unwrap();
        // survival 3, kept track 3, deviation 3, recovery 3 (all equal); FDD: 3 + 3 + 3.
        assert_eq!((hybrid.total_without_fdd, hybrid.total), (12, 21));
        // Paired against sta: three worlds both survived, differences −0.1 each.
        let p = c.paired.iter().find(|p| p.method == Method::Pid).unwrap();
        assert_eq!((p.worlds, p.both_survived), (4, 3));
        assert_eq!((p.only_method_survived, p.only_reference_survived), (0, 1));
        let d = p.worst_fault_deviation_diff_m.unwrap();
        assert!((d.mean + 0.1).abs() < 1e-12, "{d:?}");
        assert_eq!(p.recovery_diff_s.unwrap().mean, 0.0);
        assert!(c.paired.iter().all(|p| p.method != Method::Sta));
        let md = campaign_markdown(&c);
        assert!(
            md.contains(
                "| survival (more) | ideal | 1 (tie: sta, hybrid) | 3 (tie: pid) | 3 (tie: pid) |"
            ),
            "{md}"
        );
        assert!(
            md.contains("| total-loss | pid | ideal | 4 | 75.0 % ["),
            "{md}"
        );
    }

    /// Profiles sit side by side: one cell per profile, the same paper scenario.
    #[test]
    fn profiles_are_compared_side_by_side() {
        let mut rows = Rows::default();
        for profile in ["realistic", "ideal"] {
            for k in 0..3 {
                rows.flights
                    .push(flight(profile, Method::Sta, k, 1.0 + k as f64, false));
                rows.flights.push(flight(
                    profile,
                    Method::Hybrid,
                    k,
                    0.5,
                    profile == "realistic",
                ));
            }
        }
        let c = compare_campaigns(&rows, Method::Sta);
        assert_eq!(c.profiles, ["ideal", "realistic"]);
        assert_eq!(c.cells.len(), 4);
        let order: Vec<(Method, &str)> = c
            .cells
            .iter()
            .map(|x| (x.method, x.profile.as_str()))
            .collect();
        assert_eq!(
            order,
            [
                (Method::Sta, "ideal"),
                (Method::Sta, "realistic"),
                (Method::Hybrid, "ideal"),
                (Method::Hybrid, "realistic")
            ]
        );
        let crashed = c.cell("realistic", "total-loss", Method::Hybrid).unwrap();
        assert!(crashed.worst_fault_deviation_m.is_none());
        let s = c.score("realistic", "total-loss", Method::Hybrid).unwrap();
        assert_eq!(s.criteria[2].points, 0, "no survivor, no deviation score");
        let md = campaign_headline_markdown(&c);
        assert!(
            md.contains("| worst fault deviation (less) | realistic | 3 | 0 |"),
            "{md}"
        );
    }
}
