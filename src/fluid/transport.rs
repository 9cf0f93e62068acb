//! Upwind phase transport with the pressures of the implicit solve.
//!
//! Channel k between cells a and b with new pressures p'_a > p'_b carries, per phase pi, the
//! mass flux g_k (p'_a - p'_b) m_pi,a / (mu_pi V_a) (kg/s): the volumetric flux g dp alpha_pi /
//! mu_pi times rho_pi, with alpha_pi rho_pi V = m_pi. Over the exchange interval h a cell's
//! outflows take the fraction L = h sum_out g dp / (mu V) of its content.
//!
//! Explicit cells (L <= `EXPLICIT_LIMIT` at the start-of-step content, the common case: a
//! water cell's outflow over an exchange is a small fraction of its volume) send the fluxes of
//! their start-of-step masses: m'_c = m_c - sum_out F + sum_in F, each cell summing its
//! channels in channel order, in parallel. Such a cell stays positive: it loses at most L of
//! its content.
//!
//! Implicit cells (L over the limit: a small cell with a large outflow, such as a sliver
//! triangle along a crack) take their masses at the end of the interval (backward Euler):
//! with k = sum_out g dp / (mu V),
//!   m'_a = (m_a + sum of the inflows over h) / (1 + h k),
//! and the mass that leaves a, (m_a + inflows) - m'_a, is split over its outflows in proportion
//! to g dp (the last one takes the remainder). Positive for any h. An implicit cell's inflow
//! from an explicit or a fixed cell is that cell's explicit flux (a fixed cell's at its own
//! content); from an implicit one, its share. An explicit cell passes on nothing of what it
//! receives in the same interval (its outflows are those of its start-of-step content), however
//! much an implicit cell sends it. Flow runs
//! from higher to lower p', so the implicit cells are visited, serially, in an order where
//! every implicit upstream cell comes first (Kahn's algorithm on the flow among them); the
//! explicit cells they feed then add what they sent. Before 2026-12-25 one implicit cell sent
//! every cell implicit, and the serial sweep over the whole network was the largest serial
//! piece of a run with triangle cells, though 2.5 cells on average were over the limit in such
//! an exchange of wet_100's triangle run (docs/performance.md).
//!
//! Each transfer is subtracted from one cell and added to another (mass conserved to
//! round-off). A fixed cell (a reservoir: the outside) keeps its content: what it gives or
//! takes is booked as boundary exchange. Which cells go implicit depends only on the state.
//! Determinism: each cell sums its channels in channel order; the implicit cells run in one
//! fixed order; the boundary exchange sums the fixed cells in cell order.

use super::network::{CellChannels, Network};
use crate::chunks;

/// The fixed cells of a network (reservoirs: the outside, whose content the transport keeps):
/// a flag per cell, and the same cells as a list, ascending (the explicit update books their
/// exchange from the list rather than from a scan of every cell's flag). Made only from the
/// flags, so the two always agree.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FixedCells {
    flag: Vec<bool>,
    list: Vec<u32>,
}

impl FixedCells {
    /// The fixed cells whose flag (one per cell) is set.
    pub fn from_flags(flag: Vec<bool>) -> FixedCells {
        let list = (0..flag.len() as u32).filter(|&c| flag[c as usize]).collect();
        FixedCells { flag, list }
    }
    /// Whether cell c is fixed.
    #[inline]
    pub fn is_fixed(&self, c: usize) -> bool {
        self.flag[c]
    }
    /// The fixed cells, ascending.
    pub fn list(&self) -> &[u32] {
        &self.list
    }
    /// Cells covered (fixed or not).
    pub fn len(&self) -> usize {
        self.flag.len()
    }
    pub fn is_empty(&self) -> bool {
        self.flag.is_empty()
    }
}

/// Largest fraction of a phase a cell may lose over an exchange at its start-of-step content
/// and still be updated explicitly; a cell that would lose more is updated implicitly.
pub const EXPLICIT_LIMIT: f64 = 0.5;

