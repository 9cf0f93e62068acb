//! Upwind phase transport with the pressures of the implicit solve, implicit in the masses.
//!
//! Channel k between cells a and b with new pressures p'_a > p'_b carries, per phase pi, the
//! mass flux g_k (p'_a - p'_b) m_pi,a / (mu_pi V_a) (kg/s): the volumetric flux g dp alpha_pi /
//! mu_pi times rho_pi, with alpha_pi rho_pi V = m_pi. Over the exchange interval h the masses
//! are taken at the end of it (backward Euler): with k_a = sum over a's outflows of
//! g dp / (mu_pi V_a),
//!   m'_a = (m_a + sum of the inflows over h) / (1 + h k_a),
//! and the mass that leaves a, (m_a + inflows) - m'_a, is split over its outflows in proportion
//! to g dp (the last one takes the remainder). Flow runs from higher to lower p', so the cells
//! are visited in an order where every upstream cell comes first (Kahn's algorithm on the flow
//! graph): one pass, no sub-steps, positive masses for any h, each transfer subtracted from one
//! cell and added to another (mass conserved to round-off). A fixed cell (a reservoir: the
//! outside) keeps its content: what it gives or takes is booked as boundary exchange.
//! Determinism: each cell sums its inflows in channel order, whatever the visiting order.
//!
//! When no cell would lose more than `EXPLICIT_LIMIT` of a phase over h at its start-of-step
//! content (h sum_out g dp / (mu V) <= limit, the common case: a water cell's outflow over an
//! exchange is a small fraction of its volume), the masses move explicitly instead, with the
//! same fluxes from the start-of-step masses: m'_c = m_c + sum_in F - sum_out F, each cell
//! summing its channels in channel order, in parallel. It is positive under that limit and
//! needs no flow order. The choice depends only on the state.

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

/// Largest fraction of a phase a cell may lose over an exchange for the explicit update.
pub const EXPLICIT_LIMIT: f64 = 0.5;

/// Scratch vectors of the transport, kept between steps (no allocation per step).
#[derive(Default)]
pub struct TransportWork {
    /// Flowing channels: (upwind, downwind, g |dp|).
    flow: Vec<(u32, u32, f64)>,
    /// CSR of each cell's outflows and inflows (indices into `flow`, in channel order).
    out_start: Vec<u32>,
    out_list: Vec<u32>,
    /// The downstream cell of each entry of `out_list`.
    out_cell: Vec<u32>,
    in_start: Vec<u32>,
    in_list: Vec<u32>,
    /// Cells in flow order.
    order: Vec<u32>,
    pending: Vec<u32>,
    fill_in: Vec<u32>,
    /// Per flowing channel: the mass it carried (kg), per phase in turn.
    carried: Vec<f64>,
    /// New masses of the explicit update.
    next: Vec<f64>,
    /// Per cell [p, m / (mu V_eff)] of the explicit update.
    record: Vec<[f64; 2]>,
}

