//! Coupling of the pore fluid (`crate::fluid`) to the DEM: parameters from the scene, the
//! packing the mesh is built on, the initial fluid state, and the three fluid stages of the
//! pipeline.
//!
//! Order of a coupled step (see `crate::pipeline`):
//! `collide -> contacts -> fluid_forces -> integrate -> clumps -> plates -> fluid_geometry ->
//! fluid_remesh -> fluid_flow -> monitor`. Fluid forces are computed from the fluid state at
//! the start of the step (a pure function of the state, so a resumed run computes the same
//! forces); the flow step then sees the particles' new positions and mid-step velocities.
//!
//! Remesh criterion (a pure function of the state, see `FluidState::needs_remesh`): checked
//! every `numerics.remesh_check_interval` steps after the network's geometry follows the
//! particles: a triangle collapsed, a contact of the network opened by more than
//! `numerics.remesh_distance x radius_min`, or a contact closed that the network does not know;
//! or (only when `numerics.remesh_broken_bonds` > 0) another that many bonds broke. Broken bonds
//! need no remesh of their own: before every flow solve the S2S
//! channels take their contact's current opening from the DEM (`update_apertures`), so a crack
//! conducts as soon as it opens. (Remeshing on every broken bond, as docs/model.md words it, would
//! rebuild the mesh at nearly every step during cracking.)

use crate::chunks;
use crate::fluid::FluidForces;
use crate::fluid::mesh::{MeshParams, Packing};
use crate::fluid::network::{GeometryCheck, Network, NetworkParams, Shapes, build_network};
use crate::fluid::params::{Boundary, FluidParams, Phases};
use crate::fluid::pressure::LinearSolver;
use crate::fluid::remesh::Contacts;
use crate::fluid::state::FluidState;
use crate::fluid::step::{ApertureScratch, StepInfo, StepScratch};
use crate::scene::{self, FluidModel, Scene};
use crate::state::{Kind, State};

/// Everything the fluid stages need from the scene.
#[derive(Clone, Debug)]
pub struct Coupling {
    pub fluid: FluidParams,
    pub network: NetworkParams,
    /// Remesh distance [m].
    pub remesh_distance: f64,
    /// Remesh after this many more broken bonds.
    pub remesh_broken_bonds: u64,
    pub saturation: f64,
}

impl Coupling {
    /// `None` for a dry scene.
    pub fn from_scene(scene: &Scene) -> Option<Coupling> {
        let f = &scene.fluid;
        if f.model == FluidModel::None {
            return None;
        }
        let mut fluid = FluidParams {
            phases: if f.model == FluidModel::Single { Phases::Water } else { Phases::TwoPhase },
            boundary: f.boundary,
            mu_w: f.water_viscosity,
            mu_a: f.air_viscosity,
            solver: match scene.numerics.pressure_solver {
                scene::PressureSolver::Cholesky => LinearSolver::Cholesky,
                scene::PressureSolver::Cg => LinearSolver::Cg { tol: scene.numerics.pressure_tolerance, max_iter: 500 },
            },
            ..Default::default()
        };
        fluid.eos.k_w = f.water_bulk_modulus;
        fluid.flow_interval = scene.numerics.flow_interval;
        fluid.remesh_check_interval = scene.numerics.remesh_check_interval;
        fluid.remesh_every = scene.numerics.remesh_every;
        fluid.distribution = f.saturation_distribution;
        fluid.lubrication = f.lubrication;
        fluid.capillary = f.capillary.then(|| crate::fluid::capillary::Capillary { surface_tension: f.surface_tension, ..Default::default() });
        fluid.channel_loss = f.channel_loss;
        fluid.eos.p0 = scene::P0;
        fluid.eos.p_floor = f.cavitation_pressure;
        fluid.inflow = f.boundary_fluid;
        // A drained specimen also drains along the (frictionless, lubricated) plates: the thin
        // gaps between a plate and the rough specimen face are held at p0 instead of being
        // squeezed shut by the plate. A sealed specimen keeps them sealed; their pressure then
        // acts on the plate (see `Coupling::plate_forces`).
        fluid.drained_faces = crate::fluid::mesh::BOUNDARY_OUTLINE | crate::fluid::mesh::BOUNDARY_PLATE_BOTTOM | crate::fluid::mesh::BOUNDARY_PLATE_TOP;
        let s = &scene.specimen;
        let mut network = network_params(scene);
        if fluid.boundary == Boundary::Drained {
            // the S2S slits of the outline contacts lead to the (drained) outside
            network.mesh.open_sides = crate::fluid::mesh::BOUNDARY_OUTLINE;
        }
        Some(Coupling {
            fluid,
            network,
            remesh_distance: scene.numerics.remesh_distance * s.radius_min,
            remesh_broken_bonds: scene.numerics.remesh_broken_bonds,
            saturation: f.saturation,
        })
    }

