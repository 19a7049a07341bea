//! The `octo` command line.

use std::path::PathBuf;

use anyhow::Context;
use clap::{Parser, Subcommand, ValueEnum};
use shared_types::scenario::{Method, Scenario};

use crate::{EXIT_BAD_INPUT, EXIT_FAILURE, EXIT_INTERRUPTED, output, sim};

/// octoftc: fault-tolerant flight control for a coaxial octorotor.
///
/// Runs the seed paper's scenarios (fault-free, partial-loss, total-loss, motor-noise; see
/// launch/scenarios/) with the passive super-twisting controller or the PID baseline, and
/// writes a run folder with summary.json and timeseries.csv.
#[derive(Debug, Parser)]
#[command(name = "octo", version, propagate_version = true)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run a scenario in-process (one process, as fast as possible: the reference result).
    Sim(SimArgs),
    /// Run a scenario multi-process: plant, controller, FDD and allocator as separate
    /// processes over iceoryx2 shared memory, under the supervisor.
    Run(RunArgs),
    /// Fly every method through the paper's four scenarios in-process (in parallel) and write
    /// the comparison table (Markdown and JSON) with each run's folder.
    Compare(CompareArgs),
    /// Attach read-only to a live run: every stage's health, the vehicle's state and the recent
    /// injections, faults and incidents.
    ///
    /// On a terminal it opens a full-screen view refreshed every interval (keys: q quit,
    /// p pause/resume); with --once, --follow or --json, or when stdout is not a terminal, it
    /// prints snapshots instead. The JSON fields are listed in the README ("Watching a live
    /// run"). Exit code 1 when there is no live run to attach to.
    Monitor(MonitorArgs),
    /// Inject an actuator fault into a running run (`octo run`, lockstep or real time): the
    /// plant applies it at a frame boundary and records it in the summary's `injections`.
    Inject(InjectArgs),
    /// Compare the trajectories of two run folders: largest position difference over the
    /// frames both recorded (e.g. a real-time run against its lockstep twin).
    Diff(DiffArgs),
    /// Regenerate the offline allocation table (all 256 failed-motor subsets) for the
    /// reference vehicle, or check that the stored one is current.
    AllocTable(AllocTableArgs),
}

/// Arguments of `octo monitor`.
#[derive(Debug, clap::Args)]
pub struct MonitorArgs {
    /// The run (its id, as listed when several are live).
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
    /// Print one snapshot and exit.
    #[arg(long, conflicts_with = "follow")]
    pub once: bool,
    /// Print a snapshot every interval until the run ends (instead of the full-screen view).
    #[arg(long)]
    pub follow: bool,
    /// JSON (one object per snapshot, one line each with --follow) instead of text.
    #[arg(long)]
    pub json: bool,
    /// Interval between snapshots or screen refreshes, ms (at least 50).
    #[arg(long, value_name = "MS", default_value_t = 250)]
    pub interval_ms: u64,
}

/// Arguments of `octo inject`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("fault").required(true).args(["loss", "noise_sigma", "clear"])))]
pub struct InjectArgs {
    /// Motor 1..=8 (numbering of the README).
    #[arg(long)]
    pub motor: u8,
    /// Effectiveness loss, 0..=1 (1 = the rotor gives nothing).
    #[arg(long, value_name = "X")]
    pub loss: Option<f64>,
    /// Gaussian noise on the rotor's speed, σ in rad/s.
    #[arg(long, value_name = "S")]
    pub noise_sigma: Option<f64>,
    /// Clear every fault of the motor.
    #[arg(long)]
    pub clear: bool,
    /// Simulation time at which to apply it, s (default: the next frame).
    #[arg(long, value_name = "T")]
    pub at_s: Option<f64>,
    /// The run (its id, as listed when several are live).
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
}

/// Arguments of `octo diff`.
#[derive(Debug, clap::Args)]
pub struct DiffArgs {
    /// First run folder (holds timeseries.csv).
    pub a: PathBuf,
    /// Second run folder.
    pub b: PathBuf,
}

/// Arguments of `octo alloc-table`.
#[derive(Debug, clap::Args)]
pub struct AllocTableArgs {
    /// File to write.
    #[arg(
        long,
        value_name = "FILE",
        default_value = "services/allocator/data/allocation-table.json"
    )]
    pub out: PathBuf,
    /// Do not write: exit 1 if the file differs from a fresh build.
    #[arg(long)]
    pub check: bool,
}

