//! Per-motor speed tracking: each rotor's measured speed against what the nominal motor model
//! makes of the commands it was given.
//!
//! A flight stack has the commands it sends and the speeds its ESCs report; PX4's failure
//! detector and ArduPilot's motor-failure check both work at this level. The model is the
//! plant's driven motor with the nominal values (docs/world.md): a speed loop of gain J/τ with
//! its load fed forward, so unsaturated the rotor follows the first-order lag of the
//! vehicle's time constants; with rotor inertia J and a torque limit Q_max the motor torque
//! Q_aero + (J/τ)(Ω_cmd − Ω) is clamped to [−Q_max, Q_max] (to [0, Q_max] without active
//! braking), so a large step is followed at (Q_max − Q_aero)/J. The modelled speed is
//! compared with the measurement `latency_frames` later (the telemetry's delay).
//!
//! A healthy motor is not the nominal one: its time constants, torque limit and reachable
//! speed (battery sag) lie within the stack's stated tolerance ([`MotorTolerance`]). The
//! tracker runs the nominal model and the two ends of that tolerance (a slow and a fast
//! motor) on the same commands, and the residual is how far the measurement lies *outside*
//! the band they span: zero for any motor within tolerance, however long it slews at its
//! torque limit.
//!
//! The residual eᵢ (measured beyond the band) isolates on the motor itself, with no coaxial
//! ambiguity:
//! a **stopped** motor coasts down while commanded (e ≪ 0); a **lost propeller** unloads the
//! motor, which runs up towards its maximum (e ≫ 0), and so does a rotor that has lost most of
//! its effectiveness (its drag torque goes with its thrust). A partial effectiveness loss of
//! the paper's kind (the rotor turns as commanded but pushes less) leaves e near zero: the
//! airframe observer sees that one.
//!
//! Pure: commands and samples in, residuals out; no clock, no allocation.

use octo_model::ROTOR_COUNT;
use octo_model::params::VehicleParams;
use shared_types::messages::checkpoint::{CheckpointError, StateReader, StateWriter};
use shared_types::scenario::StageWorld;

/// Longest telemetry delay the tracker models, frames (the scenario bound on a latency).
pub const MAX_LATENCY_FRAMES: usize = 100;

/// How far a healthy motor may lie from the nominal one: the flight stack's statement of its
/// motors' tolerance (the defaults: the realistic world's dispersion, docs/world.md, which
/// comes from component data — time constants ±20 %, torque limit ±10 %, reachable speed −3 %
/// and −10 % battery sag).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorTolerance {
    /// Time constants within ± this fraction.
    pub time_constant_frac: f64,
    /// Torque limit within ± this fraction.
    pub torque_max_frac: f64,
    /// The reachable speed may be this fraction below the nominal maximum.
    pub speed_max_shortfall_frac: f64,
}

impl Default for MotorTolerance {
    fn default() -> Self {
        Self {
            time_constant_frac: 0.20,
            torque_max_frac: 0.10,
            speed_max_shortfall_frac: 0.13,
        }
    }
}

/// The nominal motor the residual is taken against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct MotorModel {
    pub time_constant_up_s: f64,
    pub time_constant_down_s: f64,
    /// Rotor inertia J, kg·m² (0: the speed follows the lag).
    pub rotor_inertia_kg_m2: f64,
    /// Torque limit, N·m (0: none).
    pub torque_max_n_m: f64,
    pub active_braking: bool,
    /// Drag torque coefficient Kt, N·m·s²/rad².
    pub drag_coefficient_n_m_s2_rad2: f64,
    /// The highest speed a command reaches, rad/s.
    pub speed_max_rad_s: f64,
    /// Delay of the measured speeds, frames.
    pub latency_frames: usize,
}

