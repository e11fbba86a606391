//! CPU time of this thread and of the whole process, for the campaign's throughput and overhead
//! figures. Wall time cannot give them on a shared machine: a case descheduled for a while looks
//! slow, and the machinery's share depends on the load. CPU time counts only what ran.

/// CPU time consumed so far by `clock` [s] (0 if the clock cannot be read).
fn cpu_s(clock: libc::clockid_t) -> f64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; the clock ids are constants the kernel knows.
    let rc = unsafe { libc::clock_gettime(clock, &mut ts) };
    if rc != 0 {
        return 0.0;
    }
    ts.tv_sec as f64 + ts.tv_nsec as f64 * 1e-9
}

/// CPU time of the calling thread so far [s].
pub fn thread_cpu_s() -> f64 {
    cpu_s(libc::CLOCK_THREAD_CPUTIME_ID)
}

/// CPU time of the whole process (every thread) so far [s].
pub fn process_cpu_s() -> f64 {
    cpu_s(libc::CLOCK_PROCESS_CPUTIME_ID)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_busy_thread_counts_its_cpu_time_and_a_sleeping_one_does_not() {
        // Spin until 10 ms of CPU are counted (a wall-clock limit only guards against a clock
        // that never advances), then sleep 50 ms: the sleep must add (almost) nothing.
        let t0 = thread_cpu_s();
        let start = std::time::Instant::now();
        let mut x = 1.0f64;
        while thread_cpu_s() - t0 < 0.010 && start.elapsed().as_secs() < 20 {
            x = std::hint::black_box(x * 1.000_000_1);
        }
        assert!(
            thread_cpu_s() - t0 >= 0.010,
            "20 s of spinning counted no CPU time"
        );
        let t1 = thread_cpu_s();
        std::thread::sleep(std::time::Duration::from_millis(50));
        let slept = thread_cpu_s() - t1;
        assert!(slept < 0.005, "a 50 ms sleep counted {slept} s of CPU");
        assert!(process_cpu_s() >= thread_cpu_s());
    }
}
