//! Stage 1a: the fluid mesh. A constrained Delaunay triangulation (spade) of the particle
//! centres, with every DEM contact as a constraint edge, plus vertices on the plates; the
//! exterior removed by a flood from the hull through wide gaps.
//!
//! Why centres, not points on the particle boundaries: every triangle of centres is one pore
//! of the packing (as YADE's PFV uses the triangulation of sphere centres), a merged pore is a
//! face of the contact graph, and the fluid region of a triangle (the triangle minus the
//! sectors of its corner disks) and its boundary are known in closed form. The network then
//! follows the particles exactly between remeshes (`network::update_geometry`) and a rebuild
//! costs one triangulation of n points instead of ten points per particle.
//!
//! Vertices: particle centres first (vertex v = particle v, radius r_v), then the plate
//! vertices (radius 0): for each plate, the projection of every particle near it (x_i, y_plate)
//! and the two ends of the plate beyond the specimen. Constraints: every contact (i, j) of the
//! packing, and (i, projection of i) for a particle touching a plate, inserted in that order;
//! a contact that crosses one inserted before it is skipped (`Mesh::skipped_contacts`).
//!
//! Exterior: triangles reachable from the hull across edges whose gap (centre distance minus
//! both radii) exceeds `MeshParams::alpha` and that are not constraints.
//!
//! Canonical order: vertices as above; triangles counter-clockwise with the smallest vertex
//! first, sorted by their vertex triple, so nothing depends on spade's face order or threads.

use super::geom;
use rayon::prelude::*;
use spade::handles::FixedVertexHandle;
use spade::{ConstrainedDelaunayTriangulation, Point2, Triangulation};

/// No neighbour / no owner.
pub const NONE: u32 = u32::MAX;

/// Boundary flags of a triangle or cell (bit set, `cell_boundary`).
pub const BOUNDARY_LEFT: u32 = 1;
/// Open outline nearest to x_max.
pub const BOUNDARY_RIGHT: u32 = 2;
/// Open outline nearest to y_min.
pub const BOUNDARY_BOTTOM: u32 = 4;
/// Open outline nearest to y_max.
pub const BOUNDARY_TOP: u32 = 8;
/// All open-outline bits (drained faces by default).
pub const BOUNDARY_OUTLINE: u32 = 15;
/// Wetted by the bottom plate (impermeable).
pub const BOUNDARY_PLATE_BOTTOM: u32 = 16;
/// Wetted by the top plate (impermeable).
pub const BOUNDARY_PLATE_TOP: u32 = 32;
/// A reservoir cell: the outside beyond one open side of the outline, joined to the cells
/// behind the outline contacts of that side by their S2S slits. Not part of the pore space
/// (no volume rate, excluded from totals and statistics); held at p0 when drained.
pub const BOUNDARY_RESERVOIR: u32 = 64;

/// Constraint tag of a triangle edge: not a constraint.
pub const EDGE_FREE: u32 = NONE;
/// Constraint tag of a triangle edge: a particle touching a plate.
pub const EDGE_PLATE_CONTACT: u32 = NONE - 1;
/// Constraint tag of a triangle edge: a constraint that is no contact (a contact split by a
/// vertex lying on it, or a plate segment).
pub const EDGE_OTHER: u32 = NONE - 2;

/// Geometry options of the mesh.
#[derive(Clone, Debug)]
pub struct MeshParams {
    /// Exterior gap (m): the flood from the hull crosses edges whose gap exceeds it. Default:
    /// the mean radius.
    pub alpha: f64,
    /// y of the bottom and top plates (m), if the specimen is between plates.
    pub plates: Option<[f64; 2]>,
    /// Sides (BOUNDARY_LEFT ...) that are open to a reservoir: the S2S slits of the outline
    /// contacts on these sides lead outside. Default none.
    pub open_sides: u32,
}

impl MeshParams {
    /// Defaults from the particle radii: alpha = mean radius, no open sides.
    pub fn from_radii(_r_min: f64, r_mean: f64, plates: Option<[f64; 2]>) -> Self {
        MeshParams { alpha: r_mean, plates, open_sides: 0 }
    }
}

