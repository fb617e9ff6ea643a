//! CPU time of the calling thread, from clock_gettime(2).

/// Seconds of CPU time the calling thread has used so far (CLOCK_THREAD_CPUTIME_ID): a
/// task's own cost, whatever else runs in the process at the same time.
pub(crate) fn thread_cpu_seconds() -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: clock_gettime only writes into the struct we pass.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}
