//! The rotor commands of a fault-free flight have no dominant oscillation: no limit cycle of
//! the inner loops through the motor lag (`docs/controller.md`). In-process flights
//! (`octo::sim`), every frame recorded, a Welch power spectrum (plain DFT) of each rotor's
//! command, and each bin compared with the median of its neighbourhood.

// Tests may unwrap: a panic is the failure report.
#![allow(clippy::unwrap_used)]

use octo::sim::simulate_with_gains;
use octo_controller::gains::Gains;
use shared_types::scenario::{Method, Scenario};

/// Samples per Welch segment (1 kHz: 4.1 s, bins 0.244 Hz apart).
const SEGMENT: usize = 4096;
/// Segments averaged (half-overlapping).
const SEGMENTS: usize = 8;
/// Band of the spectrum, Hz: from the first bin above DC up to where the motor lag has long
/// since filtered everything. Peaks are looked for from 2.2 Hz (the first bin with a whole
/// neighbourhood), which covers the old law's 3.4 Hz limit cycle.
const BAND_HZ: (f64, f64) = (0.2, 100.0);
/// Half-width of the neighbourhood a bin is compared with, bins (≈ ±2 Hz).
const NEIGHBOURHOOD: usize = 8;

/// The fault-free helix, `world` "ideal" or "realistic", 30 s, every frame recorded.
fn scenario(world: &str) -> Scenario {
    let text = format!(
        "name = 'spectrum-{world}'\nduration_s = 30.0\nseed = 7\n[trajectory]\nkind = 'helix'\n\
         [world]\nprofile = '{world}'\n[output]\ntimeseries_every_frames = 1\n"
    );
    Scenario::from_toml_str(&text).unwrap()
}

/// Welch power spectrum of `x` (1 kHz) over [`BAND_HZ`]: Hann-windowed, mean and linear
/// trend removed per segment.
fn welch(x: &[f64]) -> Vec<f64> {
    let df = 1000.0 / SEGMENT as f64;
    let lo = (BAND_HZ.0 / df).ceil() as usize;
    let hi = (BAND_HZ.1 / df).floor() as usize;
    let mut p = vec![0.0; hi - lo + 1];
    let hop = SEGMENT / 2;
    assert!(x.len() >= hop * (SEGMENTS + 1), "{} samples", x.len());
    for seg in 0..SEGMENTS {
        let y = &x[seg * hop..seg * hop + SEGMENT];
        // Least-squares line through the segment.
        let n = SEGMENT as f64;
        let tm = (n - 1.0) / 2.0;
        let ym = y.iter().sum::<f64>() / n;
        let (mut sty, mut stt) = (0.0, 0.0);
        for (k, v) in y.iter().enumerate() {
            let t = k as f64 - tm;
            sty += t * (v - ym);
            stt += t * t;
        }
        let slope = sty / stt;
        let w: Vec<f64> = y
            .iter()
            .enumerate()
            .map(|(k, v)| {
                let hann = 0.5 - 0.5 * (std::f64::consts::TAU * k as f64 / n).cos();
                hann * (v - ym - slope * (k as f64 - tm))
            })
            .collect();
        for (b, pb) in p.iter_mut().enumerate() {
            let f = (lo + b) as f64 / n;
            let (mut re, mut im) = (0.0, 0.0);
            for (k, v) in w.iter().enumerate() {
                let (s, c) = (std::f64::consts::TAU * f * k as f64).sin_cos();
                re += v * c;
                im -= v * s;
            }
            *pb += re * re + im * im;
        }
    }
    p
}

/// Smallest oscillation amplitude a peak must have to count, rad/s of rotor speed (1e-5 of
/// hover speed): below it the ideal world's commands are at rounding level.
const MIN_AMPLITUDE_RAD_S: f64 = 0.01;

/// The largest ratio of a local maximum's power to the median of its ±[`NEIGHBOURHOOD`]
/// bins (only bins with the whole neighbourhood inside the band, and peaks of at least
/// [`MIN_AMPLITUDE_RAD_S`]), its frequency (Hz) and its amplitude (rad/s). A spectrum that
/// falls smoothly has no local maximum above its neighbours' median by much; a limit cycle
/// does.
fn peakiness(p: &[f64]) -> (f64, f64, f64) {
    let df = 1000.0 / SEGMENT as f64;
    let lo = (BAND_HZ.0 / df).ceil() as usize;
    let mut worst = (0.0, 0.0, 0.0);
    for k in NEIGHBOURHOOD..p.len().saturating_sub(NEIGHBOURHOOD) {
        if p[k] < p[k - 1] || p[k] < p[k + 1] {
            continue;
        }
        // Hann window: a sinusoid of amplitude A gives |X| = A·N/4 per segment.
        let amplitude = 4.0 * (p[k] / SEGMENTS as f64).sqrt() / SEGMENT as f64;
        if amplitude < MIN_AMPLITUDE_RAD_S {
            continue;
        }
        let mut near: Vec<f64> = p[k - NEIGHBOURHOOD..=k + NEIGHBOURHOOD].to_vec();
        near.sort_by(f64::total_cmp);
        let median = near[NEIGHBOURHOOD];
        let ratio = if median > 0.0 {
            p[k] / median
        } else {
            f64::INFINITY
        };
        if ratio > worst.0 {
            worst = (ratio, (lo + k) as f64 * df, amplitude);
        }
    }
    worst
}

