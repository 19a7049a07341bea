//! `tracing` for every process: readable lines on stderr and JSON lines in the run folder
//! (`logs/<service>.jsonl`), filtered by `RUST_LOG` (default `info`); the stderr lines alone by
//! [`STDERR_FILTER_VAR`] when it is set (`octo run` sets it while it draws a progress line).

/// The environment variable with the stderr lines' own filter (e.g. `error`).
pub const STDERR_FILTER_VAR: &str = "OCTO_STDERR_LOG";

use std::path::Path;
use std::sync::Mutex;

use shared_types::run_folder::RunFolder;
use tracing_subscriber::layer::SubscriberExt;
use tracing_subscriber::util::SubscriberInitExt;
use tracing_subscriber::{EnvFilter, Layer};

/// Whether log lines on stderr get colour: only on a terminal, and not when `NO_COLOR` is set
/// (<https://no-color.org>). A file or a pipe (a test, `2> log`, the supervisor's capture)
/// gets plain text.
pub fn stderr_colour() -> bool {
    colour(
        std::io::IsTerminal::is_terminal(&std::io::stderr()),
        std::env::var_os("NO_COLOR").as_deref(),
    )
}

/// [`stderr_colour`]'s rule: a terminal and `NO_COLOR` unset or empty.
pub fn colour(terminal: bool, no_color: Option<&std::ffi::OsStr>) -> bool {
    terminal && no_color.is_none_or(|v| v.is_empty())
}

/// Installs the subscriber for service `name`; with `run_dir`, also writes JSON lines to
/// `run_dir/logs/<name>.jsonl`. Safe to call once per process.
pub fn init(name: &str, run_dir: Option<&Path>) {
    let filter = || EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new("info"));
    let stderr_filter = std::env::var(STDERR_FILTER_VAR)
        .ok()
        .and_then(|f| EnvFilter::try_new(f).ok())
        .unwrap_or_else(filter);
    let stderr = tracing_subscriber::fmt::layer()
        .with_writer(std::io::stderr)
        .with_ansi(stderr_colour())
        .with_target(false)
        .with_filter(stderr_filter);
    let file = run_dir.and_then(|dir| {
        let path = RunFolder::at(dir).log_file(name);
        std::fs::create_dir_all(path.parent()?).ok()?;
        std::fs::File::create(path).ok()
    });
    let json = file.map(|f| {
        tracing_subscriber::fmt::layer()
            .json()
            .with_writer(Mutex::new(f))
            .with_filter(filter())
    });
    let _ = tracing_subscriber::registry()
        .with(stderr)
        .with(json)
        .try_init();
}

#[cfg(test)]
mod tests {
    use super::colour;
    use std::ffi::OsStr;

    /// Proves colour only on a terminal, and never with `NO_COLOR` set to something.
    #[test]
    fn colour_only_on_a_terminal_without_no_color() {
        assert!(colour(true, None));
        assert!(colour(true, Some(OsStr::new(""))));
        assert!(!colour(true, Some(OsStr::new("1"))));
        assert!(!colour(false, None));
        assert!(!colour(false, Some(OsStr::new("1"))));
    }
}
