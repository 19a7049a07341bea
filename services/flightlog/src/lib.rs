//! `octo-flightlog`: the flight log of a run, `flight.mcap` — every frame of every stream in an
//! MCAP file (protobuf messages, zstd-compressed chunks) that Foxglove and PlotJuggler open, with
//! a 3-D scene of the vehicle, and read back, bit for bit, by `octo replay`.
//!
//! May depend on: `octo-model`, `shared-types` (whose frame samples derive the log's protobuf
//! encoding with its `log` feature), Foxglove's SDK (schemas, encoding), `mcap` (file format),
//! `prost-reflect` (decoding for replay). No transport, no stage crate.
//!
//! # Layout
//! - [`record`]: what a run hands the log each frame ([`FrameRecord`]) and once
//!   ([`RunInfo`], [`Closing`]); [`LogLevel`], the `--log` choice.
//! - [`messages`]: the log-only messages (reference, rotors, timing, events) and the channel
//!   table ([`messages::CHANNELS`]): one topic per stream, named once.
//! - [`scene`]: the 3-D view — the world → body transform and the scene (rotors, failed ones
//!   red; the reference path).
//! - [`writer`]: [`writer::McapLog`], the MCAP writer; [`writer::LogThread`], the same on a
//!   thread of its own so a run's loop only copies a record into a queue.
//! - [`reader`]: opens a log, checks it (truncated, foreign, other build or message version:
//!   [`reader::ReadError`]), and decodes the stages' inputs and outputs per frame.

pub mod messages;
pub mod reader;
pub mod record;
pub mod scene;
pub mod writer;

pub use record::{Closing, FrameRecord, LogItem, LogLevel, RunInfo};

/// The build that writes and reads logs: the package version and the git commit it was built
/// from. A log written by another build is refused by `octo replay` (its stages may differ).
pub fn build_id() -> String {
    format!(
        "{}+{}",
        env!("CARGO_PKG_VERSION"),
        env!("OCTO_BUILD_COMMIT")
    )
}

/// Version of the log's layout (channels and metadata keys); bumped when they change.
pub const LOG_FORMAT_VERSION: &str = "1";
