//! The run metrics (`docs/cli.md`, "The summary") and the summary they produce — the one place where they are
//! defined. The in-process simulator and the multi-process supervisor both feed a
//! [`MetricsRecorder`] frame by frame and call [`MetricsRecorder::finish`].
//!
//! Definitions:
//! - **Tracking error** e(k) = ‖p(k) − p_ref(k)‖ (true position, not the measured one).
//!   `tracking.rms_error_m` and `tracking.max_error_m` cover frames with t ≥ `settle_s`.
//! - **Per fault**: the window runs from the fault's first frame to the next later fault's
//!   first frame (or the end of the run). `max_deviation_m` is the largest e in the window.
//!   The **recovery band** is max(`recovery_band_m`, `recovery_band_factor` × the largest e in the
//!   `pre_fault_window_s` before the fault). `recovery_s` is the time from the fault to the
//!   first frame after which e stays inside the band for the rest of the window: 0 when e never
//!   leaves the band, `null` when e is still outside it when the window ends.
//! - **Effort**: ∫|u_f| dt, ∫|τφ| dt, ∫|τθ| dt, ∫|τψ| dt of the controller's virtual input over
//!   the whole run (rectangle rule, one frame each).
//! - **Smoothness**: total variation Σₖ Σᵢ |ωᵢ(k+1) − ωᵢ(k)| of the rotor speed commands and of
//!   the actual rotor speeds over the run, rad/s. Chattering shows up as a large command value.
//! - **Crash**: tilt (angle between body z and world z) above 60°, or altitude below
//!   −[`GROUND_TOLERANCE_M`] (the ground is z = 0). A crashed run stops at the crash frame.

use serde::{Deserialize, Serialize};

use crate::scenario::{FaultSpec, MetricsConfig, Scenario};
use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

/// Tilt beyond which the vehicle counts as crashed, rad (60°).
pub const CRASH_TILT_RAD: f64 = std::f64::consts::FRAC_PI_3;
/// How far below the ground plane z = 0 the vehicle may dip before it counts as crashed, m.
pub const GROUND_TOLERANCE_M: f64 = 0.1;

/// True when the vehicle has crashed (see the module doc).
pub fn is_crashed(altitude_m: f64, tilt_rad: f64) -> bool {
    !(altitude_m.is_finite() && tilt_rad.is_finite())
        || altitude_m < -GROUND_TOLERANCE_M
        || tilt_rad > CRASH_TILT_RAD
}

/// What the metrics need of one frame.
#[derive(Debug, Clone, Copy)]
pub struct FrameRecord<'a> {
    /// True position, m.
    pub position_m: &'a [f64; 3],
    /// Reference position, m.
    pub position_ref_m: &'a [f64; 3],
    /// Virtual input the controller asked for: thrust, N, then torques, N·m.
    pub thrust_n: f64,
    pub torque_n_m: &'a [f64; 3],
    /// Rotor speed commands sent to the plant, rad/s.
    pub rotor_cmd_rad_s: &'a [f64; ROTOR_COUNT],
    /// Actual rotor speeds, rad/s.
    pub rotor_speed_rad_s: &'a [f64; ROTOR_COUNT],
}

/// Tracking metrics.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Tracking {
    pub settle_s: f64,
    pub rms_error_m: f64,
    pub max_error_m: f64,
}

/// What happened after one fault.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct FaultReport {
    pub t_s: f64,
    pub motor: u8,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub loss: Option<f64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub noise_sigma_rad_s: Option<f64>,
    pub max_deviation_m: f64,
    pub recovery_band_m: f64,
    pub recovery_s: Option<f64>,
    /// Time the FDD declared a motor failed after this fault, s (null without FDD or detection).
    pub detected_s: Option<f64>,
    /// `detected_s − t_s`, s.
    #[serde(default)]
    pub detection_delay_s: Option<f64>,
    /// The motor the FDD isolated for this fault (null without FDD or detection).
    pub isolated_motor: Option<u8>,
}

/// One FDD decision: at `frame`, `motor` (1..=8) was declared failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
pub struct Detection {
    pub frame: u64,
    pub motor: u8,
}

