//! `mesofrac accuracy`: what accuracy costs in time. One numerics knob at a time is moved along
//! its ladder away from a fine reference setting of the same scene and specimen; each case is
//! an ordinary run (a child `mesofrac run`, so its wall time and peak memory are its own), and
//! the errors in f_c, strain at peak, modulus and pore pressures against the reference are
//! tabulated against wall time, steps and memory (`accuracy.csv`, `accuracy.md`, `pareto.png`).
//!
//! The reference setting is the "reference" preset (`crate::presets::REFERENCE`) with physical
//! masses (density scaling 1) and the estimated time step; outputs are cut to what the study
//! reads (no pictures, no intermediate hashes or snapshots), which does not change the physics.
//! Fracture is chaotic: a time step shorter by a relative 1e-4 changes f_c by about as much
//! as the knobs do. The study shows that noise floor, and `--repeats K` runs every case as K
//! realizations (realization j has dt_safety x (1 - j 1e-4), `REALIZATION_STEP`) and compares
//! means, so that knob effects smaller than the scatter of one run can be told from it.
//!
//! Runs live in `DIR/cases/`: `<run>.toml` (the exact input), `<run>/` (the run directory),
//! `<run>.case.json` (status, wall time, memory). A run with a record is finished and is not
//! redone; a record whose scene no longer matches is refused unless `--force`.
//!
//! `--scaling` (module `scaling`) measures ns per particle-step of the standard scene from 5k
//! to 500k particles instead.

pub mod knobs;
pub mod report;
pub mod runner;
pub mod scaling;

use crate::error::{Error, Result};
use crate::output::atomic_write;
use crate::presets::Preset;
use crate::scene::Scene;
use knobs::Knob;
use runner::{CasePaths, CaseRecord};
use std::path::{Path, PathBuf};

/// Options of `mesofrac accuracy SCENE`.
#[derive(Clone, Debug)]
pub struct Options {
    pub out: PathBuf,
    /// `--knobs` (None = all knobs, default ladders).
    pub knobs: Option<String>,
    /// Cases run side by side.
    pub jobs: usize,
    /// `--threads` of each case; 0 = the cores divided by `jobs` (at least 1).
    pub threads: usize,
    /// Realizations per case (1 = one run each, plus a noise-floor run of the reference).
    pub repeats: u64,
    /// Redo finished cases.
    pub force: bool,
    /// The `mesofrac` executable that runs the cases.
    pub exe: PathBuf,
}

/// Id of the noise-floor case (with one realization per case): the reference with its time
/// step shortened by a relative `REALIZATION_STEP`. Fracture is chaotic, so this alone moves f_c by as
/// much as a real knob does; a knob's error below the noise is not a measured effect of it.
/// (Moving one coordinate by one ulp is not enough: on the small specimen such a kick was
/// rounded away and left f_c unchanged, while a 1e-9 change of every step moved it.)
pub const NOISE: &str = "noise";

/// Relative change of `dt_safety` between two realizations of a case: far below any
/// discretisation effect (eight realizations span 0.07 % of dt; halving dt moves f_c less than
/// one run scatters, docs/accuracy.md), large enough that the realizations scatter as far as
/// fracture does. It was 1e-9 until the fluid study of docs/accuracy.md section 2 ("How large
/// a perturbation a realization needs"): on the 20 mm wet specimen eight 1e-9 realizations
/// scattered by 1.1 % in f_c and stayed on one branch of the fracture, while harmless setting
/// changes moved the mean by -6 to +6 %; with 1e-4 they scatter by 4.7 %, as far as the
/// settings do, and the default's difference to the reference became +1.0 % +- 2.0 %.
pub const REALIZATION_STEP: f64 = 1e-4;

/// One case of the study: a setting, run as one or more realizations.
#[derive(Clone, Debug)]
pub struct Case {
    /// `reference`, `noise` or `knob=value`.
    pub id: String,
    /// None for the reference and the noise floor.
    pub knob: Option<Knob>,
    pub value: String,
    /// The knob value is the reference's own: the case is the reference.
    pub is_reference: bool,
    /// Realizations (file-system name, exact scene text): realization j has `dt_safety`
    /// times 1 - j `REALIZATION_STEP`, so that chaos averages out of the mean.
    pub runs: Vec<(String, String)>,
}

/// The reference setting of a scene: the "reference" preset, physical masses (no density
/// scaling of either kind), the estimated step; curve rows every 10 steps (the modulus is read
/// from them); no pictures, hashes or snapshots beyond the final state; paths made absolute.
/// Outputs do not change the physics.
pub fn reference_scene(base: &Scene) -> Scene {
    let mut s = base.clone();
    s.numerics.preset = Preset::Reference;
    s.numerics.apply_preset(&[]);
    s.numerics.density_scaling = 1.0;
    s.numerics.adaptive_dt_gain = 1.0;
    s.numerics.dt = 0.0;
    s.numerics.debug_perturb_step = 0;
    s.output.every = s.output.every.min(10);
    s.output.hash_every = 0;
    s.output.snapshot_every = 0;
    s.output.pictures = false;
    s.output.vtk_every = 0;
    let abs = |p: &PathBuf| {
        let r = base.resolve(p);
        std::fs::canonicalize(&r).unwrap_or(r)
    };
    s.specimen.from_csv = s.specimen.from_csv.as_ref().map(abs);
    s.specimen.from_image = s.specimen.from_image.as_ref().map(abs);
    s
}

