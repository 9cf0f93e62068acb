//! `mesofrac bench [--size N] [--threads T]`: the standard scene (the reference specimen's
//! make-up at about N particles, `crate::builders::standard_scene_text`), dry and wet, advanced
//! into the loading and then timed: million particle-steps per second per stage and in total,
//! with the machine (CPU model, cores, load average) and one JSON line, so machines and builds
//! can be compared.
//!
//! A rate is particles x timed steps / seconds. The per-stage rate is that of the stage alone
//! (its share of the step is printed beside it); "total" uses the sum of the stage timers, i.e.
//! the step without output. With one thread the process CPU time is reported too: on a shared
//! machine a wall time longer than the CPU time means the process waited for a core.

use crate::builders;
use crate::error::{Error, Result};
use crate::profile::{Machine, process_cpu_seconds};
use crate::run::{Job, with_threads};
use crate::scene::Scene;
use std::time::Instant;

/// Options of `mesofrac bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Target particle count of the standard scene.
    pub size: usize,
    /// Worker threads (0 = all cores).
    pub threads: usize,
    /// Timed steps; None = enough for about 2e7 particle-steps (at least 20).
    pub steps: Option<u64>,
    /// Steps taken before timing (into the loading: contacts form, a few bonds break).
    pub warmup: u64,
    pub dry: bool,
    pub wet: bool,
    pub seed: u64,
}

impl Default for BenchOptions {
    fn default() -> Self {
        BenchOptions { size: 17_120, threads: 1, steps: None, warmup: 200, dry: true, wet: true, seed: 42 }
    }
}

/// Time and rate of one stage.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct StageRate {
    pub stage: String,
    pub seconds: f64,
    /// Million particle-steps per second of this stage alone.
    pub mps: f64,
    /// Share of the step [-].
    pub share: f64,
}

/// One timed scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct SceneResult {
    pub kind: String,
    pub particles: usize,
    pub interactions: usize,
    pub threads: usize,
    pub steps: u64,
    /// Specimen, state, pore network and warm-up steps [s].
    pub setup_seconds: f64,
    /// Sum of the stage timers over the timed steps [s].
    pub step_seconds: f64,
    /// Wall time of the timed steps, output included [s].
    pub wall_seconds: f64,
    /// Process CPU time of the timed steps [s].
    pub cpu_seconds: f64,
    /// Million particle-steps per second of the step (stage timers).
    pub mps: f64,
    pub stages: Vec<StageRate>,
}

/// Builds, warms up and times one standard scene.
pub fn bench_scene(o: &BenchOptions, wet: bool) -> Result<SceneResult> {
    let text = builders::standard_scene_text(o.size, wet, o.seed);
    let scene = Scene::parse(&text, "standard scene")?;
    with_threads(o.threads, || -> Result<SceneResult> {
        let t0 = Instant::now();
        let mut job = Job::start(scene, text.clone())?;
        job.advance(Some(o.warmup), |_| {})?;
        let setup_seconds = t0.elapsed().as_secs_f64();
        let n = job.state.particles.len();
        let steps = o.steps.unwrap_or(((2.0e7 / n as f64).ceil() as u64).max(20));
        let before = job.pipeline.timers.clone();
        let (w0, c0) = (Instant::now(), process_cpu_seconds());
        let stop = job.advance(Some(o.warmup + steps), |_| {})?;
        let (wall_seconds, cpu_seconds) = (w0.elapsed().as_secs_f64(), process_cpu_seconds() - c0);
        let done = job.state.counters.step - o.warmup;
        if done == 0 {
            return Err(Error::check(format!("bench: the standard scene stopped during the warm-up ({stop:?})")));
        }
        let work = n as f64 * done as f64;
        let mut stages = Vec::new();
        for (st, t) in &job.pipeline.timers.seconds {
            let t0 = before.seconds.iter().find(|e| e.0 == *st).map_or(0.0, |e| e.1);
            stages.push((st.name().to_string(), t - t0));
        }
        let step_seconds: f64 = stages.iter().map(|s| s.1).sum();
        let stages =
            stages.into_iter().map(|(stage, s)| StageRate { stage, seconds: s, mps: work / s.max(1e-12) * 1e-6, share: s / step_seconds.max(1e-12) }).collect();
        Ok(SceneResult {
            kind: if wet { "wet" } else { "dry" }.into(),
            particles: n,
            interactions: job.state.interactions.len(),
            threads: rayon::current_num_threads(),
            steps: done,
            setup_seconds,
            step_seconds,
            wall_seconds,
            cpu_seconds,
            mps: work / step_seconds.max(1e-12) * 1e-6,
            stages,
        })
    })?
}

/// Everything `mesofrac bench` measured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchReport {
    pub machine: Machine,
    pub version: String,
    pub size: usize,
    pub scenes: Vec<SceneResult>,
}

/// Runs the bench; `on_scene` sees each scene as soon as it is timed.
pub fn bench(o: &BenchOptions, mut on_scene: impl FnMut(&SceneResult) -> Result<()>) -> Result<BenchReport> {
    if o.size < 1000 {
        return Err(Error::input(format!("--size {}; allowed: at least 1000 particles", o.size)));
    }
    let machine = Machine::detect();
    let mut scenes = Vec::new();
    for wet in [false, true] {
        if (wet && o.wet) || (!wet && o.dry) {
            let r = bench_scene(o, wet)?;
            on_scene(&r)?;
            scenes.push(r);
        }
    }
    Ok(BenchReport { machine, version: env!("CARGO_PKG_VERSION").into(), size: o.size, scenes })
}

/// The human-readable table of one scene.
pub fn render_scene(r: &SceneResult) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let _ = writeln!(
        o,
        "{} standard scene: {} particles, {} interactions, {} thread{}, {} steps (setup {:.1} s)",
        r.kind,
        r.particles,
        r.interactions,
        r.threads,
        if r.threads == 1 { "" } else { "s" },
        r.steps,
        r.setup_seconds
    );
    let _ = writeln!(o, "  {:<13} {:>9} {:>7} {:>14}", "stage", "seconds", "share", "M p-steps/s");
    for s in &r.stages {
        let _ = writeln!(o, "  {:<13} {:>9.4} {:>6.1}% {:>14.2}", s.stage, s.seconds, 100.0 * s.share, s.mps);
    }
    let _ = writeln!(o, "  {:<13} {:>9.4} {:>6.1}% {:>14.2}", "total", r.step_seconds, 100.0, r.mps);
    let _ = writeln!(o, "  wall {:.3} s with output, process CPU {:.3} s", r.wall_seconds, r.cpu_seconds);
    o
}
