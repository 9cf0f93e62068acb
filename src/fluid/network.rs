//! Stage 1b: cells, channels and walls (OpenPNM-style structure of arrays), and the geometry
//! update that keeps the walls on the moving particles between remeshes.
//!
//! Cells: each kept triangle of the mesh (`PoreModel::Triangle`; triangles joined by an edge
//! that a corner disk reaches across are one cell), or each connected set of kept triangles
//! joined across free (non-contact) edges (`PoreModel::Merged`: a face of the contact graph, one
//! pore), numbered by their smallest triangle; then one reservoir cell per open side of the
//! outline. Channels: S2S across every contact between two different cells (or a cell and the
//! reservoir beyond the outline), T2T across free edges between different cells (triangle model).
//!
//! The fluid region of a triangle is bounded by the arcs of its corner disks and the pieces of
//! its edges between them (`mesh::fluid_area`). The walls follow from that boundary:
//! - corner arc of particle o in triangle (o, a, b): from Q_ob to Q_oa, Q_oa = x_o + r_o u(o->a);
//!   as an integral of the outward normal it is exactly its chord, a = t R(Q_oa - Q_ob) with
//!   R(x, y) = (y, -x); a wall (owner, cell) sums its corner arcs (a plate sums its plate edges);
//! - edge piece from Q_ab to Q_ba (a "sweep"): it moves with the linear interpolation of its
//!   end vertices' velocities, s = t R(Q_ba - Q_ab), weight of b: w = (r_a + d - r_b) / (2 d).
//!
//! Force on owner o: sum over its walls (p_c - p0) a. Volume rate (Reynolds transport, exact
//! for the current geometry): dV_c/dt = sum over the cell's walls a . v_owner + sum over its
//! boundary sweeps s . ((1 - w) v_a + w v_b). Sweeps inside a cell cancel and are not stored.
//! `update_geometry` recomputes a, s, w and the T2T widths from the current positions.
//!
//! Canonical order: channels sorted by (cells[0], cells[1], kind, key), walls by (owner, cell),
//! members and sweeps in triangle order; every floating-point sum runs serially in that order.

use super::geom;
use super::mesh::{
    self, BOUNDARY_PLATE_BOTTOM, BOUNDARY_PLATE_TOP, BOUNDARY_RESERVOIR, EDGE_FREE, EDGE_OTHER, EDGE_PLATE_CONTACT, Mesh, MeshParams, NONE, Packing, fluid_area,
};
use rayon::prelude::*;

/// Channel kinds (`channel_kind`).
pub const CHANNEL_T2T: u32 = 0;
/// Slit across a particle contact.
pub const CHANNEL_S2S: u32 = 1;

/// Cell model (`fluid.pore_model`).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PoreModel {
    /// Connected fluid triangles between particles form one cell (cheaper).
    #[default]
    Merged,
    /// Each fluid triangle is a cell.
    Triangle,
}

/// Everything the network build needs besides the packing.
#[derive(Clone, Debug)]
pub struct NetworkParams {
    /// Mesh geometry options.
    pub mesh: MeshParams,
    /// Out-of-plane thickness t (m).
    pub thickness: f64,
    /// Residual aperture w0 of a contact (m); default 1.3e-6.
    pub residual_aperture: f64,
    /// Cell model.
    pub pore_model: PoreModel,
}

/// The pore network: cells, channels, walls, sweeps and the kept triangles. Only fixed-width
/// integers and f64, so it can be hashed and snapshotted.
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct Network {
    /// Number of particles the network was built for (owners >= this are plates).
    pub n_particles: u32,
    /// 0 = merged, 1 = triangle.
    pub pore_model: u32,
    /// Out-of-plane thickness t (m).
    pub thickness: f64,
    /// Residual aperture w0 used for the S2S channels (m).
    pub residual_aperture: f64,
    /// Specimen bounding box at the mesh (m): x_min, x_max, y_min, y_max.
    pub bbox_xmin: f64,
    pub bbox_xmax: f64,
    pub bbox_ymin: f64,
    pub bbox_ymax: f64,
    /// Plate vertices (vertex ids n_particles + k): plate (0 bottom, 1 top), particle projected
    /// (NONE for a plate end), x of a plate end (m).
    pub plate_vertex_plate: Vec<u32>,
    pub plate_vertex_particle: Vec<u32>,
    pub plate_vertex_x: Vec<f64>,
    /// Cell volume at the mesh configuration = t * summed algebraic fluid area (m^3).
    pub cell_volume: Vec<f64>,
    /// Fluid-area-weighted centroid at the mesh (m).
    pub cell_centroid_x: Vec<f64>,
    pub cell_centroid_y: Vec<f64>,
    /// Boundary flags (mesh::BOUNDARY_*).
    pub cell_boundary: Vec<u32>,
    /// The two cells of each channel, ascending.
    pub channel_cells: Vec<[u32; 2]>,
    /// Aperture (m): w0 (+ opening once broken) for S2S, the edge gap for T2T.
    pub channel_width: Vec<f64>,
    /// Length (m): centre distance of the two particles (S2S), centroid distance (T2T).
    pub channel_length: Vec<f64>,
    /// Geometric conductance g = w^3 t / (12 L) (m^4); flow q = g / mu * dp (m^3/s).
    pub channel_conductance: Vec<f64>,
    /// CHANNEL_T2T or CHANNEL_S2S.
    pub channel_kind: Vec<u32>,
    /// Contact index of an S2S channel at the mesh (NONE for T2T).
    pub channel_contact: Vec<u32>,
    /// Opening added to w0 (m): 0 while bonded, the contact opening once broken; 0 for T2T.
    /// Kept current between remeshes by `set_s2s_openings` (from `Coupling::update_apertures`).
    pub channel_opening: Vec<f64>,
    /// The two vertices of the channel's edge, ascending: the contact's particles (S2S), the
    /// edge's vertices (T2T).
    pub channel_vertices: Vec<[u32; 2]>,
    /// S2S channel ids sorted by their particle pair (channel id breaks ties): lets the DEM
    /// interaction list (sorted by pair) be merged against the channels in one pass.
    pub s2s_by_pair: Vec<u32>,
    /// Kept triangles: vertex ids (counter-clockwise), cell, signed area and algebraic fluid
    /// area at the mesh (m^2).
    pub tri_vertex: Vec<[u32; 3]>,
    pub tri_cell: Vec<u32>,
    pub tri_area0: Vec<f64>,
    pub tri_fluid_area: Vec<f64>,
    /// CSR over owners (n_particles + 2 entries + 1): walls of owner o are
    /// wall_owner_start[o]..wall_owner_start[o + 1].
    pub wall_owner_start: Vec<u32>,
    /// Owner (particle id, or n / n + 1 for the bottom / top plate) of each wall entry.
    pub wall_owner: Vec<u32>,
    /// Cell of each wall entry.
    pub wall_cell: Vec<u32>,
    /// Wall vector r (m^2): summed t * chord normal of the owner's arcs (plate edges) in the
    /// cell, pointing into the owner, plus the owner's share of the cell's boundary sweeps (a
    /// plate's share is in y only, a plate projection's x share goes to its particle); current
    /// as of the last `update_geometry`. dV_cell/dt = sum over the cell's walls of r . v_owner,
    /// and the force on the owner is (p - p0) r.
    pub wall_ax: Vec<f64>,
    pub wall_ay: Vec<f64>,
    /// The same vectors in cell order (aligned with `cell_wall`, owners in `cell_wall_owner`),
    /// for the volume rates.
    pub wall_rx: Vec<f64>,
    pub wall_ry: Vec<f64>,
    pub cell_wall_owner: Vec<u32>,
    /// Members of each wall (CSR): 3 t + k = corner k (a particle's arc) or edge k (a plate's
    /// segment) of kept triangle t.
    pub wall_member_start: Vec<u32>,
    pub wall_member: Vec<u32>,
    /// Sweep shares of each wall (CSR): 8 q + 4 end + mask, q a sweep, end 0 (first vertex,
    /// weight 1 - w) or 1 (second, weight w), mask 1 = x, 2 = y, 3 = both components.
    pub wall_sweep_start: Vec<u32>,
    pub wall_sweep: Vec<u32>,
    /// CSR over cells into `cell_wall` (wall entry ids in ascending order).
    pub cell_wall_start: Vec<u32>,
    pub cell_wall: Vec<u32>,
    /// Sweeps: edge k of kept triangle t (3 t + k) on the boundary of its cell (a different
    /// cell, a reservoir or nothing beyond), in triangle order.
    pub sweep_item: Vec<u32>,
    /// Particle-particle edges of the kept triangles (i < j, sorted), whether each was a
    /// contact of the mesh (1), a contact that could not be a constraint (2) or free (0), and
    /// its gap at the mesh (m): the remesh criterion compares the contacts against them.
    pub edge_pairs: Vec<[u32; 2]>,
    pub edge_barrier: Vec<u32>,
    pub edge_gap0: Vec<f64>,
}