/// Execution mode of `octo run`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ModeArg {
    /// The plant waits for every frame's motor command: as fast as the chain allows,
    /// bit-identical to `octo sim`.
    Lockstep,
    /// The plant ticks on absolute 1 ms deadlines; late stages are deadline misses.
    Realtime,
}

/// How stages wait for input in `octo run`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum WaitArg {
    /// Poll and yield (lowest latency, busy CPUs; lockstep default).
    Spin,
    /// Block on iceoryx2 events (about 0 % CPU; real-time default).
    Block,
}

/// Arguments of `octo run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
    /// Lockstep (default) or real time at 1 kHz.
    #[arg(long, value_enum, default_value = "lockstep")]
    pub mode: ModeArg,
    /// How the stages wait for their inputs (default: spin in lockstep, block in real time).
    #[arg(long, value_enum)]
    pub wait: Option<WaitArg>,
    /// Ask for SCHED_FIFO at this priority (1-99) and locked memory; refused requests are
    /// reported and the run goes on with normal scheduling.
    #[arg(long, value_name = "PRIO")]
    pub sched_fifo: Option<i32>,
    /// Folder of the service binaries (default: next to this executable).
    #[arg(long, value_name = "DIR")]
    pub bin_dir: Option<PathBuf>,
}

/// Arguments of `octo compare`.
#[derive(Debug, clap::Args)]
pub struct CompareArgs {
    /// Folder for the comparison and the run folders (default: runs/compare-<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Folder holding fault-free.toml, partial-loss.toml, total-loss.toml, motor-noise.toml.
    #[arg(long, value_name = "DIR", default_value = "launch/scenarios")]
    pub scenarios: PathBuf,
    /// Also replace the generated results block of this README (between its markers).
    #[arg(long, value_name = "FILE")]
    pub readme: Option<PathBuf>,
    /// Override every scenario's duration, s (faults after it are dropped).
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// No progress bar.
    #[arg(long)]
    pub quiet: bool,
}

/// Method names accepted on the command line.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum MethodArg {
    /// PID baseline (PD position loop, PID altitude and attitude, fixed allocation).
    Pid,
    /// Passive FTC: super-twisting sliding mode on z, roll, pitch, yaw, fixed allocation.
    Sta,
    /// Active FTC: PID position, PD attitude, Thau FDD, weighted pseudo-inverse (eq. 28).
    AftcOnline,
    /// Active FTC: PID position, PD attitude, Thau FDD, precomputed allocation table.
    AftcOffline,
    /// Hybrid FTC: STA robustness plus FDD-driven, saturation-aware reallocation.
    Hybrid,
}

impl From<MethodArg> for Method {
    fn from(m: MethodArg) -> Self {
        match m {
            MethodArg::Pid => Method::Pid,
            MethodArg::Sta => Method::Sta,
            MethodArg::AftcOnline => Method::AftcOnline,
            MethodArg::AftcOffline => Method::AftcOffline,
            MethodArg::Hybrid => Method::Hybrid,
        }
    }
}

/// Arguments of `octo sim`.
#[derive(Debug, clap::Args)]
pub struct SimArgs {
    #[command(flatten)]
    pub common: ScenarioArgs,
}

/// What `octo sim` and `octo run` share: the scenario, the method, the output.
#[derive(Debug, clap::Args)]
pub struct ScenarioArgs {
    /// Scenario file (TOML), e.g. launch/scenarios/total-loss.toml.
    #[arg(long, short = 's', value_name = "FILE")]
    pub scenario: PathBuf,
    /// Control method; overrides the scenario's `method`.
    #[arg(long, short = 'm', value_enum)]
    pub method: Option<MethodArg>,
    /// Print only the summary JSON on stdout (logs stay on stderr).
    #[arg(long)]
    pub json: bool,
    /// Run folder to write (default: runs/<scenario>-<method>-<UTC time>/).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Override the scenario's duration, s (faults after it are dropped).
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
}

/// Runs the command line; returns the process exit code.
pub fn run(cli: Cli) -> i32 {
    match cli.command {
        Command::Sim(args) => run_sim(args),
        Command::Run(args) => run_multi(args),
        Command::Compare(args) => run_compare(args),
        Command::AllocTable(args) => run_alloc_table(args),
        Command::Diff(args) => run_diff(args),
        Command::Inject(args) => run_inject(args),
        Command::Monitor(args) => run_monitor(args),
    }
}

