//! Permeability mode: steady incompressible single-phase flow through the network with a
//! pressure drop between two opposite faces (the other faces sealed), kappa = Q mu L / (A dp),
//! and the calibration of the residual aperture w0 to a target kappa.
//!
//! Inlet cells (open outline flag of the inlet face, not the outlet's) are held at p0 + dp,
//! outlet cells at p0; only cells connected to them through channels with g > 0 are unknowns
//! (isolated pores carry no flow). L and A come from the specimen bounding box:
//! flow along x: L = x_max - x_min, A = (y_max - y_min) t (and vice versa for y).

use super::mesh::{BOUNDARY_BOTTOM, BOUNDARY_LEFT, BOUNDARY_RIGHT, BOUNDARY_TOP, NONE};
use super::network::Network;
use super::pressure::{LinearSolver, SpdSolver};

/// Flow direction.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FlowAxis {
    /// From the left face (inlet) to the right face.
    X,
    /// From the bottom face (inlet) to the top face.
    Y,
}

/// Result of a permeability solve.
#[derive(Clone, Debug, Default)]
pub struct PermeabilityResult {
    /// Intrinsic permeability kappa (m^2).
    pub kappa: f64,
    /// Volumetric flow through the outlet (m^3/s).
    pub flow: f64,
    /// Flow into the network at the inlet (m^3/s); equals `flow` to solver precision.
    pub flow_in: f64,
    /// Applied pressure drop (Pa).
    pub pressure_drop: f64,
    /// Specimen length along the flow (m).
    pub length: f64,
    /// Cross-section A (m^2).
    pub area: f64,
    /// Cell pressures (Pa above p0; NaN for cells not connected to a face).
    pub pressure: Vec<f64>,
    /// Cells, channels, unknowns of the solve.
    pub cells: usize,
    pub channels: usize,
    pub unknowns: usize,
}

/// Solve the steady flow and return kappa. `mu` (Pa s) only scales Q; kappa is independent of
/// mu and dp.
pub fn permeability(net: &Network, axis: FlowAxis, dp: f64, mu: f64, solver: &mut SpdSolver, method: LinearSolver) -> Result<PermeabilityResult, String> {
    let nc = net.n_cells();
    let role = cell_roles(net, axis);
    if !role.contains(&INLET) || !role.contains(&OUTLET) {
        return Err("no inlet or no outlet cells on the chosen faces".into());
    }
    let (uid, nu) = unknowns(net, &role);
    let fixed = |c: usize| -> f64 { if role[c] == INLET { dp } else { 0.0 } };
    let mut diag = vec![0.0; nu];
    let mut b = vec![0.0; nu];
    let mut off = Vec::new();
    let mut offv = Vec::new();
    for (k, &[a, c]) in net.channel_cells.iter().enumerate() {
        let g = net.channel_conductance[k] / mu;
        if g <= 0.0 {
            continue;
        }
        let (a, c) = (a as usize, c as usize);
        match (uid[a] != NONE, uid[c] != NONE) {
            (true, true) => {
                diag[uid[a] as usize] += g;
                diag[uid[c] as usize] += g;
                off.push([uid[a], uid[c]]);
                offv.push(g);
            }
            (true, false) => {
                diag[uid[a] as usize] += g;
                b[uid[a] as usize] += g * fixed(c);
            }
            (false, true) => {
                diag[uid[c] as usize] += g;
                b[uid[c] as usize] += g * fixed(a);
            }
            _ => {}
        }
    }
    let mut x = vec![0.5 * dp; nu];
    solver.solve(nu, &off, &diag, &offv, &b, &mut x, method);
    let mut pressure = vec![f64::NAN; nc];
    for c in 0..nc {
        if uid[c] != NONE {
            pressure[c] = x[uid[c] as usize];
        } else if role[c] != UNKNOWN {
            pressure[c] = fixed(c);
        }
    }
    let (qout, qin) = boundary_flows(net, &role, &pressure, mu);
    let (lx, ly) = (net.bbox_xmax - net.bbox_xmin, net.bbox_ymax - net.bbox_ymin);
    let (length, width) = match axis {
        FlowAxis::X => (lx, ly),
        FlowAxis::Y => (ly, lx),
    };
    let area = width * net.thickness;
    Ok(PermeabilityResult {
        kappa: qout * mu * length / (area * dp),
        flow: qout,
        flow_in: qin,
        pressure_drop: dp,
        length,
        area,
        pressure,
        cells: nc,
        channels: net.n_channels(),
        unknowns: nu,
    })
}

