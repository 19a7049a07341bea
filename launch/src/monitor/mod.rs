//! `octo monitor`: attach read-only to a live run and show every stage's health and the
//! vehicle's state.
//!
//! The monitor is one more iceoryx2 node in the run's namespace: it subscribes to the status,
//! telemetry, event and frame topics (every topic drops the oldest sample of a full queue, so
//! a slow or stopped monitor never holds a stage back) and publishes nothing.
//!
//! - [`state`]: the app state ([`MonitorState`], pure, fed sample by sample) and what it shows
//!   ([`Snapshot`], JSON or text).
//! - [`tui`]: the ratatui screen, a pure function of a snapshot (tested on a test backend).
//! - [`attach`]: the subscriptions ([`attach::Source`]) and the output loops.

pub mod attach;
pub mod state;
pub mod tui;

pub use state::{EventView, MonitorState, Snapshot, StageView, VehicleView, render_text};
