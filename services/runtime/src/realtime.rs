//! Real-time setup, attempted when asked: SCHED_FIFO, mlockall, CPU affinity. Each step that
//! the system refuses is reported as a warning and skipped; the service runs on.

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
    #[allow(unsafe_code)]
    if request.lock_memory {
        // SAFETY: mlockall only takes flags.
        let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
        if rc != 0 {
            refused.push(format!(
                "mlockall refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    #[allow(unsafe_code)]
    if let Some(cpu) = request.cpu {
        // SAFETY: `set` is a zeroed cpu_set_t, CPU_SET writes within it, and the size passed
        // is its size.
        let rc = unsafe {
            let mut set: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(cpu, &mut set);
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
        };
        if rc != 0 {
            refused.push(format!(
                "pinning to CPU {cpu} refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    #[allow(unsafe_code)]
    if let Some(priority) = request.fifo_priority {
        let param = libc::sched_param {
            sched_priority: priority.clamp(1, 99),
        };
        // SAFETY: `param` is a valid sched_param for SCHED_FIFO.
        let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
        if rc != 0 {
            refused.push(format!(
                "SCHED_FIFO priority {priority} refused: {}",
                std::io::Error::last_os_error()
            ));
        }
    }
    refused
}

/// Asks the kernel to send SIGTERM to this process when its parent dies, so no service
/// outlives its supervisor.
pub fn die_with_parent() {
    // SAFETY: PR_SET_PDEATHSIG with a valid signal number.
    #[allow(unsafe_code)]
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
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
