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
//! Two intact bonds side by side in the list (most pairs of it) are evaluated together in two
//! SSE2 lanes (`crate::lanes`), with the operations of the one-at-a-time kernel in its order:
//! the same bits (a test compares the two kernels).
//!
//! Determinism: each interaction writes only its own slots; broken bonds are reported per fixed
//! chunk in interaction order and appended serially.

use super::bodies::Body;
use crate::chunks;
use crate::lanes::{F2, Lanes};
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
    compute_with::<true>(bodies, fixed, c, tan_mu, dt, out)
}

/// [`compute`] with bond pairs in two lanes (`PAIRS`) or one interaction at a time: the same
/// bits (the tests compare them).
fn compute_with<const PAIRS: bool>(
    bodies: &[Body],
    fixed: &[PairConstants],
    c: &mut Interactions,
    tan_mu: f64,
    dt: f64,
    out: &mut Vec<PairForce>,
) -> Vec<Break> {
    let n = c.len();
    assert_eq!(fixed.len(), n, "the packed constants do not match the interaction list");
    out.resize(n, [0.0; 4]);
    let slots = (&mut c.kind[..], &mut c.shear_force[..], &mut c.d_ref[..], &mut out[..]);
    let breaks: Vec<Vec<Break>> = chunks::map(true, chunks::DEM, slots, |ch, slots| {
        let _span = crate::spans::chunk("contacts", ch);
        evaluate_chunk::<PAIRS>(bodies, fixed, ch * chunks::DEM, slots, tan_mu, dt)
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
/// Two intact bonds side by side (most pairs of the list) go through [`bond_pair`], their
/// arithmetic in two lanes; everything else, and a pair of bonds of which one breaks now, goes
/// interaction by interaction ([`one`]). The same bits either way (`PAIRS` = false is the
/// one-at-a-time kernel, for the test that says so: [`compute_with`]).
#[inline(always)]
fn evaluate_chunk<const PAIRS: bool>(bodies: &[Body], fixed: &[PairConstants], base: usize, slots: ChunkSlots<'_>, tan_mu: f64, dt: f64) -> Vec<Break> {
    let (kind, fs, dref, out) = slots;
    let m = kind.len();
    // chunk views, all of length m: lets the compiler drop the per-element bounds checks
    let fixed = &fixed[base..base + m];
    let (fs, dref, out) = (&mut fs[..m], &mut dref[..m], &mut out[..m]);
    let bond = Kind::Bond as u32;
    let mut any_broke = false;
    let mut l = 0;
    while l < m {
        // particle j of an interaction some places ahead: it sits about a row of the
        // specimen after i, where the sequential stream of the i's has not yet reached
        if let Some(ahead) = fixed.get(l + BODY_AHEAD) {
            chunks::prefetch(&bodies[ahead.j as usize]);
        }
        if PAIRS && l + 1 < m && kind[l] == bond && kind[l + 1] == bond {
            if let Some(ahead) = fixed.get(l + 1 + BODY_AHEAD) {
                chunks::prefetch(&bodies[ahead.j as usize]);
            }
            let k = l + 2;
            if !bond_pair(bodies, &fixed[l..k], &mut fs[l..k], &dref[l..k], &mut out[l..k], tan_mu, dt) {
                for h in l..k {
                    any_broke |= one(bodies, &fixed[h], &mut kind[h], &mut fs[h], &mut dref[h], &mut out[h], tan_mu, dt);
                }
            }
            l = k;
            continue;
        }
        any_broke |= one(bodies, &fixed[l], &mut kind[l], &mut fs[l], &mut dref[l], &mut out[l], tan_mu, dt);
        l += 1;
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

/// What the forces of a touching pair need of its particles' motion: the centre offset
/// (dx, dy) = x_j - x_i [m], the velocity difference (dvx, dvy) = v_j - v_i [m/s] and
/// w_i r_i + w_j r_j [m/s]; of one interaction (f64) or two (`F2`).
#[derive(Clone, Copy)]
struct Motion<L> {
    dx: L,
    dy: L,
    dvx: L,
    dvy: L,
    spin: L,
}

impl Motion<f64> {
    #[inline(always)]
    fn of(bi: &Body, bj: &Body) -> Self {
        Motion { dx: bj.x - bi.x, dy: bj.y - bi.y, dvx: bj.vx - bi.vx, dvy: bj.vy - bi.vy, spin: bi.omega * bi.r + bj.omega * bj.r }
    }
}

impl Motion<F2> {
    /// Of the pairs (i0, j0) in lane 0 and (i1, j1) in lane 1.
    #[inline(always)]
    fn of2(i0: &Body, j0: &Body, i1: &Body, j1: &Body) -> Self {
        let (a, b) = (Motion::of(i0, j0), Motion::of(i1, j1));
        Motion { dx: F2::new(a.dx, b.dx), dy: F2::new(a.dy, b.dy), dvx: F2::new(a.dvx, b.dvx), dvy: F2::new(a.dvy, b.dvy), spin: F2::new(a.spin, b.spin) }
    }
}

/// The unit normal n, the tangent t and the trial forces of a touching pair at distance d [m]
/// with reference `dref` [m], stiffnesses kn, ks [N/m] and last shear force `fs` [N]:
/// F_n = K_n (d_ref - d), F_s - K_s du_s (module header); for one interaction or two, the
/// same operations in the same order, so each lane has the bits of the one alone.
#[derive(Clone, Copy)]
struct Trial<L> {
    nx: L,
    ny: L,
    tx: L,
    ty: L,
    f_n: L,
    f_s: L,
}

#[inline(always)]
fn trial<L: Lanes>(m: Motion<L>, d: L, dref: L, kn: L, ks: L, fs: L, dt: L) -> Trial<L> {
    let inv = L::splat(1.0) / d;
    let (nx, ny) = (m.dx * inv, m.dy * inv);
    let (tx, ty) = (-ny, nx);
    let f_n = kn * (dref - d);
    let vt = m.dvx * tx + m.dvy * ty - m.spin;
    let f_s = fs - ks * (vt * dt);
    Trial { nx, ny, tx, ty, f_n, f_s }
}

impl<L: Lanes> Trial<L> {
    /// The pair record `[fx, fy, -F_s, F_n]` for the forces F_n, F_s after the law.
    #[inline(always)]
    fn record(&self, f_n: L, f_s: L) -> [L; 4] {
        [-f_n * self.nx - f_s * self.tx, -f_n * self.ny - f_s * self.ty, -f_s, f_n]
    }
}

/// One interaction of any kind, with constants `pc` and slots kind, shear force, reference
/// distance and pair force: the geometric transitions (`touching`), the forces and the law
/// (`bond_law`). A bond broken now is marked in its kind slot (`JUST_BROKE`) until the chunk's
/// end, and true returned: no call (the list's growth) in the loop, whose floats would then
/// live on the stack.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn one(bodies: &[Body], pc: &PairConstants, kind: &mut u32, fs: &mut f64, dref: &mut f64, out: &mut PairForce, tan_mu: f64, dt: f64) -> bool {
    let (bi, bj) = (&bodies[pc.i as usize], &bodies[pc.j as usize]);
    let m = Motion::of(bi, bj);
    let d2 = m.dx * m.dx + m.dy * m.dy;
    let Some(kd) = touching(kind, d2, bi.r + bj.r, dref, fs) else {
        *out = [0.0; 4];
        return false;
    };
    let t = trial(m, d2.sqrt(), *dref, pc.kn, pc.ks, *fs, dt);
    let (kd, f_n, f_s, mode) = bond_law(kd, t.f_n, t.f_s, pc.tensile_limit, pc.shear_limit, tan_mu);
    *kind = match mode {
        None => kd,
        Some(mode) => JUST_BROKE | mode as u32,
    };
    *fs = f_s;
    *out = t.record(f_n, f_s);
    mode.is_some()
}

/// Two intact bonds (constants `pc`, shear forces `fs`, references `dref`, pair forces `out`,
/// two of each) in two lanes (`crate::lanes`): [`one`]'s arithmetic for a bond, so each lane
/// has its bits. Returns false, having written nothing, when either bond breaks now (the
/// caller then takes both one at a time). A bond has no geometric transition, and one that
/// holds is neither clamped nor changes its kind.
#[inline(always)]
fn bond_pair(bodies: &[Body], pc: &[PairConstants], fs: &mut [f64], dref: &[f64], out: &mut [PairForce], tan_mu: f64, dt: f64) -> bool {
    let (p0, p1) = (&pc[0], &pc[1]);
    let m = Motion::of2(&bodies[p0.i as usize], &bodies[p0.j as usize], &bodies[p1.i as usize], &bodies[p1.j as usize]);
    let d = (m.dx * m.dx + m.dy * m.dy).sqrt();
    let t = trial(m, d, F2::load(dref), F2::new(p0.kn, p1.kn), F2::new(p0.ks, p1.ks), F2::load(fs), F2::splat(dt));
    let limits = (F2::new(p0.tensile_limit, p1.tensile_limit), F2::new(p0.shear_limit, p1.shear_limit));
    let (tension, shear) = break_tests(t.f_n, t.f_s, limits.0, limits.1, F2::splat(tan_mu));
    if tension.or(shear).any() {
        return false;
    }
    t.f_s.store(fs);
    let r = t.record(t.f_n, t.f_s);
    out[0] = r.map(F2::lo);
    out[1] = r.map(F2::hi);
    true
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

/// The break tests of an intact bond with trial forces F_n, F_s [N] and strengths T R^2,
/// C R^2 [N]: (tension, F_n < -T R^2; shear, |F_s| > C R^2 + F_n tan(mu)), for one bond or two
/// (a bond failing both breaks in tension).
#[inline(always)]
fn break_tests<L: Lanes>(f_n: L, f_s: L, tensile_limit: L, shear_limit: L, tan_mu: L) -> (L::Mask, L::Mask) {
    (f_n.lt(-tensile_limit), f_s.abs().gt(shear_limit + f_n * tan_mu))
}

/// The cohesive-frictional law on the trial forces F_n, F_s [N] of kind `kd`: an intact bond
/// breaks for good in tension (F_n < -T R^2) or shear (|F_s| > C R^2 + F_n tan(mu)); anything
/// not a bond carries no tension and |F_s| <= F_n tan(mu). Returns (kind, F_n, F_s, the mode
/// if the bond broke now).
#[inline(always)]
fn bond_law(kd: u32, f_n: f64, f_s: f64, tensile_limit: f64, shear_limit: f64, tan_mu: f64) -> (u32, f64, f64, Option<BreakMode>) {
    let (mut kd, mut f_n, mut f_s, mut mode) = (kd, f_n, f_s, None);
    if kd == Kind::Bond as u32 {
        let (tension, shear) = break_tests(f_n, f_s, tensile_limit, shear_limit, tan_mu);
        if tension {
            kd = Kind::Broken as u32;
            mode = Some(BreakMode::Tension);
        } else if shear {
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

    /// The kernel with two bonds at a time in two lanes gives every slot and every break the
    /// bits of the kernel one interaction at a time: over a jittered packing with all four
    /// kinds, bonds that hold side by side, and bonds that break in tension and in shear next
    /// to ones that hold (the pair then goes one at a time).
    #[test]
    fn bond_pairs_have_the_bits_of_one_at_a_time() {
        use rand::{RngExt, SeedableRng};
        let mut rng = rand_pcg::Pcg64::seed_from_u64(7);
        let mut u = move || rng.random::<f64>();
        let (side, r) = (40, 1e-3);
        let mut bodies = Vec::new();
        for q in 0..side * side {
            let (x, y) = ((q % side) as f64 * 2.0 * r, (q / side) as f64 * 2.0 * r);
            let jitter = |u: &mut dyn FnMut() -> f64| (u() - 0.5) * 0.02 * r;
            bodies.push(Body {
                x: x + jitter(&mut u),
                y: y + jitter(&mut u),
                vx: (u() - 0.5) * 0.1,
                vy: (u() - 0.5) * 0.1,
                omega: (u() - 0.5) * 50.0,
                r: r * (0.95 + 0.1 * u()),
                inv_m: 1.0,
                inv_i: 1.0,
            });
        }
        let mut c = Interactions::default();
        for q in 0..side * side {
            for n in [q + 1, q + side, q + side + 1] {
                if n >= side * side || (n == q + 1 && n % side == 0) {
                    continue;
                }
                let kind = match (u() * 10.0) as u32 {
                    0 => Kind::Candidate,
                    1 => Kind::Contact,
                    2 => Kind::Broken,
                    _ => Kind::Bond,
                };
                let (dx, dy) = (bodies[n].x - bodies[q].x, bodies[n].y - bodies[q].y);
                let d = (dx * dx + dy * dy).sqrt();
                // strengths from far below to far above the forces: some bonds break, in
                // either mode, most hold
                let limit = 10f64.powf(-1.0 + 6.0 * u());
                c.push(q as u32, n as u32, kind, BondClass::Mortar, d * (1.0 + (u() - 0.5) * 2e-3), 1e7 * (0.5 + u()), 4e6 * (0.5 + u()), limit, limit * u());
                let k = c.len() - 1;
                c.shear_force[k] = (u() - 0.5) * 20.0;
            }
        }
        let mut fixed = Vec::new();
        pack_constants(&c, &mut fixed);
        let (tan_mu, dt) = (0.5, 1e-6);
        let run = |paired: bool| {
            let (mut c, mut out) = (c.clone(), Vec::new());
            let breaks = if paired {
                compute(&bodies, &fixed, &mut c, tan_mu, dt, &mut out)
            } else {
                compute_with::<false>(&bodies, &fixed, &mut c, tan_mu, dt, &mut out)
            };
            (c, out, breaks)
        };
        let (c1, out1, b1) = run(true);
        let (c0, out0, b0) = run(false);
        assert_eq!(c1.kind, c0.kind);
        assert_eq!(b1, b0);
        let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&c1.shear_force), bits(&c0.shear_force));
        assert_eq!(bits(&c1.d_ref), bits(&c0.d_ref));
        assert_eq!(out1.iter().map(|o| o.map(f64::to_bits)).collect::<Vec<_>>(), out0.iter().map(|o| o.map(f64::to_bits)).collect::<Vec<_>>());
        // what the data exercise: bond pairs that hold, and breaks of both modes beside them
        let bond = Kind::Bond as u32;
        let held = (0..c.len() - 1).step_by(2).filter(|&k| c.kind[k] == bond && c.kind[k + 1] == bond && c1.kind[k] == bond && c1.kind[k + 1] == bond).count();
        let tension = b0.iter().filter(|b| b.mode == BreakMode::Tension).count();
        let shear = b0.len() - tension;
        assert!(held > 500 && tension > 20 && shear > 20, "held pairs {held}, tension breaks {tension}, shear breaks {shear}");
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
