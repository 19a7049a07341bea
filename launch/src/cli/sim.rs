//! `octo sim`: flies a scenario in-process and writes its run folder.

use shared_types::flight::Flight;

use octo_model::FRAME_PERIOD_S;
use octo_model::trajectory::Trajectory;
use shared_types::metrics::distance;

use crate::progress::{self, Figures, Progress};
use crate::sim::{Observation, SimConfig};
use crate::{figures, flight_log, output, sim};
use shared_types::run_folder::RunFolder;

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
    if args.print_config(&scenario)? {
        return Ok(());
    }
    let config = SimConfig::of(&scenario).or_bad_input("")?;
    let method = scenario.method;
    tracing::info!(scenario = %scenario.name, %method, frames = scenario.frames(), "simulating in-process");
    let dir = args.run_dir(&scenario)?;
    let flight = Flight::of(&scenario);
    let mut progress = Progress::new(scenario.frames(), progress::wanted(args.quiet));
    let trajectory = Trajectory::new(scenario.trajectory);
    let duration_s = scenario.duration_s;
    let mut observe = |o: &Observation<'_>| {
        let frame = o.plant.frame();
        // The clock is read once every 1000 frames, and only when the line is drawn.
        if frame.is_multiple_of(1000) && progress.due() {
            let t_s = frame as f64 * FRAME_PERIOD_S;
            let error_m = distance(&o.measured.position_m, &trajectory.at(t_s).position_m);
            progress.draw(
                frame,
                Figures {
                    t_s,
                    duration_s,
                    error_m,
                    declared_mask: o.estimate.failed_mask,
                    ..Figures::default()
                },
            );
        }
    };
    let result = if args.log.writes_mcap() {
        let (result, stats) =
            flight_log::simulate_logged_observing(&flight, method, &config, &dir, &mut observe)
                .or_failure("simulation could not run")?;
        tracing::info!(
            frames = stats.frames,
            messages = stats.messages,
            bytes = stats.bytes,
            "wrote flight.mcap"
        );
        result
    } else {
        sim::simulate_flight_observing(&flight, method, &config, &mut observe)
            .or_failure("simulation could not start")?
    };
    progress.finish();
    output::write_run_folder(&dir, &result.summary, &result.timeseries, args.log).or_failure("")?;
    tracing::info!(run_folder = %dir.display(), "wrote run folder");
    let figure = if args.draws_figure() {
        let path = dir.join(RunFolder::FIGURE);
        figures::write_run_figure(
            &path,
            &figures::run_title(&scenario.name, method.name()),
            &result.timeseries,
            method.has_fdd(),
        )
        .or_failure("")?;
        Some(path)
    } else {
        None
    };
    if args.json {
        let json = output::summary_json(&result.summary, &dir)
            .or_failure("cannot render the summary as JSON")?;
        println!("{json}");
    } else {
        println!("{}", output::render_summary(&result.summary));
        println!("{}", ScenarioArgs::folder_line(&dir, figure.as_deref()));
    }
    Ok(())
}