/// Realizations of a case scene: (file-system name, scene text) for j in `first..first + n`.
fn realizations(s: &Scene, dir_name: &str, label: &str, first: u64, n: u64) -> Result<Vec<(String, String)>> {
    (first..first + n)
        .enumerate()
        .map(|(k, j)| {
            let mut v = s.clone();
            v.numerics.dt_safety *= 1.0 - j as f64 * REALIZATION_STEP;
            v.name = if j == 0 { format!("{} | accuracy {label}", s.name) } else { format!("{} | accuracy {label}, realization {j}", s.name) };
            let text = v.to_toml()?;
            // what the child will read must be what was validated here
            Scene::parse(&text, label).map_err(|e| prefixed(&format!("--knobs {label}"), e))?;
            Ok((if k == 0 { dir_name.to_string() } else { format!("{dir_name}_r{j}") }, text))
        })
        .collect()
}

/// The cases of a plan, `repeats` realizations each: the reference (and, with one
/// realization, the noise floor) first, then each knob's ladder in order.
pub fn cases(base: &Scene, plan: &knobs::Plan, repeats: u64) -> Result<Vec<Case>> {
    if repeats == 0 {
        return Err(Error::input("--repeats 0; allowed: at least 1"));
    }
    let reference = reference_scene(base);
    let mut out = vec![Case {
        id: "reference".into(),
        knob: None,
        value: String::new(),
        is_reference: true,
        runs: realizations(&reference, "reference", "reference", 0, repeats)?,
    }];
    if repeats == 1 {
        out.push(Case {
            id: NOISE.into(),
            knob: None,
            value: format!("dt x (1 - {REALIZATION_STEP:e})"),
            is_reference: false,
            runs: realizations(&reference, NOISE, NOISE, 1, 1)?,
        });
    }
    for (knob, values, _) in plan {
        for v in values {
            let id = format!("{}={v}", knob.name());
            let mut s = reference.clone();
            knob.apply(&mut s, v)?;
            s.validate().map_err(|e| prefixed(&format!("--knobs {id}"), e))?;
            let is_reference = s == reference;
            let runs = if is_reference { Vec::new() } else { realizations(&s, &format!("{}_{v}", knob.name()), &id, 0, repeats)? };
            out.push(Case { id, knob: Some(*knob), value: v.clone(), is_reference, runs });
        }
    }
    Ok(out)
}

/// An input error with `what` in front of its message.
fn prefixed(what: &str, e: Error) -> Error {
    match e {
        Error::Input(m) => Error::Input(format!("{what}: {m}")),
        other => other,
    }
}

/// Runs the study of a scene file; returns the table rows.
pub fn accuracy(scene_path: &Path, opts: &Options) -> Result<Vec<report::Row>> {
    let base = Scene::load(scene_path)?;
    let plan = knobs::plan(opts.knobs.as_deref(), &base)?;
    let cases = cases(&base, &plan, opts.repeats)?;
    if opts.jobs == 0 {
        return Err(Error::input("--jobs 0; allowed: at least 1"));
    }
    let dir = opts.out.join("cases");
    std::fs::create_dir_all(&dir).map_err(|e| Error::io(&dir, e))?;
    let mut todo = Vec::new();
    for c in &cases {
        for (name, text) in &c.runs {
            let p = CasePaths::new(&dir, name);
            let old = std::fs::read_to_string(&p.scene).ok();
            if old.as_deref().is_some_and(|t| t != text) && p.finished().is_some() && !opts.force {
                return Err(Error::input(format!(
                    "{}: holds a case {name} of another scene or setting; use another --out, or --force to redo it",
                    opts.out.display()
                )));
            }
            if old.as_deref() != Some(text.as_str()) {
                atomic_write(&p.scene, text.as_bytes())?;
            }
            if opts.force || p.finished().is_none() {
                todo.push((name.clone(), p));
            }
        }
    }
    let threads = if opts.threads > 0 {
        opts.threads
    } else {
        let cores = std::thread::available_parallelism().map_or(1, |n| n.get());
        (cores / opts.jobs).max(1)
    };
    run_all(&opts.exe, &todo, opts.jobs, threads)?;
    let rows = report::collect(&cases, &dir)?;
    report::write(&opts.out, &base, &rows, opts.repeats)?;
    Ok(rows)
}

/// Runs the pending cases, `jobs` at a time, in plan order; after an error (an interrupted
/// case, say) no further case starts.
fn run_all(exe: &Path, todo: &[(String, CasePaths)], jobs: usize, threads: usize) -> Result<()> {
    let next = std::sync::atomic::AtomicUsize::new(0);
    let failed = std::sync::atomic::AtomicBool::new(false);
    let results: Vec<Result<()>> = std::thread::scope(|sc| {
        let workers: Vec<_> = (0..jobs.min(todo.len()).max(1))
            .map(|_| {
                sc.spawn(|| -> Result<()> {
                    loop {
                        if failed.load(std::sync::atomic::Ordering::SeqCst) {
                            return Ok(());
                        }
                        let k = next.fetch_add(1, std::sync::atomic::Ordering::SeqCst);
                        let Some((id, p)) = todo.get(k) else { return Ok(()) };
                        crate::warnln!("accuracy: case {}/{}: {id} ...", k + 1, todo.len());
                        let r: CaseRecord = runner::run_case(exe, id, p, threads).inspect_err(|_| failed.store(true, std::sync::atomic::Ordering::SeqCst))?;
                        crate::warnln!("accuracy: {id}: {} in {:.1} s, {:.0} MiB", r.status, r.wall_seconds, r.max_rss_kib as f64 / 1024.0);
                    }
                })
            })
            .collect();
        workers.into_iter().map(|w| w.join().unwrap_or_else(|_| Err(Error::check("a case worker panicked")))).collect()
    });
    results.into_iter().collect()
}