impl Network {
    /// Number of cells.
    pub fn n_cells(&self) -> usize {
        self.cell_volume.len()
    }
    /// Number of channels.
    pub fn n_channels(&self) -> usize {
        self.channel_cells.len()
    }
    /// The two particles of channel k when it is a slit between two particles (S2S, neither
    /// end a plate vertex); None otherwise.
    #[inline]
    pub fn slit_particles(&self, k: usize) -> Option<(usize, usize)> {
        let [i, j] = self.channel_vertices[k];
        let n = self.n_particles;
        (self.channel_kind[k] == CHANNEL_S2S && i < n && j < n).then_some((i as usize, j as usize))
    }
    /// True for a reservoir cell (the outside beyond an open side).
    #[inline]
    pub fn is_reservoir(&self, c: usize) -> bool {
        self.cell_boundary[c] & BOUNDARY_RESERVOIR != 0
    }
    /// Set a new residual aperture: S2S widths become w0 + opening, conductances recomputed.
    pub fn set_residual_aperture(&mut self, w0: f64) {
        self.residual_aperture = w0;
        for c in 0..self.n_channels() {
            if self.channel_kind[c] == CHANNEL_S2S {
                let w = w0 + self.channel_opening[c];
                self.set_width(c, w);
            }
        }
    }
    /// Channel c gets width w (m) and the cubic-law conductance w^3 t / (12 L).
    fn set_width(&mut self, c: usize, w: f64) {
        self.channel_width[c] = w;
        self.channel_conductance[c] = conductance(w, self.thickness, self.channel_length[c]);
    }
    /// The S2S channels in channel order, each as (channel c, the slot of
    /// [`Network::s2s_by_pair`] that lists it): that list inverted (each channel is in it once).
    pub fn s2s_in_channel_order(&self) -> Vec<[u32; 2]> {
        let mut s2s: Vec<[u32; 2]> = self.s2s_by_pair.iter().enumerate().map(|(k, &c)| [c, k as u32]).collect();
        s2s.sort_unstable();
        s2s
    }
    /// S2S channel c takes the opening `open` (m) when it changed, as in
    /// [`Network::set_s2s_openings`] (the same arithmetic, so the same bits).
    #[inline]
    pub fn set_s2s_opening(&mut self, c: usize, open: f64) {
        if self.channel_opening[c] != open {
            self.channel_opening[c] = open;
            self.set_width(c, self.residual_aperture + open);
        }
    }
    /// Every S2S channel c takes the opening `opening[k]` (m), (c, k) in `s2s`, when it
    /// changed, with the width w0 + opening and its cubic-law conductance: one write per
    /// channel, in fixed chunks of channels (parallel on large networks), each chunk over its
    /// own S2S channels only (with triangle cells most channels are T2T, and a test per
    /// channel of which kind it is was a coin toss). `s2s` is
    /// [`Network::s2s_in_channel_order`]; `opening` is in pair order.
    pub fn set_s2s_openings(&mut self, s2s: &[[u32; 2]], opening: &[f64]) {
        let n = self.n_channels();
        let (w0, t, length) = (self.residual_aperture, self.thickness, &self.channel_length);
        let arrays = (&mut self.channel_opening[..], &mut self.channel_width[..], &mut self.channel_conductance[..]);
        crate::chunks::map(super::parallel(n), crate::chunks::FLUID, arrays, |q, (o, w, g)| {
            let _span = crate::spans::chunk("fluid_openings", q);
            let c0 = q * crate::chunks::FLUID;
            let from = s2s.partition_point(|e| (e[0] as usize) < c0);
            let to = from + s2s[from..].partition_point(|e| (e[0] as usize) < c0 + o.len());
            for &[c, k] in &s2s[from..to] {
                let (e, open) = (c as usize - c0, opening[k as usize]);
                if o[e] != open {
                    o[e] = open;
                    w[e] = w0 + open;
                    g[e] = conductance(w[e], t, length[c as usize]);
                }
            }
        });
    }
    /// Total pore volume at the mesh (m^3, reservoirs excluded), serial sum in cell order.
    pub fn total_volume(&self) -> f64 {
        (0..self.n_cells()).filter(|&c| !self.is_reservoir(c)).map(|c| self.cell_volume[c]).sum()
    }
    /// Position (m) and radius (m) of vertex v for particle centres x, y, radii r and plates
    /// [bottom y, top y].
    #[inline]
    pub fn vertex(&self, v: u32, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> ([f64; 2], f64) {
        let n = self.n_particles;
        if v < n {
            return ([x[v as usize], y[v as usize]], r[v as usize]);
        }
        let e = (v - n) as usize;
        let q = self.plate_vertex_particle[e];
        let px = if q == NONE { self.plate_vertex_x[e] } else { x[q as usize] };
        ([px, plates[self.plate_vertex_plate[e] as usize]], 0.0)
    }
    /// Velocity (m/s) of vertex v: a particle's, or (the particle's vx or 0, the plate's vy).
    #[inline]
    pub fn vertex_velocity(&self, v: u32, vx: &[f64], vy: &[f64], plate_vy: [f64; 2]) -> [f64; 2] {
        let n = self.n_particles;
        if v < n {
            return [vx[v as usize], vy[v as usize]];
        }
        let e = (v - n) as usize;
        let q = self.plate_vertex_particle[e];
        [if q == NONE { 0.0 } else { vx[q as usize] }, plate_vy[self.plate_vertex_plate[e] as usize]]
    }
    /// Corner positions of kept triangle t at the given configuration.
    pub fn triangle(&self, t: usize, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> [[f64; 2]; 3] {
        let v = self.tri_vertex[t];
        std::array::from_fn(|k| self.vertex(v[k], x, y, r, plates).0)
    }
    /// Vertex of triangle item 3 t + k.
    #[inline]
    fn item_vertex(&self, item: u32, k_offset: usize) -> u32 {
        let (t, k) = ((item / 3) as usize, (item % 3) as usize);
        self.tri_vertex[t][(k + k_offset) % 3]
    }
    /// Consistency of the arrays (for snapshots read from outside): lengths, indices in range,
    /// CSR lists well formed. `n` is the number of particles of the state. The checks run in a
    /// fixed order and stop at the first that fails (so a later one never indexes with a value
    /// an earlier one refused); its name is in the message.
    pub fn validate(&self, n: usize) -> Result<(), String> {
        self.check_cells_and_channels(n)
            .and_then(|()| self.check_plate_vertices_and_triangles(n))
            .and_then(|()| self.check_walls(n))
            .and_then(|()| self.check_sweeps_and_edges(n))
            .map_err(|what| format!("the fluid network is inconsistent ({what})"))
    }

    /// Particle count, cell and channel arrays, and the S2S channel index.
    fn check_cells_and_channels(&self, n: usize) -> Result<(), &'static str> {
        let nc = self.n_cells();
        let nch = self.n_channels();
        let nv = n + self.plate_vertex_plate.len();
        let channel_lens = [
            self.channel_width.len(),
            self.channel_length.len(),
            self.channel_conductance.len(),
            self.channel_kind.len(),
            self.channel_contact.len(),
            self.channel_opening.len(),
            self.channel_vertices.len(),
        ];
        check(self.n_particles as usize == n, "particle count")?;
        check([self.cell_centroid_x.len(), self.cell_centroid_y.len(), self.cell_boundary.len()].iter().all(|&l| l == nc), "cell arrays")?;
        check(channel_lens.iter().all(|&l| l == nch), "channel arrays")?;
        check(self.channel_cells.iter().all(|c| (c[0] as usize) < nc && (c[1] as usize) < nc), "channel cells")?;
        check(self.channel_vertices.iter().all(|v| v.iter().all(|&q| (q as usize) < nv)), "channel vertices")?;
        check(
            self.s2s_by_pair.iter().all(|&c| {
                (c as usize) < nch && self.channel_kind[c as usize] == CHANNEL_S2S && self.channel_vertices[c as usize].iter().all(|&q| (q as usize) < n)
            }),
            "S2S index",
        )?;
        check(self.s2s_by_pair.windows(2).all(|w| (self.channel_vertices[w[0] as usize], w[0]) < (self.channel_vertices[w[1] as usize], w[1])), "S2S order")
    }

    /// Plate vertices and the triangles of the mesh.
    fn check_plate_vertices_and_triangles(&self, n: usize) -> Result<(), &'static str> {
        let nc = self.n_cells();
        let nt = self.tri_vertex.len();
        let nv = n + self.plate_vertex_plate.len();
        check([self.plate_vertex_particle.len(), self.plate_vertex_x.len()].iter().all(|&l| l == self.plate_vertex_plate.len()), "plate vertices")?;
        check(
            self.plate_vertex_plate.iter().all(|&p| p < 2) && self.plate_vertex_particle.iter().all(|&q| q == NONE || (q as usize) < n),
            "plate vertex refs",
        )?;
        check([self.tri_cell.len(), self.tri_area0.len(), self.tri_fluid_area.len()].iter().all(|&l| l == nt), "triangle arrays")?;
        check(self.tri_vertex.iter().all(|v| v.iter().all(|&q| (q as usize) < nv)) && self.tri_cell.iter().all(|&c| (c as usize) < nc), "triangle refs")
    }

