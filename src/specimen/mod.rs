//! Specimens: the seeded generator (macropores, aggregates, a dense disk packing, labels; docs/model.md
//! section 3), CSV import, and the assembly of the initial state (bonds, clumps, plates, dt).
//!
//! Determinism: every random draw comes from `rand_pcg::Pcg64` streams derived from the scene
//! seed (one stream per sub-generator, so changing the aggregates does not move the particles);
//! particles are sorted into a canonical spatial order (row-major cells, then y, x, id).

pub mod csv;
pub mod image;
pub mod inclusions;
pub mod packing;

use crate::dem::collide::{self, CollideScratch};
use crate::dem::law::ContactLaw;
use crate::dem::{clumps, timestep};
use crate::error::{Error, Result};
use crate::scene::{AggregateModel, Scene};
use crate::state::{BondClass, Interactions, Kind, Particles, Phase, Plates, State};
use inclusions::{Aggregate, Macropore};
use rand::SeedableRng;
use rand_pcg::Pcg64;
use serde::Serialize;

/// A specimen before it becomes a state: particle geometry and labels, plus the inclusions.
#[derive(Clone, Debug, Default)]
pub struct Mesostructure {
    /// Centres [m], radii [m].
    pub x: Vec<f64>,
    pub y: Vec<f64>,
    pub r: Vec<f64>,
    /// `Phase as u32`.
    pub phase: Vec<u32>,
    /// Aggregate id (1-based), 0 = mortar.
    pub aggregate: Vec<u32>,
    /// Macropores (generated specimens only).
    pub macropores: Vec<Macropore>,
    /// Aggregate shapes, id k+1 at index k (generated specimens only).
    pub aggregates: Vec<Aggregate>,
    /// Box the specimen was made in [m].
    pub width: f64,
    pub height: f64,
    /// Pixel phase fractions [pore, mortar, aggregate] of the source image (image specimens).
    pub pixel_fractions: Option<[f64; 3]>,
}

/// Independent random stream `k` of a scene seed.
pub fn stream(seed: u64, k: u64) -> Pcg64 {
    Pcg64::seed_from_u64(seed ^ k.wrapping_mul(0x9E37_79B9_7F4A_7C15))
}

/// Default limit of the particle-count estimate; `--max-particles N` raises it.
pub const DEFAULT_MAX_PARTICLES: u64 = 5_000_000;

/// The particle limit of a scene (its `max_particles`, or the default).
pub fn particle_limit(scene: &Scene) -> u64 {
    if scene.max_particles == 0 { DEFAULT_MAX_PARTICLES } else { scene.max_particles }
}

/// Upper estimate of the particles a packing of a `width` x `height` box holds:
/// 0.9 W H / (pi r_min^2), the box at the densest disk packing of the smallest radius (about
/// 2.6 times the count a packing with r_max = 2 r_min reaches). Infinite or NaN for absurd
/// sizes, which the limit refuses too.
pub fn particle_bound(width: f64, height: f64, r_min: f64) -> f64 {
    0.9 * width * height / (std::f64::consts::PI * r_min * r_min)
}

/// Refuses a box whose particle estimate is above the scene's limit, before any work.
fn check_particle_bound(scene: &Scene, width: f64, height: f64, keys: &str) -> Result<()> {
    let n = particle_bound(width, height, scene.specimen.radius_min);
    let limit = particle_limit(scene);
    if !(n <= limit as f64) {
        return Err(Error::input(format!(
            "{keys}: a {width:.3e} x {height:.3e} m specimen of radius_min = {:.3e} m holds up to {n:.3e} particles (0.9 W H / (pi r_min^2)); the limit is {limit} (raise it with --max-particles N)",
            scene.specimen.radius_min
        )));
    }
    Ok(())
}

