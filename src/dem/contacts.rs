//! The bond and contact force kernel (Nitka-Tejchman cohesive-frictional law, docs/model.md section 2).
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
//! Force on i: -F_n n - F_s t; on j the opposite. Torques: -F_s r_i on i, -F_s r_j on j (made
//! by the force gather from the stored -F_s).
//!
//! Determinism: each interaction writes only its own slots; broken bonds are reported per fixed
//! chunk in interaction order and appended serially.

use super::bodies::Body;
use crate::chunks;
use crate::state::{Interactions, Kind};

/// Per-interaction output of the kernel: force on i (x, y) [N], -F_s [N] (the torque on
/// either particle is this times its radius, -F_s r, in the same bits as the kernel would
/// make it), and F_n [N] (kept for outputs; 0 for a pair without force).
pub type PairForce = [f64; 4];

/// How a bond broke. Stored in the state as `mode as u32` (`broken_bonds.mode`), like
/// `BondClass as u32` for the class.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u32)]
pub enum BreakMode {
    /// F_n < -T R^2.
    Tension = 0,
    /// |F_s| > C R^2 + F_n tan(mu).
    Shear = 1,
}

/// A bond that broke in this step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Break {
    /// Interaction index.
    pub index: u32,
    pub mode: BreakMode,
}

/// The fixed part of one interaction, packed for the kernel's one sequential read (scratch,
/// not state: rebuilt from the interaction list whenever it changes, the same bits).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C)]
pub struct PairConstants {
    /// Particles (i < j).
    pub i: u32,
    pub j: u32,
    /// Normal and shear stiffness [N/m].
    pub kn: f64,
    pub ks: f64,
    /// Bond strengths T R^2 and C R^2 [N].
    pub tensile_limit: f64,
    pub shear_limit: f64,
}

/// Packs the interactions' fixed fields (particles, stiffnesses, bond strengths), with -0.0
/// made 0.0 (`x + 0.0`, every other value unchanged). The pack lives from one contact-list
/// rebuild to the next, across the canonicalisations of the state before every hash and
/// snapshot: packed canonical, it always holds what a run resumed from any snapshot would pack.
pub fn pack_constants(c: &Interactions, out: &mut Vec<PairConstants>) {
    out.clear();
    out.extend((0..c.len()).map(|k| PairConstants {
        i: c.i[k],
        j: c.j[k],
        kn: c.kn[k] + 0.0,
        ks: c.ks[k] + 0.0,
        tensile_limit: c.tensile_limit[k] + 0.0,
        shear_limit: c.shear_limit[k] + 0.0,
    }));
}

/// Evaluates every interaction, whose fixed fields are `fixed` ([`pack_constants`] of `c`);
/// writes `out[k]`, updates kinds, shear forces and references in place; returns the bonds
/// that broke, in interaction order.
pub fn compute(bodies: &[Body], fixed: &[PairConstants], c: &mut Interactions, tan_mu: f64, dt: f64, out: &mut Vec<PairForce>) -> Vec<Break> {
    let n = c.len();
    assert_eq!(fixed.len(), n, "the packed constants do not match the interaction list");
    out.resize(n, [0.0; 4]);
    let slots = (&mut c.kind[..], &mut c.shear_force[..], &mut c.d_ref[..], &mut out[..]);
    let breaks: Vec<Vec<Break>> = chunks::map(true, chunks::DEM, slots, |ch, slots| {
        let _span = crate::spans::chunk("contacts", ch);
        evaluate_chunk(bodies, fixed, ch * chunks::DEM, slots, tan_mu, dt)
    });
    chunks::concat(breaks)
}

/// The writable slots of one chunk: kind, shear force [N], reference distance [m] and pair
/// force of each of its interactions.
type ChunkSlots<'a> = (&'a mut [u32], &'a mut [f64], &'a mut [f64], &'a mut [PairForce]);

/// Interactions ahead of the current one whose particle j the kernel asks the cache for
/// (`chunks::prefetch`).
const BODY_AHEAD: usize = 32;

