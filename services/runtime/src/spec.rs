//! The run a service joins.

use std::path::{Path, PathBuf};

use octo_model::params::VehicleParams;
use octo_model::trajectory::TrajectorySpec;
use serde::{Deserialize, Serialize};
use shared_types::messages::Stage;
use shared_types::run_folder::{LogLevel, RunFolder};
use shared_types::scenario::{
    DeadlinesConfig, Method, Scenario, ScenarioError, StageFaultSpec, StageWorld, SupervisionConfig,
};

/// Lockstep or real-time.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Mode {
    /// The plant waits for each frame's motor command: as fast as the chain allows,
    /// bit-identical to the in-process simulator.
    Lockstep,
    /// The plant ticks on absolute 1 ms deadlines; a late stage is a deadline miss.
    Realtime,
}

impl Mode {
    /// `lockstep` or `realtime`.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Lockstep => "lockstep",
            Mode::Realtime => "realtime",
        }
    }
}

/// How stages wait for their inputs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum WaitStrategy {
    /// Poll, yielding the CPU between polls, for up to `spin_us`, then block: lowest latency,
    /// burns CPU. The lockstep default.
    SpinYield { spin_us: u64 },
    /// Block on iceoryx2 events (WaitSet): about 0 % CPU at 1 kHz, tens of µs per wake-up on
    /// this machine. The real-time default.
    Block,
    /// Real time: sleep until `lead_us` before the next state is due, poll and yield until it
    /// comes (at most [`crate::wait::DUE_SPIN_MAX`] past its due time), otherwise block. The
    /// controller and the FDD are running when the state arrives; the allocator, whose inputs
    /// have no schedule, blocks. In lockstep nothing is due: as [`WaitStrategy::Block`].
    Due { lead_us: u64 },
}

/// How stages wait, as a user chooses it (`--wait`); [`WaitStrategy::resolve`] turns it into
/// the strategy.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "kebab-case")]
pub enum Wait {
    /// Poll and yield (lowest latency, busy CPUs; the lockstep default).
    Spin,
    /// Block on iceoryx2 events (about 0 % CPU; the real-time default).
    Block,
    /// Real time: block, but wake shortly before the next state is due and poll for it (the
    /// controller and the FDD; about a tenth of a core each at 1 kHz).
    Due,
}

impl WaitStrategy {
    /// How long [`WaitStrategy::SpinYield`] polls before it blocks, µs.
    pub const DEFAULT_SPIN_US: u64 = 20_000;
    /// How long before the next state is due [`WaitStrategy::Due`] starts polling, µs: more
    /// than this machine's timer wake-up lateness at the median (cyclictest, about 17 µs at
    /// SCHED_FIFO 80; docs/runtime.md).
    pub const DEFAULT_LEAD_US: u64 = 50;

    /// The strategy for a choice, or the mode's default: spin in lockstep, block in real time.
    pub fn resolve(choice: Option<Wait>, mode: Mode) -> Self {
        let choice = choice.unwrap_or(match mode {
            Mode::Lockstep => Wait::Spin,
            Mode::Realtime => Wait::Block,
        });
        match choice {
            Wait::Spin => WaitStrategy::SpinYield {
                spin_us: Self::DEFAULT_SPIN_US,
            },
            Wait::Block => WaitStrategy::Block,
            Wait::Due => WaitStrategy::Due {
                lead_us: Self::DEFAULT_LEAD_US,
            },
        }
    }
}

/// The iceoryx2 namespace of one run: every file it creates lives under `root_path` or in
/// /dev/shm with the `prefix`. Runs' roots live under the private namespace root
/// ([`crate::runs_root`]).
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Namespace {
    pub root_path: PathBuf,
    pub prefix: String,
}

impl Namespace {
    /// The namespace of run `run_id` under the namespace root `runs_root`: root
    /// `<runs_root>/<run_id>`, prefix `o<run_id with _ for ->_` (the /dev/shm files of the
    /// run). Both kept short: iceoryx2 places unix sockets named `<prefix><unique id>.event`
    /// in the root, and a socket path may not exceed 107 bytes
    /// ([`crate::runs_root::ROOT_PATH_MAX`]).
    pub fn for_run(runs_root: &Path, run_id: &str) -> Self {
        Self {
            root_path: runs_root.join(run_id),
            prefix: format!("o{}_", run_id.replace('-', "_")),
        }
    }

