//! The statistics of a campaign, as pure functions of its rows: proportions with their Wilson
//! interval ([`wilson_interval`]), quantiles ([`quantile`], R's type 7), the isolation
//! confusion matrix ([`Confusion`]), paired differences between two methods flying the same
//! worlds ([`paired`]: mean and Student-t interval of the per-world difference, the exact
//! McNemar test on survival), and all of them per scenario × method ([`statistics`]).
//!
//! Every sum runs over the rows in the campaign's canonical order, so a campaign and the merge
//! of its shards compute bit-identical statistics.

use std::collections::BTreeMap;

use octo_model::FRAME_PERIOD_S;
use serde::{Deserialize, Serialize};
use shared_types::scenario::Method;

use super::rows::{FaultRow, FlightRow};

/// The normal quantile of a two-sided 95 % interval.
pub const Z_95: f64 = 1.959_963_984_540_054;

/// The quantiles a campaign reports.
pub const P50: f64 = 0.5;
/// See [`P50`].
pub const P95: f64 = 0.95;

/// A proportion with its 95 % Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Rate {
    pub successes: u64,
    pub n: u64,
    /// `successes / n`.
    pub rate: f64,
    /// Wilson score interval at 95 %, [low, high].
    pub ci95: [f64; 2],
}

impl Rate {
    /// `successes` out of `n`; `None` when `n` is 0 (no trial, no rate).
    pub fn of(successes: u64, n: u64) -> Option<Self> {
        let (low, high) = wilson_interval(successes, n, Z_95)?;
        Some(Self {
            successes,
            n,
            rate: successes as f64 / n as f64,
            ci95: [low, high],
        })
    }
}

/// The Wilson score interval of a binomial proportion: `successes` out of `n` trials, at the
/// normal quantile `z` (1.96 for 95 %). Unlike the normal ("Wald") interval it stays inside
/// [0, 1] and does not collapse to a point at 0 % or 100 %:
///
/// centre = (p̂ + z²/2n) / (1 + z²/n), half-width = z/(1 + z²/n) · √(p̂(1 − p̂)/n + z²/4n²).
///
/// `None` when `n` is 0 or `successes > n`.
pub fn wilson_interval(successes: u64, n: u64, z: f64) -> Option<(f64, f64)> {
    if n == 0 || successes > n {
        return None;
    }
    let n_f = n as f64;
    let p = successes as f64 / n_f;
    let z2 = z * z;
    let denominator = 1.0 + z2 / n_f;
    let centre = (p + z2 / (2.0 * n_f)) / denominator;
    let half = z / denominator * (p * (1.0 - p) / n_f + z2 / (4.0 * n_f * n_f)).sqrt();
    // Exact at the ends (rounding would otherwise leave 1e-17 instead of 0).
    let low = if successes == 0 { 0.0 } else { centre - half };
    let high = if successes == n { 1.0 } else { centre + half };
    Some((low.max(0.0), high.min(1.0)))
}

/// The `p`-quantile (0 ≤ p ≤ 1) of `sorted` (ascending, no NaN), by linear interpolation
/// between order statistics — Hyndman & Fan's type 7, the default of R and NumPy: with
/// h = (n − 1)·p, q = x₍⌊h⌋₎ + (h − ⌊h⌋)·(x₍⌊h⌋+1₎ − x₍⌊h⌋₎) (0-based). So p = 0 is the
/// minimum, p = 1 the maximum, and the median of an even count is the mean of the middle two.
/// `None` for an empty slice or a `p` outside [0, 1].
pub fn quantile(sorted: &[f64], p: f64) -> Option<f64> {
    if sorted.is_empty() || !(0.0..=1.0).contains(&p) {
        return None;
    }
    let h = (sorted.len() - 1) as f64 * p;
    let lo = h.floor() as usize;
    let hi = (lo + 1).min(sorted.len() - 1);
    let frac = h - lo as f64;
    // Exact on an order statistic or between equal ones, and +∞ between a value and +∞
    // (a crashed flight counted as the worst value): the same result for finite samples,
    // never a NaN from 0·∞ or ∞ − ∞.
    if frac == 0.0 || sorted[lo] == sorted[hi] {
        return Some(sorted[lo]);
    }
    if sorted[hi].is_infinite() {
        return Some(sorted[hi]);
    }
    Some(sorted[lo] + frac * (sorted[hi] - sorted[lo]))
}

/// Resamples drawn by [`bootstrap_ci95`].
pub const BOOTSTRAP_RESAMPLES: usize = 2000;

/// Seed of the ChaCha8 generator of [`bootstrap_ci95`]: the same sample always gives the same
/// interval.
pub const BOOTSTRAP_SEED: u64 = 0x6f63_746f_0b00_7357;