/// Explicit upwind update of one phase if no cell would lose more than EXPLICIT_LIMIT of it
/// (see the module header); returns the mass that entered from fixed cells, or None (then use
/// the implicit sweep). `rec` is scratch: per cell [p, m / (mu V_eff)] side by side, so that a
/// channel's other cell is one load, and each cell's division is made once rather than once
/// per channel side.
#[allow(clippy::too_many_arguments)]
fn explicit(
    net: &Network,
    g: &[f64],
    cells: &CellChannels,
    p: &[f64],
    v_eff: &[f64],
    fixed: &FixedCells,
    m: &mut Vec<f64>,
    mu: f64,
    h: f64,
    next: &mut Vec<f64>,
    rec: &mut Vec<[f64; 2]>,
) -> Option<f64> {
    let nc = net.n_cells();
    let ms: &[f64] = m;
    super::map_into("fluid_transport_records", rec, nc, |c| [p[c], ms[c] / (mu * v_eff[c])]);
    let rec: &[[f64; 2]] = rec;
    let x = Explicit { g, cells, rec, ms, v_eff, fixed, mu, h };
    next.resize(nc, 0.0);
    // max is exact and order independent. The first cell over the limit decides (the
    // implicit sweep then runs, and these masses are dropped): its chunk stops there and the
    // chunks not yet started skip, which changes nothing but the time (with triangle cells a
    // third of the exchanges go implicit).
    let over = std::sync::atomic::AtomicBool::new(false);
    let width = cells.padded.as_ref().map_or(0, |p| p.width);
    let worst = chunks::map(super::parallel(nc), chunks::FLUID, &mut next[..], |q, out| {
        let _span = crate::spans::chunk("fluid_transport", q);
        if over.load(std::sync::atomic::Ordering::Relaxed) {
            return f64::INFINITY;
        }
        match width {
            0 => explicit_cells::<0>(&x, q * chunks::FLUID, out, &over),
            w => crate::padded_dispatch!(w, explicit_cells(&x, q * chunks::FLUID, out, &over)),
        }
    })
    .into_iter()
    .fold(0.0, f64::max);
    if !(worst <= EXPLICIT_LIMIT) {
        return None;
    }
    // what the fixed cells gave (their content does not change)
    let mut inflow = 0.0;
    for &c in fixed.list() {
        let c = c as usize;
        for (k, o) in cells.of_cell(c) {
            inflow += x.flux(k, rec[c], rec[o]);
        }
    }
    std::mem::swap(m, next);
    Some(inflow)
}

/// What the explicit update of one cell reads (see [`explicit`]).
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
/// [`Explicit::cell`] for `W`); returns their largest loss fraction, or the first one over
/// `EXPLICIT_LIMIT` (setting `over`).
fn explicit_cells<const W: usize>(x: &Explicit, first: usize, out: &mut [f64], over: &std::sync::atomic::AtomicBool) -> f64 {
    let mut w = 0.0f64;
    for (e, o) in out.iter_mut().enumerate() {
        let (loss, s) = x.cell::<W>(first + e);
        if loss > EXPLICIT_LIMIT {
            over.store(true, std::sync::atomic::Ordering::Relaxed);
            return loss;
        }
        *o = s;
        w = chunks::running_max(w, loss);
    }
    w
}

