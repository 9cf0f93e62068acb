//! The job: a scene's state and pipeline stepped to the end, with its records (curve rows,
//! manifest, snapshots, VTK frames) and its final outputs (summary, pictures).
//!
//! Cadences are functions of the step count only. At every hash or snapshot step the state is
//! canonicalised (-0.0 -> 0.0, NaN is an error) before it is archived; the dynamics never depend
//! on the sign of a zero, so this does not change the physics.

use super::dir::{RunDir, encode_positions};
use crate::dem::monitor::Stop;
use crate::error::{Error, Result};
use crate::output::curve::{self, CurveRow, FluidColumns};
use crate::output::summary::Summary;
use crate::output::{atomic_write, pictures};
use crate::pipeline::Pipeline;
use crate::replay::{manifest::Manifest, snapshot};
use crate::scene::Scene;
use crate::specimen;
use crate::state::{BondClass, State};
use std::path::Path;
use std::time::Instant;

/// blake3 of the scene text (stored in every snapshot header).
pub fn scene_hash(text: &str) -> [u8; 32] {
    *blake3::hash(text.as_bytes()).as_bytes()
}

/// A rayon pool with `threads` workers (0 = all cores, at most [`crate::awake::max_threads`])
/// whose workers wait actively while a job steps (`crate::awake`); an error names `--threads`.
pub fn thread_pool(threads: usize) -> Result<rayon::ThreadPool> {
    let max = crate::awake::max_threads();
    if threads > max {
        return Err(Error::input(format!("--threads {threads}; allowed: 0 (one per core) to {max} (4 per core on this machine, at least 16)")));
    }
    crate::awake::pool(threads).map_err(|e| Error::input(format!("--threads {threads}: {e}")))
}

/// Runs `f` on a rayon pool with `threads` workers (0 = all cores).
pub fn with_threads<R: Send>(threads: usize, f: impl FnOnce() -> R + Send) -> Result<R> {
    Ok(thread_pool(threads)?.install(f))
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
    /// Wall time outside the step [s]: `hash_snapshot` (canonicalise, archive, hash; the
    /// snapshot files are written behind the run, so only waiting for them counts)
    /// and `output` (curve rows, VTK, pictures); reported with the stage timers.
    pub io_seconds: [f64; 2],
    /// VTK frames written (time, step).
    pub vtk_frames: Vec<(f64, u64)>,
    /// Particle positions at the latest peak seen at a curve row (crack picture at the peak).
    pub peak_positions: Option<(u64, Vec<f64>, Vec<f64>)>,
    /// The signal that ended [`Job::advance`] early, if any.
    pub interrupted: Option<i32>,
    /// Snapshot files being written behind the run; [`Job::finish`] waits for them.
    writes: snapshot::WriteBehind,
}

impl Job {
    /// Builds the specimen and the initial state of a scene.
    pub fn start(scene: Scene, scene_text: String) -> Result<Job> {
        let sp = specimen::build(&scene)?;
        Job::start_with(scene, scene_text, &sp)
    }

