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
//!
//! With several thread counts (`--threads 1,2`) each count gets its own pool and its own copy
//! of the scene, and the copies take turns: the timed steps are cut into [`ROUNDS`] rounds,
//! and in each round every count advances its copy by one block of steps (the order reversed
//! every other round). A machine whose speed drifts over minutes (a shared virtual machine)
//! then slows every count alike, and the rate of each count over the first one (`scaling`) is
//! taken from the same minutes; the spread of the per-round ratios says how far to trust it.
//! At the end every copy must hold the same state hash (the thread count changes no bit), or
//! the bench fails.

use crate::builders;
use crate::error::{Error, Result};
use crate::profile::{Machine, process_cpu_seconds};
use crate::run::{Job, thread_pool};
use crate::scene::Scene;
use std::time::Instant;

/// Options of `mesofrac bench`.
#[derive(Clone, Debug)]
pub struct BenchOptions {
    /// Target particle count of the standard scene.
    pub size: usize,
    /// Worker threads (0 = all cores), one run of each count; with more than one, the runs
    /// take turns (module header) and the rates are compared with the first count's.
    pub threads: Vec<usize>,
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
        BenchOptions { size: 17_120, threads: vec![1], steps: None, warmup: 200, dry: true, wet: true, seed: 42 }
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
    /// The state hash after the timed steps (the same for every thread count and build that
    /// computes the same bits).
    pub state_hash: String,
}

/// Rounds into which the timed steps are cut when several thread counts take turns.
pub const ROUNDS: u64 = 10;

/// The rate of one thread count over the first count's, on one scene.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Scaling {
    pub kind: String,
    /// The first count (the base) and this one.
    pub base_threads: usize,
    pub threads: usize,
    /// Rate (stage timers) over the base's rate, over all timed steps [-].
    pub speedup: f64,
    /// The same ratio per round: smallest, median (the upper one of an even count) and
    /// largest [-]; NaN when no round timed a step.
    pub round_min: f64,
    pub round_median: f64,
    pub round_max: f64,
    /// Rounds that timed steps (fewer than [`ROUNDS`] when the loading ended first).
    pub rounds: usize,
}

/// One copy of the scene on its own pool, and what its timed steps took.
struct Timed {
    pool: rayon::ThreadPool,
    job: Job,
    setup_seconds: f64,
    /// Per stage: seconds over the timed steps, in the order the stages were first timed.
    stages: Vec<(String, f64)>,
    wall_seconds: f64,
    cpu_seconds: f64,
    /// Stage-timer seconds of each round.
    rounds: Vec<f64>,
}

