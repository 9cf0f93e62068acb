//! Contact detection: a uniform cell grid (`crate::grid`) finds all pairs within the Verlet skin; the new
//! candidate list is merged with the old interactions so that bonds and touching contacts keep
//! their history. Rebuilt when any particle moved more than half the skin since the last rebuild,
//! so no contact can be missed in between.
//!
//! Determinism: candidates are found per particle (in parallel, per fixed chunk), each particle's
//! partners sorted, and chunks concatenated in particle order: the list is sorted by (i, j)
//! whatever the thread count. Pairs inside one rigid clump are never listed.

use super::law::ContactLaw;
use crate::chunks;
use crate::grid::{Bins, Grid};
use crate::state::{BondClass, Interactions, Kind, NO_CLUMP, Particles};

/// Per-particle list of interactions (CSR), rebuilt with the interaction list.
/// Entry = interaction index, with `SIDE_J` set when the particle is the pair's j.
#[derive(Clone, Debug, Default)]
pub struct Adjacency {
    pub start: Vec<u32>,
    pub entries: Vec<u32>,
}

/// Flag bit in `Adjacency::entries`: the particle is `j` of the interaction.
pub const SIDE_J: u32 = 1 << 31;

impl Adjacency {
    /// Builds the CSR from the sorted interaction list; entries of a particle are in
    /// ascending interaction index.
    pub fn build(&mut self, n: usize, c: &Interactions) {
        self.start.clear();
        self.start.resize(n + 1, 0);
        for k in 0..c.len() {
            self.start[c.i[k] as usize + 1] += 1;
            self.start[c.j[k] as usize + 1] += 1;
        }
        crate::csr::accumulate(&mut self.start);
        self.entries.clear();
        self.entries.resize(self.start[n] as usize, 0);
        let mut fill: Vec<u32> = self.start[..n].to_vec();
        for k in 0..c.len() {
            let (i, j) = (c.i[k] as usize, c.j[k] as usize);
            self.entries[fill[i] as usize] = k as u32;
            fill[i] += 1;
            self.entries[fill[j] as usize] = k as u32 | SIDE_J;
            fill[j] += 1;
        }
    }
    /// Interactions of particle p.
    #[inline]
    pub fn of(&self, p: usize) -> &[u32] {
        &self.entries[self.start[p] as usize..self.start[p + 1] as usize]
    }
}

/// Scratch of the rebuild (kept to avoid allocation).
#[derive(Default, Debug, Clone)]
pub struct CollideScratch {
    /// The particles binned on the search grid.
    bins: Bins,
    /// What the search reads of each particle, in the bins' order (`Bins::items`): the points
    /// of a row of neighbour cells are one contiguous slice, not loads scattered over four
    /// particle arrays.
    probes: Vec<Probe>,
    next: Interactions,
}

/// A particle as the contact search reads it.
#[derive(Clone, Copy, Debug, Default)]
struct Probe {
    /// Centre x, y and radius r [m].
    x: f64,
    y: f64,
    r: f64,
    clump: u32,
    /// Its index in the particle arrays.
    index: u32,
}

/// The grid of the contact search: the particles' bounding box in cells at least one reach
/// (2 r_max + skin) wide, wider when the particles are sparse over their box (a CSV with a
/// huge extent for its radii; see `Grid::around`). The candidate list does not depend on the
/// cell size (pairs within reach, sorted).
fn search_grid(p: &Particles, skin: f64) -> Grid {
    let (mut xmin, mut xmax, mut ymin, mut ymax, mut rmax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN, 0.0f64);
    for k in 0..p.len() {
        xmin = xmin.min(p.x[k]);
        xmax = xmax.max(p.x[k]);
        ymin = ymin.min(p.y[k]);
        ymax = ymax.max(p.y[k]);
        rmax = rmax.max(p.radius[k]);
    }
    Grid::around(xmin, ymin, xmax, ymax, 2.0 * rmax + skin, p.len())
}

