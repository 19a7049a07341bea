//! The one module of the workspace that calls the C library (`unsafe_code` is denied
//! everywhere else). Each call is a thin, safe wrapper with the reason it is sound.

#![allow(unsafe_code)]

/// Nanoseconds of `CLOCK_MONOTONIC`.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// One `clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME)` until `deadline_ns`; true when a
/// signal interrupted it before the deadline.
pub fn sleep_until_once(deadline_ns: u64) -> bool {
    let ts = libc::timespec {
        tv_sec: (deadline_ns / 1_000_000_000) as libc::time_t,
        tv_nsec: (deadline_ns % 1_000_000_000) as libc::c_long,
    };
    // SAFETY: `ts` is a valid timespec; a null remainder is allowed with TIMER_ABSTIME.
    let rc = unsafe {
        libc::clock_nanosleep(
            libc::CLOCK_MONOTONIC,
            libc::TIMER_ABSTIME,
            &ts,
            std::ptr::null_mut(),
        )
    };
    rc == libc::EINTR
}

/// `sched_yield`: gives the CPU to another runnable thread.
pub fn yield_now() {
    // SAFETY: sched_yield takes no arguments and cannot fail in a way that matters here.
    unsafe {
        libc::sched_yield();
    }
}

/// `mlockall(MCL_CURRENT | MCL_FUTURE)`.
pub fn lock_memory() -> std::io::Result<()> {
    // SAFETY: mlockall only takes flags.
    let rc = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Fixes glibc's mmap threshold at `bytes` (`mallopt(M_MMAP_THRESHOLD)`): every allocation
/// of at least that size is mapped on its own and unmapped when freed. Setting it also turns
/// off glibc's dynamic threshold, which otherwise rises to the size of each large block freed
/// so that the next ones come from the heap — a heap that, with locked memory, keeps every
/// high-water mark resident. False when glibc refused the value.
pub fn fix_mmap_threshold(bytes: usize) -> bool {
    let Ok(value) = libc::c_int::try_from(bytes) else {
        return false;
    };
    // SAFETY: mallopt takes two integers; M_MMAP_THRESHOLD with a size up to
    // HEAP_MAX_SIZE / 2 is a valid request, and anything else is refused (returns 0).
    unsafe { libc::mallopt(libc::M_MMAP_THRESHOLD, value) == 1 }
}

/// Pins the calling process to `cpu`.
pub fn pin_to_cpu(cpu: usize) -> std::io::Result<()> {
    // SAFETY: `set` is a zeroed cpu_set_t, CPU_SET writes within it (it checks the index
    // against the set's size), and the size passed is its size.
    let rc = unsafe {
        let mut set: libc::cpu_set_t = std::mem::zeroed();
        libc::CPU_SET(cpu, &mut set);
        libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &set)
    };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Switches the calling process to SCHED_FIFO at `priority` (clamped to 1..=99).
pub fn set_fifo_priority(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority.clamp(1, 99),
    };
    // SAFETY: `param` is a valid sched_param for SCHED_FIFO.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Switches thread `tid` of this process (a kernel thread id, as `/proc/self/task` lists
/// them) to normal scheduling (SCHED_OTHER, priority 0).
pub fn set_normal_scheduling(tid: u32) -> std::io::Result<()> {
    let tid = libc::pid_t::try_from(tid).map_err(std::io::Error::other)?;
    let param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid sched_param for SCHED_OTHER (priority 0); a bad tid is an
    // error return.
    let rc = unsafe { libc::sched_setscheduler(tid, libc::SCHED_OTHER, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The scheduling policy of thread `tid` (`libc::SCHED_OTHER`, `libc::SCHED_FIFO`, …).
pub fn scheduling_policy(tid: u32) -> std::io::Result<i32> {
    let tid = libc::pid_t::try_from(tid).map_err(std::io::Error::other)?;
    // SAFETY: sched_getscheduler takes a plain integer; a bad tid is an error return.
    let rc = unsafe { libc::sched_getscheduler(tid) };
    if rc >= 0 {
        Ok(rc)
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The real-time priority of thread or process `tid` (0 under normal scheduling).
pub fn scheduling_priority(tid: u32) -> std::io::Result<i32> {
    let tid = libc::pid_t::try_from(tid).map_err(std::io::Error::other)?;
    let mut param = libc::sched_param { sched_priority: 0 };
    // SAFETY: `param` is a valid, writable sched_param; a bad tid is an error return.
    let rc = unsafe { libc::sched_getparam(tid, &mut param) };
    if rc == 0 {
        Ok(param.sched_priority)
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The kernel thread id of the calling thread (`gettid`).
pub fn current_tid() -> u32 {
    // SAFETY: gettid takes no arguments and always succeeds.
    let tid = unsafe { libc::gettid() };
    u32::try_from(tid).unwrap_or(0)
}

/// Asks the kernel to send SIGTERM to this process when the thread that spawned it (the
/// supervisor's main thread) dies (`prctl(PR_SET_PDEATHSIG, SIGTERM)`). Covers only a parent
/// that dies after this call: compare [`std::os::unix::process::parent_id`] with the expected
/// parent afterwards to catch one that died before.
pub fn die_with_parent() -> std::io::Result<()> {
    // SAFETY: PR_SET_PDEATHSIG takes one integer argument, a valid signal number here; the
    // remaining variadic arguments are not read for this option.
    let rc = unsafe { libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// The real user id of the calling process (`getuid`).
pub fn current_uid() -> u32 {
    // SAFETY: getuid takes no arguments, always succeeds and touches no memory of ours.
    unsafe { libc::getuid() }
}

/// True while a process with id `pid` exists (`kill(pid, 0)`).
pub fn process_exists(pid: u32) -> bool {
    let Ok(pid) = libc::pid_t::try_from(pid) else {
        return false;
    };
    // SAFETY: kill with signal 0 only checks that the process exists.
    unsafe { libc::kill(pid, 0) == 0 }
}

/// Sends `signal` (e.g. `libc::SIGINT`) to process `pid`.
pub fn send_signal(pid: u32, signal: i32) -> std::io::Result<()> {
    let pid = libc::pid_t::try_from(pid).map_err(std::io::Error::other)?;
    // SAFETY: kill(2) takes plain integers; a bad pid or signal is an error return.
    let rc = unsafe { libc::kill(pid, signal) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn this_process_exists_and_a_signal_to_no_process_is_an_error() {
        assert!(process_exists(std::process::id()));
        assert!(!process_exists(u32::MAX));
        assert!(send_signal(u32::MAX, 0).is_err());
        assert!(send_signal(std::process::id(), 0).is_ok());
    }

    #[test]
    fn the_parent_death_signal_can_be_set_and_the_uid_is_the_owner_of_our_files() {
        assert!(die_with_parent().is_ok());
        use std::os::unix::fs::MetadataExt as _;
        let me = std::fs::metadata("/proc/self").map(|m| m.uid()).ok();
        assert_eq!(me, Some(current_uid()));
    }
}
