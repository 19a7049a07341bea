//! The metrics recorder: fed frame by frame, it produces the summary's metrics.

use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};

use super::distance;
use super::errors::ErrorSeries;
use super::summary::{Actuation, Detection, Effort, FaultReport, Smoothness, Tracking};
use crate::scenario::{Fault, MetricsConfig, Scenario};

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
    /// Each motor's torque, N·m (the plant's truth).
    pub motor_torque_n_m: &'a [f64; ROTOR_COUNT],
    /// Whether some motor's torque sits at its limit (the plant's truth).
    pub motor_torque_limited: bool,
    /// True body yaw rate, rad/s.
    pub yaw_rate_rad_s: f64,
}

/// The coaxial partner of motor `m` (1..=8): (1, 2), (3, 4), (5, 6), (7, 8).
pub fn coaxial_partner(m: u8) -> u8 {
    if m % 2 == 1 { m + 1 } else { m - 1 }
}

/// Attributes FDD decisions to faults and counts false alarms.
///
/// Only faults that take thrust away (an effectiveness loss > 0, a lost propeller, a stopped
/// motor) can be detected; noise is a disturbance. A decision is attributed only to a fault it
/// can explain: one not yet attributed, detected at or after the fault began and before the
/// next fault began, on the same motor or its coaxial partner (roll and pitch cannot tell a
/// pair apart, so a partner is a wrong isolation of that fault, visible as
/// `isolated_motor ≠ motor`, not a false alarm). The same motor is preferred to the partner,
/// then the earliest fault. A decision that revises an earlier one (`Detection::revises`)
/// and that no untaken fault of its own motor explains belongs to the revised decision's
/// fault: it moves `isolated_motor` (a swap) or marks the pair (`isolated_pair`), with
/// `revised_s`. A decision no fault explains is a **false alarm**.
pub fn attribute_detections(reports: &mut [FaultReport], detections: &[Detection]) -> u32 {
    let mut false_alarms = 0;
    let mut taken = vec![false; reports.len()];
    let starts: Vec<u64> = reports
        .iter()
        .map(|r| octo_model::frame_at_or_after(r.t_s))
        .collect();
    for d in detections {
        let onset = d.detected_frame.min(d.frame);
        let explains = |i: usize, motor: u8| {
            let r = &reports[i];
            let next_start = starts
                .iter()
                .copied()
                .filter(|&s| s > starts[i])
                .min()
                .unwrap_or(u64::MAX);
            !taken[i]
                && r.can_be_detected()
                && starts[i] <= onset
                && onset < next_start
                && r.motor == motor
        };
        let own = (0..reports.len()).find(|&i| explains(i, d.motor));
        if own.is_none()
            && let Some(first) = d.revises
        {
            // A revision no fault of its own motor explains belongs to the fault the revised
            // decision was taken for (the latest one that names it).
            let revised = (0..reports.len()).rev().find(|&i| {
                taken[i]
                    && (reports[i].isolated_motor == Some(first)
                        || reports[i]
                            .withheld_motors
                            .is_some_and(|pair| pair.contains(&first)))
            });
            match revised {
                Some(i) => {
                    let r = &mut reports[i];
                    r.revised_s = Some(d.frame as f64 * FRAME_PERIOD_S);
                    if d.swapped {
                        r.revised_from_motor = Some(first);
                        r.isolated_motor = Some(d.motor);
                        r.mode_estimate = Some(d.mode_estimate);
                        r.loss_estimate = Some(d.loss_estimate);
                    } else {
                        r.isolated_pair = true;
                    }
                }
                None => false_alarms += 1,
            }
            continue;
        }
        let chosen =
            own.or_else(|| (0..reports.len()).find(|&i| explains(i, coaxial_partner(d.motor))));
        match chosen {
            Some(i) => {
                taken[i] = true;
                let r = &mut reports[i];
                let detected = onset as f64 * FRAME_PERIOD_S;
                r.detected_s = Some(detected);
                r.detection_delay_s = Some(detected - r.t_s);
                r.isolated_s = Some(d.frame as f64 * FRAME_PERIOD_S);
                r.loss_estimate = Some(d.loss_estimate);
                r.isolation_confidence = Some(d.confidence);
                r.mode_estimate = Some(d.mode_estimate);
                if d.withheld {
                    r.withheld_motors = Some([d.motor, coaxial_partner(d.motor)]);
                } else {
                    r.isolated_motor = Some(d.motor);
                }
            }
            None => false_alarms += 1,
        }
    }
    false_alarms
}

/// Accumulates the metrics frame by frame. Allocates once, in [`MetricsRecorder::new`] (or,
/// with [`MetricsRecorder::spill_errors_to`], keeps the per-frame errors in a scratch file).
#[derive(Debug, Clone)]
pub struct MetricsRecorder {
    config: MetricsConfig,
    settle_frame: u64,
    errors_m: ErrorSeries,
    sum_sq_error: f64,
    settled_frames: u64,
    max_error_m: f64,
    effort: [f64; 4],
    last_cmd: Option<[f64; ROTOR_COUNT]>,
    last_speed: Option<[f64; ROTOR_COUNT]>,
    cmd_tv: f64,
    speed_tv: f64,
    /// The nominal command range: a command at either end is on a rail.
    cmd_range_rad_s: [f64; 2],
    frames: u64,
    rail_frames: u64,
    torque_limited_frames: u64,
    max_motor_torque_n_m: f64,
    sum_sq_tracking: f64,
    max_yaw_rate_rad_s: f64,
}

