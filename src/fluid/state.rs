//! The fluid state (everything fluid that a snapshot must hold), its creation, remeshing and
//! the remesh criterion. The coupled step is in `step`.

use super::forces;
use super::network::{self, Network};
use super::params::{Boundary, Distribution, FluidParams, Inflow, Phases};
use super::remesh::{self, TriangleKeys};

/// Initial water fraction of each cell for saturation `sw` of the whole pore volume (cells
/// with `pore[c]` false take no part).
fn water_fractions(volume: &[f64], pore: &[bool], sw: f64, d: Distribution) -> Vec<f64> {
    if d == Distribution::Uniform || sw >= 1.0 || sw <= 0.0 {
        return vec![sw; volume.len()];
    }
    let total: f64 = (0..volume.len()).filter(|&c| pore[c]).map(|c| volume[c]).sum();
    let mut order: Vec<u32> = (0..volume.len() as u32).filter(|&c| pore[c as usize]).collect();
    order.sort_by(|&a, &b| volume[a as usize].total_cmp(&volume[b as usize]).then(a.cmp(&b)));
    let mut left = sw * total;
    let mut f = vec![0.0; volume.len()];
    for &c in &order {
        let v = volume[c as usize];
        if left <= 0.0 || v <= 0.0 {
            continue;
        }
        if v <= left {
            f[c as usize] = 1.0;
            left -= v;
        } else {
            f[c as usize] = left / v;
            left = 0.0;
        }
    }
    f
}

/// Everything fluid that influences the next step (snapshot it whole).
#[derive(rkyv::Archive, rkyv::Serialize, rkyv::Deserialize, Clone, Debug, Default, PartialEq)]
pub struct FluidState {
    /// The current network.
    pub network: Network,
    /// Water mass per cell (kg).
    pub water_mass: Vec<f64>,
    /// Air mass per cell (kg).
    pub air_mass: Vec<f64>,
    /// Pressure per cell from the closure (Pa, absolute).
    pub pressure: Vec<f64>,
    /// 1 for a water-only cell whose water broke (held at the vapour pressure until it refills),
    /// else 0.
    pub cavitated: Vec<u32>,
    /// Current cell volume (m^3): mesh volume + integrated dV/dt since the mesh (may go below
    /// zero; the closure uses max(volume, volume_floor)).
    pub volume: Vec<f64>,
    /// Volume floor per cell (m^3).
    pub volume_floor: Vec<f64>,
    /// Per cell, the pressure increments of the last two exchanges (Pa), [last, the one
    /// before]: the CG starts from their linear extrapolation, 2 last - before
    /// (`fluid::step`). Zero after a remesh and at the start.
    pub dp_warm: Vec<[f64; 2]>,
    /// Broken-bond level when the network was built.
    pub broken_ref: u64,
    /// Net water / air mass that entered through drained cells (kg, cumulative).
    pub boundary_water_in: f64,
    pub boundary_air_in: f64,
    /// Fluid time (s), steps, remeshes (cumulative).
    pub time: f64,
    pub steps: u64,
    pub remeshes: u64,
    /// Fluid time of the last flow solve (s).
    pub flow_time: f64,
    /// Exchanges and CG iterations so far (cumulative).
    pub exchanges: u64,
    pub solver_iterations: u64,
}

pub(crate) fn floors(net: &Network, frac: f64) -> Vec<f64> {
    let n = net.n_cells();
    let mean = if n > 0 { net.total_volume() / n as f64 } else { 0.0 };
    let abs_floor = 1e-6 * mean;
    net.cell_volume.iter().map(|&v| (frac * v).max(abs_floor).max(f64::MIN_POSITIVE)).collect()
}

