//! The bond and contact force kernel (Nitka-Tejchman cohesive-frictional law, SPEC.md section 2).
//!
//! Per interaction, with n the unit normal from i to j and t = (-n_y, n_x):
//! - U = d_ref - d, F_n = K_n U (positive in compression);
//! - F_s <- F_s - K_s du_s, du_s = [(v_j - v_i) . t - (w_i r_i + w_j r_j)] dt, the tangential
//!   displacement of the contact point (F_s is the force on j along t);
//! - an intact bond breaks for good when F_n < -T R^2 (tension) or |F_s| > C R^2 + F_n tan(mu)
//!   (shear); a broken bond or a later contact carries no tension and |F_s| <= F_n tan(mu);
//! - a frictional contact disappears when the particles separate (d > r_i + r_j, or d > d_ref
//!   for a broken bond whose reference was a gap); a candidate that touches becomes a contact.
//!
//! Force on i: -F_n n - F_s t; on j the opposite. Torques: -F_s r_i on i, -F_s r_j on j.
//!
//! Pass structure: fixed blocks of particles (`super::gather::BLOCK`); each block evaluates the
//! interactions whose i it holds and scatters the pair forces straight into the accumulators of
//! i and j (no per-interaction force array, no separate gather pass); a j in another block gets
//! a halo slot, added by the integration pass (`super::gather` gives the exact summation order).
//!
//! Determinism: each block writes only its own interactions, accumulators and halo slots, in a
//! fixed serial order; blocks are a constant of the code, so the thread count changes nothing.
//! Broken bonds are reported per block in interaction order and appended serially.

use super::bodies::Body;
use super::gather::{ForceLayout, HaloEntry, ParticleForces, BLOCK};
use crate::state::{Interactions, Kind};
use rayon::prelude::*;

/// A bond that broke in this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Break {
    /// Interaction index.
    pub index: u32,
    /// 0 tension, 1 shear.
    pub mode: u32,
}

/// Normal force of one interaction (kept for outputs), [N].
pub type NormalForce = f64;

/// What the kernel writes for one block: its interactions' mutable fields, its particles'
/// accumulators and its halo slots.
struct BlockMut<'a> {
    block: usize,
    kind: &'a mut [u32],
    shear: &'a mut [f64],
    d_ref: &'a mut [f64],
    normal: &'a mut [f64],
    fx: &'a mut [f64],
    fy: &'a mut [f64],
    torque: &'a mut [f64],
    halo: &'a mut [HaloEntry],
}

/// Read-only inputs of the kernel.
struct KernelIn<'a> {
    bodies: &'a [Body],
    i_start: &'a [u32],
    j: &'a [u32],
    kn: &'a [f64],
    ks: &'a [f64],
    tensile: &'a [f64],
    shear_limit: &'a [f64],
    tan_mu: f64,
    dt: f64,
}

/// Evaluates every interaction; accumulates the forces into `acc` (own-block contributions,
/// see `super::gather`) and `halo`, writes `normal[k]`, updates kinds, shear forces and
/// references in place; returns the bonds that broke, in interaction order.
#[allow(clippy::too_many_arguments)]
pub fn compute(
    bodies: &[Body],
    c: &mut Interactions,
    layout: &ForceLayout,
    tan_mu: f64,
    dt: f64,
    acc: &mut ParticleForces,
    halo: &mut Vec<HaloEntry>,
    normal: &mut Vec<NormalForce>,
) -> Vec<Break> {
    let n = layout.n;
    debug_assert_eq!(layout.i_start[n] as usize, c.len());
    acc.resize(n);
    normal.resize(c.len(), 0.0);
    halo.resize(layout.halo_len(), [0.0; 3]);
    let inp = KernelIn {
        bodies,
        i_start: &layout.i_start,
        j: &c.j,
        kn: &c.kn,
        ks: &c.ks,
        tensile: &c.tensile_limit,
        shear_limit: &c.shear_limit,
        tan_mu,
        dt,
    };
    let blocks = split_blocks(n, layout, &mut c.kind, &mut c.shear_force, &mut c.d_ref, normal, acc, halo);
    let breaks: Vec<Vec<Break>> = blocks.into_par_iter().map(|b| kernel_block(b, &inp)).collect();
    let mut all = Vec::new();
    for b in breaks {
        all.extend(b);
    }
    all
}