impl MetricsRecorder {
    /// A recorder for a run of `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let config = scenario.metrics;
        Self {
            config,
            settle_frame: octo_model::frame_at_or_after(config.settle_s),
            errors_m: ErrorSeries::with_capacity(scenario.frames() as usize + 1),
            sum_sq_error: 0.0,
            settled_frames: 0,
            max_error_m: 0.0,
            effort: [0.0; 4],
            last_cmd: None,
            last_speed: None,
            cmd_tv: 0.0,
            speed_tv: 0.0,
            cmd_range_rad_s: [
                scenario.vehicle.rotor_speed_min_rad_s,
                scenario.vehicle.rotor_speed_max_rad_s,
            ],
            frames: 0,
            rail_frames: 0,
            torque_limited_frames: 0,
            max_motor_torque_n_m: 0.0,
            sum_sq_tracking: 0.0,
            max_yaw_rate_rad_s: 0.0,
        }
    }

    /// Bounded memory for long runs: from now on the per-frame tracking errors (which the
    /// fault reports need at the end) go to `file`, a scratch file open for reading and
    /// writing that nothing else uses (create it and unlink it at once), 64 kB at a time. The
    /// metrics are the same bit for bit.
    pub fn spill_errors_to(&mut self, file: std::fs::File) {
        self.errors_m.spill_to(file);
    }

    /// Records the next frame (frames must come in order, starting at 0).
    pub fn record(&mut self, r: &FrameRecord<'_>) {
        let frame = self.errors_m.len();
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
        let [low, high] = self.cmd_range_rad_s;
        self.frames += 1;
        if r.rotor_cmd_rad_s.iter().any(|&c| c <= low || c >= high) {
            self.rail_frames += 1;
        }
        if r.motor_torque_limited {
            self.torque_limited_frames += 1;
        }
        for i in 0..ROTOR_COUNT {
            let miss = r.rotor_cmd_rad_s[i] - r.rotor_speed_rad_s[i];
            self.sum_sq_tracking += miss * miss;
            self.max_motor_torque_n_m = self.max_motor_torque_n_m.max(r.motor_torque_n_m[i].abs());
        }
        if frame >= self.settle_frame {
            self.max_yaw_rate_rad_s = self.max_yaw_rate_rad_s.max(r.yaw_rate_rad_s.abs());
        }
    }

    /// Actuation figures so far.
    pub fn actuation(&self) -> Actuation {
        let frames = self.frames.max(1) as f64;
        Actuation {
            rail_fraction: self.rail_frames as f64 / frames,
            torque_limited_fraction: self.torque_limited_frames as f64 / frames,
            max_motor_torque_n_m: self.max_motor_torque_n_m,
            rms_speed_tracking_rad_s: (self.sum_sq_tracking / (frames * ROTOR_COUNT as f64)).sqrt(),
            max_yaw_rate_rad_s: self.max_yaw_rate_rad_s,
        }
    }

    /// Tracking error of the last frame recorded, m.
    pub fn last_error_m(&self) -> Option<f64> {
        self.errors_m.last()
    }

    /// Per-fault reports over the frames recorded so far (FDD fields left empty).
    pub fn fault_reports(&self, faults: &[Fault]) -> Vec<FaultReport> {
        let mut sorted = faults.to_vec();
        sorted.sort_by(|a, b| a.t_s.total_cmp(&b.t_s));
        let recorded = self.errors_m.len();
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
                let pre_max = self.errors_m.max(start.saturating_sub(pre_frames), start);
                let max_deviation_m = self.errors_m.max(start, end);
                let band = self
                    .config
                    .recovery_band_m
                    .max(self.config.recovery_band_factor * pre_max)
                    .max(
                        pre_max
                            + self.config.recovery_peak_fraction
                                * (max_deviation_m - pre_max).max(0.0),
                    );
                // The last frame of the window outside the band.
                let mut outside = None;
                self.errors_m.for_each(start, end, |k, e| {
                    if e > band {
                        outside = Some(k - start);
                    }
                });
                let recovery_s = match outside {
                    None => Some(0.0),
                    Some(last) if last + 1 == end - start => None,
                    Some(last) => Some((last + 1) as f64 * FRAME_PERIOD_S),
                };
                FaultReport {
                    t_s: f.t_s,
                    motor: f.motor,
                    loss: f.loss,
                    noise_sigma_rad_s: f.noise_sigma_rad_s,
                    mode: f.mode,
                    max_deviation_m,
                    recovery_band_m: band,
                    recovery_s,
                    detected_s: None,
                    detection_delay_s: None,
                    isolated_s: None,
                    isolated_motor: None,
                    withheld_motors: None,
                    isolation_confidence: None,
                    loss_estimate: None,
                    mode_estimate: None,
                    revised_s: None,
                    revised_from_motor: None,
                    isolated_pair: false,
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

fn total_variation(a: &[f64; ROTOR_COUNT], b: &[f64; ROTOR_COUNT]) -> f64 {
    a.iter().zip(b).map(|(x, y)| (x - y).abs()).sum()
}
