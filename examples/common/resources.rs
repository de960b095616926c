//! Resource readings of the running process, for the benchmarks.

/// User + system CPU time of this process so far (all threads), ms. On a machine shared
/// with other jobs the wall-clock time includes waiting for a core; the CPU time does not.
pub fn cpu_ms() -> f64 {
    // SAFETY: an all-zero rusage is a valid value of this plain C struct.
    let mut u: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_SELF is a valid `who`; `u` is a valid, writable rusage on this stack.
    unsafe { libc::getrusage(libc::RUSAGE_SELF, &mut u) };
    let ms = |t: libc::timeval| t.tv_sec as f64 * 1e3 + t.tv_usec as f64 * 1e-3;
    ms(u.ru_utime) + ms(u.ru_stime)
}

/// The process's peak resident set size (`VmHWM` in /proc/self/status), MiB; NaN where
/// /proc is not available.
pub fn peak_rss_mib() -> f64 {
    status_mib("VmHWM")
}

/// The process's current resident set size (`VmRSS`), MiB; NaN where /proc is not
/// available.
pub fn rss_mib() -> f64 {
    status_mib("VmRSS")
}

/// Returns the heap's free pages to the system (with glibc: `malloc_trim`) and resets the
/// peak resident set to the current one (Linux: writing 5 to /proc/self/clear_refs), so
/// that [`peak_rss_mib`] − [`rss_mib`] read afterwards is the peak of what runs in between.
/// Fails where /proc does not allow it.
pub fn reset_peak_rss() -> std::io::Result<()> {
    // SAFETY: malloc_trim only releases free heap memory; no pointer is involved.
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    unsafe {
        libc::malloc_trim(0)
    };
    std::fs::write("/proc/self/clear_refs", "5")
}

/// A `kB` field of /proc/self/status in MiB, NaN when missing.
fn status_mib(field: &str) -> f64 {
    let status = std::fs::read_to_string("/proc/self/status").unwrap_or_default();
    status
        .lines()
        .find_map(|l| l.strip_prefix(field)?.strip_prefix(':'))
        .and_then(|v| v.trim().trim_end_matches("kB").trim().parse::<f64>().ok())
        .map_or(f64::NAN, |kb| kb / 1024.0)
}
