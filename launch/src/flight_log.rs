//! The flight log of in-process runs (`octo sim`): the simulator's frames into
//! `flight.mcap` through `octo-flightlog`, on the log's own thread.

use std::path::Path;

use octo_flightlog::record::Clocks;
use octo_flightlog::writer::{LogStats, LogThread, McapLog, QueuePolicy, WriteError};
use octo_flightlog::{Closing, FrameRecord, LogItem, RunInfo};
use shared_types::flight::Flight;
use shared_types::run_folder::RunFolder;
use shared_types::scenario::Method;

use crate::sim::{self, SimConfig, SimError, SimResult};

/// Why a logged simulation failed.
#[derive(Debug, thiserror::Error)]
pub enum LoggedSimError {
    #[error(transparent)]
    Sim(#[from] SimError),
    #[error(transparent)]
    Log(#[from] WriteError),
}

/// The run description a log carries (what `octo replay` rebuilds the stages from).
pub fn run_info(flight: &Flight, method: Method, mode: &str, config: &SimConfig) -> RunInfo {
    RunInfo {
        mode: mode.to_string(),
        method: method.name().to_string(),
        flight_json: serde_json::to_string(flight).unwrap_or_default(),
        scenario: flight.scenario.name.clone(),
        seed: flight.scenario.seed,
        // TOML, not JSON: settings may be infinite (no limit), which JSON cannot hold.
        fdd_toml: toml::to_string(&config.fdd).unwrap_or_default(),
        gains_toml: toml::to_string(&config.gains).unwrap_or_default(),
    }
}

/// Flies `flight` in-process and writes every frame into `dir/flight.mcap`.
pub fn simulate_logged(
    flight: &Flight,
    method: Method,
    config: &SimConfig,
    dir: &Path,
) -> Result<(SimResult, LogStats), LoggedSimError> {
    let folder = RunFolder::create(dir).map_err(|e| {
        LoggedSimError::Log(WriteError::Create {
            path: dir.to_path_buf(),
            source: std::io::Error::other(e.to_string()),
        })
    })?;
    let scenario = &flight.scenario;
    let log = McapLog::create(
        &folder.file(RunFolder::FLIGHT_LOG),
        run_info(flight, method, "in-process", config),
        scenario.vehicle,
        scenario.trajectory,
        scenario.duration_s,
        false,
    )?;
    let mut log = LogThread::start(log, QueuePolicy::Wait);
    let faults = flight_fault_events(flight);
    let mut next_fault = 0;
    let result = sim::simulate_flight_observing(flight, method, config, |o| {
        while let Some(e) = faults
            .get(next_fault)
            .filter(|e| e.frame <= o.plant.frame())
        {
            log.send(LogItem::Event(*e, 0));
            next_fault += 1;
        }
        let record = FrameRecord::of(
            o.plant,
            o.measured,
            Some(o.virtual_input),
            Some(o.estimate),
            Some(o.command),
            &o.command.rotor_speed_cmd_rad_s,
            None,
            Clocks::default(),
        );
        log.send(LogItem::Frame(record));
    });
    let result = match result {
        Ok(r) => r,
        Err(e) => {
            let _ = log.finish(Closing::default());
            return Err(e.into());
        }
    };
    let stats = log.finish(Closing {
        digest: result.summary.trajectory_digest.clone(),
        frames: result.summary.steps,
    })?;
    Ok((result, stats))
}

/// The flight's planned faults as the events the multi-process plant publishes when they
/// begin.
fn flight_fault_events(flight: &Flight) -> Vec<shared_types::messages::Event> {
    use shared_types::messages::{Event, EventKind, InjectionKind, Stage};
    let mut events = Vec::new();
    for f in &flight.faults {
        let base = Event {
            kind: EventKind::Fault.code(),
            stage: Stage::Plant.code(),
            frame: octo_model::frame_at_or_after(f.t_s),
            motor: u32::from(f.motor),
            ..Event::default()
        };
        if let Some(l) = f.loss {
            events.push(Event {
                code: InjectionKind::Loss.code(),
                value: l,
                ..base
            });
        }
        if let Some(n) = f.noise_sigma_rad_s {
            events.push(Event {
                code: InjectionKind::Noise.code(),
                value: n,
                ..base
            });
        }
    }
    events.sort_by_key(|e| e.frame);
    events
}
