//! Local non-viscous damping and leapfrog (central differences) for free particles.
//!
//! Damping per component (YADE NewtonIntegrator): F_w <- F_w (1 - alpha_d sign(F_w v_w)), i.e.
//! F_w - alpha_d |F_w| sign(v_w) (Cundall), with v_w = v(t - dt/2) + dt/2 F_w / m the mid-step
//! estimate. (An earlier wording of the model, `- alpha_d sign(F_w v_w) |F_w|`, amplifies
//! negative forces; docs/model.md section 2 and YADE have the form used here.) Then v(t + dt/2) = v(t - dt/2) + dt F/m
//! and x(t + dt) = x(t) + dt v(t + dt/2), and free velocity components below `TINY_VELOCITY`
//! are set to zero (`super::flush_tiny`). Prescribed components (`fixity`) keep their velocity.
//! The pass first gathers each particle's force (`super::gather`), fused here to save a pass
//! over memory. Clump members are skipped (`super::clumps` moves them, after this pass).
//!
//! Determinism: per-particle updates; kinetic energy and plate forces are summed per fixed
//! chunk and the chunks combined serially; the max displacement is an exact max.

use super::bodies::Body;
use super::gather::{ForceInputs, ParticleForces, PlateForces, contact_sum, plates_and_external};
use super::{flush_tiny, sign};
use crate::chunks;
use crate::state::particles::fix;
use crate::state::{NO_CLUMP, Particles};

/// Damped force component.
#[inline(always)]
pub fn damped(f: f64, v: f64, inv_m: f64, dt: f64, alpha: f64) -> f64 {
    let v_mid = v + 0.5 * dt * f * inv_m;
    f * (1.0 - alpha * sign(f * v_mid))
}

/// Totals of one integration pass.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct PassTotals {
    /// Kinetic energy of the free particles at the new half step [J].
    pub kinetic: f64,
    /// Largest squared displacement since the last contact-list rebuild [m^2].
    pub max_disp2: f64,
    /// Plate forces of this step [N].
    pub plates: PlateForces,
}

/// One pass over the particles: gathers each particle's force (kept in `f` for the clump
/// members, which the clumps stage moves, and for every particle when `keep_all`), then damps
/// and advances the free ones (state and kinematics pack alike); free velocity components
/// below `TINY_VELOCITY` become zero (`super::flush_tiny`). The pass reads the radius from the
/// pack (the same bits as `Particles::radius`).
#[allow(clippy::too_many_arguments)]
pub fn integrate(p: &mut Particles, bodies: &mut [Body], inp: &ForceInputs<'_>, f: &mut ParticleForces, keep_all: bool, dt: f64, alpha: f64) -> PassTotals {
    f.resize(p.len());
    let (mass, inertia, fixity, clump, phase) = (&p.mass, &p.inertia, &p.fixity, &p.clump, &p.phase);
    let (x_ref, y_ref) = (&p.x_ref, &p.y_ref);
    let slots = (
        &mut p.x[..],
        &mut p.y[..],
        &mut p.theta[..],
        &mut p.vx[..],
        &mut p.vy[..],
        &mut p.omega[..],
        &mut bodies[..],
        &mut f.fx[..],
        &mut f.fy[..],
        &mut f.torque[..],
    );
    let parts: Vec<PassTotals> = chunks::map(true, chunks::DEM, slots, |ch, (x, y, th, vx, vy, w, bd, ffx, ffy, ftq)| {
        let _span = crate::spans::chunk("integrate", ch);
        // the step's constants copied into the chunk's own locals: read through the
        // closure's references, they were loaded again for every particle (the compiler
        // cannot tell them apart from the arrays the loop stores to)
        let (inp, dt, alpha, keep_all) = (*inp, dt, alpha, keep_all);
        let base = ch * chunks::DEM;
        let m = x.len();
        // equal-length chunk views: no per-element bounds checks in the loop
        let (y, th, vx, vy, w, bd) = (&mut y[..m], &mut th[..m], &mut vx[..m], &mut vy[..m], &mut w[..m], &mut bd[..m]);
        let (ffx, ffy, ftq) = (&mut ffx[..m], &mut ffy[..m], &mut ftq[..m]);
        let (mass, inertia, fixity, clump) = (&mass[base..base + m], &inertia[base..base + m], &fixity[base..base + m], &clump[base..base + m]);
        let (phase, x_ref, y_ref) = (&phase[base..base + m], &x_ref[base..base + m], &y_ref[base..base + m]);
        // the chunk's adjacency offsets and the lists, cut once
        let (start, entries) = (&inp.adj.start[base..=base + m], &inp.adj.entries[..]);
        // the chunk's contact sums first, in a loop of their own (few live values; the
        // integration below then has no inner loop), kept on the stack (12 KiB, in L1)
        let mut sums = [[0.0; 3]; chunks::DEM];
        let sums = &mut sums[..m];
        for (l, s) in sums.iter_mut().enumerate() {
            *s = contact_sum(&entries[start[l] as usize..start[l + 1] as usize], bd[l].r, inp.pair);
        }
        let mut t = PassTotals::default();
        for l in 0..m {
            let q = base + l;
            let (force, pf) = plates_and_external(q, sums[l], y[l], bd[l].r, || phase[l], &inp);
            t.plates.top += pf.top;
            t.plates.bottom += pf.bottom;
            let member = clump[l] != NO_CLUMP;
            if keep_all || member {
                (ffx[l], ffy[l], ftq[l]) = (force[0], force[1], force[2]);
            }
            if member {
                continue;
            }
            let fixed = fixity[l];
            let b = &mut bd[l];
            let (inv_m, inv_i) = (b.inv_m, b.inv_i);
            // the new values in locals, stored once (the stores to the state's arrays and the
            // pack are not read back)
            let (mut ux, mut uy, mut uw) = (vx[l], vy[l], w[l]);
            if fixed & fix::X == 0 {
                ux = flush_tiny(ux + dt * damped(force[0], ux, inv_m, dt, alpha) * inv_m);
            }
            if fixed & fix::Y == 0 {
                uy = flush_tiny(uy + dt * damped(force[1], uy, inv_m, dt, alpha) * inv_m);
            }
            if fixed & fix::ROT == 0 {
                uw = flush_tiny(uw + dt * damped(force[2], uw, inv_i, dt, alpha) * inv_i);
            }
            let (px, py) = (x[l] + dt * ux, y[l] + dt * uy);
            (vx[l], vy[l], w[l], x[l], y[l]) = (ux, uy, uw, px, py);
            th[l] += dt * uw;
            (b.x, b.y, b.vx, b.vy, b.omega) = (px, py, ux, uy, uw);
            t.kinetic += 0.5 * mass[l] * (ux * ux + uy * uy) + 0.5 * inertia[l] * uw * uw;
            let (dx, dy) = (px - x_ref[l], py - y_ref[l]);
            t.max_disp2 = chunks::running_max(t.max_disp2, dx * dx + dy * dy);
        }
        t
    });
    let mut total = PassTotals::default();
    for t in parts {
        total.kinetic += t.kinetic;
        total.max_disp2 = total.max_disp2.max(t.max_disp2);
        total.plates.top += t.plates.top;
        total.plates.bottom += t.plates.bottom;
    }
    total
}
