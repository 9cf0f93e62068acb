//! Performance as a feature: the machine description and CPU clocks shared by the benchmark
//! command (`crate::bench`) and the Chrome-trace profile of a run (`trace`).
//!
//! Nothing here reaches the state: timers and trace events are side records, so a run with
//! or without profiling has the same hashes (tests/profiling.rs).

pub mod summary;
pub mod trace;

/// What the numbers were measured on.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Machine {
    /// `model name` of /proc/cpuinfo ("unknown" elsewhere).
    pub cpu_model: String,
    /// Logical CPUs the process may use.
    pub cores: usize,
    /// One-minute load average at the time of the call (NaN where unknown): on a shared
    /// machine wall-clock rates fall with it.
    pub load_average: f64,
}

impl Machine {
    pub fn detect() -> Machine {
        let cpuinfo = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
        let cpu_model = cpuinfo
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
            .unwrap_or_else(|| "unknown".into());
        let cores = std::thread::available_parallelism().map(|n| n.get()).unwrap_or(1);
        Machine { cpu_model, cores, load_average: load_average() }
    }
}

/// The one-minute load average, NaN where unknown.
pub fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg").ok().and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok())).unwrap_or(f64::NAN)
}

/// CPU time of the whole process [s] (all threads; idle rayon workers spin briefly, so with
/// several threads this exceeds the work done).
pub fn process_cpu_seconds() -> f64 {
    clock(libc::CLOCK_PROCESS_CPUTIME_ID)
}

/// CPU time of the calling thread [s].
pub fn thread_cpu_seconds() -> f64 {
    clock(libc::CLOCK_THREAD_CPUTIME_ID)
}

fn clock(id: libc::clockid_t) -> f64 {
    let mut t = libc::timespec { tv_sec: 0, tv_nsec: 0 };
    // SAFETY: clock_gettime writes one timespec into the valid pointer it is given.
    let rc = unsafe { libc::clock_gettime(id, &mut t) };
    if rc == 0 { t.tv_sec as f64 + 1e-9 * t.tv_nsec as f64 } else { f64::NAN }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn machine_and_clocks_are_sane() {
        let m = Machine::detect();
        assert!(m.cores >= 1);
        assert!(!m.cpu_model.is_empty());
        let t0 = thread_cpu_seconds();
        let mut x = 0u64;
        for k in 0..2_000_000u64 {
            x = x.wrapping_mul(6364136223846793005).wrapping_add(k);
        }
        std::hint::black_box(x);
        let t1 = thread_cpu_seconds();
        assert!(t1 > t0, "thread CPU time advances: {t0} -> {t1}");
        assert!(process_cpu_seconds() >= t1 - 1e-3);
    }
}
