//! What the state estimator hands the stages (`[world.sensors]`): the true state of some frames
//! ago (a latency per channel) plus an error per channel.
//!
//! - Position, velocity and attitude (Euler angles): a first-order Gauss–Markov error of
//!   stationary σ and correlation time τ, discretised exactly for the frame,
//!   x[k] = φ·x[k−1] + σ·√(1−φ²)·n[k] with φ = exp(−dt/τ), its first value drawn from the
//!   stationary N(0, σ²) when the model is built; plus white noise (`*_white_sigma_*`). With
//!   τ = 0 the σ is white noise (φ = 0). The attitude also carries a per-flight bias and its
//!   random walk.
//! - Body rates: one gyro error, white noise plus a per-flight bias and its random walk.
//! - Euler rates: no error of their own; they are the measured body rates seen through the
//!   measured attitude ([`crate::euler_rate_of_body_rate`], the kinematics of the truth's).
//! - Rotor speeds: white noise.
//!
//! Draws come from the plant's sensor stream in a fixed order. When the model is built: the
//! stationary start of the Gauss–Markov errors of position, velocity, attitude (three each).
//! Each frame: the Gauss–Markov step of position, then its white noise, the same for velocity
//! and for attitude, the body-rate noise, the rotor-speed noise, then the three steps of the
//! rate-bias walk and the three of the attitude-bias walk. A σ of 0 draws nothing.

use octo_model::FRAME_PERIOD_S;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use shared_types::messages::{Header, StateSample};
use shared_types::scenario::world::{MAX_LATENCY_FRAMES, Sensors};

use crate::{PlantState, STATE_LEN, euler_rate_of_body_rate};

/// Frames of history kept for the latencies.
const HISTORY: usize = MAX_LATENCY_FRAMES as usize + 1;

/// The error of one three-axis channel: a first-order Gauss–Markov process plus white noise.
#[derive(Debug, Clone, Copy, PartialEq)]
struct ChannelError {
    /// exp(−dt/τ); 0 for a white σ.
    phi: f64,
    /// σ·√(1−φ²): the σ of each step's innovation.
    drive: f64,
    /// σ of the white noise added on top.
    white: f64,
    /// The Gauss–Markov error of the last frame.
    state: [f64; 3],
}

impl ChannelError {
    /// The error of stationary σ `sigma` and correlation time `correlation_s` (0: white),
    /// plus white noise of σ `white_sigma`; a coloured error starts from a draw of its
    /// stationary distribution.
    fn new(sigma: f64, correlation_s: f64, white_sigma: f64, rng: &mut ChaCha8Rng) -> Self {
        let mut e = Self {
            phi: 0.0,
            drive: sigma.max(0.0),
            white: white_sigma,
            state: [0.0; 3],
        };
        if sigma > 0.0 && correlation_s > 0.0 {
            e.phi = (-FRAME_PERIOD_S / correlation_s).exp();
            // 1 − φ² = −expm1(−2·dt/τ), exact for long τ.
            e.drive = sigma * (-(-2.0 * FRAME_PERIOD_S / correlation_s).exp_m1()).sqrt();
            add_noise(rng, &mut e.state, sigma);
        }
        e
    }

    /// Steps the Gauss–Markov error one frame and adds it and the white noise to `values`.
    fn apply(&mut self, rng: &mut ChaCha8Rng, values: &mut [f64; 3]) {
        if self.drive > 0.0 {
            for (x, v) in self.state.iter_mut().zip(values.iter_mut()) {
                let z: f64 = StandardNormal.sample(rng);
                *x = self.phi * *x + self.drive * z;
                *v += *x;
            }
        }
        add_noise(rng, values, self.white);
    }
}

/// The sensor model of one flight.
#[derive(Debug, Clone)]
pub struct SensorModel {
    settings: Sensors,
    position: ChannelError,
    velocity: ChannelError,
    attitude: ChannelError,
    attitude_bias_rad: [f64; 3],
    rate_bias_rad_s: [f64; 3],
    has_bias: bool,
    delayed: bool,
    /// Ring of the most recent true states, newest at `head`.
    history: Box<[[f64; STATE_LEN]; HISTORY]>,
    head: usize,
    stored: usize,
    rng: ChaCha8Rng,
}