/// Scratch vectors of the transport, kept between steps (no allocation per step but the short
/// lists of the cells over the limit).
#[derive(Default)]
pub struct TransportWork {
    /// New masses of the phase being updated (explicit and implicit cells).
    next: Vec<f64>,
    /// Per cell [p, m / (mu V_eff)] of the explicit update.
    record: Vec<[f64; 2]>,
    sweep: SweepWork,
}

/// Scratch of the implicit cells' update ([`implicit_cells`]).
#[derive(Default)]
struct SweepWork {
    /// The implicit cells (over `EXPLICIT_LIMIT`), ascending.
    implicit: Vec<u32>,
    /// Per cell: its place in `implicit`, or [`NOT_IMPLICIT`] (reset after each use).
    place: Vec<u32>,
    /// Per implicit cell: its implicit upstream cells not yet visited (Kahn's count).
    pending: Vec<u32>,
    /// The implicit cells, upstream first.
    order: Vec<u32>,
    /// The explicit cells downstream of an implicit one (their new masses are made again).
    touched: Vec<u32>,
    /// Per channel: the mass (kg) an implicit cell sent through it (written by its upwind
    /// cell before any other cell reads it).
    carried: Vec<f64>,
}

/// `SweepWork::place` of a cell that is not implicit.
const NOT_IMPLICIT: u32 = u32::MAX;

/// The upwind update of one phase (see the module header); returns the mass that entered
/// from fixed cells (net, kg). `w.record` is per cell [p, m / (mu V_eff)] side by side, so
/// that a channel's other cell is one load, and each cell's division is made once rather than
/// once per channel side.
#[allow(clippy::too_many_arguments)]
fn update_phase(
    g: &[f64],
    cells: &CellChannels,
    p: &[f64],
    v_eff: &[f64],
    fixed: &FixedCells,
    m: &mut Vec<f64>,
    mu: f64,
    h: f64,
    w: &mut TransportWork,
) -> f64 {
    let nc = cells.start.len() - 1;
    let ms: &[f64] = m;
    let TransportWork { next, record, sweep } = w;
    super::map_into("fluid_transport_records", record, nc, |c| [p[c], ms[c] / (mu * v_eff[c])]);
    let rec: &[[f64; 2]] = record;
    let x = Explicit { g, cells, rec, ms, v_eff, fixed, mu, h };
    next.resize(nc, 0.0);
    // every cell explicitly, and the cells over the limit listed (per chunk, ascending)
    let width = cells.padded.as_ref().map_or(0, |p| p.width);
    let over = chunks::map(super::parallel(nc), chunks::FLUID, &mut next[..], |q, out| {
        let _span = crate::spans::chunk("fluid_transport", q);
        match width {
            0 => explicit_cells::<0>(&x, q * chunks::FLUID, out),
            w => crate::padded_dispatch!(w, explicit_cells(&x, q * chunks::FLUID, out)),
        }
    });
    sweep.implicit = chunks::concat(over);
    sweep.place.resize(nc, NOT_IMPLICIT);
    if !sweep.implicit.is_empty() {
        implicit_cells(&x, p, next, sweep);
        // the explicit cells downstream of an implicit one, each made again from its start
        // mass in channel order (a cell listed twice gets the same value twice)
        for &d in &sweep.touched {
            let d = d as usize;
            next[d] = cells.of_cell(d).fold(ms[d], |s, (k, o)| s - sweep.sent(&x, k, d, o));
        }
    }
    // what the fixed cells gave (their content does not change)
    let mut inflow = 0.0;
    for &c in fixed.list() {
        let c = c as usize;
        for (k, o) in cells.of_cell(c) {
            inflow += sweep.sent(&x, k, c, o);
        }
    }
    for &c in &sweep.implicit {
        sweep.place[c as usize] = NOT_IMPLICIT;
    }
    std::mem::swap(m, next);
    inflow
}

