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
//! Only pools built by [`pool`] take part, and only one [`during`] at a time per pool: a second
//! one in the same pool (nested, or from other parallel work) runs plainly. Why: a waiting task
//! blocks until its body ends, and rayon lets a worker that waits inside a join pick up such a
//! task; with one body per pool every other worker takes its task first (a worker looks at its
//! broadcast queue before it steals, and the task is posted before the body makes any work),
//! but with two bodies a worker inside one body's work could block in the other's task, and
//! the two would wait for each other.
//!
//! The results do not depend on it: every parallel loop's pieces and their order are fixed
//! (`crate::chunks`), whichever worker runs them.

use std::cell::RefCell;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

/// After this long without pool work a waiting worker also yields its core to the OS between
/// looks (it stays awake, but another process may run).
const BUSY_SPIN: Duration = Duration::from_millis(1);

/// After this long without pool work (a long serial piece: a VTK frame, a slow disk) a waiting
/// worker sleeps [`NAP`] between looks instead of holding its core.
const IDLE: Duration = Duration::from_millis(10);
const NAP: Duration = Duration::from_micros(100);

thread_local! {
    /// On a worker of a [`pool`]: the pool's flag "a [`during`] runs here".
    static POOL_BUSY: RefCell<Option<Arc<AtomicBool>>> = const { RefCell::new(None) };
}

/// The most worker threads a command takes: 4 per core, and at least 16. Results do not depend
/// on the count; threads beyond the cores only wait, and tens of thousands of them stall the
/// machine (`--threads 100000` on a 2-core guest: no step in a minute, load average 776).
pub fn max_threads() -> usize {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    (4 * cores).max(16)
}

/// A rayon pool of `threads` workers (0: one per core) whose workers [`during`] keeps awake.
pub fn pool(threads: usize) -> Result<rayon::ThreadPool, rayon::ThreadPoolBuildError> {
    let busy = Arc::new(AtomicBool::new(false));
    rayon::ThreadPoolBuilder::new().num_threads(threads).start_handler(move |_| POOL_BUSY.set(Some(busy.clone()))).build()
}

/// Runs `f` on the current thread while the pool's other workers wait actively for its
/// parallel work. Plain `f()` outside a [`pool`], in a pool of one thread, in a pool of more
/// threads than the machine has cores (waiting workers would take cores from working ones),
/// and while another `during` runs in the same pool.
pub fn during<R>(f: impl FnOnce() -> R) -> R {
    let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
    if rayon::current_num_threads() > cores {
        return f();
    }
    waiting_actively(f)
}

/// [`during`] whatever the core count.
fn waiting_actively<R>(f: impl FnOnce() -> R) -> R {
    let Some(me) = rayon::current_thread_index() else {
        return f();
    };
    let Some(busy) = POOL_BUSY.with_borrow(|b| b.clone()) else {
        return f();
    };
    if rayon::current_num_threads() < 2 || busy.swap(true, Ordering::AcqRel) {
        return f();
    }
    // freed after the scope, when every waiting task has ended (also when `f` panics)
    let _free = Free(&busy);
    let done = AtomicBool::new(false);
    rayon::in_place_scope(|s| {
        // one task per worker; the caller's own copy returns at once (it would otherwise wait
        // inside it instead of returning to `f`)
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

/// Clears its flag when dropped.
struct Free<'a>(&'a AtomicBool);

impl Drop for Free<'_> {
    fn drop(&mut self) {
        self.0.store(false, Ordering::Release);
    }
}

/// Runs pool work as it appears until `done`.
fn wait_actively(done: &AtomicBool) {
    let mut last_work = Instant::now();
    while !done.load(Ordering::Acquire) {
        match rayon::yield_now() {
            Some(rayon::Yield::Executed) => last_work = Instant::now(),
            _ => match last_work.elapsed() {
                idle if idle > IDLE => std::thread::sleep(NAP),
                idle if idle > BUSY_SPIN => std::thread::yield_now(),
                _ => std::hint::spin_loop(),
            },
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
            let pool = pool(threads).unwrap();
            let sum = pool.install(|| {
                waiting_actively(|| {
                    let mut total = 0u64;
                    for round in 0..50u64 {
                        total += (0..10_000u64).into_par_iter().map(|i| i * round).sum::<u64>();
                    }
                    total
                })
            });
            assert_eq!(sum, (0..50u64).map(|r| r * (0..10_000u64).sum::<u64>()).sum::<u64>(), "{threads} threads");
        }
        // outside any pool, and in a pool not built by `pool`: plain calls
        assert_eq!(during(|| 7), 7);
        assert_eq!(rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap().install(|| during(|| 8)), 8);
    }

    /// Two bodies that overlap in one pool (each started inside parallel work, the second 5 ms
    /// into the first) both finish: the second runs plainly. (With a waiting task per body, a
    /// worker inside one body's work blocked in the other's task and both hung on 3 threads.)
    /// Run whatever the core count, so that it tests on 2 cores too.
    #[test]
    fn overlapping_bodies_in_one_pool_finish() {
        let work = || (0..20_000u64).into_par_iter().map(|i| i % 7).sum::<u64>();
        let want = (0..20_000u64).map(|i| i % 7).sum::<u64>();
        let body = || waiting_actively(|| (0..2000).map(|_| work()).sum::<u64>());
        for threads in [2, 3] {
            let pool = pool(threads).unwrap();
            for _ in 0..5 {
                let (a, b) = pool.install(|| {
                    rayon::join(
                        || {
                            std::thread::sleep(Duration::from_millis(5));
                            body()
                        },
                        body,
                    )
                });
                assert_eq!((a, b), (2000 * want, 2000 * want), "{threads} threads");
            }
            // and the pool's flag is free again: a later body waits actively
            assert!(!pool.install(|| POOL_BUSY.with_borrow(|b| b.as_ref().unwrap().load(Ordering::Acquire))));
        }
    }

    /// A panic inside reaches the caller (the waiting workers are released, nothing hangs).
    #[test]
    fn a_panic_inside_reaches_the_caller() {
        let pool = pool(2).unwrap();
        let caught = pool.install(|| std::panic::catch_unwind(|| waiting_actively(|| panic!("inside"))));
        assert!(caught.is_err());
        // the pool still works afterwards, and its flag is free again
        assert_eq!(pool.install(|| waiting_actively(|| (0..1000u64).into_par_iter().sum::<u64>())), 499_500);
        assert!(!pool.install(|| POOL_BUSY.with_borrow(|b| b.as_ref().unwrap().load(Ordering::Acquire))));
    }
}
