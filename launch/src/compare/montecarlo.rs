//! `octo compare --campaign DIR…`: the comparison and Table III from the rows of finished
//! Monte Carlo campaigns (`octo campaign`) instead of single flights, the ideal and the
//! realistic profile side by side ([`compare_campaigns`]).
//!
//! # What is compared
//! A flight's paper scenario is its campaign scenario's name without the profile prefix
//! (`realistic-total-loss` and `ideal-total-loss` are both `total-loss`; [`paper_scenario`]);
//! its profile is the `profile` column of `flights.csv`. For every (profile, scenario, method)
//! a [`MethodCell`] holds, over the campaign's **distinct worlds**:
//! - **distinct worlds** ([`distinct_worlds`]): a method's flights with the same
//!   `trajectory_digest` (every frame equal) are one flight flown again (the ideal campaigns
//!   with fixed faults and no noise fly the same world every time) and count once: `flights` is the number of distinct
//!   worlds (`flights_flown` the rows read), and every rate and statistic below is over them.
//!   A cell of one distinct world is one flight: its values carry no interval and its
//!   scores are marked "1 world";
//! - **survival** and **kept track** (survived with max error ≤ 1 m): proportions with their
//!   95 % Wilson interval;
//! - **max error**, **worst fault deviation** (largest `max_deviation_m` over the faults that
//!   struck) and **recovery** (mean `recovery_s` over a flight's faults that struck, a fault
//!   never recovered counting as the rest of its window up to the next fault or the end, as
//!   in the single-flight rule of [`super::scoring`]): **crash-inclusive** ([`MedianInterval`]):
//!   a crashed flight counts as the worst value, +∞ (its errors were cut short, it never
//!   recovered), over every world (for deviation and recovery: every world with a fault, a
//!   crash before the fault included). Each is reported as its median and 90th percentile
//!   (type 7, [`stats::quantile`]) with the 95 % percentile bootstrap interval of the median
//!   ([`stats::bootstrap_ci95`]: 2000 resamples, a fixed-seed ChaCha8 generator, so the same
//!   rows give the same interval). A median is +∞ ("∞") when half the worlds or more crashed;
//!   the interval of a non-negative quantity is never negative;
//! - for the methods with FDD, **detection** and **isolation** rates over the detectable
//!   faults that struck (Wilson), the median detection delay (bootstrap interval) and the
//!   **false alarms per hour**: the mean of each world's false alarms over its simulated time,
//!   with the percentile bootstrap interval of the mean.
//!
//! Every method flies the same worlds of a campaign, so each method is also compared with a
//! reference method world by world ([`PairedCell`]): worlds matched by flight index and equal
//! `world_digest`, a world counted once however often it was flown (both trajectories equal); survival by the exact
//! McNemar test on the discordant worlds; max error, deviation and recovery by the median of
//! the per-world difference and its bootstrap interval, over the worlds both survived (the
//! crashes are in the McNemar counts).
//!
//! # Table III from campaigns ([`score_scenario`])
//! Criteria: survival (more is better), kept track (more), worst fault deviation (less),
//! recovery (less), detection (more), isolation (more), false alarms per hour (less). On each,
//! among the methods with a value, a method scores 1 + 2·(value − worst)/(best − worst),
//! rounded (3 the best, 1 the worst), on the **rate**, the crash-inclusive **median**
//! (deviation, recovery) or the mean (false alarms); best and worst are over the finite
//! values and an infinite median (half the worlds or more crashed) scores 1; 3 for all when
//! every finite value is equal; 0 without a value (no world with a fault for deviation and
//! recovery, no FDD for the FDD criteria). A score is **statistically supported** only
//! against the methods whose 95 % interval does not overlap its own: each score lists the
//! methods scored differently whose interval overlaps (`ties_with`, shown as "tie"); a value
//! of one distinct world has no interval, ties with nothing and is marked "1 world"
//! (`single_world`): one flight supports no statistical rank.

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use octo_model::FRAME_PERIOD_S;
use serde::{Serialize, Serializer};
use shared_types::scenario::Method;

use super::campaign::{PAPER_SCENARIOS, SCORED_SCENARIO};
use crate::campaign::folder::read_campaign;
use crate::campaign::report::{p_value, sig};
use crate::campaign::rows::{FaultRow, FlightRow};
use crate::campaign::stats::{self, Rate, TRACK_BOUND_M};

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