/// Particles and contacts as the DEM stores them (plain slices).
#[derive(Clone, Copy, Debug)]
pub struct Packing<'a> {
    /// Centre x (m).
    pub x: &'a [f64],
    /// Centre y (m).
    pub y: &'a [f64],
    /// Radius (m).
    pub r: &'a [f64],
    /// Contacts (i < j, sorted).
    pub pairs: &'a [[u32; 2]],
    /// Intact bond per contact.
    pub bonded: &'a [bool],
    /// Normal opening per contact (m, >= 0).
    pub opening: &'a [f64],
}

/// Plate vertices (after the particle centres). A plate vertex has radius 0; its y is the
/// plate's; its x is its particle's x (a projection) or `x` (a plate end).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlateVertices {
    /// 0 = bottom plate, 1 = top plate.
    pub plate: Vec<u32>,
    /// Particle projected onto the plate (NONE for a plate end).
    pub particle: Vec<u32>,
    /// x of a plate end (m); 0 for projections.
    pub x: Vec<f64>,
}

/// The triangulated specimen (intermediate product of the network build).
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    /// Number of particles (= number of centre vertices).
    pub n_particles: u32,
    pub plate_vertices: PlateVertices,
    /// Vertex x, y (m) and radius (m, 0 for plate vertices).
    pub vx: Vec<f64>,
    pub vy: Vec<f64>,
    pub vr: Vec<f64>,
    /// Triangles (vertex ids, counter-clockwise, smallest first), sorted.
    pub tri: Vec<[u32; 3]>,
    /// Neighbour across edge k = (v[k], v[k+1]) or NONE (hull).
    pub tri_nbr: Vec<[u32; 3]>,
    /// Constraint tag of edge k: the contact index (into `Packing::pairs`), EDGE_PLATE_CONTACT,
    /// EDGE_OTHER, or EDGE_FREE.
    pub tri_constraint: Vec<[u32; 3]>,
    /// False for exterior triangles.
    pub tri_kept: Vec<bool>,
    /// Bounding box of the specimen [xmin, xmax, ymin, ymax] (m): the particles' extent, and
    /// the plates in y.
    pub bbox: [f64; 4],
    /// Contacts (i, j) that could not become constraints (they cross another one), sorted.
    pub skipped_contacts: Vec<[u32; 2]>,
}

impl Mesh {
    /// Corner positions of triangle t.
    #[inline]
    pub fn corners(&self, t: usize) -> [[f64; 2]; 3] {
        let v = self.tri[t];
        std::array::from_fn(|k| [self.vx[v[k] as usize], self.vy[v[k] as usize]])
    }
    /// Gap of the edge between vertices a and b (m): centre distance minus both radii
    /// (negative when the disks overlap).
    #[inline]
    pub fn gap(&self, a: u32, b: u32) -> f64 {
        let (a, b) = (a as usize, b as usize);
        ((self.vx[b] - self.vx[a]).powi(2) + (self.vy[b] - self.vy[a]).powi(2)).sqrt() - self.vr[a] - self.vr[b]
    }
}

/// Distance from a plate within which a particle gets a projection vertex, in units of its
/// radius beyond touching: particles whose bottom (top) is closer than this to the plate.
const PLATE_NEAR: f64 = 1.0;

/// Plate vertices of a packing: projections of the particles within PLATE_NEAR r of a plate,
/// in particle order, then the two plate ends (x_min - margin, x_max + margin), per plate.
fn plate_vertices(p: &Packing, plates: [f64; 2], xr: [f64; 2]) -> (PlateVertices, Vec<[usize; 2]>) {
    let n = p.x.len();
    let mut pv = PlateVertices::default();
    let mut constraints = Vec::new();
    let margin = 0.25 * (xr[1] - xr[0]).max(1e-9);
    for (k, &yp) in plates.iter().enumerate() {
        let sgn = if k == 0 { 1.0 } else { -1.0 };
        for i in 0..n {
            let gap = sgn * (p.y[i] - yp) - p.r[i];
            if gap < PLATE_NEAR * p.r[i] && sgn * (p.y[i] - yp) > 0.0 {
                if gap <= 1e-9 * p.r[i] {
                    constraints.push([i, n + pv.plate.len()]);
                }
                pv.plate.push(k as u32);
                pv.particle.push(i as u32);
                pv.x.push(0.0);
            }
        }
        for x in [xr[0] - margin, xr[1] + margin] {
            pv.plate.push(k as u32);
            pv.particle.push(NONE);
            pv.x.push(x);
        }
    }
    (pv, constraints)
}

