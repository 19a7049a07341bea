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
