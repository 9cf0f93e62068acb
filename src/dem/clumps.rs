//! Rigid clumps (unbreakable aggregates): member forces and torques are summed into the clump
//! (member order, serial per clump), the clump is damped and integrated like a particle, and
//! members are placed rigidly: x_m = X + R(theta) d_m, v_m = V + w x (x_m - X), theta_m = theta.
//!
//! Determinism: one clump per parallel item; member placement per particle; cos/sin from libm.

use super::bodies::Body;
use super::gather::ParticleForces;
use super::integrate::damped;
use crate::state::{Clumps, NO_CLUMP, Particles};
use rayon::prelude::*;

/// Builds one clump per aggregate id > 0 listed in `ids` (ascending) from its member particles
/// and marks the members. Mass and inertia are the members' (parallel-axis theorem).
pub fn build(p: &mut Particles, ids: &[u32]) -> Clumps {
    let mut c = Clumps::default();
    c.member_start.push(0);
    // members of each aggregate in particle order
    let mut by_id: std::collections::BTreeMap<u32, Vec<u32>> = ids.iter().map(|&a| (a, Vec::new())).collect();
    for q in 0..p.len() {
        if let Some(v) = by_id.get_mut(&p.aggregate[q]) {
            v.push(q as u32);
        }
    }
    for (_, members) in by_id {
        if members.is_empty() {
            continue;
        }
        let k = c.x.len() as u32;
        let mass: f64 = members.iter().map(|&q| p.mass[q as usize]).sum();
        let cx = members.iter().map(|&q| p.mass[q as usize] * p.x[q as usize]).sum::<f64>() / mass;
        let cy = members.iter().map(|&q| p.mass[q as usize] * p.y[q as usize]).sum::<f64>() / mass;
        let mut inertia = 0.0;
        for &q in &members {
            let q = q as usize;
            let (dx, dy) = (p.x[q] - cx, p.y[q] - cy);
            inertia += p.inertia[q] + p.mass[q] * (dx * dx + dy * dy);
            c.member_dx.push(dx);
            c.member_dy.push(dy);
            p.clump[q] = k;
            p.vx[q] = 0.0;
            p.vy[q] = 0.0;
            p.omega[q] = 0.0;
        }
        c.members.extend_from_slice(&members);
        c.member_start.push(c.members.len() as u32);
        c.x.push(cx);
        c.y.push(cy);
        c.theta.push(0.0);
        c.vx.push(0.0);
        c.vy.push(0.0);
        c.omega.push(0.0);
        c.mass.push(mass);
        c.inertia.push(inertia);
    }
    c
}

/// Scratch: per particle its slot in `Clumps::members`; per clump cos/sin of theta.
#[derive(Clone, Debug, Default)]
pub struct ClumpScratch {
    slot: Vec<u32>,
    rot: Vec<(f64, f64)>,
}

/// Advances all clumps one step and places their members; returns the members' largest
/// squared displacement since the last contact-list rebuild [m^2].
pub fn step(c: &mut Clumps, p: &mut Particles, bodies: &mut [Body], f: &ParticleForces, dt: f64, alpha: f64, s: &mut ClumpScratch) -> f64 {
    if c.is_empty() {
        return 0.0;
    }
    if s.slot.len() != p.len() {
        s.slot = crate::csr::positions(&c.members, p.len());
    }
    let (members, start, mdx, mdy) = (&c.members, &c.member_start, &c.member_dx, &c.member_dy);
    let (mass, inertia) = (&c.mass, &c.inertia);
    let (px, py) = (&p.x, &p.y);
    s.rot =
        c.x.par_iter_mut()
            .zip(c.y.par_iter_mut())
            .zip(c.theta.par_iter_mut())
            .zip(c.vx.par_iter_mut())
            .zip(c.vy.par_iter_mut())
            .zip(c.omega.par_iter_mut())
            .enumerate()
            .map(|(k, (((((x, y), th), vx), vy), w))| {
                let (mut fx, mut fy, mut t) = (0.0, 0.0, 0.0);
                for &q in &members[start[k] as usize..start[k + 1] as usize] {
                    let q = q as usize;
                    let (rx, ry) = (px[q] - *x, py[q] - *y);
                    fx += f.fx[q];
                    fy += f.fy[q];
                    t += f.torque[q] + rx * f.fy[q] - ry * f.fx[q];
                }
                let (inv_m, inv_i) = (1.0 / mass[k], 1.0 / inertia[k]);
                *vx = super::flush_tiny(*vx + dt * damped(fx, *vx, inv_m, dt, alpha) * inv_m);
                *vy = super::flush_tiny(*vy + dt * damped(fy, *vy, inv_m, dt, alpha) * inv_m);
                *w = super::flush_tiny(*w + dt * damped(t, *w, inv_i, dt, alpha) * inv_i);
                *x += dt * *vx;
                *y += dt * *vy;
                *th += dt * *w;
                (libm::cos(*th), libm::sin(*th))
            })
            .collect();
    let (cx, cy, cth, cvx, cvy, cw, rot, slot) = (&c.x, &c.y, &c.theta, &c.vx, &c.vy, &c.omega, &s.rot, &s.slot);
    let (clump, x_ref, y_ref) = (&p.clump, &p.x_ref, &p.y_ref);
    let disp: Vec<f64> =
        p.x.par_iter_mut()
            .zip(p.y.par_iter_mut())
            .zip(p.theta.par_iter_mut())
            .zip(p.vx.par_iter_mut())
            .zip(p.vy.par_iter_mut())
            .zip(p.omega.par_iter_mut())
            .zip(bodies.par_iter_mut())
            .enumerate()
            .map(|(q, ((((((x, y), th), vx), vy), w), b))| {
                let k = clump[q];
                if k == NO_CLUMP {
                    return 0.0;
                }
                let k = k as usize;
                let m = slot[q] as usize;
                let (co, si) = rot[k];
                let (rx, ry) = (co * mdx[m] - si * mdy[m], si * mdx[m] + co * mdy[m]);
                *x = cx[k] + rx;
                *y = cy[k] + ry;
                *th = cth[k];
                *vx = cvx[k] - cw[k] * ry;
                *vy = cvy[k] + cw[k] * rx;
                *w = cw[k];
                (b.x, b.y, b.vx, b.vy, b.omega) = (*x, *y, *vx, *vy, *w);
                let (dx, dy) = (*x - x_ref[q], *y - y_ref[q]);
                dx * dx + dy * dy
            })
            .collect();
    disp.into_iter().fold(0.0, f64::max)
}

/// Kinetic energy of the clumps [J] (serial sum in clump order).
pub fn kinetic_energy(c: &Clumps) -> f64 {
    let mut e = 0.0;
    for k in 0..c.len() {
        e += 0.5 * c.mass[k] * (c.vx[k] * c.vx[k] + c.vy[k] * c.vy[k]) + 0.5 * c.inertia[k] * c.omega[k] * c.omega[k];
    }
    e
}
