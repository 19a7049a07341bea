//! The measurement filters ahead of the high-gain loops: a first-order low-pass per channel,
//! y[k] = y[k−1] + a·(x[k] − y[k−1]) with a = 1 − exp(−2π·f_c·dt) (the exact discretisation of
//! 1/(τs + 1), τ = 1/(2π·f_c)), started at the first sample so it has no start-up transient.
//! The inner loop's rate terms read the filtered Euler rates, the altitude and position loops'
//! damping terms the filtered velocity (`docs/controller.md`, "Measurement filters"). A
//! cut-off of 0 passes the signal through.

use serde::{Deserialize, Serialize};

/// The filters' cut-offs (0: off).
#[derive(Debug, Clone, Copy, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FilterGains {
    /// Cut-off of the Euler rates fed to the inner loop, Hz.
    pub rate_cutoff_hz: f64,
    /// Cut-off of the velocity fed to the position and altitude loops, Hz.
    pub velocity_cutoff_hz: f64,
}

/// A first-order low-pass on `N` channels.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LowPass<const N: usize> {
    cutoff_hz: f64,
    y: [f64; N],
    primed: bool,
}

impl<const N: usize> LowPass<N> {
    /// A filter of cut-off `cutoff_hz` (0 or less, or not finite: a pass-through).
    pub fn new(cutoff_hz: f64) -> Self {
        Self {
            cutoff_hz,
            y: [0.0; N],
            primed: false,
        }
    }

    /// Filters one sample taken `dt_s` after the last.
    pub fn step(&mut self, x: [f64; N], dt_s: f64) -> [f64; N] {
        if !(self.cutoff_hz > 0.0 && self.cutoff_hz.is_finite()) {
            return x;
        }
        if !self.primed {
            self.y = x;
            self.primed = true;
            return x;
        }
        let a = 1.0 - (-std::f64::consts::TAU * self.cutoff_hz * dt_s).exp();
        for (y, x) in self.y.iter_mut().zip(x) {
            *y += a * (x - *y);
        }
        self.y
    }

    /// The output so far and whether a sample has been seen (for a checkpoint).
    pub fn state(&self) -> ([f64; N], bool) {
        (self.y, self.primed)
    }

    /// Restores [`Self::state`].
    pub fn set_state(&mut self, y: [f64; N], primed: bool) {
        self.y = y;
        self.primed = primed;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the closed form: a unit step from 0 reaches 1 − exp(−t/τ) at t, τ = 1/(2π·f_c),
    /// and white noise of σ leaves σ·√(a/(2 − a)) (the stationary variance of the recursion).
    #[test]
    fn a_step_rises_with_the_time_constant_and_noise_shrinks_as_the_recursion_says() {
        let (f, dt) = (50.0, 1e-3);
        let tau = 1.0 / (std::f64::consts::TAU * f);
        let mut lp = LowPass::<1>::new(f);
        lp.step([0.0], dt);
        let mut y = 0.0;
        for _ in 0..5 {
            y = lp.step([1.0], dt)[0];
        }
        let expected = 1.0 - (-5.0 * dt / tau).exp();
        assert!((y - expected).abs() < 1e-12, "{y} vs {expected}");

        // A xorshift sequence, uniform on ±√3: unit variance.
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        let mut lp = LowPass::<1>::new(f);
        let n = 200_000;
        let mut sum2 = 0.0;
        for _ in 0..n {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            let x = (u * 2.0 - 1.0) * 3f64.sqrt();
            let y = lp.step([x], dt)[0];
            sum2 += y * y;
        }
        let a = 1.0 - (-std::f64::consts::TAU * f * dt).exp();
        let expected = (a / (2.0 - a)).sqrt();
        let got = (sum2 / n as f64).sqrt();
        assert!((got / expected - 1.0).abs() < 0.03, "{got} vs {expected}");
    }

    #[test]
    fn the_first_sample_passes_and_a_zero_cut_off_is_a_pass_through() {
        let mut lp = LowPass::<2>::new(30.0);
        assert_eq!(lp.step([0.4, -1.0], 1e-3), [0.4, -1.0]);
        let mut off = LowPass::<2>::new(0.0);
        assert_eq!(off.step([0.4, -1.0], 1e-3), [0.4, -1.0]);
        assert_eq!(off.step([2.0, 3.0], 1e-3), [2.0, 3.0]);
    }
}