/// The median of `values` (type 7, as [`quantile`]; +∞ allowed), reordering them. `None`
/// when empty or when a value is NaN.
pub fn median_in_place(values: &mut [f64]) -> Option<f64> {
    let n = values.len();
    if n == 0 || values.iter().any(|x| x.is_nan()) {
        return None;
    }
    let k = n / 2;
    let (left, upper, _) = values.select_nth_unstable_by(k, f64::total_cmp);
    let upper = *upper;
    if n % 2 == 1 {
        return Some(upper);
    }
    let lower = left.iter().copied().max_by(f64::total_cmp)?;
    Some(if lower == upper || upper.is_infinite() {
        upper
    } else {
        0.5 * (lower + upper)
    })
}

/// The mean of `values` (in the order given), reordering nothing; `None` when empty.
pub fn mean_of(values: &mut [f64]) -> Option<f64> {
    (!values.is_empty()).then(|| values.iter().sum::<f64>() / values.len() as f64)
}

/// The 95 % percentile bootstrap interval of `statistic` over `values`: [`BOOTSTRAP_RESAMPLES`]
/// resamples of `values` with replacement, drawn by a ChaCha8 generator seeded with
/// [`BOOTSTRAP_SEED`] (so deterministic: the same input gives the same interval), the 2.5 %
/// and 97.5 % quantiles ([`quantile`]) of the statistic over the resamples. For the median or
/// the mean the interval lies within [min, max] of `values`: never negative for a
/// non-negative quantity. `None` for fewer than two values, a NaN value, or a statistic that
/// returned `None`.
pub fn bootstrap_ci95(
    values: &[f64],
    statistic: fn(&mut [f64]) -> Option<f64>,
) -> Option<[f64; 2]> {
    use rand::{Rng as _, SeedableRng as _};
    let n = values.len();
    if n < 2 || values.iter().any(|x| x.is_nan()) {
        return None;
    }
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(BOOTSTRAP_SEED);
    let mut sample = vec![0.0; n];
    let mut stats = Vec::with_capacity(BOOTSTRAP_RESAMPLES);
    for _ in 0..BOOTSTRAP_RESAMPLES {
        for s in &mut sample {
            // n ≤ a few thousand: the modulo bias (< n/2⁶⁴) is nil.
            *s = values[(rng.next_u64() % n as u64) as usize];
        }
        stats.push(statistic(&mut sample)?);
    }
    stats.sort_by(f64::total_cmp);
    Some([quantile(&stats, 0.025)?, quantile(&stats, 0.975)?])
}

/// The median, 95th percentile and maximum of a sample ([`quantile`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Quantiles {
    /// Sample size.
    pub n: u64,
    pub p50: f64,
    pub p95: f64,
    pub max: f64,
}

impl Quantiles {
    /// Of `values` (any order; NaNs are dropped); `None` when none is left.
    pub fn of(values: impl IntoIterator<Item = f64>) -> Option<Self> {
        let mut v: Vec<f64> = values.into_iter().filter(|x| !x.is_nan()).collect();
        v.sort_by(f64::total_cmp);
        Some(Self {
            n: v.len() as u64,
            p50: quantile(&v, P50)?,
            p95: quantile(&v, P95)?,
            max: quantile(&v, 1.0)?,
        })
    }
}

/// Columns of the isolation confusion matrix: the declared motor 1..=8, then "none".
pub const CONFUSION_COLUMNS: [&str; 9] = ["1", "2", "3", "4", "5", "6", "7", "8", "none"];

/// The isolation confusion matrix over detectable faults: `counts[true motor − 1][declared]`,
/// the declared column being the isolated motor − 1, or 8 ("none") when the FDD isolated no
/// motor for the fault.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
pub struct Confusion {
    pub counts: [[u64; 9]; 8],
}

impl Confusion {
    /// Counts one fault of `motor` (1..=8; others are ignored) for which the FDD isolated
    /// `isolated` (a motor outside 1..=8 counts as none).
    pub fn add(&mut self, motor: u8, isolated: Option<u8>) {
        let Some(row) = motor.checked_sub(1).filter(|r| *r < 8) else {
            return;
        };
        let col = isolated
            .and_then(|m| m.checked_sub(1))
            .filter(|c| *c < 8)
            .map_or(8, usize::from);
        self.counts[usize::from(row)][col] += 1;
    }

    /// Faults counted.
    pub fn total(&self) -> u64 {
        self.counts.iter().flatten().sum()
    }

    /// Faults isolated as their own motor (the diagonal).
    pub fn correct(&self) -> u64 {
        (0..8).map(|i| self.counts[i][i]).sum()
    }
}

/// The mean of paired differences with its 95 % Student-t interval.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct MeanInterval {
    /// Pairs.
    pub n: u64,
    pub mean: f64,
    /// Sample standard deviation (n − 1 in the denominator); 0 for one pair.
    pub sd: f64,
    /// mean ± t₀.₉₇₅,ₙ₋₁ · sd/√n; `None` for fewer than two pairs.
    pub ci95: Option<[f64; 2]>,
}

impl MeanInterval {
    /// Of `d` (in the order given; the sums run in that order). `None` when empty.
    pub fn of(d: &[f64]) -> Option<Self> {
        if d.is_empty() {
            return None;
        }
        let n = d.len() as f64;
        let mean = d.iter().sum::<f64>() / n;
        let sd = if d.len() > 1 {
            (d.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0)).sqrt()
        } else {
            0.0
        };
        let ci95 = (d.len() > 1).then(|| {
            let half = student_t_quantile(0.975, n - 1.0) * sd / n.sqrt();
            [mean - half, mean + half]
        });
        Some(Self {
            n: d.len() as u64,
            mean,
            sd,
            ci95,
        })
    }
}