/// Fills `w.flow` and the in/out lists for the pressures `p`; returns whether anything flows.
/// The cells come out in Kahn's order: the sources in cell order, then each cell when the last
/// of its upstream cells has been visited, a visited cell's outflows in channel order.
#[inline(never)]
fn flow_graph(net: &Network, g: &[f64], p: &[f64], w: &mut TransportWork) -> bool {
    let nc = net.n_cells();
    let TransportWork { flow, out_start, out_list, out_cell, in_start, in_list, order, pending, fill_in, .. } = w;
    flow.clear();
    out_start.clear();
    out_start.resize(nc + 1, 0);
    in_start.clear();
    in_start.resize(nc + 1, 0);
    for (&[a, b], &g) in net.channel_cells.iter().zip(g) {
        let dp = p[a as usize] - p[b as usize];
        if dp != 0.0 && g > 0.0 {
            let (u, d) = if dp > 0.0 { (a, b) } else { (b, a) };
            flow.push((u, d, g * dp.abs()));
            out_start[u as usize + 1] += 1;
            in_start[d as usize + 1] += 1;
        }
    }
    if flow.is_empty() {
        return false;
    }
    crate::csr::accumulate(out_start);
    crate::csr::accumulate(in_start);
    let nf = flow.len();
    out_list.resize(nf, 0);
    out_cell.resize(nf, 0);
    in_list.resize(nf, 0);
    // fill from the back with the end offsets, so the lists come out in channel order
    pending.clear();
    pending.extend_from_slice(&out_start[1..]);
    fill_in.clear();
    fill_in.extend_from_slice(&in_start[1..]);
    for (k, &(u, d, _)) in flow.iter().enumerate().rev() {
        let (u, d) = (u as usize, d as usize);
        pending[u] -= 1;
        out_list[pending[u] as usize] = k as u32;
        out_cell[pending[u] as usize] = d as u32;
        fill_in[d] -= 1;
        in_list[fill_in[d] as usize] = k as u32;
    }
    // Kahn: sources first, then every cell once all its upstream cells are done. On slices
    // with the order written by index, so that nothing in the loop can move a vector; a
    // cell's downstream cells are read from `out_cell`, one load instead of two on the loop's
    // chain. Whether a cell is ready is a coin toss: each candidate is written at the tail,
    // which moves on only when it is ready (a later one overwrites it otherwise; the slot past
    // the last cell takes a write that nothing keeps).
    for c in 0..nc {
        pending[c] = in_start[c + 1] - in_start[c];
    }
    order.clear();
    order.resize(nc + 1, 0);
    let (pending, ord, outs, out_start) = (&mut pending[..nc], &mut order[..nc + 1], &out_cell[..], &out_start[..]);
    let mut tail = 0;
    for c in 0..nc {
        ord[tail] = c as u32;
        tail += (pending[c] == 0) as usize;
    }
    let mut head = 0;
    while head < tail {
        let u = ord[head] as usize;
        head += 1;
        for &d in &outs[out_start[u] as usize..out_start[u + 1] as usize] {
            let left = pending[d as usize] - 1;
            pending[d as usize] = left;
            ord[tail] = d;
            tail += (left == 0) as usize;
        }
    }
    order.truncate(tail);
    debug_assert_eq!(order.len(), nc, "the flow graph has no cycles (flow runs down the pressure)");
    true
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
    let mut done = [false; 2];
    for (ph, m) in masses.iter_mut().enumerate() {
        if m.iter().all(|&v| v == 0.0) {
            done[ph] = true; // nothing of this phase anywhere (e.g. no air in a saturated specimen)
        } else if let Some(q) = explicit(net, g, cells, p, v_eff, fixed, m, mu[ph], h, &mut w.next, &mut w.record) {
            inflow[ph] = q;
            done[ph] = true;
        }
    }
    if done[..masses.len()].iter().all(|&d| d) || !flow_graph(net, g, p, w) {
        return inflow;
    }
    let TransportWork { flow, out_start, out_list, in_start, in_list, order, carried, .. } = w;
    carried.clear();
    carried.resize(flow.len(), 0.0);
    for (ph, m) in masses.iter_mut().enumerate() {
        let mu_p = mu[ph];
        if done[ph] {
            continue;
        }
        let m: &mut [f64] = m;
        for &u in order.iter() {
            let u = u as usize;
            let mut incoming = 0.0;
            for &f in &in_list[in_start[u] as usize..in_start[u + 1] as usize] {
                incoming += carried[f as usize];
            }
            let outs = &out_list[out_start[u] as usize..out_start[u + 1] as usize];
            if fixed.is_fixed(u) {
                // the outside gives at its own (fixed) content and takes what arrives
                inflow[ph] -= incoming;
                let rate = m[u] / (mu_p * v_eff[u]);
                for &f in outs {
                    let c = h * flow[f as usize].2 * rate;
                    carried[f as usize] = c;
                    inflow[ph] += c;
                }
                continue;
            }
            let have = m[u] + incoming;
            if outs.is_empty() {
                m[u] = have;
                continue;
            }
            let mut gsum = 0.0;
            for &f in outs {
                gsum += flow[f as usize].2;
            }
            let k = h * gsum / (mu_p * v_eff[u]);
            let stay = if have > 0.0 { have / (1.0 + k) } else { have };
            let leave = have - stay;
            let mut given = 0.0;
            for (q, &f) in outs.iter().enumerate() {
                let c = if q + 1 == outs.len() { leave - given } else { leave * (flow[f as usize].2 / gsum) };
                given += c;
                carried[f as usize] = c;
            }
            m[u] = stay;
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
        // large step: implicit in flow order, m' = m / (1 + k), and what left passes on
        full(&mut water);
        let h = 3.0 * h;
        advect(&net, &net.channel_conductance, &cells, &pr, &v, &fixed, &mut [&mut water], &[mu], h, &mut w);
        let stay = total0 / (1.0 + kb(h));
        assert!((water[order[0]] - stay).abs() < 1e-14 * total0, "{} vs {stay}", water[order[0]]);
        let km = h * g * 1e5 / (mu * v[order[1]]);
        assert!((water[order[1]] - (total0 - stay) / (1.0 + km)).abs() < 1e-14 * total0);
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
            let q = explicit(&net, g, cc, &p, &v, &fixed, &mut m, 1e-3, h, &mut Vec::new(), &mut Vec::new());
            (q.map(f64::to_bits), m.iter().map(|x| x.to_bits()).collect::<Vec<_>>())
        };
        // a step the explicit update takes, and one it refuses
        let h = 1e-9;
        let (q, m) = run(&cells, h);
        assert!(q.is_some(), "explicit at h = {h}");
        let moved = m.iter().zip(&m0).filter(|&(&a, &b)| a != b.to_bits()).count();
        assert!(moved > nc / 2, "{moved} of {nc} cells changed");
        assert_eq!((q, m), run(&plain, h));
        assert!(run(&cells, 1e3).0.is_none() && run(&plain, 1e3).0.is_none());
    }

    #[test]
    fn flow_order_is_kahns_queue_over_the_channels() {
        // triangle cells of a jittered packing (thousands of cells), pressures at random with
        // ties (a quarter of the cells share one value, so some channels carry nothing)
        let pk = hex_packing(12e-3, 12e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 7);
        let np = sealed(0.4e-3, 0.5e-3, PoreModel::Triangle);
        let net = build_network(&pk.packing(), &np).unwrap();
        let nc = net.n_cells();
        assert!(nc > 1000, "{nc} cells");
        let mut rng = Rng(3);
        let p: Vec<f64> = (0..nc).map(|_| if rng.f64() < 0.25 { 1e5 } else { 1e5 + 1e6 * rng.f64() }).collect();
        let g = &net.channel_conductance;
        let mut w = TransportWork::default();
        assert!(flow_graph(&net, g, &p, &mut w));
        // the reference: the flowing channels in channel order, a queue seeded with the cells
        // that nothing flows into (ascending), a visited cell's downstream cells in channel order
        let flows: Vec<(usize, usize)> = net
            .channel_cells
            .iter()
            .zip(g)
            .filter(|&(&[a, b], &g)| p[a as usize] != p[b as usize] && g > 0.0)
            .map(|(&[a, b], _)| if p[a as usize] > p[b as usize] { (a as usize, b as usize) } else { (b as usize, a as usize) })
            .collect();
        let mut incoming = vec![0usize; nc];
        for &(_, d) in &flows {
            incoming[d] += 1;
        }
        let mut queue: std::collections::VecDeque<usize> = (0..nc).filter(|&c| incoming[c] == 0).collect();
        let mut order = Vec::new();
        while let Some(u) = queue.pop_front() {
            order.push(u as u32);
            for &(_, d) in flows.iter().filter(|f| f.0 == u) {
                incoming[d] -= 1;
                if incoming[d] == 0 {
                    queue.push_back(d);
                }
            }
        }
        assert_eq!(order.len(), nc);
        assert!(flows.len() < net.n_channels() && flows.len() > net.n_channels() / 2, "{} of {} channels flow", flows.len(), net.n_channels());
        assert_eq!(w.order, order);
        // a second call reuses the scratch and gives the same order
        assert!(flow_graph(&net, g, &p, &mut w));
        assert_eq!(w.order, order);
    }
}
