//! The paper's Table III, measured: [`score`].
//!
//! **Scoring rule** (the paper's Table III asserts its weights; here they are computed). On
//! the total-loss scenario, for each measured criterion — lower is better for all of them —
//! a method scores 1 + 2·(worst − value)/(worst − best), rounded to the nearest integer, so 3
//! is the best method, 1 the worst, 2 the middle third; when every method measures the same,
//! all score 3. A crashed method scores 0 on every criterion. Criteria:
//! - **actuator behaviour**: total variation of the rotor commands (smoothness);
//! - **computation cost**: controller + FDD + allocator time per frame, measured flight by
//!   flight ([`super::measure_costs`]);
//! - **FDD burden**: FDD time per frame (0 without FDD);
//! - **recovery time**: mean `recovery_s` over the four faults (a never-recovered fault counts
//!   as the rest of its window);
//! - **deviation**: mean `max_deviation_m` over the four faults;
//! - **control effort**: ∫|τφ| + ∫|τθ| + ∫|τψ|.
//!
//! The paper's "design simplicity" is a judgement, not a measurement; it is left out.

use serde::Serialize;
use shared_types::metrics::Summary;

use super::campaign::{Cost, Entry};

/// Where the rule is written down (the generated tables point at it).
pub const RULE_SOURCE: &str = "launch/src/compare/scoring.rs";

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

/// The mean of `values`, or `None` when empty.
pub(crate) fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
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
