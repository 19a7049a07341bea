//! `octo-runtime`: the process shell every octoftc service runs in, so each service's `main.rs`
//! stays a screen of wiring over its pure library.
//!
//! May depend on: `shared-types` (with `zero-copy`), iceoryx2, `tracing`/`tracing-subscriber`,
//! `hdrhistogram`, `signal-hook`, `libc`, `clap` (the `ValueEnum`s of [`spec`]), serde. Never
//! on an algorithm crate: the processes (`services/<stage>/process`) bring the two together.
//!
//! # Layout
//! - [`spec`]: the run a service joins ([`spec::RunSpec`], written by the supervisor into the
//!   run folder as `run.json`): scenario, method, mode, iceoryx2 namespace.
//! - [`runs_root`]: the private namespace root every run's namespace lives under
//!   (`$XDG_RUNTIME_DIR/octoftc` or `/tmp/octoftc-<uid>`, mode 0700, refused when unsafe).
//! - [`bus`]: iceoryx2 inside the run's namespace (its own root path and prefix): one node per
//!   process, typed [`bus::Outbox`] (publisher + notifier) and [`bus::Inbox`] (subscriber +
//!   listener) per topic, every topic built by one function so all processes agree on its
//!   settings.
//! - [`wait`]: how a stage waits for its next input — spin-and-yield (lockstep throughput) or
//!   blocking on iceoryx2 events through a WaitSet (~0 % CPU).
//! - [`clock`]: the monotonic clock and absolute-deadline sleeps (`clock_nanosleep`
//!   TIMER_ABSTIME) for the plant's 1 kHz tick.
//! - [`realtime`]: SCHED_FIFO, mlockall, CPU affinity — attempted when asked, with a warning and
//!   a clean fallback when not permitted.
//! - [`timing`]: per-loop HDR histograms and the telemetry they produce.
//! - [`service`]: the lifecycle shared by every service — join the run, report ready, wait for
//!   start, heartbeat, stop on command, SIGINT/SIGTERM or the supervisor's death, publish the
//!   final telemetry.
//! - [`sys`]: the workspace's only calls into the C library (`unsafe_code` is denied
//!   elsewhere), each with its SAFETY reasoning.
//! - [`stage`], [`deadline`]: the loops of one-input and two-input stages, and the
//!   attribution of deadline misses.
//! - [`logging`]: `tracing` to stderr (readable) and to the run folder (JSON lines), one span
//!   per service, `RUST_LOG` honoured.
//!
//! Log levels: `error` — the service is about to fail; `warn` — degraded but running (a
//! real-time request refused, a refused sample, a deadline miss, rate-limited); `info` —
//! lifecycle (joined, ready, started, finished); `debug` — per-run details; nothing is logged
//! per frame.

pub mod bus;
pub mod clock;
pub mod deadline;
pub mod logging;
pub mod realtime;
pub mod runs_root;
pub mod service;
pub mod spec;
pub mod stage;
pub mod sys;
pub mod timing;
pub mod wait;