/// The kernel over one chunk of interactions starting at `base`; returns its breaks in order.
#[inline(always)]
fn evaluate_chunk(bodies: &[Body], fixed: &[PairConstants], base: usize, slots: ChunkSlots<'_>, tan_mu: f64, dt: f64) -> Vec<Break> {
    let (kind, fs, dref, out) = slots;
    let m = kind.len();
    // chunk views, all of length m: lets the compiler drop the per-element bounds checks
    let fixed = &fixed[base..base + m];
    let (fs, dref, out) = (&mut fs[..m], &mut dref[..m], &mut out[..m]);
    let mut any_broke = false;
    for l in 0..m {
        // particle j of an interaction some places ahead: it sits about a row of the
        // specimen after i, where the sequential stream of the i's has not yet reached
        if let Some(ahead) = fixed.get(l + BODY_AHEAD) {
            chunks::prefetch(&bodies[ahead.j as usize]);
        }
        let pc = &fixed[l];
        let (bi, bj) = (&bodies[pc.i as usize], &bodies[pc.j as usize]);
        let (ri, rj) = (bi.r, bj.r);
        let dx = bj.x - bi.x;
        let dy = bj.y - bi.y;
        let d2 = dx * dx + dy * dy;
        let Some(kd) = touching(&mut kind[l], d2, ri + rj, &mut dref[l], &mut fs[l]) else {
            out[l] = [0.0; 4];
            continue;
        };
        let d = d2.sqrt();
        let inv = 1.0 / d;
        let (nx, ny) = (dx * inv, dy * inv);
        let (tx, ty) = (-ny, nx);
        let f_n = pc.kn * (dref[l] - d);
        let vt = (bj.vx - bi.vx) * tx + (bj.vy - bi.vy) * ty - (bi.omega * ri + bj.omega * rj);
        let f_s = fs[l] - pc.ks * (vt * dt);
        let (kd, f_n, f_s, mode) = bond_law(kd, f_n, f_s, pc.tensile_limit, pc.shear_limit, tan_mu);
        // a bond broken now is marked in its kind slot until the chunk's end: no call (the
        // list's growth) in the loop, whose floats would then live on the stack
        kind[l] = match mode {
            None => kd,
            Some(mode) => JUST_BROKE | mode as u32,
        };
        any_broke |= mode.is_some();
        fs[l] = f_s;
        out[l] = [-f_n * nx - f_s * tx, -f_n * ny - f_s * ty, -f_s, f_n];
    }
    let mut broke = Vec::new();
    if any_broke {
        for (l, k) in kind.iter_mut().enumerate() {
            if *k & JUST_BROKE != 0 {
                let mode = if *k & !JUST_BROKE == BreakMode::Tension as u32 { BreakMode::Tension } else { BreakMode::Shear };
                broke.push(Break { index: (base + l) as u32, mode });
                *k = Kind::Broken as u32;
            }
        }
    }
    broke
}

/// Flag in a kind slot, inside one chunk's evaluation only: the bond broke in this step, in
/// the mode of the low bits (`BreakMode as u32`); the slot holds `Kind::Broken` once the chunk
/// is done.
const JUST_BROKE: u32 = 1 << 8;

/// The kind transitions that depend on geometry only, for centre distance^2 `d2` [m^2] and
/// touching distance `touch` = r_i + r_j [m]: a candidate that touches becomes a contact (fresh
/// reference and shear force); a contact, or a broken bond beyond its reference, whose particles
/// separated falls back to a candidate (written to `kind`). Returns the kind whose forces are
/// evaluated, or None when the pair carries no force this step.
#[inline(always)]
fn touching(kind: &mut u32, d2: f64, touch: f64, dref: &mut f64, fs: &mut f64) -> Option<u32> {
    let kd = *kind;
    if kd == Kind::Candidate as u32 {
        if d2 >= touch * touch {
            return None;
        }
        *dref = touch;
        *fs = 0.0;
        return Some(Kind::Contact as u32);
    }
    if kd != Kind::Bond as u32 {
        let apart = if kd == Kind::Broken as u32 { dref.max(touch) } else { touch };
        if d2 > apart * apart {
            *kind = Kind::Candidate as u32;
            *dref = touch;
            *fs = 0.0;
            return None;
        }
    }
    Some(kd)
}

