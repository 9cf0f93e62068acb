//! Driving a job to its end: `mesofrac run` from a scene ([`run`], [`run_scene`]) and the loop
//! a fresh and a resumed run share ([`drive`]: progress bar, profile trace, end-of-run warnings,
//! stage table).

use super::dir::{RunDir, check_out_dir};
use super::job::{Job, with_threads};
use crate::error::{Error, Result};
use crate::output::summary::Summary;
use crate::output::{atomic_write, pictures};
use crate::scene::Scene;
use crate::specimen;
use std::path::{Path, PathBuf};
use std::time::Instant;

/// Options of `mesofrac run`.
#[derive(Clone, Debug, Default)]
pub struct RunOptions {
    pub out: PathBuf,
    /// Worker threads; 0 = all cores.
    pub threads: usize,
    /// Stop after this many steps in total (profiling, tests).
    pub steps: Option<u64>,
    pub force: bool,
    /// Show a progress bar (only drawn on a terminal).
    pub progress: bool,
    /// Print the stage table at the end.
    pub verbose: bool,
    /// Stop cleanly on SIGINT / SIGTERM (the `run` command; see [`crate::interrupt`]).
    pub signals: bool,
    /// Limit of the particle-count estimate (`--max-particles`); 0 = the default
    /// [`crate::specimen::DEFAULT_MAX_PARTICLES`].
    pub max_particles: u64,
    /// Write `profile.json` (Chrome trace, [`crate::profile::trace`]).
    pub profile: Option<crate::profile::trace::TraceOptions>,
}

/// `mesofrac run SCENE --out DIR`.
pub fn run(scene_path: &Path, opts: &RunOptions) -> Result<Summary> {
    let text = crate::files::read_to_string(scene_path).map_err(|e| Error::input(format!("scene file {}: {e}", scene_path.display())))?;
    let mut scene = Scene::load(scene_path)?;
    scene.max_particles = opts.max_particles;
    run_scene(scene, text, opts)
}

/// Runs an already parsed scene; `text` is stored as the exact input of the run.
///
/// Order: the specimen and the initial state are built before the output directory is
/// touched (bad input writes nothing); then the directory's lock is taken (a second run into
/// it stops here, naming the first), the directory is checked again under the lock, and with
/// `--force` the outputs of an earlier run are removed before anything new is written.
pub fn run_scene(mut scene: Scene, text: String, opts: &RunOptions) -> Result<Summary> {
    check_out_dir(&opts.out, opts.force)?;
    if scene.max_particles == 0 {
        scene.max_particles = opts.max_particles;
    }
    let threads = opts.threads;
    let (sp, mut job) = with_threads(threads, || -> Result<_> {
        let sp = specimen::build(&scene)?;
        let job = Job::start_with(scene, text.clone(), &sp)?;
        Ok((sp, job))
    })??;
    // inputs are good: only now touch the output directory
    let dir = RunDir::new(&opts.out);
    let _lock = dir.prepare_fresh(opts.force, &text, threads, &job.scene)?;
    job.dir = Some(dir);
    if job.scene.output.pictures {
        pictures::specimen_picture(&opts.out.join("specimen.png"), &sp)?;
    }
    if opts.signals {
        crate::interrupt::install();
    }
    with_threads(threads, || drive(&mut job, opts))?
}