    /// Like [`Job::start`] with the specimen already built.
    pub fn start_with(scene: Scene, scene_text: String, sp: &specimen::Mesostructure) -> Result<Job> {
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
            writes: snapshot::WriteBehind::default(),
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
            broken_itz: c.broken(BondClass::Itz),
            broken_mortar: c.broken(BondClass::Mortar),
            broken_aggregate: c.broken(BondClass::Aggregate),
            kinetic_energy_j: o.kinetic_energy,
            plate_work_j: c.plate_work,
            fluid: self.fluid_columns(),
        }
    }

    /// The fluid columns of the current curve row (wet scenes): the last fluid step's mean and
    /// largest pressure with the flow speed of its pressures, or before any fluid step the
    /// volume-weighted mean and largest pressure of the state at rest.
    fn fluid_columns(&self) -> Option<FluidColumns> {
        let cp = self.pipeline.coupling.as_ref()?;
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
        Some(FluidColumns {
            mean_pore_pressure_mpa: mean * 1e-6,
            max_pore_pressure_mpa: max * 1e-6,
            max_fluid_velocity_m_s: vmax,
            water_mass_kg: w,
            air_mass_kg: a,
        })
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

    /// Writes the manifest and curve so far, then a snapshot (resume point), behind the run
    /// ([`snapshot::WriteBehind`]). In this order a kill at any moment leaves records that
    /// cover at least every step up to the last complete snapshot. With `record`, the state's
    /// hash enters the manifest first (a hash step that is also a snapshot step): the state is
    /// canonicalised, archived and hashed once for both, and the manifest gets the digest of
    /// the very bytes the snapshot holds.
    fn write_snapshot(&mut self, path: &Path, record: bool) -> Result<()> {
        let t0 = Instant::now();
        self.canonicalize()?;
        let Job { state, manifest, curve, peak_positions, dir, scene_hash, pipeline, writes, .. } = self;
        let wet = pipeline.coupling.is_some();
        writes.submit(state, scene_hash, |h| {
            if record {
                manifest.push(state.counters.step, state.counters.time, h.to_hex().to_string());
            }
            let mut records = Vec::new();
            if let Some(d) = dir.as_ref() {
                records.push((d.manifest(), manifest.render().into_bytes()));
                records.push((d.curve(), curve::render(curve, wet).into_bytes()));
                if let Some((step, x, y)) = peak_positions.as_ref() {
                    records.push((d.peak_positions(), encode_positions(*step, x, y)));
                }
            }
            snapshot::SnapshotBatch { records, path: path.to_path_buf() }
        })?;
        self.io_seconds[0] += t0.elapsed().as_secs_f64();
        Ok(())
    }

    /// The records of a hash step (`hash`), a snapshot step (`snap`, the file to write; `None`
    /// for a run without a directory), or both: one canonicalisation, and one archive and digest
    /// when the step is both. Every hash or snapshot step canonicalises, file or not, so replays
    /// match runs exactly.
    fn record_step(&mut self, hash: bool, snap: Option<&Path>) -> Result<()> {
        match snap {
            Some(path) => self.write_snapshot(path, hash),
            None if hash => self.record_hash().map(drop),
            None => self.canonicalize(),
        }
    }

    /// Records step-0 outputs (called once for a fresh run).
    pub fn record_start(&mut self) -> Result<()> {
        self.curve.push(self.curve_row());
        let path = self.dir.as_ref().map(|d| d.snapshot(0));
        self.record_step(self.scene.output.hash_every > 0, path.as_deref())
    }

    /// Advances until a stop rule fires or `step_limit` (total steps) is reached.
    /// `on_step` sees the job after every step (progress).
    /// The pool's other workers wait actively meanwhile (`crate::awake`).
    pub fn advance(&mut self, step_limit: Option<u64>, on_step: impl FnMut(&Job)) -> Result<Option<Stop>> {
        crate::awake::during(|| self.advance_steps(step_limit, on_step))
    }

    fn advance_steps(&mut self, step_limit: Option<u64>, mut on_step: impl FnMut(&Job)) -> Result<Option<Stop>> {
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
            let hash = out.hash_every > 0 && step.is_multiple_of(out.hash_every);
            let snap = out.snapshot_every > 0 && step.is_multiple_of(out.snapshot_every);
            if hash || snap {
                let path = if snap { self.dir.as_ref().map(|d| d.snapshot(step)) } else { None };
                self.record_step(hash, path.as_deref())?;
            }
            if out.vtk_every > 0
                && (step.is_multiple_of(out.vtk_every) || stop.is_some())
                && let Some(d) = &self.dir
            {
                let t_out = Instant::now();
                crate::output::paraview::write_frame(&d.root, &self.state, &self.pipeline.normal_forces(), &mut self.vtk_frames)?;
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
        let recorded = self.manifest.last_step() == Some(step);
        if let Some(d) = self.dir.clone() {
            self.write_snapshot(&d.final_snapshot(), !recorded)?;
            let t_out = Instant::now();
            if self.scene.output.pictures {
                pictures::run_pictures(&d.root, &self.scene, &self.state, &self.curve, self.peak_positions.as_ref())?;
                if self.wet() {
                    pictures::pressure_picture(&d.root.join("pore_pressure.png"), &self.state)?;
                }
            }
            self.io_seconds[1] += t_out.elapsed().as_secs_f64();
        } else if !recorded {
            self.record_hash()?;
        }
        let final_hash = self.manifest.entries.last().expect("the last step is recorded").2.clone();
        // the final snapshot was written beside the pictures; summary.json comes after it
        let t_wait = Instant::now();
        self.writes.wait()?;
        self.io_seconds[0] += t_wait.elapsed().as_secs_f64();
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
        let scaled = (self.scene.numerics.adaptive_dt_gain > 1.0).then(|| crate::specimen::added_mass(&self.scene, &self.state.particles));
        Summary {
            name: self.scene.name.clone(),
            strength_mpa: balanced.then_some(c.peak_stress * 1e-6),
            strain_at_peak: balanced.then_some(c.strain_at_peak),
            strain_at_peak_toe_corrected: if balanced { toe.map(|t| c.strain_at_peak - t) } else { None },
            toe_strain: toe,
            strength_reason: (!balanced).then(|| match stop {
                // stopped early (--steps, a signal): the run may still get there
                None => format!(
                    "no step has reached dynamic balance yet: the run stopped at step {} (--steps or a signal) before the specimen carried the load as a whole; continue it with run --resume",
                    c.step
                ),
                Some(_) => "no step reached dynamic balance (each plate's stress at least half the other's, both in compression): the specimen never carried the load as a whole, so it has no strength; lower loading.strain_rate or numerics.damping, or raise loading.max_strain".to_string(),
            }),
            modulus_gpa: (modulus > 0.0).then_some(modulus * 1e-9),
            modulus_reason: (modulus <= 0.0).then(|| {
                "the curve.csv rows at dynamic balance do not rise through 10 % and 40 % of the peak before it; lower output.every or loading.strain_rate".to_string()
            }),
            particles: self.state.particles.len(),
            bonds: c.bonds_initial.iter().sum(),
            bonds_mortar: c.bonds_initial(BondClass::Mortar),
            bonds_itz: c.bonds_initial(BondClass::Itz),
            bonds_aggregate: c.bonds_initial(BondClass::Aggregate),
            broken_mortar: c.broken(BondClass::Mortar),
            broken_itz: c.broken(BondClass::Itz),
            broken_aggregate: c.broken(BondClass::Aggregate),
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
            interaction_evaluations: BondClass::ALL.iter().map(|&k| (k.name().to_string(), c.evaluations(k))).collect(),
            damage: crate::output::damage::analyse(&self.state, &self.pipeline.params.loading),
            density_scaling: self.scene.numerics.density_scaling,
            adaptive_dt_gain: self.scene.numerics.adaptive_dt_gain,
            added_mass_fraction: scaled.map(|a| a.0),
            particles_scaled: scaled.map(|a| a.1),
            stress_imbalance_pre_peak: inertia.map(|m| m.imbalance),
            kinetic_to_work_pre_peak: inertia.map(|m| m.kinetic_to_work_pre_peak),
            kinetic_to_work_at_peak: inertia.map(|m| m.kinetic_to_work_at_peak),
            max_pore_pressure_mpa: self.wet().then_some(c.max_pore_pressure * 1e-6),
            mean_pore_pressure_mpa: self.wet().then(|| c.pore_pressure_sum / c.fluid_steps.max(1) as f64 * 1e-6),
            fluid_mass_error: self.wet().then(|| self.state.fluid.mass_error(c.fluid_mass0)),
            fluid_remeshes: self.wet().then_some(self.state.fluid.remeshes),
            fluid_rebuild_seconds: self.wet().then_some(self.pipeline.timers.rebuild_seconds),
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
        let rows = self.curve.iter().filter(|r| r.fluid.is_some_and(|f| f.max_pore_pressure_mpa >= cap * 1e-6)).count() as u64;
        (Some(cells), Some(rows))
    }
}