impl FluidState {
    /// Initial state at p0 with water fraction `saturation` (alpha_q in [0, 1]) of the pore
    /// space in every cell (Phases::Water: full of water); reservoirs hold the inflow phase.
    pub fn new(network: Network, broken: u64, saturation: f64, fp: &FluidParams) -> Self {
        let e = &fp.eos;
        let nc = network.n_cells();
        let pore: Vec<bool> = (0..nc).map(|c| !network.is_reservoir(c)).collect();
        let sw = if fp.phases == Phases::Water { 1.0 } else { saturation.clamp(0.0, 1.0) };
        let mut fw = water_fractions(&network.cell_volume, &pore, sw, fp.distribution);
        let outside = if fp.phases == Phases::Water || fp.inflow == Inflow::Water { 1.0 } else { 0.0 };
        for c in 0..nc {
            if !pore[c] {
                fw[c] = outside;
            }
        }
        let water_mass = network.cell_volume.iter().zip(&fw).map(|(&v, &f)| f * v * e.rho_w(e.p0)).collect();
        let air_mass = network.cell_volume.iter().zip(&fw).map(|(&v, &f)| (1.0 - f) * v * e.rho_a(e.p0)).collect();
        FluidState {
            volume: network.cell_volume.clone(),
            volume_floor: floors(&network, fp.volume_floor),
            network,
            water_mass,
            air_mass,
            pressure: vec![e.p0; nc],
            cavitated: vec![0; nc],
            dp_warm: vec![[0.0; 2]; nc],
            broken_ref: broken,
            ..Default::default()
        }
    }

    /// Total water and air mass in the pore cells (kg, reservoirs excluded), serial sums in
    /// cell order.
    pub fn total_mass(&self) -> (f64, f64) {
        let (mut w, mut a) = (0.0, 0.0);
        for c in 0..self.water_mass.len() {
            if !self.network.is_reservoir(c) {
                w += self.water_mass[c];
                a += self.air_mass[c];
            }
        }
        (w, a)
    }

    /// Relative change of the total fluid mass net of boundary exchange against `initial`
    /// (kg, water + air at the start): (M - M0 - boundary_in) / M0.
    pub fn mass_error(&self, initial: f64) -> f64 {
        let (w, a) = self.total_mass();
        if initial > 0.0 { (w + a - initial - self.boundary_water_in - self.boundary_air_in) / initial } else { 0.0 }
    }

    /// True when the next `step` runs the flow exchange.
    pub fn exchanges_next(&self, fp: &FluidParams) -> bool {
        (self.steps + 1).is_multiple_of(fp.flow_interval.max(1) as u64)
    }

    /// True when this fluid step checks the remesh criterion (and updates the geometry).
    pub fn checks_next(&self, fp: &FluidParams) -> bool {
        (self.steps + 1).is_multiple_of(fp.remesh_check_interval.max(1) as u64)
    }

    /// True when the network is rebuilt whatever the geometry says: the broken-bond level
    /// changed since the mesh, the particle count changed, or `remesh_every` is due.
    fn rebuild_due(&self, n_particles: usize, broken_now: u64, fp: &FluidParams) -> bool {
        broken_now != self.broken_ref
            || n_particles != self.network.n_particles as usize
            || (fp.remesh_every > 0 && (self.steps + 1).is_multiple_of(fp.remesh_every as u64))
    }

    /// The geometry half of the remesh check: on a check step (`checks_next`) whose network is
    /// not rebuilt anyway, brings the walls, sweeps and T2T widths to the current positions
    /// (x, y, r, plates [bottom y, top y]) and reports collapsed triangles; `None` otherwise.
    /// `shapes` is the geometry update's scratch.
    #[allow(clippy::too_many_arguments)]
    pub fn follow_particles(
        &mut self,
        x: &[f64],
        y: &[f64],
        r: &[f64],
        plates: [f64; 2],
        broken_now: u64,
        fp: &FluidParams,
        shapes: &mut network::Shapes,
    ) -> Option<network::GeometryCheck> {
        if self.rebuild_due(x.len(), broken_now, fp) || !self.checks_next(fp) {
            return None;
        }
        Some(network::update_geometry_with(&mut self.network, x, y, r, plates, shapes))
    }