/// The implicit cells `w.implicit` (ascending, none fixed or empty), each after its implicit
/// upstream cells (Kahn's order over the flow between them): with k = h sum_out g dp /
/// (mu V), m' = (m + inflows) / (1 + k), what leaves split over the outflows in proportion to
/// g dp (the last one takes the remainder) into `w.carried`, and their new masses into `next`.
/// An inflow from an explicit cell is its explicit flux. Lists in `w.touched` the explicit
/// cells they feed (to be made again with what they sent) and leaves `w.place` set (the
/// caller sized it, and resets it).
fn implicit_cells(x: &Explicit, p: &[f64], next: &mut [f64], w: &mut SweepWork) {
    let (cells, g, rec, ms) = (x.cells, x.g, x.rec, x.ms);
    let SweepWork { implicit, place, pending, order, touched, carried } = w;
    carried.resize(x.g.len(), 0.0);
    for (q, &c) in implicit.iter().enumerate() {
        place[c as usize] = q as u32;
    }
    let flows = |k: usize, from: usize, to: usize| p[from] > p[to] && g[k] > 0.0;
    pending.clear();
    pending.extend(implicit.iter().map(|&u| cells.of_cell(u as usize).filter(|&(k, o)| place[o] != NOT_IMPLICIT && flows(k, o, u as usize)).count() as u32));
    order.clear();
    order.extend(implicit.iter().zip(pending.iter()).filter(|&(_, &n)| n == 0).map(|(&u, _)| u));
    touched.clear();
    let mut head = 0;
    while head < order.len() {
        let u = order[head] as usize;
        head += 1;
        // the inflows and the outflows' g dp, in channel order
        let (mut have, mut gsum, mut n_out) = (ms[u], 0.0, 0usize);
        for (k, o) in cells.of_cell(u) {
            if flows(k, o, u) {
                have += if place[o] != NOT_IMPLICIT { carried[k] } else { x.flux(k, rec[o], rec[u]) };
            } else if flows(k, u, o) {
                gsum += g[k] * (p[u] - p[o]);
                n_out += 1;
            }
        }
        let kk = x.h * gsum / (x.mu * x.v_eff[u]);
        let stay = if have > 0.0 { have / (1.0 + kk) } else { have };
        let leave = have - stay;
        let (mut given, mut left) = (0.0, n_out);
        for (k, o) in cells.of_cell(u) {
            if flows(k, u, o) {
                left -= 1;
                let c = if left == 0 { leave - given } else { leave * (g[k] * (p[u] - p[o]) / gsum) };
                given += c;
                carried[k] = c;
                if place[o] != NOT_IMPLICIT {
                    let d = place[o] as usize;
                    pending[d] -= 1;
                    if pending[d] == 0 {
                        order.push(o as u32);
                    }
                } else if !x.fixed.is_fixed(o) {
                    touched.push(o as u32);
                }
            }
        }
        next[u] = stay;
    }
    debug_assert_eq!(order.len(), implicit.len(), "the flow between implicit cells has no cycles (it runs down the pressure)");
}

impl SweepWork {
    /// The mass cell c sends over h through channel k to cell o (negative when it receives):
    /// what o sent when o is an implicit upwind cell, else the explicit flux. Needs `place`
    /// set, and `carried` for the implicit cells already visited.
    #[inline]
    fn sent(&self, x: &Explicit, k: usize, c: usize, o: usize) -> f64 {
        let (rc, ro) = (x.rec[c], x.rec[o]);
        if self.place[o] != NOT_IMPLICIT && ro[0] > rc[0] && x.g[k] > 0.0 { -self.carried[k] } else { x.flux(k, rc, ro) }
    }
}

/// What the explicit update of one cell reads (see [`update_phase`]).
struct Explicit<'a> {
    g: &'a [f64],
    cells: &'a CellChannels,
    rec: &'a [[f64; 2]],
    ms: &'a [f64],
    v_eff: &'a [f64],
    fixed: &'a FixedCells,
    mu: f64,
    h: f64,
}

