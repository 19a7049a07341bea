//! The octoftc wire contract and the definitions every crate shares.
//!
//! # Layout
//! - [`messages`]: the `#[repr(C)]` zero-copy samples exchanged between the plant, controller,
//!   FDD observer and allocator (state, virtual input, motor command, fault estimate), their
//!   common [`messages::Header`] and the iceoryx2 service names.
//! - [`params`]: the reference vehicle (design.md §3) and its rotor geometry, numbered as in
//!   design.md §2.1. Every other crate derives from this one definition.
//! - [`scenario`]: the typed scenario file (`deny_unknown_fields`), its validation and loading.
//! - [`metrics`]: the run metrics of design.md §4 and the summary they produce. Every way of
//!   running a scenario (in-process, lockstep, real-time) computes its summary here.
//!
//! - [`FrameGap`]: the frames a stage's step spans when it skipped samples in real time.
//!
//! Nothing here does I/O except [`scenario::Scenario::load`], which reads one file.

pub mod messages;
pub mod metrics;
pub mod params;
pub mod scenario;

/// Period of one frame, the plant's integration step: 1 kHz.
pub const FRAME_PERIOD_S: f64 = 0.001;

/// Number of rotors of the coaxial octorotor.
pub const ROTOR_COUNT: usize = 8;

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
    use super::{FRAME_PERIOD_S, FrameGap};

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
}
