//! The octoftc wire contract and the definitions every crate shares.
//!
//! # Layout
//! - [`messages`]: the `#[repr(C)]` zero-copy samples exchanged between the plant, controller,
//!   FDD observer and allocator (state, virtual input, motor command, fault estimate), their
//!   common [`messages::Header`] and the iceoryx2 service names.
//! - [`params`]: the reference vehicle (design.md §3) and its rotor geometry, numbered as in
//!   design.md §2.1. Every other crate derives from this one definition.
//! - [`scenario`]: the typed scenario file (`deny_unknown_fields`), its validation and loading.
//! - [`metrics`]: the run metrics of design.md §4 and the summary they produce. Every way of
//!   running a scenario (in-process, lockstep, real-time) computes its summary here.
//!
//! Nothing here does I/O except [`scenario::Scenario::load`], which reads one file.

pub mod messages;
pub mod metrics;
pub mod params;
pub mod scenario;

/// Period of one frame, the plant's integration step: 1 kHz.
pub const FRAME_PERIOD_S: f64 = 0.001;

/// Number of rotors of the coaxial octorotor.
pub const ROTOR_COUNT: usize = 8;