impl MotorModel {
    /// The nominal motor of `params` in a stack configured with `world`.
    pub fn nominal(params: &VehicleParams, world: &StageWorld) -> Self {
        Self {
            time_constant_up_s: params.motor_time_constant_up_s,
            time_constant_down_s: params.motor_time_constant_down_s,
            rotor_inertia_kg_m2: world.rotor_inertia_kg_m2,
            torque_max_n_m: world.motor_torque_max_n_m,
            active_braking: world.esc_active_braking,
            drag_coefficient_n_m_s2_rad2: params.drag_coefficient_n_m_s2_rad2,
            speed_max_rad_s: params.rotor_speed_max_rad_s,
            latency_frames: (world.rotor_speed_latency_frames as usize).min(MAX_LATENCY_FRAMES),
        }
    }

    /// The slow (`sign` −1) or fast (+1) end of `tolerance` around this model.
    pub fn bound(&self, tolerance: &MotorTolerance, sign: f64) -> Self {
        let tau = 1.0 - sign * tolerance.time_constant_frac;
        Self {
            time_constant_up_s: self.time_constant_up_s * tau,
            time_constant_down_s: self.time_constant_down_s * tau,
            torque_max_n_m: self.torque_max_n_m * (1.0 + sign * tolerance.torque_max_frac),
            speed_max_rad_s: if sign < 0.0 {
                self.speed_max_rad_s * (1.0 - tolerance.speed_max_shortfall_frac)
            } else {
                self.speed_max_rad_s
            },
            ..*self
        }
    }

    /// The rotor's acceleration at speed `speed` under command `cmd` (clamped to the
    /// reachable speed), rad/s².
    pub fn acceleration(&self, speed: f64, cmd: f64) -> f64 {
        let cmd = cmd.min(self.speed_max_rad_s);
        let tau = if cmd > speed {
            self.time_constant_up_s
        } else {
            self.time_constant_down_s
        };
        let j = self.rotor_inertia_kg_m2;
        if j <= 0.0 || self.torque_max_n_m <= 0.0 {
            return (cmd - speed) / tau;
        }
        let q_aero = self.drag_coefficient_n_m_s2_rad2 * speed * speed.abs();
        let low = if self.active_braking {
            -self.torque_max_n_m
        } else {
            0.0
        };
        let q = (q_aero + j * (cmd - speed) / tau).clamp(low, self.torque_max_n_m);
        (q - q_aero) / j
    }
}

/// The models the tracker runs: nominal, slow end, fast end.
const MODELS: usize = 3;

/// The tracker: the modelled speeds of the nominal motor and the ends of its tolerance, their
/// recent history (for the telemetry delay) and the filtered residual.
#[derive(Debug, Clone)]
pub struct SpeedTracker {
    models: [MotorModel; MODELS],
    latency_frames: usize,
    /// Modelled speeds of the last `latency_frames + 1` frames per model, a ring; `head` is
    /// the newest.
    history: [[[f64; ROTOR_COUNT]; MAX_LATENCY_FRAMES + 1]; MODELS],
    head: usize,
    /// The command applied over the step to the next sample (the allocator's of the frame
    /// before), none before the first one.
    command: Option<[f64; ROTOR_COUNT]>,
    started: bool,
    filtered: [f64; ROTOR_COUNT],
}

impl SpeedTracker {
    /// A tracker of `model` with `tolerance`; it starts on the first sample.
    pub fn new(model: MotorModel, tolerance: MotorTolerance) -> Self {
        Self {
            models: [
                model,
                model.bound(&tolerance, -1.0),
                model.bound(&tolerance, 1.0),
            ],
            latency_frames: model.latency_frames,
            history: [[[0.0; ROTOR_COUNT]; MAX_LATENCY_FRAMES + 1]; MODELS],
            head: 0,
            command: None,
            started: false,
            filtered: [0.0; ROTOR_COUNT],
        }
    }

    fn ring_len(&self) -> usize {
        self.latency_frames + 1
    }

    /// Takes note of the commands applied from the last sample to the next.
    pub fn note_command(&mut self, cmd: &[f64; ROTOR_COUNT]) {
        self.command = Some(*cmd);
    }

    /// Forgets the models' speeds: the next sample starts them on the measurement again.
    pub fn restart(&mut self) {
        self.started = false;
        self.filtered = [0.0; ROTOR_COUNT];
    }

