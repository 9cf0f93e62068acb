//! Per-particle force and torque: the interaction forces gathered in a fixed order (the
//! particle's CSR list, ascending interaction index) plus the plates' contact forces and any
//! external (fluid) forces.
//!
//! Plates are frictionless rigid lines; a particle overlapping one gets F = K_wall * overlap
//! along the plate normal, compression only, with K_wall = 2 E_phase r (the pair stiffness of
//! docs/model.md with the plate as an infinite radius of the particle's material).
//!
//! Determinism: per particle, a serial sum in CSR order; the caller (`super::integrate`, which
//! fuses the gather into its pass over the particles) sums plate totals per fixed chunk.

use super::collide::{Adjacency, SIDE_J};
use super::contacts::PairForce;
use crate::state::Phase;

/// Forces acting on the particles in this step: the clump members' always (the clumps stage
/// sums them), every particle's only when asked for (`integrate`'s `keep_all`); the other
/// slots hold whatever an earlier step left.
#[derive(Clone, Debug, Default)]
pub struct ParticleForces {
    /// [N]
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    /// [N m]
    pub torque: Vec<f64>,
}

impl ParticleForces {
    pub fn resize(&mut self, n: usize) {
        self.fx.resize(n, 0.0);
        self.fy.resize(n, 0.0);
        self.torque.resize(n, 0.0);
    }
}

/// Total plate forces [N], pushing the plates outward (positive = compression).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PlateForces {
    pub top: f64,
    pub bottom: f64,
}

/// Optional extra per-particle forces (fluid), added after the contacts.
#[derive(Clone, Copy)]
pub struct External<'a> {
    pub fx: &'a [f64],
    pub fy: &'a [f64],
}

/// What a particle's force sum needs besides the particle itself.
#[derive(Clone, Copy)]
pub struct ForceInputs<'a> {
    pub adj: &'a Adjacency,
    pub pair: &'a [PairForce],
    /// Plates act (top y, bottom y) [m], or None.
    pub plates: Option<(f64, f64)>,
    /// Plate stiffness modulus per particle phase [Pa], indexed by [`Phase::index`].
    pub plate_young: [f64; 2],
    pub external: Option<External<'a>>,
}

/// Force and torque on particle q, whose adjacency entries are `own` (`Adjacency::of(q)`;
/// contacts in CSR order, then plates, then external), and its
/// contribution to the plate totals. `phase` gives the particle's stored phase code
/// (`Particles::phase`, decoded by [`Phase::of_code`]); it is read only when the particle
/// touches a plate, so the pass over the particles does not stream the phase array.
#[inline(always)]
pub fn particle_force(q: usize, own: &[u32], y: f64, r: f64, phase: impl Fn() -> u32, inp: &ForceInputs<'_>) -> ([f64; 3], PlateForces) {
    plates_and_external(q, contact_sum(own, r, inp.pair), y, r, phase, inp)
}

/// The interaction forces and torque on a particle of radius `r` [m] whose adjacency entries
/// are `own`, summed in CSR order: the first part of [`particle_force`].
#[inline(always)]
pub fn contact_sum(own: &[u32], r: f64, pair: &[PairForce]) -> [f64; 3] {
    let (mut sx, mut sy, mut st) = (0.0, 0.0, 0.0);
    for &e in own {
        let c = &pair[(e & !SIDE_J) as usize];
        // branch-free side selection: j gets the force's negation, its sign bit flipped
        // (x + (-c) == x - c exactly, the same bits as the old multiply by -1)
        let flip = ((e >> 31) as u64) << 63;
        sx += f64::from_bits(c[0].to_bits() ^ flip);
        sy += f64::from_bits(c[1].to_bits() ^ flip);
        // -F_s r on either particle
        st += c[2] * r;
    }
    [sx, sy, st]
}

/// Adds the plates' and the external forces to a particle's contact sum `s` (centre height
/// `y`, radius `r` [m]): the second part of [`particle_force`].
#[inline(always)]
pub fn plates_and_external(q: usize, s: [f64; 3], y: f64, r: f64, phase: impl Fn() -> u32, inp: &ForceInputs<'_>) -> ([f64; 3], PlateForces) {
    let [mut sx, mut sy, st] = s;
    let mut pf = PlateForces::default();
    if let Some((top, bottom)) = inp.plates {
        let kw = || super::law::plate_stiffness(inp.plate_young[Phase::of_code(phase()).index()], r);
        let o_top = y + r - top;
        if o_top > 0.0 {
            let k = kw();
            sy -= k * o_top;
            pf.top = k * o_top;
        }
        let o_bot = bottom - (y - r);
        if o_bot > 0.0 {
            let k = kw();
            sy += k * o_bot;
            pf.bottom = k * o_bot;
        }
    }
    if let Some(ext) = &inp.external {
        sx += ext.fx[q];
        sy += ext.fy[q];
    }
    ([sx, sy, st], pf)
}
