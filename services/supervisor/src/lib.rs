//! The supervisor: turns a scenario into a multi-process run.
//!
//! [`run`] checks the private namespace root (creating it, mode 0700; see
//! `octo_runtime::runs_root`), removes the namespaces of dead runs under it ([`clean`]),
//! creates the run's iceoryx2 namespace (its own root path and prefix) and run folder,
//! writes the run spec, spawns `octo-plant`, `octo-controller`, `octo-fdd` and
//! `octo-allocator` (found next to the supervisor's executable, or in `bin_dir`), waits until
//! all four report ready, starts them, watches them (exit of any child, hangs, failure
//! reports, SIGINT/SIGTERM), restarts the controller, FDD and allocator when they die (the
//! plant is fail-stop), and when the plant has finished stops the others, collects their final
//! telemetry, completes the plant's record into `summary.json` with the `timing` section and
//! the incidents, and removes every file of the namespace.
//!
//! # Layout
//! - [`policy`]: every supervision decision as pure types and functions — the per-service
//!   state machine, restart backoff and the give-up point, hang detection in observed wall
//!   time ([`policy::HangWatch`]), fail-stop of the plant, the incidents and the actions they
//!   call for. No I/O, no clock, no iceoryx2; unit-tested with fake times.
//! - `supervise`: the I/O loop — gathers observations, feeds them to the policy, carries out
//!   its actions; stops the services at the end.
//! - `children`: spawning the service binaries, waitpid, kill, reap.
//! - `link`: the bus side — control command, status, telemetry, output frames, events.
//! - `discovery`: a fresh namespace per run and the live-run record tools find.
//! - [`clean`]: finding and removing the namespaces of dead runs (`octo clean`, and the start
//!   of every run).
//! - `summary`: completing the plant's record into `summary.json`, or `failure.json`.
//! - `run`: one run from [`RunRequest`] to [`RunOutcome`].
//! - `error`: [`SupervisorError`].
//!
//! # Dependencies
//! The crate may depend on the workspace's `octo-model` (constants, vehicle defaults),
//! `shared-types` (messages, scenario, summary types) and `octo-runtime` (bus, clock, run
//! spec), and on serde/serde_json, thiserror, tracing, libc, clap and signal-hook (the binary).
//! It depends on no algorithm crate and on iceoryx2 only through `octo-runtime`'s bus.
//! [`policy`] uses nothing but `std`, `shared-types` data types and `octo-model` constants.

mod children;
pub mod clean;
mod discovery;
mod error;
mod link;
pub mod policy;
mod run;
mod summary;
mod supervise;

pub use clean::{CleanReport, clean_dead_runs};
pub use discovery::{DISCOVERY_FILE, LiveRun, find_live_runs, fresh_namespace, live_runs};
pub use error::SupervisorError;
pub use policy::READY_TIMEOUT;
pub use run::{RunOutcome, RunRequest, run};
pub use supervise::STOP_TIMEOUT;
