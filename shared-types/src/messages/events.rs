//! What happens to a run besides its frames: [`Injection`] requests and [`Event`]s for
//! monitors.

#[cfg(feature = "zero-copy")]
use iceoryx2::prelude::ZeroCopySend;

use super::codes::{EventKind, IncidentAction, InjectionKind, Stage, UnknownCode};

/// [`Injection::at_frame`] for "at the next frame boundary".
pub const INJECT_NOW: u64 = u64::MAX;

/// An actuator fault injected into a running run; the plant applies it at a frame boundary.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Injection/v1")
)]
#[repr(C)]
pub struct Injection {
    /// Distinguishes requests.
    pub seq: u64,
    /// Motor 1..=8.
    pub motor: u32,
    /// `INJECT_LOSS`, `INJECT_NOISE` or `INJECT_CLEAR`.
    pub kind: u32,
    /// Loss fraction or noise σ, rad/s.
    pub value: f64,
    /// First frame at which it applies, or [`INJECT_NOW`].
    pub at_frame: u64,
}

/// Bytes of [`Event::text`].
pub const EVENT_TEXT_BYTES: usize = 96;

/// Something that happened to a run, for monitors. Not part of the frame chain: published when
/// it happens, with a short history for late subscribers.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Event/v1")
)]
#[repr(C)]
pub struct Event {
    /// Increases with every event of one publisher.
    pub seq: u64,
    /// `EVENT_*`.
    pub kind: u32,
    /// The [`Stage`] concerned, as u32.
    pub stage: u32,
    /// The plant's frame when it happened.
    pub frame: u64,
    /// Motor 1..=8 (injections), 0 otherwise.
    pub motor: u32,
    /// `INJECT_*` (injections) or `ACTION_*` (incidents).
    pub code: u32,
    /// Loss fraction or noise σ (rad/s) of an injection.
    pub value: f64,
    /// Process id concerned: the failed process (incidents), the new one (restarts).
    pub pid: u32,
    /// Restarts of the service so far (restarts).
    pub count: u32,
    /// Readable detail, UTF-8, zero-padded (see [`Event::text`]).
    pub text_bytes: [u8; EVENT_TEXT_BYTES],
}

impl Default for Event {
    fn default() -> Self {
        Self {
            seq: 0,
            kind: 0,
            stage: 0,
            frame: 0,
            motor: 0,
            code: 0,
            value: 0.0,
            pid: 0,
            count: 0,
            text_bytes: [0; EVENT_TEXT_BYTES],
        }
    }
}

impl Event {
    /// Sets the detail text, cut at a character boundary to fit [`EVENT_TEXT_BYTES`].
    pub fn with_text(mut self, text: &str) -> Self {
        let mut end = text.len().min(EVENT_TEXT_BYTES);
        while !text.is_char_boundary(end) {
            end -= 1;
        }
        self.text_bytes = [0; EVENT_TEXT_BYTES];
        self.text_bytes[..end].copy_from_slice(&text.as_bytes()[..end]);
        self
    }

    /// The detail text (up to the first zero byte; invalid UTF-8 is cut off).
    pub fn text(&self) -> &str {
        let len = self
            .text_bytes
            .iter()
            .position(|b| *b == 0)
            .unwrap_or(EVENT_TEXT_BYTES);
        match std::str::from_utf8(&self.text_bytes[..len]) {
            Ok(s) => s,
            Err(e) => std::str::from_utf8(&self.text_bytes[..e.valid_up_to()]).unwrap_or(""),
        }
    }
}

/// Why an injection request is refused (by `octo inject` before it sends it, and by the plant
/// when it receives it: one check).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
pub enum InjectionError {
    /// The kind is no [`InjectionKind`].
    #[error(transparent)]
    Kind(#[from] UnknownCode),
    /// The motor is not 1..=8.
    #[error("motor {0} does not exist (motors are 1..=8)")]
    Motor(u32),
    /// A loss outside 0..=1.
    #[error("a loss must be within 0..=1, not {0}")]
    Loss(f64),
    /// A noise σ that is negative or not finite.
    #[error("a noise σ must be finite and at least 0 rad/s, not {0}")]
    Noise(f64),
    /// A frame at or beyond the end of the run (and not [`INJECT_NOW`]).
    #[error("frame {0} is beyond the run")]
    Frame(u64),
}

impl Injection {
    /// A checked request: motor 1..=8, a loss within 0..=1, a finite σ ≥ 0.
    pub fn new(
        seq: u64,
        motor: u32,
        kind: InjectionKind,
        value: f64,
        at_frame: u64,
    ) -> Result<Self, InjectionError> {
        let i = Self {
            seq,
            motor,
            kind: kind.code(),
            value,
            at_frame,
        };
        i.check()?;
        Ok(i)
    }

    /// The kind, or the unknown code.
    pub fn kind(&self) -> Result<InjectionKind, UnknownCode> {
        InjectionKind::try_from(self.kind)
    }

    /// The motor's index 0..8 (motor 1 is index 0), or the refusal.
    pub fn motor_index(&self) -> Result<usize, InjectionError> {
        match self.motor {
            m @ 1..=8 => Ok(m as usize - 1),
            m => Err(InjectionError::Motor(m)),
        }
    }

    /// Checks the request: known kind, existing motor, a value in range for the kind.
    pub fn check(&self) -> Result<InjectionKind, InjectionError> {
        let kind = self.kind()?;
        self.motor_index()?;
        match kind {
            InjectionKind::Loss if !(0.0..=1.0).contains(&self.value) => {
                Err(InjectionError::Loss(self.value))
            }
            InjectionKind::Noise if !(self.value.is_finite() && self.value >= 0.0) => {
                Err(InjectionError::Noise(self.value))
            }
            _ => Ok(kind),
        }
    }

    /// [`Injection::check`], and the frame one of a run of `frames` frames (or [`INJECT_NOW`]):
    /// what the plant checks on receipt.
    pub fn check_for_run(&self, frames: u64) -> Result<InjectionKind, InjectionError> {
        let kind = self.check()?;
        if self.at_frame != INJECT_NOW && self.at_frame >= frames {
            return Err(InjectionError::Frame(self.at_frame));
        }
        Ok(kind)
    }
}

impl Event {
    /// The kind, or the unknown code.
    pub fn kind(&self) -> Result<EventKind, UnknownCode> {
        EventKind::try_from(self.kind)
    }

    /// The stage concerned, or the unknown code.
    pub fn stage(&self) -> Result<Stage, UnknownCode> {
        Stage::try_from(self.stage)
    }

    /// The action of an incident, or the unknown code.
    pub fn action(&self) -> Result<IncidentAction, UnknownCode> {
        IncidentAction::try_from(self.code)
    }

    /// The fault kind of an injection or a scenario fault, or the unknown code.
    pub fn injection_kind(&self) -> Result<InjectionKind, UnknownCode> {
        InjectionKind::try_from(self.code)
    }
}
