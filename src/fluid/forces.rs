//! Particle coupling: fluid forces on particles (and plates) and cell volume rates, both from
//! the wall vectors a(owner, cell) of the network.
//!
//! Force on owner o: F_o = sum over its cells (p_c - p0) a(o, c): gauge pressure on the wetted
//! chords, pushing into the particle (a uniform pressure on a fully wetted particle gives zero:
//! its chords close). Volume rate: dV_c/dt = sum over owners a(o, c) . v_o (the same vectors, so
//! the fluid power sum (p - p0) dV/dt equals the power of the forces).
//! Deterministic: gathers through the owner CSR and the cell CSR, sums in stored order, one
//! output element per parallel task, no atomics.

use super::network::Network;
use crate::chunks;

/// Fluid forces (N).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct FluidForces {
    /// Per particle (N).
    pub fx: Vec<f64>,
    pub fy: Vec<f64>,
    /// On the bottom and top plates (N); zero without plates.
    pub plate_fx: [f64; 2],
    pub plate_fy: [f64; 2],
}

/// Forces on particles and plates from cell pressures `p` (Pa) relative to `p0` (Pa).
pub fn fluid_forces(net: &Network, p: &[f64], p0: f64) -> FluidForces {
    let mut f = FluidForces::default();
    fluid_forces_into(net, p, p0, &mut f);
    f
}

/// `fluid_forces` into `out`, reusing its vectors.
#[inline(never)]
pub fn fluid_forces_into(net: &Network, p: &[f64], p0: f64, out: &mut FluidForces) {
    let n = net.n_particles as usize;
    out.fx.resize(n, 0.0);
    out.fy.resize(n, 0.0);
    // one owner per slot, in fixed chunks (parallel on large networks)
    chunks::map(super::parallel(n), chunks::FLUID, (&mut out.fx[..], &mut out.fy[..]), |k, (fx, fy)| {
        let _span = crate::spans::chunk("fluid_forces", k);
        owner_forces(net, k * chunks::FLUID, fx.len(), p, p0, |q, f| (fx[q], fy[q]) = f);
    });
    let mut plates = [(0.0, 0.0); 2];
    owner_forces(net, n, 2, p, p0, |q, f| plates[q] = f);
    let [b, t] = plates;
    out.plate_fx = [b.0, t.0];
    out.plate_fy = [b.1, t.1];
}

/// Fluid force (N) on the owners `first..first + m` (particles, then the bottom and top
/// plates), each a sum over its walls of (p_c - p0) a(o, c) in `wall_owner` order, handed to
/// `each(q, (fx, fy))` for q = 0..m in turn; the owners' walls are consecutive, so the arrays
/// are sliced once for all of them.
#[inline]
fn owner_forces(net: &Network, first: usize, m: usize, p: &[f64], p0: f64, mut each: impl FnMut(usize, (f64, f64))) {
    let start = &net.wall_owner_start[first..first + m + 1];
    let (a0, a1) = (start[0] as usize, start[m] as usize);
    let (cell, ax, ay) = (&net.wall_cell[a0..a1], &net.wall_ax[a0..a1], &net.wall_ay[a0..a1]);
    for q in 0..m {
        let (a, b) = (start[q] as usize - a0, start[q + 1] as usize - a0);
        let (mut fx, mut fy) = (0.0, 0.0);
        for ((&c, &ax), &ay) in cell[a..b].iter().zip(&ax[a..b]).zip(&ay[a..b]) {
            let g = p[c as usize] - p0;
            fx += g * ax;
            fy += g * ay;
        }
        each(q, (fx, fy));
    }
}

/// Volume rates dV/dt (m^3/s) of all cells from particle velocities (m/s) and plate y
/// velocities (m/s).
pub fn volume_rates(net: &Network, vx: &[f64], vy: &[f64], plate_vy: [f64; 2]) -> Vec<f64> {
    let mut out = Vec::new();
    volume_rates_into(net, vx, vy, plate_vy, &mut out);
    out
}

/// `volume_rates` into `out`, reusing its allocation: per cell, sum over its walls (in
/// `cell_wall` order) of r . v_owner, one output per cell, so the sums run in the same order on
/// any thread count.
pub fn volume_rates_into(net: &Network, vx: &[f64], vy: &[f64], plate_vy: [f64; 2], out: &mut Vec<f64>) {
    out.resize(net.n_cells(), 0.0);
    chunks::map(super::parallel(net.n_cells()), chunks::FLUID, &mut out[..], |k, rates| {
        cell_rates(net, k * chunks::FLUID, rates.len(), vx, vy, plate_vy, |q, r| rates[q] = r);
    });
}

