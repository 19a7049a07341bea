//! `octo compare`: every method over the paper's scenarios, in parallel, plus the isolation
//! campaign, the cost measurement, the Table III-style scoring and the figures — all built
//! from measured summaries.
//!
//! # Layout
//! - [`campaign`]: the flights — every (scenario, method) pair with its run folder and
//!   figure, the isolation campaign, the serial cost measurement — gathered in a
//!   [`Comparison`].
//! - [`scoring`]: the Table III rule (its module doc states it) and the [`Score`]s.
//! - [`tables`]: the comparison as Markdown tables and as JSON.
//! - [`montecarlo`]: `--campaign`: the comparison and Table III from finished campaign folders,
//!   means and rates with 95 % intervals, paired differences against a reference, the ideal
//!   and realistic profiles side by side.
//! - [`readme`]: the generated blocks (the README's headline, the full results of
//!   `docs/results.md` with its figures) spliced between their markers, and the benchmarks'
//!   blocks (`OCTO_README`).

pub mod campaign;
pub mod montecarlo;
pub mod readme;
pub mod scoring;
pub mod tables;

pub use campaign::{
    COST_REPEATS, Comparison, Cost, Entry, ISOLATION_TIMES_S, IsolationRun, PAPER_SCENARIOS,
    isolation_campaign, load_paper_scenarios, measure_costs, run_all, run_comparison, single_loss,
};
pub use readme::{splice_between, update_readme_from_env};
pub use scoring::{Score, score};
pub use tables::{cost_table, isolation_table, markdown_table, score_table};

/// The comparison's tables, Markdown, in the `--out` folder.
pub const COMPARISON_MARKDOWN: &str = "comparison.md";
/// The comparison as JSON (entries, isolation, costs, scores), in the `--out` folder.
pub const COMPARISON_JSON: &str = "comparison.json";