/// Cuts the mutable arrays at the block borders.
#[allow(clippy::too_many_arguments)]
fn split_blocks<'a>(
    n: usize,
    layout: &ForceLayout,
    mut kind: &'a mut [u32],
    mut shear: &'a mut [f64],
    mut d_ref: &'a mut [f64],
    mut normal: &'a mut [f64],
    acc: &'a mut ParticleForces,
    mut halo: &'a mut [HaloEntry],
) -> Vec<BlockMut<'a>> {
    let (mut fx, mut fy, mut torque) = (&mut acc.fx[..], &mut acc.fy[..], &mut acc.torque[..]);
    let nb = n.div_ceil(BLOCK);
    let mut out = Vec::with_capacity(nb);
    for b in 0..nb {
        let (p0, p1) = (b * BLOCK, ((b + 1) * BLOCK).min(n));
        let m = (layout.i_start[p1] - layout.i_start[p0]) as usize;
        let h = (layout.halo_base[b + 1] - layout.halo_base[b]) as usize;
        let (k_, k_rest) = std::mem::take(&mut kind).split_at_mut(m);
        let (s_, s_rest) = std::mem::take(&mut shear).split_at_mut(m);
        let (d_, d_rest) = std::mem::take(&mut d_ref).split_at_mut(m);
        let (n_, n_rest) = std::mem::take(&mut normal).split_at_mut(m);
        let (x_, x_rest) = std::mem::take(&mut fx).split_at_mut(p1 - p0);
        let (y_, y_rest) = std::mem::take(&mut fy).split_at_mut(p1 - p0);
        let (t_, t_rest) = std::mem::take(&mut torque).split_at_mut(p1 - p0);
        let (h_, h_rest) = std::mem::take(&mut halo).split_at_mut(h);
        (kind, shear, d_ref, normal, fx, fy, torque, halo) = (k_rest, s_rest, d_rest, n_rest, x_rest, y_rest, t_rest, h_rest);
        out.push(BlockMut { block: b, kind: k_, shear: s_, d_ref: d_, normal: n_, fx: x_, fy: y_, torque: t_, halo: h_ });
    }
    out
}

