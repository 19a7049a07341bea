//! `octo-fdd`: fault detection and isolation: a nonlinear Thau observer on the attitude (the seed's
//! eqs. 24–26) and a detector that turns its residuals into a fault estimate.
//!
//! May depend on: `octo-model` (B, Table II), `shared-types` (without `zero-copy`),
//! `nalgebra`, `serde`, `toml` (the calibration file). No transport, no runtime, no other
//! stage's crate; the process `octo-fdd` lives in `process/`.
//!
//! # Layout
//! - [`observer`]: the Thau observer, its Riccati gain design and the Lipschitz check.
//! - [`calibration`]: the reviewed calibration file (`services/fdd/calibration.toml`, written by
//!   `octo calibrate-fdd`) the default thresholds come from.
//! - [`FaultDetector`]: detection, isolation and loss estimation (its doc gives the cycle).
//!
//! Pure library: samples in, estimates out; no clock, no I/O, no allocation per frame.

#![forbid(unsafe_code)]

pub mod calibration;
pub mod observer;

use octo_model::effectiveness::{EffectivenessMatrix, residual_sign_table};
use octo_model::params::VehicleParams;
use octo_model::{FrameGap, ROTOR_COUNT};
use serde::{Deserialize, Serialize};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{FaultEstimate, Header, NOT_DETECTED, StateSample};

pub use observer::{ObserverGains, ThauObserver};

/// Largest body rate of the envelope over which the observer's convergence condition is
/// checked, rad/s.
pub const ENVELOPE_RATE_RAD_S: f64 = 2.0;

/// Detector settings.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DetectorConfig {
    /// Observer bandwidths.
    pub observer: ObserverGains,
    /// Thresholds on the filtered |r − baseline| for roll, pitch, yaw, rad (yaw is not used to
    /// detect). Default: the calibration file's ([`calibration::calibrated`]).
    pub threshold_rad: [f64; 3],
    /// Roll or pitch filtered residual must stay above its threshold this many consecutive
    /// samples (frames, unless the stage skipped some in real time).
    pub persistence_frames: u32,
    /// Frames from the start of the flight before the detector arms: the take-off, while the
    /// observer converges from its first sample and the vehicle leaves the ground (autopilots
    /// hold their failure detectors until airborne too). The baseline and the noise estimate
    /// adapt meanwhile.
    pub arming_frames: u64,
    /// Time constant of the first-order filter on the residual the thresholds are compared
    /// with, s: the residual's noise is the attitude noise high-passed by the observer, a loss
    /// a step through the observer's 25 rad/s dynamics, so a short filter removes most of the
    /// first and little of the second.
    pub residual_filter_time_constant_s: f64,
    /// Time constant of the baseline that follows slow residual offsets while armed (an
    /// undetected small loss, a model mismatch, a drift), s.
    pub baseline_time_constant_s: f64,
    /// Time constant of the loss estimate's adaptation (the estimate is driven until the
    /// roll/pitch residual it leaves is zero), s. Slower than the observer (1/25 s) so the loop
    /// keeps its margin.
    pub loss_adaptation_time_constant_s: f64,
    /// A suspicion whose estimated loss is still below this after `retract_after_frames` is
    /// withdrawn (a transient, not a failure): the health is restored, nothing is declared.
    pub min_loss: f64,
    /// Frames after a detection before a suspicion may be withdrawn.
    pub retract_after_frames: u32,
    /// Probability the upper/lower decision must reach before one rotor of the pair is
    /// declared; below it after `resolve_max_frames` the isolation is withheld.
    pub isolation_confidence: f64,
    /// Frames of yaw evidence gathered at least before the upper/lower decision.
    pub resolve_min_frames: u32,
    /// Frames of yaw evidence gathered at most; then the isolation is withheld ("1 or 2").
    pub resolve_max_frames: u32,
    /// How many consecutive frames of the yaw residual's noise count as one independent
    /// sample in the decision's noise model (the residual's noise is not white).
    pub noise_correlation_frames: f64,
    /// Smallest yaw-residual noise the decision assumes, rad (the noise is estimated while
    /// armed; this keeps a noise-free world from claiming infinite confidence).
    pub min_yaw_noise_rad: f64,
    /// After an isolation, frames the loss estimate keeps adapting before the residual becomes
    /// the new baseline and the detector re-arms.
    pub settle_frames: u32,
    /// Frames that may be missing between two samples (a stage that fell behind in real time
    /// takes the newest sample) and still be integrated over as one step.
    pub max_bridged_gap_frames: u32,
    /// After a longer gap the observer restarts on the measurement and decisions are held
    /// this many frames (the baseline is kept). A suspicion in progress is kept.
    pub resync_frames: u32,
}