/// ln Γ(x), x > 0 (Lanczos, g = 7, 9 terms: about 15 significant digits).
fn ln_gamma(x: f64) -> f64 {
    const G: [f64; 9] = [
        0.999_999_999_999_809_9,
        676.520_368_121_885_1,
        -1_259.139_216_722_402_8,
        771.323_428_777_653_1,
        -176.615_029_162_140_6,
        12.507_343_278_686_905,
        -0.138_571_095_265_720_12,
        9.984_369_578_019_572e-6,
        1.505_632_735_149_311_6e-7,
    ];
    if x < 0.5 {
        // Reflection: Γ(x)Γ(1 − x) = π / sin(πx).
        let pi = std::f64::consts::PI;
        return (pi / (pi * x).sin()).ln() - ln_gamma(1.0 - x);
    }
    let x = x - 1.0;
    let t = x + 7.5;
    let series = G[1..]
        .iter()
        .enumerate()
        .fold(G[0], |acc, (i, g)| acc + g / (x + i as f64 + 1.0));
    0.5 * (2.0 * std::f64::consts::PI).ln() + (x + 0.5) * t.ln() - t + series.ln()
}

/// The regularised incomplete beta function I_x(a, b) (continued fraction, modified Lentz).
fn incomplete_beta(x: f64, a: f64, b: f64) -> f64 {
    if x <= 0.0 {
        return 0.0;
    }
    if x >= 1.0 {
        return 1.0;
    }
    let front =
        (ln_gamma(a + b) - ln_gamma(a) - ln_gamma(b) + a * x.ln() + b * (1.0 - x).ln()).exp();
    // The fraction converges fast for x < (a + 1)/(a + b + 2); use the symmetry otherwise.
    if x > (a + 1.0) / (a + b + 2.0) {
        return 1.0 - incomplete_beta(1.0 - x, b, a);
    }
    const TINY: f64 = 1e-300;
    let (mut c, mut d) = (1.0, 1.0 - (a + b) * x / (a + 1.0));
    if d.abs() < TINY {
        d = TINY;
    }
    d = 1.0 / d;
    let mut f = d;
    for m in 1..300 {
        let m = f64::from(m);
        for numerator in [
            m * (b - m) * x / ((a + 2.0 * m - 1.0) * (a + 2.0 * m)),
            -(a + m) * (a + b + m) * x / ((a + 2.0 * m) * (a + 2.0 * m + 1.0)),
        ] {
            d = 1.0 + numerator * d;
            if d.abs() < TINY {
                d = TINY;
            }
            c = 1.0 + numerator / c;
            if c.abs() < TINY {
                c = TINY;
            }
            d = 1.0 / d;
            f *= c * d;
        }
        if (c * d - 1.0).abs() < 1e-15 {
            break;
        }
    }
    front * f / a
}

/// The CDF of Student's t distribution with `df` degrees of freedom at `t`.
pub fn student_t_cdf(t: f64, df: f64) -> f64 {
    let tail = 0.5 * incomplete_beta(df / (df + t * t), df / 2.0, 0.5);
    if t >= 0.0 { 1.0 - tail } else { tail }
}

