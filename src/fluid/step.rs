//! The coupled fluid step (call once per DEM step, after the DEM moved the particles), split
//! into a local part every step and an exchange part every `flow_interval` steps (Lie
//! operator splitting):
//! 1. local, per cell (one pass): V += dt dV/dt (walls and sweeps, `forces::cell_rates`);
//!    drained cells back to p0 (excess content leaves with the cell's own mix, a deficit is
//!    filled with the inflow phase, both booked as boundary exchange); undrained closure
//!    p(m_w, m_a, V_eff); when an exchange follows, each chunk of cells then makes their
//!    coefficients for it (below) while they are in the cache, rather than a pass of its own;
//! 2. exchange, when due, over h = the time since the last one: fractions, compressibility
//!    c = alpha_w / K_w + (1 - alpha_w) / p, upwind mobility lambda = alpha_w / mu_w +
//!    alpha_a / mu_a; implicit pressure diffusion c_i V_i (p_i' - p_i) / h = -sum_j T_ij (p_i' -
//!    p_j') (`pressure`); implicit upwind transport of the phase masses with p' (`transport`);
//!    then the local closure again.
//!
//! The exchange is implicit (stable for any h); the interval only trades accuracy (the
//! smallest cells relax in about c V / sum T, typically 100 DEM steps) for cost.
//!
//! Determinism: the local pass runs over fixed chunks of cells; each cell reads only its own
//! state and the velocities; the statistics and the boundary bookings are summed per chunk in
//! cell order and the chunks in chunk order. Scratch (`StepScratch`) never outlives a step's
//! results: every value it caches is rebuilt from the state when the network changes.

use super::eos::Eos;
use super::forces;
use super::params::{FluidParams, Phases, drained_content};
use super::pressure::{self, SpdSolver, Structure, System};
use super::state::FluidState;
use super::transport::{self, TransportWork};
use crate::chunks;
use rayon::prelude::*;

/// What a fluid step did.
#[derive(Clone, Copy, Debug, Default)]
pub struct StepInfo {
    /// CG iterations (0 for Cholesky) and the relative residual.
    pub iterations: u32,
    pub residual: f64,
    /// CG missed its tolerance and Cholesky solved the step instead.
    pub cg_fallback: bool,
    /// Mean and max pore pressure over the pore cells (Pa, absolute; mean volume weighted).
    pub mean_pressure: f64,
    pub max_pressure: f64,
    /// Whether this step ran the exchange.
    pub exchanged: bool,
}

/// Scratch of the fluid step, owned by the pipeline (not state; rebuildable at any time).
#[derive(Default)]
pub struct StepScratch {
    pub solver: SpdSolver,
    structure: Structure,
    system: System,
    transport: TransportWork,
    /// The network the cached structure belongs to (remesh count, cells, channels).
    key: (u64, usize, usize),
    /// Per cell: PORE, DRAINED or RESERVOIR; and whether its content is fixed (a reservoir).
    kind: Vec<u8>,
    fixed: transport::FixedCells,
    /// Per cell: V_eff, and [c V_eff / h, lambda, p].
    veff: Vec<f64>,
    coef: Vec<[f64; 3]>,
    x: Vec<f64>,
    pn: Vec<f64>,
    /// Per channel: the conductance with the inertial correction (`FluidParams::channel_loss`).
    g_eff: Vec<f64>,
    /// Scratch of `Coupling::update_apertures`.
    pub apertures: ApertureScratch,
    /// Scratch of the geometry update (`network::update_geometry_with`).
    pub shapes: super::network::Shapes,
}

