//! The generated blocks of the documentation, each between a begin and an end marker:
//!
//! - the README's headline ([`HEADLINE_BEGIN`]…[`HEADLINE_END`]): the total-loss rows of the
//!   every-method table and the isolation campaign ([`write_headline`]);
//! - the full results of `docs/results.md` ([`RESULTS_BEGIN`]…[`RESULTS_END`]): every table and
//!   the figures of [`RESULTS_FIGURES`], linked relative to that file and copied into
//!   `figures/` next to it ([`write_results`]);
//! - the benchmarks' tables, in the file `OCTO_README` names ([`update_readme_from_env`]).
//!
//! Each block starts with how it was measured ([`measured_with`]), so what the files hold is
//! always what this code generates.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use shared_types::run_folder::RunFolder;
use shared_types::scenario::{Method, Scenario};

use super::campaign::{Comparison, run_folder};
use super::tables::{comparison_markdown, headline_markdown};

/// Begin marker of the README's headline block.
pub const HEADLINE_BEGIN: &str = "<!-- octo compare headline: begin (generated, do not edit) -->";
/// End marker of the README's headline block.
pub const HEADLINE_END: &str = "<!-- octo compare headline: end -->";
/// Begin marker of the full results block (`docs/results.md`).
pub const RESULTS_BEGIN: &str = "<!-- octo compare: begin (generated, do not edit) -->";
/// End marker of the full results block.
pub const RESULTS_END: &str = "<!-- octo compare: end -->";
/// The runs whose figures the results block shows, in order.
pub const RESULTS_FIGURES: [(&str, Method); 3] = [
    ("total-loss", Method::Sta),
    ("total-loss", Method::AftcOnline),
    ("total-loss", Method::Hybrid),
];
/// The folder, next to the results file, that holds its figures.
pub const FIGURES_DIR: &str = "figures";
/// The command that regenerates both blocks, as the blocks quote it.
pub const REGENERATE: &str = "octo compare --readme README.md --results docs/results.md";

/// Why a generated block could not be replaced.
#[derive(Debug, thiserror::Error)]
pub enum BlockError {
    /// A file could not be read, written or copied.
    #[error("cannot {action} {path}")]
    Io {
        action: &'static str,
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The file's markers are missing or out of order.
    #[error("cannot replace the generated block of {path}")]
    Markers {
        path: PathBuf,
        #[source]
        source: SpliceError,
    },
}

/// Why a block could not be spliced.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum SpliceError {
    /// A marker is not in the text.
    #[error("no marker {0}")]
    Missing(String),
    /// The end marker comes before the begin marker.
    #[error("markers {begin} and {end} are out of order")]
    OutOfOrder { begin: String, end: String },
}

/// Replaces what stands between the markers `begin` and `end` of `text` with `block`.
pub fn splice_between(
    text: &str,
    begin_marker: &str,
    end_marker: &str,
    block: &str,
) -> Result<String, SpliceError> {
    let begin = text
        .find(begin_marker)
        .ok_or_else(|| SpliceError::Missing(begin_marker.to_string()))?;
    let end = text
        .find(end_marker)
        .ok_or_else(|| SpliceError::Missing(end_marker.to_string()))?;
    if begin >= end {
        return Err(SpliceError::OutOfOrder {
            begin: begin_marker.to_string(),
            end: end_marker.to_string(),
        });
    }
    Ok(format!(
        "{}{begin_marker}\n{block}{}",
        &text[..begin],
        &text[end..]
    ))
}

/// Replaces the block between `begin` and `end` of the file at `path` with `block`.
pub fn splice_file(path: &Path, begin: &str, end: &str, block: &str) -> Result<(), BlockError> {
    let text = std::fs::read_to_string(path).map_err(|source| BlockError::Io {
        action: "read",
        path: path.to_path_buf(),
        source,
    })?;
    let spliced =
        splice_between(&text, begin, end, block).map_err(|source| BlockError::Markers {
            path: path.to_path_buf(),
            source,
        })?;
    std::fs::write(path, spliced).map_err(|source| BlockError::Io {
        action: "write",
        path: path.to_path_buf(),
        source,
    })
}

/// The first line of every block: the command (with `--duration-s` when it overrode the
/// scenarios'), the version, the flights' duration and seed.
pub fn measured_with(scenarios: &[Scenario], duration_override: Option<f64>) -> String {
    let mut command = REGENERATE.to_string();
    if let Some(d) = duration_override {
        let _ = write!(command, " --duration-s {d}");
    }
    let distinct = |values: Vec<String>| {
        let mut seen: Vec<String> = Vec::new();
        for v in values {
            if !seen.contains(&v) {
                seen.push(v);
            }
        }
        seen.join("/")
    };
    let durations = distinct(scenarios.iter().map(|s| s.duration_s.to_string()).collect());
    let seeds = distinct(scenarios.iter().map(|s| s.seed.to_string()).collect());
    format!(
        "Measured with `{command}` (octo {}; {durations} s flights, seed {seeds}):",
        env!("CARGO_PKG_VERSION")
    )
}