/// The `p`-quantile of Student's t distribution with `df` degrees of freedom (bisection on
/// [`student_t_cdf`] to 1e-12). E.g. 12.706 for (0.975, 1), 2.228 for (0.975, 10).
pub fn student_t_quantile(p: f64, df: f64) -> f64 {
    if p == 0.5 {
        return 0.0;
    }
    if p < 0.5 {
        return -student_t_quantile(1.0 - p, df);
    }
    let (mut lo, mut hi) = (0.0_f64, 1.0_f64);
    while student_t_cdf(hi, df) < p && hi < 1e12 {
        hi *= 2.0;
    }
    while hi - lo > 1e-12 * hi.max(1.0) {
        let mid = 0.5 * (lo + hi);
        if student_t_cdf(mid, df) < p {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    0.5 * (lo + hi)
}

/// The two-sided exact McNemar test of `b` against `c` discordant pairs: the probability, with
/// both kinds equally likely, of a split at least as uneven — 2 · P(X ≤ min(b, c)),
/// X ~ Binomial(b + c, ½), capped at 1. 1 when there is no discordant pair.
pub fn mcnemar_exact_p(b: u64, c: u64) -> f64 {
    let n = b + c;
    if n == 0 {
        return 1.0;
    }
    let n_f = n as f64;
    // P(X = i) by the recursion P(i + 1) = P(i)·(n − i)/(i + 1), from P(0) = 2⁻ⁿ — exact
    // powers of two while 2⁻ⁿ is a normal float, in logarithms beyond.
    let direct = n <= 1000;
    let mut term = if direct {
        0.5_f64.powi(n as i32)
    } else {
        -n_f * std::f64::consts::LN_2
    };
    let mut tail = 0.0;
    for i in 0..=b.min(c) {
        tail += if direct { term } else { term.exp() };
        let ratio = (n - i) as f64 / (i + 1) as f64;
        if direct {
            term *= ratio;
        } else {
            term += ratio.ln();
        }
    }
    (2.0 * tail).min(1.0)
}

/// One scenario flown by one method, over every flight of the campaign.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct CellStats {
    pub scenario: String,
    pub method: Method,
    /// Flights flown.
    pub flights: u64,
    pub crashed: u64,
    /// Flights that did not crash.
    pub survival: Option<Rate>,
    /// Flights that did not crash and kept their tracking error within [`TRACK_BOUND_M`]
    /// after the settle time: a vehicle that flies away without tilting over or touching
    /// the ground survives but has lost the reference.
    #[serde(default)]
    pub kept_track: Option<Rate>,
    /// Faults to detect over every flight: they take thrust away and struck before the
    /// flight ended ([`FaultRow::to_detect`]).
    pub detectable_faults: u64,
    /// Methods with FDD only: detectable faults detected (`detected_s` set).
    pub detection: Option<Rate>,
    /// Methods with FDD only: detectable faults isolated as their own motor.
    pub isolation: Option<Rate>,
    /// Methods with FDD only: detection delay of the detected detectable faults, s.
    pub detection_delay_s: Option<Quantiles>,
    /// FDD detections with no fault active, summed over the flights.
    pub false_alarms: u64,
    /// Time simulated (crashed flights end at the crash), h.
    pub simulated_h: f64,
    /// Methods with FDD only: `false_alarms / simulated_h`.
    pub false_alarms_per_h: Option<f64>,
    /// Each surviving flight's largest tracking error after the settle time, m (a crash
    /// truncates a flight's errors, so crashed flights are left out: see `survival`).
    pub max_error_m: Option<Quantiles>,
    /// Each surviving flight's worst deviation after a fault that struck, m.
    pub worst_fault_deviation_m: Option<Quantiles>,
    /// Methods with FDD only: true motor × declared motor over the detectable faults.
    pub confusion: Option<Confusion>,
}

/// Two methods on the same worlds of one scenario: `a − b`, world by world.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct PairedStats {
    pub scenario: String,
    pub a: Method,
    pub b: Method,
    /// Worlds both flew (with the same world digest).
    pub worlds: u64,
    /// Worlds both flew whose digests differ (not paired; 0 unless something is wrong).
    pub unpaired_worlds: u64,
    /// Paired worlds where both survived: the max-error comparison is over these.
    pub both_survived: u64,
    /// Mean and 95 % t-interval of max_error_m(a) − max_error_m(b) over the worlds both
    /// survived, m.
    pub max_error_diff_m: Option<MeanInterval>,
    /// Worlds both survived where a's max error is below b's, above it, equal.
    pub a_lower: u64,
    pub b_lower: u64,
    pub ties: u64,
    /// Worlds where a survived and b crashed, and the other way round.
    pub only_a_survived: u64,
    pub only_b_survived: u64,
    /// Exact McNemar p-value of `only_a_survived` against `only_b_survived`.
    pub survival_mcnemar_p: f64,
}

/// Everything a campaign measured, per scenario × method and per pair of methods.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Statistics {
    /// Scenario by scenario (campaign order), method by method (campaign order).
    pub cells: Vec<CellStats>,
    /// Scenario by scenario, each pair of methods (a before b in campaign order).
    pub paired: Vec<PairedStats>,
}

/// The tracking error a flight must stay within to count as `kept_track`, m: 1 m, twenty
/// times the realistic profile's position noise σ, well beyond what a tracking method that
/// works needs (the ideal world's errors are millimetres).
pub const TRACK_BOUND_M: f64 = 1.0;

/// The statistics of one cell: `flights` are its flight rows (one scenario, one method) and
/// `faults` its fault rows.
pub fn cell(
    scenario: &str,
    method: Method,
    flights: &[&FlightRow],
    faults: &[&FaultRow],
) -> CellStats {
    let n = flights.len() as u64;
    let crashed = flights.iter().filter(|f| f.crashed).count() as u64;
    let detectable: Vec<&&FaultRow> = faults.iter().filter(|f| f.to_detect()).collect();
    let detected = detectable.iter().filter(|f| f.detected_s.is_some()).count() as u64;
    let isolated = detectable
        .iter()
        .filter(|f| f.isolated_motor == Some(f.motor))
        .count() as u64;
    let mut confusion = Confusion::default();
    for f in &detectable {
        confusion.add(f.motor, f.isolated_motor);
    }
    let false_alarms: u64 = flights.iter().map(|f| u64::from(f.false_alarms)).sum();
    let simulated_h = flights
        .iter()
        .map(|f| f.steps as f64 * FRAME_PERIOD_S)
        .sum::<f64>()
        / 3600.0;
    let fdd = method.has_fdd();
    let d = detectable.len() as u64;
    let survivors = || flights.iter().filter(|f| !f.crashed);
    CellStats {
        scenario: scenario.to_string(),
        method,
        flights: n,
        crashed,
        survival: Rate::of(n - crashed, n),
        kept_track: Rate::of(
            survivors()
                .filter(|f| f.max_error_m <= TRACK_BOUND_M)
                .count() as u64,
            n,
        ),
        detectable_faults: d,
        detection: fdd.then(|| Rate::of(detected, d)).flatten(),
        isolation: fdd.then(|| Rate::of(isolated, d)).flatten(),
        detection_delay_s: fdd
            .then(|| Quantiles::of(detectable.iter().filter_map(|f| f.detection_delay_s)))
            .flatten(),
        false_alarms,
        simulated_h,
        false_alarms_per_h: (fdd && simulated_h > 0.0).then(|| false_alarms as f64 / simulated_h),
        max_error_m: Quantiles::of(survivors().map(|f| f.max_error_m)),
        worst_fault_deviation_m: Quantiles::of(
            survivors().filter_map(|f| f.worst_fault_deviation_m),
        ),
        confusion: fdd.then_some(confusion),
    }
}