    /// The walls: arrays, owners, cells, and the CSR lists by owner, by cell and of members.
    fn check_walls(&self, n: usize) -> Result<(), &'static str> {
        let nc = self.n_cells();
        let nt = self.tri_vertex.len();
        let nw = self.wall_owner.len();
        let wall_lens = [
            self.wall_cell.len(),
            self.wall_ax.len(),
            self.wall_ay.len(),
            self.wall_rx.len(),
            self.wall_ry.len(),
            self.cell_wall_owner.len(),
            self.cell_wall.len(),
        ];
        check(wall_lens.iter().all(|&l| l == nw), "wall arrays")?;
        check(self.cell_wall_owner.iter().all(|&o| (o as usize) <= n + 1), "wall owners")?;
        check(self.wall_owner.iter().all(|&o| (o as usize) <= n + 1) && self.wall_cell.iter().all(|&c| (c as usize) < nc), "wall refs")?;
        check(
            csr(&self.wall_owner_start, n + 2, nw) && csr(&self.cell_wall_start, nc, self.cell_wall.len()) && self.cell_wall.iter().all(|&w| (w as usize) < nw),
            "wall lists",
        )?;
        check(csr(&self.wall_member_start, nw, self.wall_member.len()) && self.wall_member.iter().all(|&m| (m as usize) < 3 * nt), "wall members")
    }

    /// The wall sweeps and the particle edges.
    fn check_sweeps_and_edges(&self, n: usize) -> Result<(), &'static str> {
        let nt = self.tri_vertex.len();
        let nw = self.wall_owner.len();
        let ns = self.sweep_item.len();
        let nsw = self.wall_sweep.len();
        check(
            self.sweep_item.iter().all(|&m| (m as usize) < 3 * nt)
                && csr(&self.wall_sweep_start, nw, nsw)
                && self.wall_sweep.iter().all(|&c| ((c / 8) as usize) < ns && c % 4 != 0),
            "sweeps",
        )?;
        check(
            [self.edge_barrier.len(), self.edge_gap0.len()].iter().all(|&l| l == self.edge_pairs.len())
                && self.edge_pairs.iter().all(|p| p[0] < p[1] && (p[1] as usize) < n)
                && self.edge_pairs.windows(2).all(|w| w[0] < w[1]),
            "edges",
        )
    }
}

/// Ok, or the name of the check that failed (`Network::validate`).
fn check(ok: bool, what: &'static str) -> Result<(), &'static str> {
    if ok { Ok(()) } else { Err(what) }
}

/// True for a well-formed CSR start list: `rows + 1` entries from 0, ascending, ending at `len`.
fn csr(start: &[u32], rows: usize, len: usize) -> bool {
    start.len() == rows + 1 && start.windows(2).all(|w| w[0] <= w[1]) && start.last().is_some_and(|&e| e as usize == len) && start[0] == 0
}

/// The channels of each cell (derived from a network, not state): CSR over cells, channels in
/// channel order, with the cell on the other side of each.
#[derive(Clone, Debug, Default)]
pub struct CellChannels {
    pub start: Vec<u32>,
    pub channel: Vec<u32>,
    pub other: Vec<u32>,
    /// The same rows as [channel, other] in the padded layout of a loop whose trip count is
    /// the same in every cell (`crate::csr::Padded`), each cell padded with [a channel of the
    /// network, the cell itself]: a pad joins a cell to itself, so its pressure difference is
    /// +0.0. None where the rows are too regular for it to pay (`csr::Padded::if_irregular`)
    /// or the network has no channel.
    pub padded: Option<crate::csr::Padded<[u32; 2]>>,
}

impl CellChannels {
    pub fn of(net: &Network) -> CellChannels {
        let (start, other, channel) = crate::csr::symmetric(net.n_cells(), &net.channel_cells);
        let padded = if net.n_channels() > 0 { crate::csr::Padded::if_irregular(&start, |p| [channel[p], other[p]], |c| [0, c as u32]) } else { None };
        CellChannels { start, channel, other, padded }
    }
    /// Channels (channel id, other cell) of cell c.
    #[inline]
    pub fn of_cell(&self, c: usize) -> impl Iterator<Item = (usize, usize)> + '_ {
        let (a, b) = (self.start[c] as usize, self.start[c + 1] as usize);
        self.channel[a..b].iter().zip(&self.other[a..b]).map(|(&k, &o)| (k as usize, o as usize))
    }
}