    /// Remesh criterion, a pure function of the state (see `remesh`): the network is rebuilt
    /// when [`FluidState::rebuild_due`]; or, on a check step, given the outcome of
    /// [`FluidState::follow_particles`] (`geometry`), when a triangle collapsed or the contacts
    /// no longer match the mesh by more than `distance` (m).
    #[allow(clippy::too_many_arguments)]
    pub fn needs_remesh(
        &self,
        x: &[f64],
        y: &[f64],
        r: &[f64],
        contacts: &remesh::Contacts,
        distance: f64,
        broken_now: u64,
        fp: &FluidParams,
        geometry: Option<network::GeometryCheck>,
    ) -> bool {
        if self.rebuild_due(x.len(), broken_now, fp) {
            return true;
        }
        match geometry {
            Some(g) => g.collapsed > 0 || remesh::topology_changed(&self.network, contacts, x, y, r, distance),
            None => false,
        }
    }

    /// Replace the network by `new` (built from the current configuration x, y, r, plates),
    /// moving the phase masses conservatively; volumes restart from the new mesh volumes (the
    /// same geometry the old walls followed); a cell that received content from a cavitated
    /// cell holds vapour. `old_keys` are the current network's `remesh::triangle_keys`.
    #[allow(clippy::too_many_arguments)]
    pub fn remesh(&mut self, new: Network, old_keys: &TriangleKeys, x: &[f64], y: &[f64], r: &[f64], plates: [f64; 2], broken_now: u64, fp: &FluidParams) {
        let weights = remesh::transfer_weights(old_keys, &self.network, &new, x, y, r, plates);
        let veff: Vec<f64> = self.volume.iter().zip(&self.volume_floor).map(|(v, f)| v.max(*f)).collect();
        let drained = fp.boundary == Boundary::Drained;
        let moved = remesh::transfer(&self.network, &new, &weights, &[&self.water_mass, &self.air_mass], &veff, &self.cavitated, drained);
        self.boundary_water_in -= moved.left[0];
        self.boundary_air_in -= moved.left[1];
        let mut it = moved.fields.into_iter();
        self.water_mass = it.next().unwrap_or_default();
        self.air_mass = it.next().unwrap_or_default();
        let cav = moved.flags;
        let nc = new.n_cells();
        let e = fp.eos;
        // volumes come with the content; a cell that received none (new pore space) starts
        // from its mesh volume, empty (drained cells are filled at p0 by the closure)
        self.volume = (0..nc).map(|c| if moved.volume[c] > 0.0 { moved.volume[c] } else { new.cell_volume[c] }).collect();
        for c in 0..nc {
            if new.is_reservoir(c) {
                let v = new.cell_volume[c];
                let water = fp.phases == Phases::Water || fp.inflow == Inflow::Water;
                self.water_mass[c] = if water { v * e.rho_w(e.p0) } else { 0.0 };
                self.air_mass[c] = if water { 0.0 } else { v * e.rho_a(e.p0) };
                self.volume[c] = v;
            }
        }
        self.volume_floor = floors(&new, fp.volume_floor);
        self.network = new;
        self.dp_warm = vec![[0.0; 2]; nc];
        self.broken_ref = broken_now;
        self.remeshes += 1;
        // every cell's pressure comes from the closure below (a reservoir's is p0); the
        // cavitation flags carried over
        self.pressure = vec![e.p0; nc];
        self.cavitated = cav;
        self.close(fp);
    }

    /// Fluid forces on particles and plates from the current pressures.
    pub fn forces(&self, fp: &FluidParams) -> forces::FluidForces {
        forces::fluid_forces(&self.network, &self.pressure, fp.eos.p0)
    }

