//! The step as an explicit list of named stages, assembled from the scene: only the effects a
//! scene asks for are in the list (a dry scene has no fluid stage; a scene without rigid
//! aggregates has no clump stage). The pipeline owns only parameters derived from the scene and
//! scratch memory; it can be rebuilt at any time from the scene and the state (that is what a
//! resume does).
//!
//! Order of a dry step (forces at time t from positions at t and velocities at t - dt/2):
//! 1. `collide`   - rebuild the contact list if any particle moved more than half the skin;
//! 2. `contacts`  - bond/contact forces, bond failure (records broken bonds);
//! 3. `integrate` - per-particle force sums in a fixed order with the plates (`dem::gather`),
//!    then damping and leapfrog for free particles, in one pass;
//! 4. `clumps`    - rigid clumps from their members' forces (only with rigid aggregates);
//! 5. `plates`    - move the top plate, book its work;
//! 6. `monitor`   - step counter, time, stress, peak, stop rules, stability guard.

use crate::coupling::Coupling;
use crate::dem::bodies::{self, Body};
use crate::dem::collide::{self, Adjacency, CollideScratch};
use crate::dem::contacts::{self, PairConstants, PairForce};
use crate::dem::gather::{self, ParticleForces, PlateForces};
use crate::dem::law::ContactLaw;
use crate::dem::loading::{self, LoadingParams};
use crate::dem::monitor::{self, Observation, Stop};
use crate::dem::{clumps, integrate};
use crate::fluid::FluidForces;
use crate::fluid::network::GeometryCheck;
use crate::fluid::step::{StepInfo, StepScratch};
use crate::scene::Scene;
use crate::spans;
use crate::state::{BondClass, State};
use std::time::Instant;

/// One stage of the step.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
pub enum Stage {
    Collide,
    Contacts,
    FluidForces,
    Integrate,
    Clumps,
    Plates,
    FluidGeometry,
    FluidRemesh,
    FluidFlow,
    Monitor,
}

impl Stage {
    pub fn name(self) -> &'static str {
        match self {
            Stage::Collide => "collide",
            Stage::Contacts => "contacts",
            Stage::FluidForces => "fluid_forces",
            Stage::FluidGeometry => "fluid_geometry",
            Stage::FluidRemesh => "fluid_remesh",
            Stage::FluidFlow => "fluid_flow",
            Stage::Clumps => "clumps",
            Stage::Integrate => "integrate",
            Stage::Plates => "plates",
            Stage::Monitor => "monitor",
        }
    }
}

/// Step parameters derived from the scene.
#[derive(Clone, Debug, PartialEq)]
pub struct StepParams {
    /// alpha_d [-].
    pub damping: f64,
    /// Verlet skin [m].
    pub skin: f64,
    pub loading: LoadingParams,
    /// Floor of the kinetic-energy guard [J].
    pub energy_floor: f64,
    /// `numerics.debug_perturb_step` (0 = off).
    pub perturb_step: u64,
}

impl StepParams {
    pub fn from_scene(scene: &Scene, height: f64) -> StepParams {
        StepParams {
            damping: scene.numerics.damping,
            skin: scene.numerics.verlet_skin * scene.specimen.radius_min,
            loading: LoadingParams {
                speed: scene.loading.strain_rate * height,
                // the ramp spans the same wave transits in a density-scaled specimen, whose
                // waves are sqrt(s) slower: a scaled run stays the exact similarity of the
                // unscaled one at sqrt(s) times the rate
                ramp_time: scene.loading.ramp_time * scene.numerics.density_scaling.sqrt(),
                max_strain: scene.loading.max_strain,
                stop_after_peak_ratio: scene.loading.stop_after_peak_ratio,
                max_steps: scene.loading.max_steps,
                settle_time: 2.0 * height / wave_speed(scene),
                filter_time: height / wave_speed(scene),
            },
            energy_floor: 1e-9,
            perturb_step: scene.numerics.debug_perturb_step,
        }
    }
}

