//! `shared-types`: the octoftc wire contract and the run definitions every crate shares.
//!
//! May depend on: `octo-model`, `serde`, `serde_json`, `toml`, `thiserror`, `blake3`, `rand`,
//! `rand_chacha` (the flight draw); iceoryx2
//! only behind the `zero-copy` feature (which the runtime enables) and clap only behind `clap`,
//! so the algorithm crates that use these types build without any transport or CLI.
//!
//! # Layout
//! - [`messages`]: the `#[repr(C)]` samples exchanged between the plant, controller, FDD
//!   observer and allocator (state, virtual input, motor command, fault estimate), their
//!   common [`messages::Header`] and the iceoryx2 service names. With `zero-copy` they derive
//!   iceoryx2's `ZeroCopySend` with an explicit, versioned type name.
//! - [`scenario`]: the typed scenario file (`deny_unknown_fields`), its validation and loading;
//!   [`scenario::world`] is the world only the plant sees (profiles `ideal` and `realistic`).
//! - [`flight`]: one flight of a scenario with everything random drawn from its seed — the
//!   vehicle, wind and sensor biases and the fault schedule (what the plant flies).
//! - [`metrics`]: the run metrics (`docs/results.md`) and the summary they produce. Every way of
//!   running a scenario (in-process, lockstep, real-time) computes its summary here.
//!
//! The vehicle, its geometry, B, the trajectories and frame arithmetic are `octo-model`'s.
//! - [`run_folder`]: the files of a run folder, named once, and the plant's record.
//!
//! Nothing here does I/O except [`scenario::Scenario::load`], which reads one file, and
//! [`run_folder`], which writes and reads a run's files.

#![forbid(unsafe_code)]

pub mod flight;
pub mod messages;
pub mod metrics;
pub mod run_folder;
pub mod scenario;
pub mod settings;
