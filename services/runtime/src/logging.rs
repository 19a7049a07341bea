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