impl Explicit<'_> {
    /// The mass carried from a to b over h by channel k (negative when b is upwind):
    /// h g dp m_up / (mu V_up). The upwind cell is a select, not a branch (a coin toss per
    /// channel); on a tie dp = 0 makes it +-0.
    #[inline(always)]
    fn flux(&self, k: usize, a: [f64; 2], b: [f64; 2]) -> f64 {
        let dp = a[0] - b[0];
        let r_up = if dp > 0.0 { a[1] } else { b[1] };
        self.h * self.g[k] * dp * r_up
    }

    /// Channel k to cell o of a cell with record `rc`: adds its outflow g dp to `out` and
    /// takes its flux from `s`. A select, not a branch: which side is upwind is a coin toss
    /// per channel; adding +0.0 to a sum of non-negative terms leaves it unchanged.
    #[inline(always)]
    fn side(&self, k: usize, o: usize, rc: [f64; 2], out: &mut f64, s: &mut f64) {
        let ro = self.rec[o];
        let q = self.g[k] * (rc[0] - ro[0]);
        *out += if rc[0] > ro[0] { q } else { 0.0 };
        *s -= self.flux(k, rc, ro);
    }

    /// Cell c's loss fraction h sum_out g dp / (mu V) (0 for a fixed or empty cell) and its
    /// new mass m - sum of its fluxes, its channels in channel order: over the CSR rows for
    /// `W` = 0, else over the `W` slots of the padded layout and its tail. A pad joins the
    /// cell to itself: its q is g (+0.0) = +0.0 and adds 0.0 to `out`, and its flux is h g
    /// (+0.0) r_c = +0.0 (r_c = m_c / (mu V) >= +0.0: masses are never -0.0, they start at
    /// +0.0 or above and sums and quotients of such values stay so), and s - (+0.0) == s:
    /// the same bits as the CSR loop, without its mispredicted exit per cell.
    #[inline(always)]
    fn cell<const W: usize>(&self, c: usize) -> (f64, f64) {
        let ms = self.ms;
        if self.fixed.is_fixed(c) {
            return (0.0, ms[c]);
        }
        let rc = self.rec[c];
        let (mut out, mut s) = (0.0, ms[c]);
        match (W, &self.cells.padded) {
            (1.., Some(p)) => {
                for &[k, o] in p.head_of::<W>(c) {
                    self.side(k as usize, o as usize, rc, &mut out, &mut s);
                }
                for &[k, o] in p.tail_of(c) {
                    self.side(k as usize, o as usize, rc, &mut out, &mut s);
                }
            }
            _ => {
                for (k, o) in self.cells.of_cell(c) {
                    self.side(k, o, rc, &mut out, &mut s);
                }
            }
        }
        (if ms[c] <= 0.0 { 0.0 } else { self.h * out / (self.mu * self.v_eff[c]) }, s)
    }
}

/// The explicit update of the cells `first..first + out.len()` into `out` (see
/// [`Explicit::cell`] for `W`); returns those over `EXPLICIT_LIMIT` (or with a loss that is
/// not a number), ascending.
fn explicit_cells<const W: usize>(x: &Explicit, first: usize, out: &mut [f64]) -> Vec<u32> {
    let mut over = Vec::new();
    for (e, o) in out.iter_mut().enumerate() {
        let (loss, s) = x.cell::<W>(first + e);
        *o = s;
        if !(loss <= EXPLICIT_LIMIT) {
            over.push((first + e) as u32);
        }
    }
    over
}

/// Advance the phase masses over `h` (s): `masses[pi]` per cell (kg), `mu[pi]` (Pa s), upwind
/// with the pressures `p` (Pa), effective volumes `v_eff` (m^3) and the channel conductances
/// `g` (m^4, per channel: the same ones the pressure solve used); `fixed` cells keep their
/// content. Returns per phase the mass (kg) that entered from fixed cells (net).
#[allow(clippy::too_many_arguments)]
#[inline(never)]
pub fn advect(
    net: &Network,
    g: &[f64],
    cells: &CellChannels,
    p: &[f64],
    v_eff: &[f64],
    fixed: &FixedCells,
    masses: &mut [&mut Vec<f64>],
    mu: &[f64],
    h: f64,
    w: &mut TransportWork,
) -> [f64; 2] {
    let mut inflow = [0.0; 2];
    assert_eq!(fixed.len(), net.n_cells(), "fixed cells of another network");
    assert_eq!(cells.start.len(), net.n_cells() + 1, "cell rows of another network");
    for (ph, m) in masses.iter_mut().enumerate() {
        // nothing of this phase anywhere (e.g. no air in a saturated specimen): nothing moves
        if !m.iter().all(|&v| v == 0.0) {
            inflow[ph] = update_phase(g, cells, p, v_eff, fixed, m, mu[ph], h, w);
        }
    }
    inflow
}