    fn broken_level(&self, s: &State) -> u64 {
        if self.remesh_broken_bonds == 0 {
            return 0;
        }
        s.counters.broken.iter().sum::<u64>() / self.remesh_broken_bonds
    }

    /// S2S apertures from the DEM: each S2S channel's opening becomes its contact's current
    /// opening (0 while bonded; distance beyond the rest distance once broken or for a later
    /// contact; distance beyond touching when the pair has left the interaction list). The
    /// interactions are sorted by (i, j) without repeats, so a pair has at most one. Each channel
    /// first tries the interaction it found last time (`hint`, checked before use: the list
    /// changes only at contact-list rebuilds); otherwise a merge of the channels (sorted by
    /// pair) with the interactions finds it, in fixed chunks of channels (each chunk starts its
    /// merge at its first missed pair's particle, by bisection), in parallel. What a channel
    /// gets does not depend on the hint. The openings then reach the channels: while the
    /// scratch is `synced` with this network, only those that changed (most are bonds, or
    /// closed contacts, at 0 from step to step), else all of them in channel order, in
    /// parallel; the same channels change either way.
    ///
    /// While synced, only the channels that were not at an intact bond at the last update
    /// (`ApertureScratch::live`) and those whose bond broke since (the pairs appended to
    /// `State::broken_bonds`, found by bisection in the pair order) are looked at: an intact
    /// bond's opening is 0, and a bond stays intact until the contact kernel breaks it and
    /// records it there. The openings are the same as those of a pass over every channel
    /// (tests/fluid_coupled.rs compares them along a cracking run).
    #[inline(never)]
    pub fn update_apertures(s: &mut State, w: &mut ApertureScratch) {
        let remeshes = s.fluid.remeshes;
        let net = &s.fluid.network;
        // a scratch in step with this remesh count was made for this network (its S2S list,
        // 33k entries on wet_100, is compared in full, serially, only otherwise)
        let synced = w.is_synced(remeshes);
        if !synced {
            if w.by_pair != net.s2s_by_pair {
                w.s2s = net.s2s_in_channel_order();
                w.by_pair.clone_from(&net.s2s_by_pair);
            }
            w.pairs.clear();
            w.pairs.extend(net.s2s_by_pair.iter().map(|&c| net.channel_vertices[c as usize]));
        }
        let breaks = s.broken_bonds.i.len();
        // the live list holds for this network (it was made before `synced` was set) and the
        // breaks recorded so far
        let live_only = synced && w.breaks_seen <= breaks;
        let (c, p) = (&s.interactions, &s.particles);
        let m = w.pairs.len();
        w.open.resize(m, f64::NAN);
        w.hint.resize(m, u32::MAX);
        let changed = if live_only {
            w.add_broken(&s.broken_bonds.i[w.breaks_seen..], &s.broken_bonds.j[w.breaks_seen..]);
            let (hint, pairs) = (&w.hint, &w.pairs);
            // per chunk of the live list: (slot, opening, hint) of each slot, in slot order
            let found: Vec<Vec<(u32, f64, u32)>> = chunks::map(crate::fluid::parallel(w.live.len()), chunks::FLUID, &w.live[..], |q, slots: &[u32]| {
                let _span = crate::spans::chunk("fluid_apertures", q);
                let mut k = None;
                slots
                    .iter()
                    .map(|&t| {
                        let (new, h) = slot_opening(c, p, pairs[t as usize], hint[t as usize], &mut k);
                        (t, new, h)
                    })
                    .collect()
            });
            let mut changed = Vec::new();
            for (t, new, h) in found.into_iter().flatten() {
                let t = t as usize;
                w.hint[t] = h;
                if new != w.open[t] {
                    changed.push(t as u32);
                }
                w.open[t] = new;
            }
            vec![changed]
        } else {
            let (open, hint, pairs) = (&mut w.open, &mut w.hint, &w.pairs);
            // per chunk: the slots (pair order) whose opening changed when synced, and those
            // not at an intact bond
            let parts = chunks::map(crate::fluid::parallel(m), chunks::FLUID, (&mut open[..], &mut hint[..]), |q, (out, hints)| {
                let _span = crate::spans::chunk("fluid_apertures", q);
                let first = q * chunks::FLUID;
                let pairs = &pairs[first..first + out.len()];
                let (mut changed, mut live) = (Vec::new(), Vec::new());
                // merge cursor: None until a hint misses, then the first interaction not before
                // the pair (the first of its particle i by bisection, advanced from there)
                let mut k: Option<usize> = None;
                for (t, ((o, h), &pair)) in out.iter_mut().zip(hints.iter_mut()).zip(pairs).enumerate() {
                    let (new, found) = slot_opening(c, p, pair, *h, &mut k);
                    *h = found;
                    if found == u32::MAX || Kind::from_u32(c.kind[found as usize]) != Kind::Bond {
                        live.push((first + t) as u32);
                    }
                    if synced && new != *o {
                        changed.push((first + t) as u32);
                    }
                    *o = new;
                }
                (changed, live)
            });
            let (changed, live): (Vec<_>, Vec<_>) = parts.into_iter().unzip();
            w.live.clear();
            w.live.extend(live.into_iter().flatten());
            changed
        };
        w.breaks_seen = breaks;
        let net = &mut s.fluid.network;
        let open = &w.open;
        let n_changed: usize = changed.iter().map(Vec::len).sum();
        if synced && n_changed <= m / SERIAL_OPENINGS {
            for &k in changed.iter().flatten() {
                net.set_s2s_opening(net.s2s_by_pair[k as usize] as usize, open[k as usize]);
            }
        } else {
            net.set_s2s_openings(&w.s2s, open);
            w.synced = Some(remeshes);
        }
    }