    /// A fresh namespace under `runs_root`: a new run id `<pid>-<clock, 8 hex digits>`
    /// (unique on the machine: the pid is, while the process lives) and its namespace.
    pub fn fresh(runs_root: &Path) -> (String, Self) {
        let id = format!(
            "{}-{:08x}",
            std::process::id(),
            crate::clock::monotonic_ns() & 0xffff_ffff
        );
        let namespace = Self::for_run(runs_root, &id);
        (id, namespace)
    }

    /// True when `name` has the form of a run id [`Namespace::fresh`] makes (`<digits>-<hex>`):
    /// what `octo clean` takes for a run's folder.
    pub fn is_run_id(name: &str) -> bool {
        name.split_once('-').is_some_and(|(pid, clock)| {
            !pid.is_empty()
                && !clock.is_empty()
                && pid.bytes().all(|b| b.is_ascii_digit())
                && clock.bytes().all(|b| b.is_ascii_hexdigit())
        })
    }
}

/// What every stage may know of the run: the method, the nominal vehicle (with its rotors'
/// nominal inertia), the reference and the run's length, deadlines and supervision. Nothing
/// else of the world the plant flies in, its faults or its seed: only the plant reads those
/// (the run folder's `flight.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StageBrief {
    /// The scenario's name.
    pub name: String,
    /// The method that flies.
    pub method: Method,
    /// The nominal vehicle.
    pub vehicle: VehicleParams,
    /// What the stages know of the world: rotor inertia, whether the flight starts landed.
    #[serde(default)]
    pub stage_world: StageWorld,
    /// The reference to follow.
    pub trajectory: TrajectorySpec,
    /// Simulated duration, s.
    pub duration_s: f64,
    /// Per-stage deadlines of real-time runs.
    pub deadlines: DeadlinesConfig,
    /// Supervision settings.
    pub supervision: SupervisionConfig,
    /// Faults injected into the runtime's stages (tests only).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stage_faults: Vec<StageFaultSpec>,
    /// The scenario's controller settings over the shipped gains
    /// (`shared_types::settings::overlay`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller: Option<toml::Table>,
    /// The scenario's FDD settings over the shipped detector settings.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub fdd: Option<toml::Table>,
}

impl StageBrief {
    /// The brief of `scenario`.
    pub fn of(scenario: &Scenario) -> Self {
        Self {
            name: scenario.name.clone(),
            method: scenario.method,
            vehicle: scenario.vehicle,
            stage_world: scenario.stage_world(),
            trajectory: scenario.trajectory,
            duration_s: scenario.duration_s,
            deadlines: scenario.deadlines,
            supervision: scenario.supervision,
            stage_faults: scenario.stage_faults.clone(),
            controller: scenario.controller.clone(),
            fdd: scenario.fdd.clone(),
        }
    }

    /// The controller's gains: the shipped ones with the scenario's keys over them.
    pub fn gains<T>(&self, shipped: &T) -> Result<T, shared_types::settings::SettingsError>
    where
        T: serde::Serialize + serde::de::DeserializeOwned + Clone,
    {
        shared_types::settings::overlay("controller", shipped, self.controller.as_ref())
    }

    /// The FDD's detector settings: the shipped ones with the scenario's keys over them.
    pub fn fdd_settings<T>(&self, shipped: &T) -> Result<T, shared_types::settings::SettingsError>
    where
        T: serde::Serialize + serde::de::DeserializeOwned + Clone,
    {
        shared_types::settings::overlay("fdd", shipped, self.fdd.as_ref())
    }

    /// Number of frames the run steps.
    pub fn frames(&self) -> u64 {
        octo_model::frame_at_or_after(self.duration_s)
    }

    /// Checks the values with the scenario's own rules.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let mut s = Scenario::from_toml_str(
            "name = \"brief\"\nduration_s = 1.0\n[trajectory]\nkind = \"helix\"\n",
        )?;
        s.name = self.name.clone();
        s.method = self.method;
        s.vehicle = self.vehicle;
        s.trajectory = self.trajectory;
        s.duration_s = self.duration_s;
        s.deadlines = self.deadlines;
        s.supervision = self.supervision;
        s.stage_faults = self.stage_faults.clone();
        s.validate()
    }
}