/// Builds the specimen a scene describes (generated, CSV or image). Sizes are checked
/// against the particle limit before anything is generated, so no input makes the packing
/// run for hours or exhaust memory.
pub fn build(scene: &Scene) -> Result<Mesostructure> {
    if let Some(p) = &scene.specimen.from_csv {
        let sp = csv::read(&scene.resolve(p))?;
        let limit = particle_limit(scene);
        if sp.len() as u64 > limit {
            return Err(Error::input(format!("specimen.from_csv: {} particles; the limit is {limit} (raise it with --max-particles N)", sp.len())));
        }
        return Ok(sp);
    }
    if let Some(p) = &scene.specimen.from_image {
        return from_image(scene, &scene.resolve(p));
    }
    let s = &scene.specimen;
    check_particle_bound(scene, s.width, s.height, "specimen.width, specimen.height, specimen.radius_min")?;
    generate(scene)
}

/// Grey levels of a scene's `[specimen.image]`.
pub fn levels(scene: &Scene) -> image::Levels {
    let m = &scene.specimen.image;
    image::Levels { aggregate: m.aggregate as u8, mortar: m.mortar as u8, pore: m.pore as u8 }
}

/// A specimen from a segmented slice: the image is filled with the dense packing; particles
/// whose centre lies on a pore pixel are removed, those on aggregate pixels get the id of their
/// 4-connected aggregate region. `[specimen] width/height` are replaced by the image extent.
pub fn from_image(scene: &Scene, path: &std::path::Path) -> Result<Mesostructure> {
    let (w, h, grey) = image::read_grey(path).map_err(|e| Error::input(format!("specimen.from_image: {e}")))?;
    let img = image::classify(w, h, &grey, levels(scene), scene.specimen.image.pixel_size).map_err(|e| Error::input(format!("specimen.from_image: {e}")))?;
    let (ew, eh) = img.extent();
    let s = &scene.specimen;
    if !(ew <= crate::scene::MAX_SIDE && eh <= crate::scene::MAX_SIDE) {
        return Err(Error::input(format!(
            "specimen.from_image: the image covers {ew:.3e} x {eh:.3e} m; allowed: at most {} m a side (check specimen.image.pixel_size)",
            crate::scene::MAX_SIDE
        )));
    }
    check_particle_bound(scene, ew, eh, "specimen.from_image, specimen.image.pixel_size, specimen.radius_min")?;
    if ew < 10.0 * s.radius_max || eh < 10.0 * s.radius_max {
        return Err(Error::input(format!(
            "specimen.from_image: the image covers {ew:.3e} x {eh:.3e} m, less than 10 particle radii; check specimen.image.pixel_size"
        )));
    }
    let disks = packing::pack_disks(ew, eh, s.radius_min, s.radius_max, &mut stream(scene.seed, 3));
    let mut sp = Mesostructure { width: ew, height: eh, ..Default::default() };
    for d in disks {
        match img.at(d.x, d.y) {
            Some((image::PixelPhase::Pore, _)) | None => continue,
            Some((image::PixelPhase::Aggregate, id)) => {
                sp.push(d.x, d.y, d.r, Phase::Aggregate, id);
            }
            Some((image::PixelPhase::Mortar, _)) => sp.push(d.x, d.y, d.r, Phase::Mortar, 0),
        }
    }
    sp.pixel_fractions = Some(img.fractions());
    sp.sort_spatially();
    Ok(sp)
}

/// Rasterises a generated specimen's mesostructure (macropores, aggregates, mortar) into a
/// label image with the scene's grey levels: an example slice for `specimen.from_image`.
pub fn label_image(sp: &Mesostructure, pixel_size: f64) -> Result<image::LabelImage> {
    let (w, h) = ((sp.width / pixel_size).round(), (sp.height / pixel_size).round());
    if !(w * h <= 1e8) {
        return Err(Error::input(format!("specimen.image.pixel_size = {pixel_size} m gives a {w} x {h} px image; allowed: at most 1e8 pixels")));
    }
    let (w, h) = (w as usize, h as usize);
    let bound: Vec<f64> = sp.aggregates.iter().map(|g| g.bounding_radius()).collect();
    Ok(image::LabelImage::rasterize(w.max(1), h.max(1), pixel_size, |x, y| {
        if sp.macropores.iter().any(|m| (x - m.x).powi(2) + (y - m.y).powi(2) < m.r * m.r) {
            image::PixelPhase::Pore
        } else if sp.aggregates.iter().zip(&bound).any(|(g, &br)| (x - g.x).powi(2) + (y - g.y).powi(2) <= br * br && g.contains(x, y)) {
            image::PixelPhase::Aggregate
        } else {
            image::PixelPhase::Mortar
        }
    }))
}