/// Cell roles of the permeability problem.
const UNKNOWN: u8 = 0;
const INLET: u8 = 1;
const OUTLET: u8 = 2;

/// Role of each cell: inlet (on the inflow face only), outlet (on the outflow face only), or
/// unknown.
fn cell_roles(net: &Network, axis: FlowAxis) -> Vec<u8> {
    let (fin, fout) = match axis {
        FlowAxis::X => (BOUNDARY_LEFT, BOUNDARY_RIGHT),
        FlowAxis::Y => (BOUNDARY_BOTTOM, BOUNDARY_TOP),
    };
    net.cell_boundary
        .iter()
        .map(|&f| match (f & fin != 0, f & fout != 0) {
            (true, false) => INLET,
            (false, true) => OUTLET,
            _ => UNKNOWN,
        })
        .collect()
}

/// Unknown number of each cell that an open channel path joins to a fixed cell (NONE for the
/// fixed and the isolated cells), and their count.
fn unknowns(net: &Network, role: &[u8]) -> (Vec<u32>, usize) {
    let nc = net.n_cells();
    let open: Vec<[u32; 2]> = (0..net.n_channels()).filter(|&k| net.channel_conductance[k] > 0.0).map(|k| net.channel_cells[k]).collect();
    let (deg, adj, _) = crate::csr::symmetric(nc, &open);
    let mut reached = vec![false; nc];
    let mut stack: Vec<u32> = (0..nc as u32).filter(|&c| role[c as usize] != UNKNOWN).collect();
    for &c in &stack {
        reached[c as usize] = true;
    }
    while let Some(c) = stack.pop() {
        for &d in &adj[deg[c as usize] as usize..deg[c as usize + 1] as usize] {
            if !reached[d as usize] {
                reached[d as usize] = true;
                stack.push(d);
            }
        }
    }
    let mut uid = vec![NONE; nc];
    let mut nu = 0usize;
    for c in 0..nc {
        if role[c] == UNKNOWN && reached[c] {
            uid[c] = nu as u32;
            nu += 1;
        }
    }
    (uid, nu)
}

/// Volume flows (m^3/s) out through the outlet cells and in through the inlet cells, summed
/// in channel order.
fn boundary_flows(net: &Network, role: &[u8], pressure: &[f64], mu: f64) -> (f64, f64) {
    let (mut qout, mut qin) = (0.0, 0.0);
    for (k, &[a, c]) in net.channel_cells.iter().enumerate() {
        let g = net.channel_conductance[k] / mu;
        if g <= 0.0 {
            continue;
        }
        let (a, c) = (a as usize, c as usize);
        if pressure[a].is_nan() || pressure[c].is_nan() {
            continue;
        }
        let q = g * (pressure[a] - pressure[c]); // from a to c
        if role[c] == OUTLET && role[a] != OUTLET {
            qout += q;
        }
        if role[a] == OUTLET && role[c] != OUTLET {
            qout -= q;
        }
        if role[a] == INLET && role[c] != INLET {
            qin += q;
        }
        if role[c] == INLET && role[a] != INLET {
            qin -= q;
        }
    }
    (qout, qin)
}