/// Everything a service needs to join a run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunSpec {
    /// Unique id of the run.
    pub run_id: String,
    /// The run folder (holds this spec, the logs and the results).
    pub run_dir: PathBuf,
    pub namespace: Namespace,
    /// What the stages know of the run.
    pub brief: StageBrief,
    pub mode: Mode,
    pub wait: WaitStrategy,
    /// The plant's SCHED_FIFO priority to request, with locked memory; each stage asks
    /// [`crate::realtime::stage_priority`] of it (None: normal scheduling).
    pub sched_fifo_priority: Option<i32>,
    /// Process id of the supervisor, the services' parent: a service whose parent is not
    /// (or no longer) this process stops (see [`crate::service`]).
    pub supervisor_pid: u32,
    /// What the plant writes of the flight (`flight.mcap` with `full`).
    #[serde(default)]
    pub log: LogLevel,
}

/// Why a service could not join a run.
#[derive(Debug, thiserror::Error)]
pub enum SpecError {
    /// No `--run DIR` was given: the service was started by hand.
    #[error(
        "no run to join: services are started by the supervisor (`octo run` or `octo-supervisor`), which passes --run <run folder>"
    )]
    NoRun,
    /// The run folder has no readable spec.
    #[error("cannot read the run spec {path}: {source}")]
    Read {
        path: String,
        #[source]
        source: std::io::Error,
    },
    /// The spec is not valid.
    #[error("the run spec {path} is malformed: {message}")]
    Malformed { path: String, message: String },
    /// `--incarnation` is not a number.
    #[error("--incarnation {0}: not a process count (0, 1, …)")]
    Incarnation(String),
}

impl RunSpec {
    /// Path of the spec in `run_dir`.
    pub fn path_in(run_dir: &Path) -> PathBuf {
        RunFolder::at(run_dir).file(RunFolder::RUN_SPEC)
    }

    /// Reads the spec of the run folder `run_dir`.
    pub fn load(run_dir: &Path) -> Result<Self, SpecError> {
        let path = Self::path_in(run_dir);
        let text = std::fs::read_to_string(&path).map_err(|source| SpecError::Read {
            path: path.display().to_string(),
            source,
        })?;
        let spec: RunSpec = serde_json::from_str(&text).map_err(|e| SpecError::Malformed {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        spec.brief.validate().map_err(|e| SpecError::Malformed {
            path: path.display().to_string(),
            message: e.to_string(),
        })?;
        Ok(spec)
    }

    /// Writes the spec into its run folder.
    pub fn store(&self) -> std::io::Result<()> {
        let text = serde_json::to_string_pretty(self).map_err(std::io::Error::other)?;
        std::fs::write(Self::path_in(&self.run_dir), text + "\n")
    }

    /// The run folder from a service's command line: `--run DIR`.
    pub fn run_dir_from_args(mut args: impl Iterator<Item = String>) -> Result<PathBuf, SpecError> {
        while let Some(a) = args.next() {
            if a == "--run" {
                return args.next().map(PathBuf::from).ok_or(SpecError::NoRun);
            }
            if let Some(dir) = a.strip_prefix("--run=") {
                return Ok(PathBuf::from(dir));
            }
        }
        Err(SpecError::NoRun)
    }

    /// The `--incarnation N` argument (0 when absent): which process of its stage this is.
    pub fn incarnation_from_args(mut args: impl Iterator<Item = String>) -> Result<u32, SpecError> {
        while let Some(a) = args.next() {
            let value = if a == "--incarnation" {
                args.next()
            } else {
                a.strip_prefix("--incarnation=").map(str::to_string)
            };
            if let Some(v) = value {
                return v.parse().map_err(|_| SpecError::Incarnation(v));
            }
        }
        Ok(0)
    }

    /// The injected faults of `stage`, in frame order.
    pub fn faults_of(&self, stage: Stage) -> Vec<StageFaultSpec> {
        let mut v: Vec<StageFaultSpec> = self
            .brief
            .stage_faults
            .iter()
            .filter(|f| f.stage == stage)
            .copied()
            .collect();
        v.sort_by_key(|f| f.frame);
        v
    }
}
