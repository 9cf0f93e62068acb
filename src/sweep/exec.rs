//! Local execution of a sweep: N cases at once with the threads split between them, a
//! progress bar over the whole sweep, finished cases skipped and half-finished ones resumed.
//!
//! Each case is an ordinary run ([`crate::run::run_scene`] or [`crate::run::resume`]) in its
//! own rayon pool, so its bits do not depend on how many cases run beside it or on its thread
//! count. A case that fails leaves `error.txt` in its directory; the other cases go on.
//!
//! A case is finished when its final snapshot says so (`counters.finished`, the mark `run
//! --resume` itself goes by) and summary.json is that final state's. A run stopped early (SIGINT, SIGTERM,
//! `--steps`) also writes final.mfs and summary.json, unfinished: such a case is resumed, not
//! skipped. After SIGINT or SIGTERM (see [`crate::interrupt`]) the running cases stop at the
//! end of their step with their records written, and no further case starts.

use super::plan::Expanded;
use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::replay::snapshot;
use crate::run::{self, RunDir, RunOptions};
use crate::scene::{FluidModel, Scene};
use crate::warnln;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::mpsc;
use std::time::Instant;

/// Options of a local sweep.
#[derive(Clone, Debug)]
pub struct ExecOptions {
    /// Cases run at once (>= 1).
    pub jobs: usize,
    /// Threads in total, split evenly between the jobs (0 = all cores).
    pub threads: usize,
    /// Redo finished cases.
    pub force: bool,
    /// No per-case lines.
    pub quiet: bool,
    /// Draw a progress bar (callers pass true only on a terminal).
    pub progress: bool,
}

/// What was found in a case directory.
#[derive(Clone, Debug, PartialEq)]
pub enum Status {
    /// Finished: a final snapshot marked finished, and its summary.json.
    Done,
    /// A resumable run: the step of its last snapshot.
    Partial(u64),
    /// Nothing usable: start from scratch.
    Fresh,
}

/// What happened to a case.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    Skipped,
    Ran,
    /// Continued from the snapshot at this step.
    Resumed(u64),
    /// Stopped by this signal at the end of this step, records written; resumable.
    Interrupted {
        step: u64,
        signal: i32,
    },
    Failed(String),
}

/// How far the run in a directory got, from its snapshots alone.
#[derive(Clone, Debug, PartialEq)]
pub enum Progress {
    /// final.mfs is marked finished; its state hash (hex).
    Finished(String),
    /// final.mfs of a run stopped early (a signal, `--steps`): the step it resumes from.
    Stopped(u64),
    /// No final.mfs; the step of the last `snap_*.mfs`.
    Snapshot(u64),
    /// final.mfs cannot be read (damaged, or another format).
    Damaged,
    /// No snapshot.
    Nothing,
}

/// Reads the completion mark of the run in `dir` (its final snapshot's `counters.finished`).
pub fn progress(dir: &Path) -> Progress {
    let rd = RunDir::new(dir);
    let last = rd.snapshots().last().map(|s| s.0);
    if !rd.final_snapshot().exists() {
        return last.map_or(Progress::Nothing, Progress::Snapshot);
    }
    match snapshot::read(&rd.final_snapshot()) {
        Ok((h, st)) if st.counters.finished != 0 => Progress::Finished(snapshot::hash_hex(&h)),
        Ok((_, st)) => Progress::Stopped(st.counters.step.max(last.unwrap_or(0))),
        Err(_) => Progress::Damaged,
    }
}

/// Directory of case `id` in sweep directory `out`.
pub fn case_dir(out: &Path, id: &str) -> PathBuf {
    out.join("cases").join(id)
}

/// The summary.json of `dir` if it is that of the final state with hash `final_hash` (a run
/// stopped while finishing a resumed run leaves the summary of the earlier, interrupted part).
pub fn summary_of(dir: &Path, final_hash: &str) -> Option<serde_json::Value> {
    let text = std::fs::read_to_string(dir.join("summary.json")).ok()?;
    let v: serde_json::Value = serde_json::from_str(&text).ok()?;
    (v["final_state_hash"].as_str() == Some(final_hash)).then_some(v)
}

