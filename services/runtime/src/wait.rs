//! The event-driven step loop: a stage's work function is called whenever it may have
//! something to do, and the stage waits in between according to the run's
//! [`WaitStrategy`].
//!
//! The work function polls its inboxes and returns [`Flow`]. After an idle poll the loop waits:
//! with [`WaitStrategy::SpinYield`] it yields the CPU and polls again until `spin_us` have
//! passed without work; then (and always with [`WaitStrategy::Block`]) it blocks on the stage's
//! wake listener through an iceoryx2 WaitSet, at most [`BLOCK_TIMEOUT`] at a time. Before
//! blocking it drains the listener and polls once more, so a notification that arrived between
//! the poll and the wait is never lost; the timeout bounds the damage of a lost wake-up.
//!
//! With [`WaitStrategy::Due`] a work function that knows when its next input is due (a
//! real-time stage: the plant publishes frame k's state at its k-th tick) says so with
//! [`Flow::IdleUntil`]: the loop sleeps until `lead_us` before that moment, then polls and
//! yields until the input comes — so the stage is already running when it arrives — and
//! blocks as usual once [`DUE_SPIN_MAX`] past the due time has passed without it. What to
//! do when idle is decided by [`idle_action`], a pure function.

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::clock::{monotonic_ns, sleep_until_ns, yield_now};
use crate::spec::WaitStrategy;

/// Longest single block on the wake listener.
pub const BLOCK_TIMEOUT: Duration = Duration::from_millis(10);

/// [`WaitStrategy::Due`]: how long past its due time a stage polls for an input that has not
/// come before it blocks (the input is then late: a stall, a restarting producer).
pub const DUE_SPIN_MAX: Duration = Duration::from_micros(300);

/// What the work function did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Handled something: poll again at once.
    Worked,
    /// Nothing to do: wait.
    Idle,
    /// Nothing to do; the next input is due at this monotonic time, ns (used by
    /// [`WaitStrategy::Due`]; any other strategy takes it as [`Flow::Idle`]).
    IdleUntil(u64),
    /// Leave the loop.
    Stop,
}

/// Why the loop failed.
#[derive(Debug, thiserror::Error)]
#[error("waiting for input failed: {0}")]
pub struct WaitError(String);

/// What an idle loop does next.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum IdleAction {
    /// Yield the CPU and poll again.
    Spin,
    /// Sleep until this monotonic time, ns, then poll again.
    SleepUntil(u64),
    /// Block on the wake listener.
    Block,
}

/// What to do after an idle poll at `now_ns`: `idle_since_ns` is when the loop went idle,
/// `due_ns` when the next input is due (from [`Flow::IdleUntil`]).
pub fn idle_action(
    strategy: WaitStrategy,
    now_ns: u64,
    idle_since_ns: u64,
    due_ns: Option<u64>,
) -> IdleAction {
    match (strategy, due_ns) {
        (WaitStrategy::SpinYield { spin_us }, _) => {
            if now_ns.saturating_sub(idle_since_ns) < spin_us * 1000 {
                IdleAction::Spin
            } else {
                IdleAction::Block
            }
        }
        (WaitStrategy::Due { lead_us }, Some(due)) => {
            let spin_from = due.saturating_sub(lead_us * 1000);
            let give_up = due + DUE_SPIN_MAX.as_nanos() as u64;
            if now_ns < spin_from {
                IdleAction::SleepUntil(spin_from)
            } else if now_ns < give_up {
                IdleAction::Spin
            } else {
                IdleAction::Block
            }
        }
        (WaitStrategy::Due { .. } | WaitStrategy::Block, _) => IdleAction::Block,
    }
}

