//! Run folders and the readable summary.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use shared_types::metrics::Summary;
use shared_types::run_folder::LogLevel;
use shared_types::run_folder::{RunFolder, RunFolderError};

use crate::timeseries::Timeseries;

/// The default run folder: `runs/<scenario>-<method>-<UTC time>`.
pub fn default_run_dir(scenario: &str, method: &str) -> PathBuf {
    let stamp = jiff::Timestamp::now()
        .strftime("%Y%m%dT%H%M%S%.3fZ")
        .to_string();
    PathBuf::from("runs").join(format!("{scenario}-{method}-{stamp}"))
}

/// Writes `summary.json` and (unless `log` is `none`) `timeseries.csv` into `dir` (created if
/// needed).
pub fn write_run_folder(
    dir: &Path,
    summary: &Summary,
    timeseries: &Timeseries,
    log: LogLevel,
) -> Result<(), RunFolderError> {
    let folder = RunFolder::create(dir)?;
    folder.write_summary(summary)?;
    if log.writes_timeseries() {
        folder.write_timeseries(|out| timeseries.write_csv(out))?;
    }
    Ok(())
}

/// What `--json` prints: the summary with one more field, `run_folder` (the folder it was
/// written to, as given), first. `summary.json` itself has no such field (a folder can move).
pub fn summary_json(summary: &Summary, run_folder: &Path) -> serde_json::Result<String> {
    #[derive(serde::Serialize)]
    struct WithFolder<'a> {
        run_folder: String,
        #[serde(flatten)]
        summary: &'a Summary,
    }
    serde_json::to_string_pretty(&WithFolder {
        run_folder: run_folder.display().to_string(),
        summary,
    })
}

fn opt_s(v: Option<f64>) -> String {
    v.map_or_else(|| "never".to_string(), |s| format!("{s:.3} s"))
}

/// The summary as a few readable lines.
pub fn render_summary(s: &Summary) -> String {
    let mut out = String::new();
    let status = match s.crash_t_s {
        Some(t) => format!("CRASHED at {t:.3} s"),
        None => "flew the whole run".to_string(),
    };
    let world = if s.world.profile.is_empty() || s.world.profile == "ideal" {
        String::new()
    } else {
        format!(" · world {} ({})", s.world.profile, s.world.digest)
    };
    let _ = writeln!(
        out,
        "scenario {} · method {} · seed {}{world} · {} frames ({:.1} s): {status}",
        s.scenario, s.method, s.seed, s.steps, s.duration_s
    );
    let t = &s.tracking;
    let _ = writeln!(
        out,
        "tracking after {:.1} s: rms {:.4} m, max {:.4} m",
        t.settle_s, t.rms_error_m, t.max_error_m
    );
    for f in &s.faults {
        let what = match (f.loss, f.noise_sigma_rad_s) {
            _ if !f.mode.is_effectiveness() => f.mode.name().to_string(),
            (Some(l), Some(n)) => format!("loss {:.0} % + noise σ {n} rad/s", l * 100.0),
            (Some(l), None) => format!("loss {:.0} %", l * 100.0),
            (None, Some(n)) => format!("noise σ {n} rad/s"),
            (None, None) => String::new(),
        };
        let fdd = match (f.detected_s, f.isolated_motor) {
            (Some(d), Some(m)) => format!(", detected at {d:.3} s as motor {m}"),
            (Some(d), None) => format!(", detected at {d:.3} s"),
            _ => String::new(),
        };
        let _ = writeln!(
            out,
            "fault at {:>6.1} s motor {} {what}: max deviation {:.4} m, recovered {} (band {:.3} m){fdd}",
            f.t_s,
            f.motor,
            f.max_deviation_m,
            opt_s(f.recovery_s),
            f.recovery_band_m
        );
    }
    let e = &s.effort;
    let _ = writeln!(
        out,
        "effort: thrust {:.1} N·s, roll {:.3} N·m·s, pitch {:.3} N·m·s, yaw {:.3} N·m·s",
        e.thrust_n_s, e.roll_n_m_s, e.pitch_n_m_s, e.yaw_n_m_s
    );
    let _ = writeln!(
        out,
        "smoothness (total variation): commands {:.0} rad/s, rotor speeds {:.0} rad/s; false alarms {}",
        s.smoothness.rotor_cmd_total_variation_rad_s,
        s.smoothness.rotor_speed_total_variation_rad_s,
        s.false_alarms
    );
    match &s.timing {
        None => {
            let c = &s.compute;
            let _ = writeln!(
                out,
                "compute per frame: plant {:.2} µs, controller {:.2} µs, FDD {:.2} µs, allocator {:.2} µs",
                c.plant_us, c.controller_us, c.fdd_us, c.allocator_us
            );
        }
        Some(t) => {
            let _ = writeln!(
                out,
                "{}: {:.0} frames/s over {:.2} s; state→command latency p50 {:.1} µs, p99 {:.1} µs, max {:.0} µs; deadline misses {}, refused samples {}",
                t.mode,
                t.frames_per_s,
                t.wall_s,
                t.end_to_end_us.p50_us,
                t.end_to_end_us.p99_us,
                t.end_to_end_us.max_us,
                t.deadline_misses,
                t.rejected_samples
            );
            if let Some(w) = &t.wakeup_lateness_us {
                let _ = writeln!(
                    out,
                    "plant wake-up lateness p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.0} µs",
                    w.p50_us, w.p99_us, w.p999_us, w.max_us
                );
            }
            if let Some(l) = &t.tick_lateness_us {
                let _ = writeln!(
                    out,
                    "plant tick lateness (catch-up included) p50 {:.1} µs, p99 {:.1} µs, p99.9 {:.1} µs, max {:.0} µs; overruns {}",
                    l.p50_us, l.p99_us, l.p999_us, l.max_us, t.overruns
                );
            }
            for (name, st) in &t.stages {
                let _ = writeln!(
                    out,
                    "  {name:<10} pid {:>7}  exec p50 {:>6.2} p99 {:>7.2} p99.9 {:>7.2} max {:>8.0} µs  misses {}  refused {}",
                    st.pid,
                    st.exec_us.p50_us,
                    st.exec_us.p99_us,
                    st.exec_us.p999_us,
                    st.exec_us.max_us,
                    st.deadline_misses,
                    st.rejected_samples
                );
            }
        }
    }
    let _ = write!(out, "trajectory digest {}", s.trajectory_digest);
    out
}