#[cfg(test)]
mod tests {
    use super::super::MeshParams;
    use super::super::network::{NetworkParams, PoreModel, build_network};
    use super::super::testutil::*;
    use super::*;

    /// Network parameters of a sealed test specimen (residual aperture 1.3 um).
    fn sealed(alpha: f64, thickness: f64, pore_model: PoreModel) -> NetworkParams {
        NetworkParams { mesh: MeshParams { alpha, plates: None, open_sides: 0 }, thickness, residual_aperture: 1.3e-6, pore_model }
    }

    #[test]
    fn upwind_transport_moves_the_upstream_fraction_and_conserves_mass() {
        // a 2 x 4 square lattice: three pores in a column joined by two slits; pressures fall
        // from the bottom pore to the top one
        let p = square_lattice(2, 4, 0.2e-3);
        let np = sealed(0.2e-3, 0.4e-3, PoreModel::Merged);
        let net = build_network(&p.packing(), &np).unwrap();
        let cells = CellChannels::of(&net);
        assert_eq!(net.n_cells(), 3);
        let mut order: Vec<usize> = (0..3).collect();
        order.sort_by(|&a, &b| net.cell_centroid_y[a].total_cmp(&net.cell_centroid_y[b]));
        let mut pr = vec![0.0; 3];
        for (k, &c) in order.iter().enumerate() {
            pr[c] = 3e5 - 1e5 * k as f64;
        }
        let v: Vec<f64> = net.cell_volume.clone();
        let mu = 1e-3;
        let fixed = FixedCells::from_flags(vec![false; 3]);
        let mut w = TransportWork::default();
        // water in the bottom pore only
        let full = |m: &mut Vec<f64>| {
            *m = vec![0.0; 3];
            m[order[0]] = v[order[0]] * 1000.0;
        };
        let mut water = Vec::new();
        full(&mut water);
        let total0: f64 = water.iter().sum();
        let g = net.channel_conductance[0];
        let kb = |h: f64| h * g * 1e5 / (mu * v[order[0]]);
        // small step (the bottom pore loses 0.3 of its water): explicit, m' = m (1 - k)
        let h = 0.3 * mu * v[order[0]] / (g * 1e5);
        advect(&net, &net.channel_conductance, &cells, &pr, &v, &fixed, &mut [&mut water], &[mu], h, &mut w);
        assert!((water[order[0]] - total0 * (1.0 - kb(h))).abs() < 1e-14 * total0, "{} vs {}", water[order[0]], total0 * (1.0 - kb(h)));
        assert!((water[order[1]] - total0 * kb(h)).abs() < 1e-14 * total0);
        assert!((water.iter().sum::<f64>() - total0).abs() < 1e-15 * total0);
        // large step (the bottom pore would lose 0.9): it goes implicit, m' = m / (1 + k), and
        // what left it reaches the middle pore, explicit (empty at the start, it passes
        // nothing on)
        full(&mut water);
        let h = 3.0 * h;
        advect(&net, &net.channel_conductance, &cells, &pr, &v, &fixed, &mut [&mut water], &[mu], h, &mut w);
        let stay = total0 / (1.0 + kb(h));
        assert!((water[order[0]] - stay).abs() < 1e-14 * total0, "{} vs {stay}", water[order[0]]);
        assert!((water[order[1]] - (total0 - stay)).abs() < 1e-14 * total0);
        assert_eq!(water[order[2]], 0.0);
        assert!((water.iter().sum::<f64>() - total0).abs() < 1e-15 * total0);
        // any step stays positive
        full(&mut water);
        advect(&net, &net.channel_conductance, &cells, &pr, &v, &fixed, &mut [&mut water], &[mu], 1e6 * h, &mut w);
        assert!(water.iter().all(|&m| m >= 0.0));
        assert!((water.iter().sum::<f64>() - total0).abs() < 1e-15 * total0);
    }

