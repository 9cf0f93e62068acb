//! Per-particle force and torque: what the force kernel (`super::contacts`) scattered into the
//! particle's accumulator, plus the cross-block contributions it left in halo slots, the
//! plates' contact forces and any external (fluid) forces, in that order.
//!
//! The kernel runs over fixed blocks of `BLOCK` consecutive particles (a block owns the
//! interactions whose i it holds; the list is sorted by i). Within a block every contribution
//! goes straight into the accumulators of i and j; a contribution to a j in a later block goes
//! to a halo slot instead (a slot per cross-block interaction, in interaction order), which the
//! integration pass adds after the accumulator. So the force on particle q is, exactly:
//! the contributions of its own block in ascending interaction index, then those of other
//! blocks in ascending interaction index, then plates, then external forces. The blocks are a
//! constant of the code, never the thread count: the sums do not depend on how many threads ran.
//!
//! Plates are frictionless rigid lines; a particle overlapping one gets F = K_wall * overlap
//! along the plate normal, compression only, with K_wall = 2 E_phase r (the pair stiffness of
//! SPEC.md with the plate as an infinite radius of the particle's material).

use crate::state::Interactions;

/// Particles per block of the force kernel and per chunk of the fixed-chunk reductions.
pub const BLOCK: usize = super::CHUNK;

/// Forces acting on every particle in this step.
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

/// The interaction layout the kernel and the gather share, rebuilt with the interaction list.
#[derive(Clone, Debug, Default)]
pub struct ForceLayout {
    /// Particles.
    pub n: usize,
    /// Interactions of particle q as i: `i_start[q]..i_start[q + 1]` (n + 1 entries).
    pub i_start: Vec<u32>,
    /// First halo slot of each block (blocks + 1 entries).
    pub halo_base: Vec<u32>,
    /// Halo slots whose j is particle q: `halo_slot[halo_start[q]..halo_start[q + 1]]`,
    /// ascending (= ascending interaction index).
    pub halo_start: Vec<u32>,
    pub halo_slot: Vec<u32>,
}

impl ForceLayout {
    /// The layout of a sorted interaction list over n particles.
    pub fn new(n: usize, c: &Interactions) -> ForceLayout {
        let mut l = ForceLayout::default();
        l.build(n, c);
        l
    }

    /// Rebuilds in place (keeps capacity).
    pub fn build(&mut self, n: usize, c: &Interactions) {
        self.n = n;
        self.i_start.clear();
        self.i_start.resize(n + 1, 0);
        for &i in &c.i {
            self.i_start[i as usize + 1] += 1;
        }
        for q in 0..n {
            self.i_start[q + 1] += self.i_start[q];
        }
        let blocks = n.div_ceil(BLOCK);
        self.halo_base.clear();
        self.halo_base.resize(blocks + 1, 0);
        self.halo_start.clear();
        self.halo_start.resize(n + 1, 0);
        for k in 0..c.len() {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            if i / BLOCK != j / BLOCK {
                self.halo_base[i / BLOCK + 1] += 1;
                self.halo_start[j + 1] += 1;
            }
        }
        for b in 0..blocks {
            self.halo_base[b + 1] += self.halo_base[b];
        }
        for q in 0..n {
            self.halo_start[q + 1] += self.halo_start[q];
        }
        self.halo_slot.clear();
        self.halo_slot.resize(self.halo_start[n] as usize, 0);
        let mut fill: Vec<u32> = self.halo_start[..n].to_vec();
        let mut slot = 0u32;
        for k in 0..c.len() {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            if i / BLOCK != j / BLOCK {
                self.halo_slot[fill[j] as usize] = slot;
                fill[j] += 1;
                slot += 1;
            }
        }
    }

    /// Number of halo slots.
    pub fn halo_len(&self) -> usize {
        self.halo_slot.len()
    }

    /// Halo slots of particle q.
    #[inline]
    pub fn halo_of(&self, q: usize) -> &[u32] {
        &self.halo_slot[self.halo_start[q] as usize..self.halo_start[q + 1] as usize]
    }
}

/// A cross-block contribution to particle j: (force on i x, y [N], torque on j [N m]); j gets
/// minus the force.
pub type HaloEntry = [f64; 3];

/// Optional extra per-particle forces (fluid), added after the contacts.
pub struct External<'a> {
    pub fx: &'a [f64],
    pub fy: &'a [f64],
}

/// What a particle's force sum needs besides its accumulator.
pub struct ForceInputs<'a> {
    pub layout: &'a ForceLayout,
    pub halo: &'a [HaloEntry],
    /// Plates act (top y, bottom y) [m], or None.
    pub plates: Option<(f64, f64)>,
    /// Plate stiffness modulus per phase [Pa].
    pub plate_young: [f64; 2],
    pub external: Option<External<'a>>,
}

/// Force and torque on particle q from its accumulator `acc` (own-block contacts), then its
/// halo slots, plates and external forces; and its contribution to the plate totals.
#[inline(always)]
pub fn particle_force(q: usize, acc: [f64; 3], y: f64, r: f64, phase: u32, inp: &ForceInputs<'_>) -> ([f64; 3], PlateForces) {
    let [mut sx, mut sy, mut st] = acc;
    for &h in inp.layout.halo_of(q) {
        let c = &inp.halo[h as usize];
        sx -= c[0];
        sy -= c[1];
        st += c[2];
    }
    let mut pf = PlateForces::default();
    if let Some((top, bottom)) = inp.plates {
        let kw = 2.0 * inp.plate_young[(phase & 1) as usize] * r;
        let o_top = y + r - top;
        if o_top > 0.0 {
            sy -= kw * o_top;
            pf.top = kw * o_top;
        }
        let o_bot = bottom - (y - r);
        if o_bot > 0.0 {
            sy += kw * o_bot;
            pf.bottom = kw * o_bot;
        }
    }
    if let Some(ext) = &inp.external {
        sx += ext.fx[q];
        sy += ext.fy[q];
    }
    ([sx, sy, st], pf)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{BondClass, Kind};

    /// Interactions across a block border get halo slots in interaction order, listed under
    /// their j in ascending slot order; the i ranges cover the list.
    #[test]
    fn layout_lists_cross_block_interactions_under_their_j() {
        let n = BLOCK + 10;
        let mut c = Interactions::default();
        let pairs = [(0u32, 1u32), (0, BLOCK as u32 + 3), (5, BLOCK as u32 + 3), (5, 6), (BLOCK as u32 + 1, BLOCK as u32 + 3)];
        for (i, j) in pairs {
            c.push(i, j, Kind::Bond, BondClass::Mortar, 1.0, 1.0, 1.0, 1.0, 1.0);
        }
        let l = ForceLayout::new(n, &c);
        assert_eq!(l.halo_len(), 2);
        assert_eq!(l.halo_of(BLOCK + 3), &[0, 1]);
        assert_eq!(l.halo_base, vec![0, 2, 2]);
        assert_eq!((l.i_start[0], l.i_start[1], l.i_start[5], l.i_start[6]), (0, 2, 2, 4));
        assert_eq!(l.i_start[n], 5);
        assert!(l.halo_of(1).is_empty());
    }
}