/// Serialises a value that may be +∞ (a crashed flight counted as the worst): a number when
/// finite, else the string `"inf"` (JSON has no infinity; `null` would read as "no value").
fn ser_extended<S: Serializer>(x: &f64, s: S) -> Result<S::Ok, S::Error> {
    if x.is_finite() {
        s.serialize_f64(*x)
    } else if *x > 0.0 {
        s.serialize_str("inf")
    } else {
        s.serialize_str(if x.is_nan() { "nan" } else { "-inf" })
    }
}

/// [`ser_extended`] for an optional interval.
fn ser_interval<S: Serializer>(x: &Option<[f64; 2]>, s: S) -> Result<S::Ok, S::Error> {
    #[derive(Serialize)]
    struct Bound(#[serde(serialize_with = "ser_extended")] f64);
    match x {
        None => s.serialize_none(),
        Some([lo, hi]) => s.serialize_some(&[Bound(*lo), Bound(*hi)]),
    }
}

/// A value scored on a criterion with its 95 % interval (none for one distinct world).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Estimate {
    /// The rate, median or mean; +∞ for a crash-inclusive median of mostly crashed worlds.
    #[serde(serialize_with = "ser_extended")]
    pub value: f64,
    /// The 95 % interval.
    #[serde(serialize_with = "ser_interval")]
    pub ci95: Option<[f64; 2]>,
}

impl Estimate {
    fn of_rate(r: &Option<CellRate>) -> Option<Self> {
        r.map(|r| Self {
            value: r.rate,
            ci95: r.ci95,
        })
    }

    fn of_median(m: &Option<MedianInterval>) -> Option<Self> {
        m.map(|m| Self {
            value: m.median,
            ci95: m.ci95,
        })
    }

    fn of_mean(m: &Option<MeanEstimate>) -> Option<Self> {
        m.map(|m| Self {
            value: m.mean,
            ci95: m.ci95,
        })
    }

    /// True when both have an interval and the two intervals share a point.
    pub fn overlaps(&self, other: &Self) -> bool {
        match (self.ci95, other.ci95) {
            (Some([a_lo, a_hi]), Some([b_lo, b_hi])) => a_lo <= b_hi && b_lo <= a_hi,
            _ => false,
        }
    }
}

/// A proportion over a cell's distinct worlds (or their faults) with its 95 % Wilson interval;
/// no interval when the cell has one distinct world (one flight).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct CellRate {
    /// Successes.
    pub successes: u64,
    /// Trials.
    pub n: u64,
    /// `successes / n`.
    pub rate: f64,
    /// Wilson score interval at 95 %; `None` for one distinct world.
    pub ci95: Option<[f64; 2]>,
}

impl CellRate {
    fn of(r: Option<Rate>, single_world: bool) -> Option<Self> {
        r.map(|r| Self {
            successes: r.successes,
            n: r.n,
            rate: r.rate,
            ci95: (!single_world).then_some(r.ci95),
        })
    }
}

/// A crash-inclusive, heavy-tailed, non-negative quantity over distinct worlds (or, for
/// paired differences, of a signed one over the worlds both survived): median, 90th
/// percentile and the 95 % percentile bootstrap interval of the median (see the module doc).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MedianInterval {
    /// Values (worlds, or faults for the detection delay).
    pub n: u64,
    /// Of them, crashed flights counted as +∞.
    pub crashed: u64,
    /// Median (type 7); +∞ when half the values or more are.
    #[serde(serialize_with = "ser_extended")]
    pub median: f64,
    /// 90th percentile (type 7).
    #[serde(serialize_with = "ser_extended")]
    pub p90: f64,
    /// Percentile bootstrap 95 % interval of the median; `None` for one value or one world.
    #[serde(serialize_with = "ser_interval")]
    pub ci95: Option<[f64; 2]>,
}

impl MedianInterval {
    /// Of `values` (+∞ for a crashed flight); without interval when `intervals` is false.
    /// `None` when empty or when a value is NaN.
    pub fn of(values: &[f64], intervals: bool) -> Option<Self> {
        let mut sorted = values.to_vec();
        if sorted.iter().any(|x| x.is_nan()) {
            return None;
        }
        sorted.sort_by(f64::total_cmp);
        Some(Self {
            n: values.len() as u64,
            crashed: values.iter().filter(|x| x.is_infinite()).count() as u64,
            median: stats::quantile(&sorted, 0.5)?,
            p90: stats::quantile(&sorted, 0.9)?,
            ci95: if intervals {
                stats::bootstrap_ci95(values, stats::median_in_place)
            } else {
                None
            },
        })
    }
}