    fn plates(s: &State) -> Option<[f64; 2]> {
        (s.plates.active != 0).then_some([s.plates.bottom_y, s.plates.top_y])
    }

    /// Plate positions [bottom y, top y] for the network's plate vertices (m).
    fn plate_ys(s: &State) -> [f64; 2] {
        [s.plates.bottom_y, s.plates.top_y]
    }

    /// Builds the pore network of the current state.
    pub fn network(&self, s: &State) -> Result<Network, String> {
        let mut np = self.network.clone();
        np.mesh.plates = Coupling::plates(s);
        network_of(s, &np)
    }

    /// Initial fluid state at p0 with the scene's saturation.
    pub fn initial(&self, s: &State) -> Result<FluidState, String> {
        let net = self.network(s)?;
        Ok(FluidState::new(net, self.broken_level(s), self.saturation, &self.fluid))
    }

    /// Fluid forces on the plates as plate totals [N] (positive = pushing the plate outward):
    /// part of the plate stress and of the plate's work.
    pub fn plate_forces(f: &FluidForces) -> (f64, f64) {
        (f.plate_fy[1], -f.plate_fy[0])
    }

    /// Stage `fluid_forces`: per-particle forces of the current pressures, into `out` (its
    /// vectors are reused from step to step).
    pub fn forces_into(&self, s: &State, out: &mut FluidForces) {
        crate::fluid::forces::fluid_forces_into(&s.fluid.network, &s.fluid.pressure, self.fluid.eos.p0, out);
        if !self.fluid.lubrication && self.fluid.capillary.is_none() {
            return;
        }
        let (f, p, mut wet) = (&s.fluid, &s.particles, Vec::new());
        f.water_fractions_into(&self.fluid, &mut wet);
        if self.fluid.lubrication {
            let kin = crate::fluid::lubrication::Kinematics { x: &p.x, y: &p.y, vx: &p.vx, vy: &p.vy, r: &p.radius };
            crate::fluid::lubrication::add_forces(&f.network, &wet, &kin, self.fluid.mu_w, &mut out.fx, &mut out.fy);
        }
        if let Some(cap) = &self.fluid.capillary {
            let cells =
                crate::fluid::capillary::Cells { wet: &wet, air_mass: &f.air_mass, cavitated: &f.cavitated, volume: &f.volume, volume_floor: &f.volume_floor };
            crate::fluid::capillary::add_network_forces(&f.network, &cells, cap, &p.x, &p.y, &p.radius, &mut out.fx, &mut out.fy);
        }
    }

