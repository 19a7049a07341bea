//! Namespace and discovery: a fresh iceoryx2 namespace per run under the private namespace
//! root, and the record by which tools (`octo inject`, monitors, `octo clean`) find a run
//! ([`LiveRun`], [`find_live_runs`]).

use std::path::{Path, PathBuf};

use octo_runtime::runs_root::{self, RunsRootError};
use octo_runtime::spec::{Namespace, RunSpec};
use serde::Deserialize;

/// File of a live run's discovery record, inside its namespace root (removed with it).
pub const DISCOVERY_FILE: &str = "octo-run.json";

/// What tools (`octo inject`, monitors) find of a live run.
#[derive(Debug, Clone, serde::Serialize, Deserialize)]
pub struct LiveRun {
    pub run_id: String,
    pub run_dir: PathBuf,
    pub namespace: Namespace,
    pub scenario: String,
    pub method: String,
    pub mode: String,
    pub supervisor_pid: u32,
    /// The vehicle's highest rotor speed, rad/s (the monitor's bar scale).
    #[serde(default = "default_rotor_speed_max_rad_s")]
    pub rotor_speed_max_rad_s: f64,
}

fn default_rotor_speed_max_rad_s() -> f64 {
    octo_model::params::VehicleParams::default().rotor_speed_max_rad_s
}

impl LiveRun {
    /// The discovery record of the run `spec`, supervised by this process.
    pub(crate) fn of(spec: &RunSpec) -> Self {
        LiveRun {
            run_id: spec.run_id.clone(),
            run_dir: spec.run_dir.clone(),
            namespace: spec.namespace.clone(),
            scenario: spec.brief.name.clone(),
            method: spec.brief.method.name().to_string(),
            mode: spec.mode.name().to_string(),
            supervisor_pid: spec.supervisor_pid,
            rotor_speed_max_rad_s: spec.brief.vehicle.rotor_speed_max_rad_s,
        }
    }

    /// Writes the record into the run's namespace root. A run nobody can find still runs, so
    /// a failure is only logged.
    pub(crate) fn announce(&self) {
        let path = self.namespace.root_path.join(DISCOVERY_FILE);
        match serde_json::to_string_pretty(self) {
            Ok(text) => {
                if let Err(e) = std::fs::write(&path, text) {
                    tracing::warn!("cannot write the discovery record {}: {e}", path.display());
                }
            }
            Err(e) => tracing::warn!("cannot serialize the discovery record: {e}"),
        }
    }

    /// True while the run's supervisor process exists.
    pub fn is_alive(&self) -> bool {
        octo_runtime::sys::process_exists(self.supervisor_pid)
    }
}

/// The live runs under the namespace root (their supervisor still running), oldest first; an
/// error when the root is unsafe ([`octo_runtime::runs_root::check`]); none when it does not
/// exist. Only this user's root is searched: other users' runs are out of reach.
pub fn find_live_runs() -> Result<Vec<LiveRun>, RunsRootError> {
    let Some(root) = runs_root::existing()? else {
        return Ok(Vec::new());
    };
    let mut runs: Vec<LiveRun> = std::fs::read_dir(&root)
        .into_iter()
        .flatten()
        .flatten()
        .filter_map(|e| read_record(&e.path()))
        .filter(LiveRun::is_alive)
        .collect();
    runs.sort_by(|a, b| a.run_id.cmp(&b.run_id));
    Ok(runs)
}

/// [`find_live_runs`], with an unsafe root taken as no run.
pub fn live_runs() -> Vec<LiveRun> {
    find_live_runs().unwrap_or_default()
}

/// The discovery record in the run namespace folder `dir`, if it holds a readable one.
pub(crate) fn read_record(dir: &Path) -> Option<LiveRun> {
    let text = std::fs::read_to_string(dir.join(DISCOVERY_FILE)).ok()?;
    serde_json::from_str(&text).ok()
}

/// A fresh namespace for one run under the namespace root, which is created (mode 0700) or
/// checked first ([`Namespace::fresh`] makes the id).
pub fn fresh_namespace() -> Result<(String, Namespace), RunsRootError> {
    Ok(Namespace::fresh(&runs_root::prepare()?))
}
