//! The simulation state: plain structure-of-arrays data, nothing else.
//!
//! Everything that influences the next step lives here, so a snapshot is this struct archived
//! whole (rkyv) and a state hash is the blake3 of those bytes. The pipeline (`crate::pipeline`)
//! holds only scratch memory that it can rebuild at any time from the state.
//!
//! Invariants (ARCHITECTURE.md, determinism):
//! - only `u32`, `u64` and `f64` in serialized state;
//! - particles are stored in a canonical order fixed at creation (spatially sorted);
//! - interactions are sorted by `(i, j)` with `i < j`, always;
//! - the record of broken bonds is appended in step order, then interaction order.

pub mod clumps;
pub mod hash;
pub mod interactions;
pub mod particles;
pub mod plates;

use FieldMut::{F64, U32, U64};
pub use clumps::Clumps;
pub use interactions::{BondClass, Interactions, Kind};
pub use particles::{NO_CLUMP, Particles, Phase};
pub use plates::Plates;

/// Layout tag of the archived state; bump whenever a field is added, removed or reordered.
pub const LAYOUT_VERSION: u32 = 5;

/// Step counters and run-level scalars.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Counters {
    /// Steps done.
    pub step: u64,
    /// Simulated time [s].
    pub time: f64,
    /// Time step [s], fixed at the start of the run.
    pub dt: f64,
    /// Broken bonds so far per class, indexed by [`BondClass::index`] (read it with
    /// [`Counters::broken`]; the array is hashed as it is).
    pub broken: [u64; 3],
    /// Bonds at creation per class ([`BondClass::index`]; [`Counters::bonds_initial`]).
    pub bonds_initial: [u64; 3],
    /// Interaction evaluations so far per class ([`BondClass::index`];
    /// [`Counters::evaluations`]); work counters, in the state so that a resumed run reports
    /// the whole run's work.
    pub evaluations: [u64; 3],
    /// Work done on the specimen by the moving plate [J].
    pub plate_work: f64,
    /// Largest stress seen [Pa] (mean of the plates).
    pub peak_stress: f64,
    /// Plate strain at the largest stress [-].
    pub strain_at_peak: f64,
    /// Step of the largest stress.
    pub peak_step: u64,
    /// Mean plate stress low-pass filtered over one wave transit [Pa] (the after-peak rule).
    pub filtered_stress: f64,
    /// Largest filtered stress seen [Pa].
    pub filtered_peak: f64,
    /// Broken bonds (all classes) when the filtered peak was reached.
    pub broken_at_filtered_peak: u64,
    /// Total water + air mass at the start [kg] (fluid runs).
    pub fluid_mass0: f64,
    /// Largest cell pressure seen [Pa] (fluid runs).
    pub max_pore_pressure: f64,
    /// Sum over fluid steps of the mean cell pressure [Pa], and the number of fluid steps.
    pub pore_pressure_sum: f64,
    pub fluid_steps: u64,
    /// Number of contact-list rebuilds.
    pub rebuilds: u64,
    /// 1 once a stop rule fired.
    pub finished: u32,
}

/// The per-class counters by [`BondClass`]: the one place that turns a class into an index.
impl Counters {
    /// Bonds of `class` broken so far.
    #[inline]
    pub fn broken(&self, class: BondClass) -> u64 {
        self.broken[class.index()]
    }
    /// The broken-bond count of `class`, to add to (or set, in tests).
    #[inline]
    pub fn broken_mut(&mut self, class: BondClass) -> &mut u64 {
        &mut self.broken[class.index()]
    }
    /// Bonds of `class` at creation.
    #[inline]
    pub fn bonds_initial(&self, class: BondClass) -> u64 {
        self.bonds_initial[class.index()]
    }
    /// Bonds of `class` at creation, to count them while the specimen is bonded.
    #[inline]
    pub fn bonds_initial_mut(&mut self, class: BondClass) -> &mut u64 {
        &mut self.bonds_initial[class.index()]
    }
    /// Interaction evaluations of `class` so far.
    #[inline]
    pub fn evaluations(&self, class: BondClass) -> u64 {
        self.evaluations[class.index()]
    }
}

