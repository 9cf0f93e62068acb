//! `mesofrac accuracy --scaling`: the cost of a step against specimen size. For each size the
//! standard scene (`crate::builders::standard_scene_text`, the reference specimen's make-up
//! on a larger or smaller square) is built, a few warm-up steps are taken, then a fixed number
//! of steps is timed; the result is ns per particle-step, dry and wet, per thread count
//! (`scaling.csv`, `scaling.md`, `scaling.png`). Setup (specimen generation, bonds, the first
//! pore network) is timed apart.

use crate::builders;
use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::output::plot::{self, PlotSpec, Series, Style};
use crate::run::{Job, with_threads};
use crate::scene::Scene;
use std::path::Path;
use std::time::Instant;

/// Options of the scaling curve.
#[derive(Clone, Debug)]
pub struct Options {
    pub out: std::path::PathBuf,
    /// Target particle counts, dry.
    pub sizes: Vec<usize>,
    /// Target particle counts, wet (two-phase, saturated).
    pub wet_sizes: Vec<usize>,
    pub threads: Vec<usize>,
    /// Particle-steps timed per point (steps = this / particles, at least 20).
    pub work: f64,
}

/// Default sizes of the curve.
pub const SIZES: [usize; 6] = [5_000, 20_000, 50_000, 100_000, 200_000, 500_000];

/// One point of the curve.
#[derive(Clone, Debug, PartialEq)]
pub struct Point {
    pub wet: bool,
    pub particles: usize,
    pub threads: usize,
    pub steps: u64,
    /// Setup wall time [s] (specimen, state, pore network).
    pub setup_seconds: f64,
    /// Wall time of the timed steps [s].
    pub step_seconds: f64,
    pub ns_per_particle_step: f64,
    /// Share of the step time in the fluid stages [-].
    pub fluid_share: f64,
    /// One-minute load average of the machine when the point started (`/proc/loadavg`; NaN
    /// where it cannot be read): the curve is wall-clock, so a shared machine shows in it.
    pub load: f64,
}

/// The one-minute load average, NaN where unknown.
fn load_average() -> f64 {
    std::fs::read_to_string("/proc/loadavg").ok().and_then(|t| t.split_whitespace().next().and_then(|v| v.parse().ok())).unwrap_or(f64::NAN)
}

/// Measures one point.
pub fn measure(scene: &Scene, text: &str, threads: usize, work: f64) -> Result<Point> {
    let load = load_average();
    with_threads(threads, || -> Result<Point> {
        let t0 = Instant::now();
        let mut job = Job::start(scene.clone(), text.to_string())?;
        let n = job.state.particles.len();
        let warm = 5;
        job.advance(Some(warm), |_| {})?;
        let setup_seconds = t0.elapsed().as_secs_f64();
        let steps = ((work / n as f64).ceil() as u64).max(20);
        let fluid0 = fluid_seconds(&job);
        let total0 = job.pipeline.timers.total();
        let t1 = Instant::now();
        job.advance(Some(warm + steps), |_| {})?;
        let step_seconds = t1.elapsed().as_secs_f64();
        let fluid = fluid_seconds(&job) - fluid0;
        let total = job.pipeline.timers.total() - total0;
        Ok(Point {
            wet: job.wet(),
            particles: n,
            threads,
            steps,
            setup_seconds,
            step_seconds,
            ns_per_particle_step: step_seconds * 1e9 / (steps as f64 * n as f64),
            fluid_share: if total > 0.0 { fluid / total } else { 0.0 },
            load,
        })
    })?
}

fn fluid_seconds(job: &Job) -> f64 {
    job.pipeline.timers.seconds.iter().filter(|(s, _)| s.name().starts_with("fluid")).map(|(_, t)| t).sum()
}

/// Runs the curve and writes its files.
pub fn scaling(o: &Options) -> Result<Vec<Point>> {
    std::fs::create_dir_all(&o.out).map_err(|e| Error::io(&o.out, e))?;
    let mut points = Vec::new();
    let plan: Vec<(bool, usize)> = o.sizes.iter().map(|&n| (false, n)).chain(o.wet_sizes.iter().map(|&n| (true, n))).collect();
    for (wet, n) in plan {
        let text = builders::standard_scene_text(n, wet, 42);
        let scene = Scene::parse(&text, "standard scene")?;
        for &t in &o.threads {
            let p = measure(&scene, &text, t, o.work)?;
            crate::warnln!(
                "scaling: {} {} particles, {} thread(s): {:.1} ns per particle-step ({} steps in {:.2} s; setup {:.1} s)",
                if wet { "wet" } else { "dry" },
                p.particles,
                t,
                p.ns_per_particle_step,
                p.steps,
                p.step_seconds,
                p.setup_seconds
            );
            points.push(p);
            write(&o.out, &points)?;
        }
    }
    Ok(points)
}

fn write(out: &Path, points: &[Point]) -> Result<()> {
    let mut csv = String::from("kind,particles,threads,steps,setup_seconds,step_seconds,ns_per_particle_step,fluid_share,load_average\n");
    let mut md = String::from(
        "| kind | particles | threads | steps | setup s | steps s | ns per particle-step | fluid share | load average |\n|---|---|---|---|---|---|---|---|---|\n",
    );
    for p in points {
        let kind = if p.wet { "wet" } else { "dry" };
        csv.push_str(&format!(
            "{kind},{},{},{},{:.3},{:.3},{:.2},{:.3},{:.2}\n",
            p.particles, p.threads, p.steps, p.setup_seconds, p.step_seconds, p.ns_per_particle_step, p.fluid_share, p.load
        ));
        md.push_str(&format!(
            "| {kind} | {} | {} | {} | {:.1} | {:.2} | {:.1} | {:.0} % | {:.1} |\n",
            p.particles,
            p.threads,
            p.steps,
            p.setup_seconds,
            p.step_seconds,
            p.ns_per_particle_step,
            100.0 * p.fluid_share,
            p.load
        ));
    }
    atomic_write(&out.join("scaling.csv"), csv.as_bytes())?;
    atomic_write(&out.join("scaling.md"), md.as_bytes())?;
    let p = out.join("scaling.png");
    scaling_plot(points).save_png(&p).map_err(|e| Error::io(&p, e))
}

/// ns per particle-step against particles, log-log (log10 on the y axis), one series per
/// (dry/wet, threads). One function, so that a new plotting back end replaces only it.
pub fn scaling_plot(points: &[Point]) -> crate::output::raster::Canvas {
    let mut keys: Vec<(bool, usize)> = points.iter().map(|p| (p.wet, p.threads)).collect();
    keys.sort();
    keys.dedup();
    let series = keys
        .iter()
        .enumerate()
        .map(|(k, &(wet, t))| {
            let mut pts: Vec<(f64, f64)> =
                points.iter().filter(|p| p.wet == wet && p.threads == t).map(|p| (p.particles as f64, p.ns_per_particle_step.log10())).collect();
            pts.sort_by(|a, b| a.0.total_cmp(&b.0));
            Series {
                label: format!("{}, {t} thread{}", if wet { "wet" } else { "dry" }, if t == 1 { "" } else { "s" }),
                points: pts,
                color: plot::PALETTE[k % plot::PALETTE.len()],
                style: Style::LinePoints,
            }
        })
        .collect();
    let spec = PlotSpec {
        title: "cost of a step against specimen size (standard scene)".into(),
        x_label: "particles".into(),
        y_label: "log10 (ns per particle-step)".into(),
        series,
        markers: Vec::new(),
        log_x: true,
        y_min_zero: false,
    };
    plot::line_plot(&spec, 1000, 700)
}
