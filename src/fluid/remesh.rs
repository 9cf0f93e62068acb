//! Remeshing: the criterion (a pure function of the state) and the conservative transfer of
//! per-cell content (phase masses) from an old network to a new one.
//!
//! Criterion (`needs_remesh`, checked every `remesh_check_interval` fluid steps after the
//! geometry update): the network follows the particles exactly while its topology holds, so
//! it is rebuilt only when the topology no longer matches the contacts or the mesh turned over:
//! - a kept triangle collapsed (`network::COLLAPSE`);
//! - a contact of the mesh separated: the pair is no longer in contact in the DEM and its gap
//!   exceeds the remesh distance;
//! - a new contact: a pair in contact in the DEM that is no edge of the mesh, or a free edge
//!   whose gap at the mesh exceeded the remesh distance (a pore closed by more than it).
//!
//! Transfer: both networks are evaluated at the current positions (their vertices are
//! particles and plates). A kept triangle with the same three vertices in both is the same
//! region: its weight is its fluid area. The other old triangles are intersected with the other
//! new triangles (exact convex clipping), weighted by the new triangle's fluid fraction. Each
//! old cell's content and volume are split over the new cells in proportion to its summed
//! weights (`transfer`): totals are unchanged to round-off, and pressures stay continuous.
//! Reservoirs (the outside) are not transferred.
//! Determinism: matches by a merge of sorted vertex triples; overlaps per old triangle in
//! parallel, collected in order; entries stably sorted by (old cell, new cell), summed serially.

use super::geom;
use super::mesh::NONE;
use super::network::Network;
use rayon::prelude::*;

/// Vertex key independent of the vertex numbering: a particle centre, a plate projection of
/// a particle, or a plate end.
fn vertex_key(net: &Network, v: u32) -> u64 {
    let n = net.n_particles;
    if v < n {
        return v as u64;
    }
    let e = (v - n) as usize;
    let plate = net.plate_vertex_plate[e] as u64;
    match net.plate_vertex_particle[e] {
        NONE => (2 << 40) | (plate << 32) | (v - n) as u64,
        q => (1 << 40) | (plate << 32) | q as u64,
    }
}

/// Kept triangles of a network, each as (its sorted vertex keys, its index), sorted: the order
/// in which the transfer matches the triangles of two networks.
pub type TriangleKeys = Vec<([u64; 3], u32)>;

/// The [`TriangleKeys`] of a network (no two entries equal, so the sort has one outcome).
pub fn triangle_keys(net: &Network) -> TriangleKeys {
    let mut k: TriangleKeys = (0..net.tri_vertex.len())
        .into_par_iter()
        .map(|t| {
            let mut key = net.tri_vertex[t].map(|v| vertex_key(net, v));
            key.sort_unstable();
            (key, t as u32)
        })
        .collect();
    k.par_sort_unstable();
    k
}

