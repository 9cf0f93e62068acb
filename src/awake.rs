//! Keeps a thread pool's other workers awake while a run steps.
//!
//! A step is a chain of short parallel loops with short serial pieces between them. An idle
//! rayon worker yields a few dozen times and then sleeps; on the 2-core VM a sleeping worker
//! took 40 us (median) to run again once woken, about a twentieth of a two-thread wet step, and
//! a wet step woke each worker about four times. [`during`] gives every other worker of the
//! current pool a task that takes pool work as it appears (`rayon::yield_now`) and otherwise
//! spins, until the stepping is over: the workers stay on their cores, like an OpenMP runtime's
//! active wait policy. With `--threads T` a run therefore keeps T cores busy while it steps.
//!
//! The results do not depend on it: every parallel loop's pieces and their order are fixed
//! (`crate::chunks`), whichever worker runs them.

use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// After this long without pool work a waiting worker also yields its core to the OS between
/// looks (it stays awake, but another process may run).
const BUSY_SPIN: Duration = Duration::from_millis(1);

/// Runs `f` on the current thread while the pool's other workers wait actively for its
/// parallel work. Plain `f()` outside a pool or in a pool of one thread.
pub fn during<R>(f: impl FnOnce() -> R) -> R {
    let Some(me) = rayon::current_thread_index() else {
        return f();
    };
    if rayon::current_num_threads() < 2 {
        return f();
    }
    let done = AtomicBool::new(false);
    rayon::in_place_scope(|s| {
        // one task per worker; the calling worker's own copy returns at once (it would
        // otherwise wait inside it instead of returning to `f`)
        s.spawn_broadcast(|_, ctx| {
            if ctx.index() != me {
                wait_actively(&done);
            }
        });
        // the waiting ends when `f` returns or unwinds (a panic then reaches the caller
        // instead of leaving the scope waiting for the waiters)
        let _release = Release(&done);
        f()
    })
}

/// Sets its flag when dropped.
struct Release<'a>(&'a AtomicBool);

impl Drop for Release<'_> {
    fn drop(&mut self) {
        self.0.store(true, Ordering::Release);
    }
}

/// Runs pool work as it appears until `done`.
fn wait_actively(done: &AtomicBool) {
    let mut last_work = Instant::now();
    while !done.load(Ordering::Acquire) {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => last_work = Instant::now(),
            _ if last_work.elapsed() > BUSY_SPIN => std::thread::yield_now(),
            _ => std::hint::spin_loop(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use rayon::prelude::*;

    /// The work inside gets done, with its result, on one and on several threads, and the
    /// waiting workers are released at the end (the call returns).
    #[test]
    fn work_inside_is_done_and_the_call_returns() {
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let sum = pool.install(|| {
                during(|| {
                    let mut total = 0u64;
                    for round in 0..50u64 {
                        total += (0..10_000u64).into_par_iter().map(|i| i * round).sum::<u64>();
                    }
                    total
                })
            });
            assert_eq!(sum, (0..50u64).map(|r| r * (0..10_000u64).sum::<u64>()).sum::<u64>(), "{threads} threads");
        }
        // outside any pool: plain call
        assert_eq!(during(|| 7), 7);
    }

    /// A panic inside reaches the caller (the waiting workers are released, nothing hangs).
    #[test]
    fn a_panic_inside_reaches_the_caller() {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
        let caught = pool.install(|| std::panic::catch_unwind(|| during(|| panic!("inside"))));
        assert!(caught.is_err());
        // the pool still works afterwards
        assert_eq!(pool.install(|| during(|| (0..1000u64).into_par_iter().sum::<u64>())), 499_500);
    }
}
