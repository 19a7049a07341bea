//! Summary completion: the plant's record becomes `summary.json` with the supervisor's
//! `timing` section (from the services' final telemetry) and the incidents; a failed run gets
//! `failure.json` instead.

use std::collections::BTreeMap;

use octo_runtime::spec::{Mode, RunSpec};
use shared_types::messages::{Stage, Telemetry};
use shared_types::metrics::{Detection, Incident, Scheduling, StageTiming, Summary, Timing};
use shared_types::run_folder::{FailureReport, RunFolder};

use crate::children::Children;
use crate::error::SupervisorError;
use crate::link::Link;

/// Writes `failure.json` (the error and the incidents) into the run folder. The run has
/// failed already and its error is what is returned, so a failure to write is only logged.
pub(crate) fn write_failure(spec: &RunSpec, error: &SupervisorError, incidents: &[Incident]) {
    let report = FailureReport {
        error: error.to_string(),
        incidents: incidents.to_vec(),
    };
    if let Err(e) = RunFolder::at(&spec.run_dir).write_failure(&report) {
        tracing::warn!("{e}");
    }
}

/// Reads the plant's record, completes its summary with the timing and `incidents`, writes
/// `summary.json` and removes the record.
pub(crate) fn complete(
    spec: &RunSpec,
    link: &Link,
    children: &Children,
    scheduling: Option<Scheduling>,
    incidents: Vec<Incident>,
) -> Result<(Summary, Vec<Detection>), SupervisorError> {
    let folder = RunFolder::at(&spec.run_dir);
    let record = folder
        .read_plant_record()
        .map_err(SupervisorError::Record)?;
    let mut summary = record.summary;
    let mut timing = timing(spec, link, children, record.wall_s, summary.steps);
    timing.scheduling = scheduling;
    summary.timing = Some(timing);
    summary.incidents = incidents;
    let _ = std::fs::remove_file(folder.file(RunFolder::PLANT_RECORD));
    folder
        .write_summary(&summary)
        .map_err(SupervisorError::Summary)?;
    Ok((summary, record.detections))
}

/// The last telemetry of `stage`'s current instance. An instance that published none (it
/// died, or the run ended, before its first sample) has counted nothing: all zeros, by intent,
/// not as a stand-in for an error.
fn last_telemetry(link: &Link, stage: Stage) -> Telemetry {
    link.last_telemetry
        .get(&(stage as u32))
        .copied()
        .unwrap_or_else(Telemetry::default)
}

fn timing(spec: &RunSpec, link: &Link, children: &Children, wall_s: f64, steps: u64) -> Timing {
    let plant = last_telemetry(link, Stage::Plant);
    let mut stages = BTreeMap::new();
    // Status and telemetry the supervisor itself refused count with the stages' refusals.
    let mut rejected = link.refused;
    for stage in Stage::ALL {
        let t = last_telemetry(link, stage);
        // Refusals of instances that died still belong to the run.
        let lost: u64 = link
            .lost_telemetry
            .iter()
            .filter(|l| l.stage == stage as u32)
            .map(|l| l.rejected_samples)
            .sum();
        rejected += t.rejected_samples + lost;
        stages.insert(
            stage.name().to_string(),
            StageTiming {
                pid: children.pid(stage),
                frames: t.frames,
                exec_us: t.exec,
                period_us: t.period,
                latency_us: t.latency,
                wakeup_us: t.wakeup,
                deadline_misses: plant.attributed_misses[stage as usize],
                rejected_samples: t.rejected_samples + lost,
            },
        );
    }
    Timing {
        mode: spec.mode.name().to_string(),
        wall_s,
        frames_per_s: if wall_s > 0.0 {
            steps as f64 / wall_s
        } else {
            0.0
        },
        end_to_end_us: plant.latency,
        tick_lateness_us: (spec.mode == Mode::Realtime).then_some(plant.lateness),
        wakeup_lateness_us: (spec.mode == Mode::Realtime).then_some(plant.wakeup),
        overruns: plant.overruns,
        deadline_misses: plant.attributed_misses.iter().sum(),
        commands_held: plant.deadline_misses,
        rejected_samples: rejected,
        stages,
        scheduling: None,
    }
}