    /// Water volume fraction of every cell at its current pressure and V_eff, clamped to
    /// [0, 1], into `out` (its allocation reused).
    pub fn water_fractions_into(&self, fp: &FluidParams, out: &mut Vec<f64>) {
        let e = fp.eos;
        let (wm, am, v, fl, p) = (&self.water_mass, &self.air_mass, &self.volume, &self.volume_floor, &self.pressure);
        super::map_into("fluid_fractions", out, self.network.n_cells(), |c| e.fractions(wm[c], am[c], v[c].max(fl[c]), p[c]).0.clamp(0.0, 1.0));
    }
}

#[cfg(test)]
mod tests {
    use super::super::MeshParams;
    use super::super::eos::Eos;
    use super::super::network::{NetworkParams, PoreModel, build_network};
    use super::super::params::Boundary;
    use super::super::pressure::LinearSolver;
    use super::super::step::StepScratch;
    use super::super::testutil::*;
    use super::*;

    fn np(p: &TestPacking, model: PoreModel) -> NetworkParams {
        let rmean = p.r.iter().sum::<f64>() / p.r.len() as f64;
        NetworkParams { mesh: MeshParams { alpha: rmean, plates: None, open_sides: 0 }, thickness: 2.0 * rmean, residual_aperture: 1.3e-6, pore_model: model }
    }

    /// 2 x 2 touching disks squeezed towards their centre: the closed middle pore.
    fn squeeze(phases: Phases, sat: f64, speed: f64, dt: f64, steps: usize) -> (FluidState, usize, f64) {
        let p = square_lattice(2, 2, 0.2e-3);
        let net = build_network(&p.packing(), &np(&p, PoreModel::Merged)).unwrap();
        assert_eq!(net.n_cells(), 1);
        let fp = FluidParams { phases, boundary: Boundary::Sealed, ..Default::default() };
        let mut st = FluidState::new(net, 0, sat, &fp);
        let mid = 0;
        let v0 = st.volume[mid];
        let (cx, cy) = (0.2e-3, 0.2e-3);
        let vx: Vec<f64> = p.x.iter().map(|&x| speed * (cx - x).signum()).collect();
        let vy: Vec<f64> = p.y.iter().map(|&y| speed * (cy - y).signum()).collect();
        let mut solver = StepScratch::default();
        for _ in 0..steps {
            st.step(&mut solver, &vx, &vy, [0.0, 0.0], dt, &fp);
        }
        (st, mid, v0)
    }

    /// The fluid depth (scene key `fluid.depth`): cell volumes and conductances both scale
    /// with it, so the pressures of the same motion do not change; the wall forces scale with
    /// it.
    #[test]
    fn fluid_depth_scales_forces_not_pressures() {
        let p = square_lattice(3, 3, 0.2e-3);
        let run = |depth_factor: f64| {
            let mut params = np(&p, PoreModel::Merged);
            params.thickness *= depth_factor;
            let net = build_network(&p.packing(), &params).unwrap();
            let fp = FluidParams { phases: Phases::Water, boundary: Boundary::Sealed, ..Default::default() };
            let mut st = FluidState::new(net, 0, 1.0, &fp);
            let vx: Vec<f64> = p.x.iter().map(|&x| 0.01 * (0.2e-3 - x) / 0.2e-3).collect();
            let vy: Vec<f64> = p.y.iter().map(|&y| -0.02 * (0.2e-3 - y) / 0.2e-3).collect();
            let mut w = StepScratch::default();
            for _ in 0..20 {
                st.step(&mut w, &vx, &vy, [0.0, 0.0], 1e-8, &fp);
            }
            let f = st.forces(&fp);
            (st.pressure.clone(), f.fx, f.fy)
        };
        let (p1, fx1, fy1) = run(1.0);
        let (p3, fx3, fy3) = run(3.0);
        let dp = p1.iter().fold(0.0f64, |m, &v| m.max((v - 1.0e5).abs()));
        assert!(dp > 1.0, "the motion must build pressure: {dp}");
        for (a, b) in p1.iter().zip(&p3) {
            assert!((a - b).abs() <= 1e-9 * dp, "pressure {a} against {b}");
        }
        let fmax = fx1.iter().chain(&fy1).fold(0.0f64, |m, f| m.max(f.abs()));
        assert!(fmax > 0.0);
        for (a, b) in fx1.iter().chain(&fy1).zip(fx3.iter().chain(&fy3)) {
            assert!((3.0 * a - b).abs() <= 1e-9 * fmax, "force {a} x 3 against {b}");
        }
    }