/// Cubic-law conductance w^3 t / (12 L) (m^4) of a slit of aperture w, depth t, length L.
#[inline]
pub fn conductance(w: f64, t: f64, l: f64) -> f64 {
    w * w * w * t / (12.0 * l)
}

/// Build the network of a packing (mesh + cells + channels + walls).
pub fn build_network(p: &Packing, np: &NetworkParams) -> Result<Network, String> {
    let m = mesh::build_mesh(p, &np.mesh)?;
    Ok(network_from_mesh(&m, p, np))
}

fn find(parent: &mut [u32], mut a: u32) -> u32 {
    while parent[a as usize] != a {
        let g = parent[parent[a as usize] as usize];
        parent[a as usize] = g;
        a = g;
    }
    a
}

/// Labels 0.. of the sets of a union-find forest over n items joined by `joins`, numbered in
/// the order of their smallest members; returns (label of each item, number of sets).
pub(crate) fn union_labels(n: usize, joins: impl Iterator<Item = (u32, u32)>) -> (Vec<u32>, usize) {
    let mut parent: Vec<u32> = (0..n as u32).collect();
    for (a, b) in joins {
        let (ra, rb) = (find(&mut parent, a), find(&mut parent, b));
        if ra != rb {
            // root = smaller index: the root of a set is its smallest member
            parent[ra.max(rb) as usize] = ra.min(rb);
        }
    }
    let mut label = vec![NONE; n];
    let mut next = 0u32;
    let mut out = vec![0u32; n];
    for k in 0..n {
        let r = find(&mut parent, k as u32) as usize;
        if label[r] == NONE {
            label[r] = next;
            next += 1;
        }
        out[k] = label[r];
    }
    (out, next as usize)
}

/// The kept triangles of a mesh with their neighbours in kept numbering (NONE = hull or
/// exterior).
struct Kept {
    /// Mesh triangle of each kept triangle.
    tri: Vec<u32>,
    /// Neighbour across edge k in kept numbering.
    nbr: Vec<[u32; 3]>,
}

fn kept_triangles(m: &Mesh) -> Kept {
    let tri: Vec<u32> = (0..m.tri.len() as u32).filter(|&t| m.tri_kept[t as usize]).collect();
    let mut kid = vec![NONE; m.tri.len()];
    for (k, &t) in tri.iter().enumerate() {
        kid[t as usize] = k as u32;
    }
    let nbr = tri.iter().map(|&t| m.tri_nbr[t as usize].map(|q| if q == NONE { NONE } else { kid[q as usize] })).collect();
    Kept { tri, nbr }
}

/// True when the disk of a corner of triangle t (the vertex opposite edge k) reaches across
/// edge k (the segment between the other two vertices).
fn disk_crosses_edge(m: &Mesh, t: usize, k: usize) -> bool {
    let v = m.tri[t];
    let (a, b, c) = (v[k] as usize, v[(k + 1) % 3] as usize, v[(k + 2) % 3] as usize);
    let r = m.vr[c];
    if r <= 0.0 {
        return false;
    }
    let (ex, ey) = (m.vx[b] - m.vx[a], m.vy[b] - m.vy[a]);
    let l2 = ex * ex + ey * ey;
    if l2 <= 0.0 {
        return false;
    }
    let (fx, fy) = (m.vx[c] - m.vx[a], m.vy[c] - m.vy[a]);
    let s = (fx * ex + fy * ey) / l2;
    let h = geom::cross(ex, ey, fx, fy).abs() / l2.sqrt();
    h < r && s > 0.0 && s < 1.0
}

/// Cell of each kept triangle and the number of pore cells.
fn assign_cells(m: &Mesh, kt: &Kept, model: PoreModel, area: &[f64]) -> (Vec<u32>, usize) {
    let nk = kt.tri.len();
    let mut joins: Vec<(u32, u32)> = (0..nk)
        .flat_map(|k| (0..3).map(move |e| (k, e)))
        .filter_map(|(k, e)| {
            let nb = kt.nbr[k][e];
            let t = kt.tri[k] as usize;
            if nb == NONE || (nb as usize) < k || m.tri_constraint[t][e] != EDGE_FREE {
                return None;
            }
            let join = match model {
                PoreModel::Merged => true,
                PoreModel::Triangle => {
                    let tn = kt.tri[nb as usize] as usize;
                    let en = (0..3).find(|&q| m.tri_nbr[tn][q] == t as u32).unwrap_or(0);
                    disk_crosses_edge(m, t, e) || disk_crosses_edge(m, tn, en)
                }
            };
            join.then_some((k as u32, nb))
        })
        .collect();
    let (mut cell, mut n) = union_labels(nk, joins.iter().copied());
    // a cell whose fluid area is (almost) nothing is no pore: the disks around it overlap (or
    // press into a plate) and its algebraic area is tiny or negative. It joins the neighbour
    // across its widest edge (a free edge or a contact), a few rounds at most
    for _ in 0..4 {
        let mut ca = vec![0.0; n];
        for k in 0..nk {
            ca[cell[k] as usize] += area[k];
        }
        let total: f64 = ca.iter().map(|a| a.max(0.0)).sum();
        let tiny = 1e-3 * total / n.max(1) as f64;
        let mut best: Vec<(f64, u32)> = vec![(f64::NEG_INFINITY, NONE); n];
        for k in 0..nk {
            let c = cell[k] as usize;
            if ca[c] > tiny {
                continue;
            }
            let v = m.tri[kt.tri[k] as usize];
            for e in 0..3 {
                let nb = kt.nbr[k][e];
                if nb == NONE || cell[nb as usize] as usize == c {
                    continue;
                }
                let g = m.gap(v[e], v[(e + 1) % 3]);
                if g > best[c].0 {
                    best[c] = (g, nb);
                }
            }
        }
        let mut first = vec![NONE; n];
        for k in (0..nk).rev() {
            first[cell[k] as usize] = k as u32;
        }
        let extra: Vec<(u32, u32)> = (0..n).filter(|&c| ca[c] <= tiny && best[c].1 != NONE).map(|c| (first[c], best[c].1)).collect();
        if extra.is_empty() {
            break;
        }
        joins.extend(extra);
        (cell, n) = union_labels(nk, joins.iter().copied());
    }
    (cell, n)
}

/// Which side of the bounding box a point is nearest to (BOUNDARY_LEFT ... BOUNDARY_TOP).
fn nearest_side(bbox: &[f64; 4], x: f64, y: f64) -> u32 {
    let d = [x - bbox[0], bbox[1] - x, y - bbox[2], bbox[3] - y];
    let mut best = 0;
    for s in 1..4 {
        if d[s] < d[best] {
            best = s;
        }
    }
    1 << best
}

/// Plate (0 bottom, 1 top) of an edge between two vertices of the same plate, if it is one.
fn plate_edge(m: &Mesh, a: u32, b: u32) -> Option<u32> {
    let n = m.n_particles;
    if a < n || b < n {
        return None;
    }
    let pv = &m.plate_vertices;
    let (pa, pb) = (pv.plate[(a - n) as usize], pv.plate[(b - n) as usize]);
    (pa == pb).then_some(pa)
}

