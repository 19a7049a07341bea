//! A stage's checkpoint: its whole state after one frame, for a warm restart.
//!
//! Controller, FDD and allocator write a [`Checkpoint`] every frame, before they publish the
//! frame's output, into one of two slots (`frame % 2`) of their run's checkpoint store (an
//! iceoryx2 blackboard the supervisor keeps, so it outlives the stage). A restarted stage takes
//! the slot of the frame just before the first one it receives (its state before that frame: in
//! lockstep the run then continues bit for bit as without the restart), or the newest older one
//! in real time, checks it ([`Checkpoint::check`]) and loads it ([`Checkpointed::load`]); a
//! checkpoint that fails a check is refused and the stage starts cold.
//!
//! The state travels as `f64` words ([`StateWriter`], [`StateReader`]): integers split in
//! exact 32-bit halves, so that "every word finite" is the whole finiteness check and the
//! round trip is bit for bit.

#[cfg(feature = "zero-copy")]
use iceoryx2::prelude::ZeroCopySend;

use super::codes::Stage;

/// Words a checkpoint can hold (2 KiB of state).
pub const CHECKPOINT_WORDS: usize = 256;

/// The layout version of the state words; a checkpoint of another version is refused.
pub const CHECKPOINT_VERSION: u32 = 1;

/// One stage's state after frame `frame`.
#[derive(Debug, Clone, Copy, PartialEq)]
#[cfg_attr(
    feature = "zero-copy",
    derive(ZeroCopySend),
    type_name("octoftc::Checkpoint/v1")
)]
#[repr(C)]
pub struct Checkpoint {
    /// [`Stage`] as u32.
    pub stage: u32,
    /// [`CHECKPOINT_VERSION`] of the writer.
    pub version: u32,
    /// The run it belongs to ([`run_tag`] of the run id).
    pub run_tag: u64,
    /// The last frame whose step the state includes.
    pub frame: u64,
    /// Words used.
    pub len: u32,
    /// 1 when written (an empty slot is all zeros).
    pub written: u32,
    /// The state.
    pub words: [f64; CHECKPOINT_WORDS],
}

impl Default for Checkpoint {
    fn default() -> Self {
        Self {
            stage: 0,
            version: 0,
            run_tag: 0,
            frame: 0,
            len: 0,
            written: 0,
            words: [0.0; CHECKPOINT_WORDS],
        }
    }
}