/// Steps a job to its end (step-0 records first for a fresh run), drawing the progress bar and
/// recording the profile trace, then writes the final records and warns about the pressure cap.
pub(super) fn drive(job: &mut Job, opts: &RunOptions) -> Result<Summary> {
    if job.state.counters.step == 0 && job.manifest.entries.is_empty() {
        job.record_start()?;
    }
    if let Some(n) = opts.steps
        && job.state.counters.step >= n
    {
        crate::warnln!("mesofrac: --steps {n} counts the steps in total, and the run is already at step {}: no step taken", job.state.counters.step);
    }
    let bar = progress_bar(job, opts.progress);
    let mut last_draw = Instant::now();
    let t_start = Instant::now();
    let s0 = job.state.counters.step;
    let mut trace = opts.profile.as_ref().map(|o| crate::profile::trace::Recorder::new(o, s0, job.scene.output.every));
    if let Some(t) = trace.as_mut() {
        job.pipeline.trace_window = Some((t.first, t.end));
        t.after_step(&job.state, &job.pipeline);
    }
    let stop = job.advance(opts.steps, |j| {
        if let Some(t) = trace.as_mut() {
            t.after_step(&j.state, &j.pipeline);
        }
        if let Some(b) = &bar
            && last_draw.elapsed().as_millis() >= 200
        {
            last_draw = Instant::now();
            let done = j.state.counters.step - s0;
            let rate = done as f64 / t_start.elapsed().as_secs_f64().max(1e-9);
            b.set_position(j.state.counters.step);
            b.set_message(format!(
                "strain {:.4}  stress {:.2} MPa  peak {:.2} MPa  {:.0} steps/s",
                j.pipeline.last.strain,
                j.pipeline.last.stress * 1e-6,
                j.state.counters.peak_stress * 1e-6,
                rate
            ));
        }
    });
    if let Some(b) = &bar {
        b.finish_and_clear();
    }
    let stop = stop?;
    let threads = rayon::current_num_threads();
    let summary = job.finish(&stop, threads)?;
    if let (Some(t), Some(d)) = (&trace, &job.dir) {
        job.pipeline.trace_window = None;
        let stages = serde_json::to_value(&summary.stage_seconds).unwrap_or_default();
        let spans = crate::spans::take();
        let text = t.render(&spans, &crate::profile::Machine::detect(), threads, &stages);
        atomic_write(&d.root.join("profile.json"), text.as_bytes())?;
        let table = crate::profile::summary::summarize(&spans, threads).markdown([t.first, t.end]);
        atomic_write(&d.root.join("profile_summary.md"), table.as_bytes())?;
        if job.state.counters.step <= t.first {
            crate::warnln!(
                "mesofrac: warning: the profile's window starts at step {} and the run ended at step {}: profile.json has no spans (lower --profile-from)",
                t.first,
                job.state.counters.step
            );
        }
    }
    if let (Some(cells), Some(rows)) = (summary.cells_at_pressure_cap, summary.curve_rows_at_pressure_cap)
        && (cells > 0 || rows > 0)
    {
        crate::warnln!(
            "mesofrac: warning: the pore pressure reached the 1 GPa cap of the closure ({cells} cells at the end, {rows} curve rows); pressures and fluid forces there are too low (see summary.json cells_at_pressure_cap)"
        );
    }
    if opts.verbose {
        crate::console::out(format_args!("{}", stage_table(&summary)))?;
    }
    Ok(summary)
}

/// The progress bar (None when off): length the steps to `loading.max_strain` at the current
/// time step, capped by `loading.max_steps`.
fn progress_bar(job: &Job, on: bool) -> Option<indicatif::ProgressBar> {
    if !on {
        return None;
    }
    let l = &job.pipeline.params.loading;
    let h = job.state.plates.height0();
    let est = (job.scene.loading.max_strain * h / (l.speed * job.state.counters.dt)).ceil() as u64;
    let len = job.scene.loading.max_steps;
    let len = if len > 0 { len.min(est) } else { est };
    let b = indicatif::ProgressBar::new(len);
    b.set_style(
        indicatif::ProgressStyle::with_template("[{elapsed_precise}] {bar:30} {pos}/{len} (max) {msg} eta {eta}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    b.set_position(job.state.counters.step);
    Some(b)
}

/// The per-stage wall time table (printed at the end of a run).
pub fn stage_table(s: &Summary) -> String {
    use std::fmt::Write as _;
    let mut o = String::new();
    let total: f64 = s.stage_seconds.values().sum();
    let _ = writeln!(o, "{:<12} {:>10} {:>7}", "stage", "seconds", "share");
    let mut rows: Vec<(&String, &f64)> = s.stage_seconds.iter().collect();
    rows.sort_by(|a, b| b.1.total_cmp(a.1).then(a.0.cmp(b.0)));
    for (name, t) in rows {
        let _ = writeln!(o, "{:<12} {:>10.3} {:>6.1}%", name, t, 100.0 * t / total.max(1e-12));
    }
    let _ = writeln!(o, "{:<12} {:>10.3}   (wall {:.3} s)", "total", total, s.wall_seconds);
    o
}