/// Build the mesh of a packing. Fails when two vertices coincide (the triangulation would
/// merge them).
pub fn build_mesh(p: &Packing, mp: &MeshParams) -> Result<Mesh, String> {
    let n = p.x.len();
    if p.y.len() != n || p.r.len() != n {
        return Err("x, y, r lengths differ".into());
    }
    let nc = p.pairs.len();
    if p.bonded.len() != nc || p.opening.len() != nc {
        return Err("contact arrays lengths differ".into());
    }
    if n < 3 {
        return Err(format!("{n} particles: a pore network needs at least 3"));
    }
    let v = vertices(p, mp);
    let (raw, skipped) = triangulate(&v, n)?;
    let n32 = n as u32;
    let (tri, tri_nbr, tri_constraint) = canonical_triangles(&raw, p.pairs, &v.plate, n32);
    drop(raw);
    let Vertices { vx, vy, vr, plate, bbox, .. } = v;
    let mut mesh =
        Mesh { n_particles: n32, plate_vertices: plate, vx, vy, vr, tri, tri_nbr, tri_constraint, bbox, skipped_contacts: skipped, ..Default::default() };
    mesh.tri_kept = exterior_flood(&mesh, mp.alpha);
    Ok(mesh)
}

/// The mesh's vertices (particle centres, then plate vertices) and constraint edges.
struct Vertices {
    vx: Vec<f64>,
    vy: Vec<f64>,
    /// Radius per vertex [m] (0 for plate vertices).
    vr: Vec<f64>,
    constraints: Vec<[usize; 2]>,
    plate: PlateVertices,
    /// x_min, x_max, y_min, y_max of the particles (y from the plates when there are some).
    bbox: [f64; 4],
}

fn vertices(p: &Packing, mp: &MeshParams) -> Vertices {
    let n = p.x.len();
    let mut bbox = [f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY];
    for i in 0..n {
        bbox[0] = bbox[0].min(p.x[i] - p.r[i]);
        bbox[1] = bbox[1].max(p.x[i] + p.r[i]);
        bbox[2] = bbox[2].min(p.y[i] - p.r[i]);
        bbox[3] = bbox[3].max(p.y[i] + p.r[i]);
    }
    let mut v = Vertices {
        vx: p.x.to_vec(),
        vy: p.y.to_vec(),
        vr: p.r.to_vec(),
        constraints: p.pairs.iter().map(|&[i, j]| [i as usize, j as usize]).collect(),
        plate: PlateVertices::default(),
        bbox,
    };
    if let Some(pl) = mp.plates {
        v.bbox[2] = pl[0];
        v.bbox[3] = pl[1];
        let (pv, c) = plate_vertices(p, pl, [bbox[0], bbox[1]]);
        for k in 0..pv.plate.len() {
            let q = pv.particle[k];
            v.vx.push(if q == NONE { pv.x[k] } else { p.x[q as usize] });
            v.vy.push(pl[pv.plate[k] as usize]);
            v.vr.push(0.0);
        }
        v.constraints.extend(c);
        v.plate = pv;
    }
    v
}

/// A face in spade's order: vertex triple rotated so the smallest id is first, neighbour
/// faces (spade face index - 1, or NONE) and constraint flags across the rotated edges.
type RawFace = ([u32; 3], [u32; 3], [bool; 3]);