/// Estimate of the P-wave speed of the bonded mortar [m/s]: c = d sqrt(K_n / m) for the mean
/// radius (a chain's long-wave speed; see the chain wave test), with the scaled masses of
/// `numerics.density_scaling` (the waves of the simulated, scaled specimen).
pub fn wave_speed(scene: &Scene) -> f64 {
    let r = 0.5 * (scene.specimen.radius_min + scene.specimen.radius_max);
    let m = 4.0 / 3.0 * std::f64::consts::PI * r * r * r * scene.particle_density();
    2.0 * r * (scene.materials.mortar.young * r / m).sqrt()
}

/// Wall time per stage [s], in stage order.
#[derive(Clone, Debug, Default)]
pub struct StageTimers {
    pub seconds: Vec<(Stage, f64)>,
    /// Of `fluid_remesh`: the seconds spent rebuilding the network (Delaunay, network build,
    /// content transfer); the rest of that stage is the remesh criterion of every check step.
    pub rebuild_seconds: f64,
}

impl StageTimers {
    fn add(&mut self, st: Stage, dt: f64) {
        if let Some(e) = self.seconds.iter_mut().find(|e| e.0 == st) {
            e.1 += dt;
        } else {
            self.seconds.push((st, dt));
        }
    }
    pub fn total(&self) -> f64 {
        self.seconds.iter().map(|e| e.1).sum()
    }
}

/// Scratch memory: rebuildable from the state at any time.
#[derive(Default)]
struct Scratch {
    adjacency: Adjacency,
    /// The adjacency matches the interaction list.
    adjacency_valid: bool,
    /// The kinematics pack matches the particles.
    bodies_valid: bool,
    bodies: Vec<Body>,
    collide: CollideScratch,
    pair: Vec<PairForce>,
    /// The interactions' fixed fields, packed; valid with the adjacency.
    pair_constants: Vec<PairConstants>,
    forces: ParticleForces,
    clumps: clumps::ClumpScratch,
    plate_forces: PlateForces,
    strain: f64,
    kinetic: f64,
    /// Entries of the interaction list per class.
    class_counts: [u64; 3],
    /// Largest squared displacement since the last rebuild, from the last pass [m^2].
    max_disp2: Option<f64>,
    /// Fluid forces on particles of this step [N].
    fluid_forces: Option<FluidForces>,
    /// This step's `fluid_geometry` outcome, for its `fluid_remesh` (`None`: no check).
    geometry: Option<GeometryCheck>,
    /// Scratch of the fluid step (solver caches, assembly and transport buffers); results do
    /// not depend on it.
    fluid: StepScratch,
}

/// The assembled step.
pub struct Pipeline {
    pub stages: Vec<Stage>,
    pub law: ContactLaw,
    pub params: StepParams,
    pub timers: StageTimers,
    /// When set, the state hash after every stage of the last step (for bisect).
    pub stage_hashes: Option<Vec<(Stage, String)>>,
    /// What the monitor saw in the last step.
    pub last: Observation,
    /// Bonds broken in the last step.
    pub last_breaks: usize,
    /// Fluid coupling parameters (wet scenes only).
    pub coupling: Option<Coupling>,
    /// What the last fluid step did.
    pub last_fluid: Option<StepInfo>,
    /// Keep every particle's force of each step in [`Pipeline::particle_forces`] (for checks
    /// and diagnostics). Off by default: only the clump members' are needed, and the dry step
    /// was 7-9 % faster without the three per-particle stores (docs/performance.md).
    pub keep_particle_forces: bool,
    /// Steps [first, end) (step counter before the step) whose stages and parallel chunks
    /// are recorded as spans (`crate::spans`, for `run --profile`); None = no recording.
    pub trace_window: Option<(u64, u64)>,
    scratch: Scratch,
}

