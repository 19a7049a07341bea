//! The messages exchanged between the services.
//!
//! Every message is `#[repr(C)]`, fixed-size, and with the `zero-copy` feature carries an
//! explicit, versioned iceoryx2 `type_name` (two builds with different layouts refuse to
//! connect instead of misreading each other); frame data starts with a [`Header`] that names
//! the frame it belongs to.
//!
//! Frame semantics (`docs/runtime.md`, "One frame"): the plant publishes [`StateSample`] for
//! frame k; the controller answers with [`VirtualInput`] for frame k, the FDD observer with
//! [`FaultEstimate`] for frame k; the allocator turns them into [`MotorCommand`] for frame k,
//! which the plant applies over the step from k to k+1.
//!
//! # Layout
//! - [`topics`]: the typed topics of a run ([`topics::Topic`]).
//! - [`codes`]: the typed wire codes ([`Stage`], [`LifecycleState`], [`InjectionKind`], …).
//! - [`lifecycle`]: [`Control`], [`Status`], [`Telemetry`].
//! - [`frame`]: [`Header`], [`StateSample`], [`VirtualInput`], [`MotorCommand`],
//!   [`FaultEstimate`], [`Framed`].
//! - [`events`]: [`Injection`], [`Event`].
//! - [`checkpoint`]: [`Checkpoint`], a stage's state for a warm restart, and its codec.
//! - [`validate`]: [`Validate`]: what every receiver checks before it uses a sample.

pub mod checkpoint;
pub mod codes;
pub mod events;
pub mod frame;
pub mod lifecycle;
pub mod topics;
pub mod validate;

pub use checkpoint::{Checkpoint, CheckpointError, Checkpointed, StateReader, StateWriter};
pub use codes::{
    ControlCommand, EventKind, IncidentAction, InjectionKind, LifecycleState, RestartKind, Stage,
    UnknownCode,
};
pub use events::*;
pub use frame::*;
pub use lifecycle::*;
pub use validate::{SampleError, Validate};

/// The topics' service names as strings, for code that lists or matches them (the bus's
/// topology). Derived from [`topics`](crate::messages::topics): one definition.
pub mod service_names {
    use super::topics;

    /// See [`topics::STATE`].
    pub const STATE: &str = topics::STATE.name();
    /// See [`topics::VIRTUAL_INPUT`].
    pub const VIRTUAL_INPUT: &str = topics::VIRTUAL_INPUT.name();
    /// See [`topics::FAULT_ESTIMATE`].
    pub const FAULT_ESTIMATE: &str = topics::FAULT_ESTIMATE.name();
    /// See [`topics::MOTOR_COMMAND`].
    pub const MOTOR_COMMAND: &str = topics::MOTOR_COMMAND.name();
    /// See [`topics::CONTROL`].
    pub const CONTROL: &str = topics::CONTROL.name();
    /// See [`topics::STATUS`].
    pub const STATUS: &str = topics::STATUS.name();
    /// See [`topics::TELEMETRY`].
    pub const TELEMETRY: &str = topics::TELEMETRY.name();
    /// See [`topics::INJECTION`].
    pub const INJECTION: &str = topics::INJECTION.name();
    /// See [`topics::EVENTS`].
    pub const EVENTS: &str = topics::EVENTS.name();
}