/// Find the residual aperture w0 (m) whose network has permeability `target` (m^2): secant
/// iteration on (log w0, log kappa) started from the current w0, safeguarded by bisection once
/// the root is bracketed. Returns w0 and the final result; `net` is left with that w0.
pub fn calibrate_w0(net: &mut Network, target: f64, axis: FlowAxis, solver: &mut SpdSolver, method: LinearSolver) -> Result<(f64, PermeabilityResult), String> {
    let dp = 1e5;
    let mu = 1e-3;
    let eval = |net: &mut Network, lw: f64, solver: &mut SpdSolver| -> Result<(f64, PermeabilityResult), String> {
        net.set_residual_aperture(lw.exp());
        let r = permeability(net, axis, dp, mu, solver, method)?;
        if !(r.kappa > 0.0) {
            return Err("zero permeability: no connected path".into());
        }
        Ok((r.kappa.ln() - target.ln(), r))
    };
    let lt = target.ln();
    let mut x0 = net.residual_aperture.max(1e-9).ln();
    let (mut f0, _) = eval(net, x0, solver)?;
    // second point: assume kappa ~ w0^3
    let mut x1 = x0 - f0 / 3.0;
    let (mut f1, mut r1) = eval(net, x1, solver)?;
    let mut bracket: Option<(f64, f64, f64, f64)> = None;
    for _ in 0..60 {
        if f1.abs() < 1e-10 {
            return Ok((x1.exp(), r1));
        }
        if f0 * f1 < 0.0 {
            bracket = Some(if x0 < x1 { (x0, f0, x1, f1) } else { (x1, f1, x0, f0) });
        }
        let slope = (f1 - f0) / (x1 - x0);
        let mut x2 = if slope > 0.0 && slope.is_finite() { x1 - f1 / slope } else { x1 - f1 / 3.0 };
        if let Some((a, fa, b, fb)) = bracket {
            if !(x2 > a && x2 < b) {
                x2 = 0.5 * (a + b);
            }
            let _ = (fa, fb);
        }
        let (f2, r2) = eval(net, x2, solver)?;
        if let Some((a, fa, b, fb)) = bracket {
            bracket = Some(if fa * f2 <= 0.0 { (a, fa, x2, f2) } else { (x2, f2, b, fb) });
        }
        x0 = x1;
        f0 = f1;
        x1 = x2;
        f1 = f2;
        r1 = r2;
        let _ = lt;
    }
    if f1.abs() < 1e-6 {
        return Ok((x1.exp(), r1));
    }
    Err(format!("calibration did not converge: kappa {:.3e} for target {target:.3e} (the open pore space may exceed the target at any w0)", r1.kappa))
}

#[cfg(test)]
mod tests {
    use super::super::MeshParams;
    use super::super::network::{CHANNEL_S2S, NetworkParams, PoreModel, build_network};
    use super::super::testutil::*;
    use super::*;

    fn np(p: &TestPacking, model: PoreModel, w0: f64, open: u32) -> NetworkParams {
        let rmean = p.r.iter().sum::<f64>() / p.r.len() as f64;
        NetworkParams { mesh: MeshParams { alpha: rmean, plates: None, open_sides: open }, thickness: 2.0 * rmean, residual_aperture: w0, pore_model: model }
    }

    #[test]
    fn single_slits_pass_the_cubic_law() {
        // a 2 x 3 square lattice: two pores one above the other; flow along y from the bottom
        // reservoir through three slits in series (bottom contact, middle, top contact)
        let p = square_lattice(2, 3, 0.2e-3);
        for model in [PoreModel::Merged, PoreModel::Triangle] {
            let net = build_network(&p.packing(), &np(&p, model, 1.3e-6, BOUNDARY_BOTTOM | BOUNDARY_TOP)).unwrap();
            let s2s: Vec<usize> = (0..net.n_channels()).filter(|&k| net.channel_kind[k] == CHANNEL_S2S).collect();
            assert_eq!(s2s.len(), 3);
            let mut solver = SpdSolver::new();
            let (dp, mu) = (1e4, 1e-3);
            let r = permeability(&net, FlowAxis::Y, dp, mu, &mut solver, LinearSolver::Cholesky).unwrap();
            let (w, t, l) = (1.3e-6, net.thickness, 0.4e-3);
            let q = w * w * w * t * dp / (12.0 * mu * l) / 3.0;
            eprintln!("{model:?}: slit flow {:.6e} cubic law {:.6e}", r.flow, q);
            // the triangle model adds the free diagonal of each pore in series (about 2e6 times
            // the conductance of a slit)
            let tol = if model == PoreModel::Merged { 1e-12 } else { 1e-6 };
            assert!((r.flow - q).abs() < tol * q, "{} vs {}", r.flow, q);
        }
    }

