//! The rotor commands of a fault-free flight have no dominant oscillation: no limit cycle of
//! the inner loops through the motor lag (`docs/controller.md`). In-process flights
//! (`octo::sim`), every frame recorded, a Welch power spectrum (plain DFT) of each rotor's
//! command, and each bin compared with the median of its neighbourhood.

use octo::sim::simulate_with_gains;
use octo_controller::gains::Gains;
use shared_types::scenario::{Method, Scenario};

/// Samples per Welch segment (1 kHz: 4.1 s, bins 0.244 Hz apart).
const SEGMENT: usize = 4096;
/// Segments averaged (half-overlapping).
const SEGMENTS: usize = 8;
/// Analysed band, Hz: above the helix's own slow variation, up to where the motor lag has
/// long since filtered everything.
const BAND_HZ: (f64, f64) = (1.0, 100.0);
/// Half-width of the neighbourhood a bin is compared with, bins (≈ ±2.9 Hz).
const NEIGHBOURHOOD: usize = 12;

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

/// The largest ratio of a bin's power to the median of its ±[`NEIGHBOURHOOD`] bins, and
/// that bin's frequency (Hz).
fn peakiness(p: &[f64]) -> (f64, f64) {
    let df = 1000.0 / SEGMENT as f64;
    let lo = (BAND_HZ.0 / df).ceil() as usize;
    let mut worst = (0.0, 0.0);
    for k in 0..p.len() {
        let a = k.saturating_sub(NEIGHBOURHOOD);
        let b = (k + NEIGHBOURHOOD + 1).min(p.len());
        let mut near: Vec<f64> = p[a..b].to_vec();
        near.sort_by(f64::total_cmp);
        let median = near[near.len() / 2];
        let ratio = if median > 0.0 { p[k] / median } else { 0.0 };
        if ratio > worst.0 {
            worst = (ratio, (lo + k) as f64 * df);
        }
    }
    worst
}

/// The worst [`peakiness`] over the eight rotor commands of `method` flying `world` with
/// `gains`, from 10 s (after take-off).
fn worst_peak(world: &str, method: Method, gains: Gains) -> (f64, f64) {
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
            let x: Vec<f64> = r.timeseries.rows[from..].iter().map(|row| row.0[col]).collect();
            peakiness(&welch(&x))
        })
        .fold((0.0, 0.0), |a, b| if b.0 > a.0 { b } else { a })
}

/// The bound on a bin's power over its neighbourhood's median: a smooth spectrum averaged
/// over 8 segments stays within a few times its median (measured: see the test), a limit
/// cycle puts orders of magnitude into one or two bins (measured with the lag-unaware gains
/// of the next test).
const PEAK_BOUND: f64 = 20.0;

/// Proves the fault-free rotor commands of `sta` and `pid`, ideal and realistic, show no
/// dominant oscillation peak between 1 and 100 Hz.
#[test]
fn fault_free_rotor_commands_have_no_dominant_peak() {
    for world in ["ideal", "realistic"] {
        for method in [Method::Sta, Method::Pid] {
            let (ratio, f) = worst_peak(world, method, Gains::default());
            eprintln!("{world} {method}: worst peak {ratio:.2} × median at {f:.2} Hz");
            assert!(ratio < PEAK_BOUND, "{world} {method}: {ratio} at {f} Hz");
        }
    }
}

/// Proves the spectrum check can fail: the STA placed without regard to the motor lag (a
/// triple pole at −40 rad/s on the attitude) holds a limit cycle in the ideal world, and
/// its rotor commands show it as a peak above [`PEAK_BOUND`].
#[test]
fn a_lag_unaware_sta_shows_its_limit_cycle_in_the_spectrum() {
    let mut g = Gains::default();
    let fast = octo_controller::sta::StaGains::triple_pole(
        40.0,
        octo_controller::gains::STA_LINEAR_SHARE,
        octo_controller::gains::STA_EPSILON_ATTITUDE_RAD_S,
    );
    g.sta[1] = fast;
    g.sta[2] = fast;
    g.sta[3] = fast;
    let (ratio, f) = worst_peak("ideal", Method::Sta, g);
    eprintln!("lag-unaware sta: worst peak {ratio:.2} × median at {f:.2} Hz");
    assert!(ratio > PEAK_BOUND, "{ratio} at {f} Hz");
}