/// Scratch of `Coupling::update_apertures` (not state; its inverse map is rebuilt whenever
/// the network's S2S list differs from the one it was built for, which is looked at when the
/// network's remesh count is not the one of `synced`).
#[derive(Clone, Debug, Default)]
pub struct ApertureScratch {
    /// Per S2S channel in pair order: the opening (m) the DEM gives it.
    pub open: Vec<f64>,
    /// Per S2S channel in pair order: the index of its interaction at the last update
    /// (u32::MAX: none), a guess checked before use.
    pub hint: Vec<u32>,
    /// `Network::s2s_in_channel_order` of a network whose `s2s_by_pair` is `by_pair` (the list
    /// depends on nothing else; compared in full at every update that is not `synced`: the
    /// map is then exactly current).
    pub(crate) s2s: Vec<[u32; 2]>,
    pub(crate) by_pair: Vec<u32>,
    /// Per S2S channel in pair order: its particle pair (`Network::channel_vertices` of
    /// `by_pair`), read in order rather than gathered by channel id at every update. Made
    /// again whenever `synced` is not the network's remesh count.
    pub(crate) pairs: Vec<[u32; 2]>,
    /// The remesh count of the network whose S2S channels hold `open` as their openings, one
    /// for one (None: not known to; the next update then sets every channel). While it holds,
    /// an update writes only the channels whose opening changed (the network's channels
    /// change only at a remesh or when the state is replaced, and `Pipeline::invalidate`
    /// drops this scratch then).
    pub(crate) synced: Option<u64>,
    /// The slots (pair order, ascending) whose channel was not at an intact bond at the last
    /// update, with those whose bond broke since added: the only ones whose opening can
    /// differ from 0. Made by every update that looks at all channels, which every update
    /// does until `synced` holds (so it is current whenever `synced` is); used only then.
    pub(crate) live: Vec<u32>,
    /// The length of `State::broken_bonds` at the last update: the breaks after it are the
    /// bonds broken since.
    pub(crate) breaks_seen: usize,
}

impl ApertureScratch {
    /// Forgets that the network's openings are the ones of the last update, so the next
    /// update sets every S2S channel: call it after editing a network's openings from outside
    /// (`Pipeline::invalidate` drops the whole scratch instead).
    pub fn unsync(&mut self) {
        self.synced = None;
    }
    /// Adds to `live` the slots of the broken bonds' particle pairs `[bi[b], bj[b]]` (i < j),
    /// found by bisection in the pair order; pairs without an S2S channel are passed over.
    pub(crate) fn add_broken(&mut self, bi: &[u32], bj: &[u32]) {
        let pairs = &self.pairs;
        let mut new: Vec<u32> = Vec::new();
        for (&i, &j) in bi.iter().zip(bj) {
            let mut t = pairs.partition_point(|q| *q < [i, j]);
            while t < pairs.len() && pairs[t] == [i, j] {
                new.push(t as u32);
                t += 1;
            }
        }
        if new.is_empty() {
            return;
        }
        new.extend_from_slice(&self.live);
        new.sort_unstable();
        new.dedup();
        self.live = new;
    }
    /// Whether the next update of a network of this remesh count writes only the channels
    /// whose opening changed.
    pub fn is_synced(&self, remeshes: u64) -> bool {
        self.synced == Some(remeshes)
    }
}

/// Cell kinds of the local pass.
const PORE: u8 = 0;
const DRAINED: u8 = 1;
const RESERVOIR: u8 = 2;

/// PORE, DRAINED or RESERVOIR for every cell of the network.
fn cell_kinds(net: &super::network::Network, fp: &FluidParams) -> Vec<u8> {
    (0..net.n_cells())
        .map(|c| {
            if net.is_reservoir(c) {
                RESERVOIR
            } else if fp.drains(net.cell_boundary[c]) {
                DRAINED
            } else {
                PORE
            }
        })
        .collect()
}

impl StepScratch {
    /// Rebuilds what depends only on the network (cell kinds, the pressure system's
    /// structure) when the network changed.
    fn prepare(&mut self, net: &super::network::Network, remeshes: u64, fp: &FluidParams) {
        let key = (remeshes, net.n_cells(), net.n_channels());
        if key == self.key && self.kind.len() == net.n_cells() {
            return;
        }
        self.key = key;
        self.kind = cell_kinds(net, fp);
        self.fixed = transport::FixedCells::from_flags(self.kind.iter().map(|&k| k == RESERVOIR).collect());
        let drained: Vec<bool> = self.kind.iter().map(|&k| k != PORE).collect();
        self.structure.ensure(net, remeshes, &drained);
    }
}

/// Per-chunk results of the local pass: volume-weighted pressure sum, volume sum, max
/// pressure, water and air booked into drained cells.
type Partial = [f64; 5];