/// The live run named by `id`, or the only one; else an error message listing them.
fn pick_run(id: Option<&String>) -> Result<octo_supervisor::LiveRun, String> {
    let runs = octo_supervisor::live_runs();
    match (id, runs.len()) {
        (Some(id), _) => runs
            .into_iter()
            .find(|r| &r.run_id == id)
            .ok_or_else(|| format!("no live run {id}")),
        (None, 0) => Err("no live run (start one with `octo run`)".to_string()),
        (None, 1) => runs
            .into_iter()
            .next()
            .ok_or_else(|| "no live run".to_string()),
        (None, _) => {
            let list: Vec<String> = runs
                .iter()
                .map(|r| format!("  {}  {} {} {}", r.run_id, r.scenario, r.method, r.mode))
                .collect();
            Err(format!(
                "several live runs; pick one with --run ID:\n{}",
                list.join("\n")
            ))
        }
    }
}

fn run_monitor(args: MonitorArgs) -> i32 {
    use std::io::IsTerminal as _;
    let run = match pick_run(args.run.as_ref()) {
        Ok(r) => r,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_FAILURE;
        }
    };
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, std::sync::Arc::clone(&interrupt));
    }
    let interval = std::time::Duration::from_millis(args.interval_ms.max(50));
    let scripted = args.once || args.follow || args.json || !std::io::stdout().is_terminal();
    let result = if scripted {
        crate::monitor::attach::print(&run, args.once, args.json, interval, &interrupt)
    } else {
        crate::monitor::attach::tui(&run, interval, &interrupt)
    };
    match result {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: cannot follow run {}: {e:#}", run.run_id);
            EXIT_FAILURE
        }
    }
}

fn run_inject(args: InjectArgs) -> i32 {
    use shared_types::messages::{
        INJECT_CLEAR, INJECT_LOSS, INJECT_NOISE, INJECT_NOW, Injection, service_names,
    };
    let bad = |msg: String| {
        eprintln!("error: {msg}; nothing was injected");
        EXIT_BAD_INPUT
    };
    if !(1..=8).contains(&args.motor) {
        return bad(format!("--motor must be 1..=8, got {}", args.motor));
    }
    if let Some(l) = args.loss
        && !(l.is_finite() && (0.0..=1.0).contains(&l))
    {
        return bad(format!("--loss must be within 0..=1, got {l}"));
    }
    if let Some(n) = args.noise_sigma
        && !(n.is_finite() && n >= 0.0)
    {
        return bad(format!("--noise-sigma must be >= 0, got {n}"));
    }
    if let Some(t) = args.at_s
        && !(t.is_finite() && t >= 0.0)
    {
        return bad(format!("--at-s must be >= 0, got {t}"));
    }
    let run = match pick_run(args.run.as_ref()) {
        Ok(r) => r,
        Err(e) => return bad(e),
    };
    let (kind, value) = match (args.loss, args.noise_sigma, args.clear) {
        (Some(l), _, _) => (INJECT_LOSS, l),
        (_, Some(n), _) => (INJECT_NOISE, n),
        _ => (INJECT_CLEAR, 0.0),
    };
    let at_frame = args.at_s.map_or(INJECT_NOW, octo_model::frame_at_or_after);
    let send = || -> anyhow::Result<()> {
        octo_runtime::bus::quiet_iceoryx2_logs();
        let bus = octo_runtime::bus::Bus::join(&run.namespace, "octo-inject")?;
        let out = bus.outbox::<Injection>(service_names::INJECTION)?;
        out.send(Injection {
            seq: octo_runtime::clock::monotonic_ns(),
            motor: u32::from(args.motor),
            kind,
            value,
            at_frame,
        })?;
        // The sample lives in this publisher's memory: stay until the plant has taken it (it
        // polls every frame).
        std::thread::sleep(std::time::Duration::from_millis(300));
        Ok(())
    };
    match send() {
        Ok(()) => {
            let when = args
                .at_s
                .map_or("at the next frame".to_string(), |t| format!("at t = {t} s"));
            println!(
                "injected into run {} ({} {}): motor {} {}",
                run.run_id, run.scenario, run.method, args.motor, when
            );
            0
        }
        Err(e) => {
            eprintln!("error: cannot reach run {}: {e:#}", run.run_id);
            EXIT_FAILURE
        }
    }
}

fn run_diff(args: DiffArgs) -> i32 {
    match crate::output::trajectory_difference(&args.a, &args.b) {
        Ok(d) => {
            println!(
                "{} frames in common; largest position difference {:.6} m at t = {:.3} s; mean {:.6} m",
                d.frames, d.max_m, d.max_at_s, d.mean_m
            );
            0
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_BAD_INPUT
        }
    }
}

