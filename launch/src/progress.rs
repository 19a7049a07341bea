//! The live progress line of `octo sim` and `octo run` on a terminal: time flown against the
//! duration, frames per second, tracking error, the motors declared failed, deadline misses
//! and restarts so far.
//!
//! [`Figures`] and [`message`] are pure (what the line says); [`Progress`] is the thin wrapper
//! that draws it with indicatif on stderr — at most every [`REDRAW_PERIOD`], and not at all
//! when stderr is not a terminal or with `--quiet`. The full record of a run stays where it
//! always is (the summary, `logs/`, `deadline-misses.csv`).

use std::io::IsTerminal as _;
use std::time::{Duration, Instant};

use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};

/// How often the line is redrawn at most.
pub const REDRAW_PERIOD: Duration = Duration::from_millis(100);

/// What the line shows at one moment.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Figures {
    /// Simulation time flown, s.
    pub t_s: f64,
    /// The run's duration, s.
    pub duration_s: f64,
    /// Frames per second of wall time, over the last redraws.
    pub frames_per_s: f64,
    /// Distance of the (measured) position from the reference, m.
    pub error_m: f64,
    /// Motors the FDD has declared failed (bit i: motor i + 1).
    pub declared_mask: u8,
    /// Deadline misses so far (real time; 0 in lockstep and in-process).
    pub misses: u64,
    /// Restarts of stages by the supervisor so far.
    pub restarts: u32,
}

/// The motors of `mask` (bit i: motor i + 1), e.g. `1,5`, or `none`.
pub fn declared_motors(mask: u8) -> String {
    let motors: Vec<String> = (0..8)
        .filter(|i| mask & (1 << i) != 0)
        .map(|i| (i + 1).to_string())
        .collect();
    if motors.is_empty() {
        "none".to_string()
    } else {
        motors.join(",")
    }
}

/// A frame rate, readable: `950 frames/s`, `47.3 k frames/s`, `1.08 M frames/s`.
pub fn rate(frames_per_s: f64) -> String {
    if frames_per_s >= 1e6 {
        format!("{:.2} M frames/s", frames_per_s / 1e6)
    } else if frames_per_s >= 1e4 {
        format!("{:.1} k frames/s", frames_per_s / 1e3)
    } else {
        format!("{frames_per_s:.0} frames/s")
    }
}

/// The line: `t 12.3 / 400.0 s · 47.3 k frames/s · error 1.2 mm · declared 1,5 · misses 3 ·
/// restarts 1`.
pub fn message(f: &Figures) -> String {
    format!(
        "t {:.1} / {:.1} s · {} · error {:.1} mm · declared {} · misses {} · restarts {}",
        f.t_s,
        f.duration_s,
        rate(f.frames_per_s),
        f.error_m * 1000.0,
        declared_motors(f.declared_mask),
        f.misses,
        f.restarts
    )
}

/// True when the line should be drawn: stderr is a terminal and `--quiet` was not given.
pub fn wanted(quiet: bool) -> bool {
    !quiet && std::io::stderr().is_terminal()
}

/// The progress bar of a run of `frames` frames.
pub struct Progress {
    bar: ProgressBar,
    shown: bool,
    last_draw: Option<(Instant, u64)>,
    frames_per_s: f64,
}

impl Progress {
    /// A line for a run of `frames` frames, drawn on stderr when `shown`.
    pub fn new(frames: u64, shown: bool) -> Self {
        let bar = if shown {
            let bar = ProgressBar::with_draw_target(Some(frames), ProgressDrawTarget::stderr());
            if let Ok(style) = ProgressStyle::with_template("{bar:20} {percent:>3}% {msg}") {
                bar.set_style(style);
            }
            bar
        } else {
            ProgressBar::hidden()
        };
        Self {
            bar,
            shown,
            last_draw: None,
            frames_per_s: 0.0,
        }
    }

    /// True when drawn at all (callers skip gathering figures otherwise).
    pub fn shown(&self) -> bool {
        self.shown
    }

    /// True when a redraw is due (the last one was [`REDRAW_PERIOD`] ago or never).
    pub fn due(&self) -> bool {
        self.shown
            && self
                .last_draw
                .is_none_or(|(at, _)| at.elapsed() >= REDRAW_PERIOD)
    }

    /// Draws frame `frame` with `figures` (their `frames_per_s` is measured here).
    pub fn draw(&mut self, frame: u64, mut figures: Figures) {
        if !self.shown {
            return;
        }
        let now = Instant::now();
        if let Some((at, last)) = self.last_draw {
            let dt_s = now.duration_since(at).as_secs_f64();
            if dt_s > 0.0 {
                self.frames_per_s = frame.saturating_sub(last) as f64 / dt_s;
            }
        }
        self.last_draw = Some((now, frame));
        figures.frames_per_s = self.frames_per_s;
        self.bar.set_position(frame);
        self.bar.set_message(message(&figures));
    }

    /// Removes the line (the summary follows on stdout).
    pub fn finish(&self) {
        self.bar.finish_and_clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves what the line says, unit by unit.
    #[test]
    fn the_line_names_time_rate_error_motors_misses_and_restarts() {
        let f = Figures {
            t_s: 12.34,
            duration_s: 400.0,
            frames_per_s: 47_312.0,
            error_m: 0.00123,
            declared_mask: 0b0001_0001,
            misses: 3,
            restarts: 1,
        };
        assert_eq!(
            message(&f),
            "t 12.3 / 400.0 s · 47.3 k frames/s · error 1.2 mm · declared 1,5 · misses 3 · restarts 1"
        );
        assert_eq!(declared_motors(0), "none");
        assert_eq!(declared_motors(0xff), "1,2,3,4,5,6,7,8");
        assert_eq!(rate(950.0), "950 frames/s");
        assert_eq!(rate(1_080_000.0), "1.08 M frames/s");
    }

    /// Proves a hidden line is never due and draws nothing.
    #[test]
    fn a_hidden_line_is_never_due() {
        let mut p = Progress::new(100, false);
        assert!(!p.shown());
        assert!(!p.due());
        p.draw(50, Figures::default());
        assert!(!p.due());
        p.finish();
    }
}