    #[test]
    fn capillary_saturation_fills_the_smallest_cells_first() {
        let v = [4.0, 1.0, 2.0, 1.0, 8.0];
        // 40 % of 16: cells 1 and 3 (1 + 1), cell 2 (2), then 2.4 of cell 0's 4
        let f = water_fractions(&v, &[true; 5], 0.4, Distribution::Capillary);
        assert!((f[0] - 0.6).abs() < 1e-15 && f[1..] == [1.0, 1.0, 1.0, 0.0], "{f:?}");
        let w: f64 = v.iter().zip(&f).map(|(a, b)| a * b).sum();
        assert!((w - 0.4 * 16.0).abs() < 1e-12);
        assert_eq!(water_fractions(&v, &[true; 5], 0.4, Distribution::Uniform), vec![0.4; 5]);
        assert_eq!(water_fractions(&v, &[true; 5], 1.0, Distribution::Capillary), vec![1.0; 5]);
    }

    #[test]
    fn closed_water_cell_compressed() {
        let (st, mid, v0) = squeeze(Phases::Water, 1.0, 1e-3, 1e-8, 100);
        let dv = v0 - st.volume[mid];
        assert!(dv > 0.0);
        let k_w = 2.2e9;
        let dp = st.pressure[mid] - 1e5;
        let lin = k_w * dv / v0;
        eprintln!("dV/V {:.3e}: dp {dp:.6e} vs K_w dV/V {lin:.6e}", dv / v0);
        assert!((dp - lin).abs() < 2.0 * dv / v0 * lin + 1e-9 * lin);
        // two-phase model with saturation 1 is the same
        let (st2, _, _) = squeeze(Phases::TwoPhase, 1.0, 1e-3, 1e-8, 100);
        assert_eq!(st2.pressure[mid], st.pressure[mid]);
    }

    #[test]
    fn air_cell_keeps_pv_and_mixed_cell_closure() {
        let (st, mid, v0) = squeeze(Phases::TwoPhase, 0.0, 0.1, 1e-6, 50);
        let v = st.volume[mid];
        assert!(v < 0.99 * v0);
        eprintln!("air: v/v0 {} p {} pv/p0v0 {}", v / v0, st.pressure[mid], st.pressure[mid] * v / (1e5 * v0));
        assert!((st.pressure[mid] * v - 1e5 * v0).abs() < 1e-12 * 1e5 * v0);
        let (st, mid, _) = squeeze(Phases::TwoPhase, 0.5, 0.1, 1e-6, 50);
        let e = Eos::default();
        let res = e.fluid_volume(st.water_mass[mid], st.air_mass[mid], st.pressure[mid]) - st.volume[mid];
        assert!(res.abs() < 1e-12 * st.volume[mid]);
        assert!(st.pressure[mid] > 1e5);
    }

    #[test]
    fn squeezed_to_zero_stays_finite() {
        // drive the pore far past zero volume
        let (st, mid, v0) = squeeze(Phases::TwoPhase, 0.7, 20.0, 1e-6, 200);
        assert!(st.volume[mid] < 0.0, "volume {} of {}", st.volume[mid], v0);
        assert!(st.pressure.iter().all(|p| p.is_finite()));
        assert_eq!(st.pressure[mid], Eos::default().p_max);
        let f = st.forces(&FluidParams::default());
        assert!(f.fx.iter().chain(f.fy.iter()).all(|v| v.is_finite()));
        let (w, a) = st.total_mass();
        let st0 = squeeze(Phases::TwoPhase, 0.7, 0.0, 1e-6, 0).0;
        let _ = v0;
        let (w0, a0) = st0.total_mass();
        assert!((w - w0).abs() < 1e-14 * w0 && (a - a0).abs() < 1e-14 * a0);
    }

