//! The run driver: scene -> specimen -> state -> steps, with the outputs and the replay record.
//!
//! Run directory layout:
//! - `summary.json`, `curve.csv`, pictures (`*.png`);
//! - `replay/scene.toml` (the exact input), `replay/run.json` (threads), `replay/manifest.csv`
//!   (step, time_s, state_hash at `output.hash_every`), `replay/snap_<step>.mfs` snapshots at
//!   `output.snapshot_every` (and step 0), `replay/final.mfs`.
//!
//! Cadences are functions of the step count only. At every hash or snapshot step the state is
//! canonicalised (-0.0 -> 0.0, NaN is an error) before it is archived; the dynamics never depend
//! on the sign of a zero, so this does not change the physics.

pub mod bisect;
pub mod verify;

use crate::dem::monitor::Stop;
use crate::error::{Error, Result};
use crate::output::curve::{self, CurveRow};
use crate::output::summary::Summary;
use crate::output::{atomic_write, pictures};
use crate::pipeline::Pipeline;
use crate::replay::{manifest::Manifest, snapshot};
use crate::scene::Scene;
use crate::specimen;
use crate::state::State;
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

/// Paths of a run directory.
#[derive(Clone, Debug)]
pub struct RunDir {
    pub root: PathBuf,
}

impl RunDir {
    pub fn new(root: &Path) -> RunDir {
        RunDir { root: root.to_path_buf() }
    }
    pub fn replay(&self) -> PathBuf {
        self.root.join("replay")
    }
    pub fn scene(&self) -> PathBuf {
        self.replay().join("scene.toml")
    }
    pub fn manifest(&self) -> PathBuf {
        self.replay().join("manifest.csv")
    }
    pub fn snapshot(&self, step: u64) -> PathBuf {
        self.replay().join(format!("snap_{step:09}.mfs"))
    }
    pub fn final_snapshot(&self) -> PathBuf {
        self.replay().join("final.mfs")
    }
    pub fn curve(&self) -> PathBuf {
        self.root.join("curve.csv")
    }
    /// Snapshots present (step, path), ascending by step; `final.mfs` is included by its step.
    pub fn snapshots(&self) -> Vec<(u64, PathBuf)> {
        let mut v = Vec::new();
        if let Ok(rd) = std::fs::read_dir(self.replay()) {
            for e in rd.flatten() {
                let name = e.file_name().to_string_lossy().into_owned();
                if let Some(num) = name.strip_prefix("snap_").and_then(|s| s.strip_suffix(".mfs"))
                    && let Ok(step) = num.parse::<u64>()
                {
                    v.push((step, e.path()));
                }
            }
        }
        v.sort();
        v
    }
}

/// blake3 of the scene text (stored in every snapshot header).
pub fn scene_hash(text: &str) -> [u8; 32] {
    *blake3::hash(text.as_bytes()).as_bytes()
}

/// Runs `f` on a rayon pool with `threads` workers (0 = all cores).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().map_err(|e| Error::input(format!("--threads {threads}: {e}")))?;
    Ok(pool.install(f))
}

/// Fewest steps the loading may take to reach `loading.max_strain`: a time step larger than
/// that cannot resolve the loading (a stiffness or density far outside its range).
pub const MIN_LOADING_STEPS: f64 = 100.0;
/// Most steps a run without `loading.max_steps` may need to reach `loading.max_strain`
/// (10^12: days of computing at the fastest rates measured here).
pub const MAX_LOADING_STEPS: f64 = 1e12;