/// Runs `work` until it returns [`Flow::Stop`], waiting on `wake` between idle polls.
pub fn run_loop<S>(
    wake: &Listener<ipc::Service>,
    strategy: WaitStrategy,
    state: &mut S,
    mut work: impl FnMut(&mut S) -> Flow,
) -> Result<(), WaitError> {
    let waitset = WaitSetBuilder::new()
        .signal_handling_mode(SignalHandlingMode::Disabled)
        .create::<ipc::Service>()
        .map_err(|e| WaitError(format!("{e:?}")))?;
    let _guard = waitset
        .attach_notification(wake)
        .map_err(|e| WaitError(format!("{e:?}")))?;
    let drain = || {
        let _ = wake.try_wait(|_| {});
    };
    let mut idle_since: Option<u64> = None;
    loop {
        let due = match work(state) {
            Flow::Stop => return Ok(()),
            Flow::Worked => {
                idle_since = None;
                continue;
            }
            Flow::Idle => None,
            Flow::IdleUntil(due) => Some(due),
        };
        let now = monotonic_ns();
        let since = *idle_since.get_or_insert(now);
        match idle_action(strategy, now, since, due) {
            IdleAction::Spin => {
                yield_now();
                continue;
            }
            IdleAction::SleepUntil(t) => {
                sleep_until_ns(t);
                continue;
            }
            IdleAction::Block => {}
        }
        drain();
        match work(state) {
            Flow::Stop => return Ok(()),
            Flow::Worked => {
                idle_since = None;
                continue;
            }
            Flow::Idle | Flow::IdleUntil(_) => {}
        }
        waitset
            .wait_and_process_once_with_timeout(
                |_| {
                    drain();
                    CallbackProgression::Stop
                },
                BLOCK_TIMEOUT,
            )
            .map_err(|e| WaitError(format!("{e:?}")))?;
        idle_since = None;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const US: u64 = 1000;

    /// Proves spin-and-yield spins for its window and then blocks, whatever is due.
    #[test]
    fn spin_yield_spins_for_its_window_then_blocks() {
        let s = WaitStrategy::SpinYield { spin_us: 100 };
        assert_eq!(
            idle_action(s, 1_000 * US, 1_000 * US, None),
            IdleAction::Spin
        );
        assert_eq!(
            idle_action(s, 1_099 * US, 1_000 * US, Some(0)),
            IdleAction::Spin
        );
        assert_eq!(
            idle_action(s, 1_100 * US, 1_000 * US, None),
            IdleAction::Block
        );
    }

    /// Proves the due strategy sleeps until its lead before the due time, spins from there
    /// to DUE_SPIN_MAX past it, then blocks; and blocks when nothing is due.
    #[test]
    fn due_sleeps_until_its_lead_then_spins_then_blocks() {
        let s = WaitStrategy::Due { lead_us: 50 };
        let due = 2_000 * US;
        assert_eq!(
            idle_action(s, 1_100 * US, 1_100 * US, Some(due)),
            IdleAction::SleepUntil(1_950 * US)
        );
        assert_eq!(
            idle_action(s, 1_950 * US, 1_100 * US, Some(due)),
            IdleAction::Spin
        );
        let max = DUE_SPIN_MAX.as_nanos() as u64;
        assert_eq!(
            idle_action(s, due + max - 1, 0, Some(due)),
            IdleAction::Spin
        );
        assert_eq!(idle_action(s, due + max, 0, Some(due)), IdleAction::Block);
        assert_eq!(
            idle_action(s, 1_100 * US, 1_100 * US, None),
            IdleAction::Block
        );
        // A lead longer than the clock has run: spin at once, never underflow.
        let early = WaitStrategy::Due { lead_us: 5_000 };
        assert_eq!(idle_action(early, 10, 10, Some(20)), IdleAction::Spin);
    }

    /// Proves blocking never spins nor sleeps, due or not.
    #[test]
    fn block_always_blocks() {
        let s = WaitStrategy::Block;
        assert_eq!(idle_action(s, 0, 0, Some(10)), IdleAction::Block);
        assert_eq!(idle_action(s, 0, 0, None), IdleAction::Block);
    }
}