impl Default for DetectorConfig {
    fn default() -> Self {
        Self {
            observer: ObserverGains::default(),
            threshold_rad: calibration::calibrated().detector.threshold_rad,
            persistence_frames: calibration::calibrated().detector.persistence_frames,
            arming_frames: 1000,
            residual_filter_time_constant_s: 0.01,
            baseline_time_constant_s: 5.0,
            loss_adaptation_time_constant_s: 0.1,
            min_loss: 0.1,
            retract_after_frames: 150,
            isolation_confidence: 0.99,
            resolve_min_frames: 30,
            resolve_max_frames: 2000,
            noise_correlation_frames: 20.0,
            min_yaw_noise_rad: 1e-5,
            settle_frames: 500,
            max_bridged_gap_frames: 4,
            resync_frames: 25,
        }
    }
}

/// Where the detector is in its cycle.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    /// Watching for a roll/pitch residual above threshold; counts consecutive frames.
    Armed { above: u32 },
    /// A fault was detected on a coaxial pair; its loss is shared between the two while the
    /// yaw evidence accumulates.
    Resolving,
    /// A motor was isolated (or the isolation withheld) at `since`; the loss estimate adapts.
    Settling { since: u64 },
    /// The observer restarted after a gap in the samples; no decision before `until`.
    Resync { until: u64 },
}

/// The fault being worked on: the candidate motors, their health before it, its estimated
/// loss and the yaw evidence.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Track {
    /// Candidate motors (0-based): the pair, or one motor when its partner is out.
    motors: [usize; 2],
    count: usize,
    /// Health of each candidate before this fault.
    prior: [f64; 2],
    /// Estimated loss ε̂ of this fault (shared between the candidates while two remain).
    loss: f64,
    /// Σ yaw residual since the detection, rad, and the number of frames summed.
    yaw_sum_rad: f64,
    frames: u32,
}

/// The detector: observer, baseline, thresholds, isolation, loss estimate.
///
/// Cycle:
/// - **armed** — the baseline follows slow offsets of the residual and the residual's noise is
///   estimated; a filtered roll or pitch residual (minus baseline) above threshold for
///   `persistence_frames` is a **detection**. Its roll/pitch direction names the coaxial pair
///   (each arm's rotors push at the same point, so roll and pitch cannot tell them apart).
/// - **resolving** — the pair's loss is shared between its two rotors (health 1 − ε̂/2 each, in
///   the observer's model and in the estimate the allocator reads, the pair in `suspect_mask`),
///   ε̂ adapts until the roll/pitch residual is explained, and the yaw residual — where the
///   rotors differ, spinning in opposite directions — is summed. When its mean makes one rotor
///   the failed one with probability ≥ `isolation_confidence` (after `resolve_min_frames`), that
///   rotor is **isolated** with the whole ε̂; after `resolve_max_frames` without it, the
///   isolation is **withheld** (the pair in `withheld_mask`, the loss stays shared). A
///   suspicion whose ε̂ stays below `min_loss` is withdrawn.
/// - **settling** — ε̂ keeps adapting for `settle_frames`; then the residual becomes the new
///   baseline and the detector re-arms for the next fault. A declaration whose ε̂ has fallen
///   under `min_loss` by then is withdrawn (the motor's bit cleared, its health restored).
#[derive(Debug, Clone)]
pub struct FaultDetector {
    config: DetectorConfig,
    observer: ThauObserver,
    b: EffectivenessMatrix,
    signs: [[i8; 3]; ROTOR_COUNT],
    /// 1/(I·k₂) per axis: the observer's steady residual per unit torque mismatch, rad/(N·m).
    residual_per_torque: [f64; 3],
    /// Smallest squared speed at which a rotor's loss is observable, rad²/s²: below it (an
    /// allocator that stopped using the rotor) the estimate holds.
    observable_sq_rad2_s2: f64,
    health: [f64; ROTOR_COUNT],
    failed_mask: u8,
    suspect_mask: u8,
    withheld_mask: u8,
    detected_frame: u64,
    confidence: f64,
    baseline: [f64; 3],
    filtered: [f64; 3],
    noise_var: [f64; 3],
    track: Option<Track>,
    phase: Phase,
    gap: FrameGap,
}