/// Classifies a case directory; a directory holding another scene's run is an input error.
pub fn status(dir: &Path, text: &str) -> Result<Status> {
    let rd = RunDir::new(dir);
    match std::fs::read_to_string(rd.scene()) {
        Ok(stored) if stored != text => {
            return Err(Error::input(format!("{}: holds a run of another scene than this sweep's case; remove it or pass --force", dir.display())));
        }
        Ok(_) => {}
        Err(_) => return Ok(Status::Fresh),
    }
    Ok(match progress(dir) {
        Progress::Finished(h) if summary_of(dir, &h).is_some() => Status::Done,
        // a finished final state without its summary (the run stopped while finishing) or a
        // damaged one: redo the case
        Progress::Finished(_) | Progress::Damaged | Progress::Nothing => Status::Fresh,
        // stopped early (its summary.json, if any, says why) or killed: resume
        Progress::Stopped(step) | Progress::Snapshot(step) => Status::Partial(step),
    })
}

/// Runs one case to its end (fresh, resumed, or skipped when finished).
pub fn run_case(dir: &Path, scene: &Scene, text: &str, threads: usize, force: bool) -> Result<Outcome> {
    if force && dir.exists() {
        std::fs::remove_dir_all(dir).map_err(|e| Error::io(dir, e))?;
    }
    let st = status(dir, text)?;
    let opts = RunOptions { out: dir.to_path_buf(), threads, force: true, ..Default::default() };
    let result = match st {
        Status::Done => return Ok(Outcome::Skipped),
        Status::Partial(step) => run::resume(dir, &opts).map(|s| (s, Outcome::Resumed(step))),
        Status::Fresh => run::run_scene(scene.clone(), text.to_string(), &opts).map(|s| (s, Outcome::Ran)),
    };
    let result = result.map(|(s, o)| match s.signal {
        Some(signal) => Outcome::Interrupted { step: s.steps, signal },
        None => o,
    });
    let err = dir.join("error.txt");
    match result {
        Ok(o) => {
            if err.exists() {
                std::fs::remove_file(&err).map_err(|e| Error::io(&err, e))?;
            }
            Ok(o)
        }
        Err(e) => {
            std::fs::create_dir_all(dir).map_err(|e| Error::io(dir, e))?;
            atomic_write(&err, format!("{e}\n").as_bytes())?;
            Ok(Outcome::Failed(e.to_string()))
        }
    }
}

/// Rough cost of a case in particle-steps (only for the progress bar's ETA): particles from
/// the specimen area, steps from max_strain / (rate dt) with dt from the smallest particle (at
/// the density-scaled mass), a factor 2.5 for pore fluid.
pub fn work_estimate(s: &Scene) -> f64 {
    let sp = &s.specimen;
    let r = 0.5 * (sp.radius_min + sp.radius_max);
    let particles = 0.85 * sp.width * sp.height / (std::f64::consts::PI * r * r);
    let m = &s.materials.mortar;
    let dt = if s.numerics.dt > 0.0 { s.numerics.dt } else { s.numerics.dt_safety * sp.radius_min * (4.2 * s.particle_density() / (4.0 * m.young)).sqrt() };
    let mut steps = s.loading.max_strain / (s.loading.strain_rate * dt);
    if s.loading.max_steps > 0 {
        steps = steps.min(s.loading.max_steps as f64);
    }
    let wet = if s.fluid.model == FluidModel::None { 1.0 } else { 2.5 };
    (particles * steps * wet).max(1.0)
}

enum Event {
    Started,
    Finished(usize, Outcome, f64),
}

/// Threads per case: the total split evenly, at least one.
pub fn threads_per_case(total: usize, jobs: usize) -> usize {
    let total = if total == 0 { std::thread::available_parallelism().map_or(1, |n| n.get()) } else { total };
    (total / jobs.max(1)).max(1)
}

