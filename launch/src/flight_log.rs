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
    simulate_logged_observing(flight, method, config, dir, |_| {})
}

/// [`simulate_logged`], handing every frame to `observe` too (`octo sim`'s progress line).
pub fn simulate_logged_observing(
    flight: &Flight,
    method: Method,
    config: &SimConfig,
    dir: &Path,
    mut observe: impl FnMut(&sim::Observation<'_>),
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
        observe(o);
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

/// The flight's 10 ms time series rebuilt from its log (the truth, the stages' samples and the
/// rotors), in the layout of `timeseries.csv`: what [`crate::figures`] draws.
pub fn timeseries_of(log: &octo_flightlog::reader::FlightLog) -> crate::timeseries::Timeseries {
    use crate::timeseries::{COLUMNS, Timeseries, TimeseriesRow};
    use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
    let mut out = Timeseries::with_capacity(log.frames.len() / 10 + 1);
    for (k, f) in log.frames.iter().enumerate().step_by(10) {
        let (Some(x), Some(u), Some(e)) = (f.truth, f.virtual_input, f.estimate) else {
            continue;
        };
        let mut r = [0.0; COLUMNS];
        let p = x.position_m;
        let error_m = (0..3)
            .map(|i| (p[i] - u.position_ref_m[i]).powi(2))
            .sum::<f64>()
            .sqrt();
        let [roll, pitch, _] = x.attitude_rad;
        let head = [
            k as f64 * FRAME_PERIOD_S,
            p[0],
            p[1],
            p[2],
            u.position_ref_m[0],
            u.position_ref_m[1],
            u.position_ref_m[2],
            error_m,
            x.velocity_m_s[0],
            x.velocity_m_s[1],
            x.velocity_m_s[2],
            x.attitude_rad[0],
            x.attitude_rad[1],
            x.attitude_rad[2],
            u.attitude_ref_rad[0],
            u.attitude_ref_rad[1],
            u.attitude_ref_rad[2],
            x.body_rate_rad_s[0],
            x.body_rate_rad_s[1],
            x.body_rate_rad_s[2],
            u.thrust_n,
            u.torque_n_m[0],
            u.torque_n_m[1],
            u.torque_n_m[2],
            (roll.cos() * pitch.cos()).clamp(-1.0, 1.0).acos(),
            k as f64,
        ];
        r[..26].copy_from_slice(&head);
        let applied = f.applied_rad_s.unwrap_or([f64::NAN; ROTOR_COUNT]);
        let eta = f.effectiveness.unwrap_or([f64::NAN; ROTOR_COUNT]);
        for i in 0..ROTOR_COUNT {
            r[26 + i] = x.rotor_speed_rad_s[i];
            r[26 + ROTOR_COUNT + i] = applied[i];
            r[26 + 2 * ROTOR_COUNT + i] = eta[i];
        }
        let tail = 26 + 3 * ROTOR_COUNT;
        r[tail..tail + 3].copy_from_slice(&e.residual_rad);
        r[tail + 3..tail + 6].copy_from_slice(&e.threshold_rad);
        r[tail + 6] = f64::from(e.failed_mask);
        out.push(TimeseriesRow(r));
    }
    out
}