impl Pipeline {
    /// Assembles the stages a scene activates.
    pub fn from_scene(scene: &Scene, state: &State) -> Pipeline {
        let mut p = Pipeline::new(ContactLaw::from_scene(scene), StepParams::from_scene(scene, state.plates.height0()));
        p.stages = Pipeline::stages_for(scene, state);
        p.coupling = Coupling::from_scene(scene);
        p
    }

    /// A pipeline with the dry stages (clumps added when the state has clumps).
    pub fn new(law: ContactLaw, params: StepParams) -> Pipeline {
        Pipeline {
            stages: vec![Stage::Collide, Stage::Contacts, Stage::Integrate, Stage::Plates, Stage::Monitor],
            law,
            params,
            timers: StageTimers::default(),
            stage_hashes: None,
            last: Observation::default(),
            last_breaks: 0,
            coupling: None,
            last_fluid: None,
            keep_particle_forces: false,
            trace_window: None,
            scratch: Scratch::default(),
        }
    }

    /// Stage list of a scene (also what `mesofrac check` prints).
    pub fn stages_for(scene: &Scene, state: &State) -> Vec<Stage> {
        let wet = scene.fluid.model != crate::scene::FluidModel::None;
        let mut v = vec![Stage::Collide, Stage::Contacts];
        if wet {
            v.push(Stage::FluidForces);
        }
        v.push(Stage::Integrate);
        if !state.clumps.is_empty() {
            v.push(Stage::Clumps);
        }
        v.push(Stage::Plates);
        if wet {
            v.extend([Stage::FluidGeometry, Stage::FluidRemesh, Stage::FluidFlow]);
        }
        v.push(Stage::Monitor);
        v
    }

    /// Per-interaction normal force of the last step [N] (0 for candidates).
    pub fn normal_forces(&self) -> Vec<f64> {
        self.scratch.pair.iter().map(|c| c[3]).collect()
    }

    /// Per-particle forces of the last step: every particle's when `keep_particle_forces` was
    /// set for that step, otherwise only the clump members' (see [`ParticleForces`]).
    pub fn particle_forces(&self) -> &ParticleForces {
        &self.scratch.forces
    }

    /// Call after changing particle positions or velocities from outside the pipeline.
    pub fn particles_changed(&mut self) {
        self.scratch.bodies_valid = false;
        self.scratch.max_disp2 = None;
    }

    /// Forces the rebuild of all scratch (after the state was replaced or edited from outside).
    pub fn invalidate(&mut self) {
        self.scratch.adjacency_valid = false;
        self.scratch.bodies_valid = false;
        self.scratch.clumps = clumps::ClumpScratch::default();
        // the fluid step's caches are keyed on the network's remesh count and sizes, which a
        // replaced state can repeat with another network
        self.scratch.fluid = StepScratch::default();
        self.scratch.geometry = None;
    }

    /// Advances the state by one step. Returns a stop reason when a stop rule fired.
    pub fn step(&mut self, s: &mut State) -> Option<Stop> {
        let mut stop = None;
        let stages = self.stages.clone();
        let traced = self.trace_window.is_some_and(|(a, b)| (a..b).contains(&s.counters.step));
        if traced {
            spans::set_recording(true);
        }
        for st in stages {
            let t0 = Instant::now();
            let us0 = if traced { spans::now_us() } else { 0.0 };
            if let Some(r) = self.run_stage(st, s) {
                stop = Some(r);
            }
            self.timers.add(st, t0.elapsed().as_secs_f64());
            if traced {
                spans::record_stage(st.name(), us0, spans::now_us());
            }
            if let Some(h) = self.stage_hashes.as_mut() {
                if st == Stage::Collide {
                    h.clear();
                }
                h.push((st, s.hash()));
            }
        }
        if traced {
            spans::set_recording(false);
        }
        if stop.is_some() {
            s.counters.finished = 1;
        }
        stop
    }