/// The partners j > i of particle i closer than r_i + r_j + skin and not in its clump, into
/// `mine`, ascending. The neighbour cells are read a row of cells at a time from `probes`
/// (the particles in bin order): the same points in the same order as cell by cell.
#[inline]
fn partners(p: &Particles, g: &Grid, bins: &Bins, probes: &[Probe], skin: f64, i: usize, mine: &mut Vec<u32>) {
    let (cx, cy) = g.coords(bins.cell_of[i] as usize);
    let (xi, yi, ri, ki) = (p.x[i], p.y[i], p.radius[i], p.clump[i]);
    let iu = i as u32;
    mine.clear();
    for (first, last) in g.near_rows(cx, cy, 1) {
        for q in &probes[bins.run(first, last)] {
            if q.index <= iu || (ki != NO_CLUMP && q.clump == ki) {
                continue;
            }
            let (dx, dy) = (q.x - xi, q.y - yi);
            let reach = ri + q.r + skin;
            if dx * dx + dy * dy < reach * reach {
                mine.push(q.index);
            }
        }
    }
    mine.sort_unstable();
}

/// Finds every pair (i < j) with d < r_i + r_j + skin, not in the same clump, sorted by (i, j).
pub fn candidate_pairs(p: &Particles, skin: f64, scratch: &mut CollideScratch) -> Vec<(u32, u32)> {
    let n = p.len();
    if n == 0 {
        return Vec::new();
    }
    let g = search_grid(p, skin);
    g.bin(&p.x, &p.y, &mut scratch.bins);
    let bins = &scratch.bins;
    scratch.probes.clear();
    scratch.probes.extend(bins.items.iter().map(|&k| {
        let k = k as usize;
        Probe { x: p.x[k], y: p.y[k], r: p.radius[k], clump: p.clump[k], index: k as u32 }
    }));
    let probes = &scratch.probes[..];
    let parts: Vec<Vec<(u32, u32)>> = chunks::map(true, chunks::DEM, 0..n, |_, items| {
        let mut out = Vec::new();
        let mut mine: Vec<u32> = Vec::with_capacity(16);
        for i in items {
            partners(p, &g, bins, probes, skin, i, &mut mine);
            out.extend(mine.iter().map(|&j| (i as u32, j)));
        }
        out
    });
    chunks::concat(parts)
}

/// Rebuilds the interaction list: bonds (intact or broken but touching) and touching contacts
/// keep their records; all other pairs within the skin become fresh candidates. Resets the
/// Verlet reference positions.
pub fn rebuild(p: &mut Particles, c: &mut Interactions, law: &ContactLaw, skin: f64, scratch: &mut CollideScratch) {
    let pairs = candidate_pairs(p, skin, scratch);
    let mut next = std::mem::take(&mut scratch.next);
    next.clear();
    let (mut a, mut b) = (0usize, 0usize);
    let old_len = c.len();
    let copy_old = |next: &mut Interactions, k: usize| {
        next.i.push(c.i[k]);
        next.j.push(c.j[k]);
        next.kind.push(c.kind[k]);
        next.class.push(c.class[k]);
        next.d_ref.push(c.d_ref[k]);
        next.shear_force.push(c.shear_force[k]);
        next.kn.push(c.kn[k]);
        next.ks.push(c.ks[k]);
        next.tensile_limit.push(c.tensile_limit[k]);
        next.shear_limit.push(c.shear_limit[k]);
    };
    let push_new = |next: &mut Interactions, i: u32, j: u32| {
        let class = BondClass::of_pair(p.aggregate[i as usize], p.aggregate[j as usize]);
        let (ri, rj) = (p.radius[i as usize], p.radius[j as usize]);
        let (kn, ks, tl, sl) = law.pair(class, ri, rj);
        next.push(i, j, Kind::Candidate, class, ri + rj, kn, ks, tl, sl);
    };
    while a < old_len || b < pairs.len() {
        let ka = if a < old_len { (c.i[a], c.j[a]) } else { (u32::MAX, u32::MAX) };
        let kb = if b < pairs.len() { pairs[b] } else { (u32::MAX, u32::MAX) };
        if ka <= kb {
            // an old record: a bond or touching contact is always kept (with its history); a
            // mere candidate only if the fresh search found the pair again
            if c.kind[a] != Kind::Candidate as u32 || ka == kb {
                copy_old(&mut next, a);
            }
            if ka == kb {
                b += 1;
            }
            a += 1;
        } else {
            push_new(&mut next, kb.0, kb.1);
            b += 1;
        }
    }
    std::mem::swap(c, &mut next);
    scratch.next = next;
    p.x_ref.copy_from_slice(&p.x);
    p.y_ref.copy_from_slice(&p.y);
}