/// A mean over distinct worlds with the 95 % percentile bootstrap interval of the mean (the
/// false alarms per hour: mostly zeros, never a negative bound).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct MeanEstimate {
    /// Worlds.
    pub n: u64,
    /// Mean.
    pub mean: f64,
    /// Percentile bootstrap 95 % interval of the mean; `None` for one world.
    pub ci95: Option<[f64; 2]>,
}

impl MeanEstimate {
    /// Of `values`; without interval when `intervals` is false. `None` when empty.
    pub fn of(values: &[f64], intervals: bool) -> Option<Self> {
        let mean = stats::mean_of(&mut values.to_vec())?;
        Some(Self {
            n: values.len() as u64,
            mean,
            ci95: if intervals {
                stats::bootstrap_ci95(values, stats::mean_of)
            } else {
                None
            },
        })
    }
}

/// One scenario flown by one method in one profile, over the distinct worlds of its campaign
/// (see the module doc).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct MethodCell {
    /// World profile.
    pub profile: String,
    /// The paper scenario ([`paper_scenario`]).
    pub scenario: String,
    /// The campaign scenario it was flown as.
    pub campaign_scenario: String,
    /// The method.
    pub method: Method,
    /// Distinct worlds ([`distinct_worlds`]): the n of every statistic of the cell.
    pub flights: u64,
    /// Flight rows read (the same world flown again counted each time).
    pub flights_flown: u64,
    /// Distinct worlds that crashed.
    pub crashed: u64,
    /// Distinct worlds survived.
    pub survival: Option<CellRate>,
    /// Distinct worlds survived with the max error within [`TRACK_BOUND_M`].
    pub kept_track: Option<CellRate>,
    /// Crash-inclusive (a crash counts +∞), m.
    pub max_error_m: Option<MedianInterval>,
    /// Crash-inclusive, over the worlds with a fault, m.
    pub worst_fault_deviation_m: Option<MedianInterval>,
    /// Crash-inclusive, over the worlds with a fault, s.
    pub recovery_s: Option<MedianInterval>,
    /// FDD only.
    pub detection: Option<CellRate>,
    /// FDD only.
    pub isolation: Option<CellRate>,
    /// FDD only: over the detected detectable faults, s.
    pub detection_delay_s: Option<MedianInterval>,
    /// FDD only: per world, false alarms over its simulated time.
    pub false_alarms_per_h: Option<MeanEstimate>,
}

impl MethodCell {
    /// True when the cell holds one distinct world: one flight, no interval.
    pub fn single_world(&self) -> bool {
        self.flights == 1
    }
}

/// A method against the reference on the same distinct worlds: `method − reference`.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct PairedCell {
    /// World profile.
    pub profile: String,
    /// The paper scenario.
    pub scenario: String,
    /// The method.
    pub method: Method,
    /// The reference it is compared with.
    pub reference: Method,
    /// Distinct worlds both flew with the same world digest.
    pub worlds: u64,
    /// Flights both flew whose world digests differ (not paired; 0 unless something is wrong).
    pub unpaired_worlds: u64,
    /// Distinct worlds both survived: the differences are over these.
    pub both_survived: u64,
    /// Distinct worlds only the method survived.
    pub only_method_survived: u64,
    /// Distinct worlds only the reference survived.
    pub only_reference_survived: u64,
    /// Exact McNemar p-value of the two counts above.
    pub survival_mcnemar_p: f64,
    /// Median difference of the max error (bootstrap interval), m.
    pub max_error_diff_m: Option<MedianInterval>,
    /// Median difference of the worst fault deviation (bootstrap interval), m.
    pub worst_fault_deviation_diff_m: Option<MedianInterval>,
    /// Median difference of the recovery time (bootstrap interval), s.
    pub recovery_diff_s: Option<MedianInterval>,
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
        label: "worst fault deviation, median with crashes (less)",
        better: Better::Less,
        value: |c| Estimate::of_median(&c.worst_fault_deviation_m),
    },
    Criterion {
        key: "recovery",
        label: "recovery time, median with crashes (less)",
        better: Better::Less,
        value: |c| Estimate::of_median(&c.recovery_s),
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
    /// The value is of one distinct world (no interval, so no statistical support).
    pub single_world: bool,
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

/// The flights of distinct worlds, in flight order: of the flights of one method with the same
/// `trajectory_digest` (every frame's state equal: the same world flown again to the same
/// result), the first only. The trajectory, not the `world_digest`, decides: an ideal-world
/// flight draws values its world never uses (the direction of a wind of 0 m/s, gusts of zero
/// amplitude), so its `world_digest` differs from flight to flight while the flights are one.
pub fn distinct_worlds<'a>(flights: &[&'a FlightRow]) -> Vec<&'a FlightRow> {
    let mut sorted: Vec<&'a FlightRow> = flights.to_vec();
    sorted.sort_by_key(|f| f.flight);
    let mut seen: BTreeSet<&'a str> = BTreeSet::new();
    sorted
        .into_iter()
        .filter(|f| seen.insert(f.trajectory_digest.as_str()))
        .collect()
}

