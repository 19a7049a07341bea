//! Why a run failed: [`SupervisorError`]. Every variant says which service and what happened,
//! and keeps the typed cause (an I/O or JSON error as its `source`, a child's [`ExitStatus`]).

use std::process::ExitStatus;

use octo_runtime::bus::BusError;
use octo_runtime::runs_root::RunsRootError;
use shared_types::run_folder::RunFolderError;

/// Why a run failed. Every variant says which service and what happened.
#[derive(Debug, thiserror::Error)]
pub enum SupervisorError {
    /// The namespace root is unsafe or cannot be made: nothing was started (exit code 2).
    #[error(transparent)]
    RunsRoot(#[from] RunsRootError),
    #[error("cannot prepare the run folder {path}: {source}")]
    RunDir {
        path: String,
        source: std::io::Error,
    },
    #[error(
        "service binary {path} not found (build with `cargo build --release`, or point --bin-dir at it)"
    )]
    MissingBinary { path: String },
    #[error("cannot start {service}: {source}")]
    Spawn {
        service: &'static str,
        source: std::io::Error,
    },
    #[error(transparent)]
    Bus(#[from] BusError),
    #[error("{service} exited before it was ready ({status})")]
    ExitedEarly {
        service: &'static str,
        status: ExitStatus,
    },
    #[error("{service} did not report ready within {seconds} s")]
    NotReady { service: &'static str, seconds: u64 },
    #[error(
        "{service} died during the run ({status}) at frame {frame}; the plant is fail-stop, so the run ends here"
    )]
    PlantDied {
        service: &'static str,
        status: ExitStatus,
        frame: u64,
    },
    #[error("{service} failed {restarts} times; gave up restarting it at frame {frame}")]
    GaveUp {
        service: &'static str,
        restarts: u32,
        frame: u64,
    },
    #[error("{service} reported a failure at frame {frame}; see its log in the run folder")]
    Failed { service: &'static str, frame: u64 },
    #[error("interrupted: stopped the run at frame {frame}")]
    Interrupted { frame: u64 },
    /// The plant's record is missing (the plant did not finish writing it) or malformed.
    #[error("the plant's record is missing or malformed")]
    Record(#[source] RunFolderError),
    /// `summary.json` could not be written.
    #[error("cannot write the run's summary")]
    Summary(#[source] RunFolderError),
}
