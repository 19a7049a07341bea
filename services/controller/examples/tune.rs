//! How the inner-loop poles of `src/gains.rs` were chosen — rerun it to check:
//!
//! ```text
//! CARGO_TARGET_DIR=… cargo run --release -p octo-controller --example tune
//! CARGO_TARGET_DIR=… cargo run --release -p octo-controller --example tune -- sta 8 18
//! ```
//!
//! The second form scores one setting (ω_z, ω_att in rad/s) on the same training flights
//! and prints its line of the table (the guarded objective needs the grid, so it is "—").
//!
//! One rule, one budget, one objective for every inner loop (`docs/controller.md`):
//! - **Rule:** each inner loop is placed by its linearisation, one pole ω for z and one for
//!   roll, pitch and yaw (`Gains::from_poles`): `pid` and `sta` at a triple pole −ω, the
//!   active methods' PD at a double pole −ω.
//! - **Budget:** the same grid for every method, [`OMEGA_Z`] × [`OMEGA_ATTITUDE`] = 70
//!   settings, each flown on the same training flights.
//! - **Training flights** (never the evaluated ones — the 1-5-3-7 total-loss sequence and
//!   campaign-seed-1 worlds): [`REALISTIC_FLIGHTS`] realistic-world fault-free helices of
//!   [`REALISTIC_S`] s, world k drawn from `flight_seed(7, "tune-realistic-fault-free", k)`,
//!   the ideal world's total losses of motors 2, 6, 4, 8 at 8, 16, 24, 32 s of a 40 s helix,
//!   and that total-loss sequence in [`REALISTIC_LOSS_FLIGHTS`] realistic worlds
//!   (`flight_seed(7, "tune-realistic-total-loss-2648", k)`).
//! - **Objective** (smaller is better): 10 per crash + the mean over the realistic flights
//!   (both kinds) of their maximum tracking error (m, capped at 10; a crashed flight counts
//!   10) + 10 × the ideal total-loss flight's maximum tracking error (m) + 10 × the mean rail
//!   fraction of the realistic fault-free flights (the share of frames with a motor command
//!   at 0 or at full speed: a loop that chatters rail to rail pays for it even when it
//!   tracks). The 10 × weights the ideal-world deviation (a few cm) and a 5 % rail fraction
//!   like the realistic errors (a few tenths of a metre).
//!
//! - **Margin guard:** the chosen setting is the one whose *guarded* objective — the worst
//!   objective of the setting and its grid neighbours (one step in ω_z or ω_att) — is smallest,
//!   so a setting one grid step from a cliff (a neighbour that crashes) is not chosen.
//!
//! `sta` is tuned as `sta` (and `hybrid` inherits its gains), `pid` as `pid`, the PD as
//! `aftc-online`. Prints every setting's score and the chosen poles, and whether any chosen
//! value sits on a grid edge. Flies the settings on two threads (a few minutes per method).

use octo::sim::{SimConfig, simulate_flight_with};
use octo_controller::gains::Gains;
use shared_types::flight::{Flight, flight_seed};
use shared_types::scenario::{Method, Scenario};

/// z poles, rad/s.
const OMEGA_Z: [f64; 7] = [4.0, 6.0, 8.0, 11.0, 15.0, 20.0, 27.0];
/// Roll, pitch and yaw poles, rad/s.
const OMEGA_ATTITUDE: [f64; 10] = [8.0, 10.0, 12.0, 14.0, 16.0, 18.0, 20.0, 22.0, 25.0, 30.0];
/// Realistic training worlds per setting.
const REALISTIC_FLIGHTS: u64 = 6;
/// Realistic 2-6-4-8 total-loss training worlds per setting.
const REALISTIC_LOSS_FLIGHTS: u64 = 3;
/// Length of each realistic fault-free training flight, s.
const REALISTIC_S: f64 = 100.0;
/// The training campaign seed (evaluation uses 1).
const TRAINING_SEED: u64 = 7;

const REALISTIC: &str = "name = 'tune-realistic-fault-free'\nduration_s = 100.0\n\
    [trajectory]\nkind = 'helix'\n[world]\nprofile = 'realistic'\n";
