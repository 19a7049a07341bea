//! `octo inject`: sends an actuator fault to a live run; the plant applies it at a frame
//! boundary. The request is checked by [`Injection::new`], the same check the plant makes on
//! receipt.

use std::time::Duration;

use octo_supervisor::LiveRun;
use shared_types::messages::{INJECT_NOW, Injection, InjectionKind, topics};

use super::{CliError, OrCli, pick_run};

/// Arguments of `octo inject`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("fault").required(true).args(["loss", "noise_sigma", "clear"])))]
pub struct InjectArgs {
    /// Motor 1..=8 (numbering of docs/vehicle.md, "Motor numbering").
    #[arg(long)]
    pub motor: u32,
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

/// What every refusal says: a bad request is never sent.
const REFUSED: &str = "nothing was injected";

/// Builds the request, picks the run and sends it. A refused request or no such run is bad
/// input (exit 2, nothing sent); a run that cannot be reached is a failure (exit 1).
pub fn run_inject(args: InjectArgs) -> Result<(), CliError> {
    let (kind, value) = match (args.loss, args.noise_sigma, args.clear) {
        (Some(l), _, _) => (InjectionKind::Loss, l),
        (_, Some(n), _) => (InjectionKind::Noise, n),
        _ => (InjectionKind::Clear, 0.0),
    };
    let at_frame = match args.at_s {
        None => INJECT_NOW,
        Some(t) if t.is_finite() && t >= 0.0 => octo_model::frame_at_or_after(t),
        Some(t) => {
            return Err(format!("--at-s must be >= 0, got {t}")).or_bad_input(REFUSED);
        }
    };
    let seq = octo_runtime::clock::monotonic_ns();
    let request = Injection::new(seq, args.motor, kind, value, at_frame).or_bad_input(REFUSED)?;
    let run = pick_run(args.run.as_deref()).map_err(|e| e.into_cli(REFUSED, true))?;
    send(&run, request).or_failure(format!("cannot reach run {}", run.run_id))?;
    let when = args
        .at_s
        .map_or("at the next frame".to_string(), |t| format!("at t = {t} s"));
    println!(
        "injected into run {} ({} {}): motor {} {}",
        run.run_id, run.scenario, run.method, args.motor, when
    );
    Ok(())
}

/// Publishes `request` into the run's namespace and stays until the plant has taken it.
fn send(run: &LiveRun, request: Injection) -> anyhow::Result<()> {
    octo_runtime::bus::quiet_iceoryx2_logs();
    let bus = octo_runtime::bus::Bus::join(&run.namespace, "octo-inject")?;
    let out = bus.outbox(topics::INJECTION)?;
    out.send(request)?;
    // The sample lives in this publisher's memory: stay until the plant has taken it (it
    // polls every frame).
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}