    /// Runs one stage alone (bisect stops inside a step with it).
    pub fn run_single_stage(&mut self, st: Stage, s: &mut State) -> Option<Stop> {
        self.run_stage(st, s)
    }

    /// One stage of the step (the order and time levels are in the module header).
    fn run_stage(&mut self, st: Stage, s: &mut State) -> Option<Stop> {
        match st {
            Stage::Collide => self.collide(s),
            Stage::Contacts => self.contacts(s),
            Stage::Integrate => self.integrate(s),
            Stage::Clumps => self.clumps(s),
            Stage::Plates => loading::move_plates(s, &self.params.loading, self.scratch.plate_forces),
            Stage::FluidForces => self.fluid_forces(s),
            Stage::FluidGeometry => self.fluid_geometry(s),
            Stage::FluidRemesh => return self.fluid_remesh(s),
            Stage::FluidFlow => self.fluid_flow(s),
            Stage::Monitor => return self.monitor(s),
        }
        None
    }

    /// `collide`: rebuilds the interaction list once a particle moved more than half the skin
    /// since the last rebuild, then whatever scratch is stale (adjacency and class counts,
    /// packed bodies).
    fn collide(&mut self, s: &mut State) {
        let sc = &mut self.scratch;
        let half = 0.5 * self.params.skin;
        // the displacement since the last rebuild, from the previous step's pass (or
        // computed afresh when the scratch does not know it): a function of the state
        let disp2 = match sc.max_disp2 {
            Some(d) if sc.bodies_valid => d,
            _ => collide::max_displacement_sq(&s.particles),
        };
        if disp2 > half * half {
            collide::rebuild(&mut s.particles, &mut s.interactions, &self.law, self.params.skin, &mut sc.collide);
            s.counters.rebuilds += 1;
            sc.adjacency_valid = false;
            sc.max_disp2 = Some(0.0);
        }
        if !sc.adjacency_valid {
            sc.adjacency.build(s.particles.len(), &s.interactions);
            contacts::pack_constants(&s.interactions, &mut sc.pair_constants);
            sc.class_counts = [0; 3];
            for &c in &s.interactions.class {
                sc.class_counts[BondClass::from_u32(c).index()] += 1;
            }
            sc.adjacency_valid = true;
        }
        if !sc.bodies_valid {
            bodies::pack(&s.particles, &mut sc.bodies);
            sc.bodies_valid = true;
        }
    }

    /// `contacts`: the pair forces and bond failure; counts the evaluations per class and
    /// appends the bonds that broke to the record, in interaction order.
    fn contacts(&mut self, s: &mut State) {
        let sc = &mut self.scratch;
        let dt = s.counters.dt;
        let breaks = contacts::compute(&sc.bodies, &sc.pair_constants, &mut s.interactions, self.law.tan_friction, dt, &mut sc.pair);
        self.last_breaks = breaks.len();
        for (e, n) in s.counters.evaluations.iter_mut().zip(sc.class_counts) {
            *e += n;
        }
        let c = &s.interactions;
        for b in breaks {
            let k = b.index as usize;
            let class = c.class[k];
            s.broken_bonds.i.push(c.i[k]);
            s.broken_bonds.j.push(c.j[k]);
            s.broken_bonds.class.push(class);
            s.broken_bonds.step.push(s.counters.step);
            s.broken_bonds.mode.push(b.mode as u32);
            *s.counters.broken_mut(BondClass::from_u32(class)) += 1;
        }
    }

