//! iceoryx2 inside one run's namespace.
//!
//! Every process of a run creates one [`Bus`] (one iceoryx2 node) from the run's
//! [`Namespace`]; topics are opened through [`Bus::outbox`] and [`Bus::inbox`], which build
//! every service with the settings of [`topic_settings`] — one place, so all processes request
//! the same limits (iceoryx2 treats the opener's settings as minimums).
//!
//! Wake-ups: each stage process listens on one event service of its own
//! (`octoftc/wake/<stage>`); an [`Outbox`] notifies the wake events of the stages that consume
//! its topic ([`consumers`]). A stage therefore blocks on exactly one listener, whatever it
//! waits for.

//!
//! # Layout
//! - [`error`]: [`BusError`], one variant per failing operation, iceoryx2's error as source.
//! - [`topology`]: topic limits, consumers and wake-up events ([`topic_settings`],
//!   [`consumers`], [`wake_topic`]); [`TopicOf`], what a port may be opened on.
//! - [`namespace`]: the run's iceoryx2 config, its nodes' states, dead-node cleanup, teardown.
//! - [`checkpoints`]: a stage's checkpoint store (the supervisor keeps it; stages write it
//!   every frame and read it on a restart).
//! - [`events`]: [`EventOutbox`], the run's event topic for monitors.
//! - here: [`Bus`] (one node per process), [`Outbox`], [`Inbox`].

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use shared_types::messages::Stage;

use crate::spec::Namespace;

pub mod checkpoints;
pub mod error;
pub mod events;
pub mod namespace;
pub mod topology;

pub use error::BusError;
pub use events::EventOutbox;
pub use namespace::{
    NodeEntry, NodeLiveness, config, list_nodes, namespace_leftovers, reap_dead_nodes,
    remove_namespace,
};
pub use topology::{TopicOf, TopicSettings, consumers, topic_settings, wake_topic};

/// One process's connection to the run.
pub struct Bus {
    node: Node<ipc::Service>,
}

impl std::fmt::Debug for Bus {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Bus").finish_non_exhaustive()
    }
}

fn service_name(topic: &str) -> Result<ServiceName, BusError> {
    ServiceName::new(topic).map_err(|source| BusError::TopicName {
        topic: topic.to_string(),
        source,
    })
}

/// Iceoryx2's log level: warnings only, unless `IOX2_LOG_LEVEL` says otherwise.
pub fn quiet_iceoryx2_logs() {
    set_log_level_from_env_or(LogLevel::Warn);
}

/// Iceoryx2's log level for a read-only node leaving a run that already ended: errors only
/// (its supervisor removed the namespace first, and iceoryx2 warns about every file it no
/// longer finds), unless `IOX2_LOG_LEVEL` says otherwise.
pub fn quiet_iceoryx2_logs_after_the_run() {
    set_log_level_from_env_or(LogLevel::Error);
}

impl Bus {
    /// Joins the namespace as node `name`.
    pub fn join(ns: &Namespace, name: &str) -> Result<Self, BusError> {
        let cfg = config(ns)?;
        let node_name = NodeName::new(name).map_err(|source| BusError::NodeName {
            name: name.to_string(),
            source,
        })?;
        let node = NodeBuilder::new()
            .config(&cfg)
            .name(&node_name)
            .signal_handling_mode(SignalHandlingMode::Disabled)
            .create::<ipc::Service>()
            .map_err(|source| BusError::Node {
                name: name.to_string(),
                source,
            })?;
        Ok(Self { node })
    }

    /// The iceoryx2 node.
    pub fn node(&self) -> &Node<ipc::Service> {
        &self.node
    }