impl FluidState {
    /// One coupled fluid step of length dt (s) with particle velocities vx, vy (m/s) and plate
    /// y velocities (m/s); see the module header.
    #[allow(clippy::too_many_arguments)]
    pub fn step(&mut self, w: &mut StepScratch, vx: &[f64], vy: &[f64], plate_vy: [f64; 2], dt: f64, fp: &FluidParams) -> StepInfo {
        w.prepare(&self.network, self.remeshes, fp);
        let exchange = self.exchanges_next(fp);
        // the exchange's interval h: the time since the last one, at the end of this step
        let h = (self.time + dt) - self.flow_time;
        // when an exchange follows, the local pass also makes its cell coefficients
        let nc = self.network.n_cells();
        w.veff.resize(nc, 0.0);
        w.coef.resize(nc, [0.0; 3]);
        let coefficients = exchange.then_some(Coefficients { h, veff: &mut w.veff[..], coef: &mut w.coef[..] });
        let mut stats = self.local_pass(Some((vx, vy, plate_vy, dt)), &w.kind, fp, coefficients);
        self.time += dt;
        self.steps += 1;
        let mut info = StepInfo::default();
        if exchange {
            info = self.exchange(w, h, fp);
            self.flow_time = self.time;
            self.exchanges += 1;
            self.solver_iterations += info.iterations as u64;
            stats = self.local_pass(None, &w.kind, fp, None);
        }
        info.exchanged = exchange;
        info.mean_pressure = if stats[1] > 0.0 { stats[0] / stats[1] } else { fp.eos.p0 };
        info.max_pressure = stats[2];
        info
    }

    /// The closure of every cell from its masses and V_eff (drained cells back to p0 first),
    /// without moving the walls (after a remesh).
    pub(crate) fn close(&mut self, fp: &FluidParams) {
        let kind = cell_kinds(&self.network, fp);
        self.local_pass(None, &kind, fp, None);
    }

    /// The local pass over all cells (see the module header); with `motion` = (vx, vy,
    /// plate_vy, dt) the walls move first; with `coefficients`, each chunk then makes its
    /// cells' coefficients for the exchange that follows ([`chunk_coefficients`], while the
    /// chunk's cells are in the cache). Returns the summed partials.
    #[inline(never)]
    fn local_pass(&mut self, motion: Option<(&[f64], &[f64], [f64; 2], f64)>, kind: &[u8], fp: &FluidParams, coefficients: Option<Coefficients>) -> Partial {
        let net = &self.network;
        let floor = &self.volume_floor;
        let e = fp.eos;
        let h = coefficients.as_ref().map_or(0.0, |c| c.h);
        let one = |k: usize,
                   (v, mw, ma, p, cav): (&mut [f64], &mut [f64], &mut [f64], &mut [f64], &mut [u32]),
                   out: Option<(&mut [f64], &mut [[f64; 3]])>|
         -> Partial {
            let span = crate::spans::chunk("fluid_local", k);
            let mut s = [0.0, 0.0, f64::NEG_INFINITY, 0.0, 0.0];
            // the chunk's views of the per-cell arrays, all of its length (no bounds checks in
            // the loops)
            let (first, m) = (k * chunks::FLUID, v.len());
            let (kind, floor) = (&kind[first..first + m], &floor[first..first + m]);
            let (mw, ma, p, cav) = (&mut mw[..m], &mut ma[..m], &mut p[..m], &mut cav[..m]);
            // the walls move first, over the whole chunk: the closure loop below then runs
            // without a call per cell (each cell's arithmetic is the same either way)
            if let Some((vx, vy, pv, dt)) = motion {
                forces::cell_rates(net, first, m, vx, vy, pv, |q, rate| {
                    if kind[q] != RESERVOIR {
                        v[q] += dt * rate;
                    }
                });
            }
            for q in 0..m {
                if kind[q] == RESERVOIR {
                    p[q] = e.p0;
                    continue;
                }
                let veff = v[q].max(floor[q]);
                if kind[q] == DRAINED {
                    let (w0, a0) = (mw[q], ma[q]);
                    let (w1, a1) =
                        if fp.phases == Phases::Water { (veff * e.rho_w(e.p0), 0.0) } else { drained_content(&e, w0.max(0.0), a0.max(0.0), veff, fp.inflow) };
                    s[3] += w1 - w0;
                    s[4] += a1 - a0;
                    mw[q] = w1;
                    ma[q] = a1;
                    p[q] = e.p0;
                    cav[q] = 0;
                } else {
                    let (pq, kq) = e.pressure_cavitating(mw[q], ma[q], veff, cav[q] != 0);
                    p[q] = pq;
                    cav[q] = kq as u32;
                }
                s[0] += p[q] * veff;
                s[1] += veff;
                s[2] = chunks::running_max(s[2], p[q]);
            }
            drop(span);
            if let Some((veff, coef)) = out {
                let _span = crate::spans::chunk("fluid_coefficients", k);
                chunk_coefficients(&e, fp, h, [v, floor, mw, ma, p], veff, coef);
            }
            s
        };
        let nc = net.n_cells();
        let cells = (&mut self.volume[..], &mut self.water_mass[..], &mut self.air_mass[..], &mut self.pressure[..], &mut self.cavitated[..]);
        let parts: Vec<Partial> = match coefficients {
            Some(Coefficients { veff, coef, .. }) => {
                debug_assert!(veff.len() == nc && coef.len() == nc);
                chunks::map(super::parallel(nc), chunks::FLUID, (cells, veff, coef), |k, (c, v, q)| one(k, c, Some((v, q))))
            }
            None => chunks::map(super::parallel(nc), chunks::FLUID, cells, |k, c| one(k, c, None)),
        };
        let mut s = [0.0, 0.0, f64::NEG_INFINITY, 0.0, 0.0];
        for q in parts {
            s[0] += q[0];
            s[1] += q[1];
            s[2] = s[2].max(q[2]);
            s[3] += q[3];
            s[4] += q[4];
        }
        self.boundary_water_in += s[3];
        self.boundary_air_in += s[4];
        s
    }