/// Attributes FDD decisions to faults and counts false alarms.
///
/// Only effectiveness losses (loss > 0) can be detected; noise is a disturbance. A decision is
/// attributed to the most recent started loss fault not yet attributed (a wrong isolation is
/// visible as `isolated_motor ≠ motor`). A decision with no such fault left is a
/// **false alarm**.
pub fn attribute_detections(reports: &mut [FaultReport], detections: &[Detection]) -> u32 {
    let mut false_alarms = 0;
    let mut taken = vec![false; reports.len()];
    for d in detections {
        let t = d.frame as f64 * FRAME_PERIOD_S;
        let candidates = |i: &usize| {
            let r = &reports[*i];
            !taken[*i]
                && r.loss.is_some_and(|l| l > 0.0)
                && octo_model::frame_at_or_after(r.t_s) <= d.frame
        };
        let chosen = (0..reports.len())
            .filter(candidates)
            .find(|&i| reports[i].motor == d.motor)
            .or_else(|| {
                (0..reports.len())
                    .filter(candidates)
                    .max_by(|&a, &b| reports[a].t_s.total_cmp(&reports[b].t_s))
            });
        match chosen {
            Some(i) => {
                taken[i] = true;
                let r = &mut reports[i];
                r.detected_s = Some(t);
                r.detection_delay_s = Some(t - r.t_s);
                r.isolated_motor = Some(d.motor);
            }
            None => false_alarms += 1,
        }
    }
    false_alarms
}

/// Control effort integrals.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Effort {
    pub thrust_n_s: f64,
    pub roll_n_m_s: f64,
    pub pitch_n_m_s: f64,
    pub yaw_n_m_s: f64,
}

/// Actuator smoothness: total variations over the run.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct Smoothness {
    pub rotor_cmd_total_variation_rad_s: f64,
    pub rotor_speed_total_variation_rad_s: f64,
}

/// Mean computation time per frame of each stage, µs (in-process runs measure it around each
/// library call; it does not influence the trajectory).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
pub struct ComputeCost {
    pub plant_us: f64,
    pub controller_us: f64,
    /// 0 for methods without FDD.
    #[serde(default)]
    pub fdd_us: f64,
    pub allocator_us: f64,
}

/// Names of the entries of [`Summary::final_state`], in order.
pub const FINAL_STATE_FIELDS: [&str; 12] = [
    "x_m",
    "y_m",
    "z_m",
    "vx_m_s",
    "vy_m_s",
    "vz_m_s",
    "roll_rad",
    "pitch_rad",
    "yaw_rad",
    "p_rad_s",
    "q_rad_s",
    "r_rad_s",
];

/// The summary of one run: `summary.json`, and what `--json` prints. Field names are a stable
/// interface.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub scenario: String,
    pub method: String,
    pub seed: u64,
    pub duration_s: f64,
    /// Frames simulated (fewer than duration / 1 ms when the vehicle crashed).
    pub steps: u64,
    pub crashed: bool,
    /// Simulation time of the crash, s.
    pub crash_t_s: Option<f64>,
    pub tracking: Tracking,
    pub faults: Vec<FaultReport>,
    pub effort: Effort,
    pub smoothness: Smoothness,
    /// Detections the FDD made with no fault active (0 for methods without FDD).
    pub false_alarms: u32,
    pub compute: ComputeCost,
    /// Final true state, ordered as [`FINAL_STATE_FIELDS`].
    pub final_state: Vec<f64>,
    /// BLAKE3 over the bits of every frame's full plant state: equal digests mean bit-identical
    /// trajectories.
    pub trajectory_digest: String,
    /// Multi-process runs only: timing, deadline misses, refused samples, process ids.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timing: Option<Timing>,
    /// Multi-process runs only: every service failure the supervisor handled.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub incidents: Vec<Incident>,
    /// Multi-process runs only: faults injected with `octo inject`, as applied.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub injections: Vec<InjectionRecord>,
}

/// A fault injected into a running run and when the plant applied it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct InjectionRecord {
    /// Simulation time asked for (`--at-s`), s; null for "now".
    pub requested_t_s: Option<f64>,
    /// Frame at which the plant applied it.
    pub applied_frame: u64,
    /// Motor 1..=8.
    pub motor: u8,
    /// `loss`, `noise` or `clear`.
    pub kind: crate::messages::InjectionKind,
    /// Loss fraction or noise σ (rad/s); 0 for `clear`.
    pub value: f64,
}

/// A service failure and what the supervisor did about it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Incident {
    /// Simulation time when the supervisor noticed, s (the plant's frame / 1 kHz).
    pub t_s: f64,
    /// The plant's frame at that moment.
    pub frame: u64,
    /// The service (`octo-controller`, …).
    pub service: String,
    /// `exited` (ended by itself), `killed` (by a signal), `hung` (no output for too many
    /// frames; the supervisor killed it).
    pub kind: String,
    /// Exit status or the reason, readable.
    pub detail: String,
    /// `restarted`, `gave-up` (restart limit reached) or `fail-stop` (the plant: the run ends).
    pub action: String,
    /// Frames between the service's last output before the failure and its first output
    /// after the restart (null when it never came back).
    pub outage_frames: Option<u64>,
}

