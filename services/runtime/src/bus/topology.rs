//! The run's topology: which topic has which limits, who consumes it (and is woken by its
//! publisher), and each stage's wake-up event.

use shared_types::messages::topics::Topic;
use shared_types::messages::{Stage, service_names as names};

/// What [`Bus::outbox`] and [`Bus::inbox`] open: a typed [`Topic`], whose payload type must
/// be the port's, so a topic cannot be opened with the wrong message type.
pub trait TopicOf<T> {
    /// The iceoryx2 service name.
    fn topic_name(&self) -> &'static str;
}

impl<T> TopicOf<T> for Topic<T> {
    fn topic_name(&self) -> &'static str {
        self.name()
    }
}

/// Limits of one topic.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TopicSettings {
    pub max_publishers: usize,
    pub max_subscribers: usize,
    pub history: usize,
    pub buffer: usize,
}

/// The settings of every topic (see the module doc).
pub fn topic_settings(topic: &str) -> TopicSettings {
    match topic {
        names::STATUS | names::TELEMETRY => TopicSettings {
            max_publishers: 8,
            max_subscribers: 8,
            history: 0,
            buffer: 256,
        },
        // Plant and supervisor publish; late monitors get the last 16.
        names::EVENTS => TopicSettings {
            max_publishers: 4,
            max_subscribers: 8,
            history: 16,
            buffer: 16,
        },
        names::CONTROL => TopicSettings {
            max_publishers: 2,
            max_subscribers: 16,
            history: 1,
            buffer: 4,
        },
        // The frame data: a publisher (plus one for a restarted service), stages, the
        // supervisor and monitors; a few frames of slack for real-time jitter.
        _ => TopicSettings {
            max_publishers: 2,
            max_subscribers: 8,
            history: 1,
            buffer: 8,
        },
    }
}

/// The stages woken when `topic` gets a sample.
pub fn consumers(topic: &str) -> &'static [Stage] {
    match topic {
        names::STATE => &[Stage::Controller, Stage::Fdd],
        names::VIRTUAL_INPUT | names::FAULT_ESTIMATE => &[Stage::Allocator],
        names::MOTOR_COMMAND => &[Stage::Plant],
        names::CONTROL => &[
            Stage::Plant,
            Stage::Controller,
            Stage::Fdd,
            Stage::Allocator,
        ],
        _ => &[],
    }
}

/// Name of a stage's wake event.
pub fn wake_topic(stage: Stage) -> String {
    format!("octoftc/wake/{}", stage.name())
}