/// Per kept triangle: boundary flags, and for each edge the reservoir side it opens to (0 =
/// none): an outline contact whose outer side is outside the kept region.
fn boundary_flags(m: &Mesh, kt: &Kept) -> (Vec<u32>, Vec<[u32; 3]>) {
    let per: Vec<(u32, [u32; 3])> = (0..kt.tri.len())
        .into_par_iter()
        .map(|k| {
            let t = kt.tri[k] as usize;
            let v = m.tri[t];
            let (mut f, mut res) = (0u32, [0u32; 3]);
            for e in 0..3 {
                let (a, b) = (v[e], v[(e + 1) % 3]);
                if let Some(pl) = plate_edge(m, a, b) {
                    f |= if pl == 0 { BOUNDARY_PLATE_BOTTOM } else { BOUNDARY_PLATE_TOP };
                    continue;
                }
                if kt.nbr[k][e] != NONE {
                    continue;
                }
                let side = nearest_side(&m.bbox, 0.5 * (m.vx[a as usize] + m.vx[b as usize]), 0.5 * (m.vy[a as usize] + m.vy[b as usize]));
                match m.tri_constraint[t][e] {
                    EDGE_FREE => f |= side,
                    EDGE_PLATE_CONTACT | EDGE_OTHER => {}
                    _ => res[e] = side,
                }
            }
            (f, res)
        })
        .collect();
    per.into_iter().unzip()
}

/// Channel record before sorting: (cell a, cell b, kind, key, width, length, opening, vertices).
type ChannelRec = (u32, u32, u32, u32, f64, f64, f64, [u32; 2]);

/// S2S and T2T channels between the cells of kept triangles; the S2S of outline contacts on
/// open sides go to `reservoir(side)`.
fn channels(
    m: &Mesh,
    p: &Packing,
    np: &NetworkParams,
    kt: &Kept,
    cell: &[u32],
    res_side: &[[u32; 3]],
    reservoir: &(dyn Fn(u32) -> u32 + Sync),
) -> Vec<ChannelRec> {
    let mut ch: Vec<ChannelRec> = Vec::new();
    let centroid = |t: usize| {
        let c = m.corners(t);
        [(c[0][0] + c[1][0] + c[2][0]) / 3.0, (c[0][1] + c[1][1] + c[2][1]) / 3.0]
    };
    for k in 0..kt.tri.len() {
        let t = kt.tri[k] as usize;
        let v = m.tri[t];
        for e in 0..3 {
            let (a, b) = (v[e].min(v[(e + 1) % 3]), v[e].max(v[(e + 1) % 3]));
            let nb = kt.nbr[k][e];
            let tag = m.tri_constraint[t][e];
            let other = if nb != NONE {
                if (nb as usize) < k {
                    continue;
                }
                cell[nb as usize]
            } else if res_side[k][e] != 0 {
                reservoir(res_side[k][e])
            } else {
                continue;
            };
            let (ca, cb) = (cell[k].min(other), cell[k].max(other));
            if ca == cb {
                continue;
            }
            if tag < EDGE_OTHER {
                let kc = tag as usize;
                let d = ((p.x[b as usize] - p.x[a as usize]).powi(2) + (p.y[b as usize] - p.y[a as usize]).powi(2)).sqrt();
                let open = if p.bonded[kc] { 0.0 } else { p.opening[kc].max(0.0) };
                ch.push((ca, cb, CHANNEL_S2S, tag, np.residual_aperture + open, d, open, [a, b]));
            } else if tag == EDGE_FREE && np.pore_model == PoreModel::Triangle && nb != NONE {
                let (ga, gb) = (centroid(t), centroid(kt.tri[nb as usize] as usize));
                let l = ((ga[0] - gb[0]).powi(2) + (ga[1] - gb[1]).powi(2)).sqrt();
                if l > 0.0 {
                    ch.push((ca, cb, CHANNEL_T2T, 3 * k as u32 + e as u32, m.gap(a, b).max(0.0), l, 0.0, [a, b]));
                }
            }
        }
    }
    ch.par_sort_unstable_by(|x, y| (x.0, x.1, x.2, x.3).cmp(&(y.0, y.1, y.2, y.3)));
    ch
}

/// Cells, channels, walls and sweeps from a mesh.
pub fn network_from_mesh(m: &Mesh, p: &Packing, np: &NetworkParams) -> Network {
    let kt = kept_triangles(m);
    let nk = kt.tri.len();
    let areas: Vec<(f64, f64)> = (0..nk)
        .into_par_iter()
        .map(|k| {
            let t = kt.tri[k] as usize;
            let c = m.corners(t);
            let v = m.tri[t];
            (geom::tri_area_signed(&c), fluid_area(&c, v.map(|q| m.vr[q as usize])))
        })
        .collect();
    let fluid: Vec<f64> = areas.iter().map(|a| a.1).collect();
    // the pieces below that do not need each other's results run side by side (each keeps its
    // own serial order, so the network is the same on any number of threads)
    let ((cell, npore), (flags, res_side)) = rayon::join(|| assign_cells(m, &kt, np.pore_model, &fluid), || boundary_flags(m, &kt));
    // reservoirs: one per open side that an outline contact opens to, after the pore cells
    let used: u32 = res_side.iter().flatten().fold(0, |a, &s| a | s) & np.mesh.open_sides;
    let sides: Vec<u32> = (0..4).map(|s| 1u32 << s).filter(|s| used & s != 0).collect();
    let reservoir = |side: u32| -> u32 { sides.iter().position(|&s| s == side).map_or(NONE, |q| (npore + q) as u32) };
    let res_side: Vec<[u32; 3]> = res_side.iter().map(|r| r.map(|s| if s & used != 0 { s } else { 0 })).collect();
    let mut net = Network {
        n_particles: m.n_particles,
        pore_model: if np.pore_model == PoreModel::Merged { 0 } else { 1 },
        thickness: np.thickness,
        residual_aperture: np.residual_aperture,
        bbox_xmin: m.bbox[0],
        bbox_xmax: m.bbox[1],
        bbox_ymin: m.bbox[2],
        bbox_ymax: m.bbox[3],
        plate_vertex_plate: m.plate_vertices.plate.clone(),
        plate_vertex_particle: m.plate_vertices.particle.clone(),
        plate_vertex_x: m.plate_vertices.x.clone(),
        ..Default::default()
    };
    net.tri_vertex = kt.tri.iter().map(|&t| m.tri[t as usize]).collect();
    net.tri_cell = cell.clone();

    (net.tri_area0, net.tri_fluid_area) = areas.into_iter().unzip();
    cell_geometry(&mut net, m, &kt, &flags, npore, &sides);
    let ((ch, edge_records), ()) = rayon::join(
        || rayon::join(|| channels(m, p, np, &kt, &cell, &res_side, &reservoir), || edges(m)),
        || {
            let sweep_cell = sweeps(&mut net, &kt);
            walls(&mut net, m, &sweep_cell);
        },
    );
    for &(a, b, kind, key, w, l, open, verts) in &ch {
        net.channel_cells.push([a, b]);
        net.channel_width.push(w);
        net.channel_length.push(l);
        net.channel_conductance.push(conductance(w, np.thickness, l));
        net.channel_kind.push(kind);
        net.channel_contact.push(if kind == CHANNEL_S2S { key } else { NONE });
        net.channel_opening.push(open);
        net.channel_vertices.push(verts);
    }
    net.s2s_by_pair = (0..net.channel_kind.len() as u32).filter(|&c| net.channel_kind[c as usize] == CHANNEL_S2S).collect();
    net.s2s_by_pair.sort_by_key(|&c| (net.channel_vertices[c as usize], c));
    reservoir_volumes(&mut net, npore);
    (net.edge_pairs, net.edge_barrier, net.edge_gap0) = edge_records;
    let (x, y, r) = (&m.vx[..m.n_particles as usize], &m.vy[..m.n_particles as usize], &m.vr[..m.n_particles as usize]);
    update_geometry(&mut net, x, y, r, [m.bbox[2], m.bbox[3]]);
    net
}

