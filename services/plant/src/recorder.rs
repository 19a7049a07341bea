//! The flight recorder: everything a run's summary and time series are made of, fed once per
//! frame. It sits next to the plant because only the plant knows the true state.
//!
//! Per frame k: [`FlightRecorder::begin_frame`] hashes the state into the digest and checks for
//! a crash; [`FlightRecorder::record`] takes what the stages produced for frame k (virtual input,
//! fault estimate, motor command). [`FlightRecorder::finish`] builds the [`Summary`]. Nothing
//! allocates per frame: the time series and the decision list are reserved up front. For runs
//! of any length, [`FlightRecorder::keep_bounded`]: the time series rows are taken as they
//! come ([`FlightRecorder::take_rows`]) and the per-frame errors spilled to a scratch file.

use octo_model::{FRAME_PERIOD_S, ROTOR_COUNT};
use shared_types::flight::Flight;
use shared_types::messages::{FaultEstimate, VirtualInput};
use shared_types::metrics::{
    ComputeCost, Detection, FrameRecord, MetricsRecorder, Summary, TOUCHDOWNS_LISTED, Touchdown,
    TrajectoryDigest, attribute_detections,
};
use shared_types::scenario::{FailureMode, Fault, Method, Scenario};

use crate::Plant;
use crate::timeseries::{Timeseries, TimeseriesRow};

/// What a finished run produced.
#[derive(Debug, Clone)]
pub struct FlightRecord {
    pub summary: Summary,
    pub timeseries: Timeseries,
    /// Every FDD decision, in order.
    pub detections: Vec<Detection>,
}

/// The recorder of one run.
#[derive(Debug, Clone)]
pub struct FlightRecorder {
    metrics: MetricsRecorder,
    digest: TrajectoryDigest,
    timeseries: Timeseries,
    detections: Vec<Detection>,
    every: u64,
    failed_mask: u8,
    withheld_mask: u8,
    /// Loss already attributed to earlier decisions, per motor (so a later decision on the same
    /// motor reports only its own share).
    attributed_loss: [f64; ROTOR_COUNT],
    crash_t_s: Option<f64>,
    /// True while no foot is on the ground (None before the first frame).
    airborne: Option<bool>,
    /// The velocity (world, m/s) and tilt (rad) of the last frame in the air: a touchdown's
    /// speeds are those of the moment before contact (within one frame on the gear, its
    /// damper already takes ~0.5 m/s off a 14 m/s impact).
    last_in_air: ([f64; 3], f64),
    touchdowns: Vec<Touchdown>,
    touchdowns_unlisted: u64,
}

impl FlightRecorder {
    /// A recorder for `scenario`.
    pub fn new(scenario: &Scenario) -> Self {
        let every = u64::from(scenario.output.timeseries_every_frames.max(1));
        Self {
            metrics: MetricsRecorder::new(scenario),
            digest: TrajectoryDigest::default(),
            timeseries: Timeseries::with_capacity((scenario.frames() / every + 1) as usize),
            detections: Vec::with_capacity(4 * ROTOR_COUNT),
            every,
            failed_mask: 0,
            withheld_mask: 0,
            attributed_loss: [0.0; ROTOR_COUNT],
            crash_t_s: None,
            airborne: None,
            last_in_air: ([0.0; 3], 0.0),
            touchdowns: Vec::with_capacity(TOUCHDOWNS_LISTED),
            touchdowns_unlisted: 0,
        }
    }

    /// Bounded memory, for runs of any length (the multi-process plant): the time series rows
    /// are no longer kept (take each frame's with [`FlightRecorder::take_rows`]; the finished
    /// record's time series is empty) and, given a scratch file, the per-frame tracking errors
    /// go to it ([`MetricsRecorder::spill_errors_to`]). The summary is the same bit for bit.
    pub fn keep_bounded(&mut self, spill: Option<std::fs::File>) {
        self.timeseries = Timeseries::with_capacity(1);
        if let Some(file) = spill {
            self.metrics.spill_errors_to(file);
        }
    }