/// The seeded generator of docs/model.md section 3.
pub fn generate(scene: &Scene) -> Result<Mesostructure> {
    let s = &scene.specimen;
    let (w, h) = (s.width, s.height);
    let macropores = if s.macroporosity > 0.0 {
        inclusions::place_macropores(w, h, s.macroporosity, s.macropore_diameter_min, s.macropore_diameter_max, &mut stream(scene.seed, 1))
            .map_err(|e| Error::input(format!("specimen.macroporosity: {e}")))?
    } else {
        Vec::new()
    };
    let a = &scene.aggregate;
    let aggregates = if a.model != AggregateModel::None && a.area_fraction > 0.0 {
        let grading = match a.grading {
            crate::scene::Grading::Fuller => inclusions::Grading::Fuller,
            crate::scene::Grading::Uniform => inclusions::Grading::Uniform,
        };
        inclusions::place_aggregates(w, h, a.area_fraction, a.diameter_min, a.diameter_max, grading, &macropores, &mut stream(scene.seed, 2))
            .map_err(|e| {
                // the aggregates are placed around the pores: when they take part of the box,
                // name them too (the cause may be theirs, not the aggregates')
                if macropores.is_empty() {
                    Error::input(format!("aggregate.area_fraction: {e}"))
                } else {
                    let pore_area: f64 = macropores.iter().map(|m| std::f64::consts::PI * m.r * m.r).sum();
                    Error::input(format!(
                        "aggregate.area_fraction, specimen.macroporosity: {e}; the aggregates are placed around the {} macropores (specimen.macroporosity = {}, diameters {}-{} m), which take {:.4} of the area",
                        macropores.len(),
                        s.macroporosity,
                        s.macropore_diameter_min,
                        s.macropore_diameter_max,
                        pore_area / (w * h)
                    ))
                }
            })?
    } else {
        Vec::new()
    };
    let disks = packing::pack_disks(w, h, s.radius_min, s.radius_max, &mut stream(scene.seed, 3));
    let mut sp = Mesostructure { macropores, aggregates, width: w, height: h, ..Default::default() };
    let bound: Vec<f64> = sp.aggregates.iter().map(|g| g.bounding_radius()).collect();
    for d in disks {
        if sp.macropores.iter().any(|m| (d.x - m.x).powi(2) + (d.y - m.y).powi(2) < m.r * m.r) {
            continue;
        }
        let agg = sp
            .aggregates
            .iter()
            .zip(&bound)
            .position(|(g, &br)| (d.x - g.x).powi(2) + (d.y - g.y).powi(2) <= br * br && g.contains(d.x, d.y))
            .map_or(0, |k| k as u32 + 1);
        sp.x.push(d.x);
        sp.y.push(d.y);
        sp.r.push(d.r);
        sp.phase.push(if agg > 0 { Phase::Aggregate as u32 } else { Phase::Mortar as u32 });
        sp.aggregate.push(agg);
    }
    sp.sort_spatially();
    Ok(sp)
}

impl Mesostructure {
    /// Appends one particle.
    pub fn push(&mut self, x: f64, y: f64, r: f64, phase: Phase, aggregate: u32) {
        self.x.push(x);
        self.y.push(y);
        self.r.push(r);
        self.phase.push(phase as u32);
        self.aggregate.push(aggregate);
    }

    pub fn len(&self) -> usize {
        self.x.len()
    }
    pub fn is_empty(&self) -> bool {
        self.x.is_empty()
    }