/// Largest squared displacement since the last rebuild [m^2] (exact, order-free max).
pub fn max_displacement_sq(p: &Particles) -> f64 {
    let n = p.len();
    let parts: Vec<f64> = chunks::map(true, chunks::DEM, 0..n, |_, items| {
        let mut m = 0.0f64;
        for k in items {
            let (dx, dy) = (p.x[k] - p.x_ref[k], p.y[k] - p.y_ref[k]);
            m = m.max(dx * dx + dy * dy);
        }
        m
    });
    parts.into_iter().fold(0.0, f64::max)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::{Particles, Phase};

    /// Particles spread over a huge box for their radii: the grid stays small (at most
    /// max(4 n, 1024) cells, not (extent / radius)^2) and still finds the touching pairs.
    #[test]
    fn sparse_particles_over_a_huge_extent_keep_the_grid_small() {
        let mut p = Particles::default();
        let r = 1e-4;
        for &(x, y) in &[(0.0, 0.0), (1.9e-4, 0.0), (5.0e2, 0.0), (5.0e2, 1.95e-4), (0.0, 7.0e2), (3.0e2, 3.0e2)] {
            p.push(x, y, r, 2600.0, Phase::Mortar, 0);
        }
        let mut sc = CollideScratch::default();
        let pairs = candidate_pairs(&p, 0.2 * r, &mut sc);
        assert_eq!(pairs, vec![(0, 1), (2, 3)]);
        assert!(sc.bins.start.len() <= 1025, "{} grid cells", sc.bins.start.len() - 1);
    }

    /// The grid search lists exactly the pairs a comparison of every pair finds: radii that
    /// differ by 3x, a row of points along the box's edge, and rigid clumps whose pairs are
    /// left out (the stencil rows on every grid shape: `grid`'s neighbour-order test).
    #[test]
    fn candidate_pairs_are_every_pair_within_reach() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut p = Particles::default();
        for k in 0..600 {
            let r = 1e-4 * (1.0 + 2.0 * rng.random::<f64>());
            let (x, y) = if k % 50 == 0 { (1e-4 * (k / 50) as f64, 0.0) } else { (rng.random::<f64>() * 6e-3, rng.random::<f64>() * 6e-3) };
            p.push(x, y, r, 2600.0, Phase::Mortar, 0);
        }
        for k in 0..p.len() {
            p.clump[k] = if k % 7 == 0 { (k % 3) as u32 } else { NO_CLUMP };
        }
        let skin = 3e-5;
        let mut brute = Vec::new();
        for i in 0..p.len() {
            for j in i + 1..p.len() {
                if p.clump[i] != NO_CLUMP && p.clump[i] == p.clump[j] {
                    continue;
                }
                let (dx, dy) = (p.x[j] - p.x[i], p.y[j] - p.y[i]);
                let reach = p.radius[i] + p.radius[j] + skin;
                if dx * dx + dy * dy < reach * reach {
                    brute.push((i as u32, j as u32));
                }
            }
        }
        assert!(brute.len() > 300, "{} pairs", brute.len());
        assert_eq!(candidate_pairs(&p, skin, &mut CollideScratch::default()), brute);
    }
}