/// True when a fault of `f` counts: one struck, or the flight crashed with faults to come (a
/// crash before the fault is still a crash of a flight with a fault).
fn has_fault(f: &FlightRow) -> bool {
    f.worst_fault_deviation_m.is_some() || (f.crashed && f.faults > 0)
}

/// A flight's crash-inclusive worst fault deviation: +∞ when it crashed, `None` without a
/// fault ([`has_fault`]).
fn deviation_of(f: &FlightRow) -> Option<f64> {
    if !has_fault(f) {
        None
    } else if f.crashed {
        Some(f64::INFINITY)
    } else {
        f.worst_fault_deviation_m
    }
}

/// A flight's crash-inclusive recovery: +∞ (never recovered) when it crashed, else
/// [`recovery_of`]; `None` without a fault.
fn crash_recovery_of(f: &FlightRow, faults: &[&FaultRow]) -> Option<f64> {
    if !has_fault(f) {
        None
    } else if f.crashed {
        Some(f64::INFINITY)
    } else {
        recovery_of(f, faults)
    }
}

/// A flight's crash-inclusive max error: +∞ when it crashed.
fn max_error_of(f: &FlightRow) -> f64 {
    if f.crashed {
        f64::INFINITY
    } else {
        f.max_error_m
    }
}

/// The cell of one (profile, campaign scenario, method) from its rows, over their distinct
/// worlds.
pub fn method_cell(
    profile: &str,
    campaign_scenario: &str,
    method: Method,
    flights: &[&FlightRow],
    faults: &[&FaultRow],
) -> MethodCell {
    let worlds = distinct_worlds(flights);
    let kept: BTreeSet<u64> = worlds.iter().map(|f| f.flight).collect();
    let faults: Vec<&FaultRow> = faults
        .iter()
        .copied()
        .filter(|r| kept.contains(&r.flight))
        .collect();
    let base = stats::cell(campaign_scenario, method, &worlds, &faults);
    let faults_of = |f: &FlightRow| -> Vec<&FaultRow> {
        faults
            .iter()
            .copied()
            .filter(|r| r.flight == f.flight)
            .collect()
    };
    let single = worlds.len() == 1;
    let median = |v: Vec<f64>| MedianInterval::of(&v, !single);
    let rate = |r: Option<Rate>| CellRate::of(r, single);
    let fdd = method.has_fdd();
    MethodCell {
        profile: profile.to_string(),
        scenario: paper_scenario(campaign_scenario, profile),
        campaign_scenario: campaign_scenario.to_string(),
        method,
        flights: base.flights,
        flights_flown: flights.len() as u64,
        crashed: base.crashed,
        survival: rate(base.survival),
        kept_track: rate(base.kept_track),
        max_error_m: median(worlds.iter().map(|f| max_error_of(f)).collect()),
        worst_fault_deviation_m: median(worlds.iter().filter_map(|f| deviation_of(f)).collect()),
        recovery_s: median(
            worlds
                .iter()
                .filter_map(|f| crash_recovery_of(f, &faults_of(f)))
                .collect(),
        ),
        detection: rate(base.detection),
        isolation: rate(base.isolation),
        detection_delay_s: fdd
            .then(|| {
                median(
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
                let v: Vec<f64> = worlds
                    .iter()
                    .filter(|f| hours(f) > 0.0)
                    .map(|f| f64::from(f.false_alarms) / hours(f))
                    .collect();
                MeanEstimate::of(&v, !single)
            })
            .flatten(),
    }
}

/// `method − reference` on the same distinct worlds (see the module doc).
pub fn paired_cell(
    profile: &str,
    scenario: &str,
    (method, a, a_faults): (Method, &[&FlightRow], &[&FaultRow]),
    (reference, b, b_faults): (Method, &[&FlightRow], &[&FaultRow]),
) -> PairedCell {
    let by_flight: BTreeMap<u64, &FlightRow> = b.iter().map(|r| (r.flight, *r)).collect();
    let mut a_sorted: Vec<&FlightRow> = a.to_vec();
    a_sorted.sort_by_key(|r| r.flight);
    fn faults_of<'a>(rows: &[&'a FaultRow], k: u64) -> Vec<&'a FaultRow> {
        rows.iter().copied().filter(|r| r.flight == k).collect()
    }
    let mut seen: BTreeSet<(&str, &str)> = BTreeSet::new();
    let (mut worlds, mut unpaired, mut both) = (0, 0, 0);
    let (mut only_method, mut only_reference) = (0, 0);
    let (mut max_error, mut deviation, mut recovery) = (Vec::new(), Vec::new(), Vec::new());
    for ra in a_sorted {
        let Some(rb) = by_flight.get(&ra.flight) else {
            continue;
        };
        if ra.world_digest != rb.world_digest {
            unpaired += 1;
            continue;
        }
        let key = (ra.trajectory_digest.as_str(), rb.trajectory_digest.as_str());
        if !seen.insert(key) {
            continue;
        }
        worlds += 1;
        match (ra.crashed, rb.crashed) {
            (false, true) => only_method += 1,
            (true, false) => only_reference += 1,
            (true, true) => {}
            (false, false) => {
                both += 1;
                max_error.push(ra.max_error_m - rb.max_error_m);
                if let (Some(x), Some(y)) = (ra.worst_fault_deviation_m, rb.worst_fault_deviation_m)
                {
                    deviation.push(x - y);
                }
                let ka = recovery_of(ra, &faults_of(a_faults, ra.flight));
                let kb = recovery_of(rb, &faults_of(b_faults, rb.flight));
                if let (Some(x), Some(y)) = (ka, kb) {
                    recovery.push(x - y);
                }
            }
        }
    }
    let intervals = worlds > 1;
    PairedCell {
        profile: profile.to_string(),
        scenario: paper_scenario(scenario, profile),
        method,
        reference,
        worlds,
        unpaired_worlds: unpaired,
        both_survived: both,
        only_method_survived: only_method,
        only_reference_survived: only_reference,
        survival_mcnemar_p: stats::mcnemar_exact_p(only_method, only_reference),
        max_error_diff_m: MedianInterval::of(&max_error, intervals),
        worst_fault_deviation_diff_m: MedianInterval::of(&deviation, intervals),
        recovery_diff_s: MedianInterval::of(&recovery, intervals),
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
            let present = values
                .iter()
                .flatten()
                .map(|e| e.value)
                .filter(|v| v.is_finite());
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
                    Some(e) if !e.value.is_finite() => 1,
                    Some(_) if (best - worst).abs() <= 1e-12 * best.abs().max(1e-300) => 3,
                    Some(e) => (1.0 + 2.0 * (e.value - worst) / (best - worst)).round() as u32,
                })
                .collect();
            (0..cells.len())
                .map(|i| CriterionScore {
                    criterion: criterion.key,
                    value: values[i],
                    points: points[i],
                    single_world: cells[i].single_world() && values[i].is_some(),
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

fn rate(r: &Option<CellRate>) -> String {
    r.map_or("—".to_string(), |r| match r.ci95 {
        Some([lo, hi]) => format!(
            "{:.1} % [{:.1}, {:.1}]",
            100.0 * r.rate,
            100.0 * lo,
            100.0 * hi
        ),
        None => format!("{:.1} % (1 world)", 100.0 * r.rate),
    })
}

/// A value that may be +∞ (crashed), with `scale`.
fn num(x: f64, scale: f64) -> String {
    if x.is_infinite() && x > 0.0 {
        "∞".to_string()
    } else {
        sig(x * scale)
    }
}

/// `median [95 % CI]`, with `; p90 x` when `p90`; the value alone, marked `(1 world)` or
/// `(n = 1)`, without an interval.
fn median(m: &Option<MedianInterval>, scale: f64, p90: bool) -> String {
    let Some(m) = m else {
        return "—".to_string();
    };
    let tail = if p90 && m.n > 1 {
        format!("; p90 {}", num(m.p90, scale))
    } else {
        String::new()
    };
    match m.ci95 {
        Some([lo, hi]) => format!(
            "{} [{}, {}]{tail}",
            num(m.median, scale),
            num(lo, scale),
            num(hi, scale)
        ),
        None if m.n == 1 => format!("{} (n = 1)", num(m.median, scale)),
        None => format!("{} (1 world)", num(m.median, scale)),
    }
}

fn mean(m: &Option<MeanEstimate>, scale: f64) -> String {
    match m {
        None => "—".to_string(),
        Some(m) => match m.ci95 {
            Some([lo, hi]) => format!(
                "{} [{}, {}]",
                sig(m.mean * scale),
                sig(lo * scale),
                sig(hi * scale)
            ),
            None => format!("{} (1 world)", sig(m.mean * scale)),
        },
    }
}

/// The flights column: the distinct worlds, and the rows flown when more.
fn worlds(cell: &MethodCell) -> String {
    let n = if cell.flights == 1 {
        "1 world".to_string()
    } else {
        cell.flights.to_string()
    };
    if cell.flights_flown > cell.flights {
        format!("{n} ({} flown)", cell.flights_flown)
    } else {
        n
    }
}

/// The method table: every scenario, every method, the profiles on adjacent rows.
pub fn campaign_method_table(c: &CampaignComparison, scenarios: &[String]) -> String {
    let mut t = String::new();
    let _ = writeln!(
        t,
        "| scenario | method | profile | distinct worlds | survived (95 % CI) | kept track, ≤ {TRACK_BOUND_M} m | max error, crash = ∞ (m) | worst fault deviation, crash = ∞ (m) | recovery, crash = ∞ (s) | detected | isolated correctly | detection delay, median (ms) | false alarms per hour, mean |"
    );
    let _ = writeln!(t, "|---|---|---|---|---|---|---|---|---|---|---|---|---|");
    for cell in c.cells.iter().filter(|x| scenarios.contains(&x.scenario)) {
        let _ = writeln!(
            t,
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} | {} |",
            cell.scenario,
            cell.method,
            cell.profile,
            worlds(cell),
            rate(&cell.survival),
            rate(&cell.kept_track),
            median(&cell.max_error_m, 1.0, true),
            median(&cell.worst_fault_deviation_m, 1.0, true),
            median(&cell.recovery_s, 1.0, true),
            rate(&cell.detection),
            rate(&cell.isolation),
            median(&cell.detection_delay_s, 1000.0, false),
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
        "| scenario | method − {r} | profile | paired distinct worlds | both survived | only the method / only {r} survived (McNemar p) | median Δ max error, both survived (m) | median Δ worst fault deviation (m) | median Δ recovery (s) |"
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
            median(&p.max_error_diff_m, 1.0, false),
            median(&p.worst_fault_deviation_diff_m, 1.0, false),
            median(&p.recovery_diff_s, 1.0, false),
        );
    }
    t
}

fn points_cell(s: &CriterionScore) -> String {
    if s.single_world {
        format!("{} (1 world)", s.points)
    } else if s.ties_with.is_empty() {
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
        "Rule (in `{CAMPAIGN_RULE_SOURCE}`): every statistic counts each distinct world once (a method's flights with equal trajectories are one flight; a scenario of one distinct world is one flight, shown without interval and scored \"1 world\"), and a crashed flight counts as the worst value (+∞ deviation, error and recovery, shown ∞), so deviation and recovery are scored on the crash-inclusive median with a 95 % percentile bootstrap interval (2000 resamples, fixed seed). On each criterion 3 is the best method, 1 the worst or an infinite median, 2 the middle third, 0 no value (no FDD: the total without the FDD criteria leaves detection, isolation and false alarms out); \"tie: m\" means the 95 % interval overlaps that of m although m scored differently: that rank is not statistically supported. Paired differences are medians of method − {} on the same distinct worlds (equal `world_digest`), over the worlds both survived.\n",
        c.reference
    )
}

/// Every table: the method table, the paired differences, Table III per scenario.
pub fn campaign_markdown(c: &CampaignComparison) -> String {
    let mut md = format!(
        "### Every method, every scenario, over the distinct campaign worlds (rate or median [95 % CI]; p90)\n\n{}\n### Paired differences against {} on the same worlds\n\n{}\n",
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
            // Every flight its own trajectory unless a test says otherwise.
            trajectory_digest: format!("{profile}-{method}-w{k}-{dev}-{crashed}"),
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

    /// A crashed flight counts as the worst value (+∞) in the medians and is in survival;
    /// scores follow the medians, and a difference whose intervals overlap is flagged as a tie.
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
        // Sorted 1, 2, 3, +∞: the type-7 median is 2.5, the crash included.
        assert_eq!((d.n, d.crashed, d.median), (4, 1, 2.5));
        assert_eq!(d.p90, f64::INFINITY);
        let [lo, hi] = d.ci95.unwrap();
        assert!(lo >= 1.0 && hi == f64::INFINITY, "{d:?}");
        let score = |m: Method, key: &str| -> CriterionScore {
            c.score("ideal", "total-loss", m)
                .unwrap()
                .criteria
                .iter()
                .find(|s| s.criterion == key)
                .unwrap()
                .clone()
        };
        // Deviation: hybrid best (median 0.0115, 3); sta worst (2.6, 1); pid 2.5 → 1.08 → 1.
        assert_eq!(score(Method::Hybrid, "deviation").points, 3);
        assert_eq!(score(Method::Sta, "deviation").points, 1);
        assert_eq!(score(Method::Pid, "deviation").points, 1);
        // pid's bootstrap interval starts at its smallest value (1), far above hybrid's: the
        // 3 against 1 is supported; pid and sta overlap but score alike.
        assert!(score(Method::Hybrid, "deviation").ties_with.is_empty());
        assert!(score(Method::Sta, "deviation").ties_with.is_empty());
        assert!(!score(Method::Hybrid, "deviation").single_world);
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
        assert!((d.median + 0.1).abs() < 1e-12, "{d:?}");
        assert_eq!(p.recovery_diff_s.unwrap().median, 0.0);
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
        // Every world crashed: the crash-inclusive median is +∞, the worst there is.
        assert_eq!(
            crashed.worst_fault_deviation_m.unwrap().median,
            f64::INFINITY
        );
        let s = c.score("realistic", "total-loss", Method::Hybrid).unwrap();
        assert_eq!(
            s.criteria[2].points, 1,
            "all crashed: the worst deviation score"
        );
        let md = campaign_headline_markdown(&c);
        assert!(
            md.contains(
                "| worst fault deviation, median with crashes (less) | realistic | 3 | 1 |"
            ),
            "{md}"
        );
    }

    /// The same world flown again to the same result counts once: an ideal campaign that
    /// draws one world five times is one flight, with no interval, scored "1 world"; two
    /// distinct worlds of five flights are two.
    #[test]
    fn identical_worlds_count_once_and_one_world_has_no_interval() {
        let mut rows = Rows::default();
        for k in 0..5 {
            let mut a = flight("ideal", Method::Sta, k, 0.2, false);
            // As in a real ideal campaign: every flight's world digest differs (draws its
            // world never uses), its trajectory does not.
            a.world_digest = format!("ideal-w{k}");
            a.trajectory_digest = "same".into();
            rows.flights.push(a);
            let mut b = flight("ideal", Method::Pid, k, 0.3 + 0.1 * (k % 2) as f64, false);
            b.world_digest = format!("ideal-w{k}");
            b.trajectory_digest = format!("t{}", k % 2);
            rows.flights.push(b);
        }
        let c = compare_campaigns(&rows, Method::Sta);
        let sta = c.cell("ideal", "total-loss", Method::Sta).unwrap();
        assert_eq!((sta.flights, sta.flights_flown), (1, 5));
        assert!(sta.single_world());
        assert!(sta.survival.unwrap().ci95.is_none());
        assert!(sta.max_error_m.unwrap().ci95.is_none());
        let pid = c.cell("ideal", "total-loss", Method::Pid).unwrap();
        assert_eq!((pid.flights, pid.flights_flown), (2, 5));
        assert!(pid.survival.unwrap().ci95.is_some());
        let score = c.score("ideal", "total-loss", Method::Sta).unwrap();
        let survival = score
            .criteria
            .iter()
            .find(|s| s.criterion == "survival")
            .unwrap();
        assert!(survival.single_world && survival.ties_with.is_empty());
        // Paired: the five flight indices hold two distinct (pid, sta) pairs of trajectories.
        let paired = c
            .paired
            .iter()
            .find(|p| p.profile == "ideal" && p.method == Method::Pid)
            .unwrap();
        assert_eq!((paired.worlds, paired.unpaired_worlds), (2, 0));
    }
}