/// The README's headline block.
pub fn headline_block(c: &Comparison, measured_with: &str) -> String {
    format!("{measured_with}\n\n{}", headline_markdown(c))
}

/// The name of a figure in the figures folder, without `.svg`.
fn figure_name(scenario: &str, method: Method) -> String {
    format!("{scenario}-{method}")
}

/// The full results block: every table, then the figures of [`RESULTS_FIGURES`] linked as
/// `figures/<scenario>-<method>.svg` (relative to the results file).
pub fn results_block(c: &Comparison, measured_with: &str) -> String {
    let mut links = String::new();
    for (scenario, method) in RESULTS_FIGURES {
        let name = figure_name(scenario, method);
        let _ = write!(
            links,
            "![{scenario} flown by {method}]({FIGURES_DIR}/{name}.svg)\n\n"
        );
    }
    format!("{measured_with}\n\n{}\n{links}", comparison_markdown(c))
}

/// Replaces the headline block of the README at `readme`.
pub fn write_headline(
    readme: &Path,
    c: &Comparison,
    measured_with: &str,
) -> Result<(), BlockError> {
    splice_file(
        readme,
        HEADLINE_BEGIN,
        HEADLINE_END,
        &headline_block(c, measured_with),
    )
}

/// Copies the figures of [`RESULTS_FIGURES`] from the comparison folder `compare_dir` into
/// `figures/` next to `results` and replaces the results block of `results`.
pub fn write_results(
    results: &Path,
    compare_dir: &Path,
    c: &Comparison,
    measured_with: &str,
) -> Result<(), BlockError> {
    let figures_dir = results.parent().unwrap_or(Path::new(".")).join(FIGURES_DIR);
    std::fs::create_dir_all(&figures_dir).map_err(|source| BlockError::Io {
        action: "create",
        path: figures_dir.clone(),
        source,
    })?;
    for (scenario, method) in RESULTS_FIGURES {
        let from = run_folder(compare_dir, scenario, method).file(RunFolder::FIGURE);
        let to = figures_dir.join(format!("{}.svg", figure_name(scenario, method)));
        std::fs::copy(&from, &to).map_err(|source| BlockError::Io {
            action: "copy the figure",
            path: from.clone(),
            source,
        })?;
    }
    splice_file(
        results,
        RESULTS_BEGIN,
        RESULTS_END,
        &results_block(c, measured_with),
    )
}

/// When the environment variable `OCTO_README` names a Markdown file (relative to the
/// workspace root, e.g. `docs/results.md`), replaces its block between `begin` and `end` with
/// `block` — how the benchmarks put their measured tables into the documentation. Returns the
/// file updated, if any.
pub fn update_readme_from_env(
    begin: &str,
    end: &str,
    block: &str,
) -> anyhow::Result<Option<PathBuf>> {
    let Ok(file) = std::env::var("OCTO_README") else {
        return Ok(None);
    };
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("..").join(file);
    splice_file(&path, begin, end, block)
        .with_context(|| format!("OCTO_README names {}", path.display()))?;
    Ok(Some(path))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_block_is_replaced_between_its_markers_and_bad_markers_are_named() {
        let text = "intro\n<!-- b -->\nold\nlines\n<!-- e -->\nrest\n";
        assert_eq!(
            splice_between(text, "<!-- b -->", "<!-- e -->", "new\n").unwrap(),
            "intro\n<!-- b -->\nnew\n<!-- e -->\nrest\n"
        );
        assert_eq!(
            splice_between(text, "<!-- x -->", "<!-- e -->", ""),
            Err(SpliceError::Missing("<!-- x -->".to_string()))
        );
        assert!(matches!(
            splice_between(text, "<!-- e -->", "<!-- b -->", ""),
            Err(SpliceError::OutOfOrder { .. })
        ));
    }

    #[test]
    fn the_headline_and_results_markers_do_not_overlap() {
        for (a, b) in [(HEADLINE_BEGIN, RESULTS_BEGIN), (HEADLINE_END, RESULTS_END)] {
            assert!(!a.contains(b) && !b.contains(a), "{a} {b}");
        }
    }

    #[test]
    fn the_measured_with_line_says_the_command_duration_and_seed() {
        let scenario = Scenario::from_toml_str(
            "name = \"x\"\nduration_s = 400.0\nseed = 1\n[trajectory]\nkind = \"helix\"\n",
        )
        .unwrap();
        let both = [scenario.clone(), scenario];
        assert_eq!(
            measured_with(&both, None),
            format!(
                "Measured with `{REGENERATE}` (octo {}; 400 s flights, seed 1):",
                env!("CARGO_PKG_VERSION")
            )
        );
        assert!(measured_with(&both, Some(30.0)).contains("--duration-s 30`"));
    }
}