/// The constrained Delaunay triangulation of the vertices: its inner faces in spade's order
/// and the particle contacts it could not insert as constraints (sorted, deduplicated).
fn triangulate(v: &Vertices, n: usize) -> Result<(Vec<RawFace>, Vec<[u32; 2]>), String> {
    let nv = v.vx.len();
    let pts: Vec<Point2<f64>> = (0..nv).map(|k| Point2::new(v.vx[k], v.vy[k])).collect();
    // the vertices alone first (spade's bulk load without constraints keeps the vertex
    // indices), then the constraints one at a time in the packing's order (contacts sorted by
    // pair, then plate contacts); a constraint crossing one inserted before it is skipped.
    // Loading the constraints with the vertices (`try_bulk_load_cdt` with edges) gives the same
    // triangulation but costs a third more: it keeps the partial hull convex while edges remain
    let mut cdt = ConstrainedDelaunayTriangulation::<Point2<f64>>::try_bulk_load_cdt(pts, Vec::new(), |_| {})
        .map_err(|e| format!("Delaunay triangulation failed: {e:?}"))?;
    if cdt.num_vertices() != nv {
        return Err(format!("{} of {nv} mesh vertices coincide (two particles at one point)", nv - cdt.num_vertices()));
    }
    let mut conflicts: Vec<[usize; 2]> = Vec::new();
    for &[a, b] in &v.constraints {
        if cdt.try_add_constraint(FixedVertexHandle::from_index(a), FixedVertexHandle::from_index(b)).is_empty() {
            conflicts.push([a, b]);
        }
    }
    let mut skipped: Vec<[u32; 2]> = conflicts.iter().filter(|e| e[0] < n && e[1] < n).map(|e| [e[0].min(e[1]) as u32, e[0].max(e[1]) as u32]).collect();
    skipped.sort_unstable();
    skipped.dedup();
    // spade returns inner faces counter-clockwise and vertices()[k] =
    // adjacent_edges()[k].from(), so edge k joins v[k] and v[k+1]
    let raw: Vec<RawFace> = cdt
        .inner_faces()
        .map(|f| {
            let v = f.vertices();
            let t = [v[0].fix().index() as u32, v[1].fix().index() as u32, v[2].fix().index() as u32];
            let e = f.adjacent_edges();
            let nb: [u32; 3] = std::array::from_fn(|k| {
                let o = e[k].rev().face();
                if o.is_outer() { NONE } else { o.fix().index() as u32 - 1 }
            });
            let con: [bool; 3] = std::array::from_fn(|k| cdt.is_constraint_edge(e[k].as_undirected().fix()));
            let s = if t[0] < t[1] && t[0] < t[2] {
                0
            } else if t[1] < t[2] {
                1
            } else {
                2
            };
            let rot = |a: [u32; 3]| [a[s], a[(s + 1) % 3], a[(s + 2) % 3]];
            (rot(t), rot(nb), [con[s], con[(s + 1) % 3], con[(s + 2) % 3]])
        })
        .collect();
    Ok((raw, skipped))
}

/// Triangles sorted by vertex triple (nothing depends on spade's face order), their
/// neighbours in that order, and per edge its constraint kind (a contact index, a plate
/// contact, another constraint, or free).
#[allow(clippy::type_complexity)]
fn canonical_triangles(raw: &[RawFace], pairs: &[[u32; 2]], pv: &PlateVertices, n32: u32) -> (Vec<[u32; 3]>, Vec<[u32; 3]>, Vec<[u32; 3]>) {
    let mut order: Vec<([u32; 3], u32)> = raw.iter().enumerate().map(|(i, r)| (r.0, i as u32)).collect();
    order.par_sort_unstable();
    let nt = order.len();
    let mut rank = vec![0u32; nt];
    for (k, o) in order.iter().enumerate() {
        rank[o.1 as usize] = k as u32;
    }
    let tri: Vec<[u32; 3]> = order.par_iter().map(|o| o.0).collect();
    let tri_nbr: Vec<[u32; 3]> = order.par_iter().map(|o| raw[o.1 as usize].1.map(|f| if f == NONE { NONE } else { rank[f as usize] })).collect();
    let tri_constraint: Vec<[u32; 3]> = order
        .par_iter()
        .map(|o| {
            let (t, con) = (o.0, raw[o.1 as usize].2);
            std::array::from_fn(|k| {
                if !con[k] {
                    return EDGE_FREE;
                }
                let (a, b) = (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3]));
                if b < n32 {
                    contact_index(pairs, a, b).unwrap_or(EDGE_OTHER)
                } else if a < n32 && pv.particle[(b - n32) as usize] == a {
                    EDGE_PLATE_CONTACT
                } else {
                    EDGE_OTHER
                }
            })
        })
        .collect();
    (tri, tri_nbr, tri_constraint)
}

/// Index of contact (a, b), a < b, in the sorted pair list.
fn contact_index(pairs: &[[u32; 2]], a: u32, b: u32) -> Option<u32> {
    let (a, b) = (a.min(b), a.max(b));
    pairs.binary_search(&[a, b]).ok().map(|k| k as u32)
}