/// The worst [`peakiness`] over the eight rotor commands of `method` flying `world` with
/// `gains`, from 10 s (after take-off).
fn worst_peak(world: &str, method: Method, gains: Gains) -> (f64, f64, f64) {
    let s = scenario(world);
    let r = simulate_with_gains(&s, method, gains).unwrap();
    assert!(!r.summary.crashed, "{world} {method} crashed");
    let header = octo::timeseries::header();
    let from = 10_000;
    (1..=8)
        .map(|i| {
            let col = header
                .iter()
                .position(|h| *h == format!("w{i}_cmd_rad_s"))
                .unwrap();
            let x: Vec<f64> = r.timeseries.rows[from..]
                .iter()
                .map(|row| row.0[col])
                .collect();
            peakiness(&welch(&x))
        })
        .fold((0.0, 0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

/// The bound on a local maximum's power over its neighbourhood's median. A smooth spectrum
/// averaged over 8 segments fluctuates by chance: white noise alone gives up to ≈ 3×
/// (measured in `the_spectrum_check_fails_on_a_limit_cycle`). Measured on the flights
/// (seed 7, 30 s helix, from 10 s): in the ideal world no peak of the rotor commands of
/// `sta` or `pid` reaches 0.01 rad/s at all (the commands converge); in the realistic world
/// `sta`'s worst local maximum is 3.05× its neighbours' median (at 2.7 Hz, 35 rad/s: noise and
/// turbulence), `pid`'s 5.23× (at 3.9 Hz, 22 rad/s: a mild resonance of its
/// attitude loop, not a limit cycle — the commands of the same law converge in the ideal world). The bound
/// is 2× the largest of these, 10.5; a 5 rad/s limit cycle in 20 rad/s of noise gives 121×.
const PEAK_BOUND: f64 = 10.5;

/// Proves the fault-free rotor commands of `sta` and `pid`, ideal and realistic world, show no
/// peak above [`PEAK_BOUND`] between 2.2 and 100 Hz.
#[test]
fn fault_free_rotor_commands_have_no_dominant_peak() {
    for (world, method) in [
        ("ideal", Method::Sta),
        ("ideal", Method::Pid),
        ("realistic", Method::Sta),
        ("realistic", Method::Pid),
    ] {
        let (ratio, f, amp) = worst_peak(world, method, Gains::default());
        eprintln!("{world} {method}: worst peak {ratio:.2} × median at {f:.2} Hz, {amp:.3} rad/s");
        assert!(ratio < PEAK_BOUND, "{world} {method}: {ratio} at {f} Hz");
    }
}

/// Proves the spectrum check can fail: a rotor command holding a 3.4 Hz limit cycle of
/// 5 rad/s (the old δ = 0.5 law's frequency) on top of white noise of 20 rad/s (uniform,
/// a fixed linear congruential sequence) is flagged far above [`PEAK_BOUND`]; the noise
/// alone is not.
#[test]
fn the_spectrum_check_fails_on_a_limit_cycle() {
    let mut state: u64 = 12345;
    let noise: Vec<f64> = (0..20_000)
        .map(|_| {
            state = state
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            ((state >> 11) as f64 / (1u64 << 53) as f64 - 0.5) * 2.0 * 20.0
        })
        .collect();
    let cycle: Vec<f64> = noise
        .iter()
        .enumerate()
        .map(|(k, n)| 650.0 + n + 5.0 * (std::f64::consts::TAU * 3.4 * k as f64 / 1000.0).sin())
        .collect();
    let (with, f, _) = peakiness(&welch(&cycle));
    let (without, _, _) = peakiness(&welch(&noise));
    eprintln!("limit cycle: {with:.1} at {f:.2} Hz; noise alone: {without:.2}");
    assert!(
        with > 10.0 * PEAK_BOUND && (f - 3.4).abs() < 0.3,
        "{with} at {f}"
    );
    assert!(without < PEAK_BOUND, "{without}");
}