/// The kernel over one block: per particle i of the block, its interactions (i, j) in order;
/// i's sums stay in registers over its run and start from what earlier interactions of the
/// block gave it as j.
#[inline(never)]
fn kernel_block(b: BlockMut<'_>, inp: &KernelIn<'_>) -> Vec<Break> {
    let _span = crate::spans::chunk("contacts", b.block);
    let BlockMut { block, kind, shear, d_ref, normal, fx, fy, torque, halo } = b;
    let p0 = block * BLOCK;
    let p1 = p0 + fx.len();
    let k0 = inp.i_start[p0] as usize;
    let (bodies, tan_mu, dt) = (inp.bodies, inp.tan_mu, inp.dt);
    fx.fill(0.0);
    fy.fill(0.0);
    torque.fill(0.0);
    let mut h = 0usize;
    let mut broke = Vec::new();
    for q in p0..p1 {
        let (ka, kb) = (inp.i_start[q] as usize, inp.i_start[q + 1] as usize);
        if ka == kb {
            continue;
        }
        let bi = &bodies[q];
        let li = q - p0;
        let (mut sx, mut sy, mut st) = (fx[li], fy[li], torque[li]);
        // run views of equal length: no per-element bounds checks on the interaction arrays
        let (la, lb) = (ka - k0, kb - k0);
        let (js, kn, ks) = (&inp.j[ka..kb], &inp.kn[ka..kb], &inp.ks[ka..kb]);
        let (tensile, shear_limit) = (&inp.tensile[ka..kb], &inp.shear_limit[ka..kb]);
        let (kind, shear, d_ref, normal) = (&mut kind[la..lb], &mut shear[la..lb], &mut d_ref[la..lb], &mut normal[la..lb]);
        for l in 0..kb - ka {
            let k = ka + l;
            let j = js[l] as usize;
            let bj = &bodies[j];
            let (ri, rj) = (bi.r, bj.r);
            let dx = bj.x - bi.x;
            let dy = bj.y - bi.y;
            let d2 = dx * dx + dy * dy;
            let touch = ri + rj;
            let mut kd = kind[l];
            // kind transitions that depend on geometry only
            let mut force = true;
            if kd == Kind::Candidate as u32 {
                if d2 >= touch * touch {
                    force = false;
                } else {
                    kd = Kind::Contact as u32;
                    d_ref[l] = touch;
                    shear[l] = 0.0;
                }
            } else if kd != Kind::Bond as u32 {
                let apart = if kd == Kind::Broken as u32 { d_ref[l].max(touch) } else { touch };
                if d2 > apart * apart {
                    kind[l] = Kind::Candidate as u32;
                    d_ref[l] = touch;
                    shear[l] = 0.0;
                    force = false;
                }
            }
            if !force {
                normal[l] = 0.0;
                if j >= p1 {
                    halo[h] = [0.0; 3];
                    h += 1;
                }
                continue;
            }
            let d = d2.sqrt();
            let inv = 1.0 / d;
            let (nx, ny) = (dx * inv, dy * inv);
            let (tx, ty) = (-ny, nx);
            let mut f_n = kn[l] * (d_ref[l] - d);
            let vt = (bj.vx - bi.vx) * tx + (bj.vy - bi.vy) * ty - (bi.omega * ri + bj.omega * rj);
            let mut f_s = shear[l] - ks[l] * (vt * dt);
            if kd == Kind::Bond as u32 {
                if f_n < -tensile[l] {
                    kd = Kind::Broken as u32;
                    broke.push(Break { index: k as u32, mode: 0 });
                } else if f_s.abs() > shear_limit[l] + f_n * tan_mu {
                    kd = Kind::Broken as u32;
                    broke.push(Break { index: k as u32, mode: 1 });
                }
            }
            if kd != Kind::Bond as u32 {
                if f_n < 0.0 {
                    f_n = 0.0;
                }
                let lim = f_n * tan_mu;
                if f_s > lim {
                    f_s = lim;
                } else if f_s < -lim {
                    f_s = -lim;
                }
            }
            kind[l] = kd;
            shear[l] = f_s;
            normal[l] = f_n;
            // force on i; j gets minus it; torques -F_s r on both
            let (cx, cy) = (-f_n * nx - f_s * tx, -f_n * ny - f_s * ty);
            let (ti, tj) = (-f_s * ri, -f_s * rj);
            sx += cx;
            sy += cy;
            st += ti;
            if j < p1 {
                let lj = j - p0;
                fx[lj] -= cx;
                fy[lj] -= cy;
                torque[lj] += tj;
            } else {
                halo[h] = [cx, cy, tj];
                h += 1;
            }
        }
        (fx[li], fy[li], torque[li]) = (sx, sy, st);
    }
    debug_assert_eq!(h, halo.len());
    broke
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::dem::gather::{particle_force, ForceInputs};
    use crate::state::BondClass;

    /// Bodies on a line, 1.9 r apart, with velocities and spins that vary per particle.
    fn line(n: usize, r: f64) -> Vec<Body> {
        (0..n)
            .map(|q| {
                let f = q as f64;
                Body { x: 1.9 * r * f, y: 1e-3 * r * (f * 0.7).sin(), vx: 1e-3 * (f * 1.3).cos(), vy: 2e-3 * (f * 0.4).sin(), omega: 0.1 * (f * 0.9).cos(), r, inv_m: 1.0, inv_i: 1.0 }
            })
            .collect()
    }

    /// Force on every particle after the kernel and the gather (plates and fluid off).
    fn totals(bodies: &[Body], c: &mut Interactions) -> Vec<[f64; 3]> {
        let layout = ForceLayout::new(bodies.len(), c);
        let (mut acc, mut halo, mut normal) = (ParticleForces::default(), Vec::new(), Vec::new());
        compute(bodies, c, &layout, 0.5, 1e-6, &mut acc, &mut halo, &mut normal);
        let inp = ForceInputs { layout: &layout, halo: &halo, plates: None, plate_young: [0.0; 2], external: None };
        (0..bodies.len()).map(|q| particle_force(q, [acc.fx[q], acc.fy[q], acc.torque[q]], bodies[q].y, bodies[q].r, 0, &inp).0).collect()
    }

    /// The one-pass scatter with halo slots gives every particle the sum of its pair forces
    /// (each pair evaluated alone), across block borders and for the last, partial block;
    /// non-touching candidates give nothing; i and j get opposite forces (momentum conserved).
    #[test]
    fn scattered_forces_equal_the_sum_of_pair_forces() {
        let (n, r) = (2 * BLOCK + 37, 1e-3);
        let bodies = line(n, r);
        let mut c = Interactions::default();
        for q in 0..n as u32 {
            // neighbours overlap (contact or bond), next-but-one are candidates (apart),
            // and some bonds reach into the next block
            for (j, kind) in [(q + 1, if q % 3 == 0 { Kind::Bond } else { Kind::Contact }), (q + 2, Kind::Candidate), (q + BLOCK as u32 - 5, Kind::Bond)] {
                if (j as usize) < n && (kind != Kind::Bond || j == q + 1 || q % 7 == 0) {
                    c.push(q, j, kind, BondClass::Mortar, 2.0 * r, 1e8, 4e7, 1e9, 1e9);
                }
            }
        }
        let got = totals(&bodies, &mut c.clone());
        let mut want = vec![[0.0f64; 3]; n];
        for k in 0..c.len() {
            let mut one = Interactions::default();
            let (i, j) = (c.i[k], c.j[k]);
            one.push(i, j, Kind::from_u32(c.kind[k]), BondClass::Mortar, c.d_ref[k], c.kn[k], c.ks[k], c.tensile_limit[k], c.shear_limit[k]);
            let f = totals(&bodies, &mut one);
            for q in [i as usize, j as usize] {
                for a in 0..3 {
                    want[q][a] += f[q][a];
                }
            }
        }
        let scale = want.iter().flat_map(|w| w.iter()).fold(0.0f64, |m, v| m.max(v.abs()));
        assert!(scale > 0.0);
        for q in 0..n {
            for a in 0..3 {
                assert!((got[q][a] - want[q][a]).abs() <= 1e-12 * scale, "particle {q} component {a}: {} vs {}", got[q][a], want[q][a]);
            }
        }
        let (sx, sy) = got.iter().fold((0.0, 0.0), |s, f| (s.0 + f[0], s.1 + f[1]));
        assert!(sx.abs() < 1e-9 * scale && sy.abs() < 1e-9 * scale, "net force {sx:e}, {sy:e}");
    }
}