/// `a` against `b` on one scenario: `a` and `b` are the two methods' flight rows of it (any
/// order); worlds are matched by flight index, and paired only when their world digests agree.
/// Survival is compared over every paired world; the max error over the worlds both survived
/// (a crash truncates the errors).
pub fn paired(
    scenario: &str,
    (method_a, a): (Method, &[&FlightRow]),
    (method_b, b): (Method, &[&FlightRow]),
) -> PairedStats {
    let by_flight: BTreeMap<u64, &FlightRow> = b.iter().map(|r| (r.flight, *r)).collect();
    let mut a_sorted: Vec<&FlightRow> = a.to_vec();
    a_sorted.sort_by_key(|r| r.flight);
    let mut p = PairedStats {
        scenario: scenario.to_string(),
        a: method_a,
        b: method_b,
        worlds: 0,
        unpaired_worlds: 0,
        both_survived: 0,
        max_error_diff_m: None,
        a_lower: 0,
        b_lower: 0,
        ties: 0,
        only_a_survived: 0,
        only_b_survived: 0,
        survival_mcnemar_p: 1.0,
    };
    let mut diffs = Vec::new();
    for ra in a_sorted {
        let Some(rb) = by_flight.get(&ra.flight) else {
            continue;
        };
        if ra.world_digest != rb.world_digest {
            p.unpaired_worlds += 1;
            continue;
        }
        p.worlds += 1;
        match (ra.crashed, rb.crashed) {
            (false, true) => p.only_a_survived += 1,
            (true, false) => p.only_b_survived += 1,
            (true, true) => {}
            (false, false) => {
                p.both_survived += 1;
                diffs.push(ra.max_error_m - rb.max_error_m);
                match ra.max_error_m.total_cmp(&rb.max_error_m) {
                    std::cmp::Ordering::Less => p.a_lower += 1,
                    std::cmp::Ordering::Greater => p.b_lower += 1,
                    std::cmp::Ordering::Equal => p.ties += 1,
                }
            }
        }
    }
    p.max_error_diff_m = MeanInterval::of(&diffs);
    p.survival_mcnemar_p = mcnemar_exact_p(p.only_a_survived, p.only_b_survived);
    p
}