/// Refuses a time step that is zero, subnormal or non-finite, so large that the loading takes
/// fewer than [`MIN_LOADING_STEPS`] steps, or so small that an unlimited run would need more
/// than [`MAX_LOADING_STEPS`]. The message names the keys that set it.
pub fn check_time_step(scene: &Scene, state: &State) -> Result<()> {
    let dt = state.counters.dt;
    let keys = if scene.numerics.dt > 0.0 {
        "numerics.dt"
    } else {
        "materials.mortar.young, materials.mortar.density, the aggregate and ITZ factors, numerics.dt_safety (and fluid.water_bulk_modulus for a wet scene)"
    };
    if !(dt.is_finite() && dt >= f64::MIN_POSITIVE) {
        return Err(Error::input(format!("the time step dt = {dt:e} s is not a positive finite number; check {keys}")));
    }
    let l = &scene.loading;
    let steps = l.max_strain / (l.strain_rate * dt);
    if !(steps >= MIN_LOADING_STEPS) {
        return Err(Error::input(format!(
            "the time step dt = {dt:.3e} s is so large that loading.max_strain = {} is reached in {steps:.3e} steps; allowed: at least {MIN_LOADING_STEPS} steps (check {keys}, loading.strain_rate)",
            l.max_strain
        )));
    }
    if l.max_steps == 0 && !(steps <= MAX_LOADING_STEPS) {
        return Err(Error::input(format!(
            "the time step dt = {dt:.3e} s needs {steps:.3e} steps to reach loading.max_strain = {}; allowed: at most {MAX_LOADING_STEPS:e} (check {keys}, loading.strain_rate, or set loading.max_steps)",
            l.max_strain
        )));
    }
    Ok(())
}

/// A run in progress: everything needed to continue it.
pub struct Job {
    pub scene: Scene,
    pub scene_text: String,
    pub scene_hash: [u8; 32],
    pub state: State,
    pub pipeline: Pipeline,
    pub curve: Vec<CurveRow>,
    pub manifest: Manifest,
    pub dir: Option<RunDir>,
    pub wall: f64,
    /// Wall time outside the step [s]: `hash_snapshot` (canonicalise, archive, hash, write)
    /// and `output` (curve rows, VTK, pictures); reported with the stage timers.
    pub io_seconds: [f64; 2],
    /// VTK frames written (time, step).
    pub vtk_frames: Vec<(f64, u64)>,
    /// Particle positions at the latest peak seen at a curve row (crack picture at the peak).
    pub peak_positions: Option<(u64, Vec<f64>, Vec<f64>)>,
    /// The signal that ended [`Job::advance`] early, if any.
    pub interrupted: Option<i32>,
}

impl Job {
    /// Builds the specimen and the initial state of a scene.
    pub fn start(scene: Scene, scene_text: String) -> Result<Job> {
        let sp = specimen::build(&scene)?;
        Job::start_with(scene, scene_text, &sp)
    }

    /// Like [`Job::start`] with the specimen already built.
    pub fn start_with(scene: Scene, scene_text: String, sp: &specimen::Specimen) -> Result<Job> {
        let mut state = specimen::initial_state(&scene, sp)?;
        if let Some(c) = crate::coupling::Coupling::from_scene(&scene) {
            state.fluid = c.initial(&state).map_err(|m| Error::input(format!("pore network: {m}")))?;
            let (w, a) = state.fluid.total_mass();
            state.counters.fluid_mass0 = w + a;
            state.counters.max_pore_pressure = state.fluid.pressure.iter().cloned().fold(0.0, f64::max);
            // The pore fluid adds no time-step limit: its coupling is symmetric (forces and
            // volume rates from the same wall vectors, so it conserves energy), cells without
            // fluid area are merged away, and the wet stability map (tests/stability.rs: K_w x 10
            // sealed, triangle cells sealed and drained, saturations 0 / 0.5 / 1) ends finite at
            // the DEM's own step. The energy guard still stops a run that goes unstable.
        }
        check_time_step(&scene, &state)?;
        Ok(Job::from_state(scene, scene_text, state))
    }

    /// True for a scene with pore fluid.
    pub fn wet(&self) -> bool {
        self.pipeline.coupling.is_some()
    }

    /// A job continuing from a given state.
    pub fn from_state(scene: Scene, scene_text: String, state: State) -> Job {
        let pipeline = Pipeline::from_scene(&scene, &state);
        let scene_hash = scene_hash(&scene_text);
        Job {
            scene,
            scene_text,
            scene_hash,
            state,
            pipeline,
            curve: Vec::new(),
            manifest: Manifest::default(),
            dir: None,
            wall: 0.0,
            io_seconds: [0.0; 2],
            vtk_frames: Vec::new(),
            peak_positions: None,
            interrupted: None,
        }
    }