    /// Stage `fluid_geometry`: on check steps the network's walls follow the particles to
    /// their current positions (the flow's geometry between rebuilds, and the first half of
    /// the remesh check); the outcome goes to [`Coupling::needs_remesh`].
    pub fn follow_particles(&self, s: &mut State, shapes: &mut Shapes) -> Option<GeometryCheck> {
        let level = self.broken_level(s);
        let plates = Coupling::plate_ys(s);
        let p = &s.particles;
        s.fluid.follow_particles(&p.x, &p.y, &p.radius, plates, level, &self.fluid, shapes)
    }

    /// Stage `fluid_remesh`, first half: whether the network must be rebuilt (the remesh
    /// criterion, `FluidState::needs_remesh`), given this step's [`Coupling::follow_particles`]
    /// outcome.
    pub fn needs_remesh(&self, s: &State, geometry: Option<GeometryCheck>) -> bool {
        let level = self.broken_level(s);
        let (p, c) = (&s.particles, &s.interactions);
        let contacts = Contacts { i: &c.i, j: &c.j, kind: &c.kind, apart: Kind::Candidate as u32 };
        s.fluid.needs_remesh(&p.x, &p.y, &p.radius, &contacts, self.remesh_distance, level, &self.fluid, geometry)
    }

    /// Stage `fluid_remesh`, second half: rebuilds the network from the current packing and
    /// transfers the fluid content to it, or says why it could not.
    pub fn rebuild(&self, s: &mut State) -> Result<(), String> {
        let level = self.broken_level(s);
        let plates = Coupling::plate_ys(s);
        // the old network's triangle keys (for the transfer) while the new network is built:
        // the triangulation is serial, so a second thread is free for them
        let (net, old_keys) = rayon::join(|| self.network(s), || crate::fluid::remesh::triangle_keys(&s.fluid.network));
        let p = &s.particles;
        s.fluid.remesh(net?, &old_keys, &p.x, &p.y, &p.radius, plates, level, &self.fluid);
        Ok(())
    }

    /// Stage `fluid_flow`: one coupled flow step with the particles' mid-step velocities.
    pub fn flow(&self, s: &mut State, scratch: &mut StepScratch) -> StepInfo {
        let plate_vy = [0.0, if s.plates.active != 0 { s.plates.top_velocity } else { 0.0 }];
        let dt = s.counters.dt;
        if s.fluid.exchanges_next(&self.fluid) {
            Coupling::update_apertures(s, &mut scratch.apertures);
        }
        let info = s.fluid.step(scratch, &s.particles.vx, &s.particles.vy, plate_vy, dt, &self.fluid);
        let c = &mut s.counters;
        c.max_pore_pressure = c.max_pore_pressure.max(info.max_pressure);
        c.pore_pressure_sum += info.mean_pressure;
        c.fluid_steps += 1;
        info
    }
}