/// Logistic function: the probability of a log-likelihood ratio.
fn probability(llr: f64) -> f64 {
    1.0 / (1.0 + (-llr).exp())
}

impl FaultDetector {
    /// A detector for `params`.
    pub fn new(params: VehicleParams, config: DetectorConfig) -> Self {
        let b = octo_model::effectiveness::effectiveness_matrix(&params);
        let (_, k2) = observer::riccati_gains(config.observer.attitude_omega_rad_s);
        Self {
            config,
            observer: ThauObserver::new(params, config.observer),
            b,
            signs: residual_sign_table(&b),
            residual_per_torque: params.inertia_kg_m2.map(|i| 1.0 / (i * k2)),
            observable_sq_rad2_s2: (OBSERVABLE_SPEED_FRACTION
                * params.hover_rotor_speed_rad_s(ROTOR_COUNT))
            .powi(2),
            health: [1.0; ROTOR_COUNT],
            failed_mask: 0,
            suspect_mask: 0,
            withheld_mask: 0,
            detected_frame: NOT_DETECTED,
            confidence: 0.0,
            baseline: [0.0; 3],
            filtered: [0.0; 3],
            noise_var: [0.0; 3],
            track: None,
            phase: Phase::Armed { above: 0 },
            gap: FrameGap::default(),
        }
    }

    /// Motors declared failed so far (bit i-1 for motor i).
    pub fn failed_mask(&self) -> u8 {
        self.failed_mask
    }

    /// The current health estimate (1 − ε̂ per motor).
    pub fn health(&self) -> &[f64; ROTOR_COUNT] {
        &self.health
    }