/// A mutable view of one state field, by element type.
pub enum FieldMut<'a> {
    F64(&'a mut [f64]),
    U32(&'a mut [u32]),
    U64(&'a mut [u64]),
}

/// Broken bonds, one record each, appended when they broke.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct BrokenBonds {
    pub i: Vec<u32>,
    pub j: Vec<u32>,
    /// `BondClass as u32`.
    pub class: Vec<u32>,
    /// Step at which it broke.
    pub step: Vec<u64>,
    /// 0 tension, 1 shear.
    pub mode: Vec<u32>,
}

impl BrokenBonds {
    pub fn len(&self) -> usize {
        self.i.len()
    }
    pub fn is_empty(&self) -> bool {
        self.i.is_empty()
    }
}

/// The whole state.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct State {
    pub particles: Particles,
    pub interactions: Interactions,
    pub broken_bonds: BrokenBonds,
    pub plates: Plates,
    pub clumps: Clumps,
    /// Pore fluid (network, masses, pressures); empty for a dry scene.
    pub fluid: crate::fluid::state::FluidState,
    pub counters: Counters,
    /// Out-of-plane thickness t [m].
    pub thickness: f64,
    /// Initial specimen width used for stresses [m].
    pub width: f64,
}

/// Values per piece of [`State::canonicalize`] (64 KiB of f64).
const CANON_PIECE: usize = 8192;

/// States with fewer float values than this are canonicalised on the calling thread.
const CANON_PAR_MIN: usize = 1 << 16;

/// Turns every -0.0 of `v` into 0.0 (other values keep their bits) and returns the index of
/// its first non-finite value. Blocks of 64 values are first tested for either case with
/// bit operations (no branch per value); only a block that has one is rewritten.
fn canonical_piece(v: &mut [f64]) -> Option<usize> {
    const NEG_ZERO: u64 = 1 << 63;
    const EXP: u64 = 0x7ff << 52;
    let mut first = None;
    for (b, block) in v.chunks_mut(64).enumerate() {
        let odd = block.iter().fold(false, |a, x| {
            let bits = x.to_bits();
            a | (bits == NEG_ZERO) | (bits & EXP == EXP)
        });
        if !odd {
            continue;
        }
        for (k, x) in block.iter_mut().enumerate() {
            if !x.is_finite() && first.is_none() {
                first = Some(b * 64 + k);
            }
            *x += 0.0;
        }
    }
    first
}

impl State {
    /// Canonicalises `-0.0` to `0.0` in every float array (x + 0.0 does exactly that) and
    /// reports the first non-finite value (in field order, then index order) as an error
    /// naming the field and index.
    ///
    /// It runs before every hash, so it is built to cost a read of the state and no more: the
    /// arrays are cut into pieces of `CANON_PIECE` values, checked in parallel (each piece on
    /// its own; the result is the same on any thread count), and a piece is only written when
    /// it holds a -0.0 or a non-finite value, found with branch-free bit tests the compiler
    /// vectorises. An untouched piece leaves its cache lines clean.
    pub fn canonicalize(&mut self) -> Result<(), String> {
        use rayon::prelude::*;
        let mut fields: Vec<(&'static str, &mut [f64])> = Vec::new();
        self.visit_mut(&mut |name, v| {
            if let FieldMut::F64(v) = v {
                fields.push((name, v));
            }
        });
        let total: usize = fields.iter().map(|f| f.1.len()).sum();
        // (field, offset of the piece in it, the piece)
        let mut pieces: Vec<(usize, usize, &mut [f64])> = Vec::with_capacity(total / CANON_PIECE + fields.len());
        for (q, (_, v)) in fields.iter_mut().enumerate() {
            for (k, piece) in v.chunks_mut(CANON_PIECE).enumerate() {
                pieces.push((q, k * CANON_PIECE, piece));
            }
        }
        // every piece is canonicalised, then the first bad one in piece order is named
        let check = |(q, at, piece): &mut (usize, usize, &mut [f64])| canonical_piece(piece).map(|k| (*q, *at + k));
        let found: Vec<Option<(usize, usize)>> =
            if total >= CANON_PAR_MIN { pieces.par_iter_mut().map(check).collect() } else { pieces.iter_mut().map(check).collect() };
        let bad = found.into_iter().flatten().next();
        match bad {
            Some((q, k)) => Err(format!("non-finite value in state: {}[{k}] = {}", fields[q].0, fields[q].1[k])),
            None => Ok(()),
        }
    }

    /// Visits every field of the state with its name (`particles.x`, `interactions.shear_force`,
    /// ...); scalars are visited as one-element arrays. The one list of fields that diff,
    /// canonicalisation and stage hashes share.
    pub fn visit_mut<'s>(&'s mut self, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        let State { particles, interactions, broken_bonds, plates, clumps, fluid, counters, thickness, width } = self;
        Self::visit_particles(particles, f);
        Self::visit_interactions(interactions, f);
        Self::visit_broken_bonds(broken_bonds, f);
        Self::visit_plates(plates, f);
        Self::visit_clumps(clumps, f);
        Self::visit_fluid(fluid, f);
        Self::visit_counters(counters, thickness, width, f);
    }