    /// Canonical spatial order: row-major cells of size 2 r_max, then y, x, original index.
    /// Keeps neighbours close in memory.
    pub fn sort_spatially(&mut self) {
        let n = self.len();
        if n == 0 {
            return;
        }
        let rmax = self.r.iter().cloned().fold(0.0, f64::max);
        let xmin = self.x.iter().cloned().fold(f64::MAX, f64::min);
        let ymin = self.y.iter().cloned().fold(f64::MAX, f64::min);
        let cell = 4.0 * rmax;
        let mut idx: Vec<usize> = (0..n).collect();
        let key = |k: usize| {
            let cy = ((self.y[k] - ymin) / cell) as u64;
            let cx = ((self.x[k] - xmin) / cell) as u64;
            (cy, cx, self.y[k].to_bits(), self.x[k].to_bits(), k)
        };
        idx.sort_by_key(|&k| key(k));
        let perm = |v: &Vec<f64>| idx.iter().map(|&k| v[k]).collect::<Vec<f64>>();
        let permu = |v: &Vec<u32>| idx.iter().map(|&k| v[k]).collect::<Vec<u32>>();
        self.x = perm(&self.x);
        self.y = perm(&self.y);
        self.r = perm(&self.r);
        self.phase = permu(&self.phase);
        self.aggregate = permu(&self.aggregate);
    }

    /// Counts and fractions for `mesofrac pack`.
    pub fn report(&self) -> PackReport {
        let area = self.width * self.height;
        let mut counts = [0usize; 2];
        let mut parea = [0.0f64; 2];
        for k in 0..self.len() {
            let ph = Phase::of_code(self.phase[k]).index();
            counts[ph] += 1;
            parea[ph] += std::f64::consts::PI * self.r[k] * self.r[k];
        }
        let (mut pore_area, mut agg_area): (f64, f64) =
            (self.macropores.iter().map(|m| std::f64::consts::PI * m.r * m.r).sum(), self.aggregates.iter().map(|a| a.area()).sum());
        if let Some(f) = self.pixel_fractions {
            pore_area = f[0] * area;
            agg_area = f[2] * area;
        }
        let mut ids: Vec<u32> = self.aggregate.iter().cloned().filter(|&a| a > 0).collect();
        ids.sort_unstable();
        ids.dedup();
        PackReport {
            particles: self.len(),
            mortar_particles: counts[0],
            aggregate_particles: counts[1],
            aggregates: self.aggregates.len().max(ids.len()),
            macropores: self.macropores.len(),
            width_m: self.width,
            height_m: self.height,
            macroporosity: pore_area / area,
            aggregate_area_fraction: agg_area / area,
            particle_area_fraction: (parea[0] + parea[1]) / area,
            mortar_particle_area_fraction: parea[0] / area,
            aggregate_particle_area_fraction: parea[1] / area,
        }
    }
}

/// Counts per phase and area fractions of a specimen.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct PackReport {
    pub particles: usize,
    pub mortar_particles: usize,
    pub aggregate_particles: usize,
    pub aggregates: usize,
    pub macropores: usize,
    pub width_m: f64,
    pub height_m: f64,
    /// Macropore area / box area [-].
    pub macroporosity: f64,
    /// Aggregate shape area / box area [-].
    pub aggregate_area_fraction: f64,
    /// Particle area / box area [-].
    pub particle_area_fraction: f64,
    pub mortar_particle_area_fraction: f64,
    pub aggregate_particle_area_fraction: f64,
}

/// What adaptive density scaling (`numerics.adaptive_dt_gain`) added to the particles `p` of a
/// run of `scene`: (added mass / the mass without it [-], particles made heavier), against the
/// masses [`initial_state`] gives them before the scaling. Particles never change radius or
/// mass after the start, so this holds for any state of the run.
pub fn added_mass(scene: &Scene, p: &crate::state::Particles) -> (f64, u64) {
    let rho = scene.particle_density();
    let (mut base, mut added, mut n) = (0.0, 0.0, 0);
    for (&r, &m) in p.radius.iter().zip(&p.mass) {
        let m0 = crate::state::particles::sphere_mass(r, rho);
        base += m0;
        if m != m0 {
            added += m - m0;
            n += 1;
        }
    }
    (if base > 0.0 { added / base } else { 0.0 }, n)
}