    #[test]
    fn square_network_analytic_and_models_agree() {
        let (nx, ny, r) = (8, 6, 0.2e-3);
        let p = square_lattice(nx, ny, r);
        let w0 = 1.3e-6;
        let mut kap = Vec::new();
        for model in [PoreModel::Merged, PoreModel::Triangle] {
            let net = build_network(&p.packing(), &np(&p, model, w0, BOUNDARY_LEFT | BOUNDARY_RIGHT)).unwrap();
            let mut solver = SpdSolver::new();
            let (dp, mu) = (1e5, 1e-3);
            let res = permeability(&net, FlowAxis::X, dp, mu, &mut solver, LinearSolver::Cholesky).unwrap();
            // each of the ny - 1 rows of pores is a series of nx slits
            let d = 2.0 * r;
            let g = w0 * w0 * w0 * net.thickness / (12.0 * d) / mu;
            let q_net = (ny - 1) as f64 * g * dp / nx as f64;
            let k_an = (1.0 - 1.0 / ny as f64) * w0 * w0 * w0 / (12.0 * d);
            eprintln!("{model:?}: Q {:.6e} analytic {:.6e}; kappa {:.6e} analytic {:.6e}", res.flow, q_net, res.kappa, k_an);
            let tol = if model == PoreModel::Merged { 1e-10 } else { 1e-5 };
            assert!((res.flow - q_net).abs() < tol * q_net);
            assert!((res.kappa - k_an).abs() < tol * k_an);
            assert!((res.flow - res.flow_in).abs() < 1e-6 * res.flow);
            // independent of dp; CG agrees
            let res2 = permeability(&net, FlowAxis::X, 3.7e3, mu, &mut solver, LinearSolver::Cg { tol: 1e-12, max_iter: 100000 }).unwrap();
            assert!((res2.kappa - res.kappa).abs() < 1e-5 * res.kappa, "cg {} chol {}", res2.kappa, res.kappa);
            // w0^3 scaling
            let mut net2 = net.clone();
            net2.set_residual_aperture(2.0 * w0);
            let res3 = permeability(&net2, FlowAxis::X, dp, mu, &mut solver, LinearSolver::Cholesky).unwrap();
            let ratio = res3.kappa / res.kappa;
            assert!((ratio - 8.0).abs() < 8.0 * 4.0 * tol, "ratio {ratio}");
            kap.push(res.kappa);
        }
        assert!((kap[0] - kap[1]).abs() < 1e-5 * kap[0], "models differ: {kap:?}");
    }

    #[test]
    fn calibration_hits_target() {
        let p = square_lattice(6, 6, 0.2e-3);
        let mut net = build_network(&p.packing(), &np(&p, PoreModel::Merged, 1.3e-6, BOUNDARY_LEFT | BOUNDARY_RIGHT)).unwrap();
        let mut solver = SpdSolver::new();
        let (w0, r) = calibrate_w0(&mut net, 4e-16, FlowAxis::X, &mut solver, LinearSolver::Cholesky).unwrap();
        assert!((r.kappa - 4e-16).abs() < 1e-8 * 4e-16);
        // analytic: kappa = (1 - 1/ny) w^3 / (12 d)
        let w_an: f64 = (4e-16_f64 * 12.0 * 0.4e-3 / (1.0 - 1.0 / 6.0)).cbrt();
        assert!((w0 - w_an).abs() < 1e-9 * w_an, "{w0} vs {w_an}");
        assert_eq!(solver.symbolic_count, 1);
    }
}
