//! The topics of one run, typed: a [`Topic`] names its iceoryx2 service and the payload it
//! carries, so a topic cannot be opened with the wrong message type. The supervisor scopes
//! them to a per-run namespace (its own iceoryx2 root path and prefix), so the names
//! themselves are fixed.

use std::marker::PhantomData;

use super::{
    Control, Event, FaultEstimate, Injection, MotorCommand, StateSample, Status, Telemetry,
    VirtualInput,
};

/// A topic: its service name and, in its type, the payload it carries.
#[derive(Debug)]
pub struct Topic<T> {
    name: &'static str,
    payload: PhantomData<fn() -> T>,
}

impl<T> Clone for Topic<T> {
    fn clone(&self) -> Self {
        *self
    }
}
impl<T> Copy for Topic<T> {}

impl<T> Topic<T> {
    const fn new(name: &'static str) -> Self {
        Self {
            name,
            payload: PhantomData,
        }
    }

    /// The iceoryx2 service name.
    pub const fn name(self) -> &'static str {
        self.name
    }
}

/// Plant → controller, FDD: the measured vehicle state.
pub const STATE: Topic<StateSample> = Topic::new("octoftc/state");
/// Controller → allocator: the virtual input U = (thrust, roll, pitch, yaw torques).
pub const VIRTUAL_INPUT: Topic<VirtualInput> = Topic::new("octoftc/virtual_input");
/// FDD → allocator: the fault estimate.
pub const FAULT_ESTIMATE: Topic<FaultEstimate> = Topic::new("octoftc/fault_estimate");
/// Allocator → plant: the rotor speed commands.
pub const MOTOR_COMMAND: Topic<MotorCommand> = Topic::new("octoftc/motor_command");
/// Supervisor → services: start and stop.
pub const CONTROL: Topic<Control> = Topic::new("octoftc/control");
/// Services → supervisor: lifecycle state and heartbeat.
pub const STATUS: Topic<Status> = Topic::new("octoftc/status");
/// Services → supervisor and monitors: loop timing and counters.
pub const TELEMETRY: Topic<Telemetry> = Topic::new("octoftc/telemetry");
/// `octo inject` → plant: actuator faults injected into a running run.
pub const INJECTION: Topic<Injection> = Topic::new("octoftc/injection");
/// Plant, supervisor → monitors: what happened to the run (injections applied, service
/// failures, restarts); the last few are kept for monitors that attach later.
pub const EVENTS: Topic<Event> = Topic::new("octoftc/events");
