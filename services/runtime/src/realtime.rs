//! Real-time setup, attempted when asked: SCHED_FIFO, mlockall, CPU affinity. Each step that
//! the system refuses is reported as a warning and skipped; the service runs on.

use crate::sys;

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

/// Applies `request` to the calling process; returns one message per step that was refused.
pub fn apply(request: &RealtimeRequest) -> Vec<String> {
    let mut refused = Vec::new();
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
