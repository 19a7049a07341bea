//! `octo sim`: flies a scenario in-process and writes its run folder.

use shared_types::flight::Flight;

use crate::sim::SimConfig;
use crate::{flight_log, output, sim};

use super::{CliError, OrCli, ScenarioArgs};

/// Arguments of `octo sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
}

/// Flies the scenario with [`sim::simulate`], writes the run folder, prints the summary.
pub fn run_sim(args: SimArgs) -> Result<(), CliError> {
    let args = args.common;
    let scenario = args.load_scenario()?;
    let method = scenario.method;
    tracing::info!(scenario = %scenario.name, %method, frames = scenario.frames(), "simulating in-process");
    let dir = args.run_dir(&scenario);
    let flight = Flight::of(&scenario);
    let result = if args.log.writes_mcap() {
        let (result, stats) =
            flight_log::simulate_logged(&flight, method, &SimConfig::default(), &dir)
                .or_failure("simulation could not run")?;
        tracing::info!(
            frames = stats.frames,
            messages = stats.messages,
            bytes = stats.bytes,
            "wrote flight.mcap"
        );
        result
    } else {
        sim::simulate_flight(&flight, method).or_failure("simulation could not start")?
    };
    output::write_run_folder(&dir, &result.summary, &result.timeseries, args.log).or_failure("")?;
    tracing::info!(run_folder = %dir.display(), "wrote run folder");
    if args.json {
        let json = serde_json::to_string_pretty(&result.summary)
            .or_failure("cannot render the summary as JSON")?;
        println!("{json}");
    } else {
        println!("{}", output::render_summary(&result.summary));
        println!("run folder {}", dir.display());
    }
    Ok(())
}
