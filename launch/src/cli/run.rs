//! `octo run`: flies a scenario multi-process under the supervisor.

use std::path::PathBuf;

use octo_runtime::realtime::DEFAULT_FIFO_PRIORITY;
use octo_runtime::spec::{Mode, Wait, WaitStrategy};
use octo_supervisor::{RunRequest, SupervisorError};

use crate::output;
use crate::progress;

use super::{CliError, OrCli, ScenarioArgs, interrupt_flag};

/// Arguments of `octo run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Lockstep (default) or real time at 1 kHz.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: Mode,
    /// How the stages wait for their inputs (default: spin in lockstep, block in real time).
    #[arg(long, value_enum)]
    pub wait: Option<Wait>,
    /// The plant's SCHED_FIFO priority (1-99), with locked memory; the controller, FDD and
    /// allocator get one less each, in that order. Real time asks for it by default (80;
    /// not with `--wait spin`); lockstep only when given. What the system refuses is reported (stderr, the summary's
    /// `timing.scheduling`) and the run goes on with normal scheduling.
    #[arg(long, value_name = "PRIO")]
    pub sched_fifo: Option<i32>,
    /// Normal scheduling (SCHED_OTHER), memory not locked: real time without asking for
    /// priority (e.g. on a shared machine).
    #[arg(long, conflicts_with = "sched_fifo")]
    pub sched_other: bool,
    /// Folder of the service binaries (default: next to this executable). One that lacks a
    /// service is refused (exit 2) before the run folder is made.
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
}

/// The plant's SCHED_FIFO priority a run asks for: `--sched-fifo` when given; in real time
/// with blocking waits (its default, or `--wait due`, whose polling is bounded)
/// [`DEFAULT_FIFO_PRIORITY`] unless `--sched-other`; otherwise none: spinning stages
/// (lockstep's default, or `--wait spin`) at real-time priority would starve the machine.
pub fn fifo_priority(
    mode: Mode,
    wait: Option<Wait>,
    sched_fifo: Option<i32>,
    sched_other: bool,
) -> Option<i32> {
    let blocks = matches!(
        WaitStrategy::resolve(wait, mode),
        WaitStrategy::Block | WaitStrategy::Due { .. }
    );
    match sched_fifo {
        Some(p) => Some(p),
        None => (mode == Mode::Realtime && blocks && !sched_other).then_some(DEFAULT_FIFO_PRIORITY),
    }
}

/// Runs the scenario through [`octo_supervisor::run`] until it ends or SIGINT/SIGTERM stops
/// it, then prints the summary.
pub fn run_multi(args: RunArgs) -> Result<(), CliError> {
    let scenario = args.common.load_scenario()?;
    if args.common.print_config(&scenario)? {
        return Ok(());
    }
    if let Some(p) = args.sched_fifo
        && !(1..=99).contains(&p)
    {
        return Err(CliError::bad_input(format!(
            "--sched-fifo must be 1..=99, got {p}"
        )));
    }
    let method = scenario.method;
    let mode = args.mode;
    let show_progress = progress::wanted(args.common.quiet);
    let request = RunRequest {
        out_dir: args.common.run_dir(&scenario)?,
        scenario,
        mode,
        bin_dir: args.bin_dir,
        wait: args.wait,
        sched_fifo_priority: fifo_priority(mode, args.wait, args.sched_fifo, args.sched_other),
        log: args.common.log,
        // The services' warnings would break the line: on stderr only errors, the rest in
        // the run folder's logs.
        services_stderr: show_progress.then(|| "error".to_string()),
    };
    let interrupt = interrupt_flag();
    let watch = show_progress.then(|| {
        watch_run::spawn(
            request.out_dir.clone(),
            request.scenario.frames(),
            request.scenario.duration_s,
        )
    });
    tracing::info!(scenario = %request.scenario.name, %method, mode = mode.name(), "running multi-process");
    let result = octo_supervisor::run(&request, interrupt);
    if let Some(w) = watch {
        w.stop();
    }
    let outcome = match result {
        Ok(outcome) => outcome,
        Err(e @ SupervisorError::Interrupted { .. }) => return Err(CliError::interrupted(e)),
        // An unsafe namespace root or a missing service binary (a bad --bin-dir): refused
        // before anything was started or written.
        Err(e @ (SupervisorError::RunsRoot(_) | SupervisorError::MissingBinary { .. })) => {
            return Err(e).or_bad_input("");
        }
        Err(e) => return Err(e).or_failure(""),
    };
    if !outcome.leftovers.is_empty() {
        tracing::warn!(leftovers = ?outcome.leftovers, "files of the run's namespace were left behind");
    }
    // What the services ran with, on stderr whatever stdout carries (a refusal was warned
    // about when the run started).
    if let Some(sc) = outcome
        .summary
        .timing
        .as_ref()
        .and_then(|t| t.scheduling.as_ref())
        .filter(|sc| sc.requested_fifo_priority.is_some())
    {
        eprintln!("scheduling: {}", sc.describe());
    }
    // The figure from the time series the plant wrote; a run that flew is not failed by it.
    let figure = if args.common.draws_figure() {
        match crate::figures::plot_run_folder(&outcome.run_dir) {
            Ok(path) => Some(path),
            Err(e) => {
                tracing::warn!(error = %e, "no figure drawn");
                None
            }
        }
    } else {
        None
    };
    if args.common.json {
        let json = output::summary_json(&outcome.summary, &outcome.run_dir)
            .or_failure("cannot render the summary as JSON")?;
        println!("{json}");
    } else {
        println!("{}", output::render_summary(&outcome.summary));
        println!(
            "{}",
            ScenarioArgs::folder_line(&outcome.run_dir, figure.as_deref())
        );
    }
    Ok(())
}

