//! The run's event topic as one publisher sees it.

use shared_types::messages::Event;
use shared_types::messages::topics;

use super::{Bus, BusError, Outbox};

/// The run's event topic as one publisher sees it: numbers its events and hands the history
/// to monitors that attached since. Monitors are optional: a failure to publish is counted and
/// logged (rarely), never passed on, so it cannot fail a stage.
pub struct EventOutbox {
    outbox: Outbox<Event>,
    sent: u64,
    failures: u64,
}

impl EventOutbox {
    /// Opens the events topic.
    pub fn open(bus: &Bus) -> Result<Self, BusError> {
        Ok(Self {
            outbox: bus.outbox(topics::EVENTS)?,
            sent: 0,
            failures: 0,
        })
    }

    /// Publishes `e`, numbered.
    pub fn publish(&mut self, mut e: Event) {
        self.sent += 1;
        e.seq = self.sent;
        let result = self.outbox.send(e);
        self.note(result);
    }

    /// Hands the history to monitors that subscribed since the last call.
    pub fn update_connections(&mut self) {
        let result = self.outbox.update_connections();
        self.note(result);
    }

    fn note(&mut self, result: Result<(), BusError>) {
        if let Err(e) = result {
            self.failures += 1;
            if self.failures.is_power_of_two() {
                tracing::warn!(failures = self.failures, "monitor events: {e}");
            }
        }
    }
}