    /// The healthy motor whose Table II pattern best matches the residuals (normalised by the
    /// thresholds), 0-based, or `None` when every motor is already declared failed. The
    /// paper's isolation rule, kept as the reference the tests compare with.
    pub fn isolate(&self, residual_rad: &[f64; 3]) -> Option<usize> {
        let th = self.config.threshold_rad;
        let normalised: [f64; 3] = std::array::from_fn(|k| residual_rad[k] / th[k]);
        (0..ROTOR_COUNT)
            .filter(|i| self.failed_mask & (1 << i) == 0)
            .map(|i| {
                let score: f64 = (0..3)
                    .map(|k| normalised[k] * f64::from(self.signs[i][k]))
                    .sum();
                (i, score)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// The steady residual (roll, pitch, yaw) a unit loss of motor `i` leaves at squared speed
    /// `sq`: r = −ε·g with g = B_τ,i·Ω²/(I·k₂).
    fn unit_residual(&self, i: usize, sq: f64) -> [f64; 3] {
        std::array::from_fn(|k| self.b[(k + 1, i)] * sq * self.residual_per_torque[k])
    }

    /// The coaxial pair whose roll/pitch direction best explains `r` (0-based upper motor),
    /// among pairs with a motor not yet wholly failed.
    fn pair_of(&self, r: &[f64; 3]) -> Option<usize> {
        let th = self.config.threshold_rad;
        (0..ROTOR_COUNT)
            .step_by(2)
            .filter(|&i| self.health[i] > 0.0 || self.health[i + 1] > 0.0)
            .map(|i| {
                let g = self.unit_residual(i, 1.0);
                let (gx, gy) = (g[0] / th[0], g[1] / th[1]);
                let norm = (gx * gx + gy * gy).sqrt().max(f64::MIN_POSITIVE);
                (i, -(r[0] / th[0] * gx + r[1] / th[1] * gy) / norm)
            })
            .max_by(|a, b| a.1.total_cmp(&b.1))
            .map(|(i, _)| i)
    }

    /// The loss mismatch ε − ε̂ the roll/pitch residual `r` implies for `track` (least squares
    /// on the unit residual at the candidates' mean squared speed), or `None` when the
    /// candidates do not spin.
    fn loss_mismatch(
        &self,
        track: &Track,
        r: &[f64; 3],
        speed: &[f64; ROTOR_COUNT],
    ) -> Option<f64> {
        let candidates = &track.motors[..track.count];
        if candidates
            .iter()
            .any(|&i| speed[i] * speed[i] < self.observable_sq_rad2_s2)
        {
            return None;
        }
        let sq = candidates.iter().map(|&i| speed[i] * speed[i]).sum::<f64>() / track.count as f64;
        let g = self.unit_residual(track.motors[0], sq);
        let gg = g[0] * g[0] + g[1] * g[1];
        (gg > 0.0).then(|| -(r[0] * g[0] + r[1] * g[1]) / gg)
    }

    /// Writes `track`'s loss into the health of its candidates.
    fn apply(&mut self, track: &Track) {
        let share = track.loss / track.count as f64;
        for (&i, &prior) in track.motors[..track.count].iter().zip(&track.prior) {
            self.health[i] = (prior - share).max(0.0);
        }
    }

    /// Starts working on a fault detected at `frame` with filtered residual `rf`.
    fn detect(&mut self, frame: u64, rf: &[f64; 3], speed: &[f64; ROTOR_COUNT]) -> Phase {
        let Some(upper) = self.pair_of(rf) else {
            return Phase::Armed { above: 0 };
        };
        let (motors, count) = match (self.health[upper] > 0.0, self.health[upper + 1] > 0.0) {
            (true, true) => ([upper, upper + 1], 2),
            (true, false) => ([upper, upper], 1),
            _ => ([upper + 1, upper + 1], 1),
        };
        let mut track = Track {
            motors,
            count,
            prior: [self.health[motors[0]], self.health[motors[1]]],
            loss: 0.0,
            yaw_sum_rad: 0.0,
            frames: 0,
        };
        track.loss = self
            .loss_mismatch(&track, rf, speed)
            .unwrap_or(0.0)
            .clamp(0.0, 1.0);
        self.detected_frame = frame;
        self.apply(&track);
        self.track = Some(track);
        if count == 1 {
            self.declare(motors[0], 1.0);
            Phase::Settling { since: frame }
        } else {
            self.suspect_mask |= (1 << motors[0]) | (1 << motors[1]);
            Phase::Resolving
        }
    }

    /// Declares motor `i` failed (isolated) with the given confidence; the track's loss is
    /// moved onto it alone.
    fn declare(&mut self, i: usize, confidence: f64) {
        if let Some(mut t) = self.track {
            let k = if t.motors[0] == i { 0 } else { 1 };
            for (&m, &prior) in t.motors[..t.count].iter().zip(&t.prior) {
                self.health[m] = prior;
            }
            t.motors = [i, i];
            t.prior = [t.prior[k], t.prior[k]];
            t.count = 1;
            self.apply(&t);
            self.track = Some(t);
        }
        self.suspect_mask = 0;
        self.failed_mask |= 1 << i;
        self.confidence = confidence;
    }

    /// Withdraws the suspicion: the candidates get their health back, nothing is declared.
    fn retract(&mut self) {
        if let Some(t) = self.track.take() {
            for (&m, &prior) in t.motors[..t.count].iter().zip(&t.prior) {
                self.health[m] = prior;
            }
        }
        self.suspect_mask = 0;
    }

    /// Adapts the track's loss on this frame's residual.
    fn adapt(&mut self, r: &[f64; 3], speed: &[f64; ROTOR_COUNT], step_s: f64) {
        let Some(mut t) = self.track else { return };
        if let Some(p) = self.loss_mismatch(&t, r, speed) {
            let gain = (step_s / self.config.loss_adaptation_time_constant_s).min(1.0);
            // One frame moves the estimate by at most `gain` (a residual spike is not a loss).
            t.loss = (t.loss + gain * p.clamp(-1.0, 1.0)).clamp(0.0, 1.0);
        }
        t.yaw_sum_rad += r[2];
        t.frames += 1;
        self.apply(&t);
        self.track = Some(t);
    }

    /// The upper/lower decision on the yaw evidence so far: (more likely motor, its
    /// probability).
    fn resolve(&self, t: &Track, speed: &[f64; ROTOR_COUNT]) -> (usize, f64) {
        let [i, j] = t.motors;
        let gi = self.unit_residual(i, speed[i] * speed[i])[2];
        let gj = self.unit_residual(j, speed[j] * speed[j])[2];
        // Mean yaw residual if i is the failed one (−μ if j is).
        let mu = -0.5 * t.loss * (gi - gj);
        let n = f64::from(t.frames.max(1));
        let mean = t.yaw_sum_rad / n;
        let sigma2 = self.noise_var[2].max(self.config.min_yaw_noise_rad.powi(2));
        let var = sigma2 * self.config.noise_correlation_frames.max(1.0) / n;
        let p_i = probability(2.0 * mean * mu / var);
        if p_i >= 0.5 { (i, p_i) } else { (j, 1.0 - p_i) }
    }

    /// Takes frame k's state sample, returns the fault estimate of frame k. Its residuals are
    /// relative to the baseline: what the thresholds are compared with (filtered).
    ///
    /// `dt_s` is the frame period. Frames missing since the previous sample (real time: the
    /// stage fell behind and took the newest) are integrated over as one longer step when at
    /// most `max_bridged_gap_frames`; after a longer gap the observer restarts on this sample
    /// and the detector holds its decisions for `resync_frames` (the jump of the state across
    /// the gap is not a fault).
    pub fn step(&mut self, sample: &StateSample, dt_s: f64) -> FaultEstimate {
        let frame = sample.header.frame;
        let gap = self.gap.frames(frame);
        if gap > u64::from(self.config.max_bridged_gap_frames) {
            self.observer.restart();
            self.filtered = [0.0; 3];
            self.phase = match self.phase {
                // Working on a fault: keep it, the observer restarts on the current model.
                Phase::Settling { .. } => Phase::Settling { since: frame },
                Phase::Resolving => Phase::Resolving,
                _ => Phase::Resync {
                    until: frame + u64::from(self.config.resync_frames),
                },
            };
        }
        // The time this step spans: one frame, or a bridged gap (a restart starts anew).
        let step_s = dt_s * gap.min(u64::from(self.config.max_bridged_gap_frames)) as f64;
        let speed = sample.rotor_speed_rad_s;
        let raw = self.observer.step(sample, &self.health, step_s);
        let r: [f64; 3] = std::array::from_fn(|k| raw[k] - self.baseline[k]);
        let a = step_s / (self.config.residual_filter_time_constant_s + step_s);
        for (f, rk) in self.filtered.iter_mut().zip(r) {
            *f += a * (rk - *f);
        }
        let rf = self.filtered;
        let th = self.config.threshold_rad;
        let roll_pitch_above = rf[0].abs() > th[0] || rf[1].abs() > th[1];
        let n = self.config.persistence_frames;
        self.phase = match self.phase {
            Phase::Armed { above } => {
                let armed = frame >= self.config.arming_frames;
                let above = if roll_pitch_above && armed {
                    above + 1
                } else {
                    0
                };
                if above == 0 {
                    let gain = (step_s / self.config.baseline_time_constant_s).min(1.0);
                    let noise_gain = (step_s / NOISE_TIME_CONSTANT_S).min(1.0);
                    for ((b, v), rk) in self.baseline.iter_mut().zip(&mut self.noise_var).zip(r) {
                        *b += gain * rk;
                        *v += noise_gain * (rk * rk - *v);
                    }
                }
                if above >= n.max(1) {
                    self.detect(frame, &rf, &speed)
                } else {
                    Phase::Armed { above }
                }
            }
            Phase::Resolving => {
                self.adapt(&r, &speed, step_s);
                match self.track {
                    None => Phase::Armed { above: 0 },
                    Some(t)
                        if t.frames >= self.config.retract_after_frames
                            && t.loss < self.config.min_loss =>
                    {
                        self.retract();
                        Phase::Armed { above: 0 }
                    }
                    Some(t) if t.frames >= self.config.resolve_min_frames => {
                        let (motor, p) = self.resolve(&t, &speed);
                        if p >= self.config.isolation_confidence {
                            self.declare(motor, p);
                            Phase::Settling { since: frame }
                        } else if t.frames >= self.config.resolve_max_frames {
                            self.suspect_mask = 0;
                            self.withheld_mask |= (1 << t.motors[0]) | (1 << t.motors[1]);
                            self.confidence = p;
                            Phase::Settling { since: frame }
                        } else {
                            Phase::Resolving
                        }
                    }
                    Some(_) => Phase::Resolving,
                }
            }
            Phase::Resync { until } => {
                if frame >= until {
                    Phase::Armed { above: 0 }
                } else {
                    Phase::Resync { until }
                }
            }
            Phase::Settling { since } => {
                self.adapt(&r, &speed, step_s);
                if frame.saturating_sub(since) >= u64::from(self.config.settle_frames) {
                    // Declared on a transient after all: the estimate fell back under
                    // `min_loss`, so the declaration is withdrawn too.
                    if let Some(t) = self.track
                        && t.loss < self.config.min_loss
                    {
                        for &m in &t.motors[..t.count] {
                            self.failed_mask &= !(1 << m);
                            self.withheld_mask &= !(1 << m);
                        }
                        self.retract();
                    }
                    // The adapted model explains the fault: what remains (filtered, so not a
                    // noise sample) is the new baseline.
                    self.track = None;
                    for (b, f) in self.baseline.iter_mut().zip(rf) {
                        *b += f;
                    }
                    self.filtered = [0.0; 3];
                    Phase::Armed { above: 0 }
                } else {
                    Phase::Settling { since }
                }
            }
        };
        FaultEstimate {
            header: Header {
                frame,
                sim_time_s: sample.header.sim_time_s,
                ..sample.header
            },
            residual_rad: rf,
            threshold_rad: th,
            health: self.health,
            failed_mask: self.failed_mask,
            suspect_mask: self.suspect_mask,
            withheld_mask: self.withheld_mask,
            detected_frame: self.detected_frame,
            isolation_confidence: self.confidence,
        }
    }
}

/// A rotor slower than this fraction of the hover speed leaves too little of its loss in the
/// residual to estimate it.
const OBSERVABLE_SPEED_FRACTION: f64 = 0.3;

/// Time constant of the residual-noise estimate made while armed, s.
const NOISE_TIME_CONSTANT_S: f64 = 2.0;

#[cfg(test)]
mod tests;

/// The state: the observer's estimate and memory, health, masks, the decision's phase and
/// track, baselines, filters and noise estimates, the frame gap (configuration, vehicle and B
/// are the run's and come from its spec).
impl Checkpointed for FaultDetector {
    fn save(&self, w: &mut StateWriter<'_>) {
        let (x, last) = self.observer.memory();
        w.f64s(&x.position_m);
        w.f64s(&x.attitude_rad);
        w.f64s(&x.velocity_m_s);
        w.f64s(&x.body_rate_rad_s);
        w.bool(last.is_some());
        let (p, a, u) = last.copied().unwrap_or_default();
        w.f64s(&p);
        w.f64s(&a);
        w.f64s(&u);
        w.f64s(&self.health);
        w.u64(u64::from(self.failed_mask));
        w.u64(u64::from(self.suspect_mask));
        w.u64(u64::from(self.withheld_mask));
        w.u64(self.detected_frame);
        w.f64(self.confidence);
        w.f64s(&self.baseline);
        w.f64s(&self.filtered);
        w.f64s(&self.noise_var);
        w.bool(self.track.is_some());
        let t = self.track.unwrap_or(Track {
            motors: [0; 2],
            count: 0,
            prior: [0.0; 2],
            loss: 0.0,
            yaw_sum_rad: 0.0,
            frames: 0,
        });
        w.u64(t.motors[0] as u64);
        w.u64(t.motors[1] as u64);
        w.u64(t.count as u64);
        w.f64s(&t.prior);
        w.f64(t.loss);
        w.f64(t.yaw_sum_rad);
        w.u64(u64::from(t.frames));
        let (tag, value) = match self.phase {
            Phase::Armed { above } => (0, u64::from(above)),
            Phase::Resolving => (1, 0),
            Phase::Settling { since } => (2, since),
            Phase::Resync { until } => (3, until),
        };
        w.u64(tag);
        w.u64(value);
        w.bool(self.gap.last().is_some());
        w.u64(self.gap.last().unwrap_or(0));
    }

    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        let x = observer::ObserverState {
            position_m: r.f64s()?,
            attitude_rad: r.f64s()?,
            velocity_m_s: r.f64s()?,
            body_rate_rad_s: r.f64s()?,
        };
        let has_last = r.bool()?;
        let last = (r.f64s()?, r.f64s()?, r.f64s()?);
        self.observer.resume(x, has_last.then_some(last));
        self.health = r.f64s()?;
        let mask = |r: &mut StateReader<'_>| r.index(256, "a motor mask").map(|m| m as u8);
        self.failed_mask = mask(r)?;
        self.suspect_mask = mask(r)?;
        self.withheld_mask = mask(r)?;
        self.detected_frame = r.u64()?;
        self.confidence = r.f64()?;
        self.baseline = r.f64s()?;
        self.filtered = r.f64s()?;
        self.noise_var = r.f64s()?;
        let has_track = r.bool()?;
        let motor = |r: &mut StateReader<'_>| {
            r.index(ROTOR_COUNT as u64, "a motor index")
                .map(|m| m as usize)
        };
        let track = Track {
            motors: [motor(r)?, motor(r)?],
            count: r.index(3, "a candidate count")? as usize,
            prior: r.f64s()?,
            loss: r.f64()?,
            yaw_sum_rad: r.f64()?,
            frames: r.index(1 << 32, "a frame count")? as u32,
        };
        self.track = has_track.then_some(track);
        let tag = r.index(4, "a phase")?;
        let value = r.u64()?;
        self.phase = match tag {
            0 => Phase::Armed {
                above: u32::try_from(value).map_err(|_| CheckpointError::Range("a count"))?,
            },
            1 => Phase::Resolving,
            2 => Phase::Settling { since: value },
            _ => Phase::Resync { until: value },
        };
        let has_gap = r.bool()?;
        let gap = r.u64()?;
        self.gap = FrameGap::resume(has_gap.then_some(gap));
        Ok(())
    }
}