/// Kept (not exterior) flags: the flood starts at hull edges and crosses free edges whose gap
/// exceeds `alpha`.
fn exterior_flood(m: &Mesh, alpha: f64) -> Vec<bool> {
    let nt = m.tri.len();
    let passable = |t: usize, k: usize| -> bool {
        let v = m.tri[t];
        m.tri_constraint[t][k] == EDGE_FREE && m.gap(v[k], v[(k + 1) % 3]) > alpha
    };
    let mut kept = vec![true; nt];
    let mut stack: Vec<u32> = Vec::new();
    for t in 0..nt {
        if (0..3).any(|k| m.tri_nbr[t][k] == NONE && passable(t, k)) {
            kept[t] = false;
            stack.push(t as u32);
        }
    }
    while let Some(t) = stack.pop() {
        let t = t as usize;
        for k in 0..3 {
            let nb = m.tri_nbr[t][k];
            if nb != NONE && kept[nb as usize] && passable(t, k) {
                kept[nb as usize] = false;
                stack.push(nb);
            }
        }
    }
    kept
}

/// Algebraic fluid area (m^2) of a triangle with corner positions `c` and radii `r`: the
/// triangle's area minus the sector r^2 theta / 2 of each corner disk (theta = the interior
/// angle). It is the area enclosed by the triangle's fluid boundary (the corner arcs and the
/// edge pieces between them), counted with its winding number, so its time derivative is
/// exactly the Reynolds flux of `network::update_geometry`'s walls and sweeps. It equals the
/// exact fluid area unless disks overlap (each overlap lens of a contact edge is subtracted
/// once too often, about 1e-4 of a pore) or a disk reaches across the opposite edge (then the
/// part beyond counts in the neighbouring triangle, which the network merges into one cell).
pub fn fluid_area(c: &[[f64; 2]; 3], r: [f64; 3]) -> f64 {
    let mut a = geom::tri_area_signed(c);
    for k in 0..3 {
        if r[k] > 0.0 {
            let (o, p, q) = (c[k], c[(k + 1) % 3], c[(k + 2) % 3]);
            let (ux, uy, wx, wy) = (p[0] - o[0], p[1] - o[1], q[0] - o[0], q[1] - o[1]);
            let theta = geom::atan2(geom::cross(ux, uy, wx, wy), ux * wx + uy * wy);
            a -= 0.5 * r[k] * r[k] * theta;
        }
    }
    a
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fluid_area_of_three_touching_disks() {
        // equilateral triangle of three touching disks: area sqrt(3) r^2 - pi r^2 / 2
        let r = 1.0;
        let c = [[0.0, 0.0], [2.0, 0.0], [1.0, 3f64.sqrt()]];
        let a = fluid_area(&c, [r, r, r]);
        let exact = 3f64.sqrt() - geom::PI / 2.0;
        assert!((a - exact).abs() < 1e-15, "{a} vs {exact}");
        // a plate vertex (radius 0) takes no sector
        let a = fluid_area(&c, [r, r, 0.0]);
        assert!((a - (3f64.sqrt() - geom::PI / 3.0)).abs() < 1e-15);
    }

    #[test]
    fn a_contact_crossing_an_earlier_one_is_skipped() {
        // a rhombus: Delaunay takes the short diagonal 1-3; the contact 0-2 (first in pair
        // order) must flip it to the long one, and the contact 1-3 then crosses it
        let (x, y, r) = (vec![-2.0, 0.0, 2.0, 0.0], vec![0.0, -1.0, 0.0, 1.0], vec![0.5; 4]);
        let pairs = [[0, 2], [1, 3]];
        let p = Packing { x: &x, y: &y, r: &r, pairs: &pairs, bonded: &[true, true], opening: &[0.0, 0.0] };
        let m = build_mesh(&p, &MeshParams::from_radii(0.5, 0.5, None)).unwrap();
        assert_eq!(m.skipped_contacts, vec![[1, 3]]);
        let edge = |a: u32, b: u32| m.tri.iter().any(|t| (0..3).any(|k| (t[k].min(t[(k + 1) % 3]), t[k].max(t[(k + 1) % 3])) == (a, b)));
        assert!(edge(0, 2) && !edge(1, 3));
        let tags: Vec<u32> = m.tri_constraint.iter().flatten().copied().collect();
        assert!(tags.contains(&0) && !tags.contains(&1), "{tags:?}");
    }
}
