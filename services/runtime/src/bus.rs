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

use std::path::Path as StdPath;

use iceoryx2::node::NodeCreationFailure;
use iceoryx2::port::listener::{Listener, ListenerCreateError};
use iceoryx2::port::notifier::{Notifier, NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::{Publisher, PublisherCreateError};
use iceoryx2::port::subscriber::{Subscriber, SubscriberCreateError};
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::*;
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::{
    PublishSubscribeOpenError, PublishSubscribeOpenOrCreateError,
};
use iceoryx2::service::service_name::ServiceNameError;
use shared_types::messages::topics::{self, Topic};
use shared_types::messages::{Event, Stage, service_names as names};

use crate::spec::Namespace;

/// Why a bus operation failed. Each variant names the topic (or node) involved and keeps
/// iceoryx2's own error as its source.
#[derive(Debug, thiserror::Error)]
pub enum BusError {
    /// The namespace could not be turned into an iceoryx2 config (path or prefix invalid).
    #[error("invalid iceoryx2 namespace (root {root}, prefix {prefix}): {problem}")]
    Namespace {
        root: String,
        prefix: String,
        problem: String,
        #[source]
        source: Option<SemanticStringError>,
    },
    /// The node name is not a valid iceoryx2 node name.
    #[error("invalid iceoryx2 node name `{name}`")]
    NodeName {
        name: String,
        #[source]
        source: SemanticStringError,
    },
    /// The node could not be created.
    #[error("cannot create the iceoryx2 node `{name}`")]
    Node {
        name: String,
        #[source]
        source: NodeCreationFailure,
    },
    /// The topic name is not a valid iceoryx2 service name.
    #[error("invalid topic name `{topic}`")]
    TopicName {
        topic: String,
        #[source]
        source: ServiceNameError,
    },
    /// The topic exists with another message type or layout: the processes were built from
    /// different versions of shared-types.
    #[error(
        "topic `{topic}` carries another message type than this build's `{type_name}` (another octoftc version?)"
    )]
    IncompatibleType {
        topic: String,
        type_name: String,
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Any other failure opening a publish-subscribe topic.
    #[error("cannot open topic `{topic}`")]
    OpenTopic {
        topic: String,
        #[source]
        source: PublishSubscribeOpenOrCreateError,
    },
    /// Opening a wake-up event failed.
    #[error("cannot open the wake-up event `{topic}`")]
    OpenEvent {
        topic: String,
        #[source]
        source: EventOpenOrCreateError,
    },
    /// A publisher could not be created.
    #[error("cannot create a publisher on `{topic}`")]
    Publisher {
        topic: String,
        #[source]
        source: PublisherCreateError,
    },
    /// A subscriber could not be created.
    #[error("cannot create a subscriber on `{topic}`")]
    Subscriber {
        topic: String,
        #[source]
        source: SubscriberCreateError,
    },
    /// A wake-up notifier could not be created.
    #[error("cannot create a notifier on `{topic}`")]
    Notifier {
        topic: String,
        #[source]
        source: NotifierCreateError,
    },
    /// A wake-up listener could not be created.
    #[error("cannot create a listener on `{topic}`")]
    Listener {
        topic: String,
        #[source]
        source: ListenerCreateError,
    },
    /// Sending failed.
    #[error("cannot publish on `{topic}`")]
    Send {
        topic: String,
        #[source]
        source: SendError,
    },
    /// Waking a consumer failed.
    #[error("cannot wake the consumers of `{topic}`")]
    Notify {
        topic: String,
        #[source]
        source: NotifierNotifyError,
    },
    /// Connecting new subscribers failed.
    #[error("cannot connect the new subscribers of `{topic}`")]
    Connect {
        topic: String,
        #[source]
        source: ConnectionFailure,
    },
    /// Receiving failed.
    #[error("cannot receive from `{topic}`")]
    Receive {
        topic: String,
        #[source]
        source: ReceiveError,
    },
}

impl BusError {
    /// True when the topic exists with another message type: another octoftc build.
    pub fn is_incompatible_type(&self) -> bool {
        matches!(self, BusError::IncompatibleType { .. })
    }
}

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

/// Transitional: a bare service name (the payload type unchecked).
impl<T> TopicOf<T> for &'static str {
    fn topic_name(&self) -> &'static str {
        self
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

/// The iceoryx2 config of a namespace.
pub fn config(ns: &Namespace) -> Result<Config, BusError> {
    let err = |problem: &str, source: Option<SemanticStringError>| BusError::Namespace {
        root: ns.root_path.display().to_string(),
        prefix: ns.prefix.clone(),
        problem: problem.to_string(),
        source,
    };
    let mut cfg = Config::default();
    let root = ns
        .root_path
        .to_str()
        .ok_or_else(|| err("the root path is not UTF-8", None))?;
    cfg.global.set_root_path(
        &Path::new(root.as_bytes())
            .map_err(|e| err("the root path is not a valid path", Some(e)))?,
    );
    cfg.global.prefix = FileName::new(ns.prefix.as_bytes())
        .map_err(|e| err("the prefix is not a valid file name", Some(e)))?;
    Ok(cfg)
}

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

/// The names of the namespace's nodes whose process is gone (iceoryx2 sees the dead owner's
/// file lock released), after removing what they left in shared memory.
pub fn reap_dead_nodes(ns: &Namespace) -> Result<Vec<String>, BusError> {
    use iceoryx2::node::NodeView;
    let cfg = config(ns)?;
    let mut dead = Vec::new();
    let _ = Node::<ipc::Service>::list(&cfg, |state| {
        if let NodeState::Dead(view) = state {
            let name = view
                .details()
                .as_ref()
                .map_or_else(|| "?".to_string(), |d| d.name().to_string());
            let _ = view.try_remove_stale_resources();
            dead.push(name);
        }
        CallbackProgression::Continue
    });
    Ok(dead)
}

/// Removes every file of a namespace: its /dev/shm segments (by prefix) and its root folder.
/// Call only when no process of the run is left.
pub fn remove_namespace(ns: &Namespace) -> std::io::Result<usize> {
    let mut removed = 0;
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&ns.prefix)
                && std::fs::remove_file(e.path()).is_ok()
            {
                removed += 1;
            }
        }
    }
    if StdPath::new(&ns.root_path).exists() {
        std::fs::remove_dir_all(&ns.root_path)?;
        removed += 1;
    }
    Ok(removed)
}

/// What is left of a namespace: /dev/shm entries with its prefix and its root folder.
pub fn namespace_leftovers(ns: &Namespace) -> Vec<String> {
    let mut left = Vec::new();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            let name = e.file_name().to_string_lossy().to_string();
            if name.starts_with(&ns.prefix) {
                left.push(format!("/dev/shm/{name}"));
            }
        }
    }
    if StdPath::new(&ns.root_path).exists() {
        left.push(ns.root_path.display().to_string());
    }
    left
}
