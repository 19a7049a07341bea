//! `octo-model`: the facts of the vehicle that every stage shares — its parameters, the rotor
//! geometry, what each rotor produces (and so the effectiveness matrix B and the paper's
//! Table II), the reference trajectories, and the arithmetic of 1 ms frames.
//!
//! May depend on: `nalgebra` and `serde` only. No I/O, no clock, no transport: the plant, the
//! controller, the FDD and the allocator build on it without depending on each other, and it
//! builds anywhere a `std` target does.
//!
//! # Layout
//! - [`bounds`]: the allowed range of every vehicle and trajectory value ([`bounds::Bound`]).
//! - [`params`]: the reference vehicle ([`params::VehicleParams`], defaults in
//!   `docs/paper-errata.md` and `docs/scenarios.md`) and its rotor geometry, numbered so that
//!   Table II holds.
//! - [`effectiveness`]: [`effectiveness::rotor_wrench`] (what one rotor gives), B built from it,
//!   the paper's Table II and its derivation from B.
//! - [`trajectory`]: the helix of eq. (23) and hover-at-point, and the reference they give.
//! - [`FrameGap`], [`frame_at_or_after`]: frames and time.

#![forbid(unsafe_code)]

pub mod bounds;
pub mod effectiveness;
pub mod params;
pub mod trajectory;

/// Period of one frame, the plant's integration step: 1 kHz.
pub const FRAME_PERIOD_S: f64 = 0.001;
/// [`FRAME_PERIOD_S`] in ns, for schedules on the monotonic clock.
pub const FRAME_PERIOD_NS: u64 = 1_000_000;

/// Number of rotors of the coaxial octorotor.
pub const ROTOR_COUNT: usize = 8;

/// The first frame boundary at or after `t_s`. Times within 1e-6 of a frame count as on it, so
/// 75.0 s is frame 75 000 whatever the rounding of 75.0 / 0.001.
pub fn frame_at_or_after(t_s: f64) -> u64 {
    let x = t_s / FRAME_PERIOD_S;
    let nearest = x.round();
    if (x - nearest).abs() < 1e-6 {
        nearest as u64
    } else {
        x.ceil() as u64
    }
}

/// The frames a stage's step spans. In real time a stage that fell behind takes the newest
/// sample and skips the rest, so the step from its previous sample covers more than one frame;
/// the controller's integrators step over that time and the FDD's observer bridges or
/// resynchronises. Capped, so that a long stall does not wind an integrator up in one step.
/// In lockstep (and in-process) every step is exactly one frame.
#[derive(Debug, Clone, Copy, Default)]
pub struct FrameGap {
    last: Option<u64>,
}

impl FrameGap {
    /// Most frames one step spans.
    pub const MAX_FRAMES: u64 = 10;

    /// A gap whose previous sample was of frame `last` (a warm restart).
    pub fn resume(last: Option<u64>) -> Self {
        Self { last }
    }

    /// The frame of the previous sample.
    pub fn last(&self) -> Option<u64> {
        self.last
    }

    /// The frames since the previous sample for the sample of `frame`: 1 for the first (and
    /// for a repeated or earlier frame), at most [`Self::MAX_FRAMES`].
    pub fn frames(&mut self, frame: u64) -> u64 {
        let frames = self.last.map_or(1, |last| {
            frame.saturating_sub(last).clamp(1, Self::MAX_FRAMES)
        });
        self.last = Some(frame);
        frames
    }

    /// [`Self::frames`] × the frame period, s.
    pub fn dt_s(&mut self, frame: u64) -> f64 {
        self.frames(frame) as f64 * FRAME_PERIOD_S
    }
}

#[cfg(test)]
mod tests {
    use super::{FRAME_PERIOD_S, FrameGap, frame_at_or_after};

    #[test]
    fn a_step_spans_the_frames_since_the_previous_sample_capped() {
        let mut g = FrameGap::default();
        assert_eq!(g.frames(500), 1, "the first sample");
        assert_eq!(g.frames(501), 1);
        assert_eq!(g.frames(504), 3, "two frames skipped");
        assert_eq!(g.frames(900), FrameGap::MAX_FRAMES, "a long stall");
        assert_eq!(g.frames(900), 1, "the same frame again");
        assert_eq!(g.frames(10), 1, "a restarted plant's earlier frame");
        assert_eq!(g.dt_s(13), 3.0 * FRAME_PERIOD_S);
        // One frame is exactly the frame period: lockstep digests cannot change.
        assert_eq!(g.dt_s(14), FRAME_PERIOD_S);
    }

    #[test]
    fn a_time_on_a_frame_boundary_is_that_frame_and_between_two_the_next() {
        assert_eq!(frame_at_or_after(75.0), 75_000);
        assert_eq!(frame_at_or_after(0.0), 0);
        assert_eq!(frame_at_or_after(0.0015), 2);
        assert_eq!(frame_at_or_after(41.7), 41_700);
    }
}
