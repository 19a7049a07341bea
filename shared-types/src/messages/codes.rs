//! Typed wire codes. A message keeps its codes as `u32` fields (any bit pattern is a valid
//! `u32`, so receiving a sample can never be undefined behaviour); these `#[repr(u32)]` enums
//! name every value, and [`TryFrom<u32>`] refuses an unknown one where a sample is received —
//! such a sample is refused and counted like one holding NaN.

use serde::{Deserialize, Serialize};

/// A code that names no value of its enum.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown {what} code {code}")]
pub struct UnknownCode {
    /// The enum expected (`Stage`, `LifecycleState`, …).
    pub what: &'static str,
    /// The value received.
    pub code: u32,
}

macro_rules! wire_code {
    ($(#[$meta:meta])* $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal),+ $(,)? }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $value),+
        }

        impl $name {
            /// How many values there are.
            pub const COUNT: usize = [$($name::$variant),+].len();
            /// Every value, in code order.
            pub const ALL: [$name; Self::COUNT] = [$($name::$variant),+];

            /// The code carried on the wire.
            pub const fn code(self) -> u32 {
                self as u32
            }
        }

        impl TryFrom<u32> for $name {
            type Error = UnknownCode;
            fn try_from(code: u32) -> Result<Self, UnknownCode> {
                match code {
                    $($value => Ok($name::$variant),)+
                    _ => Err(UnknownCode { what: stringify!($name), code }),
                }
            }
        }

        impl From<$name> for u32 {
            fn from(value: $name) -> u32 {
                value as u32
            }
        }
    };
}

wire_code! {
    /// The four hard-rate stages, in frame order, as carried in `Status::stage`,
    /// `Telemetry::stage` and `Event::stage`; in scenario files (`[[stage_faults]]`) and
    /// summaries by their short names (`plant`, `controller`, `fdd`, `allocator`).
    #[derive(Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    Stage {
        /// The vehicle: publishes the state, applies the motor command.
        Plant = 0,
        /// The flight controller: state in, virtual input out.
        Controller = 1,
        /// The FDD observer: state in, fault estimate out.
        Fdd = 2,
        /// The allocator: virtual input and fault estimate in, motor command out.
        Allocator = 3,
    }
}

wire_code! {
    /// `Control::command`: what the supervisor asks of the services.
    ControlCommand {
        /// Nothing yet (the initial value).
        None = 0,
        /// Start the run.
        Start = 1,
        /// Stop and exit.
        Stop = 2,
    }
}

wire_code! {
    /// `Status::state`: where a service is in its life.
    LifecycleState {
        /// Ports are open, waiting for the start command.
        Ready = 1,
        /// Running.
        Running = 2,
        /// The run is over (the plant has written its record).
        Finished = 3,
        /// The service hit an error and is exiting.
        Failed = 4,
    }
}

wire_code! {
    /// `Status::restart`: how a restarted service began (in the one status report it sends
    /// when it decided, whose `frame` is then the checkpoint's frame for a warm restart);
    /// `Unset` in every other report. In summaries by name (`warm`, `cold`).
    #[derive(Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    RestartKind {
        /// Not a restart report.
        Unset = 0,
        /// Started from scratch: no checkpoint, or one refused.
        Cold = 1,
        /// Resumed from a checkpoint.
        Warm = 2,
    }
}

wire_code! {
    /// `Injection::kind` (and `Event::code` of injections and scenario faults): which fault.
    #[derive(Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    InjectionKind {
        /// Effectiveness loss of `value` (0..=1).
        Loss = 0,
        /// Gaussian noise of σ = `value` rad/s on the rotor speed.
        Noise = 1,
        /// Clear every fault of the motor.
        Clear = 2,
    }
}

wire_code! {
    /// `Event::kind`: what happened to the run.
    EventKind {
        /// The plant applied an injected fault (`motor`, `code` = [`InjectionKind`], `value`).
        Injection = 1,
        /// A service failed (`stage`, `pid` of the dead process, `code` = [`IncidentAction`],
        /// text = what happened).
        Incident = 2,
        /// The supervisor restarted a service (`stage`, `pid` of the new process, `count` = its
        /// restarts so far).
        Restart = 3,
        /// One of the scenario's planned faults began (`motor`, `code` = [`InjectionKind`],
        /// `value`).
        Fault = 4,
    }
}

wire_code! {
    /// `Event::code` of an incident: what the supervisor does about it.
    #[derive(Serialize, Deserialize)]
    #[serde(rename_all = "kebab-case")]
    IncidentAction {
        /// The service is restarted.
        #[serde(rename = "restarted")]
        Restart = 1,
        /// The restart limit is reached; the run ends.
        GaveUp = 2,
        /// The plant failed; the run ends (fail-stop).
        FailStop = 3,
    }
}

impl Stage {
    /// The stage's process (binary) name.
    pub fn binary(self) -> &'static str {
        match self {
            Stage::Plant => "octo-plant",
            Stage::Controller => "octo-controller",
            Stage::Fdd => "octo-fdd",
            Stage::Allocator => "octo-allocator",
        }
    }

    /// The short name used in summaries and scenario files (`plant`, `controller`, `fdd`,
    /// `allocator`).
    pub fn name(self) -> &'static str {
        match self {
            Stage::Plant => "plant",
            Stage::Controller => "controller",
            Stage::Fdd => "fdd",
            Stage::Allocator => "allocator",
        }
    }

    /// The stage with wire id `id`.
    pub fn from_id(id: u32) -> Option<Self> {
        Stage::try_from(id).ok()
    }
}

impl std::fmt::Display for Stage {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl InjectionKind {
    /// The name used in summaries (`loss`, `noise`, `clear`).
    pub fn name(self) -> &'static str {
        match self {
            InjectionKind::Loss => "loss",
            InjectionKind::Noise => "noise",
            InjectionKind::Clear => "clear",
        }
    }
}

impl IncidentAction {
    /// The name used in summaries (`restarted`, `gave-up`, `fail-stop`).
    pub fn name(self) -> &'static str {
        match self {
            IncidentAction::Restart => "restarted",
            IncidentAction::GaveUp => "gave-up",
            IncidentAction::FailStop => "fail-stop",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_code_round_trips_and_an_unknown_one_is_refused_with_its_value() {
        for s in Stage::ALL {
            assert_eq!(Stage::try_from(s.code()), Ok(s));
        }
        for k in InjectionKind::ALL {
            assert_eq!(InjectionKind::try_from(u32::from(k)), Ok(k));
        }
        for a in IncidentAction::ALL {
            assert_eq!(IncidentAction::try_from(a.code()), Ok(a));
        }
        assert_eq!(
            LifecycleState::try_from(0),
            Err(UnknownCode {
                what: "LifecycleState",
                code: 0
            })
        );
        assert_eq!(
            InjectionKind::try_from(3),
            Err(UnknownCode {
                what: "InjectionKind",
                code: 3
            })
        );
        assert!(EventKind::try_from(99).is_err());
        assert!(ControlCommand::try_from(7).is_err());
        assert_eq!(Stage::from_id(4), None);
    }

    #[test]
    fn names_in_summaries_and_scenarios_are_the_serde_names() {
        for s in Stage::ALL {
            assert_eq!(serde_json::to_value(s).unwrap(), s.name());
        }
        for k in InjectionKind::ALL {
            assert_eq!(serde_json::to_value(k).unwrap(), k.name());
        }
        for a in IncidentAction::ALL {
            assert_eq!(serde_json::to_value(a).unwrap(), a.name());
        }
    }
}
