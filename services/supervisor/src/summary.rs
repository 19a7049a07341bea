//! Summary completion: the plant's record becomes `summary.json` with the supervisor's
//! `timing` section (from the services' final telemetry) and the incidents; a failed run gets
//! `failure.json` instead.

use std::collections::BTreeMap;

use octo_runtime::spec::{Mode, RunSpec};
use serde::Deserialize;
use shared_types::messages::{Stage, Telemetry};
use shared_types::metrics::{Detection, Incident, StageTiming, Summary, Timing};

use crate::children::Children;
use crate::error::{RecordError, SupervisorError};
use crate::link::Link;

/// The plant's record file (see `octo-plant`).
pub const PLANT_RECORD_FILE: &str = "plant-record.json";

/// What the plant leaves in the run folder when it has finished.
#[derive(Debug, Deserialize)]
struct PlantRecord {
    summary: Summary,
    detections: Vec<Detection>,
    wall_s: f64,
}

/// Writes `failure.json` (the error and the incidents) into the run folder. The run has
/// failed already and its error is what is returned, so a failure to write is only logged.
pub(crate) fn write_failure(spec: &RunSpec, error: &SupervisorError, incidents: &[Incident]) {
    let path = spec.run_dir.join("failure.json");
    let report = serde_json::json!({ "error": error.to_string(), "incidents": incidents });
    match serde_json::to_string_pretty(&report) {
        Ok(text) => {
            if let Err(e) = std::fs::write(&path, text + "\n") {
                tracing::warn!("cannot write {}: {e}", path.display());
            }
        }
        Err(e) => tracing::warn!("cannot serialize the failure report: {e}"),
    }
}

/// Reads the plant's record, completes its summary with the timing and `incidents`, writes
/// `summary.json` and removes the record.
pub(crate) fn complete(
    spec: &RunSpec,
    link: &Link,
    children: &Children,
    incidents: Vec<Incident>,
) -> Result<(Summary, Vec<Detection>), SupervisorError> {
    let path = spec.run_dir.join(PLANT_RECORD_FILE);
    let record_error = |source| SupervisorError::Record {
        path: path.display().to_string(),
        source,
    };
    let text = std::fs::read_to_string(&path).map_err(|e| record_error(RecordError::Read(e)))?;
    let record: PlantRecord =
        serde_json::from_str(&text).map_err(|e| record_error(RecordError::Parse(e)))?;
    let mut summary = record.summary;
    summary.timing = Some(timing(spec, link, children, record.wall_s, summary.steps));
    summary.incidents = incidents;
    let _ = std::fs::remove_file(&path);
    let json = serde_json::to_string_pretty(&summary).map_err(|source| SupervisorError::Json {
        what: "summary.json",
        source,
    })?;
    std::fs::write(spec.run_dir.join("summary.json"), json + "\n").map_err(|source| {
        SupervisorError::RunDir {
            path: spec.run_dir.display().to_string(),
            source,
        }
    })?;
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
    let mut rejected = 0;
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
    }
}