/// Runs the cases `which` (plan indices); returns each one's outcome, in plan order.
pub fn run_cases(out: &Path, ex: &Expanded, which: &[usize], o: &ExecOptions) -> Result<Vec<(usize, Outcome)>> {
    let mut done = Vec::new();
    let mut todo = Vec::new();
    for &k in which {
        let c = &ex.plan.cases[k];
        let dir = case_dir(out, &c.id);
        if !o.force && status(&dir, &ex.scenes[k].1)? == Status::Done {
            done.push((k, Outcome::Skipped));
        } else {
            todo.push(k);
        }
    }
    if !done.is_empty() && !o.quiet {
        warnln!("sweep: {} of {} cases already finished (kept)", done.len(), which.len());
    }
    // longest first: a better packing of the jobs; the results do not depend on the order
    let weight: Vec<f64> = ex.scenes.iter().map(|(s, _)| work_estimate(s)).collect();
    todo.sort_by(|a, b| weight[*b].total_cmp(&weight[*a]).then(a.cmp(b)));
    let jobs = o.jobs.clamp(1, todo.len().max(1));
    let threads = threads_per_case(o.threads, jobs);
    let total: f64 = todo.iter().map(|&k| weight[k]).sum();
    let scale = 1e6 / total.max(1e-300);
    let bar = o.progress.then(|| bar(1_000_000));
    let say = |line: String| match &bar {
        Some(b) => b.println(line),
        None if !o.quiet => warnln!("{line}"),
        None => {}
    };
    let next = AtomicUsize::new(0);
    let (tx, rx) = mpsc::channel::<Event>();
    let mut finished = Vec::new();
    std::thread::scope(|s| -> Result<()> {
        for _ in 0..jobs {
            let tx = tx.clone();
            let (next, todo) = (&next, &todo);
            s.spawn(move || {
                // after SIGINT / SIGTERM no further case starts
                while crate::interrupt::pending().is_none() {
                    let j = next.fetch_add(1, Ordering::SeqCst);
                    let Some(&k) = todo.get(j) else { break };
                    let _ = tx.send(Event::Started);
                    let t0 = Instant::now();
                    let c = &ex.plan.cases[k];
                    let (scene, text) = &ex.scenes[k];
                    let r = run_case(&case_dir(out, &c.id), scene, text, threads, o.force).unwrap_or_else(|e| Outcome::Failed(e.to_string()));
                    let _ = tx.send(Event::Finished(k, r, t0.elapsed().as_secs_f64()));
                }
            });
        }
        drop(tx);
        let (mut running, mut work) = (0usize, 0.0f64);
        for ev in rx {
            match ev {
                Event::Started => running += 1,
                Event::Finished(k, r, wall) => {
                    running -= 1;
                    work += weight[k];
                    say(describe(&ex.plan.cases[k], k, ex.plan.cases.len(), &r, wall));
                    finished.push((k, r));
                }
            }
            if let Some(b) = &bar {
                b.set_position((work * scale) as u64);
                b.set_message(format!("{}/{} cases done, {running} running, {threads} thread(s) per case", finished.len(), todo.len()));
            }
        }
        Ok(())
    })?;
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    done.extend(finished);
    done.sort_by_key(|(k, _)| *k);
    Ok(done)
}

fn describe(c: &super::plan::Case, k: usize, n: usize, r: &Outcome, wall: f64) -> String {
    let what = match r {
        Outcome::Skipped => "already finished".to_string(),
        Outcome::Ran => format!("done in {wall:.1} s"),
        Outcome::Resumed(step) => format!("resumed from step {step}, done in {wall:.1} s"),
        Outcome::Interrupted { step, signal } => {
            format!("interrupted by {} at step {step} after {wall:.1} s (rerun the sweep to resume it)", crate::interrupt::name(*signal))
        }
        Outcome::Failed(m) => format!("FAILED after {wall:.1} s: {m}"),
    };
    format!("sweep: case {k} of {n} ({}): {what}", c.id)
}

fn bar(len: u64) -> indicatif::ProgressBar {
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {percent:>3}% of the work  {msg}  eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b
}