    /// The nominal motor model.
    pub fn model(&self) -> &MotorModel {
        &self.models[0]
    }

    /// Takes the sample `frames` frames after the previous one (1 in lockstep) with measured
    /// speeds `measured`; returns the filtered residual: how far each measurement lies outside
    /// the band of the delayed models (negative below it). `filter_gain` is the residual
    /// filter's gain for this step.
    pub fn step(
        &mut self,
        measured: &[f64; ROTOR_COUNT],
        frames: u64,
        dt_s: f64,
        filter_gain: f64,
    ) -> [f64; ROTOR_COUNT] {
        let n = self.ring_len();
        let (true, Some(cmd)) = (self.started, self.command) else {
            // The models start on the measurement (the delayed speeds are taken as steady).
            for h in self.history.iter_mut().flat_map(|m| m.iter_mut().take(n)) {
                *h = *measured;
            }
            self.started = true;
            self.filtered = [0.0; ROTOR_COUNT];
            return self.filtered;
        };
        for _ in 0..frames.clamp(1, n as u64) {
            let next = (self.head + 1) % n;
            for (model, history) in self.models.iter().zip(self.history.iter_mut()) {
                let mut speed = history[self.head];
                for (w, c) in speed.iter_mut().zip(cmd) {
                    *w = (*w + dt_s * model.acceleration(*w, c)).max(0.0);
                }
                history[next] = speed;
            }
            self.head = next;
        }
        // The oldest entry of each ring: the model `latency_frames` frames ago, which is
        // what the telemetry shows now.
        let oldest = (self.head + 1) % n;
        for (i, (f, m)) in self.filtered.iter_mut().zip(measured).enumerate() {
            let (lo, hi) = self
                .history
                .iter()
                .fold((f64::INFINITY, 0.0f64), |(lo, hi), h| {
                    (lo.min(h[oldest][i]), hi.max(h[oldest][i]))
                });
            let outside = if *m > hi {
                m - hi
            } else if *m < lo {
                m - lo
            } else {
                0.0
            };
            *f += filter_gain * (outside - *f);
        }
        self.filtered
    }

    /// Writes the state (each model's ring in order, oldest first).
    pub fn save(&self, w: &mut StateWriter<'_>) {
        let n = self.ring_len();
        w.bool(self.started);
        w.bool(self.command.is_some());
        w.f64s(&self.command.unwrap_or([0.0; ROTOR_COUNT]));
        w.f64s(&self.filtered);
        for history in &self.history {
            for k in 0..n {
                w.f64s(&history[(self.head + 1 + k) % n]);
            }
        }
    }

    /// Reads what [`Self::save`] wrote (the same models).
    pub fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
        let n = self.ring_len();
        self.started = r.bool()?;
        let has_command = r.bool()?;
        let command = r.f64s()?;
        self.command = has_command.then_some(command);
        self.filtered = r.f64s()?;
        for history in &mut self.history {
            for h in history.iter_mut().take(n) {
                *h = r.f64s()?;
            }
        }
        self.head = n - 1;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn realistic() -> MotorModel {
        MotorModel::nominal(
            &VehicleParams::default(),
            &StageWorld {
                rotor_inertia_kg_m2: 5e-5,
                motor_torque_max_n_m: 0.2,
                esc_active_braking: true,
                rotor_speed_latency_frames: 5,
                starts_landed: false,
            },
        )
    }

    /// Proves the model is the plant's lag when unsaturated: a small step is followed with the
    /// rising time constant.
    #[test]
    fn an_unsaturated_step_follows_the_lag() {
        let m = realistic();
        let a = m.acceleration(600.0, 601.0);
        assert!((a - 1.0 / m.time_constant_up_s).abs() < 1e-9, "{a}");
    }

    /// Proves a large step is torque-limited: the acceleration is (Q_max − Q_aero)/J.
    #[test]
    fn a_large_step_is_torque_limited() {
        let m = realistic();
        let w = 600.0;
        let q_aero = m.drag_coefficient_n_m_s2_rad2 * w * w;
        let a = m.acceleration(w, 1100.0);
        assert!((a - (0.2 - q_aero) / 5e-5).abs() < 1e-6, "{a}");
        assert!(a < (1100.0 - w) / m.time_constant_up_s);
    }

