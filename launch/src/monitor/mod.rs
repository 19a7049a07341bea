//! `octo monitor`: attach read-only to a live run and show every stage's health and the
//! vehicle's state.
//!
//! The monitor is one more iceoryx2 node in the run's namespace: it subscribes to the status,
//! telemetry, event and frame topics (every topic drops the oldest sample of a full queue, so
//! a slow or stopped monitor never holds a stage back) and publishes nothing.
//!
//! # Layout
//! - [`state`]: the reducer — the app state ([`MonitorState`], pure, fed sample by sample).
//! - [`snapshot`]: what it shows ([`Snapshot`]) and every label of a wire code, in one place.
//! - [`text`]: a snapshot as text or one JSON line.
//! - [`tui`]: the ratatui screen, a pure function of a snapshot (tested on a test backend).
//! - [`attach`]: the subscriptions ([`attach::Source`]) and the output loops.
//! - [`foxglove`]: the live Foxglove WebSocket view (`--foxglove`).

pub mod attach;
pub mod foxglove;
pub mod snapshot;
pub mod state;
pub mod text;
pub mod tui;

pub use snapshot::{EventClass, EventView, Snapshot, StageState, StageView, VehicleView};
pub use state::MonitorState;
pub use text::{render_json, render_text};
