//! One run from request to outcome: the namespace root (checked, and cleared of dead runs),
//! the run folder, the service binaries, the run spec, the supervision, and the removal of the
//! namespace afterwards.

use std::path::{Path, PathBuf};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use octo_runtime::bus::{namespace_leftovers, remove_namespace};
use octo_runtime::runs_root;
use octo_runtime::spec::{Mode, Namespace, RunSpec, StageBrief, Wait, WaitStrategy};
use shared_types::flight::Flight;
use shared_types::messages::Stage;
use shared_types::metrics::{Detection, Summary};
use shared_types::run_folder::RunFolder;
use shared_types::scenario::Scenario;

use crate::children::binary_path;
use crate::clean::clean_dead_runs;
use crate::error::SupervisorError;
use crate::supervise::supervise;

/// A run to make.
#[derive(Debug, Clone)]
pub struct RunRequest {
    /// The scenario, its `method` the one that flies (resolved once, by the caller).
    pub scenario: Scenario,
    pub mode: Mode,
    /// The run folder (created).
    pub out_dir: PathBuf,
    /// Where the service binaries are (default: next to the current executable).
    pub bin_dir: Option<PathBuf>,
    /// How the stages wait (default: spin-and-yield in lockstep, block in real time).
    pub wait: Option<Wait>,
    /// SCHED_FIFO priority to request for the services.
    pub sched_fifo_priority: Option<i32>,
    /// What the run writes of the flight (`flight.mcap` with `full`).
    pub log: shared_types::run_folder::LogLevel,
    /// The services' stderr log filter (`OCTO_STDERR_LOG`; None: `RUST_LOG`, else `info`).
    /// `octo run` sets `error` while it draws its progress line, so that the services'
    /// warnings do not break it; their JSON logs in the run folder keep everything.
    pub services_stderr: Option<String>,
}

impl RunRequest {
    /// The flight the plant flies: the scenario with its own seed ([`Flight::of`]).
    pub fn flight(&self) -> Flight {
        Flight::of(&self.scenario)
    }
}

/// The outcome of a run.
#[derive(Debug, Clone)]
pub struct RunOutcome {
    pub summary: Summary,
    pub detections: Vec<Detection>,
    pub run_dir: PathBuf,
    /// Files of the namespace still present after cleanup (empty when clean).
    pub leftovers: Vec<String>,
}

/// Makes the run described by `request`; `interrupt` is polled (set it from a signal handler
/// to stop the run cleanly). First of all the namespace root is created or checked (an unsafe
/// one is refused before anything is written: [`SupervisorError::RunsRoot`]) and the
/// namespaces of dead runs under it are removed (logged at info).
pub fn run(
    request: &RunRequest,
    interrupt: Arc<AtomicBool>,
) -> Result<RunOutcome, SupervisorError> {
    let root = runs_root::prepare()?;
    clean_dead_runs(&root, false).log();
    // The binaries first: a missing one is refused before the run folder is made.
    let bin_dir = match &request.bin_dir {
        Some(d) => d.clone(),
        None => std::env::current_exe()
            .ok()
            .and_then(|p| p.parent().map(Path::to_path_buf))
            .unwrap_or_else(|| PathBuf::from(".")),
    };
    let binaries: Vec<(Stage, PathBuf)> = Stage::ALL
        .iter()
        .map(|s| binary_path(&bin_dir, *s).map(|p| (*s, p)))
        .collect::<Result<_, _>>()?;
    let out_dir = &request.out_dir;
    let run_dir_error = |source| SupervisorError::RunDir {
        path: out_dir.display().to_string(),
        source,
    };
    std::fs::create_dir_all(out_dir).map_err(run_dir_error)?;
    let out_dir = out_dir.canonicalize().map_err(run_dir_error)?;

    let (run_id, namespace) = Namespace::fresh(&root);
    let spec = RunSpec {
        run_id: run_id.clone(),
        run_dir: out_dir.clone(),
        namespace: namespace.clone(),
        brief: StageBrief::of(&request.scenario),
        mode: request.mode,
        wait: WaitStrategy::resolve(request.wait, request.mode),
        sched_fifo_priority: request.sched_fifo_priority,
        supervisor_pid: std::process::id(),
        log: request.log,
    };
    spec.store()
        .and_then(|()| octo_runtime::stage::clear_fired_markers(&out_dir))
        .map_err(|source| SupervisorError::RunDir {
            path: out_dir.display().to_string(),
            source,
        })?;
    RunFolder::at(&out_dir)
        .write_flight(&request.flight())
        .map_err(SupervisorError::Record)?;
    let result = supervise(
        &spec,
        &binaries,
        &interrupt,
        request.services_stderr.as_deref(),
    );
    // The node is gone once `supervise` returns; remove what the run left.
    let _ = remove_namespace(&namespace);
    let leftovers = namespace_leftovers(&namespace);
    let (summary, detections) = result?;
    Ok(RunOutcome {
        summary,
        detections,
        run_dir: out_dir,
        leftovers,
    })
}