/// Every statistic of a campaign of `scenarios` × `methods` (campaign order) from its rows
/// (in canonical order).
pub fn statistics(
    scenarios: &[String],
    methods: &[Method],
    flights: &[FlightRow],
    faults: &[FaultRow],
) -> Statistics {
    let mut cells = Vec::new();
    let mut paired_stats = Vec::new();
    for s in scenarios {
        let rows_of = |m: Method| -> Vec<&FlightRow> {
            flights
                .iter()
                .filter(|r| &r.scenario == s && r.method == m)
                .collect()
        };
        for &m in methods {
            let f: Vec<&FaultRow> = faults
                .iter()
                .filter(|r| &r.scenario == s && r.method == m)
                .collect();
            cells.push(cell(s, m, &rows_of(m), &f));
        }
        for (i, &a) in methods.iter().enumerate() {
            for &b in &methods[i + 1..] {
                paired_stats.push(paired(s, (a, &rows_of(a)), (b, &rows_of(b))));
            }
        }
    }
    Statistics {
        cells,
        paired: paired_stats,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use shared_types::scenario::FailureMode;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    /// The Wilson interval matches published values (Newcombe 1998, Table I; and the usual
    /// 0/10, 10/10 and 5/10 cases), stays within [0, 1] and is exact at the ends.
    #[test]
    fn wilson_matches_published_values() {
        let (lo, hi) = wilson_interval(0, 10, 1.96).unwrap();
        assert_eq!(lo, 0.0);
        assert!(close(hi, 0.2775, 1e-4), "{hi}");
        let (lo, hi) = wilson_interval(10, 10, 1.96).unwrap();
        assert!(close(lo, 0.7225, 1e-4), "{lo}");
        assert_eq!(hi, 1.0);
        let (lo, hi) = wilson_interval(5, 10, 1.96).unwrap();
        assert!(
            close(lo, 0.2366, 1e-4) && close(hi, 0.7634, 1e-4),
            "{lo} {hi}"
        );
        // Newcombe's example: 81/263 → 0.2553, 0.3662.
        let (lo, hi) = wilson_interval(81, 263, 1.96).unwrap();
        assert!(
            close(lo, 0.2553, 1e-4) && close(hi, 0.3662, 1e-4),
            "{lo} {hi}"
        );
        // 15/148 → 0.0624, 0.1605.
        let (lo, hi) = wilson_interval(15, 148, 1.96).unwrap();
        assert!(
            close(lo, 0.0624, 1e-4) && close(hi, 0.1605, 1e-4),
            "{lo} {hi}"
        );
        assert_eq!(wilson_interval(0, 0, 1.96), None);
        assert_eq!(wilson_interval(3, 2, 1.96), None);
        for n in 1..40 {
            for k in 0..=n {
                let (lo, hi) = wilson_interval(k, n, Z_95).unwrap();
                let p = k as f64 / n as f64;
                assert!(
                    (0.0..=p).contains(&lo) && (p..=1.0).contains(&hi),
                    "{k}/{n}"
                );
            }
        }
        let r = Rate::of(9, 10).unwrap();
        assert_eq!((r.successes, r.n, r.rate), (9, 10, 0.9));
        assert!(Rate::of(0, 0).is_none());
    }

    /// Type 7 quantiles: the minimum at 0, the maximum at 1, linear in between (as R's
    /// `quantile(x, type = 7)` and NumPy's default).
    #[test]
    fn quantiles_are_type_7() {
        let x = [1.0, 2.0, 3.0, 4.0];
        assert_eq!(quantile(&x, 0.0), Some(1.0));
        assert_eq!(quantile(&x, 1.0), Some(4.0));
        assert_eq!(quantile(&x, 0.5), Some(2.5));
        // R: quantile(1:4, 0.95) = 3.85
        assert!(close(quantile(&x, 0.95).unwrap(), 3.85, 1e-12));
        // R: quantile(c(1, 2, 3, 4, 10), c(0.25, 0.95)) = 2, 8.8
        let y = [1.0, 2.0, 3.0, 4.0, 10.0];
        assert_eq!(quantile(&y, 0.25), Some(2.0));
        assert!(close(quantile(&y, 0.95).unwrap(), 8.8, 1e-12));
        assert_eq!(quantile(&[7.0], 0.95), Some(7.0));
        assert_eq!(quantile(&[], 0.5), None);
        assert_eq!(quantile(&x, 1.5), None);
        let q = Quantiles::of([10.0, 1.0, f64::NAN, 4.0, 3.0, 2.0]).unwrap();
        assert_eq!((q.n, q.p50, q.max), (5, 3.0, 10.0));
        assert!(close(q.p95, 8.8, 1e-12));
        assert!(Quantiles::of([]).is_none());
    }

    /// Student's t quantiles match the tables; the t-interval of known data matches R's
    /// `t.test`.
    #[test]
    fn t_quantiles_and_intervals_match_the_tables() {
        for (df, t) in [
            (1.0, 12.706_204_736),
            (2.0, 4.302_652_730),
            (3.0, 3.182_446_305),
            (10.0, 2.228_138_852),
            (30.0, 2.042_272_456),
            (1000.0, 1.962_339_081),
        ] {
            let q = student_t_quantile(0.975, df);
            assert!(close(q, t, 1e-6), "df {df}: {q} vs {t}");
        }
        assert!(close(student_t_quantile(0.025, 3.0), -3.182_446_305, 1e-6));
        assert!(close(student_t_cdf(0.0, 5.0), 0.5, 1e-15));
        // R: t.test(c(1, 2, 3, 4, 10)) → mean 4, 95 % CI -0.3899 8.3899
        let m = MeanInterval::of(&[1.0, 2.0, 3.0, 4.0, 10.0]).unwrap();
        assert_eq!(m.mean, 4.0);
        let [lo, hi] = m.ci95.unwrap();
        assert!(
            close(lo, -0.389_9, 1e-4) && close(hi, 8.389_9, 1e-4),
            "{lo} {hi}"
        );
        let one = MeanInterval::of(&[2.0]).unwrap();
        assert_eq!((one.mean, one.sd, one.ci95), (2.0, 0.0, None));
        let flat = MeanInterval::of(&[1.5, 1.5, 1.5]).unwrap();
        assert_eq!(flat.ci95, Some([1.5, 1.5]));
        assert!(MeanInterval::of(&[]).is_none());
    }

    /// Exact McNemar: R's `binom.test(b, b + c)$p.value`.
    #[test]
    fn mcnemar_is_the_exact_binomial_test() {
        assert_eq!(mcnemar_exact_p(0, 0), 1.0);
        // binom.test(0, 6) → 0.03125; binom.test(1, 10) → 0.02148; binom.test(5, 10) → 1
        assert!(close(mcnemar_exact_p(0, 6), 0.031_25, 1e-12));
        assert!(close(mcnemar_exact_p(9, 1), 0.021_484_375, 1e-12));
        assert_eq!(mcnemar_exact_p(5, 5), 1.0);
        // binom.test(20, 100) → 1.116e-9; binom.test(900, 2000) → 8.457e-6 (the log branch)
        let p = mcnemar_exact_p(20, 80);
        assert!(close(p / 1.116e-9, 1.0, 1e-3), "{p}");
        let p = mcnemar_exact_p(1100, 900);
        assert!(close(p / 8.457_09e-6, 1.0, 1e-4), "{p}");
        assert_eq!(mcnemar_exact_p(1000, 1000), 1.0);
    }

    #[test]
    fn confusion_counts_true_against_declared() {
        let mut c = Confusion::default();
        c.add(1, Some(1));
        c.add(1, Some(2));
        c.add(3, None);
        c.add(3, Some(9));
        c.add(0, Some(1));
        assert_eq!(c.counts[0][0], 1);
        assert_eq!(c.counts[0][1], 1);
        assert_eq!(c.counts[2][8], 2);
        assert_eq!((c.total(), c.correct()), (4, 1));
    }

    fn flight(method: Method, k: u64, max_error_m: f64, crashed: bool) -> FlightRow {
        FlightRow {
            scenario: "s".into(),
            method,
            flight: k,
            seed: k,
            world_digest: format!("w{k}"),
            crashed,
            rms_error_m: max_error_m / 2.0,
            max_error_m,
            faults: 1,
            faults_detected: 0,
            faults_isolated: 0,
            false_alarms: 1,
            worst_fault_deviation_m: Some(max_error_m),
            trajectory_digest: String::new(),
            profile: "realistic".into(),
            detectable_faults: 1,
            crash_t_s: None,
            steps: 1_800_000,
            duration_s: 1800.0,
            rail_fraction: 0.0,
            torque_limited_fraction: 0.0,
            max_motor_torque_n_m: 0.0,
            max_yaw_rate_rad_s: 0.0,
        }
    }

    fn fault(method: Method, k: u64, motor: u8, isolated: Option<u8>, delay: f64) -> FaultRow {
        FaultRow {
            scenario: "s".into(),
            method,
            flight: k,
            motor,
            mode: FailureMode::Effectiveness,
            t_s: 1.0,
            loss: Some(1.0),
            detected_s: isolated.map(|_| 1.0 + delay),
            detection_delay_s: isolated.map(|_| delay),
            isolated_motor: isolated,
            max_deviation_m: 0.1,
            recovery_s: None,
            noise_sigma_rad_s: None,
            detectable: true,
            struck: true,
            isolated_s: isolated.map(|_| 1.0 + delay),
            withheld: false,
            isolation_confidence: isolated.map(|_| 1.0),
            loss_estimate: isolated.map(|_| 1.0),
            mode_estimate: isolated.map(|_| FailureMode::Effectiveness),
            revised_s: None,
            revised_from_motor: None,
            isolated_pair: false,
        }
    }

    /// A cell counts survival, isolation, delays, false alarms per hour and the confusion
    /// matrix from its rows; methods without FDD report no FDD figures.
    #[test]
    fn a_cell_gathers_its_rows() {
        let f: Vec<FlightRow> = (0..4)
            .map(|k| flight(Method::Hybrid, k, k as f64, k == 3))
            .collect();
        let faults = [
            fault(Method::Hybrid, 0, 1, Some(1), 0.05),
            fault(Method::Hybrid, 1, 2, Some(2), 0.04),
            fault(Method::Hybrid, 2, 3, Some(4), 0.06),
            fault(Method::Hybrid, 3, 4, None, 0.0),
        ];
        let c = cell(
            "s",
            Method::Hybrid,
            &f.iter().collect::<Vec<_>>(),
            &faults.iter().collect::<Vec<_>>(),
        );
        assert_eq!((c.flights, c.crashed), (4, 1));
        assert_eq!(c.survival.unwrap().successes, 3);
        assert_eq!(c.isolation.unwrap().successes, 2);
        assert_eq!(c.detection.unwrap().successes, 3);
        assert_eq!(c.detection_delay_s.unwrap().n, 3);
        assert_eq!(c.detection_delay_s.unwrap().p50, 0.05);
        // 4 false alarms over 4 × 0.5 h.
        assert_eq!(c.false_alarms_per_h, Some(2.0));
        let m = c.confusion.unwrap();
        assert_eq!((m.counts[2][3], m.counts[3][8], m.correct()), (1, 1, 2));
        // Errors over the survivors only (flight 3 crashed).
        assert_eq!(c.max_error_m.unwrap().max, 2.0);
        assert_eq!(c.max_error_m.unwrap().n, 3);
        let sta = cell("s", Method::Sta, &[], &[]);
        assert!(sta.isolation.is_none() && sta.confusion.is_none());
        assert!(sta.survival.is_none() && sta.false_alarms_per_h.is_none());
    }

    /// Paired differences match worlds by flight index and digest, count who did better and
    /// who alone survived.
    #[test]
    fn paired_differences_pair_the_same_worlds() {
        let a: Vec<FlightRow> = [(0, 1.0, false), (1, 2.0, false), (2, 3.0, false)]
            .map(|(k, e, c)| flight(Method::Sta, k, e, c))
            .into();
        let mut b: Vec<FlightRow> = [(2, 1.0, true), (0, 2.0, false), (1, 2.0, false)]
            .map(|(k, e, c)| flight(Method::Hybrid, k, e, c))
            .into();
        b.push(FlightRow {
            flight: 3,
            ..flight(Method::Hybrid, 3, 0.0, false)
        });
        let p = paired(
            "s",
            (Method::Sta, &a.iter().collect::<Vec<_>>()),
            (Method::Hybrid, &b.iter().collect::<Vec<_>>()),
        );
        assert_eq!(p.worlds, 3);
        // World 2: only a survived; its errors are left out of the difference.
        assert_eq!((p.only_a_survived, p.only_b_survived), (1, 0));
        assert_eq!(p.survival_mcnemar_p, 1.0);
        // Worlds 0 and 1, both survived: differences 1 − 2 and 2 − 2.
        assert_eq!(p.both_survived, 2);
        let d = p.max_error_diff_m.unwrap();
        assert_eq!((d.n, d.mean), (2, -0.5));
        // t(0.975, 1) · sd/√2 = 12.7062 · 0.5
        let [lo, hi] = d.ci95.unwrap();
        assert!(
            close(lo, -6.8531, 1e-4) && close(hi, 5.8531, 1e-4),
            "{lo} {hi}"
        );
        assert_eq!((p.a_lower, p.b_lower, p.ties), (1, 0, 1));
        b[0].world_digest = "other".into();
        let p = paired(
            "s",
            (Method::Sta, &a.iter().collect::<Vec<_>>()),
            (Method::Hybrid, &b.iter().collect::<Vec<_>>()),
        );
        assert_eq!((p.worlds, p.unpaired_worlds), (2, 1));
    }

    #[test]
    fn statistics_cover_every_cell_and_pair() {
        let methods = [Method::Pid, Method::Sta, Method::Hybrid];
        let rows: Vec<FlightRow> = methods
            .iter()
            .flat_map(|&m| (0..2).map(move |k| flight(m, k, 1.0, false)))
            .collect();
        let s = statistics(&["s".to_string()], &methods, &rows, &[]);
        assert_eq!(s.cells.len(), 3);
        assert_eq!(s.paired.len(), 3);
        assert_eq!((s.paired[0].a, s.paired[0].b), (Method::Pid, Method::Sta));
        assert_eq!(
            (s.paired[2].a, s.paired[2].b),
            (Method::Sta, Method::Hybrid)
        );
        assert!(s.cells.iter().all(|c| c.flights == 2));
    }

    /// Proves the bootstrap interval of a median is deterministic, lies within the sample's
    /// range (never negative for a non-negative quantity, unlike a t-interval on a skewed
    /// sample), narrows with n, and carries +∞ (a crash) only when enough values are
    /// infinite; and that the quantile of a sample with +∞ is never NaN.
    #[test]
    fn the_bootstrap_median_interval_stays_in_range_and_handles_crashes() {
        // A heavy-tailed non-negative sample: mostly small, a few large.
        let v: Vec<f64> = (0..40)
            .map(|k| {
                if k % 10 == 0 {
                    5.0 + k as f64
                } else {
                    0.01 * k as f64
                }
            })
            .collect();
        let a = bootstrap_ci95(&v, median_in_place).unwrap();
        assert_eq!(
            Some(a),
            bootstrap_ci95(&v, median_in_place),
            "deterministic"
        );
        let (lo, hi) = (a[0], a[1]);
        assert!(lo >= 0.0 && lo <= hi && hi <= 35.0, "{a:?}");
        let mut sorted = v.clone();
        sorted.sort_by(f64::total_cmp);
        let m = quantile(&sorted, 0.5).unwrap();
        assert!(lo <= m && m <= hi, "{a:?} around {m}");
        // A t-interval of the mean would go below zero here; the mean's bootstrap does not.
        let b = bootstrap_ci95(&v, mean_of).unwrap();
        assert!(b[0] > 0.0, "{b:?}");
        // One crash in ten: the median's interval stays finite; six in ten: the median is ∞.
        let mut one = vec![0.1; 9];
        one.push(f64::INFINITY);
        assert!(bootstrap_ci95(&one, median_in_place).unwrap()[1].is_finite());
        let mut six = vec![0.1; 4];
        six.extend([f64::INFINITY; 6]);
        let mut s6 = six.clone();
        assert_eq!(median_in_place(&mut s6), Some(f64::INFINITY));
        six.sort_by(f64::total_cmp);
        assert_eq!(quantile(&six, 0.25), Some(0.1));
        assert!(quantile(&six, 0.45).unwrap().is_infinite());
        assert!(bootstrap_ci95(&[1.0], median_in_place).is_none());
        assert!(bootstrap_ci95(&[1.0, f64::NAN], median_in_place).is_none());
    }
}
