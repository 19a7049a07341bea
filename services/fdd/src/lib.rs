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
//! - [`speed`]: per-motor speed tracking against the nominal motor model driven by the
//!   commands (stopped motors, lost propellers).
//! - [`FaultDetector`]: detection, isolation, revision and loss estimation (its doc gives the
//!   cycle).
//!
//! Pure library: samples in, estimates out; no clock, no I/O, no allocation per frame.

#![forbid(unsafe_code)]

pub mod calibration;
pub mod observer;
pub mod speed;

use octo_model::effectiveness::{EffectivenessMatrix, residual_sign_table};
use octo_model::params::VehicleParams;
use octo_model::{FrameGap, ROTOR_COUNT};
use serde::{Deserialize, Serialize};
use shared_types::messages::checkpoint::{CheckpointError, Checkpointed, StateReader, StateWriter};
use shared_types::messages::{FaultEstimate, Header, NOT_DETECTED, StateSample};
use shared_types::scenario::StageWorld;
use speed::{MotorModel, MotorTolerance, SpeedTracker};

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
    /// Threshold on a rotor's filtered speed-tracking residual |Ω_measured − Ω̂|, rad/s (held
    /// for `persistence_frames`); 0 or infinite turns speed tracking off. Default: the
    /// calibration file's.
    pub speed_threshold_rad_s: f64,
    /// After a declaration, frames before a roll/pitch residual the declaration does not
    /// explain may revise it (the allocator's reconfiguration moves the rotor speeds apart
    /// first, and only then does a wrong choice show).
    pub revise_after_frames: u32,
    /// Estimated loss of a coaxial pair above which both of its rotors are declared (the
    /// pair's loss runs up to 2).
    pub pair_loss: f64,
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
            speed_threshold_rad_s: calibration::calibrated().detector.speed_threshold_rad_s,
            revise_after_frames: 20,
            pair_loss: 1.5,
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
    /// A motor was isolated (or the isolation withheld) at `since`; the loss estimate adapts,
    /// and `above` counts the consecutive frames of a roll/pitch residual the declaration does
    /// not explain.
    Settling { since: u64, above: u32 },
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
    /// Health of the pair's (upper, lower) rotors before this fault.
    pair_prior: [f64; 2],
    /// The declaration was revised once already (the partner was declared instead).
    revised: bool,
}

impl Track {
    /// The most loss the candidates can carry (1 per motor).
    fn cap(&self) -> f64 {
        self.count as f64
    }

    /// The upper rotor of the track's pair, 0-based.
    fn upper(&self) -> usize {
        self.motors[0] & !1
    }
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
    params: VehicleParams,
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
    revised_mask: u8,
    stopped_mask: u8,
    runaway_mask: u8,
    speed: SpeedTracker,
    /// Consecutive frames each rotor's speed residual has been beyond its threshold.
    speed_above: [u32; ROTOR_COUNT],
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
            params,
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
            revised_mask: 0,
            stopped_mask: 0,
            runaway_mask: 0,
            speed: SpeedTracker::new(
                MotorModel::nominal(&params, &StageWorld::default()),
                MotorTolerance::default(),
            ),
            speed_above: [0; ROTOR_COUNT],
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

    /// The detector for a flight stack configured with `world`: the rotors' nominal inertia
    /// enters the observer (their reaction and gyroscopic torques).
    pub fn with_world(mut self, world: StageWorld) -> Self {
        self.observer = self
            .observer
            .clone()
            .with_rotor_inertia(world.rotor_inertia_kg_m2);
        self.speed = SpeedTracker::new(
            MotorModel::nominal(&self.params, &world),
            MotorTolerance::default(),
        );
        self
    }