/// dV/dt (m^3/s) of the cells `first..first + m`, each a sum over its walls of r . v_owner in
/// `cell_wall` order, handed to `each(q, rate)` for q = 0..m in turn. One loop over the
/// cells' walls, which are consecutive in the cell-major wall arrays, with the network's
/// arrays sliced once (a function call per cell reloaded them and checked bounds per wall).
#[inline]
pub fn cell_rates(net: &Network, first: usize, m: usize, vx: &[f64], vy: &[f64], plate_vy: [f64; 2], mut each: impl FnMut(usize, f64)) {
    let n = net.n_particles as usize;
    let (vx, vy) = (&vx[..n], &vy[..n]);
    let start = &net.cell_wall_start[first..first + m + 1];
    let (a0, a1) = (start[0] as usize, start[m] as usize);
    let (owner, rx, ry) = (&net.cell_wall_owner[a0..a1], &net.wall_rx[a0..a1], &net.wall_ry[a0..a1]);
    for q in 0..m {
        let (a, b) = (start[q] as usize - a0, start[q + 1] as usize - a0);
        let mut s = 0.0;
        for ((&o, &rx), &ry) in owner[a..b].iter().zip(&rx[a..b]).zip(&ry[a..b]) {
            let o = o as usize;
            s += if o < n { rx * vx[o] + ry * vy[o] } else { ry * plate_vy[o - n] };
        }
        each(q, s);
    }
}

/// Force of one slit on its pair: (i, j, f), f on particle i [N] (x, y); j gets -f.
pub type SlitForce = (usize, usize, [f64; 2]);

/// Adds equal and opposite slit forces into fx, fy [N], slit by slit in channel order.
/// `force(k)` is channel k's force, None where it has none; each is computed alone, over
/// fixed chunks of channels in parallel (a meniscus' filling angle is a root search), and the
/// sums are made serially in channel order: the same bits on any thread count.
pub fn add_slit_forces(n_channels: usize, force: impl Fn(usize) -> Option<SlitForce> + Sync, fx: &mut [f64], fy: &mut [f64]) {
    let per_chunk: Vec<Vec<SlitForce>> = chunks::map(super::parallel(n_channels), chunks::FLUID, 0..n_channels, |q, ks| {
        let _span = crate::spans::chunk("fluid_slit_forces", q);
        ks.filter_map(&force).collect()
    });
    for &(i, j, f) in per_chunk.iter().flatten() {
        fx[i] += f[0];
        fy[i] += f[1];
        fx[j] -= f[0];
        fy[j] -= f[1];
    }
}

/// Largest slit force over the bond tensile strength T R^2 of its pair (R the smaller of the
/// radii `r` [m], `tensile` T [Pa]): how much a slit mechanism could matter against the bonds.
pub fn largest_slit_force_over_bond(n_channels: usize, force: impl Fn(usize) -> Option<SlitForce>, r: &[f64], tensile: f64) -> f64 {
    let mut m = 0.0f64;
    for k in 0..n_channels {
        if let Some((i, j, f)) = force(k) {
            let rmin = r[i].min(r[j]);
            m = m.max((f[0] * f[0] + f[1] * f[1]).sqrt() / (tensile * rmin * rmin));
        }
    }
    m
}

#[cfg(test)]
mod tests {
    use super::super::MeshParams;
    use super::super::network::{NetworkParams, PoreModel, build_network};
    use super::super::testutil::*;
    use super::*;