/// The cohesive-frictional law on the trial forces F_n, F_s [N] of kind `kd`: an intact bond
/// breaks for good in tension (F_n < -T R^2) or shear (|F_s| > C R^2 + F_n tan(mu)); anything
/// not a bond carries no tension and |F_s| <= F_n tan(mu). Returns (kind, F_n, F_s, the mode
/// if the bond broke now).
#[inline(always)]
fn bond_law(kd: u32, f_n: f64, f_s: f64, tensile_limit: f64, shear_limit: f64, tan_mu: f64) -> (u32, f64, f64, Option<BreakMode>) {
    let (mut kd, mut f_n, mut f_s, mut mode) = (kd, f_n, f_s, None);
    if kd == Kind::Bond as u32 {
        if f_n < -tensile_limit {
            kd = Kind::Broken as u32;
            mode = Some(BreakMode::Tension);
        } else if f_s.abs() > shear_limit + f_n * tan_mu {
            kd = Kind::Broken as u32;
            mode = Some(BreakMode::Shear);
        }
    }
    if kd != Kind::Bond as u32 {
        // selects, not branches (a sliding contact's side is a coin toss); lim >= 0 (or NaN),
        // so the two clamps in sequence are the one either-or clamp of the law
        f_n = if f_n < 0.0 { 0.0 } else { f_n };
        let lim = f_n * tan_mu;
        f_s = if f_s > lim { lim } else { f_s };
        f_s = if f_s < -lim { -lim } else { f_s };
    }
    (kd, f_n, f_s, mode)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::state::BondClass;

    /// The frictional clamp by selects gives the bits of the law's either-or clamp, for every
    /// kind, over signs, zeros, limits and NaN.
    #[test]
    fn frictional_clamp_is_the_either_or_clamp() {
        let reference = |kd: u32, f_n: f64, f_s: f64, tan_mu: f64| {
            let (mut f_n, mut f_s) = (f_n, f_s);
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
            (f_n, f_s)
        };
        let same = |a: f64, b: f64| a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan());
        let vals = [0.0, -0.0, 1.0, -1.0, 0.3, -0.3, 2.5e3, -2.5e3, 1e-310, f64::INFINITY, f64::NAN];
        for kd in [Kind::Candidate, Kind::Bond, Kind::Broken, Kind::Contact] {
            for &f_n in &vals {
                for &f_s in &vals {
                    for tan_mu in [0.0, 0.32, f64::INFINITY] {
                        // limits far off: a bond neither breaks nor clamps
                        let (_, n, t, _) = bond_law(kd as u32, f_n, f_s, f64::INFINITY, f64::INFINITY, tan_mu);
                        let (rn, rt) = reference(kd as u32, f_n, f_s, tan_mu);
                        assert!(same(n, rn) && same(t, rt), "{kd:?} f_n {f_n:e} f_s {f_s:e} tan {tan_mu}: ({n:e}, {t:e}) vs ({rn:e}, {rt:e})");
                    }
                }
            }
        }
        // the clamp acts
        assert_eq!(bond_law(Kind::Contact as u32, 10.0, 7.0, 0.0, 0.0, 0.5).2, 5.0);
        assert_eq!(bond_law(Kind::Contact as u32, 10.0, -7.0, 0.0, 0.0, 0.5).2, -5.0);
        let (_, n, t, _) = bond_law(Kind::Broken as u32, -10.0, 7.0, 0.0, 0.0, 0.5);
        assert_eq!((n, t), (0.0, 0.0));
    }

    /// The pack holds the state's values with -0.0 made 0.0 and nothing else changed, so it
    /// matches the state after any canonicalisation.
    #[test]
    fn packed_constants_are_the_canonical_values() {
        let mut c = Interactions::default();
        c.push(0, 1, Kind::Bond, BondClass::Mortar, 1e-3, 2.5e7, 1.1e7, 3.0, 4.0);
        c.push(0, 2, Kind::Contact, BondClass::Mortar, 1e-3, -0.0, 5e-324, -0.0, f64::MIN_POSITIVE);
        let mut p = Vec::new();
        pack_constants(&c, &mut p);
        assert_eq!(p.len(), 2);
        assert_eq!((p[0].i, p[0].j, p[1].i, p[1].j), (0, 1, 0, 2));
        let bits = |q: &PairConstants| [q.kn, q.ks, q.tensile_limit, q.shear_limit].map(f64::to_bits);
        assert_eq!(bits(&p[0]), [2.5e7, 1.1e7, 3.0, 4.0].map(f64::to_bits));
        assert_eq!(bits(&p[1]), [0.0, 5e-324, 0.0, f64::MIN_POSITIVE].map(f64::to_bits));
    }
}
