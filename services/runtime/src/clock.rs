//! The monotonic clock shared by every process of a run, and absolute-deadline sleeps.
//!
//! All stamps in the samples' headers come from `CLOCK_MONOTONIC`, so they compare across
//! processes. The plant's real-time tick sleeps with `clock_nanosleep(TIMER_ABSTIME)` on
//! absolute deadlines: no drift accumulates, however late one wake-up is.

pub use crate::sys::{monotonic_ns, yield_now};

/// Sleeps until the monotonic clock reads `deadline_ns` (returns at once if it already has).
pub fn sleep_until_ns(deadline_ns: u64) {
    while crate::sys::sleep_until_once(deadline_ns) {}
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sleeping_until_a_deadline_never_returns_early() {
        let start = monotonic_ns();
        let deadline = start + 2_000_000;
        sleep_until_ns(deadline);
        assert!(monotonic_ns() >= deadline);
        // A deadline in the past returns at once (behaviour only: no upper bound asserted).
        sleep_until_ns(start);
    }

    #[test]
    fn the_clock_is_monotonic() {
        let a = monotonic_ns();
        let b = monotonic_ns();
        assert!(b >= a);
    }
}
