//! `octo inject`: sends an actuator fault to a live run; the plant applies it at a frame
//! boundary. The request is checked by [`Injection::new`], the same check the plant makes on
//! receipt.

use std::time::{Duration, Instant};

use octo_runtime::bus::Bus;
use shared_types::messages::{INJECT_NOW, Injection, InjectionKind, StateSample, topics};

use super::{CliError, OrCli, pick_run};

/// Arguments of `octo inject`.
#[derive(Debug, clap::Args)]
#[command(group(clap::ArgGroup::new("fault").required(true).args(["loss", "noise_sigma", "clear"])))]
pub struct InjectArgs {
    /// Motor 1..=8 (numbering of docs/vehicle.md, "Motor numbering").
    #[arg(long)]
    pub motor: u32,
    /// Effectiveness loss, 0..=1 (1 = the rotor gives nothing).
    #[arg(long, value_name = "X", allow_negative_numbers = true)]
    pub loss: Option<f64>,
    /// Gaussian noise on the rotor's speed, σ in rad/s.
    #[arg(long, value_name = "S", allow_negative_numbers = true)]
    pub noise_sigma: Option<f64>,
    /// Clear every fault of the motor.
    #[arg(long)]
    pub clear: bool,
    /// Simulation time at which to apply it, s (default: the next frame). A time the run has
    /// passed is refused, with the run's time.
    #[arg(long, value_name = "T", allow_negative_numbers = true)]
    pub at_s: Option<f64>,
    /// The run (its id, as listed when several are live).
    #[arg(long, value_name = "ID")]
    pub run: Option<String>,
}

/// What every refusal says: a bad request is never sent.
const REFUSED: &str = "nothing was injected";

/// Builds the request, picks the run and sends it. A refused request, a time already past or
/// no such run is bad input (exit 2, nothing sent); a run that cannot be reached is a failure
/// (exit 1).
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
    let unreachable = || format!("cannot reach run {}", run.run_id);
    octo_runtime::bus::quiet_iceoryx2_logs();
    let bus = Bus::join(&run.namespace, "octo-inject").or_failure(unreachable())?;
    if let Some(t) = args.at_s {
        let now = newest_frame(&bus).or_failure(unreachable())?;
        check_not_past(t, at_frame, now).or_bad_input(REFUSED)?;
    }
    send(&bus, request).or_failure(unreachable())?;
    let when = args
        .at_s
        .map_or("at the next frame".to_string(), |t| format!("at t = {t} s"));
    println!(
        "injected into run {} ({} {}): motor {} {}",
        run.run_id, run.scenario, run.method, args.motor, when
    );
    Ok(())
}

/// Refuses a request for a frame the run has passed: `at_frame` (asked as `at_s`) before the
/// newest frame the plant published (`now`; none seen: nothing to refuse on).
pub fn check_not_past(at_s: f64, at_frame: u64, now: Option<u64>) -> Result<(), String> {
    match now {
        Some(now) if at_frame < now => Err(format!(
            "--at-s {at_s} is past: the run is at t = {:.3} s (frame {now}); leave --at-s out to inject at the next frame",
            now as f64 * octo_model::FRAME_PERIOD_S
        )),
        _ => Ok(()),
    }
}

/// The newest frame the plant has published, watched for up to [`WATCH`] (none: no state came,
/// e.g. a paused or finishing run).
fn newest_frame(bus: &Bus) -> anyhow::Result<Option<u64>> {
    let state = bus.inbox::<StateSample>(topics::STATE)?;
    let since = Instant::now();
    loop {
        if let Some(s) = state.latest()? {
            return Ok(Some(s.header.frame));
        }
        if since.elapsed() > WATCH {
            return Ok(None);
        }
        std::thread::sleep(Duration::from_millis(2));
    }
}

/// How long [`newest_frame`] waits for a state sample (the plant publishes one every frame).
const WATCH: Duration = Duration::from_millis(500);

/// Publishes `request` into the run's namespace and stays until the plant has taken it.
fn send(bus: &Bus, request: Injection) -> anyhow::Result<()> {
    let out = bus.outbox(topics::INJECTION)?;
    out.send(request)?;
    // The sample lives in this publisher's memory: stay until the plant has taken it (it
    // polls every frame).
    std::thread::sleep(Duration::from_millis(300));
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves a frame before the newest published one is refused with the run's time, and
    /// that the frame itself, a later one, or no state seen are not.
    #[test]
    fn a_time_already_past_is_refused_with_the_runs_time() {
        let err = check_not_past(0.2, 200, Some(5123)).unwrap_err();
        assert!(
            err.contains("0.2 is past") && err.contains("t = 5.123 s"),
            "{err}"
        );
        assert!(check_not_past(5.123, 5123, Some(5123)).is_ok());
        assert!(check_not_past(6.0, 6000, Some(5123)).is_ok());
        assert!(check_not_past(0.2, 200, None).is_ok());
    }
}