/// Cell volumes, centroids and flags (serial sums in triangle order), and the reservoirs.
fn cell_geometry(net: &mut Network, m: &Mesh, kt: &Kept, flags: &[u32], npore: usize, sides: &[u32]) {
    let t_th = net.thickness;
    let mut vol = vec![0.0; npore];
    let (mut sx, mut sy, mut wsum) = (vec![0.0; npore], vec![0.0; npore], vec![0.0; npore]);
    let (mut mx, mut my, mut cnt) = (vec![0.0; npore], vec![0.0; npore], vec![0.0; npore]);
    let mut fl = vec![0u32; npore];
    for k in 0..kt.tri.len() {
        let c = net.tri_cell[k] as usize;
        let corners = m.corners(kt.tri[k] as usize);
        let (cx, cy) = ((corners[0][0] + corners[1][0] + corners[2][0]) / 3.0, (corners[0][1] + corners[1][1] + corners[2][1]) / 3.0);
        let a = net.tri_fluid_area[k];
        vol[c] += a;
        let w = a.max(0.0);
        sx[c] += w * cx;
        sy[c] += w * cy;
        wsum[c] += w;
        mx[c] += cx;
        my[c] += cy;
        cnt[c] += 1.0;
        fl[c] |= flags[k];
    }
    net.cell_volume = vol.iter().map(|a| a * t_th).collect();
    net.cell_centroid_x = (0..npore).map(|c| if wsum[c] > 0.0 { sx[c] / wsum[c] } else { mx[c] / cnt[c] }).collect();
    net.cell_centroid_y = (0..npore).map(|c| if wsum[c] > 0.0 { sy[c] / wsum[c] } else { my[c] / cnt[c] }).collect();
    net.cell_boundary = fl;
    let total: f64 = net.cell_volume.iter().map(|v| v.max(0.0)).sum();
    let b = &m.bbox;
    for &s in sides {
        let (cx, cy) = match s {
            mesh::BOUNDARY_LEFT => (b[0], 0.5 * (b[2] + b[3])),
            mesh::BOUNDARY_RIGHT => (b[1], 0.5 * (b[2] + b[3])),
            mesh::BOUNDARY_BOTTOM => (0.5 * (b[0] + b[1]), b[2]),
            _ => (0.5 * (b[0] + b[1]), b[3]),
        };
        // placeholder; `reservoir_volumes` sets it once the channels are known
        net.cell_volume.push(total.max(f64::MIN_POSITIVE));
        net.cell_centroid_x.push(cx);
        net.cell_centroid_y.push(cy);
        net.cell_boundary.push(s | BOUNDARY_RESERVOIR);
    }
}

/// A reservoir's volume is the summed volume of the pore cells it joins (each once): the outside
/// as seen by the transport, which then limits its outflow like a neighbour's; its content is
/// reset to p0 every step when drained. (Much larger volumes would only add round-off to the
/// boundary mass balance.)
fn reservoir_volumes(net: &mut Network, npore: usize) {
    for r in npore..net.n_cells() {
        let mut seen: Vec<u32> = net.channel_cells.iter().filter(|c| c[1] as usize == r).map(|c| c[0]).collect();
        seen.sort_unstable();
        seen.dedup();
        let v: f64 = seen.iter().map(|&c| net.cell_volume[c as usize].max(0.0)).sum();
        net.cell_volume[r] = v.max(f64::MIN_POSITIVE);
    }
}

/// Walls: per (owner, cell) the corner arcs of a particle or the plate edges of a plate (force
/// members), and the owner's shares of the cell's sweeps (rate members), in triangle order;
/// sorted by (owner, cell) with a stable counting sort.
fn walls(net: &mut Network, m: &Mesh, sweep_cell: &[u32]) {
    let n = m.n_particles;
    // (owner, cell, kind 0 = force member / 1 = sweep share, code)
    let mut items: Vec<(u32, u32, u32, u32)> = Vec::with_capacity(3 * net.tri_vertex.len() + 4 * net.sweep_item.len());
    for (k, v) in net.tri_vertex.iter().enumerate() {
        let c = net.tri_cell[k];
        for e in 0..3 {
            if v[e] < n {
                items.push((v[e], c, 0, 3 * k as u32 + e as u32));
            } else if let Some(pl) = plate_edge(m, v[e], v[(e + 1) % 3]) {
                items.push((n + pl, c, 0, 3 * k as u32 + e as u32));
            }
        }
    }
    for (q, &it) in net.sweep_item.iter().enumerate() {
        let c = sweep_cell[q];
        for end in 0..2u32 {
            let v = net.item_vertex(it, end as usize);
            let code = 8 * q as u32 + 4 * end;
            if v < n {
                items.push((v, c, 1, code + 3));
            } else {
                let e = (v - n) as usize;
                let qq = net.plate_vertex_particle[e];
                if qq != NONE {
                    items.push((qq, c, 1, code + 1));
                }
                items.push((n + net.plate_vertex_plate[e], c, 1, code + 2));
            }
        }
    }
    let nown = n as usize + 2;
    let items = counting_sort(items, nown, |e| e.0 as usize);
    let items = sort_runs_by(items, |e| e.0, |e| e.1);
    let mut start = vec![0u32; nown + 1];
    // capacities: at most one wall per item
    net.wall_member_start = Vec::with_capacity(items.len() + 1);
    net.wall_member_start.push(0);
    net.wall_sweep_start = Vec::with_capacity(items.len() + 1);
    net.wall_sweep_start.push(0);
    for v in [&mut net.wall_owner, &mut net.wall_cell, &mut net.wall_member, &mut net.wall_sweep] {
        v.reserve(items.len());
    }
    let mut k = 0;
    while k < items.len() {
        let (o, c) = (items[k].0, items[k].1);
        while k < items.len() && items[k].0 == o && items[k].1 == c {
            if items[k].2 == 0 {
                net.wall_member.push(items[k].3);
            } else {
                net.wall_sweep.push(items[k].3);
            }
            k += 1;
        }
        net.wall_owner.push(o);
        net.wall_cell.push(c);
        net.wall_member_start.push(net.wall_member.len() as u32);
        net.wall_sweep_start.push(net.wall_sweep.len() as u32);
        start[o as usize + 1] += 1;
    }
    crate::csr::accumulate(&mut start);
    net.wall_owner_start = start;
    let nw = net.wall_owner.len();
    for v in [&mut net.wall_ax, &mut net.wall_ay, &mut net.wall_rx, &mut net.wall_ry] {
        *v = vec![0.0; nw];
    }
    let nc = net.n_cells();
    let byc = counting_sort((0..nw as u32).map(|w| (net.wall_cell[w as usize], w)).collect(), nc, |e| e.0 as usize);
    net.cell_wall_start = crate::csr::starts(nc, byc.iter().map(|e| e.0 as usize));
    net.cell_wall = byc.iter().map(|e| e.1).collect();
    net.cell_wall_owner = net.cell_wall.iter().map(|&w| net.wall_owner[w as usize]).collect();
}

