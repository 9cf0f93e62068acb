//! `mesofrac run SCENE --profile [--profile-steps K] [--profile-from STEP]`: `profile.json` in
//! the Chrome trace event format (opens in Perfetto, ui.perfetto.dev, or chrome://tracing).
//!
//! - A span ("X" event) per stage per step for a window of K consecutive steps (default 100,
//!   from the first step the run takes, or from STEP), on the track of the thread that drove
//!   the step; inside the parallel DEM and pore-fluid stages a span per fixed chunk, named by
//!   its loop, on the track of the rayon worker that ran it (`crate::spans`), so load balance
//!   and idle time are visible. `profile_summary.md` beside it tabulates them (`super::summary`).
//! - Counters ("C" events) at every output interval (`output.every`) of the whole run:
//!   interactions (bonds, frictional contacts, candidates), contact-list rebuilds, fluid
//!   remeshes, pressure-solver iterations and exchanges (cumulative), the last solve's relative
//!   residual, pore cells and channels.
//! - `otherData`: the machine, thread count, window, and the run's stage table [s].
//!
//! Recording only reads the state and the pipeline's side records (timers, last fluid step),
//! so a profiled run has the hashes of an unprofiled one (tests/profiling.rs checks it).

use super::Machine;
use crate::pipeline::Pipeline;
use crate::spans::Span;
use crate::state::{Kind, State};
use serde_json::{Value, json};

/// What to trace.
#[derive(Clone, Debug, PartialEq)]
pub struct TraceOptions {
    /// Steps in the span window.
    pub steps: u64,
    /// First step of the window (None = the first step the run takes).
    pub from: Option<u64>,
}

impl Default for TraceOptions {
    fn default() -> Self {
        TraceOptions { steps: 100, from: None }
    }
}

/// One sample of the counters.
#[derive(Clone, Debug, PartialEq)]
struct Sample {
    ts_us: f64,
    step: u64,
    bonds: u64,
    contacts: u64,
    candidates: u64,
    rebuilds: u64,
    /// Fluid: remeshes, solver iterations and exchanges so far, last residual, cells, channels.
    fluid: Option<[f64; 6]>,
}

/// Collects the counters of a run and renders the trace.
#[derive(Clone, Debug)]
pub struct Recorder {
    /// Span window [first, end) in steps (the step counter before the step).
    pub first: u64,
    pub end: u64,
    every: u64,
    samples: Vec<Sample>,
}

impl Recorder {
    /// A recorder for a run whose next step is `start_step`, sampling counters every `every`
    /// steps (the curve cadence).
    pub fn new(o: &TraceOptions, start_step: u64, every: u64) -> Recorder {
        let first = o.from.unwrap_or(start_step).max(start_step);
        Recorder { first, end: first.saturating_add(o.steps), every: every.max(1), samples: Vec::new() }
    }

    /// Call after every step (and once before the first): samples the counters at the cadence.
    pub fn after_step(&mut self, s: &State, p: &Pipeline) {
        let step = s.counters.step;
        if step.is_multiple_of(self.every) || self.samples.is_empty() {
            self.samples.push(sample(s, p));
        }
    }

    /// The trace as JSON text; `spans` are the recorded stage and chunk spans.
    pub fn render(&self, spans: &[Span], machine: &Machine, threads: usize, stage_seconds: &Value) -> String {
        let mut ev = Vec::with_capacity(spans.len() + 8 * self.samples.len() + threads + 2);
        ev.push(json!({"name": "process_name", "ph": "M", "pid": 1, "tid": 0, "args": {"name": "mesofrac"}}));
        for t in 0..threads.max(1) {
            ev.push(json!({"name": "thread_name", "ph": "M", "pid": 1, "tid": t, "args": {"name": format!("worker {t}")}}));
        }
        for s in spans {
            let (cat, name) = match s.chunk {
                None => ("stage", s.name.to_string()),
                Some(_) => ("chunk", s.name.to_string()),
            };
            let mut e = json!({"name": name, "cat": cat, "ph": "X", "pid": 1, "tid": s.worker, "ts": s.start_us, "dur": s.dur_us});
            if let Some(c) = s.chunk {
                e["args"] = json!({"chunk": c});
            }
            ev.push(e);
        }
        for m in &self.samples {
            let c = |name: &str, args: Value| json!({"name": name, "ph": "C", "pid": 1, "ts": m.ts_us, "args": args});
            ev.push(c("interactions", json!({"bonds": m.bonds, "contacts": m.contacts, "candidates": m.candidates})));
            ev.push(c("contact-list rebuilds", json!({"rebuilds": m.rebuilds})));
            ev.push(c("step", json!({"step": m.step})));
            if let Some(f) = m.fluid {
                ev.push(c("remeshes", json!({"remeshes": f[0]})));
                ev.push(c("solver", json!({"iterations": f[1], "exchanges": f[2]})));
                ev.push(c("residual", json!({"residual": f[3]})));
                ev.push(c("pore network", json!({"cells": f[4], "channels": f[5]})));
            }
        }
        let doc = json!({
            "traceEvents": ev,
            "displayTimeUnit": "ms",
            "otherData": {
                "generator": format!("mesofrac {}", env!("CARGO_PKG_VERSION")),
                "cpu_model": machine.cpu_model,
                "cores": machine.cores,
                "load_average": if machine.load_average.is_finite() { json!(machine.load_average) } else { Value::Null },
                "threads": threads,
                "span_window_steps": [self.first, self.end],
                "counter_every_steps": self.every,
                "stage_seconds": stage_seconds,
            }
        });
        doc.to_string()
    }
}

fn sample(s: &State, p: &Pipeline) -> Sample {
    let (mut bonds, mut contacts, mut candidates) = (0u64, 0u64, 0u64);
    for &k in &s.interactions.kind {
        match Kind::from_u32(k) {
            Kind::Bond => bonds += 1,
            Kind::Broken | Kind::Contact => contacts += 1,
            Kind::Candidate => candidates += 1,
        }
    }
    let fluid = p.coupling.as_ref().map(|_| {
        let f = &s.fluid;
        let residual = p.last_fluid.as_ref().map_or(0.0, |i| i.residual);
        [f.remeshes as f64, f.solver_iterations as f64, f.exchanges as f64, residual, f.network.n_cells() as f64, f.network.n_channels() as f64]
    });
    Sample { ts_us: crate::spans::now_us(), step: s.counters.step, bonds, contacts, candidates, rebuilds: s.counters.rebuilds, fluid }
}