    fn pubsub<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: &str,
    ) -> Result<
        iceoryx2::service::port_factory::publish_subscribe::PortFactory<ipc::Service, T, ()>,
        BusError,
    > {
        let s = topic_settings(topic);
        self.node
            .service_builder(&service_name(topic)?)
            .publish_subscribe::<T>()
            .max_publishers(s.max_publishers)
            .max_subscribers(s.max_subscribers)
            .max_nodes(32)
            .history_size(s.history)
            .subscriber_max_buffer_size(s.buffer)
            .enable_safe_overflow(true)
            .open_or_create()
            .map_err(|source| match source {
                PublishSubscribeOpenOrCreateError::PublishSubscribeOpenError(
                    PublishSubscribeOpenError::IncompatibleTypes,
                ) => BusError::IncompatibleType {
                    topic: topic.to_string(),
                    type_name: type_name_of::<T>(),
                    source,
                },
                _ => BusError::OpenTopic {
                    topic: topic.to_string(),
                    source,
                },
            })
    }

    fn event(
        &self,
        topic: &str,
    ) -> Result<iceoryx2::service::port_factory::event::PortFactory<ipc::Service>, BusError> {
        self.node
            .service_builder(&service_name(topic)?)
            .event()
            .max_notifiers(16)
            .max_listeners(4)
            .max_nodes(32)
            .open_or_create()
            .map_err(|source| BusError::OpenEvent {
                topic: topic.to_string(),
                source,
            })
    }

    /// A publisher on `topic` that wakes the topic's consumers.
    pub fn outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: impl TopicOf<T>,
    ) -> Result<Outbox<T>, BusError> {
        let topic = topic.topic_name();
        let factory = self.pubsub::<T>(topic)?;
        let publisher =
            factory
                .publisher_builder()
                .create()
                .map_err(|source| BusError::Publisher {
                    topic: topic.to_string(),
                    source,
                })?;
        let mut notifiers = Vec::new();
        for stage in consumers(topic) {
            let wake = wake_topic(*stage);
            let n = self
                .event(&wake)?
                .notifier_builder()
                .create()
                .map_err(|source| BusError::Notifier {
                    topic: wake.clone(),
                    source,
                })?;
            notifiers.push(n);
        }
        Ok(Outbox {
            topic: topic.to_string(),
            publisher,
            notifiers,
        })
    }

    /// A subscriber on `topic`.
    pub fn inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static>(
        &self,
        topic: impl TopicOf<T>,
    ) -> Result<Inbox<T>, BusError> {
        let topic = topic.topic_name();
        let factory = self.pubsub::<T>(topic)?;
        let subscriber =
            factory
                .subscriber_builder()
                .create()
                .map_err(|source| BusError::Subscriber {
                    topic: topic.to_string(),
                    source,
                })?;
        Ok(Inbox {
            topic: topic.to_string(),
            subscriber,
        })
    }

    /// The wake-up listener of `stage`.
    pub fn wake_listener(&self, stage: Stage) -> Result<Listener<ipc::Service>, BusError> {
        let wake = wake_topic(stage);
        self.event(&wake)?
            .listener_builder()
            .create()
            .map_err(|source| BusError::Listener {
                topic: wake,
                source,
            })
    }
}

fn type_name_of<T: ZeroCopySend>() -> String {
    // SAFETY: `type_name` is an unsafe trait fn only because implementors promise a layout;
    // calling it reads a constant string. (Not a C call: the one unsafe use outside `sys`.)
    #[allow(unsafe_code)]
    let name = unsafe { <T as ZeroCopySend>::type_name() };
    name.to_string()
}

/// A typed publisher plus the notifiers of its consumers' wake events.
pub struct Outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    topic: String,
    publisher: Publisher<ipc::Service, T, ()>,
    notifiers: Vec<Notifier<ipc::Service>>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    /// Publishes a copy of `value` and wakes the consumers.
    pub fn send(&self, value: T) -> Result<(), BusError> {
        self.publisher
            .send_copy(value)
            .map_err(|source| BusError::Send {
                topic: self.topic.clone(),
                source,
            })?;
        for n in &self.notifiers {
            n.notify().map_err(|source| BusError::Notify {
                topic: self.topic.clone(),
                source,
            })?;
        }
        Ok(())
    }

    /// Connects subscribers that appeared since the last send and hands them the topic's
    /// history (iceoryx2 does this only on a send or here). Cheap when nothing changed.
    pub fn update_connections(&self) -> Result<(), BusError> {
        use iceoryx2::port::update_connections::UpdateConnections as _;
        self.publisher
            .update_connections()
            .map_err(|source| BusError::Connect {
                topic: self.topic.clone(),
                source,
            })
    }

    /// The topic's name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}

/// A typed subscriber.
pub struct Inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    topic: String,
    subscriber: Subscriber<ipc::Service, T, ()>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// The next pending sample, oldest first.
    pub fn next(&self) -> Result<Option<T>, BusError> {
        match self.subscriber.receive() {
            Ok(Some(sample)) => Ok(Some(*sample)),
            Ok(None) => Ok(None),
            Err(source) => Err(BusError::Receive {
                topic: self.topic.clone(),
                source,
            }),
        }
    }

    /// Drains the pending samples and returns the newest.
    pub fn latest(&self) -> Result<Option<T>, BusError> {
        let mut last = None;
        while let Some(v) = self.next()? {
            last = Some(v);
        }
        Ok(last)
    }

    /// The topic's name.
    pub fn topic(&self) -> &str {
        &self.topic
    }
}