/// Timing of one stage of a multi-process run.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct StageTiming {
    /// Process id of the stage's service.
    pub pid: u32,
    /// Frames it handled.
    pub frames: u64,
    /// Execution time per frame.
    pub exec_us: crate::messages::Percentiles,
    /// Period between successive frames.
    pub period_us: crate::messages::Percentiles,
    /// State published → this stage's output published (plant: → motor command received).
    pub latency_us: crate::messages::Percentiles,
    /// Real time: frames whose output this stage did not publish by its deadline (the plant:
    /// frames it started too late itself), as attributed by the plant.
    pub deadline_misses: u64,
    /// Incoming samples refused for NaN or infinity (last good value used).
    pub rejected_samples: u64,
}

/// The `timing` section of a multi-process run's summary.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Timing {
    /// `lockstep` or `realtime`.
    pub mode: String,
    /// Wall time from start to the plant's last frame, s.
    pub wall_s: f64,
    /// Frames per second of wall time.
    pub frames_per_s: f64,
    /// State published → motor command received by the plant.
    pub end_to_end_us: crate::messages::Percentiles,
    /// Real-time mode: lateness of every plant tick against its 1 ms schedule, catch-up
    /// ticks after a stall included.
    pub tick_lateness_us: Option<crate::messages::Percentiles>,
    /// Real-time mode: lateness of the plant ticks it slept for — cyclictest's measure.
    #[serde(default)]
    pub wakeup_lateness_us: Option<crate::messages::Percentiles>,
    /// Real-time mode: ticks whose time had passed before the plant got to them (caught up
    /// back to back after a stall).
    pub overruns: u64,
    /// Sum of every stage's deadline misses (real time; 0 in lockstep).
    pub deadline_misses: u64,
    /// Real time: frames the plant flew with the previous motor command because the frame's
    /// own had not arrived by the tick.
    #[serde(default)]
    pub commands_held: u64,
    /// Sum of every stage's refused samples.
    pub rejected_samples: u64,
    /// Per stage: `plant`, `controller`, `fdd`, `allocator`.
    pub stages: std::collections::BTreeMap<String, StageTiming>,
}

/// Running digest over the bits of each frame's state.
#[derive(Debug, Clone, Default)]
pub struct TrajectoryDigest(blake3::Hasher);

impl TrajectoryDigest {
    /// Adds one frame's state.
    pub fn update(&mut self, state: &[f64]) {
        for v in state {
            self.0.update(&v.to_bits().to_le_bytes());
        }
    }

    /// The hex digest so far.
    pub fn hex(&self) -> String {
        self.0.finalize().to_hex().to_string()
    }
}

/// Accumulates the metrics frame by frame. Allocates once, in [`MetricsRecorder::new`].
#[derive(Debug, Clone)]
pub struct MetricsRecorder {
    config: MetricsConfig,
    settle_frame: u64,
    errors_m: Vec<f64>,
    sum_sq_error: f64,
    settled_frames: u64,
    max_error_m: f64,
    effort: [f64; 4],
    last_cmd: Option<[f64; ROTOR_COUNT]>,
    last_speed: Option<[f64; ROTOR_COUNT]>,
    cmd_tv: f64,
    speed_tv: f64,
}