    #[test]
    fn padded_cells_give_the_bits_of_the_csr_rows() {
        // 2000 cells joined at random to 1-3 later cells each: channel counts of 1-11 or so,
        // so the padded layout is made and some cells reach its tail
        let nc = 2000;
        let mut rng = Rng(5);
        let mut net = Network { cell_volume: (0..nc).map(|_| 1e-9 * (0.5 + rng.f64())).collect(), ..Default::default() };
        for a in 0..nc {
            for _ in 0..1 + (rng.f64() * 3.0) as usize {
                let b = (a + 1 + (rng.f64() * 40.0) as usize) % nc;
                net.channel_cells.push([a as u32, b as u32]);
            }
        }
        net.channel_conductance = (0..net.n_channels()).map(|_| 1e-18 * rng.f64()).collect();
        let cells = CellChannels::of(&net);
        let pad = cells.padded.as_ref().expect("a padded layout");
        let short = (0..nc).filter(|&c| ((cells.start[c + 1] - cells.start[c]) as usize) < pad.width).count();
        assert!(!pad.tail.is_empty() && short > nc / 10, "width {}, {} in the tail, {short} of {nc} cells short", pad.width, pad.tail.len());
        let plain = CellChannels { padded: None, ..cells.clone() };
        // pressures at random with ties, masses at random with empty cells, a few fixed cells
        let p: Vec<f64> = (0..nc).map(|_| if rng.f64() < 0.2 { 1e5 } else { 1e5 + 1e5 * rng.f64() }).collect();
        let v = net.cell_volume.clone();
        let m0: Vec<f64> = v.iter().map(|&v| if rng.f64() < 0.2 { 0.0 } else { 1000.0 * v * rng.f64() }).collect();
        let fixed = FixedCells::from_flags((0..nc).map(|c| c % 97 == 3).collect());
        let g = &net.channel_conductance;
        let run = |cc: &CellChannels, h: f64| {
            let mut m = m0.clone();
            let q = update_phase(g, cc, &p, &v, &fixed, &mut m, 1e-3, h, &mut TransportWork::default());
            (q.to_bits(), m.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        };
        // a step every cell takes explicitly, and one that sends most cells implicit
        let h = 1e-9;
        let (q, m) = run(&cells, h);
        let moved = m.iter().zip(&m0).filter(|&(&a, &b)| a != b.to_bits()).count();
        assert!(moved > nc / 2, "{moved} of {nc} cells changed");
        assert_eq!((q, m), run(&plain, h));
        assert_eq!(run(&cells, 1e3), run(&plain, 1e3));
        // there (ties, empty cells, fixed cells next to implicit ones) mass is conserved: what
        // changed is what the fixed cells gave
        let mut m = m0.clone();
        let q = update_phase(g, &cells, &p, &v, &fixed, &mut m, 1e-3, 1e3, &mut TransportWork::default());
        let (before, after) = (m0.iter().sum::<f64>(), m.iter().sum::<f64>());
        assert!(((after - before) - q).abs() <= 1e-13 * before && q != 0.0, "{after} - {before} against {q}");
        assert!(m.iter().all(|&x| x >= 0.0));
    }

    /// The explicit update of cell c written out: its start mass less, in channel order, the
    /// flux h g dp m_up / (mu V_up) of each channel (the same operations as the transport's).
    fn explicit_mass(g: &[f64], cells: &CellChannels, p: &[f64], v: &[f64], m: &[f64], mu: f64, h: f64, c: usize) -> f64 {
        let mut s = m[c];
        for (k, o) in cells.of_cell(c) {
            let dp = p[c] - p[o];
            let r = if dp > 0.0 { m[c] / (mu * v[c]) } else { m[o] / (mu * v[o]) };
            s -= h * g[k] * dp * r;
        }
        s
    }

    #[test]
    fn cells_over_the_limit_go_implicit_and_the_others_stay_explicit() {
        // triangle cells of a jittered packing (enough cells for the parallel path), pressures
        // at random; groups of cells (every 97th and its neighbours) a million times smaller,
        // which would lose far more than EXPLICIT_LIMIT over the step, every other cell less
        let pk = hex_packing(36e-3, 36e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 7);
        let np = sealed(0.4e-3, 0.5e-3, PoreModel::Triangle);
        let net = build_network(&pk.packing(), &np).unwrap();
        let cells = CellChannels::of(&net);
        let (nc, g) = (net.n_cells(), &net.channel_conductance);
        assert!(nc >= crate::fluid::PAR_MIN, "{nc} cells");
        let mut rng = Rng(3);
        let p: Vec<f64> = (0..nc).map(|_| 1e5 + 1e6 * rng.f64()).collect();
        let mut small = vec![false; nc];
        for c in (0..nc).step_by(97) {
            small[c] = true;
            for (_, o) in cells.of_cell(c) {
                small[o] = true;
            }
        }
        let v: Vec<f64> = (0..nc).map(|c| if small[c] { 1e-6 } else { 1.0 } * net.cell_volume[c]).collect();
        let fixed = FixedCells::from_flags((0..nc).map(|c| c % 211 == 5 && !small[c]).collect());
        let mu = 1e-3;
        let m0: Vec<f64> = v.iter().map(|&v| 1000.0 * v * (0.5 + rng.f64())).collect();
        // each cell's loss fraction per second; h such that the largest among the others is 0.4
        let rate = |c: usize| cells.of_cell(c).map(|(k, o)| if p[c] > p[o] { g[k] * (p[c] - p[o]) } else { 0.0 }).sum::<f64>() / (mu * v[c]);
        let worst = (0..nc).filter(|&c| !small[c] && !fixed.is_fixed(c)).map(rate).fold(0.0, f64::max);
        let h = 0.4 / worst;
        let implicit: Vec<usize> = (0..nc).filter(|&c| !fixed.is_fixed(c) && h * rate(c) > EXPLICIT_LIMIT).collect();
        let is_implicit = |c: usize| implicit.binary_search(&c).is_ok();
        let (pr, cr) = (&p, &cells);
        let into = |c: usize| cr.of_cell(c).filter(move |&(k, o)| pr[o] > pr[c] && g[k] > 0.0);
        assert!(implicit.iter().all(|&c| small[c]) && implicit.len() > 100, "{} implicit cells", implicit.len());
        let chained = implicit.iter().filter(|&&c| into(c).any(|(_, o)| is_implicit(o))).count();
        assert!(chained > 50, "{chained} implicit cells fed by implicit ones");
        // on one thread and on two, the same bits
        let run = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| {
                let mut m = m0.clone();
                let q = advect(&net, g, &cells, &p, &v, &fixed, &mut [&mut m], &[mu], h, &mut TransportWork::default());
                (q[0], m)
            })
        };
        let (inflow, m) = run(1);
        let bits = |(q, m): (f64, Vec<f64>)| (q.to_bits(), m.iter().map(|x| x.to_bits()).collect::<Vec<_>>());
        assert_eq!(bits((inflow, m.clone())), bits(run(2)));
        // one scratch for two phases (air's viscosity sends other cells implicit) and then for
        // a smaller network: the bits of fresh scratch each time
        let mut w = TransportWork::default();
        let (mut water, mut air) = (m0.clone(), m0.iter().map(|&x| 1e-3 * x).collect::<Vec<_>>());
        let both = advect(&net, g, &cells, &p, &v, &fixed, &mut [&mut water, &mut air], &[mu, 0.1 * mu], h, &mut w);
        let mut air_alone = m0.iter().map(|&x| 1e-3 * x).collect::<Vec<_>>();
        let air_q = advect(&net, g, &cells, &p, &v, &fixed, &mut [&mut air_alone], &[0.1 * mu], h, &mut TransportWork::default());
        let air_implicit = (0..nc).filter(|&c| !fixed.is_fixed(c) && 10.0 * h * rate(c) > EXPLICIT_LIMIT).count();
        assert!(air_implicit > implicit.len(), "{air_implicit} cells implicit in air, {} in water", implicit.len());
        assert_eq!(bits((both[0], water)), bits((inflow, m.clone())));
        assert_eq!(bits((both[1], air)), bits((air_q[0], air_alone)));
        let pk2 = hex_packing(12e-3, 12e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 8);
        let net2 = build_network(&pk2.packing(), &np).unwrap();
        let (cells2, n2) = (CellChannels::of(&net2), net2.n_cells());
        let (p2, v2) = (&p[..n2], &v[..n2]);
        let fixed2 = FixedCells::from_flags((0..n2).map(|c| fixed.is_fixed(c)).collect());
        let small_run = |w: &mut TransportWork| {
            let mut m = m0[..n2].to_vec();
            let q = advect(&net2, &net2.channel_conductance, &cells2, p2, v2, &fixed2, &mut [&mut m], &[mu], h, w);
            bits((q[0], m))
        };
        assert_eq!(small_run(&mut w), small_run(&mut TransportWork::default()));
        // mass conserved (what changed is what the fixed cells gave) and positive
        let (before, after) = (m0.iter().sum::<f64>(), m.iter().sum::<f64>());
        assert!(((after - before) - inflow).abs() <= 1e-14 * before, "{after} - {before} against {inflow}");
        assert!(m.iter().all(|&x| x > 0.0));
        // a cell fed by no implicit cell (not fixed): the explicit update, bit for bit; a fixed
        // cell keeps its content
        assert!(fixed.list().iter().all(|&c| m[c as usize] == m0[c as usize]));
        let plain: Vec<usize> = (0..nc).filter(|&c| !is_implicit(c) && !fixed.is_fixed(c) && !into(c).any(|(_, o)| is_implicit(o))).collect();
        assert!(plain.len() > nc / 2);
        for &c in &plain {
            assert_eq!(m[c].to_bits(), explicit_mass(g, &cells, &p, &v, &m0, mu, h, c).to_bits(), "cell {c}");
        }
        // an implicit cell fed by explicit cells only: backward Euler on what they sent
        let mut checked = 0;
        for &u in implicit.iter().filter(|&&u| !into(u).any(|(_, o)| is_implicit(o))) {
            let sent: f64 = into(u).map(|(k, o)| h * g[k] * (p[o] - p[u]) * (m0[o] / (mu * v[o]))).sum();
            let expect = (m0[u] + sent) / (1.0 + h * rate(u));
            assert!((m[u] - expect).abs() <= 1e-12 * expect, "cell {u}: {} against {expect}", m[u]);
            checked += 1;
        }
        assert!(checked > 20, "{checked}");
        // an explicit cell fed by implicit cells gets what they sent: its change is its
        // explicit outflow and inflows, the implicit ones' shares in proportion to g dp
        let share = |u: usize, k: usize, o: usize| {
            (m0[u] + into(u).map(|(kk, oo)| if is_implicit(oo) { 0.0 } else { h * g[kk] * (p[oo] - p[u]) * (m0[oo] / (mu * v[oo])) }).sum::<f64>() - m[u])
                * (g[k] * (p[u] - p[o]) / (rate(u) * mu * v[u]))
        };
        let mut fed = 0;
        for c in (0..nc).filter(|&c| !is_implicit(c) && !fixed.is_fixed(c) && into(c).any(|(_, o)| is_implicit(o))) {
            // only implicit cells that are fed by explicit ones, so that `share` holds
            if into(c).any(|(_, u)| is_implicit(u) && into(u).any(|(_, o)| is_implicit(o))) {
                continue;
            }
            let mut expect = m0[c];
            for (k, o) in cells.of_cell(c) {
                let dp = p[c] - p[o];
                expect -=
                    if dp < 0.0 && is_implicit(o) { -share(o, k, c) } else { h * g[k] * dp * if dp > 0.0 { m0[c] / (mu * v[c]) } else { m0[o] / (mu * v[o]) } };
            }
            assert!((m[c] - expect).abs() <= 1e-9 * m0[c], "cell {c}: {} against {expect}", m[c]);
            fed += 1;
        }
        assert!(fed > 20, "{fed}");
    }
}