/// Builds, warms up and times one standard scene on every thread count of `o` (module
/// header): one result per count, and the scaling of each count after the first.
pub fn bench_scene(o: &BenchOptions, wet: bool) -> Result<(Vec<SceneResult>, Vec<Scaling>)> {
    if o.threads.is_empty() {
        return Err(Error::input("bench: no thread count given"));
    }
    let text = builders::standard_scene_text(o.size, wet, o.seed);
    let scene = Scene::parse(&text, "standard scene")?;
    let mut runs = Vec::new();
    for &t in &o.threads {
        let pool = thread_pool(t)?;
        let t0 = Instant::now();
        let job = pool.install(|| -> Result<Job> {
            let mut job = Job::start(scene.clone(), text.clone())?;
            job.advance(Some(o.warmup), |_| {})?;
            Ok(job)
        })?;
        let setup_seconds = t0.elapsed().as_secs_f64();
        runs.push(Timed { pool, job, setup_seconds, stages: Vec::new(), wall_seconds: 0.0, cpu_seconds: 0.0, rounds: Vec::new() });
    }
    let n = runs[0].job.state.particles.len();
    let steps = o.steps.unwrap_or(((2.0e7 / n as f64).ceil() as u64).max(20));
    // one block of all the steps for one count; ROUNDS blocks (or one a step) for several
    let rounds = if runs.len() == 1 { 1 } else { ROUNDS.min(steps) };
    let mut stop = None;
    for r in 0..rounds {
        // the loading may end first (a small specimen, many steps): every copy stops at the
        // same step, and the rounds after it would time nothing
        if runs[0].job.state.counters.step < o.warmup + steps * r / rounds {
            break;
        }
        let until = o.warmup + steps * (r + 1) / rounds;
        let order: Vec<usize> = if r % 2 == 0 { (0..runs.len()).collect() } else { (0..runs.len()).rev().collect() };
        for k in order {
            let run = &mut runs[k];
            let before = run.job.pipeline.timers.clone();
            let (w0, c0) = (Instant::now(), process_cpu_seconds());
            let job = &mut run.job;
            stop = run.pool.install(|| job.advance(Some(until), |_| {}))?;
            run.wall_seconds += w0.elapsed().as_secs_f64();
            run.cpu_seconds += process_cpu_seconds() - c0;
            let mut round = 0.0;
            for (st, t) in &run.job.pipeline.timers.seconds {
                let dt = t - before.seconds.iter().find(|e| e.0 == *st).map_or(0.0, |e| e.1);
                round += dt;
                match run.stages.iter_mut().find(|e| e.0 == st.name()) {
                    Some(e) => e.1 += dt,
                    None => run.stages.push((st.name().to_string(), dt)),
                }
            }
            run.rounds.push(round);
        }
    }
    let done = runs[0].job.state.counters.step - o.warmup;
    if done == 0 {
        return Err(Error::check(format!("bench: the standard scene stopped during the warm-up ({stop:?})")));
    }
    let kind = if wet { "wet" } else { "dry" };
    // each copy's state hashed once
    let hashes: Vec<String> = runs.iter().map(|r| r.job.state.hash()).collect();
    let hash = &hashes[0];
    if let Some(k) = hashes.iter().position(|h| h != hash) {
        return Err(Error::check(format!(
            "bench: the {kind} scene on {} threads ended at state {} against {} on {}: the thread count changed the result",
            runs[k].pool.current_num_threads(),
            &hashes[k][..12],
            &hash[..12],
            runs[0].pool.current_num_threads()
        )));
    }
    let work = n as f64 * done as f64;
    let results: Vec<SceneResult> = runs
        .iter()
        .map(|r| {
            let step_seconds: f64 = r.stages.iter().map(|s| s.1).sum();
            let stages = r
                .stages
                .iter()
                .map(|(stage, s)| StageRate { stage: stage.clone(), seconds: *s, mps: work / s.max(1e-12) * 1e-6, share: s / step_seconds.max(1e-12) })
                .collect();
            SceneResult {
                kind: kind.into(),
                particles: n,
                interactions: r.job.state.interactions.len(),
                threads: r.pool.current_num_threads(),
                steps: done,
                setup_seconds: r.setup_seconds,
                step_seconds,
                wall_seconds: r.wall_seconds,
                cpu_seconds: r.cpu_seconds,
                mps: work / step_seconds.max(1e-12) * 1e-6,
                stages,
                state_hash: hash.clone(),
            }
        })
        .collect();
    let base = &runs[0];
    let scaling = runs[1..]
        .iter()
        .zip(&results[1..])
        .map(|(r, res)| {
            // the base's time over this count's, round by round (the same steps in both)
            let mut ratios: Vec<f64> = base.rounds.iter().zip(&r.rounds).filter(|(b, t)| **b > 0.0 && **t > 0.0).map(|(b, t)| b / t).collect();
            ratios.sort_by(f64::total_cmp);
            let rounds = ratios.len();
            if ratios.is_empty() {
                ratios.push(f64::NAN);
            }
            Scaling {
                kind: kind.into(),
                base_threads: results[0].threads,
                threads: res.threads,
                speedup: res.mps / results[0].mps.max(1e-12),
                round_min: ratios[0],
                round_median: ratios[ratios.len() / 2],
                round_max: ratios[ratios.len() - 1],
                rounds,
            }
        })
        .collect();
    Ok((results, scaling))
}

/// Everything `mesofrac bench` measured.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct BenchReport {
    pub machine: Machine,
    pub version: String,
    pub size: usize,
    pub scenes: Vec<SceneResult>,
    /// With several thread counts: each count's rate over the first's, per scene.
    pub scaling: Vec<Scaling>,
}

/// The smallest standard scene the bench and the scaling curve take (particles).
pub const MIN_SIZE: usize = 1000;

/// Runs the bench; `on_scene` sees each scene's results (one per thread count) and scaling as
/// soon as they are timed.
pub fn bench(o: &BenchOptions, mut on_scene: impl FnMut(&[SceneResult], &[Scaling]) -> Result<()>) -> Result<BenchReport> {
    if o.size < MIN_SIZE {
        return Err(Error::input(format!("--size {}; allowed: at least {MIN_SIZE} particles", o.size)));
    }
    let machine = Machine::detect();
    let (mut scenes, mut scaling) = (Vec::new(), Vec::new());
    for wet in [false, true] {
        if (wet && o.wet) || (!wet && o.dry) {
            let (r, s) = bench_scene(o, wet)?;
            on_scene(&r, &s)?;
            scenes.extend(r);
            scaling.extend(s);
        }
    }
    Ok(BenchReport { machine, version: env!("CARGO_PKG_VERSION").into(), size: o.size, scenes, scaling })
}

/// The line of one count's scaling.
pub fn render_scaling(s: &Scaling) -> String {
    format!(
        "{} scene: {} threads run {:.2}x the rate of {} (per round {:.2}-{:.2}, median {:.2}, {} rounds); the same state hash at the end",
        s.kind, s.threads, s.speedup, s.base_threads, s.round_min, s.round_max, s.round_median, s.rounds
    )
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