    /// The time series rows recorded since the last call (with
    /// [`FlightRecorder::keep_bounded`], at most one).
    pub fn take_rows(&mut self) -> std::vec::Drain<'_, TimeseriesRow> {
        self.timeseries.rows.drain(..)
    }

    /// Hashes the plant's state of its current frame and checks for a crash. Returns `false`
    /// when the vehicle has crashed: the run ends at this frame.
    pub fn begin_frame(&mut self, plant: &Plant) -> bool {
        self.digest.update(plant.state_array());
        self.note_ground(plant);
        if plant.crashed() {
            self.crash_t_s = Some(plant.frame() as f64 * FRAME_PERIOD_S);
            return false;
        }
        true
    }

    /// Notes a touchdown: the first frame with a foot on the ground after one with none,
    /// with the speeds and tilt of the frame before.
    fn note_ground(&mut self, plant: &Plant) {
        let on_ground = plant.on_ground();
        if self.airborne == Some(true) && on_ground {
            let ([vx, vy, vz], tilt_rad) = self.last_in_air;
            let t = Touchdown {
                t_s: plant.frame() as f64 * FRAME_PERIOD_S,
                vertical_speed_m_s: -vz,
                horizontal_speed_m_s: vx.hypot(vy),
                tilt_rad,
                hard: plant.crashed(),
            };
            if self.touchdowns.len() < TOUCHDOWNS_LISTED {
                self.touchdowns.push(t);
            } else {
                self.touchdowns_unlisted += 1;
            }
        }
        if !on_ground {
            let s = plant.state();
            self.last_in_air = (s.velocity_m_s.into(), s.tilt_rad());
        }
        self.airborne = Some(!on_ground);
    }

    /// Records frame k (the plant's current frame, before it steps): the virtual input, the
    /// fault estimate and the motor command the stages produced for it.
    pub fn record(
        &mut self,
        plant: &Plant,
        u: &VirtualInput,
        estimate: &FaultEstimate,
        cmd: &[f64; ROTOR_COUNT],
    ) {
        let k = plant.frame();
        let truth = plant.state();
        self.metrics.record(&FrameRecord {
            position_m: &truth.position_m.into(),
            position_ref_m: &u.position_ref_m,
            thrust_n: u.thrust_n,
            torque_n_m: &u.torque_n_m,
            rotor_cmd_rad_s: cmd,
            rotor_speed_rad_s: &truth.rotor_speed_rad_s,
            motor_torque_n_m: plant.motor_torque_n_m(),
            motor_torque_limited: plant.motor_torque_limited(),
            yaw_rate_rad_s: truth.body_rate_rad_s.z,
        });
        self.record_decisions(k, estimate);
        if k.is_multiple_of(self.every) {
            let error = self.metrics.last_error_m().unwrap_or(0.0);
            self.timeseries.push(TimeseriesRow::new(
                k,
                &truth,
                u,
                cmd,
                plant.condition(),
                estimate,
                error,
            ));
        }
    }

    /// Turns the estimate's new isolations and withheld pairs into decisions, and keeps the
    /// latest decision's loss estimate current until the next fault is detected. A motor
    /// declared while its coaxial partner's declaration is withdrawn (or while the partner is
    /// declared for the same detection) is a revision of the partner's decision.
    fn record_decisions(&mut self, k: u64, estimate: &FaultEstimate) {
        if let Some(last) = self.detections.last_mut()
            && estimate.detected_frame == last.detected_frame
        {
            let i = usize::from(last.motor - 1);
            let deficit = |m: usize| 1.0 - estimate.health[m] - self.attributed_loss[m];
            last.loss_estimate = if last.withheld {
                deficit(i) + deficit(i ^ 1)
            } else {
                deficit(i)
            };
        }
        // Against the previous frame's masks: a declaration withdrawn (revised, or a
        // transient) and made again later is a new decision.
        let isolated = estimate.failed_mask & !self.failed_mask;
        let cleared = self.failed_mask & !estimate.failed_mask;
        // A withheld pair is one decision, named by its upper (odd) motor.
        let withheld = estimate.withheld_mask & !self.withheld_mask & 0b0101_0101;
        let before = self.failed_mask;
        let withheld_before = self.withheld_mask;
        self.failed_mask = estimate.failed_mask;
        self.withheld_mask = estimate.withheld_mask;
        if (isolated | withheld) == 0 {
            return;
        }
        // The previous decision's estimate is final: later losses on its motors are new (a
        // decision withdrawn now leaves no loss behind).
        if let Some(last) = self.detections.last() {
            let i = usize::from(last.motor - 1);
            if last.withheld {
                self.attributed_loss[i] = 1.0 - estimate.health[i];
                self.attributed_loss[i ^ 1] = 1.0 - estimate.health[i ^ 1];
            } else if cleared & (1 << i) == 0 {
                self.attributed_loss[i] += last.loss_estimate;
            }
        }
        for i in 0..ROTOR_COUNT {
            let bit = 1u8 << i;
            if (isolated | withheld) & bit == 0
                || self.detections.len() >= self.detections.capacity()
            {
                continue;
            }
            let partner = i ^ 1;
            let pbit = 1u8 << partner;
            let swapped = cleared & pbit != 0;
            // The partner declared for this same detection: before (its decision carries
            // this detection's frame) or at this frame (the first of the two recorded).
            let same_detection = (before & pbit != 0
                && self.detections.iter().rev().any(|d| {
                    usize::from(d.motor - 1) == partner
                        && d.detected_frame == estimate.detected_frame.min(k)
                }))
                || (isolated & pbit != 0 && partner < i)
                // The pair was withheld and is declared now.
                || withheld_before & (1 << (i & !1)) != 0;
            let revises =
                (withheld & bit == 0 && (swapped || same_detection)).then_some(partner as u8 + 1);
            let mode_estimate = if estimate.stopped_mask & bit != 0 {
                FailureMode::MotorStop
            } else if estimate.runaway_mask & bit != 0 {
                FailureMode::PropLoss
            } else {
                FailureMode::Effectiveness
            };
            self.detections.push(Detection {
                frame: k,
                motor: i as u8 + 1,
                detected_frame: estimate.detected_frame.min(k),
                withheld: withheld & bit != 0,
                confidence: estimate.isolation_confidence,
                loss_estimate: 1.0 - estimate.health[i] - self.attributed_loss[i],
                revises,
                swapped,
                mode_estimate,
            });
        }
    }

    /// Ends the run: the final state goes into the digest (unless the run ended in a crash)
    /// and the summary is built.
    pub fn finish(
        self,
        flight: &Flight,
        method: Method,
        plant: &Plant,
        compute: ComputeCost,
    ) -> FlightRecord {
        self.finish_with(flight, method, plant, compute, &[])
    }

    /// [`FlightRecorder::finish`] with faults injected during the run: they get fault reports
    /// like the scenario's own, so the FDD's detections of them are attributed.
    pub fn finish_with(
        mut self,
        flight: &Flight,
        method: Method,
        plant: &Plant,
        compute: ComputeCost,
        injected: &[Fault],
    ) -> FlightRecord {
        let scenario = &flight.scenario;
        let steps = plant.frame();
        if self.crash_t_s.is_none() {
            self.digest.update(plant.state_array());
            self.note_ground(plant);
            if plant.crashed() {
                self.crash_t_s = Some(steps as f64 * FRAME_PERIOD_S);
            }
        }
        let mut all_faults = flight.faults.clone();
        all_faults.extend_from_slice(injected);
        let mut faults = self.metrics.fault_reports(&all_faults);
        let false_alarms = attribute_detections(&mut faults, &self.detections);
        let summary = Summary {
            scenario: scenario.name.clone(),
            method: method.name().to_string(),
            seed: flight.seed,
            world: shared_types::metrics::WorldSummary::of(flight),
            settings: shared_types::settings::StageSettings::of(scenario),
            duration_s: scenario.duration_s,
            steps,
            crashed: self.crash_t_s.is_some(),
            crash_t_s: self.crash_t_s,
            tracking: self.metrics.tracking(),
            faults,
            effort: self.metrics.effort(),
            smoothness: self.metrics.smoothness(),
            actuation: self.metrics.actuation(),
            touchdowns: self.touchdowns,
            touchdowns_unlisted: self.touchdowns_unlisted,
            false_alarms,
            compute,
            final_state: plant.state().summary_vector().to_vec(),
            trajectory_digest: self.digest.hex(),
            timing: None,
            incidents: Vec::new(),
            injections: Vec::new(),
        };
        FlightRecord {
            summary,
            timeseries: self.timeseries,
            detections: self.detections,
        }
    }
}
