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

use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::prelude::*;

use crate::clock::{monotonic_ns, yield_now};
use crate::spec::WaitStrategy;

/// Longest single block on the wake listener.
pub const BLOCK_TIMEOUT: Duration = Duration::from_millis(10);

/// What the work function did.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Flow {
    /// Handled something: poll again at once.
    Worked,
    /// Nothing to do: wait.
    Idle,
    /// Leave the loop.
    Stop,
}

/// Why the loop failed.
#[derive(Debug, thiserror::Error)]
#[error("waiting for input failed: {0}")]
pub struct WaitError(String);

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
    let spin_ns = match strategy {
        WaitStrategy::SpinYield { spin_us } => spin_us * 1000,
        WaitStrategy::Block => 0,
    };
    let mut idle_since: Option<u64> = None;
    loop {
        match work(state) {
            Flow::Stop => return Ok(()),
            Flow::Worked => {
                idle_since = None;
                continue;
            }
            Flow::Idle => {}
        }
        if spin_ns > 0 {
            let now = monotonic_ns();
            let since = *idle_since.get_or_insert(now);
            if now - since < spin_ns {
                yield_now();
                continue;
            }
        }
        drain();
        match work(state) {
            Flow::Stop => return Ok(()),
            Flow::Worked => {
                idle_since = None;
                continue;
            }
            Flow::Idle => {}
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