    #[test]
    fn two_cells_relax_with_time_constant() {
        // a 2 x 3 lattice: one slit joins the pore above and the pore below
        let p = square_lattice(2, 3, 0.2e-3);
        let fp = FluidParams { phases: Phases::Water, boundary: Boundary::Sealed, ..Default::default() };
        // flow_interval 1: one implicit exchange per step; 10: one over every 10 steps
        for (solver_kind, interval) in [(LinearSolver::Cholesky, 1u32), (LinearSolver::Cg { tol: 1e-12, max_iter: 100 }, 1), (LinearSolver::Cholesky, 10)] {
            let fp = FluidParams { solver: solver_kind, flow_interval: interval, ..fp.clone() };
            let net = build_network(&p.packing(), &np(&p, PoreModel::Merged)).unwrap();
            assert_eq!(net.n_cells(), 2);
            assert_eq!(net.n_channels(), 1);
            let mut st = FluidState::new(net, 0, 1.0, &fp);
            let e = fp.eos;
            // raise cell 0 by 1e5 Pa
            st.water_mass[0] *= 1.0 + 1e5 / e.k_w;
            st.pressure[0] = e.pressure(st.water_mass[0], 0.0, st.volume[0]);
            let (va, vb) = (st.volume[0], st.volume[1]);
            let g = st.network.channel_conductance[0] / fp.mu_w;
            let k = g * e.k_w * (1.0 / va + 1.0 / vb);
            let tau = 1.0 / k;
            let dp0 = st.pressure[0] - st.pressure[1];
            let n = 200;
            let dt = tau / n as f64;
            let (vx, vy) = (vec![0.0; 6], vec![0.0; 6]);
            let mut solver = StepScratch::default();
            let m0 = st.total_mass().0;
            for _ in 0..n {
                st.step(&mut solver, &vx, &vy, [0.0, 0.0], dt, &fp);
            }
            let ratio = (st.pressure[0] - st.pressure[1]) / dp0;
            let h = dt * interval as f64;
            let implicit = (1.0 / (1.0 + k * h)).powi((n / interval as usize) as i32);
            eprintln!("interval {interval}, tau {tau:.3e} s: ratio {ratio:.6} exp(-1) {:.6} implicit Euler {implicit:.6}", (-1.0f64).exp());
            assert!((ratio - implicit).abs() < 2e-3 * implicit, "{ratio} vs {implicit}");
            // implicit Euler's error grows with k h: 0.25 % at k h = 0.005, 2.5 % at 0.05
            assert!((ratio - (-1.0f64).exp()).abs() < 0.6 * k * h, "{ratio} vs exp(-1), k h = {}", k * h);
            assert!((st.total_mass().0 - m0).abs() < 1e-15 * m0);
        }
    }

    fn moving_run(model: PoreModel, solver_kind: LinearSolver, steps: usize, remesh_every: usize) -> (FluidState, (f64, f64)) {
        let mut p = hex_packing(4e-3, 4e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 11);
        let npar = np(&p, model);
        let fp = FluidParams { boundary: Boundary::Sealed, solver: solver_kind, ..Default::default() };
        let net = build_network(&p.packing(), &npar).unwrap();
        let mut st = FluidState::new(net, 0, 0.6, &fp);
        let m0 = st.total_mass();
        let mut rng = Rng(5);
        let n = p.x.len();
        let vx: Vec<f64> = (0..n).map(|_| 0.5 * (2.0 * rng.f64() - 1.0)).collect();
        let vy: Vec<f64> = (0..n).map(|_| 0.5 * (2.0 * rng.f64() - 1.0)).collect();
        let dt = 1e-8;
        let mut solver = StepScratch::default();
        for s in 0..steps {
            st.step(&mut solver, &vx, &vy, [0.0, 0.0], dt, &fp);
            for i in 0..n {
                p.x[i] += dt * vx[i];
                p.y[i] += dt * vy[i];
            }
            if remesh_every > 0 && (s + 1) % remesh_every == 0 {
                let net = build_network(&p.packing(), &npar).unwrap();
                st.remesh(net, &remesh::triangle_keys(&st.network), &p.x, &p.y, &p.r, [0.0, 0.0], 0, &fp);
            }
        }
        (st, m0)
    }

