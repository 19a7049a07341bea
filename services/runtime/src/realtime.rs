//! Real-time setup, attempted when asked: SCHED_FIFO, mlockall, CPU affinity (and, always, a
//! fixed mmap threshold). Each step that the system refuses is reported and skipped; the
//! service runs on.

use shared_types::messages::Stage;
use shared_types::metrics::StageScheduling;

use crate::sys;

/// The plant's SCHED_FIFO priority in real time when none is asked for (`octo run --mode
/// realtime`): high, as flight stacks run their rate loops, below the kernel's own
/// threads at 99 and leaving room above for a user's own (cyclictest is run at the same).
pub const DEFAULT_FIFO_PRIORITY: i32 = 80;

/// The SCHED_FIFO priority of `stage` when the plant gets `plant_priority`: one step lower
/// along the chain (plant, controller, FDD, allocator), never below 1. The plant's tick is
/// the clock every deadline is measured against, so it preempts the stages; each stage
/// preempts the ones after it, which wait for its output anyway.
pub fn stage_priority(plant_priority: i32, stage: Stage) -> i32 {
    let step = match stage {
        Stage::Plant => 0,
        Stage::Controller => 1,
        Stage::Fdd => 2,
        Stage::Allocator => 3,
    };
    (plant_priority.clamp(1, 99) - step).max(1)
}

/// The name of scheduling policy `policy` (`libc::SCHED_*`).
pub fn policy_name(policy: i32) -> &'static str {
    match policy {
        libc::SCHED_OTHER => "SCHED_OTHER",
        libc::SCHED_FIFO => "SCHED_FIFO",
        libc::SCHED_RR => "SCHED_RR",
        libc::SCHED_BATCH => "SCHED_BATCH",
        libc::SCHED_IDLE => "SCHED_IDLE",
        _ => "unknown",
    }
}