/// Network options of a scene (also used by the permeability mode of dry scenes).
pub fn network_params(scene: &Scene) -> NetworkParams {
    let s = &scene.specimen;
    NetworkParams {
        mesh: MeshParams::from_radii(s.radius_min, 0.5 * (s.radius_min + s.radius_max), None),
        thickness: scene.fluid_depth(),
        residual_aperture: scene.fluid.residual_aperture,
        pore_model: scene.fluid.pore_model,
    }
}

/// Builds the pore network of a state without plates (the permeability mode), with the
/// inlet and outlet faces `open_sides` open to reservoirs.
pub fn network_without_plates(scene: &Scene, s: &State, open_sides: u32) -> Result<Network, String> {
    let mut np = network_params(scene);
    np.mesh.open_sides = open_sides;
    network_of(s, &np)
}

/// The pore network of the state's particles and contacts with the given options.
fn network_of(s: &State, np: &NetworkParams) -> Result<Network, String> {
    let (pairs, bonded, opening) = contacts_of(s);
    let p = &s.particles;
    let packing = Packing { x: &p.x, y: &p.y, r: &p.radius, pairs: &pairs, bonded: &bonded, opening: &opening };
    build_network(&packing, np)
}

/// The DEM contacts the mesh needs: bonds, broken bonds still touching and later contacts, with
/// the normal opening of the non-bonded ones (distance beyond touching, >= 0).
pub fn contacts_of(s: &State) -> (Vec<[u32; 2]>, Vec<bool>, Vec<f64>) {
    let (c, p) = (&s.interactions, &s.particles);
    let (mut pairs, mut bonded, mut opening) = (Vec::new(), Vec::new(), Vec::new());
    for k in 0..c.len() {
        let kind = Kind::from_u32(c.kind[k]);
        if kind == Kind::Candidate {
            continue;
        }
        pairs.push([c.i[k], c.j[k]]);
        bonded.push(kind == Kind::Bond);
        opening.push(contact_opening(c, p, k));
    }
    (pairs, bonded, opening)
}

/// Distance of the centres of particles i and j [m].
fn centre_distance(p: &crate::state::Particles, i: usize, j: usize) -> f64 {
    ((p.x[j] - p.x[i]).powi(2) + (p.y[j] - p.y[i]).powi(2)).sqrt()
}

/// The changed openings of [`Coupling::update_apertures`] are written one by one, serially,
/// while they are at most one in this many of the S2S channels; more go through the parallel
/// pass over all channels (the same writes).
const SERIAL_OPENINGS: usize = 16;

/// The opening of the S2S channel of particle pair `[i, j]` (see
/// [`Coupling::update_apertures`]) and the index of its interaction (u32::MAX: none), trying
/// `hint` first and else merging from the cursor `k` (None: by bisection), which it advances.
fn slot_opening(c: &crate::state::Interactions, p: &crate::state::Particles, [i, j]: [u32; 2], hint: u32, k: &mut Option<usize>) -> (f64, u32) {
    let is = |k: usize| k < c.len() && (c.i[k], c.j[k]) == (i, j);
    let found = if is(hint as usize) {
        Some(hint as usize)
    } else {
        let at = crate::csr::first_pair_not_before(&c.i, &c.j, *k, [i, j]);
        *k = Some(at);
        is(at).then_some(at)
    };
    match found {
        Some(f) => (contact_opening(c, p, f), f as u32),
        None => {
            let (iu, ju) = (i as usize, j as usize);
            ((centre_distance(p, iu, ju) - p.radius[iu] - p.radius[ju]).max(0.0), u32::MAX)
        }
    }
}

/// Normal opening of interaction k as the pore network sees it [m]: 0 for an intact bond,
/// else the centre distance beyond the rest distance d_ref (>= 0).
fn contact_opening(c: &crate::state::Interactions, p: &crate::state::Particles, k: usize) -> f64 {
    if Kind::from_u32(c.kind[k]) == Kind::Bond {
        return 0.0;
    }
    (centre_distance(p, c.i[k] as usize, c.j[k] as usize) - c.d_ref[k]).max(0.0)
}