    fn curve_row(&self) -> CurveRow {
        let o = &self.pipeline.last;
        let c = &self.state.counters;
        CurveRow {
            step: c.step,
            time_s: c.time,
            strain: o.strain,
            stress_mpa: o.stress * 1e-6,
            stress_top_mpa: o.stress_top * 1e-6,
            stress_bottom_mpa: o.stress_bottom * 1e-6,
            broken_itz: c.broken[1],
            broken_mortar: c.broken[0],
            broken_aggregate: c.broken[2],
            kinetic_energy_j: o.kinetic_energy,
            plate_work_j: c.plate_work,
            fluid: self.pipeline.coupling.as_ref().map(|cp| {
                let f = &self.state.fluid;
                let (w, a) = f.total_mass();
                let (mean, max, vmax) = match &self.pipeline.last_fluid {
                    Some(i) => (i.mean_pressure, i.max_pressure, f.max_flow_speed(&cp.fluid)),
                    None => {
                        let vol: f64 = f.volume.iter().sum();
                        let m = f.pressure.iter().zip(&f.volume).map(|(p, v)| p * v).sum::<f64>() / vol.max(f64::MIN_POSITIVE);
                        (m, f.pressure.iter().cloned().fold(0.0, f64::max), 0.0)
                    }
                };
                [mean * 1e-6, max * 1e-6, vmax, w, a]
            }),
        }
    }

    /// -0.0 -> 0.0 everywhere in the state (NaN is an error); the pipeline re-reads particles.
    fn canonicalize(&mut self) -> Result<()> {
        self.state.canonicalize().map_err(Error::check)?;
        self.pipeline.particles_changed();
        Ok(())
    }

    /// Canonicalises and hashes the state, recording it in the manifest.
    pub fn record_hash(&mut self) -> Result<String> {
        let t0 = Instant::now();
        self.canonicalize()?;
        let h = crate::replay::hash::state_hash(&self.state);
        self.manifest.push(self.state.counters.step, self.state.counters.time, h.clone());
        self.io_seconds[0] += t0.elapsed().as_secs_f64();
        Ok(h)
    }

