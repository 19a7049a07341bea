//! The per-frame tracking errors the fault reports are computed from, in memory or — for long
//! runs, [`ErrorSeries::spill_to`] — spilled to a scratch file in blocks, so that memory stays
//! bounded however long the flight is (8 bytes a frame is 29 MB an hour at 1 kHz).
//!
//! Either way the values read back are the ones pushed, bit for bit, in order: the reports do
//! not depend on where the errors were kept.

use std::fs::File;
use std::io::Write as _;
use std::os::unix::fs::FileExt as _;

/// Errors kept in memory between two writes to the scratch file (64 kB).
const BLOCK: usize = 8192;

/// The tracking error of every frame recorded so far.
#[derive(Debug)]
pub(crate) struct ErrorSeries {
    /// The errors after the spilled ones (all of them without a scratch file).
    tail: Vec<f64>,
    /// The scratch file holding the first `spilled` errors (native-endian f64), if any.
    spill: Option<File>,
    spilled: u64,
    /// False once a write to the scratch file failed: the rest stays in memory.
    spilling: bool,
}

/// A clone holds every error in memory (the scratch file is not shared).
impl Clone for ErrorSeries {
    fn clone(&self) -> Self {
        let mut tail = Vec::with_capacity(self.len() as usize);
        self.for_each(0, self.len(), |_, e| tail.push(e));
        Self {
            tail,
            spill: None,
            spilled: 0,
            spilling: false,
        }
    }
}

impl ErrorSeries {
    /// In memory, with room for `frames` errors.
    pub(crate) fn with_capacity(frames: usize) -> Self {
        Self {
            tail: Vec::with_capacity(frames),
            spill: None,
            spilled: 0,
            spilling: false,
        }
    }

    /// From now on (and for what is held already) the errors go to `file`, a scratch file
    /// opened for reading and writing (e.g. created and unlinked at once), in blocks of
    /// [`BLOCK`]; only the last block stays in memory.
    pub(crate) fn spill_to(&mut self, file: File) {
        self.spill = Some(file);
        self.spilling = true;
        self.tail = Vec::with_capacity(BLOCK);
    }

    /// Number of errors recorded.
    pub(crate) fn len(&self) -> u64 {
        self.spilled + self.tail.len() as u64
    }

    /// The latest error.
    pub(crate) fn last(&self) -> Option<f64> {
        self.tail.last().copied().or_else(|| {
            (self.spilled > 0)
                .then(|| self.read(self.spilled - 1, self.spilled))
                .and_then(|v| v.first().copied())
        })
    }

    /// Appends the error of the next frame.
    pub(crate) fn push(&mut self, e: f64) {
        self.tail.push(e);
        if self.spilling && self.tail.len() >= BLOCK {
            self.flush_block();
        }
    }

    fn flush_block(&mut self) {
        let Some(file) = self.spill.as_mut() else {
            return;
        };
        let bytes: Vec<u8> = self.tail.iter().flat_map(|e| e.to_ne_bytes()).collect();
        match file.write_all(&bytes) {
            Ok(()) => {
                self.spilled += self.tail.len() as u64;
                self.tail.clear();
            }
            Err(e) => {
                // Whatever part of the block was written is overwritten by nothing: reads
                // stop at `spilled`. The rest of the run keeps its errors in memory.
                eprintln!("cannot spill the tracking errors to disk ({e}); keeping them in memory");
                self.spilling = false;
            }
        }
    }

    /// The errors of frames `from..to` (clamped to what was recorded) read from the scratch
    /// file; only for the spilled part.
    fn read(&self, from: u64, to: u64) -> Vec<f64> {
        let Some(file) = self.spill.as_ref() else {
            return Vec::new();
        };
        let to = to.min(self.spilled);
        if from >= to {
            return Vec::new();
        }
        let mut bytes = vec![0u8; ((to - from) * 8) as usize];
        if let Err(e) = file.read_exact_at(&mut bytes, from * 8) {
            eprintln!("cannot read the spilled tracking errors back ({e})");
            return Vec::new();
        }
        bytes
            .chunks_exact(8)
            .map(|c| f64::from_ne_bytes([c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7]]))
            .collect()
    }

    /// Calls `f(index, error)` for every recorded frame of `from..to`, in order.
    pub(crate) fn for_each(&self, from: u64, to: u64, mut f: impl FnMut(u64, f64)) {
        let to = to.min(self.len());
        let mut k = from;
        // The spilled part, a block at a time.
        while k < to.min(self.spilled) {
            let end = (k + BLOCK as u64).min(to.min(self.spilled));
            for (i, e) in self.read(k, end).into_iter().enumerate() {
                f(k + i as u64, e);
            }
            k = end;
        }
        while k < to {
            f(k, self.tail[(k - self.spilled) as usize]);
            k += 1;
        }
    }

    /// The largest error of frames `from..to` folded from 0 (as `iter().fold(0.0, f64::max)`).
    pub(crate) fn max(&self, from: u64, to: u64) -> f64 {
        let mut m = 0.0;
        self.for_each(from, to, |_, e| m = f64::max(m, e));
        m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scratch() -> File {
        let path = std::env::temp_dir().join(format!("octo-errors-test-{}", std::process::id()));
        let f = File::options()
            .read(true)
            .write(true)
            .create(true)
            .truncate(true)
            .open(&path)
            .expect("scratch file");
        std::fs::remove_file(&path).expect("unlinked");
        f
    }

    /// Proves a spilled series reads back the values pushed, over block boundaries, like the
    /// series kept in memory.
    #[test]
    fn a_spilled_series_reads_back_what_was_pushed() {
        let n = 3 * BLOCK as u64 + 17;
        let value = |k: u64| (k as f64 * 0.37).sin().abs() + k as f64 * 1e-9;
        let mut mem = ErrorSeries::with_capacity(n as usize);
        let mut disk = ErrorSeries::with_capacity(0);
        disk.spill_to(scratch());
        for k in 0..n {
            mem.push(value(k));
            disk.push(value(k));
        }
        assert_eq!(disk.len(), n);
        assert!(disk.tail.len() < BLOCK, "only the last block is in memory");
        assert_eq!(disk.last(), mem.last());
        for (from, to) in [
            (0, n),
            (5, BLOCK as u64 + 3),
            (BLOCK as u64, 2 * BLOCK as u64),
            (n - 3, n + 10),
            (7, 7),
        ] {
            let mut a = Vec::new();
            let mut b = Vec::new();
            mem.for_each(from, to, |k, e| a.push((k, e.to_bits())));
            disk.for_each(from, to, |k, e| b.push((k, e.to_bits())));
            assert_eq!(a, b, "{from}..{to}");
            assert_eq!(mem.max(from, to).to_bits(), disk.max(from, to).to_bits());
        }
        let mut last_block = ErrorSeries::with_capacity(0);
        last_block.spill_to(scratch());
        for k in 0..BLOCK as u64 {
            last_block.push(value(k));
        }
        assert_eq!(last_block.last(), Some(value(BLOCK as u64 - 1)));
    }
}