    /// The `particles` part of [`State::visit_mut`], in its order.
    fn visit_particles<'s>(p: &'s mut Particles, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("particles.x", F64(&mut p.x));
        f("particles.y", F64(&mut p.y));
        f("particles.theta", F64(&mut p.theta));
        f("particles.vx", F64(&mut p.vx));
        f("particles.vy", F64(&mut p.vy));
        f("particles.omega", F64(&mut p.omega));
        f("particles.radius", F64(&mut p.radius));
        f("particles.mass", F64(&mut p.mass));
        f("particles.inertia", F64(&mut p.inertia));
        f("particles.fixity", U32(&mut p.fixity));
        f("particles.clump", U32(&mut p.clump));
        f("particles.x_ref", F64(&mut p.x_ref));
        f("particles.y_ref", F64(&mut p.y_ref));
        f("particles.phase", U32(&mut p.phase));
        f("particles.aggregate", U32(&mut p.aggregate));
        f("particles.x0", F64(&mut p.x0));
        f("particles.y0", F64(&mut p.y0));
    }

    /// The `interactions` part of [`State::visit_mut`], in its order.
    fn visit_interactions<'s>(c: &'s mut Interactions, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("interactions.i", U32(&mut c.i));
        f("interactions.j", U32(&mut c.j));
        f("interactions.kind", U32(&mut c.kind));
        f("interactions.class", U32(&mut c.class));
        f("interactions.d_ref", F64(&mut c.d_ref));
        f("interactions.shear_force", F64(&mut c.shear_force));
        f("interactions.kn", F64(&mut c.kn));
        f("interactions.ks", F64(&mut c.ks));
        f("interactions.tensile_limit", F64(&mut c.tensile_limit));
        f("interactions.shear_limit", F64(&mut c.shear_limit));
    }

    /// The `broken_bonds` part of [`State::visit_mut`], in its order.
    fn visit_broken_bonds<'s>(b: &'s mut BrokenBonds, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("broken_bonds.i", U32(&mut b.i));
        f("broken_bonds.j", U32(&mut b.j));
        f("broken_bonds.class", U32(&mut b.class));
        f("broken_bonds.step", U64(&mut b.step));
        f("broken_bonds.mode", U32(&mut b.mode));
    }

    /// The `plates` part of [`State::visit_mut`], in its order.
    fn visit_plates<'s>(pl: &'s mut Plates, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("plates.top_y", F64(std::slice::from_mut(&mut pl.top_y)));
        f("plates.bottom_y", F64(std::slice::from_mut(&mut pl.bottom_y)));
        f("plates.top_y0", F64(std::slice::from_mut(&mut pl.top_y0)));
        f("plates.bottom_y0", F64(std::slice::from_mut(&mut pl.bottom_y0)));
        f("plates.top_velocity", F64(std::slice::from_mut(&mut pl.top_velocity)));
        f("plates.active", U32(std::slice::from_mut(&mut pl.active)));
    }

    /// The `clumps` part of [`State::visit_mut`], in its order.
    fn visit_clumps<'s>(k: &'s mut Clumps, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("clumps.x", F64(&mut k.x));
        f("clumps.y", F64(&mut k.y));
        f("clumps.theta", F64(&mut k.theta));
        f("clumps.vx", F64(&mut k.vx));
        f("clumps.vy", F64(&mut k.vy));
        f("clumps.omega", F64(&mut k.omega));
        f("clumps.mass", F64(&mut k.mass));
        f("clumps.inertia", F64(&mut k.inertia));
        f("clumps.member_start", U32(&mut k.member_start));
        f("clumps.members", U32(&mut k.members));
        f("clumps.member_dx", F64(&mut k.member_dx));
        f("clumps.member_dy", F64(&mut k.member_dy));
    }

    /// The `fluid` part of [`State::visit_mut`], in its order.
    fn visit_fluid<'s>(fl: &'s mut crate::fluid::state::FluidState, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("fluid.water_mass", F64(&mut fl.water_mass));
        f("fluid.air_mass", F64(&mut fl.air_mass));
        f("fluid.pressure", F64(&mut fl.pressure));
        f("fluid.cavitated", U32(&mut fl.cavitated));
        f("fluid.volume", F64(&mut fl.volume));
        f("fluid.volume_floor", F64(&mut fl.volume_floor));
        f("fluid.dp_warm", F64(fl.dp_warm.as_flattened_mut()));
        f("fluid.boundary_water_in", F64(std::slice::from_mut(&mut fl.boundary_water_in)));
        f("fluid.boundary_air_in", F64(std::slice::from_mut(&mut fl.boundary_air_in)));
        f("fluid.time", F64(std::slice::from_mut(&mut fl.time)));
        f("fluid.steps", U64(std::slice::from_mut(&mut fl.steps)));
        f("fluid.remeshes", U64(std::slice::from_mut(&mut fl.remeshes)));
        f("fluid.broken_ref", U64(std::slice::from_mut(&mut fl.broken_ref)));
        f("fluid.flow_time", F64(std::slice::from_mut(&mut fl.flow_time)));
        f("fluid.exchanges", U64(std::slice::from_mut(&mut fl.exchanges)));
        f("fluid.solver_iterations", U64(std::slice::from_mut(&mut fl.solver_iterations)));
        let net = &mut fl.network;
        f("fluid.network.plate_vertex_plate", U32(&mut net.plate_vertex_plate));
        f("fluid.network.plate_vertex_particle", U32(&mut net.plate_vertex_particle));
        f("fluid.network.plate_vertex_x", F64(&mut net.plate_vertex_x));
        f("fluid.network.cell_volume", F64(&mut net.cell_volume));
        f("fluid.network.cell_centroid_x", F64(&mut net.cell_centroid_x));
        f("fluid.network.cell_centroid_y", F64(&mut net.cell_centroid_y));
        f("fluid.network.cell_boundary", U32(&mut net.cell_boundary));
        f("fluid.network.channel_cells", U32(net.channel_cells.as_flattened_mut()));
        f("fluid.network.channel_width", F64(&mut net.channel_width));
        f("fluid.network.channel_length", F64(&mut net.channel_length));
        f("fluid.network.channel_conductance", F64(&mut net.channel_conductance));
        f("fluid.network.channel_kind", U32(&mut net.channel_kind));
        f("fluid.network.channel_contact", U32(&mut net.channel_contact));
        f("fluid.network.channel_opening", F64(&mut net.channel_opening));
        f("fluid.network.channel_vertices", U32(net.channel_vertices.as_flattened_mut()));
        f("fluid.network.s2s_by_pair", U32(&mut net.s2s_by_pair));
        f("fluid.network.tri_vertex", U32(net.tri_vertex.as_flattened_mut()));
        f("fluid.network.tri_cell", U32(&mut net.tri_cell));
        f("fluid.network.tri_area0", F64(&mut net.tri_area0));
        f("fluid.network.tri_fluid_area", F64(&mut net.tri_fluid_area));
        f("fluid.network.wall_owner_start", U32(&mut net.wall_owner_start));
        f("fluid.network.wall_owner", U32(&mut net.wall_owner));
        f("fluid.network.wall_cell", U32(&mut net.wall_cell));
        f("fluid.network.wall_ax", F64(&mut net.wall_ax));
        f("fluid.network.wall_ay", F64(&mut net.wall_ay));
        f("fluid.network.wall_member_start", U32(&mut net.wall_member_start));
        f("fluid.network.wall_member", U32(&mut net.wall_member));
        f("fluid.network.cell_wall_start", U32(&mut net.cell_wall_start));
        f("fluid.network.cell_wall", U32(&mut net.cell_wall));
        f("fluid.network.wall_rx", F64(&mut net.wall_rx));
        f("fluid.network.wall_ry", F64(&mut net.wall_ry));
        f("fluid.network.cell_wall_owner", U32(&mut net.cell_wall_owner));
        f("fluid.network.wall_sweep_start", U32(&mut net.wall_sweep_start));
        f("fluid.network.wall_sweep", U32(&mut net.wall_sweep));
        f("fluid.network.sweep_item", U32(&mut net.sweep_item));
        f("fluid.network.edge_pairs", U32(net.edge_pairs.as_flattened_mut()));
        f("fluid.network.edge_barrier", U32(&mut net.edge_barrier));
        f("fluid.network.edge_gap0", F64(&mut net.edge_gap0));
        f("fluid.network.n_particles", U32(std::slice::from_mut(&mut net.n_particles)));
        f("fluid.network.pore_model", U32(std::slice::from_mut(&mut net.pore_model)));
        f("fluid.network.thickness", F64(std::slice::from_mut(&mut net.thickness)));
        f("fluid.network.residual_aperture", F64(std::slice::from_mut(&mut net.residual_aperture)));
        f("fluid.network.bbox_xmin", F64(std::slice::from_mut(&mut net.bbox_xmin)));
        f("fluid.network.bbox_xmax", F64(std::slice::from_mut(&mut net.bbox_xmax)));
        f("fluid.network.bbox_ymin", F64(std::slice::from_mut(&mut net.bbox_ymin)));
        f("fluid.network.bbox_ymax", F64(std::slice::from_mut(&mut net.bbox_ymax)));
    }

    /// The `counters` part of [`State::visit_mut`], in its order.
    fn visit_counters<'s>(c: &'s mut Counters, thickness: &'s mut f64, width: &'s mut f64, f: &mut dyn FnMut(&'static str, FieldMut<'s>)) {
        f("counters.step", U64(std::slice::from_mut(&mut c.step)));
        f("counters.time", F64(std::slice::from_mut(&mut c.time)));
        f("counters.dt", F64(std::slice::from_mut(&mut c.dt)));
        f("counters.broken", U64(&mut c.broken));
        f("counters.evaluations", U64(&mut c.evaluations));
        f("counters.bonds_initial", U64(&mut c.bonds_initial));
        f("counters.plate_work", F64(std::slice::from_mut(&mut c.plate_work)));
        f("counters.peak_stress", F64(std::slice::from_mut(&mut c.peak_stress)));
        f("counters.strain_at_peak", F64(std::slice::from_mut(&mut c.strain_at_peak)));
        f("counters.peak_step", U64(std::slice::from_mut(&mut c.peak_step)));
        f("counters.filtered_stress", F64(std::slice::from_mut(&mut c.filtered_stress)));
        f("counters.filtered_peak", F64(std::slice::from_mut(&mut c.filtered_peak)));
        f("counters.broken_at_filtered_peak", U64(std::slice::from_mut(&mut c.broken_at_filtered_peak)));
        f("counters.rebuilds", U64(std::slice::from_mut(&mut c.rebuilds)));
        f("counters.fluid_mass0", F64(std::slice::from_mut(&mut c.fluid_mass0)));
        f("counters.max_pore_pressure", F64(std::slice::from_mut(&mut c.max_pore_pressure)));
        f("counters.pore_pressure_sum", F64(std::slice::from_mut(&mut c.pore_pressure_sum)));
        f("counters.fluid_steps", U64(std::slice::from_mut(&mut c.fluid_steps)));
        f("counters.finished", U32(std::slice::from_mut(&mut c.finished)));
        f("thickness", F64(std::slice::from_mut(thickness)));
        f("width", F64(std::slice::from_mut(width)));
    }

    /// Checks the internal consistency of a state read from outside (a snapshot): equal array
    /// lengths, indices in range, interactions sorted with i < j, clumps well formed, a positive
    /// finite time step. A snapshot can pass its hash check and still be inconsistent (the
    /// hash is not a signature); this turns such a file into an error instead of a panic.
    /// The parts are checked in this order; the first problem found is the message.
    pub fn validate(&self) -> Result<(), String> {
        let n = self.particles.len();
        self.validate_particles()?;
        self.validate_interactions(n)?;
        self.validate_broken_bonds(n)?;
        self.validate_clumps(n)?;
        if !(self.counters.dt.is_finite() && self.counters.dt > 0.0) {
            return Err(format!("time step {} is not positive", self.counters.dt));
        }
        self.validate_fluid(n)
    }

    /// Every particle array as long as `particles.x`; radius, mass and inertia positive.
    fn validate_particles(&self) -> Result<(), String> {
        let p = &self.particles;
        let n = p.len();
        for (name, len) in [
            ("y", p.y.len()),
            ("theta", p.theta.len()),
            ("vx", p.vx.len()),
            ("vy", p.vy.len()),
            ("omega", p.omega.len()),
            ("radius", p.radius.len()),
            ("mass", p.mass.len()),
            ("inertia", p.inertia.len()),
            ("fixity", p.fixity.len()),
            ("clump", p.clump.len()),
            ("x_ref", p.x_ref.len()),
            ("y_ref", p.y_ref.len()),
            ("phase", p.phase.len()),
            ("aggregate", p.aggregate.len()),
            ("x0", p.x0.len()),
            ("y0", p.y0.len()),
        ] {
            if len != n {
                return Err(format!("particles.{name} has {len} entries, particles.x has {n}"));
            }
        }
        if p.radius.iter().chain(&p.mass).chain(&p.inertia).any(|v| !(v.is_finite() && *v > 0.0)) {
            return Err("a particle radius, mass or inertia is not positive".into());
        }
        Ok(())
    }

    /// Every interaction array as long as `interactions.i`; pairs i < j < n with a known kind
    /// and class, sorted by (i, j) without repeats.
    fn validate_interactions(&self, n: usize) -> Result<(), String> {
        let c = &self.interactions;
        let m = c.len();
        for (name, len) in [
            ("j", c.j.len()),
            ("kind", c.kind.len()),
            ("class", c.class.len()),
            ("d_ref", c.d_ref.len()),
            ("shear_force", c.shear_force.len()),
            ("kn", c.kn.len()),
            ("ks", c.ks.len()),
            ("tensile_limit", c.tensile_limit.len()),
            ("shear_limit", c.shear_limit.len()),
        ] {
            if len != m {
                return Err(format!("interactions.{name} has {len} entries, interactions.i has {m}"));
            }
        }
        for k in 0..m {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            if i >= j || j >= n || c.kind[k] > 3 || c.class[k] > 2 {
                return Err(format!("interaction {k} ({i}, {j}) is out of range"));
            }
            if k > 0 && (c.i[k - 1], c.j[k - 1]) >= (c.i[k], c.j[k]) {
                return Err(format!("interactions are not sorted at {k}"));
            }
        }
        Ok(())
    }

    /// The broken-bond record: equal lengths, particles in range, known classes.
    fn validate_broken_bonds(&self, n: usize) -> Result<(), String> {
        let b = &self.broken_bonds;
        if [b.j.len(), b.class.len(), b.step.len(), b.mode.len()].iter().any(|&l| l != b.len())
            || (0..b.len()).any(|e| b.i[e] as usize >= n || b.j[e] as usize >= n || b.class[e] > 2)
        {
            return Err("broken_bonds are inconsistent".into());
        }
        Ok(())
    }

    /// The clumps: equal lengths, a well-formed member list of particles in range, and every
    /// particle's clump id in range (or [`NO_CLUMP`]).
    fn validate_clumps(&self, n: usize) -> Result<(), String> {
        let k = &self.clumps;
        let nk = k.len();
        if [k.y.len(), k.theta.len(), k.vx.len(), k.vy.len(), k.omega.len(), k.mass.len(), k.inertia.len()].iter().any(|&l| l != nk)
            || k.member_start.len() != nk + 1 && !(nk == 0 && k.member_start.len() <= 1)
            || k.members.len() != k.member_dx.len()
            || k.members.len() != k.member_dy.len()
            || k.members.iter().any(|&q| q as usize >= n)
            || k.member_start.windows(2).any(|w| w[0] > w[1])
            || k.member_start.last().is_some_and(|&e| e as usize != k.members.len())
            || self.particles.clump.iter().any(|&q| q != NO_CLUMP && q as usize >= nk)
        {
            return Err("clumps are inconsistent".into());
        }
        Ok(())
    }

    /// The pore fluid (wet states only): one value per cell of its network, and the network
    /// itself ([`crate::fluid::network::Network::validate`]).
    fn validate_fluid(&self, n: usize) -> Result<(), String> {
        let f = &self.fluid;
        if f.pressure.is_empty() {
            return Ok(());
        }
        let nc = f.network.n_cells();
        if [f.water_mass.len(), f.air_mass.len(), f.pressure.len(), f.cavitated.len(), f.volume.len(), f.volume_floor.len(), f.dp_warm.len()]
            .iter()
            .any(|&l| l != nc)
        {
            return Err("the fluid state does not match its network".into());
        }
        f.network.validate(n)
    }

    /// Current plate strain [-] (positive in compression).
    pub fn strain(&self) -> f64 {
        self.plates.strain()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Canonicalisation turns every -0.0 into 0.0, leaves every other value's bits alone
    /// (negative subnormals included), and names the first non-finite value.
    #[test]
    fn canonicalize_clears_negative_zeros_only() {
        let mut s = State::default();
        let values: Vec<f64> = (0..200).map(|k| if k % 37 == 5 { -0.0 } else { (k as f64 - 100.0) * 1e-310 }).collect();
        s.particles.x = values.clone();
        s.particles.y = vec![-0.0, 1.0, -2.5];
        s.canonicalize().unwrap();
        for (k, (a, b)) in s.particles.x.iter().zip(&values).enumerate() {
            let want = if *b == 0.0 { 0.0f64.to_bits() } else { b.to_bits() };
            assert_eq!(a.to_bits(), want, "x[{k}]");
        }
        assert_eq!(s.particles.y.iter().map(|v| v.to_bits()).collect::<Vec<_>>(), [0.0f64, 1.0, -2.5].map(f64::to_bits));
        s.particles.vy = vec![0.0, f64::NAN];
        let e = s.canonicalize().unwrap_err();
        assert!(e.contains("particles.vy[1]"), "{e}");
    }

    /// On a state large enough for the parallel pieces and on one small enough for the serial
    /// loop: every -0.0 goes, on any thread count, and the error names the first non-finite
    /// value in field order (a NaN late in an early field wins over one early in a later
    /// field), after the whole state was canonicalised.
    #[test]
    fn canonicalize_in_pieces_names_the_first_non_finite_value() {
        for n in [3 * CANON_PIECE + 77, CANON_PIECE + 5] {
            canonicalize_in_pieces(n);
        }
    }

    fn canonicalize_in_pieces(n: usize) {
        let make = || {
            let mut s = State::default();
            s.particles.x = (0..n).map(|k| if k % 1001 == 3 { -0.0 } else { k as f64 }).collect();
            s.particles.vx = (0..n).map(|k| if k % 4096 == 9 { -0.0 } else { -(k as f64) }).collect();
            s.interactions.kn = vec![-0.0; n];
            s
        };
        for threads in [1, 2, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            let mut s = make();
            pool.install(|| s.canonicalize()).unwrap();
            for v in [&s.particles.x, &s.particles.vx, &s.interactions.kn] {
                assert!(v.iter().all(|x| x.to_bits() != (-0.0f64).to_bits()));
            }
            assert_eq!(s.particles.vx[n - 1], -((n - 1) as f64));
            let mut s = make();
            s.particles.x[n - 5] = f64::INFINITY;
            s.particles.vx[CANON_PIECE + 1] = f64::NAN;
            s.interactions.kn[2] = f64::NAN;
            let e = pool.install(|| s.canonicalize()).unwrap_err();
            assert!(e.contains(&format!("particles.x[{}] = inf", n - 5)), "{e}");
            assert!(s.interactions.kn[3..].iter().all(|x| x.to_bits() == 0));
        }
    }
}