    /// `integrate`: force sums (contacts, plates, fluid) and the leapfrog; the plate totals
    /// include the fluid's push on the plates.
    fn integrate(&mut self, s: &mut State) {
        let sc = &mut self.scratch;
        let dt = s.counters.dt;
        sc.strain = s.strain();
        let inp = gather::ForceInputs {
            adj: &sc.adjacency,
            pair: &sc.pair,
            plates: (s.plates.active != 0).then_some((s.plates.top_y, s.plates.bottom_y)),
            plate_young: self.law.plate_young,
            external: sc.fluid_forces.as_ref().map(|f| gather::External { fx: &f.fx, fy: &f.fy }),
        };
        let t = integrate::integrate(&mut s.particles, &mut sc.bodies, &inp, &mut sc.forces, self.keep_particle_forces, dt, self.params.damping);
        sc.plate_forces = t.plates;
        if let Some(ff) = &sc.fluid_forces {
            let (top, bottom) = Coupling::plate_forces(ff);
            sc.plate_forces.top += top;
            sc.plate_forces.bottom += bottom;
        }
        sc.kinetic = t.kinetic;
        sc.max_disp2 = Some(t.max_disp2);
    }

    /// `clumps`: rigid clumps moved by their members' forces; their kinetic energy and
    /// displacement join the step's.
    fn clumps(&mut self, s: &mut State) {
        let sc = &mut self.scratch;
        let d = clumps::step(&mut s.clumps, &mut s.particles, &mut sc.bodies, &sc.forces, s.counters.dt, self.params.damping, &mut sc.clumps);
        sc.max_disp2 = sc.max_disp2.map(|m| m.max(d));
        sc.kinetic += clumps::kinetic_energy(&s.clumps);
    }

    /// `fluid_forces`: the pore pressure's forces on the particles (wet scenes).
    fn fluid_forces(&mut self, s: &mut State) {
        if let Some(c) = &self.coupling {
            c.forces_into(s, self.scratch.fluid_forces.get_or_insert_with(FluidForces::default));
        }
    }

    /// `fluid_geometry`: on remesh-check steps the pore network's walls follow the particles;
    /// the outcome waits in the scratch for `fluid_remesh` of the same step.
    fn fluid_geometry(&mut self, s: &mut State) {
        if let Some(c) = &self.coupling {
            self.scratch.geometry = c.follow_particles(s, &mut self.scratch.fluid.shapes);
        }
    }

    /// `fluid_remesh`: rebuilds the pore network when the contacts changed it; a failed rebuild
    /// stops the run as unstable.
    fn fluid_remesh(&mut self, s: &mut State) -> Option<Stop> {
        let geometry = self.scratch.geometry.take();
        let c = self.coupling.as_ref()?;
        if !c.needs_remesh(s, geometry) {
            return None;
        }
        let t0 = Instant::now();
        let rebuilt = c.rebuild(s);
        self.timers.rebuild_seconds += t0.elapsed().as_secs_f64();
        rebuilt.err().map(|m| Stop::Unstable(format!("the pore network could not be rebuilt: {m}")))
    }

    /// `fluid_flow`: the pore fluid's step (masses, pressures, exchanges).
    fn fluid_flow(&mut self, s: &mut State) {
        if let Some(c) = &self.coupling {
            self.last_fluid = Some(c.flow(s, &mut self.scratch.fluid));
        }
    }

    /// `monitor`: advances the step counter and time, flips the last bit of particle 0's x at
    /// `numerics.debug_perturb_step` (a planted divergence for bisect), observes the stresses
    /// and applies the stop rules.
    fn monitor(&mut self, s: &mut State) -> Option<Stop> {
        let sc = &mut self.scratch;
        s.counters.step += 1;
        s.counters.time += s.counters.dt;
        if self.params.perturb_step > 0 && s.counters.step == self.params.perturb_step && !s.particles.is_empty() {
            let x = &mut s.particles.x[0];
            *x = f64::from_bits(x.to_bits() ^ 1);
        }
        let mut o = monitor::observe(s, sc.plate_forces, sc.kinetic);
        o.strain = sc.strain;
        let stop = monitor::monitor(s, &self.params.loading, &o, self.params.energy_floor);
        self.last = o;
        stop
    }
}