const TOTAL_LOSS: &str = "name = 'tune-total-loss-2648'\nduration_s = 40.0\n[trajectory]\nkind = 'helix'\n\
    [[faults]]\nt_s = 8.0\nmotor = 2\nloss = 1.0\n[[faults]]\nt_s = 16.0\nmotor = 6\nloss = 1.0\n\
    [[faults]]\nt_s = 24.0\nmotor = 4\nloss = 1.0\n[[faults]]\nt_s = 32.0\nmotor = 8\nloss = 1.0\n";

/// The 2-6-4-8 sequence in the realistic world.
fn realistic_total_loss() -> String {
    TOTAL_LOSS.replace("tune-total-loss-2648", "tune-realistic-total-loss-2648")
        + "[world]\nprofile = 'realistic'\n"
}

/// The gains of `method` with the poles (z, attitude); the others' stay shipped.
fn gains_for(method: Method, poles: [f64; 2]) -> Gains {
    let d = Gains::default();
    let p = Gains::from_poles(poles, poles, poles);
    match method {
        Method::Sta | Method::Hybrid => Gains { sta: p.sta, ..d },
        Method::Pid => Gains { pid: p.pid, ..d },
        _ => Gains { pd: p.pd, ..d },
    }
}

/// (objective, crashes, mean realistic max error, total-loss max error, mean fault-free rail
/// fraction).
fn score(
    method: Method,
    gains: Gains,
    realistic: &[Flight],
    total_loss: &Flight,
) -> anyhow::Result<(f64, u32, f64, f64, f64)> {
    let config = SimConfig {
        gains,
        ..SimConfig::default()
    };
    let mut crashes = 0;
    let mut sum = 0.0;
    let mut rail = 0.0;
    for f in realistic {
        let s = simulate_flight_with(f, method, &config)?.summary;
        if f.faults.is_empty() {
            rail += s.actuation.rail_fraction / REALISTIC_FLIGHTS as f64;
        }
        if s.crashed {
            crashes += 1;
            sum += 10.0;
        } else {
            sum += s.tracking.max_error_m.min(10.0);
        }
    }
    let mean = sum / realistic.len() as f64;
    let t = simulate_flight_with(total_loss, method, &config)?.summary;
    let loss_err = if t.crashed {
        crashes += 1;
        10.0
    } else {
        t.tracking.max_error_m.min(10.0)
    };
    Ok((
        10.0 * f64::from(crashes) + mean + 10.0 * loss_err + 10.0 * rail,
        crashes,
        mean,
        loss_err,
        rail,
    ))
}