impl SensorModel {
    /// A model with `settings`, the flight's drawn biases, and its random stream (the
    /// Gauss–Markov errors draw their start from it here).
    pub fn new(
        settings: Sensors,
        attitude_bias_rad: [f64; 3],
        rate_bias_rad_s: [f64; 3],
        mut rng: ChaCha8Rng,
    ) -> Self {
        let has_bias = attitude_bias_rad
            .iter()
            .chain(&rate_bias_rad_s)
            .any(|b| *b != 0.0)
            || settings.rate_bias_walk_rad_s_sqrt_s > 0.0
            || settings.attitude_bias_walk_rad_sqrt_s > 0.0;
        let delayed = [
            settings.attitude_latency_frames,
            settings.rate_latency_frames,
            settings.position_latency_frames,
            settings.velocity_latency_frames,
            settings.rotor_speed_latency_frames,
        ]
        .iter()
        .any(|&l| l > 0);
        let s = &settings;
        let position = ChannelError::new(
            s.position_sigma_m,
            s.position_correlation_s,
            s.position_white_sigma_m,
            &mut rng,
        );
        let velocity = ChannelError::new(
            s.velocity_sigma_m_s,
            s.velocity_correlation_s,
            s.velocity_white_sigma_m_s,
            &mut rng,
        );
        let attitude = ChannelError::new(
            s.attitude_sigma_rad,
            s.attitude_correlation_s,
            s.attitude_white_sigma_rad,
            &mut rng,
        );
        Self {
            settings,
            position,
            velocity,
            attitude,
            attitude_bias_rad,
            rate_bias_rad_s,
            has_bias,
            delayed,
            history: Box::new([[0.0; STATE_LEN]; HISTORY]),
            head: 0,
            stored: 0,
            rng,
        }
    }

    /// The current rate bias (it walks), rad/s.
    pub fn rate_bias_rad_s(&self) -> [f64; 3] {
        self.rate_bias_rad_s
    }

    /// The current attitude bias (it walks), rad.
    pub fn attitude_bias_rad(&self) -> [f64; 3] {
        self.attitude_bias_rad
    }

    /// The true state `frames` ago (the oldest one kept when the flight is younger).
    fn ago(&self, frames: u32) -> PlantState {
        let back = (frames as usize).min(self.stored.saturating_sub(1));
        let i = (self.head + HISTORY - back) % HISTORY;
        PlantState::from_array(&self.history[i])
    }

    /// The measurement of `frame`, whose true state is `truth`. Call once per frame.
    pub fn measure(&mut self, frame: u64, truth: &[f64; STATE_LEN]) -> StateSample {
        let header = Header {
            frame,
            sim_time_s: frame as f64 * FRAME_PERIOD_S,
            origin_stamp_ns: 0,
            publish_stamp_ns: 0,
        };
        let mut sample = if self.delayed {
            self.head = (self.head + 1) % HISTORY;
            self.history[self.head] = *truth;
            self.stored = (self.stored + 1).min(HISTORY);
            let l = &self.settings;
            StateSample {
                header,
                position_m: self.ago(l.position_latency_frames).position_m.into(),
                velocity_m_s: self.ago(l.velocity_latency_frames).velocity_m_s.into(),
                attitude_rad: self.ago(l.attitude_latency_frames).euler_rad(),
                euler_rate_rad_s: [0.0; 3],
                body_rate_rad_s: self.ago(l.rate_latency_frames).body_rate_rad_s.into(),
                rotor_speed_rad_s: self.ago(l.rotor_speed_latency_frames).rotor_speed_rad_s,
            }
        } else {
            let s = PlantState::from_array(truth);
            StateSample {
                header,
                position_m: s.position_m.into(),
                velocity_m_s: s.velocity_m_s.into(),
                attitude_rad: s.euler_rad(),
                euler_rate_rad_s: [0.0; 3],
                body_rate_rad_s: s.body_rate_rad_s.into(),
                rotor_speed_rad_s: s.rotor_speed_rad_s,
            }
        };
        let n = self.settings;
        let rng = &mut self.rng;
        self.position.apply(rng, &mut sample.position_m);
        self.velocity.apply(rng, &mut sample.velocity_m_s);
        self.attitude.apply(rng, &mut sample.attitude_rad);
        add_noise(rng, &mut sample.body_rate_rad_s, n.rate_sigma_rad_s);
        add_noise(
            rng,
            &mut sample.rotor_speed_rad_s,
            n.rotor_speed_sigma_rad_s,
        );
        if self.has_bias {
            for i in 0..3 {
                sample.attitude_rad[i] += self.attitude_bias_rad[i];
                sample.body_rate_rad_s[i] += self.rate_bias_rad_s[i];
            }
            let step = n.rate_bias_walk_rad_s_sqrt_s * FRAME_PERIOD_S.sqrt();
            if step > 0.0 {
                for b in &mut self.rate_bias_rad_s {
                    let z: f64 = StandardNormal.sample(rng);
                    *b += step * z;
                }
            }
            let step = n.attitude_bias_walk_rad_sqrt_s * FRAME_PERIOD_S.sqrt();
            if step > 0.0 {
                for b in &mut self.attitude_bias_rad {
                    let z: f64 = StandardNormal.sample(rng);
                    *b += step * z;
                }
            }
        }
        sample.euler_rate_rad_s =
            euler_rate_of_body_rate(sample.attitude_rad, sample.body_rate_rad_s);
        sample
    }
}