impl MetricsRecorder {
    /// A recorder for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let config = scenario.metrics;
        Self {
            config,
            settle_frame: octo_model::frame_at_or_after(config.settle_s),
            errors_m: Vec::with_capacity(scenario.frames() as usize + 1),
            sum_sq_error: 0.0,
            settled_frames: 0,
            max_error_m: 0.0,
            effort: [0.0; 4],
            last_cmd: None,
            last_speed: None,
            cmd_tv: 0.0,
            speed_tv: 0.0,
        }
    }

    /// Records the next frame (frames must come in order, starting at 0).
    pub fn record(&mut self, r: &FrameRecord<'_>) {
        let frame = self.errors_m.len() as u64;
        let e = distance(r.position_m, r.position_ref_m);
        self.errors_m.push(e);
        if frame >= self.settle_frame {
            self.sum_sq_error += e * e;
            self.settled_frames += 1;
            self.max_error_m = self.max_error_m.max(e);
        }
        self.effort[0] += r.thrust_n.abs() * FRAME_PERIOD_S;
        for (acc, t) in self.effort[1..].iter_mut().zip(r.torque_n_m) {
            *acc += t.abs() * FRAME_PERIOD_S;
        }
        if let Some(last) = &self.last_cmd {
            self.cmd_tv += total_variation(last, r.rotor_cmd_rad_s);
        }
        if let Some(last) = &self.last_speed {
            self.speed_tv += total_variation(last, r.rotor_speed_rad_s);
        }
        self.last_cmd = Some(*r.rotor_cmd_rad_s);
        self.last_speed = Some(*r.rotor_speed_rad_s);
    }

    /// Tracking error of every frame recorded so far, m.
    pub fn errors_m(&self) -> &[f64] {
        &self.errors_m
    }

    /// Per-fault reports over the frames recorded so far (FDD fields left empty).
    pub fn fault_reports(&self, faults: &[FaultSpec]) -> Vec<FaultReport> {
        let mut sorted = faults.to_vec();
        sorted.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let recorded = self.errors_m.len() as u64;
        let pre_frames = octo_model::frame_at_or_after(self.config.pre_fault_window_s);
        sorted
            .iter()
            .map(|f| {
                let start = f.start_frame().min(recorded);
                let end = sorted
                    .iter()
                    .map(|g| g.start_frame())
                    .filter(|&s| s > f.start_frame())
                    .min()
                    .unwrap_or(recorded)
                    .min(recorded);
                let window = &self.errors_m[start as usize..end as usize];
                let pre = &self.errors_m[start.saturating_sub(pre_frames) as usize..start as usize];
                let pre_max = pre.iter().copied().fold(0.0, f64::max);
                let band = self
                    .config
                    .recovery_band_m
                    .max(self.config.recovery_band_factor * pre_max);
                let max_deviation_m = window.iter().copied().fold(0.0, f64::max);
                let recovery_s = match window.iter().rposition(|&e| e > band) {
                    None => Some(0.0),
                    Some(last) if last + 1 == window.len() => None,
                    Some(last) => Some((last + 1) as f64 * FRAME_PERIOD_S),
                };
                FaultReport {
                    t_s: f.t_s,
                    motor: f.motor,
                    loss: f.loss,
                    noise_sigma_rad_s: f.noise_sigma_rad_s,
                    max_deviation_m,
                    recovery_band_m: band,
                    recovery_s,
                    detected_s: None,
                    detection_delay_s: None,
                    isolated_motor: None,
                }
            })
            .collect()
    }

    /// Tracking metrics over the settled frames recorded so far.
    pub fn tracking(&self) -> Tracking {
        let rms = if self.settled_frames > 0 {
            (self.sum_sq_error / self.settled_frames as f64).sqrt()
        } else {
            0.0
        };
        Tracking {
            settle_s: self.config.settle_s,
            rms_error_m: rms,
            max_error_m: self.max_error_m,
        }
    }

    /// Effort integrals so far.
    pub fn effort(&self) -> Effort {
        Effort {
            thrust_n_s: self.effort[0],
            roll_n_m_s: self.effort[1],
            pitch_n_m_s: self.effort[2],
            yaw_n_m_s: self.effort[3],
        }
    }

    /// Smoothness so far.
    pub fn smoothness(&self) -> Smoothness {
        Smoothness {
            rotor_cmd_total_variation_rad_s: self.cmd_tv,
            rotor_speed_total_variation_rad_s: self.speed_tv,
        }
    }
}

/// ‖a − b‖: the tracking error of a position against its reference, m.
pub fn distance(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y) * (x - y))
        .sum::<f64>()
        .sqrt()
}