    /// Writes the manifest and curve so far, then a snapshot (resume point). In this order a
    /// kill at any moment leaves records that cover at least every step up to the last
    /// complete snapshot.
    fn write_snapshot(&mut self, path: &Path) -> Result<()> {
        let t0 = Instant::now();
        self.canonicalize()?;
        if let Some(d) = &self.dir {
            atomic_write(&d.manifest(), self.manifest.render().as_bytes())?;
            atomic_write(&d.curve(), curve::render(&self.curve, self.wet()).as_bytes())?;
            if let Some((step, x, y)) = &self.peak_positions {
                atomic_write(&d.replay().join("peak_positions.bin"), &encode_positions(*step, x, y))?;
            }
        }
        snapshot::write(path, &self.state, &self.scene_hash)?;
        self.io_seconds[0] += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// Records step-0 outputs (called once for a fresh run).
    pub fn record_start(&mut self) -> Result<()> {
        self.curve.push(self.curve_row());
        if self.scene.output.hash_every > 0 {
            self.record_hash()?;
        }
        if let Some(d) = self.dir.clone() {
            self.write_snapshot(&d.snapshot(0))?;
        }
        Ok(())
    }

    /// Advances until a stop rule fires or `step_limit` (total steps) is reached.
    /// `on_step` sees the job after every step (progress).
    pub fn advance(&mut self, step_limit: Option<u64>, mut on_step: impl FnMut(&Job)) -> Result<Option<Stop>> {
        let t0 = Instant::now();
        let out = self.scene.output.clone();
        let mut stop = None;
        if self.state.counters.finished != 0 {
            return Ok(None);
        }
        loop {
            if let Some(lim) = step_limit
                && self.state.counters.step >= lim
            {
                break;
            }
            stop = self.pipeline.step(&mut self.state);
            let step = self.state.counters.step;
            if let Some(Stop::Unstable(m)) = &stop {
                self.wall += t0.elapsed().as_secs_f64();
                return Err(Error::check(format!("unstable run: {m}; the run was stopped before writing non-finite values")));
            }
            if step.is_multiple_of(out.every) || stop.is_some() {
                let t_out = Instant::now();
                self.curve.push(self.curve_row());
                let pk = self.state.counters.peak_step;
                if self.peak_positions.as_ref().map(|p| p.0) != Some(pk) {
                    self.peak_positions = Some((pk, self.state.particles.x.clone(), self.state.particles.y.clone()));
                }
                self.io_seconds[1] += t_out.elapsed().as_secs_f64();
            }
            if out.hash_every > 0 && step.is_multiple_of(out.hash_every) {
                self.record_hash()?;
            }
            if out.snapshot_every > 0 && step.is_multiple_of(out.snapshot_every) {
                // canonicalise whether or not a file is written, so replays match runs exactly
                self.canonicalize()?;
                if let Some(d) = self.dir.clone() {
                    self.write_snapshot(&d.snapshot(step))?;
                }
            }
            if out.vtk_every > 0
                && (step.is_multiple_of(out.vtk_every) || stop.is_some())
                && let Some(d) = &self.dir
            {
                let t_out = Instant::now();
                crate::output::paraview::write_frame(&d.root, &self.state, self.pipeline.normal_forces(), &mut self.vtk_frames)?;
                self.io_seconds[1] += t_out.elapsed().as_secs_f64();
            }
            on_step(self);
            if stop.is_some() {
                break;
            }
            if let Some(sig) = crate::interrupt::pending() {
                self.interrupted = Some(sig);
                break;
            }
        }
        self.wall += t0.elapsed().as_secs_f64();
        Ok(stop)
    }

    /// Final records: a manifest entry and snapshot of the last step, curve, summary, pictures.
    pub fn finish(&mut self, stop: &Option<Stop>, threads: usize) -> Result<Summary> {
        let t_finish = Instant::now();
        let step = self.state.counters.step;
        if self.curve.last().map(|r| r.step) != Some(step) {
            self.curve.push(self.curve_row());
        }
        let final_hash = if self.manifest.last_step() == Some(step) { self.manifest.entries.last().unwrap().2.clone() } else { self.record_hash()? };
        if let Some(d) = self.dir.clone() {
            self.write_snapshot(&d.final_snapshot())?;
            let t_out = Instant::now();
            if self.scene.output.pictures {
                pictures::run_pictures(&d.root, &self.scene, &self.state, &self.curve, self.peak_positions.as_ref())?;
                if self.wet() {
                    pictures::pressure_picture(&d.root.join("pore_pressure.png"), &self.state)?;
                }
            }
            self.io_seconds[1] += t_out.elapsed().as_secs_f64();
        }
        self.wall += t_finish.elapsed().as_secs_f64();
        let summary = self.summary(stop, threads, final_hash);
        if let Some(d) = &self.dir {
            let json = serde_json::to_string_pretty(&summary).map_err(|e| Error::check(e.to_string()))?;
            atomic_write(&d.root.join("summary.json"), json.as_bytes())?;
        }
        Ok(summary)
    }

    fn summary(&self, stop: &Option<Stop>, threads: usize, final_hash: String) -> Summary {
        let c = &self.state.counters;
        let mut stage_seconds: std::collections::BTreeMap<String, f64> = self.pipeline.timers.seconds.iter().map(|(s, t)| (s.name().to_string(), *t)).collect();
        stage_seconds.insert("hash_snapshot".into(), self.io_seconds[0]);
        stage_seconds.insert("output".into(), self.io_seconds[1]);
        let balanced = c.peak_stress > 0.0;
        let modulus = curve::initial_modulus(&self.curve);
        let toe = curve::toe_strain(&self.curve);
        let (cap_cells, cap_rows) = self.pressure_cap_counts();
        // no peak without dynamic balance, so no pre-peak window either
        let inertia = if balanced { crate::output::inertia::measure(&self.curve, c.peak_stress * 1e-6, c.peak_step) } else { None };
        Summary {
            name: self.scene.name.clone(),
            strength_mpa: balanced.then_some(c.peak_stress * 1e-6),
            strain_at_peak: balanced.then_some(c.strain_at_peak),
            strain_at_peak_toe_corrected: if balanced { toe.map(|t| c.strain_at_peak - t) } else { None },
            toe_strain: toe,
            strength_reason: (!balanced).then(|| {
                "no step reached dynamic balance (each plate's stress at least half the other's, both in compression): the specimen never carried the load as a whole, so it has no strength; lower loading.strain_rate or numerics.damping, or raise loading.max_strain".to_string()
            }),
            modulus_gpa: (modulus > 0.0).then_some(modulus * 1e-9),
            modulus_reason: (modulus <= 0.0).then(|| {
                "the curve.csv rows at dynamic balance do not rise through 10 % and 40 % of the peak before it; lower output.every or loading.strain_rate".to_string()
            }),
            particles: self.state.particles.len(),
            bonds: c.bonds_initial.iter().sum(),
            bonds_mortar: c.bonds_initial[0],
            bonds_itz: c.bonds_initial[1],
            bonds_aggregate: c.bonds_initial[2],
            broken_mortar: c.broken[0],
            broken_itz: c.broken[1],
            broken_aggregate: c.broken[2],
            steps: c.step,
            dt: c.dt,
            time_s: c.time,
            final_strain: self.state.strain(),
            stop_reason: match (stop, self.interrupted) {
                (Some(s), _) => s.describe(),
                (None, Some(sig)) => format!("interrupted by {} (continue with run --resume)", crate::interrupt::name(sig)),
                (None, None) => "step limit (--steps)".into(),
            },
            threads,
            wall_seconds: self.wall,
            stage_seconds,
            final_state_hash: final_hash,
            interaction_evaluations: crate::state::BondClass::ALL
                .iter()
                .map(|c| (c.name().to_string(), self.state.counters.evaluations[*c as usize]))
                .collect(),
            damage: crate::output::damage::analyse(&self.state, &self.pipeline.params.loading),
            density_scaling: self.scene.numerics.density_scaling,
            stress_imbalance_pre_peak: inertia.map(|m| m.imbalance),
            kinetic_to_work_pre_peak: inertia.map(|m| m.kinetic_to_work_pre_peak),
            kinetic_to_work_at_peak: inertia.map(|m| m.kinetic_to_work_at_peak),
            max_pore_pressure_mpa: self.wet().then_some(c.max_pore_pressure * 1e-6),
            mean_pore_pressure_mpa: self.wet().then(|| c.pore_pressure_sum / c.fluid_steps.max(1) as f64 * 1e-6),
            fluid_mass_error: self.wet().then(|| self.state.fluid.mass_error(c.fluid_mass0)),
            fluid_remeshes: self.wet().then_some(self.state.fluid.remeshes),
            pressure_solver: self.pipeline.coupling.as_ref().map(|c| c.fluid.solver.name().to_string()),
            fluid_exchanges: self.wet().then_some(self.state.fluid.exchanges),
            mean_solver_iterations: self.wet().then(|| self.state.fluid.solver_iterations as f64 / self.state.fluid.exchanges.max(1) as f64),
            cells_at_pressure_cap: cap_cells,
            curve_rows_at_pressure_cap: cap_rows,
            signal: if stop.is_none() { self.interrupted } else { None },
        }
    }

    /// Fluid runs: (cells at the pressure cap in the state, curve rows whose max pressure is
    /// at it). Both come from resumable records (state, curve), so a resumed run reports the
    /// same counts as an uninterrupted one.
    pub fn pressure_cap_counts(&self) -> (Option<u64>, Option<u64>) {
        let Some(c) = &self.pipeline.coupling else {
            return (None, None);
        };
        let cap = c.fluid.eos.p_max;
        let cells = self.state.fluid.pressure.iter().filter(|&&p| p >= cap).count() as u64;
        let rows = self.curve.iter().filter(|r| r.fluid.is_some_and(|f| f[1] >= cap * 1e-6)).count() as u64;
        (Some(cells), Some(rows))
    }
}

/// Particle positions at the peak (for the crack picture), kept beside the snapshots so that a
/// resumed run draws the same picture: step (u64), n (u64), x[n], y[n] (f64), little-endian.
fn encode_positions(step: u64, x: &[f64], y: &[f64]) -> Vec<u8> {
    let mut b = Vec::with_capacity(16 + 16 * x.len());
    b.extend_from_slice(&step.to_le_bytes());
    b.extend_from_slice(&(x.len() as u64).to_le_bytes());
    for v in x.iter().chain(y) {
        b.extend_from_slice(&v.to_le_bytes());
    }
    b
}

fn decode_positions(b: &[u8]) -> Option<(u64, Vec<f64>, Vec<f64>)> {
    let word = |k: usize| b.get(8 * k..8 * k + 8).map(|s| u64::from_le_bytes(s.try_into().unwrap()));
    let (step, n) = (word(0)?, word(1)?);
    // checked: a damaged file with a huge count must not overflow into a match
    if n.checked_mul(16).and_then(|v| v.checked_add(16)) != Some(b.len() as u64) {
        return None;
    }
    let n = n as usize;
    let vals: Vec<f64> = (0..2 * n).map(|k| f64::from_bits(word(2 + k).unwrap())).collect();
    Some((step, vals[..n].to_vec(), vals[n..].to_vec()))
}

/// True when `dir` holds anything but its lock file.
fn non_empty(dir: &Path) -> bool {
    std::fs::read_dir(dir).map(|r| r.flatten().any(|e| e.file_name() != crate::runlock::LOCK_FILE)).unwrap_or(false)
}

/// Files and folders a run writes at the top of its directory (besides `replay/`); `--force`
/// removes exactly these, so nothing of an earlier run is left beside the new one and nothing
/// else the directory holds is touched.
pub const RUN_OUTPUTS: &[&str] = &[
    "summary.json",
    "curve.csv",
    "specimen.png",
    "stress_strain.png",
    "cracks_peak.png",
    "cracks_final.png",
    "displacement.png",
    "pore_pressure.png",
    "profile.json",
    "particles.pvd",
    "bonds.pvd",
    "cells.pvd",
    "vtk",
    "replay",
];

/// Removes the outputs of an earlier run from `dir` (`--force`).
fn clear_outputs(dir: &Path) -> Result<()> {
    for name in RUN_OUTPUTS {
        let p = dir.join(name);
        let r = match std::fs::symlink_metadata(&p) {
            Err(_) => continue,
            Ok(m) if m.is_dir() => std::fs::remove_dir_all(&p),
            Ok(_) => std::fs::remove_file(&p),
        };
        r.map_err(|e| Error::io(&p, e))?;
    }
    Ok(())
}

/// `mesofrac run SCENE --out DIR`.
pub fn run(scene_path: &Path, opts: &RunOptions) -> Result<Summary> {
    let text = crate::files::read_to_string(scene_path).map_err(|e| Error::input(format!("scene file {}: {e}", scene_path.display())))?;
    let mut scene = Scene::load(scene_path)?;
    scene.max_particles = opts.max_particles;
    run_scene(scene, text, opts)
}

/// Refuses an output directory that holds something unless `--force`.
fn check_out_dir(out: &Path, force: bool) -> Result<()> {
    if out.exists() && !out.is_dir() {
        return Err(Error::input(format!("--out {}: exists and is not a directory", out.display())));
    }
    if non_empty(out) && !force {
        return Err(Error::input(format!("--out {}: directory is not empty; pass --force to overwrite it, or --resume to continue it", out.display())));
    }
    Ok(())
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
    std::fs::create_dir_all(&dir.root).map_err(|e| Error::io(&dir.root, e))?;
    let _lock = crate::runlock::acquire(&dir.root)?;
    check_out_dir(&opts.out, opts.force)?;
    if opts.force {
        clear_outputs(&dir.root)?;
    }
    std::fs::create_dir_all(dir.replay()).map_err(|e| Error::io(&dir.replay(), e))?;
    atomic_write(&dir.scene(), text.as_bytes())?;
    write_run_info(&dir, threads, &job.scene)?;
    job.dir = Some(dir);
    if job.scene.output.pictures {
        pictures::specimen_picture(&opts.out.join("specimen.png"), &sp)?;
    }
    if opts.signals {
        crate::interrupt::install();
    }
    with_threads(threads, || drive(&mut job, opts))?
}

fn write_run_info(dir: &RunDir, threads: usize, scene: &Scene) -> Result<()> {
    let scene_dir = std::fs::canonicalize(&scene.base_dir).unwrap_or_else(|_| scene.base_dir.clone());
    let mut info = serde_json::json!({
        "threads": threads,
        "version": env!("CARGO_PKG_VERSION"),
        "scene_dir": scene_dir.display().to_string(),
        "max_particles": scene.max_particles,
    });
    if let Some(c) = crate::coupling::Coupling::from_scene(scene) {
        // the pressure solver, and whether its bits may depend on the CPU type (faer's
        // Cholesky picks SIMD kernels at run time; the default CG does not)
        info["pressure_solver"] = c.fluid.solver.name().into();
        info["tied_to_cpu_type"] = c.fluid.solver.cpu_dependent().into();
    }
    atomic_write(&dir.replay().join("run.json"), info.to_string().as_bytes())
}

fn run_info(dir: &RunDir) -> serde_json::Value {
    crate::files::read_to_string(&dir.replay().join("run.json")).ok().and_then(|t| serde_json::from_str::<serde_json::Value>(&t).ok()).unwrap_or_default()
}

/// Thread count recorded in a run directory (0 = all cores).
pub fn recorded_threads(dir: &RunDir) -> usize {
    run_info(dir)["threads"].as_u64().unwrap_or(0) as usize
}

/// The scene of a run directory (exact text) with relative paths resolved as in the original
/// run, and the particle limit the run was started with.
pub fn load_run_scene(dir: &RunDir) -> Result<(Scene, String)> {
    let text = crate::files::read_to_string(&dir.scene())
        .map_err(|e| Error::input(format!("{}: not a run directory (no replay/scene.toml: {e})", dir.root.display())))?;
    let mut scene = Scene::parse(&text, &dir.scene().display().to_string())?;
    let info = run_info(dir);
    scene.base_dir = info["scene_dir"].as_str().map(PathBuf::from).unwrap_or_else(|| dir.replay());
    scene.max_particles = info["max_particles"].as_u64().unwrap_or(0);
    Ok((scene, text))
}

fn drive(job: &mut Job, opts: &RunOptions) -> Result<Summary> {
    if job.state.counters.step == 0 && job.manifest.entries.is_empty() {
        job.record_start()?;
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
        let text = t.render(&crate::spans::take(), &crate::profile::Machine::detect(), threads, &stages);
        atomic_write(&d.root.join("profile.json"), text.as_bytes())?;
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

/// `mesofrac run --resume DIR`: continues from the latest usable snapshot.
///
/// The records are checked before anything is written: a snapshot of another scene, a
/// manifest or curve that does not cover every step up to the snapshot, or a manifest whose
/// hash at the snapshot's step is not the snapshot's, is refused (exit 2, naming the file). A
/// damaged snapshot (truncated, flipped bits) is skipped for the next earlier one with a
/// warning that names it. Rows of the manifest, curve and VTK series that were written at a
/// stop off their cadence (`--steps N`, a signal) are dropped, so the resumed run's files are
/// those of an uninterrupted run, byte for byte.
pub fn resume(out: &Path, opts: &RunOptions) -> Result<Summary> {
    let dir = RunDir::new(out);
    let (scene, text) = load_run_scene(&dir)?;
    let _lock = crate::runlock::acquire(&dir.root)?;
    let (path, header, state) = resume_point(&dir, &scene_hash(&text))?;
    let step = state.counters.step;
    let threads = if opts.threads > 0 { opts.threads } else { recorded_threads(&dir) };
    let mut job = Job::from_state(scene, text, state);
    job.manifest = resumed_manifest(&dir, job.scene.output.hash_every, step, &snapshot::hash_hex(&header), &path)?;
    job.curve = resumed_curve(&dir, job.scene.output.every, step)?;
    if let Some(pk) = std::fs::read(dir.replay().join("peak_positions.bin")).ok().and_then(|b| decode_positions(&b))
        && pk.0 == job.state.counters.peak_step
        && pk.1.len() == job.state.particles.len()
    {
        job.peak_positions = Some(pk);
    }
    let vtk_every = job.scene.output.vtk_every;
    if let Ok(list) = crate::output::vtk::read_pvd(&dir.root.join("particles.pvd")) {
        for e in list {
            let st = e.file.trim_start_matches("vtk/particles_").trim_end_matches(".vtu").parse::<u64>();
            if let Ok(st) = st
                && st <= step
                && vtk_every > 0
                && st % vtk_every == 0
            {
                job.vtk_frames.push((e.time, st));
            }
        }
    }
    job.dir = Some(dir);
    if opts.signals {
        crate::interrupt::install();
    }
    with_threads(threads, || drive(&mut job, opts))?
}

/// The snapshot to resume from: the latest usable one of `final.mfs` and `snap_*.mfs`.
/// A damaged file is passed over with a warning; a foreign one (another scene's) or a finished
/// run is an error.
fn resume_point(dir: &RunDir, scene_hash: &[u8; 32]) -> Result<(PathBuf, snapshot::Header, State)> {
    let mut damaged: Vec<String> = Vec::new();
    let mut take = |path: &Path| -> Result<Option<(snapshot::Header, State)>> {
        if !path.exists() {
            return Ok(None);
        }
        match snapshot::read(path) {
            Err(e) => {
                damaged.push(format!("{e}"));
                Ok(None)
            }
            Ok((h, st)) => {
                if &h.scene_hash != scene_hash {
                    return Err(Error::input(format!(
                        "{}: the snapshot belongs to another scene (its scene hash is not that of {}); refusing to resume from it",
                        path.display(),
                        dir.scene().display()
                    )));
                }
                if st.counters.finished != 0 {
                    return Err(Error::input(format!(
                        "--resume {}: the run already finished (step {}, {})",
                        dir.root.display(),
                        st.counters.step,
                        path.display()
                    )));
                }
                Ok(Some((h, st)))
            }
        }
    };
    let fin = take(&dir.final_snapshot())?.map(|(h, s)| (dir.final_snapshot(), h, s));
    let mut snap = None;
    for (_, p) in dir.snapshots().into_iter().rev() {
        if let Some((h, s)) = take(&p)? {
            snap = Some((p, h, s));
            break;
        }
    }
    let best = match (fin, snap) {
        (Some(f), Some(s)) => Some(if f.2.counters.step >= s.2.counters.step { f } else { s }),
        (f, s) => f.or(s),
    };
    let Some(best) = best else {
        let why = if damaged.is_empty() { "no snapshot in replay/".to_string() } else { damaged.join("; ") };
        return Err(Error::input(format!("--resume {}: no usable snapshot to resume from ({why})", dir.root.display())));
    };
    for d in &damaged {
        crate::warnln!("mesofrac: warning: {d}; resuming from {} at step {} instead", best.0.display(), best.2.counters.step);
    }
    Ok(best)
}

/// Entries of a step cadence up to `step`: 0, every, 2 every, ... (none for every = 0).
fn cadence_steps(every: u64, step: u64) -> Vec<u64> {
    step.checked_div(every).map_or(Vec::new(), |n| (0..=n).map(|k| k * every).collect())
}

/// The manifest of a run up to the resume step, checked against the cadence and the snapshot.
fn resumed_manifest(dir: &RunDir, hash_every: u64, step: u64, snap_hash: &str, snap: &Path) -> Result<Manifest> {
    let path = dir.manifest();
    let text = crate::files::read_to_string(&path).map_err(|e| Error::input(format!("--resume: {}: {e}", path.display())))?;
    let mut m = Manifest::parse(&text).map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
    if let Some(h) = m.hash_at(step)
        && h != snap_hash
    {
        return Err(Error::input(format!(
            "{}: its hash at step {step} is not that of {} ({h} vs {snap_hash}); the manifest and the snapshot are not of the same run",
            path.display(),
            snap.display()
        )));
    }
    m.entries.retain(|e| e.0 <= step && hash_every > 0 && e.0 % hash_every == 0);
    let have: Vec<u64> = m.entries.iter().map(|e| e.0).collect();
    let want = cadence_steps(hash_every, step);
    if have != want {
        let missing = want.iter().find(|s| !have.contains(s)).map_or("has rows out of order".to_string(), |s| format!("has no entry for step {s}"));
        return Err(Error::input(format!(
            "{}: damaged: it {missing}, but the snapshot {} is at step {step} (output.hash_every = {hash_every})",
            path.display(),
            snap.display()
        )));
    }
    Ok(m)
}

/// The curve rows of a run up to the resume step, checked against the cadence.
fn resumed_curve(dir: &RunDir, every: u64, step: u64) -> Result<Vec<CurveRow>> {
    let path = dir.curve();
    let text = crate::files::read_to_string(&path).map_err(|e| Error::input(format!("--resume: {}: {e}", path.display())))?;
    let mut rows = curve::parse(&text).map_err(|e| Error::input(format!("{}: {e}", path.display())))?;
    rows.retain(|r| r.step <= step && r.step % every == 0);
    let have: Vec<u64> = rows.iter().map(|r| r.step).collect();
    let want = cadence_steps(every, step);
    if have != want {
        let missing = want.iter().find(|s| !have.contains(s)).map_or("has rows out of order".to_string(), |s| format!("has no row for step {s}"));
        return Err(Error::input(format!("{}: damaged: it {missing}, but the run is resumed at step {step} (output.every = {every})", path.display())));
    }
    Ok(rows)
}