/// Sweeps: the edges of kept triangles on the boundary of their cell (a different cell, a
/// reservoir or nothing beyond), plate edges excepted, in triangle order; returns each one's
/// cell.
fn sweeps(net: &mut Network, kt: &Kept) -> Vec<u32> {
    let n = net.n_particles;
    let mut cells = Vec::new();
    net.sweep_item.clear();
    for k in 0..kt.tri.len() {
        let v = net.tri_vertex[k];
        for e in 0..3 {
            let (a, b) = (v[e], v[(e + 1) % 3]);
            let plate = a >= n && b >= n && net.plate_vertex_plate[(a - n) as usize] == net.plate_vertex_plate[(b - n) as usize];
            let nb = kt.nbr[k][e];
            if !plate && (nb == NONE || net.tri_cell[nb as usize] != net.tri_cell[k]) {
                net.sweep_item.push(3 * k as u32 + e as u32);
                cells.push(net.tri_cell[k]);
            }
        }
    }
    cells
}

/// The network's edge arrays (`edge_pairs`, `edge_barrier`, `edge_gap0`).
type EdgeArrays = (Vec<[u32; 2]>, Vec<u32>, Vec<f64>);

/// Particle-particle edges of the mesh (kept and exterior triangles) with their contact status
/// and gap at the mesh.
fn edges(m: &Mesh) -> EdgeArrays {
    let n = m.n_particles;
    let mut e: Vec<([u32; 2], u32, f64)> = Vec::new();
    for t in 0..m.tri.len() {
        let v = m.tri[t];
        for q in 0..3 {
            let (a, b) = (v[q], v[(q + 1) % 3]);
            let nb = m.tri_nbr[t][q];
            if a >= n || b >= n || (nb != NONE && (nb as usize) < t) {
                continue;
            }
            let tag = m.tri_constraint[t][q];
            e.push(([a.min(b), a.max(b)], if tag < EDGE_OTHER { 1 } else { 0 }, m.gap(a, b)));
        }
    }
    // contacts that could not be constraints: known, so the criterion does not rebuild for them
    for &pq in &m.skipped_contacts {
        e.push((pq, 2, m.gap(pq[0], pq[1])));
    }
    // by pair, the highest status first; keep one record per pair
    e.par_sort_unstable_by(|x, y| x.0.cmp(&y.0).then(y.1.cmp(&x.1)));
    e.dedup_by(|x, y| x.0 == y.0);
    (e.iter().map(|x| x.0).collect(), e.iter().map(|x| x.1).collect(), e.iter().map(|x| x.2).collect())
}

/// Stable counting sort of `items` by `key(item)` in 0..nkeys.
fn counting_sort<T: Copy>(items: Vec<T>, nkeys: usize, key: impl Fn(&T) -> usize) -> Vec<T> {
    let Some(&first) = items.first() else {
        return items;
    };
    let mut fill = crate::csr::starts(nkeys, items.iter().map(&key));
    // every slot is written exactly once (the starts count the keys), so the placeholder
    // `first` never survives
    let mut out = vec![first; items.len()];
    for it in items {
        let k = key(&it);
        out[fill[k] as usize] = it;
        fill[k] += 1;
    }
    out
}

/// Within each run of equal `run(item)`, a stable sort by `key(item)`.
fn sort_runs_by<T: Copy, R: PartialEq, K: Ord>(mut items: Vec<T>, run: impl Fn(&T) -> R, key: impl Fn(&T) -> K) -> Vec<T> {
    let mut a = 0;
    while a < items.len() {
        let mut b = a + 1;
        while b < items.len() && run(&items[b]) == run(&items[a]) {
            b += 1;
        }
        items[a..b].sort_by_key(|e| key(e));
        a = b;
    }
    items
}

/// Outcome of a geometry update.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GeometryCheck {
    /// Kept triangles that turned over or shrank below `COLLAPSE` of their area at the mesh.
    pub collapsed: usize,
}

/// A triangle whose signed area fell below this fraction of its area at the mesh has
/// collapsed: the mesh no longer describes the pore space there and must be rebuilt.
pub const COLLAPSE: f64 = 0.1;

/// The kept triangles at the current positions (scratch of `update_geometry`, not state: it
/// carries nothing from one call to the next but its allocations). Per triangle t, edge k runs
/// from vertex k to vertex k + 1 and corner k sits at vertex k; item 3 t + k names both.
#[derive(Clone, Debug, Default)]
pub struct Shapes {
    /// Member vector of item 3 t + k [m^2], what the item adds to the force vector of its wall:
    /// at a particle's corner the arc chord t R(r_k (u_k + u_{k+2})), R(x, y) = (y, -x), u_k
    /// the unit vector of edge k (0 on an edge of zero length); at a plate vertex the plate
    /// edge t R(d_k u_k) from it, d_k the length of edge k.
    member: Vec<[[f64; 2]; 3]>,
    /// Per sweep (`Network::sweep_item` order, edge k of triangle t): its vector
    /// t R((d_k - r_k - r_{k+1}) u_k) [m^2] and the weight of its second vertex
    /// (r_k + d_k - r_{k+1}) / (2 d_k) [-] (0.5 on an edge of zero length), r_k the radius at
    /// corner k (0 at a plate vertex).
    sweep: Vec<([f64; 2], f64)>,
    /// Per wall: its force vector a [m^2].
    wall: Vec<[f64; 2]>,
}

/// Triangles per block of the inner loops of `Shapes::compute` (the block's edges stay in L1).
const TRI_BLOCK: usize = 128;

/// One chunk of `Shapes::compute`: the member vectors of its triangles, the sweeps on their
/// edges, and those sweeps' items (`Network::sweep_item`).
type ShapeChunk<'a> = (&'a mut [[[f64; 2]; 3]], &'a mut [([f64; 2], f64)], &'a [u32]);

