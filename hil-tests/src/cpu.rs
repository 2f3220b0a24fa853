//! CPU time of the calling thread: the SITL's speed figure. On a shared machine the wall clock
//! also counts the time other guests and processes hold the core; CPU time does not.

use std::time::Duration;

/// CPU time consumed by this thread so far.
#[cfg(unix)]
pub fn thread_time() -> Duration {
    let mut ts = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: `ts` is a valid, writable timespec; the call only writes it.
    let rc = unsafe { libc::clock_gettime(libc::CLOCK_THREAD_CPUTIME_ID, &mut ts) };
    if rc != 0 {
        return Duration::ZERO;
    }
    Duration::new(ts.tv_sec as u64, ts.tv_nsec as u32)
}

/// A cycle count for timing a stretch of code inside a run: the TSC on x86_64, fenced so
/// that the code before and after it stays outside; elsewhere nanoseconds since the first
/// call. Only ratios of two counts are meaningful (the Controller's share of the loop).
#[cfg(target_arch = "x86_64")]
#[inline(always)]
pub fn cycles() -> u64 {
    use core::arch::x86_64::{_mm_lfence, _rdtsc};
    // SAFETY: LFENCE and RDTSC exist on every x86_64 CPU and touch no memory.
    unsafe {
        _mm_lfence();
        let t = _rdtsc();
        _mm_lfence();
        t
    }
}

/// A cycle count for timing a stretch of code inside a run (nanoseconds on this platform).
#[cfg(not(target_arch = "x86_64"))]
pub fn cycles() -> u64 {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed().as_nanos() as u64
}

/// Without a thread CPU clock, the process's wall time since the first call.
#[cfg(not(unix))]
pub fn thread_time() -> Duration {
    static START: std::sync::OnceLock<std::time::Instant> = std::sync::OnceLock::new();
    START.get_or_init(std::time::Instant::now).elapsed()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn thread_time_grows_with_work_and_not_with_sleep() {
        let t0 = thread_time();
        std::thread::sleep(Duration::from_millis(50));
        let slept = thread_time() - t0;
        // Busy until 10 ms of CPU are counted (however loaded the machine); a clock that
        // does not count work never gets there.
        let (t1, start) = (thread_time(), std::time::Instant::now());
        let mut x = 1u64;
        while thread_time() - t1 < Duration::from_millis(10) && start.elapsed() < Duration::from_secs(10) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let (worked, wall) = (thread_time() - t1, start.elapsed());
        assert!(slept < Duration::from_millis(20), "sleep counted as CPU: {slept:?}");
        assert!(worked >= Duration::from_millis(10), "busy loop not counted: {worked:?} in {wall:?}");
        // One thread cannot use more CPU than wall time (1 ms for clock granularity).
        assert!(worked <= wall + Duration::from_millis(1), "{worked:?} CPU in {wall:?}");
    }

    #[test]
    fn cycles_count_up_with_work() {
        let c0 = cycles();
        let t0 = std::time::Instant::now();
        let mut x = 1u64;
        while t0.elapsed() < Duration::from_millis(5) {
            x = std::hint::black_box(x.wrapping_mul(6364136223846793005).wrapping_add(1));
        }
        let c1 = cycles();
        // 5 ms is millions of TSC cycles (or nanoseconds): far above any resolution.
        assert!(c1.wrapping_sub(c0) > 1_000_000, "{c0} → {c1}");
    }
}