/// Relative tolerance on "touching" for bond creation: the packing places disks tangent to
/// round-off, so d <= factor (r_i + r_j) (1 + BOND_TOLERANCE) is bonded.
pub const BOND_TOLERANCE: f64 = 1e-9;

/// Assembles the initial state: particles (mass, inertia), rigid clumps, bonds between touching
/// pairs with their class, the candidate list, plates touching the extreme particles, and dt.
pub fn initial_state(scene: &Scene, sp: &Mesostructure) -> Result<State> {
    if sp.is_empty() {
        return Err(Error::input("the specimen has no particles"));
    }
    let law = ContactLaw::from_scene(scene);
    let mut p = Particles::default();
    for k in 0..sp.len() {
        p.push(sp.x[k], sp.y[k], sp.r[k], law.density, Phase::from_u32(sp.phase[k]), sp.aggregate[k]);
    }
    let mut state = State { thickness: scene.thickness(), ..Default::default() };
    let mut clump_ids: Vec<u32> = Vec::new();
    if scene.aggregate.model == AggregateModel::Rigid {
        clump_ids = sp.aggregate.iter().cloned().filter(|&a| a > 0).collect();
        clump_ids.sort_unstable();
        clump_ids.dedup();
        state.clumps = clumps::build(&mut p, &clump_ids);
    }
    let factor = scene.specimen.interaction_factor;
    let rmax = sp.r.iter().cloned().fold(0.0, f64::max);
    let mut scratch = CollideScratch::default();
    let reach = (factor - 1.0) * 2.0 * rmax + 1e-6 * rmax;
    let mut bonds = Interactions::default();
    for (i, j) in collide::candidate_pairs(&p, reach, &mut scratch) {
        let (iu, ju) = (i as usize, j as usize);
        let d = ((p.x[ju] - p.x[iu]).powi(2) + (p.y[ju] - p.y[iu]).powi(2)).sqrt();
        if d <= factor * (p.radius[iu] + p.radius[ju]) * (1.0 + BOND_TOLERANCE) {
            let class = BondClass::of_pair(p.aggregate[iu], p.aggregate[ju]);
            let (kn, ks, tl, sl) = law.pair(class, p.radius[iu], p.radius[ju]);
            bonds.push(i, j, Kind::Bond, class, d, kn, ks, tl, sl);
        }
    }
    for k in 0..bonds.len() {
        *state.counters.bonds_initial_mut(BondClass::from_u32(bonds.class[k])) += 1;
    }
    let skin = scene.numerics.verlet_skin * scene.specimen.radius_min;
    collide::rebuild(&mut p, &mut bonds, &law, skin, &mut scratch);
    let (mut top, mut bottom, mut left, mut right) = (f64::MIN, f64::MAX, f64::MAX, f64::MIN);
    for k in 0..p.len() {
        top = top.max(p.y[k] + p.radius[k]);
        bottom = bottom.min(p.y[k] - p.radius[k]);
        left = left.min(p.x[k] - p.radius[k]);
        right = right.max(p.x[k] + p.radius[k]);
    }
    state.plates = Plates { top_y: top, bottom_y: bottom, top_y0: top, bottom_y0: bottom, top_velocity: 0.0, active: 1 };
    state.width = right - left;
    state.particles = p;
    state.interactions = bonds;
    let gain = scene.numerics.adaptive_dt_gain;
    if gain > 1.0 && scene.numerics.dt == 0.0 {
        timestep::scale_slow_particles(&mut state, &law, gain);
        if !clump_ids.is_empty() {
            // the clumps' masses, centres and inertias from the new member masses
            state.clumps = clumps::build(&mut state.particles, &clump_ids);
        }
    }
    state.counters.dt = if scene.numerics.dt > 0.0 { scene.numerics.dt } else { scene.numerics.dt_safety * timestep::stable_step(&state, &law) };
    Ok(state)
}