/// True when `/proc/<pid>/status` text says memory is locked (`VmLck` above 0 kB).
pub fn memory_locked_in(status: &str) -> bool {
    status
        .lines()
        .find_map(|l| l.strip_prefix("VmLck:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|kb| kb.parse::<u64>().ok())
        .is_some_and(|kb| kb > 0)
}

/// What process `pid`'s main thread is scheduled with, as the kernel says; `unknown` with
/// priority 0 when the process is gone (or `pid` is 0: no process).
pub fn observe(pid: u32) -> StageScheduling {
    if pid == 0 {
        return StageScheduling {
            policy: "unknown".to_string(),
            priority: 0,
            memory_locked: false,
        };
    }
    let policy = sys::scheduling_policy(pid)
        .map(policy_name)
        .unwrap_or("unknown");
    StageScheduling {
        policy: policy.to_string(),
        priority: sys::scheduling_priority(pid).unwrap_or(0),
        memory_locked: std::fs::read_to_string(format!("/proc/{pid}/status"))
            .is_ok_and(|s| memory_locked_in(&s)),
    }
}

/// What was asked.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeRequest {
    /// SCHED_FIFO priority (1..=99).
    pub fifo_priority: Option<i32>,
    /// Lock all pages in memory.
    pub lock_memory: bool,
    /// Pin to this CPU.
    pub cpu: Option<usize>,
}

/// Allocations from this size up are mapped on their own and returned when freed
/// ([`sys::fix_mmap_threshold`]): a service's large buffers come and go (the flight log's
/// zstd context, 1.4 MB, is made anew for every chunk), and with glibc's dynamic threshold
/// they moved into a heap that never shrinks — the plant's RSS then rose in one-off steps
/// over a long flight.
pub const MMAP_THRESHOLD_BYTES: usize = 256 * 1024;

/// Applies `request` to the calling process; returns one message per step that was refused.
/// Whatever the request, large allocations are mapped on their own
/// ([`MMAP_THRESHOLD_BYTES`]) so that memory freed goes back to the system.
pub fn apply(request: &RealtimeRequest) -> Vec<String> {
    let mut refused = Vec::new();
    if !sys::fix_mmap_threshold(MMAP_THRESHOLD_BYTES) {
        refused.push(format!(
            "glibc refused an mmap threshold of {MMAP_THRESHOLD_BYTES} bytes"
        ));
    }
    if request.lock_memory
        && let Err(e) = sys::lock_memory()
    {
        refused.push(format!("mlockall refused: {e}"));
    }
    if let Some(cpu) = request.cpu
        && let Err(e) = sys::pin_to_cpu(cpu)
    {
        refused.push(format!("pinning to CPU {cpu} refused: {e}"));
    }
    if let Some(priority) = request.fifo_priority
        && let Err(e) = sys::set_fifo_priority(priority)
    {
        refused.push(format!("SCHED_FIFO priority {priority} refused: {e}"));
    }
    refused
}

/// Puts every thread of this process but the calling one back to normal scheduling; returns
/// one message per thread that refused.
///
/// A thread inherits its creator's policy, so the helpers a real-time service starts after
/// its setup (the plant's flight-log and time-series writers) would compress and write at
/// the control loop's SCHED_FIFO priority, competing with the stages on the cores. Called
/// by the loop's thread once its helpers run: the priority stays the loop's alone.
pub fn demote_other_threads() -> Vec<String> {
    let me = sys::current_tid();
    let tasks = match std::fs::read_dir("/proc/self/task") {
        Ok(t) => t,
        Err(e) => return vec![format!("cannot list this process's threads: {e}")],
    };
    let mut refused = Vec::new();
    for tid in tasks
        .flatten()
        .filter_map(|e| e.file_name().to_str().and_then(|n| n.parse::<u32>().ok()))
        .filter(|tid| *tid != me)
    {
        match sys::set_normal_scheduling(tid) {
            // A thread that ended since the listing has nothing left to demote.
            Err(e) if e.raw_os_error() == Some(libc::ESRCH) => {}
            Err(e) => refused.push(format!("thread {tid} kept its priority: {e}")),
            Ok(()) => {}
        }
    }
    refused
}

/// Asks the kernel to send SIGTERM to this process when its parent dies, so no service
/// outlives its supervisor; a refusal is returned (the liveness checks of
/// [`crate::service`] still stop the service, later).
pub fn die_with_parent() -> std::io::Result<()> {
    sys::die_with_parent()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Proves the chain's priorities: the plant highest, one lower per stage, clamped.
    #[test]
    fn priorities_fall_along_the_chain_and_stay_in_range() {
        let at = |p| Stage::ALL.map(|s| stage_priority(p, s));
        assert_eq!(at(80), [80, 79, 78, 77]);
        assert_eq!(at(2), [2, 1, 1, 1]);
        assert_eq!(at(150), [99, 98, 97, 96]);
        assert_eq!(at(-5), [1, 1, 1, 1]);
    }

    /// Proves the memory-lock reading of `/proc/<pid>/status` and of this very process.
    #[test]
    fn locked_memory_is_read_from_vmlck() {
        assert!(memory_locked_in("Name:\tx\nVmLck:\t   81234 kB\n"));
        assert!(!memory_locked_in("VmLck:\t       0 kB\n"));
        assert!(!memory_locked_in("Name:\tx\n"));
        let me = observe(std::process::id());
        assert_ne!(me.policy, "unknown");
        assert_eq!(observe(u32::MAX).policy, "unknown");
        assert_eq!(
            observe(0).policy,
            "unknown",
            "0 is no process, not this one"
        );
        assert_eq!(policy_name(libc::SCHED_FIFO), "SCHED_FIFO");
        assert_eq!(policy_name(12345), "unknown");
    }

    /// Proves glibc takes the fixed threshold and a size beyond a C int is refused.
    #[test]
    fn the_mmap_threshold_is_fixed() {
        assert!(!sys::fix_mmap_threshold(usize::MAX), "beyond c_int");
        assert!(sys::fix_mmap_threshold(MMAP_THRESHOLD_BYTES));
    }

    #[test]
    fn an_empty_request_changes_nothing_and_reports_nothing() {
        assert!(apply(&RealtimeRequest::default()).is_empty());
    }

    /// Proves the helpers are demoted and the caller is not: a thread started after the
    /// caller took SCHED_FIFO inherits it, and is back to SCHED_OTHER after the call while the
    /// caller keeps SCHED_FIFO. Needs the right to SCHED_FIFO (root or CAP_SYS_NICE): without
    /// it, there is nothing to demote and the test says so and checks only the call.
    #[test]
    fn other_threads_are_put_back_to_normal_scheduling_and_the_caller_is_not() {
        let (tx, rx) = std::sync::mpsc::channel();
        let (stop_tx, stop_rx) = std::sync::mpsc::channel::<()>();
        let raised = std::thread::spawn(move || {
            let got = sys::set_fifo_priority(10).is_ok();
            let helper = std::thread::spawn(move || {
                let _ = tx.send(sys::current_tid());
                let _ = stop_rx.recv();
            });
            let helper_tid = rx.recv().expect("the helper's tid");
            let inherited = sys::scheduling_policy(helper_tid).expect("the helper's policy");
            let refused = demote_other_threads();
            let helper_after = sys::scheduling_policy(helper_tid).expect("the helper's policy");
            let own = sys::scheduling_policy(sys::current_tid()).expect("own policy");
            let _ = stop_tx.send(());
            let _ = helper.join();
            let _ = sys::set_normal_scheduling(sys::current_tid());
            (got, inherited, refused, helper_after, own)
        });
        let (got, inherited, refused, helper_after, own) = raised.join().expect("no panic");
        assert!(refused.is_empty(), "{refused:?}");
        assert_eq!(helper_after, libc::SCHED_OTHER);
        if got {
            assert_eq!(
                inherited,
                libc::SCHED_FIFO,
                "a new thread inherits SCHED_FIFO"
            );
            assert_eq!(own, libc::SCHED_FIFO, "the caller keeps its priority");
        } else {
            eprintln!("SCHED_FIFO refused here: only the call itself was checked");
        }
    }

    #[test]
    fn an_impossible_cpu_is_refused_with_a_message_not_a_failure() {
        let refused = apply(&RealtimeRequest {
            cpu: Some(1000),
            ..Default::default()
        });
        assert_eq!(refused.len(), 1);
        assert!(refused[0].contains("CPU 1000"), "{refused:?}");
    }
}
