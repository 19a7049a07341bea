//! The multi-process run report: incidents and per-stage timing, added to the summary by the
//! supervisor.

use serde::{Deserialize, Serialize};

pub use crate::messages::IncidentAction;

/// How a service died.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum IncidentKind {
    /// It ended by itself (an exit code).
    Exited,
    /// A signal ended it.
    Killed,
    /// The supervisor killed it for hanging.
    Hung,
}

impl IncidentKind {
    /// The name in summaries and events (`exited`, `killed`, `hung`).
    pub fn name(self) -> &'static str {
        match self {
            Self::Exited => "exited",
            Self::Killed => "killed",
            Self::Hung => "hung",
        }
    }
}

/// A service failure and what the supervisor did about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Incident {
    /// Simulation time when the supervisor noticed, s (the plant's frame / 1 kHz).
    pub t_s: f64,
    /// The plant's frame at that moment.
    pub frame: u64,
    /// The service (`octo-controller`, …).
    pub service: String,
    /// `exited` (ended by itself), `killed` (by a signal), `hung` (no output for too many
    /// frames; the supervisor killed it).
    pub kind: IncidentKind,
    /// Exit status or the reason, readable.
    pub detail: String,
    /// `restarted`, `gave-up` (restart limit reached) or `fail-stop` (the plant: the run ends).
    pub action: IncidentAction,
    /// Frames between the service's last output before the failure and its first output
    /// after the restart (null when it never came back).
    pub outage_frames: Option<u64>,
    /// How the restarted service began: `warm` (from its checkpoint) or `cold` (from scratch:
    /// no checkpoint, or one refused); null when it was not restarted or never said.
    #[serde(default)]
    pub restart: Option<crate::messages::RestartKind>,
    /// A warm restart's checkpoint: the last frame whose step the loaded state includes.
    #[serde(default)]
    pub checkpoint_frame: Option<u64>,
}

/// Timing of one stage of a multi-process run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTiming {
    /// Process id of the stage's service.
    pub pid: u32,
    /// Frames it handled.
    pub frames: u64,
    /// Execution time per frame.
    pub exec_us: crate::messages::Percentiles,
    /// Period between successive frames.
    pub period_us: crate::messages::Percentiles,
    /// State published → this stage's output published (plant: → motor command received).
    pub latency_us: crate::messages::Percentiles,
    /// Wake-up lateness: its input published → this stage started on it (the allocator: the
    /// later of its two inputs). The plant: its ticks' lateness in real time (as
    /// `wakeup_lateness_us`), nothing in lockstep. Along the chain these are its serial
    /// wake-ups, which the end-to-end latency pays.
    #[serde(default)]
    pub wakeup_us: crate::messages::Percentiles,
    /// Real time: frames whose output this stage did not publish by its deadline (the plant:
    /// frames it started too late itself), as attributed by the plant.
    pub deadline_misses: u64,
    /// Incoming samples refused for NaN or infinity (last good value used).
    pub rejected_samples: u64,
}

/// The `timing` section of a multi-process run's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// Wall time from start to the plant's last frame, s.
    pub wall_s: f64,
    /// Frames per second of wall time.
    pub frames_per_s: f64,
    /// State published → motor command received by the plant.
    pub end_to_end_us: crate::messages::Percentiles,
    /// Real-time mode: lateness of every plant tick against its 1 ms schedule, catch-up
    /// ticks after a stall included.
    pub tick_lateness_us: Option<crate::messages::Percentiles>,
    /// Real-time mode: lateness of the plant ticks it slept for — cyclictest's measure.
    #[serde(default)]
    pub wakeup_lateness_us: Option<crate::messages::Percentiles>,
    /// Real-time mode: ticks whose time had passed before the plant got to them (caught up
    /// back to back after a stall).
    pub overruns: u64,
    /// Sum of every stage's deadline misses (real time; 0 in lockstep).
    pub deadline_misses: u64,
    /// Real time: frames the plant flew with the previous motor command because the frame's
    /// own had not arrived by the tick.
    #[serde(default)]
    pub commands_held: u64,
    /// Sum of every stage's refused samples.
    pub rejected_samples: u64,
    /// Per stage: `plant`, `controller`, `fdd`, `allocator`.
    pub stages: std::collections::BTreeMap<String, StageTiming>,
    /// How the services were scheduled: what was asked and what each got (read from the
    /// kernel when the run started). Absent in runs made before it was recorded.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub scheduling: Option<Scheduling>,
}

/// What scheduling a multi-process run asked for and what its services got.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Scheduling {
    /// The plant's SCHED_FIFO priority asked for (the other stages get lower ones, in the
    /// chain's order); None: normal scheduling asked (lockstep, or `--sched-other`).
    pub requested_fifo_priority: Option<i32>,
    /// Per stage (`plant`, `controller`, `fdd`, `allocator`): what it runs with.
    pub stages: std::collections::BTreeMap<String, StageScheduling>,
}

/// The scheduling one service runs with, as the kernel reports it.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct StageScheduling {
    /// `SCHED_FIFO`, `SCHED_RR`, `SCHED_OTHER`, `SCHED_BATCH`, `SCHED_IDLE`, or `unknown`
    /// (the process was gone or the kernel would not say).
    pub policy: String,
    /// Its real-time priority (0 under normal scheduling).
    pub priority: i32,
    /// True when its memory is locked (mlockall: no page faults in the loop).
    pub memory_locked: bool,
}

impl Scheduling {
    /// True when normal scheduling was asked, or every stage got SCHED_FIFO and locked memory.
    pub fn got_what_was_asked(&self) -> bool {
        self.requested_fifo_priority.is_none()
            || self
                .stages
                .values()
                .all(|s| s.policy == "SCHED_FIFO" && s.memory_locked)
    }

    /// One line: `plant SCHED_FIFO 80 locked, controller SCHED_FIFO 79 locked, …`.
    pub fn describe(&self) -> String {
        self.stages
            .iter()
            .map(|(name, s)| {
                let prio = if s.policy == "SCHED_FIFO" || s.policy == "SCHED_RR" {
                    format!(" {}", s.priority)
                } else {
                    String::new()
                };
                let locked = if s.memory_locked { " locked" } else { "" };
                format!("{name} {}{prio}{locked}", s.policy)
            })
            .collect::<Vec<_>>()
            .join(", ")
    }
}