    const EXACT: MotorTolerance = MotorTolerance {
        time_constant_frac: 0.0,
        torque_max_frac: 0.0,
        speed_max_shortfall_frac: 0.0,
    };

    /// Flies a motor `truth` (no delay) from 600 rad/s under `cmd` for `frames` and feeds
    /// its speeds, delayed by the tracker's latency, to `tracker`; returns the residual of
    /// every frame and the last delayed measurement.
    fn track(
        truth: MotorModel,
        tracker: &mut SpeedTracker,
        cmd: [f64; ROTOR_COUNT],
        frames: usize,
    ) -> (Vec<[f64; ROTOR_COUNT]>, [f64; ROTOR_COUNT]) {
        let dt = 0.001;
        let latency = tracker.model().latency_frames;
        let mut motor = SpeedTracker::new(
            MotorModel {
                latency_frames: 0,
                ..truth
            },
            EXACT,
        );
        let start = [600.0; ROTOR_COUNT];
        let mut delayed = vec![start; latency + 1];
        motor.step(&start, 1, dt, 1.0);
        tracker.step(&start, 1, dt, 1.0);
        motor.note_command(&cmd);
        tracker.note_command(&cmd);
        let mut out = Vec::new();
        for _ in 0..frames {
            motor.step(&[0.0; ROTOR_COUNT], 1, dt, 1.0);
            delayed.push(motor.history[0][motor.head]);
            let y = delayed[delayed.len() - 1 - latency];
            out.push(tracker.step(&y, 1, dt, 1.0));
        }
        (out, delayed[delayed.len() - 1 - latency])
    }

    /// Proves the residual is zero when the measurement is the model delayed by the latency,
    /// and negative when the rotor stops although commanded.
    #[test]
    fn the_residual_is_zero_on_the_model_and_negative_on_a_stopped_rotor() {
        let m = realistic();
        let mut tracker = SpeedTracker::new(m, MotorTolerance::default());
        let (e, mut y) = track(m, &mut tracker, [700.0; ROTOR_COUNT], 200);
        assert!(e.iter().flatten().all(|v| v.abs() < 1e-9), "{e:?}");
        // Motor 1 coasts to rest while commanded: its residual falls far below zero.
        let mut e = [0.0; ROTOR_COUNT];
        for _ in 0..30 {
            y[0] *= 0.97;
            e = tracker.step(&y, 1, 0.001, 1.0);
        }
        assert!(e[0] < -200.0, "{e:?}");
        assert!(e[1..].iter().all(|v| v.abs() < 1.0), "{e:?}");
    }

    /// Proves a healthy motor within the tolerance leaves no residual however long it slews
    /// at its torque limit, where the nominal model alone would be off by tens of rad/s: a
    /// motor 15 % slower with a 9 % weaker torque limit stepped from 600 to 1000 rad/s.
    #[test]
    fn a_slow_motor_within_tolerance_leaves_no_residual() {
        let m = realistic();
        let slow = MotorModel {
            time_constant_up_s: m.time_constant_up_s * 1.15,
            time_constant_down_s: m.time_constant_down_s * 1.15,
            torque_max_n_m: m.torque_max_n_m * 0.91,
            ..m
        };
        let cmd = [1000.0; ROTOR_COUNT];
        let mut banded = SpeedTracker::new(m, MotorTolerance::default());
        let (e, _) = track(slow, &mut banded, cmd, 300);
        assert!(e.iter().flatten().all(|v| v.abs() < 1e-9), "banded {e:?}");
        let mut nominal = SpeedTracker::new(m, EXACT);
        let (e, _) = track(slow, &mut nominal, cmd, 300);
        let worst = e.iter().flatten().fold(0.0f64, |w, v| w.max(v.abs()));
        assert!(worst > 20.0, "the nominal model alone: {worst}");
    }
}