    /// Exchange between cells over h (s): implicit pressure diffusion, then implicit upwind
    /// transport of the phase masses with the new pressures (mass conserved to round-off).
    #[inline(never)]
    fn exchange(&mut self, w: &mut StepScratch, h: f64, fp: &FluidParams) -> StepInfo {
        let net = &self.network;
        let nc = net.n_cells();
        let e: Eos = fp.eos;
        let (wm, am, p) = (&self.water_mass, &self.air_mass, &self.pressure);
        // per cell, from the local pass just made: V_eff, and [c V_eff / h, lambda, p]
        debug_assert!(w.veff.len() == nc && w.coef.len() == nc);
        if fp.channel_loss > 0.0 {
            inertial_conductances(net, &e, fp.channel_loss, &w.coef, wm, am, &w.veff, p, &mut w.g_eff);
        }
        let g: &[f64] = if fp.channel_loss > 0.0 { &w.g_eff } else { &net.channel_conductance };
        let st = &w.structure;
        pressure::assemble(g, st, &w.coef, &mut w.system, fp.solver);
        // the start: the last two increments extrapolated, 2 last - before (exchanges a
        // constant h apart follow a smooth pressure history: about 2.1 CG iterations a
        // solve on wet_100 against 3.0 from the last increment alone)
        let dw = &self.dp_warm;
        super::map_into("cg_start", &mut w.x, st.rows.len(), |i| {
            let [last, before] = dw[st.rows[i] as usize];
            2.0 * last - before
        });
        let sys = &w.system;
        let padded = st.padded.as_ref().map(|pattern| pressure::Padded { pattern, values: &sys.padded });
        let a = pressure::SpdRows { start: &st.m_start, col: &st.m_col, vals: &sys.vals, diag: &sys.diag, blocks: Some(&st.blocks), padded };
        let info = w.solver.solve_rows(a, &sys.b, &mut w.x, fp.solver);
        let (uid, x) = (&st.uid, &w.x);
        // per cell in one pass: the new pressure, and its change beside the last one (the
        // next solve's start)
        super::map_pair_into("fluid_pressures", &mut w.pn, &mut self.dp_warm, nc, |c, &[last, _]| {
            if uid[c] != u32::MAX { (p[c] + x[uid[c] as usize], [x[uid[c] as usize], last]) } else { (e.p0, [0.0, last]) }
        });
        let pn = &w.pn;
        let veff = &w.veff;
        let inflow = {
            let (wm, am) = (&mut self.water_mass, &mut self.air_mass);
            if fp.phases == Phases::Water {
                transport::advect(net, g, &w.structure.cells, pn, veff, &w.fixed, &mut [wm], &[fp.mu_w], h, &mut w.transport)
            } else {
                transport::advect(net, g, &w.structure.cells, pn, veff, &w.fixed, &mut [wm, am], &[fp.mu_w, fp.mu_a], h, &mut w.transport)
            }
        };
        self.boundary_water_in += inflow[0];
        self.boundary_air_in += inflow[1];
        StepInfo { iterations: info.iterations, residual: info.residual, cg_fallback: info.fallback, ..Default::default() }
    }
}

/// The cell coefficients the local pass makes for the exchange that follows it: the exchange
/// interval h (s), and per cell V_eff and [c V_eff / h, lambda, p] (see [`chunk_coefficients`]).
pub(crate) struct Coefficients<'a> {
    h: f64,
    veff: &'a mut [f64],
    coef: &'a mut [[f64; 3]],
}

/// Cells per block of [`chunk_coefficients`]: the block's loop has no branch and no call, so
/// its eight divisions per cell run two cells to an instruction.
const COEF_BLOCK: usize = 64;

