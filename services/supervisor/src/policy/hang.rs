//! Hang detection: how long each stage has been silent, counting only wall time the
//! supervisor itself observed.
//!
//! A stage is hung when it is behind the plant and has published nothing for longer than the
//! limit. Wall time, not frames: after a stall of the whole machine the plant runs ahead
//! catching up while the stages are healthy. And only observed wall time: when the
//! supervisor's own turn came late (the machine stalled, the supervisor with it), the part of
//! the gap beyond [`UNSEEN_GRACE`] is taken off every stage's silence — nobody's silence can
//! be judged across a stall nobody saw.

use std::time::Duration;

use shared_types::messages::Stage;

use super::ns;

/// A gap between two looks up to this long is still watching; beyond it, the rest of the gap
/// was not seen.
pub const UNSEEN_GRACE: Duration = Duration::from_millis(5);

/// The last output of one stage and since when, in observed time, it has been silent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Heard {
    frame: Option<u64>,
    since_ns: u64,
}

/// The silence of every stage, as the supervisor saw it.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct HangWatch {
    last_look_ns: u64,
    heard: [Heard; 4],
}

impl HangWatch {
    /// Every stage silent since `now_ns` (the start), nothing heard yet.
    pub fn new(now_ns: u64) -> Self {
        Self {
            last_look_ns: now_ns,
            heard: [Heard {
                frame: None,
                since_ns: now_ns,
            }; 4],
        }
    }

    /// `stage` was respawned at `now_ns`: its silence starts afresh.
    pub fn restarted(&mut self, stage: Stage, now_ns: u64) {
        self.heard[stage as usize].since_ns = now_ns;
    }

    /// One look at `now_ns`: the last frame each stage published (by `Stage as usize`).
    pub fn look(&mut self, now_ns: u64, output_frames: &[Option<u64>; 4]) {
        let gap_ns = now_ns.saturating_sub(self.last_look_ns);
        self.last_look_ns = now_ns;
        let unseen_ns = gap_ns.saturating_sub(ns(UNSEEN_GRACE));
        for (heard, frame) in self.heard.iter_mut().zip(output_frames) {
            if *frame != heard.frame {
                *heard = Heard {
                    frame: *frame,
                    since_ns: now_ns,
                };
            } else {
                heard.since_ns = heard.since_ns.saturating_add(unseen_ns).min(now_ns);
            }
        }
    }

    /// How long `stage` has been silent at `now_ns`, in observed time.
    pub fn silence_ns(&self, stage: Stage, now_ns: u64) -> u64 {
        now_ns.saturating_sub(self.heard[stage as usize].since_ns)
    }

    /// True when `stage` is behind the plant (by `output_frames`) and has been silent for
    /// longer than `limit_ns`.
    pub fn is_hung(
        &self,
        stage: Stage,
        now_ns: u64,
        output_frames: &[Option<u64>; 4],
        limit_ns: u64,
    ) -> bool {
        let plant_frame = output_frames[Stage::Plant as usize].unwrap_or(0);
        let lag_frames = plant_frame.saturating_sub(output_frames[stage as usize].unwrap_or(0));
        lag_frames >= 1 && self.silence_ns(stage, now_ns) > limit_ns
    }
}