fn total_variation(a: &[f64; ROTOR_COUNT], b: &[f64; ROTOR_COUNT]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scenario(faults: &str) -> Scenario {
        Scenario::from_toml_str(&format!(
            "name = \"m\"\nduration_s = 30.0\n[trajectory]\nkind = \"hover\"\nposition_m = [0.0, 0.0, 1.0]\n{faults}"
        ))
        .unwrap()
    }

    /// Feeds a recorder an error profile e(k) along x.
    fn run(s: &Scenario, error_at: impl Fn(f64) -> f64) -> MetricsRecorder {
        let mut m = MetricsRecorder::new(s);
        let zero = [0.0; ROTOR_COUNT];
        for k in 0..s.frames() {
            let t = k as f64 * FRAME_PERIOD_S;
            let p = [error_at(t), 0.0, 1.0];
            m.record(&FrameRecord {
                position_m: &p,
                position_ref_m: &[0.0, 0.0, 1.0],
                thrust_n: -2.0,
                torque_n_m: &[1.0, -1.0, 0.5],
                rotor_cmd_rad_s: &zero,
                rotor_speed_rad_s: &zero,
            });
        }
        m
    }

    #[test]
    fn tracking_ignores_the_settle_time() {
        let s = scenario("");
        let m = run(&s, |t| if t < 5.0 { 3.0 } else { 0.01 });
        let tr = m.tracking();
        assert!((tr.max_error_m - 0.01).abs() < 1e-12);
        assert!((tr.rms_error_m - 0.01).abs() < 1e-12);
    }

    #[test]
    fn effort_integrates_absolute_values() {
        let s = scenario("");
        let e = run(&s, |_| 0.0).effort();
        assert!((e.thrust_n_s - 60.0).abs() < 1e-9);
        assert!((e.roll_n_m_s - 30.0).abs() < 1e-9);
        assert!((e.pitch_n_m_s - 30.0).abs() < 1e-9);
        assert!((e.yaw_n_m_s - 15.0).abs() < 1e-9);
    }

    #[test]
    fn recovery_is_the_last_exit_from_the_band() {
        let s = scenario(
            "[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n[[faults]]\nt_s = 20.0\nmotor = 5\nloss = 1.0\n[metrics]\nrecovery_band_m = 0.05\nrecovery_band_factor = 1.5\n",
        );
        // Fault 1: deviation 0.3 m for 2 s, back to 0.01; fault 2: never recovers.
        let m = run(&s, |t| match t {
            t if (10.0..12.0).contains(&t) => 0.3,
            t if t >= 20.0 => 0.2,
            _ => 0.01,
        });
        let r = m.fault_reports(&s.faults);
        assert_eq!(r.len(), 2);
        assert!((r[0].max_deviation_m - 0.3).abs() < 1e-12);
        assert!(
            (r[0].recovery_s.unwrap() - 2.0).abs() < 1e-9,
            "{:?}",
            r[0].recovery_s
        );
        assert_eq!(r[0].recovery_band_m, 0.05);
        assert_eq!(r[1].recovery_s, None);
    }

    #[test]
    fn recovery_band_scales_with_the_pre_fault_error() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n");
        let m = run(&s, |t| {
            if (10.0..11.0).contains(&t) {
                0.5
            } else {
                0.075
            }
        });
        let r = m.fault_reports(&s.faults);
        assert!((r[0].recovery_band_m - 0.15).abs() < 1e-12);
        assert!((r[0].recovery_s.unwrap() - 1.0).abs() < 1e-9);
    }

    #[test]
    fn a_fault_that_never_disturbs_recovers_in_zero() {
        let s = scenario("[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 0.1\n");
        let r = run(&s, |_| 0.0).fault_reports(&s.faults);
        assert_eq!(r[0].recovery_s, Some(0.0));
    }

    #[test]
    fn detections_are_attributed_by_motor_and_extra_ones_are_false_alarms() {
        let s = scenario(
            "[[faults]]\nt_s = 10.0\nmotor = 1\nloss = 1.0\n[[faults]]\nt_s = 20.0\nmotor = 5\nloss = 1.0\n[[faults]]\nt_s = 25.0\nmotor = 2\nnoise_sigma_rad_s = 40.0\n",
        );
        let mut r = run(&s, |_| 0.0).fault_reports(&s.faults);
        let detections = [
            Detection {
                frame: 5_000,
                motor: 3,
            }, // before any fault
            Detection {
                frame: 10_080,
                motor: 1,
            }, // fault 1, right motor
            Detection {
                frame: 20_050,
                motor: 6,
            }, // fault 2, wrong motor
            Detection {
                frame: 26_000,
                motor: 2,
            }, // noise is not a loss
        ];
        assert_eq!(attribute_detections(&mut r, &detections), 2);
        assert_eq!(r[0].isolated_motor, Some(1));
        assert!((r[0].detection_delay_s.unwrap() - 0.08).abs() < 1e-9);
        assert_eq!(r[1].isolated_motor, Some(6));
        assert_eq!(r[2].detected_s, None);
    }

    #[test]
    fn crash_rule() {
        assert!(!is_crashed(0.0, 0.0));
        assert!(!is_crashed(-0.05, 0.2));
        assert!(is_crashed(-0.2, 0.0));
        assert!(is_crashed(5.0, 1.1));
        assert!(is_crashed(f64::NAN, 0.0));
    }

    #[test]
    fn digest_changes_with_a_single_bit() {
        let mut a = TrajectoryDigest::default();
        let mut b = TrajectoryDigest::default();
        a.update(&[1.0, 2.0]);
        b.update(&[1.0, f64::from_bits(2.0f64.to_bits() + 1)]);
        assert_ne!(a.hex(), b.hex());
        let mut c = TrajectoryDigest::default();
        c.update(&[1.0, 2.0]);
        assert_eq!(a.hex(), c.hex());
    }
}