impl Shapes {
    /// Every kept triangle of `net` at the given configuration (thickness `th` [m]), in fixed
    /// chunks of triangles (parallel on large networks), each with the sweeps on its edges
    /// (`sweep_item` is in triangle order). Within a chunk, blocks of `TRI_BLOCK` triangles:
    /// the vertex gather first, then the edge lengths and unit vectors in one flat loop over
    /// the block's edges, whose square roots and divisions the compiler vectorises, then the
    /// corners and the block's sweeps from the edges still in L1. Every value is the same IEEE
    /// operations on the same operands as a triangle at a time would give: the bits do not
    /// depend on the blocking or the chunks. Returns the number of collapsed triangles: signed
    /// area not above `COLLAPSE` times the magnitude of the area at the mesh.
    fn compute(&mut self, net: &Network, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2], th: f64) -> usize {
        let nt = net.tri_vertex.len();
        self.member.resize(nt, [[0.0; 2]; 3]);
        self.sweep.resize(net.sweep_item.len(), ([0.0; 2], 0.0));
        // the chunks of triangles, each with the sweeps of its edges (chunk k's first sweep is
        // `first_sweep[k]`)
        let (size, nc) = (crate::chunks::FLUID, nt.div_ceil(crate::chunks::FLUID));
        let tri_at = |k: usize| (k * size).min(nt);
        let first_sweep: Vec<usize> = (0..=nc).map(|k| net.sweep_item.partition_point(|&it| (it as usize) < 3 * tri_at(k))).collect();
        let members = crate::chunks::cut_at(&mut self.member, nc, tri_at);
        let sweeps = crate::chunks::cut_at(&mut self.sweep, nc, |k| first_sweep[k]);
        let pieces: Vec<ShapeChunk> =
            members.into_iter().zip(sweeps).enumerate().map(|(k, (m, s))| (m, s, &net.sweep_item[first_sweep[k]..first_sweep[k + 1]])).collect();
        let n = net.n_particles;
        let collapsed = crate::chunks::map_pieces(super::parallel(nt), pieces, |q, (member, sweep, items): ShapeChunk| {
            let _span = crate::spans::chunk("fluid_shapes", q);
            const E: usize = 3 * TRI_BLOCK;
            let (mut ex, mut ey, mut rc) = ([0.0f64; E], [0.0f64; E], [0.0f64; E]);
            let (mut ux, mut uy, mut d) = ([0.0f64; E], [0.0f64; E], [0.0f64; E]);
            let t0 = q * crate::chunks::FLUID;
            let (mut next, mut collapsed) = (0, 0);
            for b0 in (0..member.len()).step_by(TRI_BLOCK) {
                let m = TRI_BLOCK.min(member.len() - b0);
                for l in 0..m {
                    let v = net.tri_vertex[t0 + b0 + l];
                    let mut c = [[0.0; 2]; 3];
                    for k in 0..3 {
                        (c[k], rc[3 * l + k]) = net.vertex(v[k], x, y, r, plates);
                    }
                    for k in 0..3 {
                        ex[3 * l + k] = c[(k + 1) % 3][0] - c[k][0];
                        ey[3 * l + k] = c[(k + 1) % 3][1] - c[k][1];
                    }
                    let t = t0 + b0 + l;
                    collapsed += usize::from(!(geom::tri_area_signed(&c) > COLLAPSE * net.tri_area0[t].abs()));
                }
                for e in 0..3 * m {
                    let de = (ex[e] * ex[e] + ey[e] * ey[e]).sqrt();
                    d[e] = de;
                    // a select: u = 0 on an edge of zero length
                    let (vx, vy) = (ex[e] / de, ey[e] / de);
                    (ux[e], uy[e]) = if de > 0.0 { (vx, vy) } else { (0.0, 0.0) };
                }
                for l in 0..m {
                    let v = net.tri_vertex[t0 + b0 + l];
                    for k in 0..3 {
                        let (e, up) = (3 * l + k, 3 * l + (k + 2) % 3);
                        member[b0 + l][k] = if v[k] < n {
                            let rk = rc[e];
                            [th * rk * (uy[e] + uy[up]), -th * rk * (ux[e] + ux[up])]
                        } else {
                            [th * d[e] * uy[e], -th * d[e] * ux[e]]
                        };
                    }
                }
                let end = 3 * (t0 + b0 + m);
                while next < items.len() && (items[next] as usize) < end {
                    let it = items[next] as usize;
                    let (l, k) = (it / 3 - t0 - b0, it % 3);
                    let (e, ra, rb) = (3 * l + k, rc[3 * l + k], rc[3 * l + (k + 1) % 3]);
                    let len = th * (d[e] - ra - rb);
                    sweep[next] = ([len * uy[e], -len * ux[e]], if d[e] > 0.0 { (ra + d[e] - rb) / (2.0 * d[e]) } else { 0.5 });
                    next += 1;
                }
            }
            collapsed
        });
        collapsed.into_iter().sum()
    }
}

/// Recomputes the wall vectors, rate vectors and T2T widths from the current positions
/// (particle centres x, y, radii r, plates [bottom y, top y]); reports collapsed triangles.
pub fn update_geometry(net: &mut Network, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2]) -> GeometryCheck {
    update_geometry_with(net, x, y, r, plates, &mut Shapes::default())
}

/// `update_geometry` with the caller's scratch (the same results).
#[inline(never)]
pub fn update_geometry_with(net: &mut Network, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2], shapes: &mut Shapes) -> GeometryCheck {
    let t_th = net.thickness;
    let collapsed = shapes.compute(net, x, y, r, plates, t_th);
    let mut wv = std::mem::take(&mut shapes.wall);
    let geo = &*shapes;
    let nw = net.wall_owner.len();
    // per wall: force vector a (its corner arcs, or its plate edges) and rate vector r = a + its
    // sweep shares
    // (the member vectors as one flat array: member 3 t + k is element 3 t + k)
    let member = geo.member.as_flattened();
    let one = |w: usize| -> [f64; 2] {
        let mut a = [0.0, 0.0];
        for &it in &net.wall_member[net.wall_member_start[w] as usize..net.wall_member_start[w + 1] as usize] {
            let v = member[it as usize];
            a[0] += v[0];
            a[1] += v[1];
        }
        // a component a sweep does not share gets + 0.0 instead of a branch on the mask (a
        // select): a sum that starts at +0.0 is never -0.0, so adding +0.0 leaves its bits
        for &code in &net.wall_sweep[net.wall_sweep_start[w] as usize..net.wall_sweep_start[w + 1] as usize] {
            let (s, wb) = geo.sweep[(code / 8) as usize];
            let f = if code & 4 == 0 { 1.0 - wb } else { wb };
            let (fx, fy) = (f * s[0], f * s[1]);
            a[0] += if code & 1 != 0 { fx } else { 0.0 };
            a[1] += if code & 2 != 0 { fy } else { 0.0 };
        }
        a
    };
    super::map_into("fluid_wall_vectors", &mut wv, nw, one);
    // forces use the rate vectors too: the fluid's power on the particles then equals
    // -sum (p - p0) dV/dt exactly (the coupling is symmetric and conserves energy); a sweep on
    // an edge between two cells pushes its end particles with the pressure difference across
    // it, which the exchange keeps small
    let par = super::parallel(nw);
    let wvs = &wv[..];
    crate::chunks::map(par, crate::chunks::FLUID, (&mut net.wall_ax[..], &mut net.wall_ay[..]), |q, (ax, ay)| {
        let _span = crate::spans::chunk("fluid_wall_forces", q);
        for (t, (ax, ay)) in ax.iter_mut().zip(ay.iter_mut()).enumerate() {
            [*ax, *ay] = wvs[q * crate::chunks::FLUID + t];
        }
    });
    let cell_wall = &net.cell_wall;
    crate::chunks::map(par, crate::chunks::FLUID, (&mut net.wall_rx[..], &mut net.wall_ry[..]), |q, (rx, ry)| {
        let _span = crate::spans::chunk("fluid_wall_rates", q);
        for (t, (rx, ry)) in rx.iter_mut().zip(ry.iter_mut()).enumerate() {
            [*rx, *ry] = wvs[cell_wall[q * crate::chunks::FLUID + t] as usize];
        }
    });
    // T2T widths: the current gap of the edge, and its conductance (as `set_width`); one
    // channel per slot, in fixed chunks
    let nch = net.n_channels();
    let mut width = std::mem::take(&mut net.channel_width);
    let mut conductance_of = std::mem::take(&mut net.channel_conductance);
    let netr = &*net;
    crate::chunks::map(super::parallel(nch), crate::chunks::FLUID, (&mut width[..], &mut conductance_of[..]), |q, (w, g)| {
        let _span = crate::spans::chunk("fluid_widths", q);
        for (t, (w, g)) in w.iter_mut().zip(g.iter_mut()).enumerate() {
            let c = q * crate::chunks::FLUID + t;
            if netr.channel_kind[c] == CHANNEL_T2T {
                let [a, b] = netr.channel_vertices[c];
                let (pa, ra) = netr.vertex(a, x, y, r, plates);
                let (pb, rb) = netr.vertex(b, x, y, r, plates);
                let gap = ((pb[0] - pa[0]).powi(2) + (pb[1] - pa[1]).powi(2)).sqrt() - ra - rb;
                *w = gap.max(0.0);
                *g = conductance(*w, netr.thickness, netr.channel_length[c]);
            }
        }
    });
    net.channel_width = width;
    net.channel_conductance = conductance_of;
    shapes.wall = wv;
    GeometryCheck { collapsed }
}

#[cfg(test)]
mod tests;
