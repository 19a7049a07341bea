//! Flying a campaign: every planned flight in parallel (rayon, `jobs` workers), stopped
//! between flights by the interrupt flag ([`run_campaign`]), gathered in canonical order into
//! a [`CampaignResult`].

use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::Context;
use indicatif::ProgressBar;
use rayon::prelude::*;
use shared_types::scenario::Method;

use super::rows::{FaultRow, FlightRow, rows_of};
use super::spec::{CampaignIdentity, CampaignSpec, Shard};
use crate::flight_log;
use crate::sim::{self, SimConfig};

/// The flights of a campaign (or of one shard, or a merge of shards) and what it planned.
#[derive(Debug, Clone, PartialEq)]
pub struct CampaignResult {
    pub identity: CampaignIdentity,
    /// The shard flown ([`Shard::WHOLE`] for a whole campaign or a merge).
    pub shard: Shard,
    /// Flights planned (scenario × flight × method) in this shard.
    pub planned: u64,
    /// One row per flight flown, in canonical order.
    pub flights: Vec<FlightRow>,
    /// One row per fault of those flights, in canonical order (then fault order).
    pub faults: Vec<FaultRow>,
}

impl CampaignResult {
    /// True when every planned flight was flown.
    pub fn complete(&self) -> bool {
        self.flights.len() as u64 == self.planned
    }

    /// Puts the rows in canonical order: scenario and method by their campaign order, then
    /// flight index (a stable sort: each flight's faults keep their order).
    pub fn sort(&mut self) {
        let names = self.identity.scenario_names();
        let methods = self.identity.methods.clone();
        let key = |scenario: &str, k: u64, method: Method| {
            (
                names
                    .iter()
                    .position(|n| n == scenario)
                    .unwrap_or(usize::MAX),
                k,
                methods
                    .iter()
                    .position(|m| *m == method)
                    .unwrap_or(usize::MAX),
            )
        };
        self.flights
            .sort_by_key(|r| key(&r.scenario, r.flight, r.method));
        self.faults
            .sort_by_key(|r| key(&r.scenario, r.flight, r.method));
    }
}

/// Flies `spec`'s shard: the planned flights on `spec.jobs` workers; a flight not yet started
/// when `interrupt` is set is skipped (the result is then incomplete). `progress` advances by
/// one per flight flown. The rows come back in canonical order whatever the job count.
pub fn run_campaign(
    spec: &CampaignSpec,
    interrupt: &AtomicBool,
    progress: &ProgressBar,
) -> anyhow::Result<CampaignResult> {
    let plan = spec.plan();
    progress.set_length(plan.len() as u64);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(spec.jobs)
        .build()
        .context("cannot start the worker threads")?;
    let flown = pool.install(|| {
        plan.par_iter()
            .map(|p| -> anyhow::Result<Option<(FlightRow, Vec<FaultRow>)>> {
                if interrupt.load(Ordering::Relaxed) {
                    return Ok(None);
                }
                let name = &spec.scenarios[p.scenario_index].scenario.name;
                let flight = spec.flight(p);
                let folder = spec
                    .timeseries_dir
                    .as_ref()
                    .map(|dir| dir.join(format!("{name}-{}-{}", p.method, p.k)));
                let result = match folder.as_ref().filter(|_| spec.flight_logs) {
                    Some(folder) => SimConfig::of(&flight.scenario)
                        .map_err(anyhow::Error::from)
                        .and_then(|config| {
                            flight_log::simulate_logged(&flight, p.method, &config, folder)
                                .map(|(result, _)| result)
                                .map_err(anyhow::Error::from)
                        }),
                    None => sim::simulate_flight(&flight, p.method).map_err(anyhow::Error::from),
                }
                .with_context(|| format!("{name} flight {} with {}", p.k, p.method))?;
                if let Some(folder) = &folder {
                    std::fs::create_dir_all(folder)
                        .with_context(|| format!("cannot create {}", folder.display()))?;
                    let path = folder.join("timeseries.csv");
                    let file = std::fs::File::create(&path)
                        .with_context(|| format!("cannot create {}", path.display()))?;
                    result
                        .timeseries
                        .write_csv(std::io::BufWriter::new(file))
                        .with_context(|| format!("cannot write {}", path.display()))?;
                }
                progress.inc(1);
                progress.set_message(format!("{name} #{} {}", p.k, p.method));
                Ok(Some(rows_of(&result.summary, p.method, p.k)))
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    let mut result = CampaignResult {
        identity: spec.identity(),
        shard: spec.shard,
        planned: plan.len() as u64,
        flights: Vec::new(),
        faults: Vec::new(),
    };
    for (flight, faults) in flown.into_iter().flatten() {
        result.flights.push(flight);
        result.faults.extend(faults);
    }
    result.sort();
    Ok(result)
}