/// How far two recorded trajectories are apart.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrajectoryDifference {
    /// Rows (frames) both time series hold.
    pub frames: usize,
    /// Largest ‖p_a − p_b‖, m.
    pub max_m: f64,
    /// Time of the largest difference, s.
    pub max_at_s: f64,
    /// Mean ‖p_a − p_b‖, m.
    pub mean_m: f64,
}

fn read_positions(dir: &Path) -> anyhow::Result<std::collections::BTreeMap<u64, (f64, [f64; 3])>> {
    let path = RunFolder::at(dir).file(RunFolder::TIMESERIES);
    let mut reader =
        csv::Reader::from_path(&path).with_context(|| format!("cannot read {}", path.display()))?;
    let headers = reader.headers()?.clone();
    let col = |name: &str| {
        headers
            .iter()
            .position(|h| h == name)
            .with_context(|| format!("{} has no column {name}", path.display()))
    };
    let (t, x, y, z, frame) = (
        col("t_s")?,
        col("x_m")?,
        col("y_m")?,
        col("z_m")?,
        col("frame")?,
    );
    let mut out = std::collections::BTreeMap::new();
    for row in reader.records() {
        let row = row?;
        let num =
            |i: usize| -> anyhow::Result<f64> { Ok(row.get(i).unwrap_or("").parse::<f64>()?) };
        out.insert(num(frame)? as u64, (num(t)?, [num(x)?, num(y)?, num(z)?]));
    }
    Ok(out)
}

/// Compares the time series of two run folders frame by frame.
pub fn trajectory_difference(a: &Path, b: &Path) -> anyhow::Result<TrajectoryDifference> {
    let (ra, rb) = (read_positions(a)?, read_positions(b)?);
    let mut d = TrajectoryDifference {
        frames: 0,
        max_m: 0.0,
        max_at_s: 0.0,
        mean_m: 0.0,
    };
    for (frame, (t, pa)) in &ra {
        if let Some((_, pb)) = rb.get(frame) {
            let e = pa
                .iter()
                .zip(pb)
                .map(|(x, y)| (x - y) * (x - y))
                .sum::<f64>()
                .sqrt();
            d.frames += 1;
            d.mean_m += e;
            if e > d.max_m {
                d.max_m = e;
                d.max_at_s = *t;
            }
        }
    }
    anyhow::ensure!(d.frames > 0, "the two runs have no frame in common");
    d.mean_m /= d.frames as f64;
    Ok(d)
}