/// The progress line of `octo run`: a thread that attaches to the run as a monitor does
/// (read-only, dropping what it cannot keep up with) and draws what it sees.
mod watch_run {
    use std::path::PathBuf;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::thread::JoinHandle;
    use std::time::Duration;

    use crate::monitor::attach::{Source, state_for};
    use crate::progress::{Figures, Progress, REDRAW_PERIOD};

    /// The running watcher; [`Watch::stop`] ends it and clears the line.
    pub struct Watch {
        stop: Arc<AtomicBool>,
        thread: Option<JoinHandle<()>>,
    }

    impl Watch {
        pub fn stop(mut self) {
            self.stop.store(true, Ordering::Relaxed);
            if let Some(t) = self.thread.take() {
                let _ = t.join();
            }
        }
    }

    /// Starts watching the run whose folder is `run_dir` (found among the live runs once
    /// its supervisor announces it).
    pub fn spawn(run_dir: PathBuf, frames: u64, duration_s: f64) -> Watch {
        let stop = Arc::new(AtomicBool::new(false));
        let flag = Arc::clone(&stop);
        let thread = std::thread::Builder::new()
            .name("progress".to_string())
            .spawn(move || watch(&run_dir, frames, duration_s, &flag))
            .ok();
        Watch { stop, thread }
    }

    fn watch(run_dir: &std::path::Path, frames: u64, duration_s: f64, stop: &AtomicBool) {
        let wanted = run_dir
            .canonicalize()
            .unwrap_or_else(|_| run_dir.to_path_buf());
        let run = loop {
            if stop.load(Ordering::Relaxed) {
                return;
            }
            if let Some(r) = octo_supervisor::live_runs()
                .into_iter()
                .find(|r| r.run_dir.canonicalize().is_ok_and(|d| d == wanted))
            {
                break r;
            }
            std::thread::sleep(Duration::from_millis(50));
        };
        let Ok(source) = Source::attach(&run) else {
            return;
        };
        let mut state = state_for(&run);
        let mut progress = Progress::new(frames, true);
        while !stop.load(Ordering::Relaxed) {
            if source.poll(&mut state).is_ok() {
                let snap = state.snapshot();
                let v = &snap.vehicle;
                progress.draw(
                    v.frame,
                    Figures {
                        t_s: v.t_s,
                        duration_s,
                        error_m: v.error_m,
                        declared_mask: v
                            .failed_motors
                            .iter()
                            .filter(|m| (1..=8).contains(*m))
                            .fold(0u8, |mask, m| mask | 1 << (m - 1)),
                        misses: snap.stages.iter().map(|s| s.deadline_misses).sum(),
                        restarts: snap.stages.iter().map(|s| s.restarts).sum(),
                        ..Figures::default()
                    },
                );
            }
            if state.finished() {
                break;
            }
            std::thread::sleep(REDRAW_PERIOD);
        }
        progress.finish();
        // The supervisor may have removed the namespace already: iceoryx2 would warn about
        // every file of this node it no longer finds.
        octo_runtime::bus::quiet_iceoryx2_logs_after_the_run();
        drop(source);
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the defaults: real time asks for SCHED_FIFO 80, lockstep and spinning real
    /// time for nothing, `--sched-other` opts out, `--sched-fifo` wins everywhere.
    #[test]
    fn real_time_asks_for_priority_by_default_and_lockstep_does_not() {
        let (rt, ls) = (Mode::Realtime, Mode::Lockstep);
        assert_eq!(fifo_priority(rt, None, None, false), Some(80));
        assert_eq!(fifo_priority(rt, Some(Wait::Block), None, false), Some(80));
        assert_eq!(fifo_priority(rt, Some(Wait::Spin), None, false), None);
        assert_eq!(fifo_priority(rt, Some(Wait::Due), None, false), Some(80));
        assert_eq!(fifo_priority(rt, None, None, true), None);
        assert_eq!(fifo_priority(rt, None, Some(50), false), Some(50));
        assert_eq!(
            fifo_priority(rt, Some(Wait::Spin), Some(50), false),
            Some(50)
        );
        assert_eq!(fifo_priority(ls, None, None, false), None);
        assert_eq!(fifo_priority(ls, Some(Wait::Block), None, false), None);
        assert_eq!(fifo_priority(ls, None, Some(30), false), Some(30));
    }
}