/// Why a checkpoint is refused (the stage then starts cold).
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum CheckpointError {
    /// The slot was never written.
    #[error("no checkpoint")]
    Empty,
    /// Written by another stage.
    #[error("written by stage {found}, not {expected}")]
    Stage { expected: Stage, found: u32 },
    /// Another layout version.
    #[error("layout version {found}, this build reads {CHECKPOINT_VERSION}")]
    Version { found: u32 },
    /// Of another run.
    #[error("of another run")]
    Run,
    /// Not of a frame before the first one the stage will handle.
    #[error("of frame {frame}, not before frame {first}")]
    Frame { frame: u64, first: u64 },
    /// A length beyond [`CHECKPOINT_WORDS`], or words missing or left over when loading.
    #[error("{0}")]
    Length(&'static str),
    /// A word is NaN or infinite.
    #[error("word {word} is not finite")]
    NonFinite { word: usize },
    /// A value out of its range (a mode, a motor index, a count).
    #[error("{0} out of range")]
    Range(&'static str),
}

/// The tag of run `run_id` in its checkpoints (FNV-1a 64 of the id; never 0).
pub fn run_tag(run_id: &str) -> u64 {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in run_id.bytes() {
        h ^= u64::from(b);
        h = h.wrapping_mul(0x0000_0100_0000_01b3);
    }
    h.max(1)
}

impl Checkpoint {
    /// Checks that this checkpoint can be loaded by `stage` of the run tagged `run_tag` whose
    /// first frame to handle is `first`: written, same stage, version and run, of an earlier
    /// frame, a valid length and every word used finite.
    pub fn check(&self, stage: Stage, run_tag: u64, first: u64) -> Result<(), CheckpointError> {
        if self.written != 1 {
            return Err(CheckpointError::Empty);
        }
        if self.stage != stage as u32 {
            return Err(CheckpointError::Stage {
                expected: stage,
                found: self.stage,
            });
        }
        if self.version != CHECKPOINT_VERSION {
            return Err(CheckpointError::Version {
                found: self.version,
            });
        }
        if self.run_tag != run_tag {
            return Err(CheckpointError::Run);
        }
        if self.frame >= first {
            return Err(CheckpointError::Frame {
                frame: self.frame,
                first,
            });
        }
        let len = self.len as usize;
        if len > CHECKPOINT_WORDS {
            return Err(CheckpointError::Length("a length beyond the checkpoint"));
        }
        if let Some(word) = self.words[..len].iter().position(|w| !w.is_finite()) {
            return Err(CheckpointError::NonFinite { word });
        }
        Ok(())
    }

    /// The words in use.
    pub fn state(&self) -> &[f64] {
        &self.words[..(self.len as usize).min(CHECKPOINT_WORDS)]
    }
}

/// Of the slots a restarted stage inherited, the checkpoint to restart from before handling
/// frame `first`: the newest that passes [`Checkpoint::check`] — the one of frame `first − 1`
/// when it is there (an exact continuation); `Err` with the newest written slot's refusal
/// when none passes.
pub fn choose(
    slots: &[Checkpoint],
    stage: Stage,
    run_tag: u64,
    first: u64,
) -> Result<&Checkpoint, CheckpointError> {
    let mut best: Option<&Checkpoint> = None;
    let mut refusal = CheckpointError::Empty;
    let mut refusal_frame = None;
    for slot in slots {
        match slot.check(stage, run_tag, first) {
            Ok(()) => {
                if best.is_none_or(|b| slot.frame > b.frame) {
                    best = Some(slot);
                }
            }
            Err(e) => {
                // Report the refusal of the most recent written slot.
                if e != CheckpointError::Empty && refusal_frame.is_none_or(|f| slot.frame > f) {
                    refusal = e;
                    refusal_frame = Some(slot.frame);
                }
            }
        }
    }
    best.ok_or(refusal)
}

/// A state that can be saved to and loaded from a checkpoint.
pub trait Checkpointed {
    /// Writes the whole mutable state.
    fn save(&self, w: &mut StateWriter<'_>);
    /// Replaces the state by one [`Checkpointed::save`] wrote; on `Err` the state may be
    /// partly replaced (the caller starts from a fresh value instead).
    fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError>;
}

/// Writes state words into a checkpoint; words beyond [`CHECKPOINT_WORDS`] set an overflow
/// flag ([`StateWriter::overflowed`]) instead of panicking.
#[derive(Debug)]
pub struct StateWriter<'a> {
    words: &'a mut [f64; CHECKPOINT_WORDS],
    len: usize,
    overflowed: bool,
}

impl<'a> StateWriter<'a> {
    /// A writer from the first word of `words`.
    pub fn new(words: &'a mut [f64; CHECKPOINT_WORDS]) -> Self {
        Self {
            words,
            len: 0,
            overflowed: false,
        }
    }

    /// Words written.
    pub fn len(&self) -> usize {
        self.len
    }

    /// True when nothing was written.
    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    /// True when the state did not fit (a bug: [`CHECKPOINT_WORDS`] is too small).
    pub fn overflowed(&self) -> bool {
        self.overflowed
    }

    /// One word.
    pub fn f64(&mut self, v: f64) {
        match self.words.get_mut(self.len) {
            Some(w) => {
                *w = v;
                self.len += 1;
            }
            None => self.overflowed = true,
        }
    }

    /// Several words.
    pub fn f64s(&mut self, v: &[f64]) {
        for &x in v {
            self.f64(x);
        }
    }

    /// An integer, as two exact 32-bit halves.
    pub fn u64(&mut self, v: u64) {
        self.f64((v >> 32) as f64);
        self.f64((v & 0xffff_ffff) as f64);
    }

    /// A flag.
    pub fn bool(&mut self, v: bool) {
        self.f64(if v { 1.0 } else { 0.0 });
    }
}

/// Reads state words in the order a [`StateWriter`] wrote them.
#[derive(Debug)]
pub struct StateReader<'a> {
    words: &'a [f64],
    next: usize,
}

impl<'a> StateReader<'a> {
    /// A reader of `words`.
    pub fn new(words: &'a [f64]) -> Self {
        Self { words, next: 0 }
    }

    /// One word.
    pub fn f64(&mut self) -> Result<f64, CheckpointError> {
        let w = self
            .words
            .get(self.next)
            .copied()
            .ok_or(CheckpointError::Length("the state ends early"))?;
        self.next += 1;
        Ok(w)
    }

    /// `N` words.
    pub fn f64s<const N: usize>(&mut self) -> Result<[f64; N], CheckpointError> {
        let mut out = [0.0; N];
        for o in &mut out {
            *o = self.f64()?;
        }
        Ok(out)
    }

    /// An integer written by [`StateWriter::u64`].
    pub fn u64(&mut self) -> Result<u64, CheckpointError> {
        let half = |w: f64| {
            (w >= 0.0 && w <= f64::from(u32::MAX) && w.fract() == 0.0)
                .then_some(w as u64)
                .ok_or(CheckpointError::Range("an integer"))
        };
        let hi = half(self.f64()?)?;
        let lo = half(self.f64()?)?;
        Ok((hi << 32) | lo)
    }

    /// An integer below `bound`, named `what` in the error.
    pub fn index(&mut self, bound: u64, what: &'static str) -> Result<u64, CheckpointError> {
        let v = self.u64()?;
        (v < bound).then_some(v).ok_or(CheckpointError::Range(what))
    }

    /// A flag written by [`StateWriter::bool`].
    pub fn bool(&mut self) -> Result<bool, CheckpointError> {
        match self.f64()? {
            0.0 => Ok(false),
            1.0 => Ok(true),
            _ => Err(CheckpointError::Range("a flag")),
        }
    }

    /// `Ok` when every word was read.
    pub fn finish(&self) -> Result<(), CheckpointError> {
        if self.next == self.words.len() {
            Ok(())
        } else {
            Err(CheckpointError::Length("words left over"))
        }
    }
}

/// Saves `state` as the checkpoint of `stage` after `frame`; `None` when it did not fit.
pub fn save(
    state: &impl Checkpointed,
    stage: Stage,
    run_tag: u64,
    frame: u64,
    out: &mut Checkpoint,
) -> Option<()> {
    let mut w = StateWriter::new(&mut out.words);
    state.save(&mut w);
    if w.overflowed() {
        return None;
    }
    out.len = w.len() as u32;
    out.stage = stage as u32;
    out.version = CHECKPOINT_VERSION;
    out.run_tag = run_tag;
    out.frame = frame;
    out.written = 1;
    Some(())
}

/// Loads `checkpoint` (already [checked](Checkpoint::check)) into `state`, every word used.
pub fn load(state: &mut impl Checkpointed, checkpoint: &Checkpoint) -> Result<(), CheckpointError> {
    let mut r = StateReader::new(checkpoint.state());
    state.load(&mut r)?;
    r.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Debug, Default, PartialEq, Clone)]
    struct Toy {
        x: [f64; 3],
        frame: Option<u64>,
        on: bool,
    }

    impl Checkpointed for Toy {
        fn save(&self, w: &mut StateWriter<'_>) {
            w.f64s(&self.x);
            w.bool(self.frame.is_some());
            w.u64(self.frame.unwrap_or(0));
            w.bool(self.on);
        }
        fn load(&mut self, r: &mut StateReader<'_>) -> Result<(), CheckpointError> {
            self.x = r.f64s()?;
            let some = r.bool()?;
            let f = r.u64()?;
            self.frame = some.then_some(f);
            self.on = r.bool()?;
            Ok(())
        }
    }

    fn saved(t: &Toy, frame: u64) -> Checkpoint {
        let mut c = Checkpoint::default();
        save(t, Stage::Fdd, run_tag("r"), frame, &mut c).unwrap();
        c
    }

    /// Proves the round trip is bit for bit, integers included (u64::MAX, 2^53 + 1).
    #[test]
    fn a_state_comes_back_bit_for_bit() {
        for frame in [Some(u64::MAX), Some((1 << 53) + 1), None] {
            let t = Toy {
                x: [0.1, -3e-300, f64::MIN_POSITIVE / 2.0],
                frame,
                on: true,
            };
            let c = saved(&t, 7);
            c.check(Stage::Fdd, run_tag("r"), 8).unwrap();
            let mut back = Toy::default();
            load(&mut back, &c).unwrap();
            assert_eq!(back, t);
            assert_eq!(back.x.map(f64::to_bits), t.x.map(f64::to_bits));
        }
    }

    #[test]
    fn every_check_refuses_what_it_names() {
        let t = Toy::default();
        let tag = run_tag("r");
        let good = saved(&t, 7);
        assert_eq!(
            Checkpoint::default().check(Stage::Fdd, tag, 8),
            Err(CheckpointError::Empty)
        );
        assert!(matches!(
            good.check(Stage::Controller, tag, 8),
            Err(CheckpointError::Stage { .. })
        ));
        assert_eq!(
            good.check(Stage::Fdd, run_tag("other"), 8),
            Err(CheckpointError::Run)
        );
        assert_eq!(
            good.check(Stage::Fdd, tag, 7),
            Err(CheckpointError::Frame { frame: 7, first: 7 })
        );
        let mut c = good;
        c.version = 99;
        assert_eq!(
            c.check(Stage::Fdd, tag, 8),
            Err(CheckpointError::Version { found: 99 })
        );
        let mut c = good;
        c.words[1] = f64::NAN;
        assert_eq!(
            c.check(Stage::Fdd, tag, 8),
            Err(CheckpointError::NonFinite { word: 1 })
        );
        let mut c = good;
        c.len = CHECKPOINT_WORDS as u32 + 1;
        assert!(matches!(
            c.check(Stage::Fdd, tag, 8),
            Err(CheckpointError::Length(_))
        ));
        // Structure: a flag that is not 0/1, a length that leaves words over.
        let mut c = good;
        c.words[3] = 0.5;
        assert_eq!(
            load(&mut Toy::default(), &c),
            Err(CheckpointError::Range("a flag"))
        );
        let mut c = good;
        c.len += 1;
        assert!(matches!(
            load(&mut Toy::default(), &c),
            Err(CheckpointError::Length(_))
        ));
    }

    /// Proves the choice: the slot of the frame before the first one (exact), else the newest
    /// valid one, else the newest slot's refusal.
    #[test]
    fn the_restart_takes_the_frame_before_its_first_else_the_newest_valid() {
        let t = Toy::default();
        let tag = run_tag("r");
        let slots = [saved(&t, 10), saved(&t, 9)];
        assert_eq!(choose(&slots, Stage::Fdd, tag, 10).unwrap().frame, 9);
        assert_eq!(choose(&slots, Stage::Fdd, tag, 11).unwrap().frame, 10);
        assert_eq!(choose(&slots, Stage::Fdd, tag, 500).unwrap().frame, 10);
        let mut bad = slots;
        bad[0].words[0] = f64::INFINITY;
        assert_eq!(choose(&bad, Stage::Fdd, tag, 11).unwrap().frame, 9);
        bad[1].version = 0;
        assert_eq!(
            choose(&bad, Stage::Fdd, tag, 11),
            Err(CheckpointError::NonFinite { word: 0 })
        );
        let empty = [Checkpoint::default(); 4];
        assert_eq!(
            choose(&empty, Stage::Fdd, tag, 0),
            Err(CheckpointError::Empty)
        );
    }
}
