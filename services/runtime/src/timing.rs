//! Per-loop timing in HDR histograms (allocated once, recording never allocates) and the
//! telemetry they produce.

use hdrhistogram::Histogram;
use shared_types::messages::{Percentiles, Stage, Telemetry};

/// Largest value a histogram holds, ns (10 s; larger values are clamped).
const MAX_NS: u64 = 10_000_000_000;

/// One histogram of durations in ns.
#[derive(Debug, Clone)]
pub struct DurationHistogram(Histogram<u64>);

impl Default for DurationHistogram {
    fn default() -> Self {
        // 3 significant digits from 1 ns to 10 s: fixed size, no resizing when recording.
        let h = Histogram::new_with_bounds(1, MAX_NS, 3)
            .unwrap_or_else(|_| Histogram::new(3).unwrap_or_else(|_| unreachable_histogram()));
        Self(h)
    }
}

fn unreachable_histogram() -> Histogram<u64> {
    // Histogram::new(3) only fails for more than 5 significant digits.
    Histogram::new_with_max(MAX_NS, 2)
        .unwrap_or_else(|_| panic!("hdrhistogram refuses 2 significant digits"))
}

impl DurationHistogram {
    /// Records one duration.
    pub fn record_ns(&mut self, ns: u64) {
        let _ = self.0.record(ns.clamp(1, MAX_NS));
    }

    /// Samples recorded.
    pub fn count(&self) -> u64 {
        self.0.len()
    }

    /// p50, p99, p99.9 and max, µs.
    pub fn percentiles(&self) -> Percentiles {
        if self.0.is_empty() {
            return Percentiles::default();
        }
        let us = |ns: u64| ns as f64 / 1000.0;
        Percentiles {
            count: self.0.len(),
            p50_us: us(self.0.value_at_quantile(0.5)),
            p99_us: us(self.0.value_at_quantile(0.99)),
            p999_us: us(self.0.value_at_quantile(0.999)),
            max_us: us(self.0.max()),
        }
    }
}

/// The timing state of one stage's loop.
#[derive(Debug, Clone, Default)]
pub struct LoopTiming {
    pub exec: DurationHistogram,
    pub period: DurationHistogram,
    pub latency: DurationHistogram,
    pub lateness: DurationHistogram,
    pub wakeup: DurationHistogram,
    pub frames: u64,
    pub deadline_misses: u64,
    pub rejected_samples: u64,
    pub overruns: u64,
    /// Plant: deadline misses attributed per stage (see [`Telemetry::attributed_misses`]).
    pub attributed_misses: [u64; 4],
    last_start_ns: Option<u64>,
}

impl LoopTiming {
    /// Marks the start of a frame's work at `now_ns` (records the period).
    pub fn start_frame(&mut self, now_ns: u64) {
        if let Some(last) = self.last_start_ns {
            self.period.record_ns(now_ns.saturating_sub(last));
        }
        self.last_start_ns = Some(now_ns);
        self.frames += 1;
    }

    /// The telemetry sample of this loop.
    pub fn telemetry(&self, stage: Stage, final_report: bool) -> Telemetry {
        Telemetry {
            stage: stage.code(),
            pid: std::process::id(),
            frames: self.frames,
            exec: self.exec.percentiles(),
            period: self.period.percentiles(),
            latency: self.latency.percentiles(),
            lateness: self.lateness.percentiles(),
            wakeup: self.wakeup.percentiles(),
            deadline_misses: self.deadline_misses,
            rejected_samples: self.rejected_samples,
            overruns: self.overruns,
            attributed_misses: self.attributed_misses,
            final_report: u32::from(final_report),
            reserved: 0,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn percentiles_reflect_what_was_recorded() {
        let mut h = DurationHistogram::default();
        for i in 1..=1000u64 {
            h.record_ns(i * 1000);
        }
        let p = h.percentiles();
        assert_eq!(p.count, 1000);
        assert!((p.p50_us - 500.0).abs() < 1.0, "{p:?}");
        assert!((p.p99_us - 990.0).abs() < 1.5, "{p:?}");
        assert!((p.max_us - 1000.0).abs() < 1.5, "{p:?}");
    }

    #[test]
    fn periods_come_from_successive_frame_starts() {
        let mut t = LoopTiming::default();
        for k in 0..11u64 {
            t.start_frame(k * 1_000_000);
        }
        assert_eq!(t.frames, 11);
        let p = t.period.percentiles();
        assert_eq!(p.count, 10);
        assert!((p.p50_us - 1000.0).abs() < 1.0);
    }
}
