//! Worker spans for the profile of a run (`mesofrac run --profile`, `crate::profile::trace`).
//!
//! The parallel loops of the DEM and pore-fluid stages that run every step mark each fixed
//! chunk they process with [`chunk`], named by the loop (`contacts`, `fluid_local`,
//! `cg_product`, ...); the network rebuilds and the output passes do not.
//! While a trace window is open the spans are collected with the index of the rayon worker that
//! ran them; otherwise a span costs one relaxed atomic load. Spans are side records: nothing
//! here reaches the state, so profiling cannot change a hash. One recording per process at a
//! time (the `run` command); the switch is global.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Mutex, OnceLock};
use std::time::Instant;

static RECORDING: AtomicBool = AtomicBool::new(false);
static EPOCH: OnceLock<Instant> = OnceLock::new();
static SPANS: Mutex<Vec<Span>> = Mutex::new(Vec::new());

/// One chunk of parallel work.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Span {
    /// Stage (or part of a stage) the chunk belongs to.
    pub name: &'static str,
    /// Rayon worker index (0 outside a pool).
    pub worker: u32,
    /// Index of the chunk in its loop; None for a whole stage (recorded by the pipeline).
    pub chunk: Option<u32>,
    /// Start since the process's trace epoch [us].
    pub start_us: f64,
    pub dur_us: f64,
}

/// Microseconds since the trace epoch (the first call).
pub fn now_us() -> f64 {
    EPOCH.get_or_init(Instant::now).elapsed().as_secs_f64() * 1e6
}

/// Opens or closes the recording window.
pub fn set_recording(on: bool) {
    if on {
        now_us();
    }
    RECORDING.store(on, Ordering::Relaxed);
}

/// Whether spans are being recorded.
#[inline]
pub fn recording() -> bool {
    RECORDING.load(Ordering::Relaxed)
}

/// Records its span when dropped.
pub struct Guard {
    name: &'static str,
    chunk: Option<u32>,
    start_us: f64,
}

/// Marks chunk `chunk` of the parallel loop `name` until the guard is dropped (None, and no
/// cost beyond a flag load, when not recording).
#[inline]
pub fn chunk(name: &'static str, chunk: usize) -> Option<Guard> {
    if recording() { Some(Guard { name, chunk: Some(chunk as u32), start_us: now_us() }) } else { None }
}

impl Drop for Guard {
    fn drop(&mut self) {
        push(self.name, self.chunk, self.start_us, now_us());
    }
}

/// Records a whole stage that ran from `start_us` to `end_us` on this thread.
pub fn record_stage(name: &'static str, start_us: f64, end_us: f64) {
    push(name, None, start_us, end_us);
}

fn push(name: &'static str, chunk: Option<u32>, start_us: f64, end_us: f64) {
    let worker = rayon::current_thread_index().unwrap_or(0) as u32;
    let s = Span { name, worker, chunk, start_us, dur_us: end_us - start_us };
    if let Ok(mut v) = SPANS.lock() {
        v.push(s);
    }
}

/// Takes the spans recorded so far.
pub fn take() -> Vec<Span> {
    SPANS.lock().map(|mut v| std::mem::take(&mut *v)).unwrap_or_default()
}