/// Per cell of one chunk: V_eff = max(V, V_floor) into `veff`, and [c V_eff / h, lambda, p]
/// into `coef` (c the compressibility at the fractions of m_w, m_a in V_eff at p, lambda =
/// alpha_w / mu_w + alpha_a / mu_a with negative fractions taken as 0), from the chunk's
/// `[volume, floor, m_w, m_a, p]` (all of the chunk's length). Each cell's value is computed
/// alone, in blocks of `COEF_BLOCK` cells whose loop the compiler vectorises.
fn chunk_coefficients(e: &Eos, fp: &FluidParams, h: f64, [volume, floor, wm, am, p]: [&[f64]; 5], veff: &mut [f64], coef: &mut [[f64; 3]]) {
    let (mu_w, mu_a) = (fp.mu_w, fp.mu_a);
    let n = veff.len();
    for b0 in (0..n).step_by(COEF_BLOCK) {
        let z = b0 + COEF_BLOCK.min(n - b0);
        let (vol, fl, wm, am, p) = (&volume[b0..z], &floor[b0..z], &wm[b0..z], &am[b0..z], &p[b0..z]);
        let (veff, coef) = (&mut veff[b0..z], &mut coef[b0..z]);
        for q in 0..z - b0 {
            let (v, pq) = (vol[q].max(fl[q]), p[q]);
            let (aw, aa) = e.fractions(wm[q], am[q], v, pq);
            veff[q] = v;
            coef[q] = [e.compressibility(aw, pq) * v / h, aw.max(0.0) / mu_w + aa.max(0.0) / mu_a, pq];
        }
    }
}

/// The channels' conductances with entrance and exit losses of coefficient `k` (see
/// `inertia::forchheimer_factor`): g f, with the Forchheimer number of each channel's cubic-law
/// flow at the pressures `p` (Pa), the upwind cell's mobility `coef[c][1]` (1/(Pa s)) and mix
/// density. One value per channel, in channel order.
#[allow(clippy::too_many_arguments)]
fn inertial_conductances(
    net: &super::network::Network,
    e: &Eos,
    k: f64,
    coef: &[[f64; 3]],
    wm: &[f64],
    am: &[f64],
    veff: &[f64],
    p: &[f64],
    out: &mut Vec<f64>,
) {
    super::map_into("fluid_inertia", out, net.n_channels(), |q| {
        let g = net.channel_conductance[q];
        let (w, l) = (net.channel_width[q], net.channel_length[q]);
        let [a, b] = net.channel_cells[q];
        let (a, b) = (a as usize, b as usize);
        let up = if p[a] >= p[b] { a } else { b };
        let lambda = coef[up][1];
        if !(w > 0.0 && l > 0.0 && lambda > 0.0) {
            return g;
        }
        let (aw, aa) = e.fractions(wm[up], am[up], veff[up], p[up]);
        let rho = aw.clamp(0.0, 1.0) * e.rho_w(p[up]) + aa.clamp(0.0, 1.0) * e.rho_a(p[up]);
        let u = g * lambda * (p[a] - p[b]).abs() / (w * net.thickness);
        let fo = super::inertia::forchheimer(super::inertia::reynolds(rho, u, w, 1.0 / lambda), w, l, k);
        g * super::inertia::forchheimer_factor(fo)
    });
}

impl FluidState {
    /// Largest channel flow speed q / (w t) (m/s) of the current pressures, with upwind
    /// mobilities alpha_w / mu_w + alpha_a / mu_a (for outputs; not part of the step).
    pub fn max_flow_speed(&self, fp: &FluidParams) -> f64 {
        let net = &self.network;
        let e = fp.eos;
        let (p, wm, am, v, fl) = (&self.pressure, &self.water_mass, &self.air_mass, &self.volume, &self.volume_floor);
        let mobility = |c: usize| {
            let (aw, aa) = e.fractions(wm[c], am[c], v[c].max(fl[c]), p[c]);
            aw.max(0.0) / fp.mu_w + aa.max(0.0) / fp.mu_a
        };
        let speed = |k: usize| -> f64 {
            let [a, b] = net.channel_cells[k];
            let (a, b) = (a as usize, b as usize);
            let up = if p[a] > p[b] { a } else { b };
            let w = net.channel_width[k];
            if w > 0.0 { net.channel_conductance[k] * (p[a] - p[b]).abs() * mobility(up) / (w * net.thickness) } else { 0.0 }
        };
        // max is exact and order independent
        (0..net.n_channels()).into_par_iter().map(speed).reduce(|| 0.0, f64::max)
    }
}