fn main() -> anyhow::Result<()> {
    const USAGE: &str = "usage: tune [all|sta|pid|pd] [ω_z ω_att]";
    let args: Vec<String> = std::env::args().skip(1).collect();
    let methods: Vec<Method> = match args.first().map(String::as_str) {
        None | Some("all") => vec![Method::Sta, Method::Pid, Method::AftcOnline],
        Some("sta") => vec![Method::Sta],
        Some("pid") => vec![Method::Pid],
        Some("pd") => vec![Method::AftcOnline],
        Some(other) => anyhow::bail!("{USAGE}, not {other}"),
    };
    // One setting instead of the grid: `tune sta 8 18` scores ω_z = 8, ω_att = 18 rad/s.
    let one: Option<[f64; 2]> = match &args[..] {
        [_, wz, wa] => {
            let pole = |v: &str| -> anyhow::Result<f64> {
                match v.parse::<f64>() {
                    Ok(p) if p.is_finite() && p > 0.0 => Ok(p),
                    _ => {
                        anyhow::bail!("{USAGE}: a pole must be a positive number of rad/s, not {v}")
                    }
                }
            };
            if methods.len() != 1 {
                anyhow::bail!("{USAGE}: one setting needs one method");
            }
            Some([pole(wz)?, pole(wa)?])
        }
        [] | [_] => None,
        _ => anyhow::bail!("{USAGE}"),
    };
    let realistic_scenario = Scenario::from_toml_str(REALISTIC)?.with_duration_s(REALISTIC_S)?;
    let realistic: Vec<Flight> = (0..REALISTIC_FLIGHTS)
        .map(|k| {
            Flight::draw(
                &realistic_scenario,
                flight_seed(TRAINING_SEED, &realistic_scenario.name, k),
            )
        })
        .collect();
    let loss_scenario = Scenario::from_toml_str(&realistic_total_loss())?;
    let realistic: Vec<Flight> = realistic
        .into_iter()
        .chain((0..REALISTIC_LOSS_FLIGHTS).map(|k| {
            Flight::draw(
                &loss_scenario,
                flight_seed(TRAINING_SEED, &loss_scenario.name, k),
            )
        }))
        .collect();
    let total_loss = Flight::of(&Scenario::from_toml_str(TOTAL_LOSS)?);
    for method in methods {
        println!(
            "== {method}: objective  guarded  crashes  realistic mean max error (m)  2-6-4-8 max error (m)  rail fraction  ω_z  ω_att"
        );
        if let Some(poles) = one {
            let (j, crashes, mean, loss, rail) =
                score(method, gains_for(method, poles), &realistic, &total_loss)?;
            let [wz, wa] = poles;
            println!(
                "{j:10.4}  {:>8}  {crashes:7}  {mean:28.4}  {loss:21.4}  {rail:13.4}  {wz:4}  {wa:4}",
                "—"
            );
            continue;
        }
        let settings: Vec<[f64; 2]> = OMEGA_Z
            .iter()
            .flat_map(|&wz| OMEGA_ATTITUDE.iter().map(move |&wa| [wz, wa]))
            .collect();
        let (realistic, total_loss) = (&realistic, &total_loss);
        let scored = std::thread::scope(|scope| {
            let workers: Vec<_> = (0..2usize)
                .map(|w| {
                    let settings = &settings;
                    scope.spawn(move || {
                        settings
                            .iter()
                            .enumerate()
                            .filter(|(i, _)| i % 2 == w)
                            .map(|(i, &poles)| {
                                score(method, gains_for(method, poles), realistic, total_loss)
                                    .map(|r| (i, poles, r))
                            })
                            .collect::<anyhow::Result<Vec<_>>>()
                    })
                })
                .collect();
            let mut all = Vec::new();
            for w in workers {
                match w.join() {
                    Ok(r) => all.extend(r?),
                    Err(_) => anyhow::bail!("a tuning worker panicked"),
                }
            }
            all.sort_by_key(|(i, _, _)| *i);
            Ok(all)
        })?;
        let objective: Vec<f64> = scored.iter().map(|(_, _, r)| r.0).collect();
        let guarded: Vec<f64> = (0..objective.len())
            .map(|i| guarded_objective(&objective, i))
            .collect();
        let mut best: Option<(f64, f64, [f64; 2])> = None;
        for ((_, [wz, wa], (j, crashes, mean, loss, rail)), g) in scored.into_iter().zip(guarded) {
            println!(
                "{j:10.4}  {g:8.4}  {crashes:7}  {mean:28.4}  {loss:21.4}  {rail:13.4}  {wz:4}  {wa:4}"
            );
            if best.is_none_or(|(b, _, _)| g < b) {
                best = Some((g, j, [wz, wa]));
            }
        }
        if let Some((g, j, [wz, wa])) = best {
            let edge = |v: f64, grid: &[f64]| v == grid[0] || v == grid[grid.len() - 1];
            println!(
                "chosen for {method}: ω_z = {wz} rad/s, ω_att = {wa} rad/s (guarded {g:.4}, \
                 objective {j:.4}){}",
                if edge(wz, &OMEGA_Z) || edge(wa, &OMEGA_ATTITUDE) {
                    " — ON A GRID EDGE: widen the grid"
                } else {
                    ""
                }
            );
        }
    }
    Ok(())
}

/// The margin guard: the worst objective of setting `i` and its grid neighbours (one step in
/// ω_z or in ω_att; settings are ordered ω_z-major), so that a setting one step from a cliff
/// is not chosen.
fn guarded_objective(objective: &[f64], i: usize) -> f64 {
    let cols = OMEGA_ATTITUDE.len();
    let (row, col) = (i / cols, i % cols);
    let mut worst = objective[i];
    let mut visit = |r: usize, c: usize| {
        if let Some(&j) = objective.get(r * cols + c) {
            worst = worst.max(j);
        }
    };
    if row > 0 {
        visit(row - 1, col);
    }
    if row + 1 < OMEGA_Z.len() {
        visit(row + 1, col);
    }
    if col > 0 {
        visit(row, col - 1);
    }
    if col + 1 < cols {
        visit(row, col + 1);
    }
    worst
}