    /// Slit forces summed from the parallel chunks are the serial sums in channel order, on
    /// one thread or three, over more channels than the parallel threshold (some without a
    /// force, particles shared by many slits).
    #[test]
    fn slit_forces_sum_in_channel_order_on_any_thread_count() {
        let (n, np) = (3 * super::super::PAR_MIN + 17, 101);
        let force = |k: usize| -> Option<SlitForce> {
            (k % 7 != 3).then(|| (k % np, (k * 31 + 5) % np, [((k * 7919) % 1013) as f64 * 1e-3 - 0.5, 1.0 / (k + 1) as f64]))
        };
        let serial = || {
            let (mut fx, mut fy) = (vec![0.0; np], vec![0.0; np]);
            for k in 0..n {
                if let Some((i, j, f)) = force(k) {
                    fx[i] += f[0];
                    fy[i] += f[1];
                    fx[j] -= f[0];
                    fy[j] -= f[1];
                }
            }
            (fx, fy)
        };
        let want = serial();
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        for th in [1, 3] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build().unwrap();
            let (fx, fy) = pool.install(|| {
                let (mut fx, mut fy) = (vec![0.0; np], vec![0.0; np]);
                add_slit_forces(n, force, &mut fx, &mut fy);
                (fx, fy)
            });
            assert!(bits(&fx) == bits(&want.0) && bits(&fy) == bits(&want.1), "{th} threads");
        }
    }

    /// A central particle, a ring of 8 bonded particles around it (not touching it) and an
    /// outer ring of 16 bonded particles closing the specimen.
    fn rings() -> TestPacking {
        let mut p = TestPacking::default();
        p.x.push(0.0);
        p.y.push(0.0);
        p.r.push(0.2e-3);
        for (n, rad) in [(8usize, 0.7e-3), (16, 1.35e-3)] {
            for k in 0..n {
                let a = 2.0 * std::f64::consts::PI * k as f64 / n as f64;
                p.x.push(rad * a.cos());
                p.y.push(rad * a.sin());
                // touching neighbours on the ring: chord = 2 rad sin(pi/n)
                p.r.push(rad * (std::f64::consts::PI / n as f64).sin());
            }
        }
        p.find_contacts(1.0 + 1e-9);
        p
    }

    fn np(model: PoreModel) -> NetworkParams {
        NetworkParams { mesh: MeshParams { alpha: 0.3e-3, plates: None, open_sides: 0 }, thickness: 0.4e-3, residual_aperture: 1.3e-6, pore_model: model }
    }

    #[test]
    fn uniform_pressure_gives_zero_net_force() {
        let p = rings();
        for model in [PoreModel::Merged, PoreModel::Triangle] {
            let net = build_network(&p.packing(), &np(model)).unwrap();
            let pr = vec![1e5 + 1e6; net.n_cells()];
            let f = fluid_forces(&net, &pr, 1e5);
            // scale: 1 MPa on a particle's half perimeter
            let scale = 1e6 * 2.0 * 0.2e-3 * 0.4e-3;
            assert!(f.fx[0].abs() < 1e-12 * scale && f.fy[0].abs() < 1e-12 * scale, "central {:?}", (f.fx[0], f.fy[0]));
            // inner ring as a whole (bonded ring, wetted inside and outside)
            let (sx, sy): (f64, f64) = (1..9).fold((0.0, 0.0), |s, i| (s.0 + f.fx[i], s.1 + f.fy[i]));
            assert!(sx.abs() < 1e-12 * scale && sy.abs() < 1e-12 * scale, "ring {sx} {sy}");
            // the outer ring feels the pressure (pushed outwards) and the total is zero
            let (tx, ty): (f64, f64) = (0..p.x.len()).fold((0.0, 0.0), |s, i| (s.0 + f.fx[i], s.1 + f.fy[i]));
            assert!(tx.abs() < 1e-11 * scale && ty.abs() < 1e-11 * scale, "total {tx} {ty}");
            let radial: f64 = (9..25).map(|i| f.fx[i] * p.x[i] + f.fy[i] * p.y[i]).sum();
            assert!(radial > 0.0);
        }
    }

    #[test]
    fn pressure_force_on_one_particle_is_the_chord_force() {
        // three touching disks of radius r in a row along x and one pore cell above and below
        // them closed by a fourth and fifth disk: the pressure of the lower pore pushes the
        // middle disk up with the force (p - p0) t c, c = the chord of its wetted arc
        let r = 0.2e-3;
        let h = 3f64.sqrt() * r;
        let mut p = TestPacking::default();
        for (x, y) in [(-r, 0.0), (r, 0.0), (0.0, h), (0.0, -h)] {
            p.x.push(x);
            p.y.push(y);
            p.r.push(r);
        }
        p.find_contacts(1.0 + 1e-9);
        let net = build_network(&p.packing(), &np(PoreModel::Merged)).unwrap();
        // two triangular pores (upper, lower) between the two middle disks and the top / bottom disk
        assert_eq!(net.n_cells(), 2);
        let lower = if net.cell_centroid_y[0] < net.cell_centroid_y[1] { 0 } else { 1 };
        let mut pr = vec![1e5; 2];
        pr[lower] = 1e5 + 1e6;
        let f = fluid_forces(&net, &pr, 1e5);
        // the bottom disk (index 3) has a 60-degree arc in the lower pore: chord r; pushed down
        let expect = 1e6 * net.thickness * r;
        assert!((f.fy[3] + expect).abs() < 1e-12 * expect && f.fx[3].abs() < 1e-12 * expect, "{} {}", f.fx[3], f.fy[3]);
        // the two middle disks are pushed apart and up, each by (p - p0) t r along the normal
        // of its chord (the arc spans 60 degrees centred 30 degrees below the x axis)
        let (c, s) = (0.5 * 3f64.sqrt(), 0.5);
        assert!((f.fx[0] + expect * c).abs() < 1e-12 * expect && (f.fy[0] - expect * s).abs() < 1e-12 * expect, "{} {}", f.fx[0], f.fy[0]);
        assert!((f.fx[1] - expect * c).abs() < 1e-12 * expect && (f.fy[1] - expect * s).abs() < 1e-12 * expect, "{} {}", f.fx[1], f.fy[1]);
        // the upper disk and the upper pore take no part
        assert!(f.fx[2] == 0.0 && f.fy[2] == 0.0);
    }

    #[test]
    fn rigid_motion_keeps_closed_cells() {
        let p = rings();
        let net = build_network(&p.packing(), &np(PoreModel::Merged)).unwrap();
        let n = p.x.len();
        // rigid translation: closed (interior) cells do not change volume
        let r = volume_rates(&net, &vec![1.0; n], &vec![0.5; n], [0.0, 0.0]);
        for c in 0..net.n_cells() {
            if net.cell_boundary[c] == 0 {
                assert!(r[c].abs() < 1e-12 * 2.5e-6, "cell {c} rate {}", r[c]);
            }
        }
        // the central particle moving: the pore around it keeps its volume
        let mut vx = vec![0.0; n];
        vx[0] = 1.0;
        let r = volume_rates(&net, &vx, &vec![0.0; n], [0.0, 0.0]);
        let total: f64 = r.iter().sum();
        assert!(total.abs() < 1e-12 * 1e-3 * 0.4e-3, "total rate {total}");
    }
}
