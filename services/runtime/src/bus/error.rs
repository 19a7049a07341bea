//! [`BusError`]: why a bus operation failed, with iceoryx2's own error as the source.

use iceoryx2::node::{NodeCreationFailure, NodeListFailure};
use iceoryx2::port::listener::ListenerCreateError;
use iceoryx2::port::notifier::{NotifierCreateError, NotifierNotifyError};
use iceoryx2::port::publisher::PublisherCreateError;
use iceoryx2::port::reader::{EntryHandleError, ReaderCreateError};
use iceoryx2::port::subscriber::SubscriberCreateError;
use iceoryx2::port::update_connections::ConnectionFailure;
use iceoryx2::port::writer::{EntryHandleMutError, WriterCreateError};
use iceoryx2::port::{ReceiveError, SendError};
use iceoryx2::prelude::SemanticStringError;
use iceoryx2::service::builder::blackboard::{BlackboardCreateError, BlackboardOpenError};
use iceoryx2::service::builder::event::EventOpenOrCreateError;
use iceoryx2::service::builder::publish_subscribe::PublishSubscribeOpenOrCreateError;
use iceoryx2::service::service_name::ServiceNameError;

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
    /// The nodes of a namespace could not be listed.
    #[error("cannot list the iceoryx2 nodes under {root}")]
    ListNodes {
        root: String,
        #[source]
        source: NodeListFailure,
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
    /// The supervisor could not create a stage's checkpoint store.
    #[error("cannot create the checkpoint store `{topic}`")]
    CreateStore {
        topic: String,
        #[source]
        source: BlackboardCreateError,
    },
    /// A stage could not open its checkpoint store.
    #[error("cannot open the checkpoint store `{topic}`")]
    OpenStore {
        topic: String,
        #[source]
        source: BlackboardOpenError,
    },
    /// A reader of a checkpoint store could not be created.
    #[error("cannot read the checkpoint store `{topic}`")]
    StoreReader {
        topic: String,
        #[source]
        source: ReaderCreateError,
    },
    /// The writer of a checkpoint store could not be created.
    #[error("cannot write the checkpoint store `{topic}`")]
    StoreWriter {
        topic: String,
        #[source]
        source: WriterCreateError,
    },
    /// An entry of a checkpoint store could not be opened.
    #[error("cannot open entry {key} of the checkpoint store `{topic}`")]
    StoreEntry {
        topic: String,
        key: u64,
        #[source]
        source: Box<StoreEntryError>,
    },
}

/// Why an entry of a checkpoint store could not be opened (for reading or for writing).
#[derive(Debug, thiserror::Error)]
pub enum StoreEntryError {
    /// For reading.
    #[error(transparent)]
    Read(#[from] EntryHandleError),
    /// For writing.
    #[error(transparent)]
    Write(#[from] EntryHandleMutError),
}

impl BusError {
    /// True when the topic exists with another message type: another octoftc build.
    pub fn is_incompatible_type(&self) -> bool {
        matches!(self, BusError::IncompatibleType { .. })
    }
}