/// Adds N(0, σ²) to each value; σ = 0 draws nothing.
pub(crate) fn add_noise<const N: usize>(rng: &mut ChaCha8Rng, values: &mut [f64; N], sigma: f64) {
    if sigma > 0.0 {
        for v in values.iter_mut() {
            let z: f64 = StandardNormal.sample(rng);
            *v += sigma * z;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::SeedableRng;
    use shared_types::scenario::world::WorldModel;

    fn truth_at(k: u64) -> [f64; STATE_LEN] {
        let mut x = PlantState::at_rest_in_hover(
            &octo_model::params::VehicleParams::default(),
            [k as f64, 0.0, 1.0],
        )
        .to_array();
        x[13] = 100.0 + k as f64;
        x
    }

    #[test]
    fn each_channel_is_late_by_its_own_latency() {
        let mut s = WorldModel::IDEAL.sensors;
        s.position_latency_frames = 10;
        s.rotor_speed_latency_frames = 5;
        let mut m = SensorModel::new(s, [0.0; 3], [0.0; 3], ChaCha8Rng::seed_from_u64(1));
        for k in 0..30 {
            let y = m.measure(k, &truth_at(k));
            let expect_pos = k.saturating_sub(10) as f64;
            assert_eq!(y.position_m[0], expect_pos, "frame {k}");
            assert_eq!(y.rotor_speed_rad_s[0], 100.0 + k.saturating_sub(5) as f64);
            assert_eq!(y.header.frame, k);
        }
    }

    #[test]
    fn a_perfect_sensor_is_the_truth_and_draws_nothing() {
        let rng = ChaCha8Rng::seed_from_u64(9);
        let mut m = SensorModel::new(WorldModel::IDEAL.sensors, [0.0; 3], [0.0; 3], rng.clone());
        let y = m.measure(3, &truth_at(3));
        assert_eq!(y.position_m, [3.0, 0.0, 1.0]);
        assert_eq!(m.rng, rng);
    }

    #[test]
    fn bias_is_added_and_the_rate_bias_walks_at_its_rate() {
        let mut s = WorldModel::IDEAL.sensors;
        s.rate_bias_walk_rad_s_sqrt_s = 0.01;
        s.attitude_bias_walk_rad_sqrt_s = 0.02;
        let mut m = SensorModel::new(s, [0.01, 0.0, 0.0], [0.0; 3], ChaCha8Rng::seed_from_u64(2));
        let y = m.measure(0, &truth_at(0));
        assert!((y.attitude_rad[0] - 0.01).abs() < 1e-15);
        // After T s the walk has variance σ²·T per axis. 300 flights × 3 axes of 1 s each:
        // the sample variance's relative standard error is √(2/900) ≈ 4.7 %; allow 20 %.
        let frames = 1000u64;
        let (mut rate_sq, mut att_sq) = (0.0, 0.0);
        let flights = 300u64;
        for seed in 0..flights {
            let mut m = SensorModel::new(s, [0.0; 3], [0.0; 3], ChaCha8Rng::seed_from_u64(seed));
            for k in 0..frames {
                m.measure(k, &truth_at(0));
            }
            rate_sq += m.rate_bias_rad_s().iter().map(|b| b * b).sum::<f64>();
            att_sq += m.attitude_bias_rad().iter().map(|b| b * b).sum::<f64>();
        }
        let t_s = frames as f64 * FRAME_PERIOD_S;
        for (sum_sq, sigma) in [(rate_sq, 0.01f64), (att_sq, 0.02)] {
            let var = sum_sq / (3 * flights) as f64;
            let expected = sigma.powi(2) * t_s;
            assert!((var / expected - 1.0).abs() < 0.2, "{var} vs {expected}");
        }
    }

    /// The error of channel `pick` over `frames` frames of a still truth, with `s` the
    /// settings: measured minus true, per frame and axis.
    fn errors(
        s: Sensors,
        seed: u64,
        frames: usize,
        pick: fn(&StateSample) -> [f64; 3],
    ) -> Vec<[f64; 3]> {
        let truth = truth_at(0);
        let exact = pick(
            &SensorModel::new(
                WorldModel::IDEAL.sensors,
                [0.0; 3],
                [0.0; 3],
                ChaCha8Rng::seed_from_u64(0),
            )
            .measure(0, &truth),
        );
        let mut m = SensorModel::new(s, [0.0; 3], [0.0; 3], ChaCha8Rng::seed_from_u64(seed));
        (0..frames)
            .map(|k| {
                let y = pick(&m.measure(k as u64, &truth));
                [y[0] - exact[0], y[1] - exact[1], y[2] - exact[2]]
            })
            .collect()
    }

    /// Σ x_k·x_{k+lag} / Σ x_k² over the three axes (the mean is known: 0), and the count
    /// of terms in the denominator.
    fn autocorrelation(e: &[[f64; 3]], lag: usize) -> (f64, f64) {
        let (mut num, mut den) = (0.0, 0.0);
        for (x, y) in e.iter().zip(&e[lag..]) {
            for (xa, ya) in x.iter().zip(y) {
                num += xa * ya;
                den += xa * xa;
            }
        }
        (num / den, (3 * (e.len() - lag)) as f64)
    }

    /// Proves the coloured error's sample variance is σ² and its correlation at lag τ is
    /// e⁻¹, the closed form of the first-order Gauss–Markov process, within 4 standard
    /// errors (AR(1) with φ = e^(−1/L), L = τ in frames, N samples: the variance's relative
    /// standard error is √(2(1+φ²)/(N(1−φ²))) ≈ 0.6 %; the lag-L correlation's (Bartlett)
    /// is √([(1+φ²)(1−φ^(2L))/(1−φ²) − 2L·φ^(2L)]/N) ≈ 0.003).
    #[test]
    fn the_coloured_error_has_the_gauss_markov_variance_and_correlation() {
        let mut s = WorldModel::IDEAL.sensors;
        s.position_sigma_m = 0.02;
        s.position_correlation_s = 0.05;
        let lag = 50;
        let e = errors(s, 3, 1_000_000, |y| y.position_m);
        let n = (3 * e.len()) as f64;
        let var = e.iter().flatten().map(|x| x * x).sum::<f64>() / n;
        let phi = (-1.0 / lag as f64).exp();
        let (p2, pl2) = (phi * phi, (-2.0f64).exp());
        let var_se = (2.0 * (1.0 + p2) / (n * (1.0 - p2))).sqrt();
        let expected = 0.02f64.powi(2);
        assert!(
            (var / expected - 1.0).abs() < 4.0 * var_se,
            "variance {var} vs {expected} (relative standard error {var_se})"
        );
        let (r, count) = autocorrelation(&e, lag);
        let l = lag as f64;
        let r_se = (((1.0 + p2) * (1.0 - pl2) / (1.0 - p2) - 2.0 * l * pl2) / count).sqrt();
        let target = (-1.0f64).exp();
        assert!(
            (r - target).abs() < 4.0 * r_se,
            "lag-τ correlation {r} vs {target} (standard error {r_se})"
        );
        // One frame on, the correlation is φ (a smooth error, not white).
        let (r1, _) = autocorrelation(&e, 1);
        assert!((r1 - phi).abs() < 1e-3, "lag-1 correlation {r1} vs {phi}");
    }

    /// Proves a coloured error starts from its stationary distribution: over 3000 flights ×
    /// 3 axes the first frame's error has variance σ² (relative standard error √(2/9000) ≈
    /// 1.5 %; allowed 4 of them), as it would have after a long flight.
    #[test]
    fn the_coloured_error_starts_stationary() {
        let mut s = WorldModel::IDEAL.sensors;
        s.attitude_sigma_rad = 2e-3;
        s.attitude_correlation_s = 2.0;
        let flights = 3000;
        let sum_sq: f64 = (0..flights)
            .map(|seed| {
                let e = errors(s, seed, 1, |y| y.attitude_rad);
                e[0].iter().map(|x| x * x).sum::<f64>()
            })
            .sum();
        let n = (3 * flights) as f64;
        let var = sum_sq / n;
        let se = (2.0 / n).sqrt();
        let expected = 2e-3f64.powi(2);
        assert!(
            (var / expected - 1.0).abs() < 4.0 * se,
            "first-frame variance {var} vs {expected} (relative standard error {se})"
        );
    }

    /// Proves a correlation time of 0 is today's white noise: the σ times the stream's
    /// normals in order, lag-1 correlation 0 (standard error 1/√N ≈ 0.0018 over 3·10⁵
    /// samples; 4 allowed); and the white part adds to a coloured one's variance.
    #[test]
    fn a_correlation_time_of_zero_is_white_noise() {
        let mut s = WorldModel::IDEAL.sensors;
        s.velocity_sigma_m_s = 0.05;
        let e = errors(s, 4, 100_000, |y| y.velocity_m_s);
        let mut rng = ChaCha8Rng::seed_from_u64(4);
        for (k, frame) in e.iter().take(3).enumerate() {
            for (a, x) in frame.iter().enumerate() {
                let z: f64 = StandardNormal.sample(&mut rng);
                assert_eq!(*x, 0.05 * z, "frame {k} axis {a}");
            }
        }
        let (r1, count) = autocorrelation(&e, 1);
        assert!(r1.abs() < 4.0 / count.sqrt(), "lag-1 correlation {r1}");
        // Coloured (σ, τ = 20 ms) plus white w: variance σ² + w² (relative standard error
        // of about 0.4 % over 3·10⁶ samples with L = 20; 2 % allowed).
        s.velocity_correlation_s = 0.02;
        s.velocity_white_sigma_m_s = 0.03;
        let e = errors(s, 5, 1_000_000, |y| y.velocity_m_s);
        let var = e.iter().flatten().map(|x| x * x).sum::<f64>() / (3 * e.len()) as f64;
        let expected = 0.05f64.powi(2) + 0.03f64.powi(2);
        assert!((var / expected - 1.0).abs() < 0.02, "{var} vs {expected}");
    }

    /// Proves the Euler rates carry no error of their own: they are the measured body rates
    /// through the measured attitude; at a level attitude (no attitude error) the Euler-rate
    /// error is the body-rate error exactly, and only the gyro draws.
    #[test]
    fn the_euler_rate_error_is_the_image_of_the_gyro_error() {
        let mut s = WorldModel::IDEAL.sensors;
        s.rate_sigma_rad_s = 0.01;
        let rng = ChaCha8Rng::seed_from_u64(6);
        let mut m = SensorModel::new(s, [0.0; 3], [0.002, -0.001, 0.003], rng.clone());
        let level = truth_at(0);
        for k in 0..100 {
            let y = m.measure(k, &level);
            assert_eq!(y.euler_rate_rad_s, y.body_rate_rad_s, "frame {k}");
            assert_ne!(y.body_rate_rad_s, [0.0; 3]);
        }
        let mut drawn = rng;
        for _ in 0..100 * 3 {
            let _: f64 = StandardNormal.sample(&mut drawn);
        }
        assert_eq!(m.rng, drawn, "the Euler rates drew nothing");
        // Tilted and turning, with every attitude error on: the kinematics of the measurement.
        let mut s = WorldModel::REALISTIC.sensors;
        s.attitude_latency_frames = 3;
        s.rate_latency_frames = 1;
        let mut m = SensorModel::new(s, [0.004, -0.002, 0.01], [0.001; 3], rng_of(7));
        let mut truth = PlantState::from_array(&level);
        truth.attitude = nalgebra::UnitQuaternion::from_euler_angles(0.3, -0.2, 1.0);
        truth.body_rate_rad_s = nalgebra::Vector3::new(0.5, -0.4, 0.7);
        for k in 0..10 {
            let y = m.measure(k, &truth.to_array());
            let expected = euler_rate_of_body_rate(y.attitude_rad, y.body_rate_rad_s);
            assert_eq!(y.euler_rate_rad_s, expected, "frame {k}");
        }
    }

    fn rng_of(seed: u64) -> ChaCha8Rng {
        ChaCha8Rng::seed_from_u64(seed)
    }
}