fn run_alloc_table(args: AllocTableArgs) -> i32 {
    let table = octo_allocator::table::AllocationTable::build(
        &octo_model::params::VehicleParams::default(),
    );
    let text = table.to_file_text();
    let controllable = table.entries.iter().filter(|e| e.controllable).count();
    if args.check {
        return match std::fs::read_to_string(&args.out) {
            Ok(stored) if stored == text => {
                println!(
                    "{} is current ({controllable} of 256 subsets controllable)",
                    args.out.display()
                );
                0
            }
            Ok(_) => {
                eprintln!(
                    "error: {} differs from a fresh build; run `octo alloc-table`",
                    args.out.display()
                );
                EXIT_FAILURE
            }
            Err(e) => {
                eprintln!("error: cannot read {}: {e}", args.out.display());
                EXIT_BAD_INPUT
            }
        };
    }
    match std::fs::write(&args.out, text) {
        Ok(()) => {
            println!(
                "wrote {} ({controllable} of 256 subsets controllable)",
                args.out.display()
            );
            0
        }
        Err(e) => {
            eprintln!("error: cannot write {}: {e}", args.out.display());
            EXIT_FAILURE
        }
    }
}

fn run_compare(args: CompareArgs) -> i32 {
    let mut scenarios = match crate::compare::load_paper_scenarios(&args.scenarios) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e:#}");
            return EXIT_BAD_INPUT;
        }
    };
    if let Some(d) = args.duration_s {
        for s in &mut scenarios {
            s.duration_s = d;
            s.faults.retain(|f| f.t_s <= d);
            if let Err(e) = s.validate() {
                eprintln!("error: --duration-s: {e}");
                return EXIT_BAD_INPUT;
            }
        }
    }
    match compare_and_write(&args, &scenarios) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_FAILURE
        }
    }
}

fn compare_and_write(args: &CompareArgs, scenarios: &[Scenario]) -> anyhow::Result<()> {
    use crate::compare;
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| output::default_run_dir("compare", "all"));
    std::fs::create_dir_all(&out).with_context(|| format!("cannot create {}", out.display()))?;
    let entries = compare::run_all(scenarios, &Method::ALL, &out, args.quiet)?;
    let helix = scenarios
        .iter()
        .find(|s| s.name == "fault-free")
        .context("the fault-free scenario is needed for the isolation campaign")?;
    let isolation = if args.duration_s.is_some_and(|d| d < 135.0) {
        Vec::new()
    } else {
        compare::isolation_campaign(helix, args.quiet)?
    };
    let total_loss = scenarios
        .iter()
        .find(|s| s.name == "total-loss")
        .context("the total-loss scenario is needed for the cost measurement and the scores")?;
    let costs = compare::measure_costs(total_loss, args.quiet)?;
    let scores = compare::score(&entries, "total-loss", &costs);
    let tables = format!(
        "### Every method, every scenario\n\n{}\n### Isolation campaign: each motor fails alone (total loss) at {} s and {} s of the helix\n\n{}\n### Computation cost per frame (in-process, one flight at a time, fastest of {})\n\n{}\n### Table III, measured (rule in `launch/src/compare.rs`)\n\n{}",
        compare::markdown_table(&entries),
        compare::ISOLATION_TIMES_S[0],
        compare::ISOLATION_TIMES_S[1],
        compare::isolation_table(&isolation),
        compare::COST_REPEATS,
        compare::cost_table(&costs),
        compare::score_table(&scores),
    );
    std::fs::write(out.join("comparison.md"), &tables)?;
    let json = serde_json::json!({ "entries": entries, "isolation": isolation, "costs": costs, "scores": scores });
    std::fs::write(
        out.join("comparison.json"),
        serde_json::to_string_pretty(&json)? + "\n",
    )?;
    if let Some(readme) = &args.readme {
        let text = std::fs::read_to_string(readme)
            .with_context(|| format!("cannot read {}", readme.display()))?;
        let figures_dir = readme
            .parent()
            .unwrap_or(std::path::Path::new("."))
            .join("docs")
            .join("figures");
        std::fs::create_dir_all(&figures_dir)?;
        let mut links = String::new();
        for (scenario, method) in README_FIGURES {
            let name = format!("{scenario}-{method}");
            std::fs::copy(
                out.join(&name).join("figure.svg"),
                figures_dir.join(format!("{name}.svg")),
            )
            .with_context(|| format!("cannot copy the figure of {name}"))?;
            links.push_str(&format!(
                "![{scenario} flown by {method}](docs/figures/{name}.svg)\n\n"
            ));
        }
        let block = format!(
            "Measured with `octo compare --readme README.md` (octo {}; 400 s flights, seed 1):\n\n{tables}\n{links}",
            env!("CARGO_PKG_VERSION")
        );
        std::fs::write(readme, compare::splice_readme(&text, &block)?)?;
    }
    println!("{tables}");
    println!("comparison written to {}", out.display());
    Ok(())
}