    #[test]
    fn the_cg_starts_from_the_last_two_increments_extrapolated() {
        // walls moving at constant speeds drive a smooth pressure history: from 2 x_n - x_(n-1)
        // the CG needs fewer iterations than from x_n alone (made here by setting the older
        // increment to the last one after every step, so that 2 x_n - x_n = x_n)
        let iterations = |last_only: bool| {
            let p = hex_packing(4e-3, 4e-3, 0.4e-3, 0.125e-3, 0.25e-3, 0.03e-3, 1.05, &[], 11);
            let fp = FluidParams { boundary: Boundary::Sealed, solver: LinearSolver::Cg { tol: 1e-10, max_iter: 1000 }, ..Default::default() };
            let mut st = FluidState::new(build_network(&p.packing(), &np(&p, PoreModel::Merged)).unwrap(), 0, 1.0, &fp);
            let mut rng = Rng(5);
            let n = p.x.len();
            let vx: Vec<f64> = (0..n).map(|_| 0.5 * (2.0 * rng.f64() - 1.0)).collect();
            let vy: Vec<f64> = (0..n).map(|_| 0.5 * (2.0 * rng.f64() - 1.0)).collect();
            let mut w = StepScratch::default();
            for _ in 0..200 {
                st.step(&mut w, &vx, &vy, [0.0, 0.0], 1e-8, &fp);
                if last_only {
                    st.dp_warm.iter_mut().for_each(|d| d[1] = d[0]);
                }
            }
            assert_eq!(st.exchanges, 200);
            st.solver_iterations as f64 / st.exchanges as f64
        };
        let (two, one) = (iterations(false), iterations(true));
        eprintln!("CG iterations a solve: {two:.3} from the extrapolation, {one:.3} from the last increment");
        assert!(two < 0.85 * one, "{two} vs {one}");
    }

    #[test]
    fn mass_conserved_over_steps_and_remeshes() {
        for model in [PoreModel::Merged, PoreModel::Triangle] {
            let (st, (w0, a0)) = moving_run(model, LinearSolver::Cholesky, 100, 1);
            let (w, a) = st.total_mass();
            eprintln!("{model:?}: water {:.3e} air {:.3e} after {} remeshes", (w - w0) / w0, (a - a0) / a0, st.remeshes);
            assert_eq!(st.remeshes, 100);
            assert!((w - w0).abs() < 1e-13 * w0 && (a - a0).abs() < 1e-13 * a0);
            assert!(st.pressure.iter().all(|p| p.is_finite() && *p > 0.0));
        }
    }

    #[test]
    fn flow_steps_bit_identical_across_threads() {
        for solver_kind in [LinearSolver::Cholesky, LinearSolver::Cg { tol: 1e-10, max_iter: 1000 }] {
            let run = |th: usize| {
                let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build().unwrap();
                pool.install(|| moving_run(PoreModel::Merged, solver_kind, 30, 10).0)
            };
            let a = rkyv::to_bytes::<rkyv::rancor::Error>(&run(1)).unwrap();
            let b = rkyv::to_bytes::<rkyv::rancor::Error>(&run(3)).unwrap();
            assert_eq!(a.as_slice(), b.as_slice());
        }
    }
}