/// (old cell, new cell, weight) of the transfer from `old` to `new` at the configuration
/// (x, y, r, plates), sorted by (old cell, new cell) with equal pairs summed. `old_keys` are
/// `triangle_keys(old)` (computed by the caller, which can do it while `new` is built).
#[allow(clippy::too_many_arguments)]
pub fn transfer_weights(old_keys: &TriangleKeys, old: &Network, new: &Network, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> Vec<(u32, u32, f64)> {
    assert_eq!(old_keys.len(), old.tri_vertex.len(), "transfer_weights: keys of another network");
    let (ko, kn) = (old_keys, triangle_keys(new));
    let mut entries: Vec<(u32, u32, f64)> = Vec::new();
    let (mut uo, mut un): (Vec<u32>, Vec<u32>) = (Vec::new(), Vec::new());
    let (mut i, mut j) = (0, 0);
    while i < ko.len() || j < kn.len() {
        if j >= kn.len() || (i < ko.len() && ko[i].0 < kn[j].0) {
            uo.push(ko[i].1);
            i += 1;
        } else if i >= ko.len() || kn[j].0 < ko[i].0 {
            un.push(kn[j].1);
            j += 1;
        } else {
            let (to, tn) = (ko[i].1 as usize, kn[j].1 as usize);
            entries.push((old.tri_cell[to], new.tri_cell[tn], new.tri_fluid_area[tn].max(0.0)));
            i += 1;
            j += 1;
        }
    }
    uo.sort_unstable();
    un.sort_unstable();
    entries.extend(overlap_entries(old, new, &uo, &un, x, y, r, plates));
    entries.retain(|e| e.2 > 0.0 && !old.is_reservoir(e.0 as usize));
    entries.sort_by_key(|e| (e.0, e.1)); // stable: equal keys keep triangle order
    let mut merged: Vec<(u32, u32, f64)> = Vec::with_capacity(entries.len());
    for (oc, nc, w) in entries {
        match merged.last_mut() {
            Some(l) if l.0 == oc && l.1 == nc => l.2 += w,
            _ => merged.push((oc, nc, w)),
        }
    }
    merged
}

/// Overlap weights of the unmatched old triangles `uo` with the unmatched new ones `un`.
#[allow(clippy::too_many_arguments)]
fn overlap_entries(old: &Network, new: &Network, uo: &[u32], un: &[u32], x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> Vec<(u32, u32, f64)> {
    if uo.is_empty() || un.is_empty() {
        return Vec::new();
    }
    let new_tris: Vec<([[f64; 2]; 3], f64)> = un
        .iter()
        .map(|&t| {
            let c = new.triangle(t as usize, x, y, r, plates);
            let a = geom::tri_area_signed(&c).abs();
            (c, if a > 0.0 { (new.tri_fluid_area[t as usize].max(0.0) / a).min(1.0) } else { 0.0 })
        })
        .collect();
    let bbox = |c: &[[f64; 2]; 3]| {
        [c[0][0].min(c[1][0]).min(c[2][0]), c[0][0].max(c[1][0]).max(c[2][0]), c[0][1].min(c[1][1]).min(c[2][1]), c[0][1].max(c[1][1]).max(c[2][1])]
    };
    let nb: Vec<[f64; 4]> = new_tris.iter().map(|q| bbox(&q.0)).collect();
    let per: Vec<Vec<(u32, u32, f64)>> = uo
        .par_iter()
        .map(|&t| {
            let c = old.triangle(t as usize, x, y, r, plates);
            let b = bbox(&c);
            let mut out = Vec::new();
            for (q, qb) in nb.iter().enumerate() {
                if qb[1] <= b[0] || qb[0] >= b[1] || qb[3] <= b[2] || qb[2] >= b[3] || new_tris[q].1 <= 0.0 {
                    continue;
                }
                let ov = geom::tri_tri_overlap(&c, &new_tris[q].0);
                if ov > 0.0 {
                    out.push((old.tri_cell[t as usize], new.tri_cell[un[q] as usize], ov * new_tris[q].1));
                }
            }
            out
        })
        .collect();
    per.into_iter().flatten().collect()
}

/// What a transfer moved onto the new cells.
pub struct Moved {
    /// Per field, per new cell (e.g. water and air mass, kg).
    pub fields: Vec<Vec<f64>>,
    /// Per new cell: the volume (m^3) that came with the content.
    pub volume: Vec<f64>,
    /// Per new cell: 1 when it received content from an old cell flagged in `flag`.
    pub flags: Vec<u32>,
    /// Per field: what left through the outline (drained only).
    pub left: Vec<f64>,
}

/// Moves `fields` (per old cell, e.g. water and air mass in kg) and the old cells' volumes
/// `volume` (m^3) onto the cells of `new` with the transfer weights (fluid areas, m^2).
///
/// Each old cell's content and volume are split over the new cells in the same proportions (its
/// weights; the last share takes the remainder), so the totals are unchanged to round-off and a
/// new cell's density, hence its pressure, is the mix of its sources': no cell's pressure jumps
/// at a remesh beyond what mixing implies. When `drained` and a cell's weights cover less than
/// its volume (part of the pore became exterior: it opened to the drained outside), only the
/// covered part moves and the rest leaves through the outline (booked in `left`). An old cell
/// with no weight at all leaves (drained) or goes to the new cell nearest to it (sealed).
pub fn transfer(old: &Network, new: &Network, weights: &[(u32, u32, f64)], fields: &[&[f64]], volume: &[f64], flag: &[u32], drained: bool) -> Moved {
    let nnew = new.n_cells();
    let mut m =
        Moved { fields: fields.iter().map(|_| vec![0.0; nnew]).collect(), volume: vec![0.0; nnew], flags: vec![0; nnew], left: vec![0.0; fields.len()] };
    let nold = old.n_cells();
    let start = crate::csr::starts(nold, weights.iter().map(|w| w.0 as usize));
    for oc in 0..nold {
        if old.is_reservoir(oc) {
            continue;
        }
        let l = &weights[start[oc] as usize..start[oc + 1] as usize];
        let mut wsum = 0.0;
        for e in l {
            wsum += e.2;
        }
        if l.is_empty() || !(wsum > 0.0) {
            if drained {
                for (f, q) in fields.iter().zip(m.left.iter_mut()) {
                    *q += f[oc];
                }
            } else {
                let nc = nearest_cell(old, new, oc);
                for (f, o) in fields.iter().zip(m.fields.iter_mut()) {
                    o[nc] += f[oc];
                }
                m.volume[nc] += volume[oc];
                m.flags[nc] |= flag[oc];
            }
            continue;
        }
        // the fraction of the old cell that stays in the specimen
        let covered = if drained && volume[oc] > 0.0 { (wsum * old.thickness / volume[oc]).min(1.0) } else { 1.0 };
        let split = |total: f64, out: &mut [f64]| {
            let mut given = 0.0;
            for (k, e) in l.iter().enumerate() {
                let share = if k + 1 == l.len() { total - given } else { total * (e.2 / wsum) };
                given += share;
                out[e.1 as usize] += share;
            }
        };
        for ((f, o), q) in fields.iter().zip(m.fields.iter_mut()).zip(m.left.iter_mut()) {
            let stay = f[oc] * covered;
            *q += f[oc] - stay;
            split(stay, o);
        }
        split(volume[oc] * covered, &mut m.volume);
        for e in l {
            m.flags[e.1 as usize] |= flag[oc];
        }
    }
    m
}

/// The pore cell of `new` whose centroid is nearest to old cell `oc`'s (lower index on a tie).
fn nearest_cell(old: &Network, new: &Network, oc: usize) -> usize {
    let (cx, cy) = (old.cell_centroid_x[oc], old.cell_centroid_y[oc]);
    let mut best = (f64::INFINITY, 0usize);
    for nc in 0..new.n_cells() {
        if new.is_reservoir(nc) {
            continue;
        }
        let d = (new.cell_centroid_x[nc] - cx).powi(2) + (new.cell_centroid_y[nc] - cy).powi(2);
        if d < best.0 {
            best = (d, nc);
        }
    }
    best.1
}

/// The DEM's view of the contacts for the remesh criterion: interactions sorted by pair and
/// their kinds; kind `apart` (a mere candidate) is not in contact, every other kind is.
pub struct Contacts<'a> {
    pub i: &'a [u32],
    pub j: &'a [u32],
    pub kind: &'a [u32],
    pub apart: u32,
}

/// Topology part of the remesh criterion (see the module header): a contact of the mesh
/// separated by more than `distance` (m), or a new contact the mesh does not know. A merge of
/// the mesh's sorted particle edges with the sorted interactions, cut into fixed chunks of
/// edges (each with the interactions whose pair falls between its first edge and the next
/// chunk's), in parallel on large networks: the answer is whether any chunk finds a change,
/// the same as one merge over everything.
#[inline(never)]
pub fn topology_changed(net: &Network, c: &Contacts, x: &[f64], y: &[f64], r: &[f64], distance: f64) -> bool {
    let (ne, ni) = (net.edge_pairs.len(), c.i.len());
    if ne == 0 {
        return merge_changed(net, c, x, y, r, distance, 0..0, 0..ni);
    }
    // the first interaction whose pair is not before edge e's
    let first_at = |e: usize| crate::csr::first_pair_not_before(c.i, c.j, None, net.edge_pairs[e]);
    let found = crate::chunks::map(super::parallel(ne), crate::chunks::FLUID, 0..ne, |k, edges| {
        let _span = crate::spans::chunk("fluid_remesh_check", k);
        let (e0, e1) = (edges.start, edges.end);
        let k0 = if e0 == 0 { 0 } else { first_at(e0) };
        let k1 = if e1 == ne { ni } else { first_at(e1) };
        merge_changed(net, c, x, y, r, distance, e0..e1, k0..k1)
    });
    found.into_iter().any(|f| f)
}

/// [`topology_changed`] over the mesh edges `edges` and the interactions `inter`, which hold
/// every interaction whose pair lies in the edges' range and no other.
#[allow(clippy::too_many_arguments)]
fn merge_changed(
    net: &Network,
    c: &Contacts,
    x: &[f64],
    y: &[f64],
    r: &[f64],
    distance: f64,
    edges: std::ops::Range<usize>,
    inter: std::ops::Range<usize>,
) -> bool {
    let gap = |a: u32, b: u32| {
        let (a, b) = (a as usize, b as usize);
        ((x[b] - x[a]).powi(2) + (y[b] - y[a]).powi(2)).sqrt() - r[a] - r[b]
    };
    let key = |p: [u32; 2]| ((p[0] as u64) << 32) | p[1] as u64;
    let (ne, ni) = (edges.end, inter.end);
    let (mut e, mut k) = (edges.start, inter.start);
    while e < ne || k < ni {
        let ke = if e < ne { key(net.edge_pairs[e]) } else { u64::MAX };
        let ki = if k < ni { key([c.i[k], c.j[k]]) } else { u64::MAX };
        if ke == ki {
            let (barrier, touching) = (net.edge_barrier[e], c.kind[k] != c.apart);
            if barrier == 1 && !touching && gap(c.i[k], c.j[k]) > distance {
                return true;
            }
            if barrier == 0 && touching && net.edge_gap0[e] > distance {
                return true;
            }
            e += 1;
            k += 1;
        } else if ke < ki {
            if net.edge_barrier[e] == 1 && {
                let p = net.edge_pairs[e];
                gap(p[0], p[1]) > distance
            } {
                return true;
            }
            e += 1;
        } else {
            if c.kind[k] != c.apart {
                return true;
            }
            k += 1;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};

    /// A mesh of `n` particles (all at the origin with radius 0: every gap is 0) with edges
    /// (a, a+1..a+5), and interactions on about 70 % of them plus pairs (a, a+7) the mesh does
    /// not know: no change anywhere, until `plant` puts one in.
    fn quiet_case(rng: &mut rand_pcg::Pcg64, n: u32) -> (Network, Vec<u32>, Vec<u32>, Vec<u32>) {
        let mut net = Network::default();
        let (mut ci, mut cj, mut kind) = (Vec::new(), Vec::new(), Vec::new());
        for a in 0..n {
            for b in a + 1..(a + 8).min(n) {
                let in_mesh = b <= a + 5;
                if in_mesh {
                    net.edge_pairs.push([a, b]);
                    net.edge_barrier.push(rng.random_range(0..2));
                    net.edge_gap0.push(0.0);
                }
                if (in_mesh && rng.random_bool(0.7)) || (b == a + 7 && rng.random_bool(0.3)) {
                    ci.push(a);
                    cj.push(b);
                    // a pair the mesh does not know must be apart, or it is a new contact
                    kind.push(if in_mesh { rng.random_range(0..2) } else { 0 });
                }
            }
        }
        (net, ci, cj, kind)
    }

    /// The chunked, parallel criterion against the known answer, with changes planted at chunk
    /// boundaries and at random (none, one or two, of each of the four kinds), on 1 and 2
    /// threads.
    #[test]
    fn chunked_topology_check_finds_exactly_the_planted_changes() {
        let mut rng = rand_pcg::Pcg64::seed_from_u64(5);
        let n = 6000;
        let pools: Vec<_> = [1, 2].iter().map(|&t| rayon::ThreadPoolBuilder::new().num_threads(t).build().unwrap()).collect();
        for case in 0..60 {
            let (mut net, ci, cj, mut kind) = quiet_case(&mut rng, n);
            let mut r = vec![0.0; n as usize];
            let (x, y) = (vec![0.0; n as usize], vec![0.0; n as usize]);
            let ne = net.edge_pairs.len();
            assert!(ne > 3 * crate::chunks::FLUID, "several chunks");
            assert!(ne >= super::super::PAR_MIN, "the parallel path");
            let planted = case % 3;
            for _ in 0..planted {
                // near a chunk boundary half of the time
                let e = if rng.random_bool(0.5) {
                    (rng.random_range(1..ne / crate::chunks::FLUID) * crate::chunks::FLUID + rng.random_range(0..3)).min(ne - 1) - rng.random_range(0..2)
                } else {
                    rng.random_range(0..ne)
                };
                let pair = net.edge_pairs[e];
                let k = (0..ci.len()).find(|&k| [ci[k], cj[k]] >= pair).unwrap_or(ci.len());
                match rng.random_range(0..4) {
                    // a mesh contact whose particles moved apart (a negative radius opens a gap)
                    0 => {
                        net.edge_barrier[e] = 1;
                        if k < ci.len() && [ci[k], cj[k]] == pair {
                            kind[k] = 0;
                        }
                        r[pair[0] as usize] = -1.0;
                    }
                    // a touching pair across a mesh edge that was open by more than the distance
                    1 if k < ci.len() && [ci[k], cj[k]] == pair => {
                        net.edge_barrier[e] = 0;
                        net.edge_gap0[e] = 1.0;
                        kind[k] = 1;
                    }
                    // a new contact the mesh does not know (the next (a, a+7) interaction)
                    _ => match (k..ci.len()).find(|&q| cj[q] == ci[q] + 7) {
                        Some(q) => kind[q] = 1,
                        None => {
                            net.edge_barrier[e] = 1;
                            r[pair[1] as usize] = -1.0;
                        }
                    },
                }
            }
            let c = Contacts { i: &ci, j: &cj, kind: &kind, apart: 0 };
            let whole = merge_changed(&net, &c, &x, &y, &r, 0.5, 0..ne, 0..ci.len());
            assert_eq!(whole, planted > 0, "case {case}: the single merge sees the planted changes");
            for pool in &pools {
                assert_eq!(pool.install(|| topology_changed(&net, &c, &x, &y, &r, 0.5)), whole, "case {case}, {} threads", pool.current_num_threads());
            }
        }
    }
}