/// The runs whose figures the README shows.
const README_FIGURES: [(&str, &str); 3] = [
    ("total-loss", "sta"),
    ("total-loss", "aftc-online"),
    ("total-loss", "hybrid"),
];

fn load_scenario(path: &std::path::Path, duration_s: Option<f64>) -> Result<Scenario, String> {
    let mut scenario = Scenario::load(path).map_err(|e| e.to_string())?;
    if let Some(d) = duration_s {
        scenario.duration_s = d;
        scenario.faults.retain(|f| f.t_s <= d);
        scenario
            .validate()
            .map_err(|e| format!("--duration-s: {e}"))?;
    }
    Ok(scenario)
}

fn run_multi(args: RunArgs) -> i32 {
    use octo_runtime::spec::{Mode, WaitStrategy};
    let mut scenario = match load_scenario(&args.common.scenario, args.common.duration_s) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    if let Some(p) = args.sched_fifo
        && !(1..=99).contains(&p)
    {
        eprintln!("error: --sched-fifo must be 1..=99, got {p}");
        return EXIT_BAD_INPUT;
    }
    let method = args.common.method.map_or(scenario.method, Method::from);
    scenario.method = method;
    let mode = match args.mode {
        ModeArg::Lockstep => Mode::Lockstep,
        ModeArg::Realtime => Mode::Realtime,
    };
    let out_dir = args
        .common
        .out
        .unwrap_or_else(|| output::default_run_dir(&scenario.name, method.name()));
    let request = octo_supervisor::RunRequest {
        scenario,
        method,
        mode,
        out_dir,
        bin_dir: args.bin_dir,
        wait: args.wait.map(|w| match w {
            WaitArg::Spin => WaitStrategy::SpinYield { spin_us: 20_000 },
            WaitArg::Block => WaitStrategy::Block,
        }),
        sched_fifo_priority: args.sched_fifo,
    };
    let interrupt = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        let _ = signal_hook::flag::register(sig, std::sync::Arc::clone(&interrupt));
    }
    tracing::info!(scenario = %request.scenario.name, %method, mode = mode.name(), "running multi-process");
    match octo_supervisor::run(&request, interrupt) {
        Ok(outcome) => {
            if !outcome.leftovers.is_empty() {
                tracing::warn!(leftovers = ?outcome.leftovers, "files of the run's namespace were left behind");
            }
            if args.common.json {
                println!(
                    "{}",
                    serde_json::to_string_pretty(&outcome.summary).unwrap_or_default()
                );
            } else {
                println!("{}", output::render_summary(&outcome.summary));
                println!("run folder {}", outcome.run_dir.display());
            }
            0
        }
        Err(e @ octo_supervisor::SupervisorError::Interrupted { .. }) => {
            eprintln!("{e}");
            EXIT_INTERRUPTED
        }
        Err(e) => {
            eprintln!("error: {e}");
            EXIT_FAILURE
        }
    }
}

fn run_sim(args: SimArgs) -> i32 {
    let args = args.common;
    let scenario = match load_scenario(&args.scenario, args.duration_s) {
        Ok(s) => s,
        Err(e) => {
            eprintln!("error: {e}");
            return EXIT_BAD_INPUT;
        }
    };
    let method = args.method.map_or(scenario.method, Method::from);
    match sim_and_write(&scenario, method, args.out, args.json) {
        Ok(()) => 0,
        Err(e) => {
            eprintln!("error: {e:#}");
            EXIT_FAILURE
        }
    }
}

fn sim_and_write(
    scenario: &Scenario,
    method: Method,
    out: Option<PathBuf>,
    json: bool,
) -> anyhow::Result<()> {
    tracing::info!(scenario = %scenario.name, %method, frames = scenario.frames(), "simulating in-process");
    let result = sim::simulate(scenario, method).context("simulation could not start")?;
    let dir = out.unwrap_or_else(|| output::default_run_dir(&scenario.name, method.name()));
    output::write_run_folder(&dir, &result.summary, &result.timeseries)?;
    tracing::info!(run_folder = %dir.display(), "wrote run folder");
    if json {
        println!("{}", serde_json::to_string_pretty(&result.summary)?);
    } else {
        println!("{}", output::render_summary(&result.summary));
        println!("run folder {}", dir.display());
    }
    Ok(())
}