    /// Takes note of the motor commands applied from the previous sample to the next (the
    /// allocator's of the frame before, which the plant applies): the speed tracking's input.
    pub fn note_command(&mut self, rotor_speed_cmd_rad_s: &[f64; ROTOR_COUNT]) {
        self.speed.note_command(rotor_speed_cmd_rad_s);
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
            pair_prior: [self.health[upper], self.health[upper + 1]],
            revised: false,
        };
        track.loss = self
            .loss_mismatch(&track, rf, speed)
            .unwrap_or(0.0)
            .clamp(0.0, track.cap());
        self.detected_frame = frame;
        self.apply(&track);
        self.track = Some(track);
        if count == 1 {
            self.declare(motors[0], 1.0);
            Phase::Settling {
                since: frame,
                above: 0,
            }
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
        // The observer restarts on the declared model: what builds up from here is evidence
        // against it, not the decay of the error the fault left in the estimate.
        self.observer.restart();
        self.filtered = [0.0; 3];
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

    /// Whether the roll/pitch residual `rf` (above threshold) contradicts the current
    /// declaration: it points at the declaration's own pair and asks for more loss there than
    /// the declared rotors can carry, or the declared rotor no longer spins (the allocator
    /// switched it off), so its loss explains nothing. A residual pointing at another pair is
    /// left to the re-armed detector (a transient's other edge looks like one).
    fn contradiction(&self, rf: &[f64; 3], speed: &[f64; ROTOR_COUNT]) -> bool {
        let (Some(pair), Some(t)) = (self.pair_of(rf), self.track) else {
            return false;
        };
        if pair != t.upper() || (t.count == 2 && t.loss >= t.cap()) {
            // Another pair, or the whole pair is declared already: nothing more to take.
            return false;
        }
        match self.loss_mismatch(&t, rf, speed) {
            None => true,
            // The residual asks for well more loss than the declared rotors can carry.
            Some(m) => t.loss + m > t.cap() + REVISE_LOSS_MARGIN,
        }
    }

    /// Revises the declaration its own pair's residual contradicts: the partner instead of
    /// the declared rotor the first time, the whole pair after that (or when the partner is
    /// out already). The observer restarts on the measurement (its estimate was made with the
    /// wrong model).
    fn revise(&mut self, frame: u64) -> Phase {
        let Some(t) = self.track else {
            return Phase::Armed { above: 0 };
        };
        let upper = t.upper();
        let x = t.motors[0];
        let partner = x ^ 1;
        let partner_free = self.health[partner] > 0.0 && self.failed_mask & (1 << partner) == 0;
        let next = if t.count == 1 && !t.revised && partner_free {
            self.health[x] = t.prior[0];
            self.failed_mask &= !(1 << x);
            self.revised_mask |= 1 << x;
            self.failed_mask |= 1 << partner;
            Track {
                motors: [partner, partner],
                count: 1,
                prior: [self.health[partner]; 2],
                revised: true,
                yaw_sum_rad: 0.0,
                frames: 0,
                ..t
            }
        } else {
            for (&m, &prior) in t.motors[..t.count].iter().zip(&t.prior) {
                self.health[m] = prior;
            }
            self.failed_mask |= 0b11 << upper;
            self.withheld_mask &= !(0b11 << upper);
            Track {
                motors: [upper, upper + 1],
                count: 2,
                prior: t.pair_prior,
                loss: 2.0,
                revised: true,
                yaw_sum_rad: 0.0,
                frames: 0,
                ..t
            }
        };
        self.suspect_mask = 0;
        self.apply(&next);
        self.track = Some(next);
        self.observer.restart();
        self.filtered = [0.0; 3];
        Phase::Settling {
            since: frame,
            above: 0,
        }
    }

    /// Declares motor `i` failed on its speed tracking (stopped when `slow`, a runaway or
    /// lost propeller otherwise): no coaxial ambiguity. A suspicion on its pair is settled in
    /// its favour; a declaration of its partner is revised away.
    fn declare_by_speed(&mut self, i: usize, slow: bool, frame: u64) -> Phase {
        let partner = i ^ 1;
        let mut same_pair = false;
        if let Some(t) = self.track
            && t.upper() == (i & !1)
        {
            same_pair = true;
            for (&m, &prior) in t.motors[..t.count].iter().zip(&t.prior) {
                self.health[m] = prior;
            }
            if t.count == 1 && t.motors[0] == partner {
                self.failed_mask &= !(1 << partner);
                self.revised_mask |= 1 << partner;
            }
            self.suspect_mask = 0;
            self.track = None;
        }
        self.health[i] = 0.0;
        self.failed_mask |= 1 << i;
        if slow {
            self.stopped_mask |= 1 << i;
        } else {
            self.runaway_mask |= 1 << i;
        }
        self.detected_frame = frame;
        self.confidence = 1.0;
        self.observer.restart();
        self.filtered = [0.0; 3];
        match self.phase {
            // A suspicion on another pair carries on.
            Phase::Resolving if !same_pair && self.track.is_some() => Phase::Resolving,
            _ => Phase::Settling {
                since: frame,
                above: 0,
            },
        }
    }

    /// The observer's model of each rotor's effectiveness: the health estimate, except that a
    /// stopped motor's propeller still pushes at the speed it coasts at.
    fn model_health(&self) -> [f64; ROTOR_COUNT] {
        std::array::from_fn(|i| {
            if self.stopped_mask & (1 << i) != 0 {
                1.0
            } else {
                self.health[i]
            }
        })
    }

    /// The rotor whose speed residual has been beyond its threshold for `persistence_frames`,
    /// and whether it is slow, counting this frame.
    fn speed_verdict(&mut self, e: &[f64; ROTOR_COUNT], armed: bool) -> Option<(usize, bool)> {
        let th = self.config.speed_threshold_rad_s;
        let on = armed && th > 0.0 && th.is_finite();
        let mut verdict = None;
        let failed = self.failed_mask;
        for (i, (above, &ei)) in self.speed_above.iter_mut().zip(e).enumerate() {
            let slow = ei < -th;
            let free = failed & (1 << i) == 0;
            *above = if on && free && (slow || ei > th) {
                *above + 1
            } else {
                0
            };
            if verdict.is_none() && *above >= self.config.persistence_frames.max(1) {
                verdict = Some((i, slow));
            }
        }
        verdict
    }

    /// Adapts the track's loss on this frame's residual.
    fn adapt(&mut self, r: &[f64; 3], speed: &[f64; ROTOR_COUNT], step_s: f64) {
        let Some(mut t) = self.track else { return };
        if let Some(p) = self.loss_mismatch(&t, r, speed) {
            let gain = (step_s / self.config.loss_adaptation_time_constant_s).min(1.0);
            // One frame moves the estimate by at most `gain` (a residual spike is not a loss).
            t.loss = (t.loss + gain * p.clamp(-1.0, 1.0)).clamp(0.0, t.cap());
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
            self.speed.restart();
            self.filtered = [0.0; 3];
            self.phase = match self.phase {
                // Working on a fault: keep it, the observer restarts on the current model.
                Phase::Settling { .. } => Phase::Settling {
                    since: frame,
                    above: 0,
                },
                Phase::Resolving => Phase::Resolving,
                _ => Phase::Resync {
                    until: frame + u64::from(self.config.resync_frames),
                },
            };
        }
        // The time this step spans: one frame, or a bridged gap (a restart starts anew).
        let bridged = gap.min(u64::from(self.config.max_bridged_gap_frames));
        let step_s = dt_s * bridged as f64;
        let speed = sample.rotor_speed_rad_s;
        let a = step_s / (self.config.residual_filter_time_constant_s + step_s);
        let armed =
            frame >= self.config.arming_frames && !matches!(self.phase, Phase::Resync { .. });
        let speed_residual = self.speed.step(&speed, bridged, dt_s, a);
        if let Some((motor, slow)) = self.speed_verdict(&speed_residual, armed) {
            self.phase = self.declare_by_speed(motor, slow, frame);
        }
        let model_health = self.model_health();
        let raw = self.observer.step(sample, &model_health, step_s);
        let r: [f64; 3] = std::array::from_fn(|k| raw[k] - self.baseline[k]);
        for (f, rk) in self.filtered.iter_mut().zip(r) {
            *f += a * (rk - *f);
        }
        let rf = self.filtered;
        let th = self.config.threshold_rad;
        let roll_pitch_above = rf[0].abs() > th[0] || rf[1].abs() > th[1];
        let n = self.config.persistence_frames.max(1);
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
                if above >= n {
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
                    Some(t)
                        if t.frames >= self.config.resolve_min_frames
                            && t.loss >= self.config.pair_loss =>
                    {
                        // More loss than one rotor can carry: both of the pair.
                        self.revise(frame)
                    }
                    Some(t) if t.frames >= self.config.resolve_min_frames => {
                        let (motor, p) = self.resolve(&t, &speed);
                        if p >= self.config.isolation_confidence {
                            self.declare(motor, p);
                            Phase::Settling {
                                since: frame,
                                above: 0,
                            }
                        } else if t.frames >= self.config.resolve_max_frames {
                            self.suspect_mask = 0;
                            self.withheld_mask |= (1 << t.motors[0]) | (1 << t.motors[1]);
                            self.confidence = p;
                            Phase::Settling {
                                since: frame,
                                above: 0,
                            }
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
            Phase::Settling { since, above } => {
                self.adapt(&r, &speed, step_s);
                let elapsed = frame.saturating_sub(since);
                let contradicted = roll_pitch_above
                    && elapsed >= u64::from(self.config.revise_after_frames)
                    && self.contradiction(&rf, &speed);
                let above = if contradicted { above + 1 } else { 0 };
                if above >= n {
                    self.revise(frame)
                } else if elapsed >= u64::from(self.config.settle_frames) {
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
                    // The adapted model explains the fault: what remains (filtered, so not
                    // a noise sample, and never more than half a threshold: a residual
                    // above it is evidence, not an offset) is the new baseline.
                    self.track = None;
                    for ((b, f), t) in self.baseline.iter_mut().zip(rf).zip(th) {
                        *b += f.clamp(-0.5 * t, 0.5 * t);
                    }
                    self.filtered = [0.0; 3];
                    Phase::Armed { above: 0 }
                } else {
                    Phase::Settling { since, above }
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
            revised_mask: self.revised_mask,
            stopped_mask: self.stopped_mask,
            runaway_mask: self.runaway_mask,
            detected_frame: self.detected_frame,
            isolation_confidence: self.confidence,
            speed_residual_rad_s: speed_residual,
            speed_threshold_rad_s: if self.config.speed_threshold_rad_s.is_finite() {
                self.config.speed_threshold_rad_s.max(0.0)
            } else {
                0.0
            },
        }
    }
}

/// How far beyond what the declared rotors can carry the loss a residual asks for must go to
/// contradict the declaration. Measured in hover: a correct declaration made on a late
/// estimate (ε̂ 0.6 of a total loss, the fixed allocation) asks for at most 1.24 while its
/// estimate catches up; a healthy partner declared under aftc-online asks for 1.7–2.0 within
/// 40 frames, then stops spinning.
const REVISE_LOSS_MARGIN: f64 = 0.75;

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
        let last = last.copied().unwrap_or_default();
        w.f64s(&last.position_m);
        w.f64s(&last.attitude_rad);
        w.f64s(&last.input);
        w.f64(last.spin_sum_rad_s);
        w.f64s(&self.health);
        w.u64(u64::from(self.failed_mask));
        w.u64(u64::from(self.suspect_mask));
        w.u64(u64::from(self.withheld_mask));
        w.u64(u64::from(self.revised_mask));
        w.u64(u64::from(self.stopped_mask));
        w.u64(u64::from(self.runaway_mask));
        for a in self.speed_above {
            w.u64(u64::from(a));
        }
        self.speed.save(w);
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
            pair_prior: [0.0; 2],
            revised: false,
        });
        w.u64(t.motors[0] as u64);
        w.u64(t.motors[1] as u64);
        w.u64(t.count as u64);
        w.f64s(&t.prior);
        w.f64(t.loss);
        w.f64(t.yaw_sum_rad);
        w.u64(u64::from(t.frames));
        w.f64s(&t.pair_prior);
        w.bool(t.revised);
        let (tag, value, above) = match self.phase {
            Phase::Armed { above } => (0, u64::from(above), 0),
            Phase::Resolving => (1, 0, 0),
            Phase::Settling { since, above } => (2, since, above),
            Phase::Resync { until } => (3, until, 0),
        };
        w.u64(tag);
        w.u64(value);
        w.u64(u64::from(above));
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
        let last = observer::Previous {
            position_m: r.f64s()?,
            attitude_rad: r.f64s()?,
            input: r.f64s()?,
            spin_sum_rad_s: r.f64()?,
        };
        self.observer.resume(x, has_last.then_some(last));
        self.health = r.f64s()?;
        let mask = |r: &mut StateReader<'_>| r.index(256, "a motor mask").map(|m| m as u8);
        self.failed_mask = mask(r)?;
        self.suspect_mask = mask(r)?;
        self.withheld_mask = mask(r)?;
        self.revised_mask = mask(r)?;
        self.stopped_mask = mask(r)?;
        self.runaway_mask = mask(r)?;
        let count = |r: &mut StateReader<'_>| r.index(1 << 32, "a frame count").map(|c| c as u32);
        for a in &mut self.speed_above {
            *a = count(r)?;
        }
        self.speed.load(r)?;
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
            frames: count(r)?,
            pair_prior: r.f64s()?,
            revised: r.bool()?,
        };
        self.track = has_track.then_some(track);
        let tag = r.index(4, "a phase")?;
        let value = r.u64()?;
        let above = count(r)?;
        self.phase = match tag {
            0 => Phase::Armed {
                above: u32::try_from(value).map_err(|_| CheckpointError::Range("a count"))?,
            },
            1 => Phase::Resolving,
            2 => Phase::Settling {
                since: value,
                above,
            },
            _ => Phase::Resync { until: value },
        };
        let has_gap = r.bool()?;
        let gap = r.u64()?;
        self.gap = FrameGap::resume(has_gap.then_some(gap));
        Ok(())
    }
}
