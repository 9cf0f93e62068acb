//! Capillary bridge (meniscus) force between the two particles of a contact slit whose pore
//! holds both water and gas (issue 13, hypothesis 3; scene keys `fluid.capillary`,
//! `fluid.surface_tension`).
//!
//! # Geometry
//! As for `lubrication`, the fluid domain is a slab of depth t (`Network::thickness`), so the
//! particles of a slit are parallel cylinders of radii a, b and length t, their surfaces h apart
//! on the line of centres (centre distance d = a + b + h). Gravity does not shape the meniscus
//! (Bond number rho g a^2 / gamma = 2e-3 for a = 0.125 mm), so the Laplace-Young equation
//! says the water is at the uniform suction dp = gamma / r below the gas, r the meniscus'
//! radius of curvature; the meniscus is flat along the cylinders (their axes are parallel) and
//! in the plane a circular arc of radius r. This is the cross-section of the menisci between
//! parallel cylinders of Princen (J. Colloid Interface Sci. 30, 69, 1969, capillary rise
//! between two cylinders) and the zero-gravity limit of the 2D liquid bridges between
//! horizontal cylinders of Cooray, Huppert and Neufeld (Proc. R. Soc. A, 2017,
//! doi:10.1098/rspa.2016.0233). Water wets the particles completely (contact angle 0, the
//! default of the issue; cement hydrates and quartz are nearly fully wetted), so the arc is
//! tangent to both cylinders: with O1 = (0, 0), O2 = (d, 0) and the filling angle beta (the
//! angle at O1 between the line of centres and the contact point P1 = a (cos beta, sin beta)),
//! the arc's centre C lies on O1 P1 at |C - O1| = a + r and |C - O2| = b + r, so
//!   r = (d^2 + a^2 - b^2 - 2 d a cos beta) / (2 (d cos beta - a + b)),
//!   C = (a + r) (cos beta, sin beta), beta_2 = atan2(C_y, d - C_x) (filling angle on O2).
//! At beta = 0, r = h / 2 (the meniscus spans the gap as a half circle).
//!
//! # Force
//! The force on a solid is the tension gamma of the free surface along its contact line plus
//! the suction over the wetted surface (the "boundary method" of Orr, Scriven and Rivas,
//! "Pendular rings between solids: meniscus properties and capillary force", J. Fluid Mech. 67,
//! 723, 1975, there for axisymmetric rings). For one meniscus (one side of the line of
//! centres) the contact line of length t at P1 pulls along the surface tangent (sin beta,
//! -cos beta), and the suction gamma / r on the wetted arc 0..beta of cylinder 1 gives
//! (gamma / r) t a (sin beta, 1 - cos beta); along the line of centres
//!   F = gamma t sin beta (1 + a / r)        (attractive),
//! and the same, gamma t sin beta_2 (1 + b / r), on cylinder 2 (equilibrium of the arc). A
//! slit has a meniscus on each side of the line of centres (one in each of its two cells);
//! the two add. Small-gap limit: with the half-width x = a sin beta, the local gap
//! h(x) = h + x^2 / (2 R*), R* = a b / (a + b), and r = h(x) / 2, both sides give
//! F = 4 gamma t x / h(x) + 2 gamma t x / a: docs/results.md's estimate, whose first term is
//! largest at x^2 = 2 R* h (2 gamma t sqrt(2 R* / h)); test `small_gap_limit_is_the_estimate`.
//!
//! # Water of a meniscus, pendular limit and rupture
//! The water cross-section of one meniscus (triangle O1 O2 C less the sectors of the two
//! cylinders and of the meniscus circle) is
//!   A(beta) = (d C_y - a^2 beta - b^2 beta_2 - r^2 (pi - beta - beta_2)) / 2.
//! A side of a slit holds a meniscus when its cell (not a reservoir) holds gas (air, or the
//! vapour of a cavitated cell) and its water fraction s_w lies strictly inside
//! (`saturation_min`, `saturation_max`), default (0, 1): every cell where water and gas meet.
//! The cell's water is shared equally by its corners (the S2S sides that border it): each
//! meniscus holds A_c = s_w V_c / (t n_c) and its filling angle solves A(beta) = A_c (beta on
//! the smaller particle, so the order of the pair does not matter). Pendular limit: rings on
//! a disk with six contacts 60 degrees apart meet at beta = 30 degrees (`filling_angle_max`);
//! a corner with more water belongs to a funicular pore and keeps the meniscus of the limit
//! (its force is below the peak force of a small ring, so the clamp never pulls harder than a
//! pendular ring can). Rupture: a meniscus spans the gap only while its neck C_y - r is
//! positive; when the corner's water is less than A(beta_0), beta_0 the filling angle of zero
//! neck (the arcs of the two sides meet on the line of centres, closed form in
//! `zero_neck_angle`), the bridge is broken and pulls nothing. Small bridges break at a gap
//! of about 3.1 A_c^(1/2) (a = 0.125 mm; test `bridge_ruptures_at_a_gap_of_order_its_area_root`:
//! the gap doubles when the water quadruples), the 2D counterpart of the rupture
//! distance (1 + theta / 2) V^(1/3) of sphere-sphere bridges (Lian, Thornton and Adams,
//! J. Colloid Interface Sci. 161, 138, 1993); it is the geometric limit, an upper bound on the
//! gap at which a stretched bridge breaks.
//!
//! In the model: every S2S channel (bonded or broken contact) between particles i and j, gap h
//! = its aperture (never below w0, as for `lubrication`), n from i to j:
//! F_i = F n, F_j = -F n (equal and opposite, no net force; conservative, no velocity).
//!
//! # Determinism
//! Each channel's force alone (over fixed chunks, in parallel), the forces added serially in
//! channel order; sin, cos and atan2 from `geom` (basic
//! IEEE arithmetic); the filling angle by a bracketing root search between beta_0 and the limit
//! (regula falsi with the Illinois rule and bisection steps, `bracket_root`) to a width fixed by
//! the bracket alone; no mul_add.

use super::forces::{SlitForce, add_slit_forces, largest_slit_force_over_bond};
use super::geom::{PI, atan2};
use super::network::{CHANNEL_S2S, Network};

/// Capillary parameters (scene keys `fluid.capillary` and `fluid.surface_tension`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Capillary {
    /// Surface tension gamma of water against air [N/m]; default 0.072 (water at 20-25 C).
    pub surface_tension: f64,
    /// A cell holds menisci when its water fraction is strictly above this [-]; default 0.
    pub saturation_min: f64,
    /// ... and strictly below this [-]; default 1.
    pub saturation_max: f64,
    /// Largest filling angle of a pendular ring [rad]; default pi / 6 (30 degrees).
    pub filling_angle_max: f64,
}

impl Default for Capillary {
    fn default() -> Self {
        Capillary { surface_tension: 0.072, saturation_min: 0.0, saturation_max: 1.0, filling_angle_max: PI / 6.0 }
    }
}

/// The filling angle's search stops when its bracket is this fraction of the first one,
/// 2^-40 (1e-12 rad of the 30 degree bracket; the width 40 bisection halvings gave).
const ANGLE_WIDTH: f64 = 1.0 / (1u64 << 40) as f64;

/// One meniscus (one side of the line of centres) between cylinders of radii a and b.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Meniscus {
    /// Filling angle on cylinder a [rad] and sin of it.
    pub filling_angle: f64,
    pub sin_filling: f64,
    /// Filling angle on cylinder b [rad].
    pub filling_angle_other: f64,
    /// Radius of curvature r of the arc [m] (the suction is gamma / r).
    pub radius: f64,
    /// Height of the arc's lowest point above the line of centres [m] (> 0: the bridge spans).
    pub neck: f64,
    /// Water cross-section of this meniscus [m^2].
    pub area: f64,
}

/// The meniscus of filling angle beta (rad) on cylinder a between cylinders of radii a, b (m)
/// whose surfaces are h (m) apart; None when no arc tangent to both exists.
pub fn meniscus(a: f64, b: f64, h: f64, beta: f64) -> Option<Meniscus> {
    let d = a + b + h;
    let (s, c) = libm::sincos(beta);
    let den = 2.0 * (d * c - a + b);
    let r = (d * d + a * a - b * b - 2.0 * d * a * c) / den;
    if !(den > 0.0 && r > 0.0) {
        return None;
    }
    let (cx, cy) = ((a + r) * c, (a + r) * s);
    let beta2 = atan2(cy, d - cx);
    let area = 0.5 * (d * cy - a * a * beta - b * b * beta2 - r * r * (PI - beta - beta2));
    Some(Meniscus { filling_angle: beta, sin_filling: s, filling_angle_other: beta2, radius: r, neck: cy - r, area })
}

/// Force [N] of one meniscus along the line of centres on cylinder a (and, opposite, on b):
/// gamma t sin beta (1 + a / r), for surface tension gamma (N/m) and length t (m).
#[inline]
pub fn meniscus_force(gamma: f64, t: f64, a: f64, m: &Meniscus) -> f64 {
    gamma * t * m.sin_filling * (1.0 + a / m.radius)
}

/// The meniscus holding the water cross-section `area` (m^2) between cylinders a, b at gap h
/// (filling angle on a at most beta_max; more water keeps the meniscus of beta_max); None when
/// the water cannot span the gap (broken bridge) or no ring up to beta_max spans it.
pub fn meniscus_of_area(a: f64, b: f64, h: f64, area: f64, beta_max: f64) -> Option<Meniscus> {
    if !(area > 0.0 && h >= 0.0) {
        return None;
    }
    let beta0 = zero_neck_angle(a, b, h);
    if !(beta0 < beta_max) {
        return None;
    }
    let top = meniscus(a, b, h, beta_max)?;
    if area >= top.area {
        return Some(top);
    }
    // A(beta) rises with beta: A(lo) <= area < A(hi). The search runs on f = sqrt(A) -
    // sqrt(area), nearer a straight line than A near the zero-neck end, where A grows as a
    // power of beta - beta_0 (over the test's grid about 10 evaluations per search, against 40
    // for the bisection; on A - area itself the secant steps gain less).
    let sa = area.sqrt();
    let flo = if beta0 > 0.0 {
        match meniscus(a, b, h, beta0) {
            Some(m) if m.area <= area => m.area.sqrt() - sa,
            // less water than the bridge of zero neck holds: broken
            _ => return None,
        }
    } else {
        // touching particles (beta_0 = 0, A(0) = 0) hold a bridge of any size
        -sa
    };
    let lo =
        bracket_root(beta0, beta_max, flo, top.area.sqrt() - sa, (beta_max - beta0) * ANGLE_WIDTH, |beta| meniscus(a, b, h, beta).map(|m| m.area.sqrt() - sa));
    meniscus(a, b, h, lo)
}

/// The lower end of a bracket [lo, hi] of the root of an increasing f, f(lo) = `flo` <= 0 <
/// f(hi) = `fhi`, narrowed to at most `tol`, or to adjacent floating-point numbers when `tol` is
/// below their spacing (or an exact root, returned at once): the lower end of the bracket, f <=
/// 0 there, as the bisection it replaces returned. Regula falsi with the Illinois rule (an end
/// kept twice in a row has its f halved), a bisection whenever three steps did not halve the
/// bracket, and after a secant step that moved an end little a probe just across the root.
/// `f` gives None (or NaN) where it has no value: at a secant point the next step then
/// bisects; at a bisection or probe point the value counts as above the root (as in the
/// bisection). About 10 evaluations of f where the bisection took 40; a fixed sequence of
/// operations on the inputs, so the same result on any machine and thread count.
fn bracket_root(mut lo: f64, mut hi: f64, mut flo: f64, mut fhi: f64, tol: f64, f: impl Fn(f64) -> Option<f64>) -> f64 {
    // which end the last step kept: 1 the lower, 2 the upper
    let mut kept = 0u8;
    let (mut checkpoint, mut since) = (hi - lo, 0u32);
    // a probe just across the root after a secant step that moved an end little
    let mut probe: Option<f64> = None;
    if flo == 0.0 {
        return lo;
    }
    // no narrower than a few spacings of the numbers at the bracket (a bracket near its
    // limit angle can be narrower than the fraction of itself asked for)
    let tol = tol.max(4.0 * f64::EPSILON * lo.abs().max(hi.abs()));
    while hi - lo > tol {
        since += 1;
        let width = hi - lo;
        let secant = lo - flo * width / (fhi - flo);
        let (x, by_secant) = match probe.take() {
            Some(x) => (x, false),
            None if since >= 3 || !(secant >= lo && secant <= hi) => (0.5 * (lo + hi), false),
            None => (secant, true),
        };
        // at least a quarter of the tolerance inside: every step narrows the bracket, down to
        // where no number lies strictly inside it
        let x = x.max(lo + 0.25 * tol).min(hi - 0.25 * tol);
        if !(x > lo && x < hi) {
            break;
        }
        match f(x).filter(|fx| !fx.is_nan()) {
            Some(fx) if fx <= 0.0 => {
                if fx == 0.0 {
                    return x;
                }
                let moved = x - lo;
                (lo, flo) = (x, fx);
                if kept == 2 {
                    fhi *= 0.5;
                }
                kept = 2;
                if by_secant && moved < 0.01 * (hi - lo) {
                    probe = Some(lo + 2.0 * moved);
                }
            }
            // no value at a secant point (which can fall far below the midpoint): the side is
            // not known, so the next step bisects instead
            None if by_secant => since = 3,
            fx => {
                let moved = hi - x;
                hi = x;
                if let Some(fx) = fx {
                    fhi = fx;
                }
                if kept == 1 {
                    flo *= 0.5;
                }
                kept = 1;
                if by_secant && moved < 0.01 * (hi - lo) {
                    probe = Some(hi - 2.0 * moved);
                }
            }
        }
        if hi - lo <= 0.5 * checkpoint {
            (checkpoint, since) = (hi - lo, 0);
        }
    }
    lo
}

/// Filling angle beta_0 [rad] on cylinder a at which the arc touches the line of centres (zero
/// neck): its centre is (X, r) with X^2 = a^2 + 2 a r and (d - X)^2 = b^2 + 2 b r, so
/// X = p + k r (k = (a - b) / d, p = (d^2 + a^2 - b^2) / (2 d)) and r is the finite root of
/// k^2 r^2 + 2 (p k - a) r + p^2 - a^2 = 0; beta_0 = atan2(r, X). 0 when the particles touch.
pub fn zero_neck_angle(a: f64, b: f64, h: f64) -> f64 {
    let d = a + b + h;
    let k = (a - b) / d;
    let p = (d * d + a * a - b * b) / (2.0 * d);
    let q = a - p * k;
    let r = (p * p - a * a).max(0.0) / (q + (q * q - k * k * (p * p - a * a)).max(0.0).sqrt());
    atan2(r, p + k * r)
}

/// Force [N] of the meniscus of water cross-section `area` (m^2) between particles of radii
/// r1, r2 (m) at gap h (m), length t (m), surface tension gamma (N/m): 0 for a broken bridge.
/// The filling angle is that on the smaller particle (the same for either order).
pub fn bridge_force(gamma: f64, t: f64, r1: f64, r2: f64, h: f64, area: f64, beta_max: f64) -> f64 {
    let (a, b) = if r1 <= r2 { (r1, r2) } else { (r2, r1) };
    meniscus_of_area(a, b, h, area, beta_max).map_or(0.0, |m| meniscus_force(gamma, t, a, &m))
}

/// What the force needs of each cell (the fluid state's arrays; this module imports neither
/// `state` nor `params`, which name it).
#[derive(Clone, Copy)]
pub struct Cells<'a> {
    /// Water volume fraction [-] (`FluidState::water_fractions_into`).
    pub wet: &'a [f64],
    /// Air mass [kg] and cavitation flag: a cell holds gas when it has air or is cavitated.
    pub air_mass: &'a [f64],
    pub cavitated: &'a [u32],
    /// Volume and volume floor [m^3] (the closure uses the larger).
    pub volume: &'a [f64],
    pub volume_floor: &'a [f64],
}

/// Per cell, the number of S2S channel sides (corners) that border it, into `out`.
pub fn corner_counts(net: &Network, out: &mut Vec<u32>) {
    out.clear();
    out.resize(net.n_cells(), 0);
    for k in 0..net.n_channels() {
        if net.channel_kind[k] == CHANNEL_S2S {
            for c in net.channel_cells[k] {
                out[c as usize] += 1;
            }
        }
    }
}

/// Water cross-section [m^2] of the meniscus cell c puts in each of its corners, or None
/// when c holds no meniscus (a reservoir, no gas, or s_w outside the window).
#[inline]
fn corner_area(net: &Network, c: usize, cells: &Cells, corners: &[u32], cap: &Capillary) -> Option<f64> {
    let sw = cells.wet[c];
    let gas = cells.air_mass[c] > 0.0 || cells.cavitated[c] != 0;
    if net.is_reservoir(c) || !gas || !(sw > cap.saturation_min && sw < cap.saturation_max) || corners[c] == 0 {
        return None;
    }
    Some(sw * cells.volume[c].max(cells.volume_floor[c]) / (net.thickness * corners[c] as f64))
}

/// The capillary force of S2S channel k: (i, j, f) with f the force on i (N, pointing to j;
/// j gets -f); None for a T2T channel, a plate vertex or a slit without a bridge.
pub fn channel_force(net: &Network, k: usize, cells: &Cells, corners: &[u32], x: &[f64], y: &[f64], r: &[f64], cap: &Capillary) -> Option<SlitForce> {
    let (i, j) = net.slit_particles(k)?;
    let h = net.channel_width[k].max(net.residual_aperture);
    let mut f = 0.0;
    for c in net.channel_cells[k] {
        if let Some(area) = corner_area(net, c as usize, cells, corners, cap) {
            f += bridge_force(cap.surface_tension, net.thickness, r[i], r[j], h, area, cap.filling_angle_max);
        }
    }
    let (dx, dy) = (x[j] - x[i], y[j] - y[i]);
    let d = (dx * dx + dy * dy).sqrt();
    if !(f > 0.0 && d > 0.0) {
        return None;
    }
    Some((i, j, [f * dx / d, f * dy / d]))
}

/// Adds the capillary forces of all S2S channels into fx, fy (N): each computed alone (in
/// parallel), summed channel by channel in channel order (`add_slit_forces`: the same sums on
/// any thread count). `corners` from `corner_counts`.
#[allow(clippy::too_many_arguments)]
pub fn add_forces(net: &Network, cells: &Cells, corners: &[u32], x: &[f64], y: &[f64], r: &[f64], cap: &Capillary, fx: &mut [f64], fy: &mut [f64]) {
    add_slit_forces(net.n_channels(), |k| channel_force(net, k, cells, corners, x, y, r, cap), fx, fy);
}

/// Adds the capillary forces of a network and its cells on particles at x, y of radii r (m)
/// into fx, fy (N). Allocates the corner counts per call (the mechanism is off by default).
#[allow(clippy::too_many_arguments)]
pub fn add_network_forces(net: &Network, cells: &Cells, cap: &Capillary, x: &[f64], y: &[f64], r: &[f64], fx: &mut [f64], fy: &mut [f64]) {
    let mut corners = Vec::new();
    corner_counts(net, &mut corners);
    add_forces(net, cells, &corners, x, y, r, cap, fx, fy);
}

/// Largest capillary force of any S2S channel over the bond tensile strength T R^2 of its pair
/// (R the smaller radius; `tensile` T in Pa).
#[allow(clippy::too_many_arguments)]
pub fn largest_over_bond(net: &Network, cells: &Cells, corners: &[u32], x: &[f64], y: &[f64], r: &[f64], cap: &Capillary, tensile: f64) -> f64 {
    largest_slit_force_over_bond(net.n_channels(), |k| channel_force(net, k, cells, corners, x, y, r, cap), r, tensile)
}

#[cfg(test)]
mod tests {
    use super::super::params::FluidParams;
    use super::super::state::FluidState;
    use super::*;

    /// The same meniscus found without the closed forms: the arc's radius by bisection on its
    /// tangency to cylinder b, the force on each cylinder as the suction gamma / r integrated
    /// over its wetted arc plus the surface tension pulling at its contact line along the arc,
    /// the water cross-section by horizontal slices of the region bounded by the line of
    /// centres, the two cylinders and the arc. Returns (force on a towards b, force on b
    /// towards a, filling angle on b, area) per unit length.
    fn numerical_meniscus(gamma: f64, a: f64, b: f64, h: f64, beta: f64) -> (f64, f64, f64, f64) {
        let d = a + b + h;
        let u = (beta.cos(), beta.sin());
        let miss = |r: f64| (((a + r) * u.0 - d).powi(2) + ((a + r) * u.1).powi(2)).sqrt() - (b + r);
        let (mut lo, mut hi) = (0.0, 1.0);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if miss(mid) > 0.0 { lo = mid } else { hi = mid }
        }
        let r = 0.5 * (lo + hi);
        let (cx, cy) = ((a + r) * u.0, (a + r) * u.1);
        let p1 = (a * u.0, a * u.1);
        let l2 = ((cx - d).powi(2) + cy * cy).sqrt();
        let p2 = (d + b * (cx - d) / l2, b * cy / l2);
        let phi2 = p2.1.atan2(p2.0 - d); // angle of P2 seen from O2, in (pi/2, pi)
        // tangent of the arc at P, pointing along the arc towards the other contact point
        let tangent = |p: (f64, f64), q: (f64, f64)| {
            let (tx, ty) = (-(p.1 - cy) / r, (p.0 - cx) / r);
            if tx * (q.0 - p.0) + ty * (q.1 - p.1) > 0.0 { (tx, ty) } else { (-tx, -ty) }
        };
        let dp = gamma / r;
        let n = 20_000;
        // suction on a's wetted arc 0..beta (outward normal (cos, sin)), x part
        let mut pa = 0.0;
        for k in 0..n {
            let phi = beta * (k as f64 + 0.5) / n as f64;
            pa += dp * a * phi.cos() * beta / n as f64;
        }
        // on b's wetted arc phi2..pi, x part (negative: towards a)
        let mut pb = 0.0;
        for k in 0..n {
            let phi = phi2 + (std::f64::consts::PI - phi2) * (k as f64 + 0.5) / n as f64;
            pb += dp * b * phi.cos() * (std::f64::consts::PI - phi2) / n as f64;
        }
        let fa = pa + gamma * tangent(p1, p2).0;
        let fb = -(pb + gamma * tangent(p2, p1).0);
        // area: full span below the neck, the two wedges between a cylinder and the arc above
        let (neck, ytop) = (cy - r, p1.1.max(p2.1));
        let m = 400_000;
        let mut area = 0.0;
        for k in 0..m {
            let y = ytop * (k as f64 + 0.5) / m as f64;
            let dy = ytop / m as f64;
            let x1 = (a * a - y * y).sqrt();
            let x2 = d - (b * b - y * y).sqrt();
            if y < neck {
                area += (x2 - x1) * dy;
            } else {
                let half = (r * r - (y - cy).powi(2)).max(0.0).sqrt();
                if y < p1.1 {
                    area += (cx - half - x1) * dy;
                }
                if y < p2.1 {
                    area += (x2 - (cx + half)) * dy;
                }
            }
        }
        (fa, fb, std::f64::consts::PI - phi2, area)
    }

    #[test]
    fn meniscus_force_matches_numerical_laplace_young() {
        let gamma = 0.072;
        for (a, b) in [(125e-6, 125e-6), (125e-6, 250e-6), (250e-6, 125e-6)] {
            for h in [0.0, 1.3e-6, 10e-6] {
                for beta in [0.02, 0.1, 0.3, PI / 6.0] {
                    let m = meniscus(a, b, h, beta).unwrap();
                    if m.neck <= 0.0 {
                        continue; // no bridge: the slice integral below would not apply
                    }
                    let f = meniscus_force(gamma, 1.0, a, &m);
                    let (fa, fb, beta2, area) = numerical_meniscus(gamma, a, b, h, beta);
                    let case = format!("a {a} b {b} h {h} beta {beta}");
                    // quadrature error of the midpoint sums: 1e-10; bisection: 1e-15
                    assert!((fa - f).abs() < 1e-8 * f, "{case}: force on a {fa}, closed form {f}");
                    assert!((fb - f).abs() < 1e-8 * f, "{case}: force on b {fb}, closed form {f}");
                    assert!((beta2 - m.filling_angle_other).abs() < 1e-9, "{case}: beta_2 {beta2} {}", m.filling_angle_other);
                    // the slice sum converges as N^-1.5 at the neck: 1e-6 relative
                    assert!((area - m.area).abs() < 1e-6 * m.area, "{case}: area {area}, closed form {}", m.area);
                    assert!(f > 0.0, "attractive");
                }
            }
        }
        // at beta = 0 the arc is the half circle across the gap, below the line of centres
        let m = meniscus(125e-6, 250e-6, 2e-6, 0.0).unwrap();
        assert!((m.radius - 1e-6).abs() < 1e-15 && (m.neck + 1e-6).abs() < 1e-15, "{m:?}");
    }

    /// docs/results.md's closed form (parabolic gap, two menisci): F = 4 gamma t x / h(x) +
    /// 2 gamma t x / a, largest near 2 gamma t sqrt(2 R* / h) at x^2 = 2 R* h.
    #[test]
    fn small_gap_limit_is_the_estimate() {
        let (gamma, t, a, h) = (0.072, 0.375e-3, 125e-6, 1.3e-6);
        let rs = 0.5 * a;
        for beta in [0.01, 0.03, 0.1] {
            let m = meniscus(a, a, h, beta).unwrap();
            let exact = 2.0 * meniscus_force(gamma, t, a, &m);
            let x = a * beta.sin();
            let approx = 4.0 * gamma * t * x / (h + x * x / (2.0 * rs)) + 2.0 * gamma * t * x / a;
            // the parabolic gap is off by O(beta^2), r = h(x) / 2 by O(beta)
            assert!((exact - approx).abs() < 2.0 * beta * exact, "beta {beta}: exact {exact}, estimate {approx}");
        }
        let fmax = (1..100_000)
            .map(|k| PI / 6.0 * k as f64 / 100_000.0)
            .filter_map(|b| meniscus(a, a, h, b))
            .map(|m| 2.0 * meniscus_force(gamma, t, a, &m))
            .fold(0.0, f64::max);
        let lead = 2.0 * gamma * t * (2.0 * rs / h).sqrt();
        assert!((fmax - lead).abs() < 0.05 * lead, "largest force {fmax} against 2 gamma t sqrt(2 R*/h) = {lead}");
        // the bound of docs/results.md (5.8e-4 N for two of the smallest particles at w0)
        let bound = 2.0 * gamma * t * (1.0 + (2.0 * rs / h).sqrt());
        assert!(fmax < bound && (bound - 5.8e-4).abs() < 0.05e-4, "{fmax} {bound}");
    }

    #[test]
    fn meniscus_area_rises_and_inverts() {
        for (a, b, h) in [(125e-6, 125e-6, 1.3e-6), (125e-6, 250e-6, 1.3e-6), (125e-6, 250e-6, 20e-6), (200e-6, 200e-6, 0.0)] {
            let bmax = PI / 6.0;
            let grid: Vec<Meniscus> = (1..=2000).filter_map(|k| meniscus(a, b, h, bmax * k as f64 / 2000.0)).collect();
            assert_eq!(grid.len(), 2000);
            for w in grid.windows(2) {
                assert!(w[1].neck > w[0].neck && w[1].area > w[0].area, "a {a} b {b} h {h}: {:?} {:?}", w[0], w[1]);
            }
            for m in grid.iter().filter(|m| m.neck > 0.0).step_by(97) {
                let back = meniscus_of_area(a, b, h, m.area, bmax).unwrap();
                assert!((back.filling_angle - m.filling_angle).abs() < 1e-9, "{} {}", back.filling_angle, m.filling_angle);
            }
            // the closed-form zero-neck angle: the neck vanishes there, and the arc spans above it
            let b0 = zero_neck_angle(a, b, h);
            if h > 0.0 {
                let m0 = meniscus(a, b, h, b0).unwrap();
                assert!(b0 > 0.0 && m0.neck.abs() < 1e-12 * a, "a {a} b {b} h {h}: beta_0 {b0}, neck {}", m0.neck);
            } else {
                assert_eq!(b0, 0.0, "touching particles");
            }
            assert!(meniscus(a, b, h, b0 + 1e-6).unwrap().neck > 0.0);
            // more water than the pendular ring holds: the ring of the limit
            let top = meniscus(a, b, h, bmax).unwrap();
            assert_eq!(meniscus_of_area(a, b, h, 10.0 * top.area, bmax), Some(top));
            // no water, no bridge
            assert_eq!(meniscus_of_area(a, b, h, 0.0, bmax), None);
            // either order of the pair, the same force
            let area = 0.3 * top.area;
            let (f1, f2) = (bridge_force(0.072, 1e-3, a, b, h, area, bmax), bridge_force(0.072, 1e-3, b, a, h, area, bmax));
            assert!(f1 > 0.0 && f1 == f2, "{f1} {f2}");
        }
    }

    /// The bracketing search gives the filling angle of 40 halvings (the search it replaced)
    /// to within their final width, 2^-40 of the bracket, and a bridge exactly where they give
    /// one: gaps from touching to past rupture, radii 1:1 to 1:4, areas from a trace to more
    /// than the ring holds.
    #[test]
    fn bracket_search_finds_the_filling_angle_of_the_bisection() {
        let halved = |a: f64, b: f64, h: f64, area: f64, bmax: f64| -> Option<Meniscus> {
            let beta0 = zero_neck_angle(a, b, h);
            let top = meniscus(a, b, h, bmax)?;
            if !(area > 0.0) || !(beta0 < bmax) {
                return None;
            }
            if area >= top.area {
                return Some(top);
            }
            if beta0 > 0.0 && meniscus(a, b, h, beta0).is_none_or(|m| m.area > area) {
                return None;
            }
            let (mut lo, mut hi) = (beta0, bmax);
            for _ in 0..40 {
                let mid = 0.5 * (lo + hi);
                match meniscus(a, b, h, mid) {
                    Some(m) if m.area <= area => lo = mid,
                    _ => hi = mid,
                }
            }
            meniscus(a, b, h, lo)
        };
        let bmax = PI / 6.0;
        let (mut bridges, mut none) = (0, 0);
        for (a, b) in [(125e-6, 125e-6), (125e-6, 250e-6), (100e-6, 400e-6)] {
            for h in [0.0, 1e-7, 1.3e-6, 5e-6, 20e-6, 60e-6] {
                let top = meniscus(a, b, h, bmax).unwrap();
                for k in 1..=80 {
                    let area = 1.2 * top.area * (k as f64 / 80.0).powi(4);
                    let (new, old) = (meniscus_of_area(a, b, h, area, bmax), halved(a, b, h, area, bmax));
                    match (new, old) {
                        (Some(n), Some(o)) => {
                            let tol = (bmax - zero_neck_angle(a, b, h)) * ANGLE_WIDTH;
                            assert!(
                                (n.filling_angle - o.filling_angle).abs() <= tol,
                                "a {a} b {b} h {h} area {area:e}: {} against {}",
                                n.filling_angle,
                                o.filling_angle
                            );
                            // the lower end of the bracket: sqrt(A) <= sqrt(area), so A <= area
                            // to the rounding of the square roots
                            assert!(n.area <= area * (1.0 + 1e-15) || area >= top.area, "the lower end of the bracket");
                            bridges += 1;
                        }
                        (None, None) => none += 1,
                        _ => panic!("a {a} b {b} h {h} area {area:e}: {new:?} against {old:?}"),
                    }
                }
            }
        }
        assert!(bridges > 900 && none > 100, "{bridges} bridges, {none} without");
    }

    /// The search ends on brackets narrower than the fraction of themselves asked for (a gap
    /// where beta_0 is within 1e-8 of the limit angle), and a value of NaN at a secant point
    /// does not move the wrong end.
    #[test]
    fn bracket_search_ends_on_narrow_brackets_and_skips_nan() {
        let (a, bmax) = (125e-6, PI / 6.0);
        // the gap at which the zero-neck angle reaches the limit
        let (mut lo, mut hi) = (0.0, 1e-3);
        for _ in 0..200 {
            let mid = 0.5 * (lo + hi);
            if zero_neck_angle(a, a, mid) < bmax { lo = mid } else { hi = mid }
        }
        for eps in [1e-3, 1e-4, 1e-5, 1e-6, 1e-8] {
            let h = lo * (1.0 - eps);
            let beta0 = zero_neck_angle(a, a, h);
            let (m0, top) = (meniscus(a, a, h, beta0).unwrap(), meniscus(a, a, h, bmax).unwrap());
            let area = 0.5 * (m0.area + top.area);
            let m = meniscus_of_area(a, a, h, area, bmax).unwrap_or_else(|| panic!("eps {eps}: no bridge"));
            assert!(m.filling_angle >= beta0 && m.filling_angle <= bmax, "eps {eps}: {m:?}");
        }
        // straight to the search: a bracket of 1e-4 at 0.5 with a square-root-shaped f
        let r = bracket_root(0.5, 0.5 + 1e-4, -1e-2, 1e-2, 1e-4 * ANGLE_WIDTH, |x| Some((x - 0.5).sqrt() - 0.005f64.sqrt() * 1e-1));
        assert!(r > 0.5 && r < 0.5 + 1e-4);
        // NaN on (0.3, 0.4): the root 0.7 of x^3 - 0.343 is found all the same
        let f = |x: f64| Some(if x > 0.3 && x < 0.4 { f64::NAN } else { x * x * x - 0.343 });
        let r = bracket_root(0.0, 1.0, -0.343, 0.657, ANGLE_WIDTH, f);
        assert!((r - 0.7).abs() < 1e-9, "{r}");
    }

    /// The rupture gap of a bridge of water cross-section A: the force is > 0 below it and 0
    /// beyond; for small bridges it grows as A^(1/2).
    #[test]
    fn bridge_ruptures_at_a_gap_of_order_its_area_root() {
        let (a, bmax) = (125e-6, PI / 6.0);
        let rupture = |area: f64| {
            let (mut lo, mut hi) = (0.0, 100e-6);
            for _ in 0..60 {
                let mid = 0.5 * (lo + hi);
                if bridge_force(0.072, 1.0, a, a, mid, area, bmax) > 0.0 { lo = mid } else { hi = mid }
            }
            lo
        };
        let areas = [1e-12, 4e-12, 16e-12];
        let hr: Vec<f64> = areas.iter().map(|&s| rupture(s)).collect();
        for (s, h) in areas.iter().zip(&hr) {
            assert!(*h > 0.0 && h / s.sqrt() > 1.0 && h / s.sqrt() < 10.0, "area {s}: rupture gap {h}");
            assert!(bridge_force(0.072, 1.0, a, a, 0.99 * h, *s, bmax) > 0.0);
            assert_eq!(bridge_force(0.072, 1.0, a, a, 1.01 * h, *s, bmax), 0.0);
        }
        // A x 4 -> gap x 2 (to the curvature of the cylinders, h / a < 0.1 here)
        for w in hr.windows(2) {
            assert!((w[1] / w[0] - 2.0).abs() < 0.1, "rupture gaps {hr:?} for areas {areas:?}");
        }
    }

    /// On a 3 x 3 lattice: menisci only where water and air meet, equal and opposite forces
    /// (no net force), attractive along the line of centres, the two menisci of a slit from the
    /// water of its two cells.
    #[test]
    fn network_bridges_conserve_momentum_and_need_both_phases() {
        let r = 0.2e-3;
        let (pk, net) = super::super::testutil::lattice_network(4, 4, r);
        let fp = FluidParams::default();
        let cap = Capillary::default();
        let n = pk.x.len();
        let state_forces = |fs: &FluidState| {
            let mut wet = Vec::new();
            fs.water_fractions_into(&fp, &mut wet);
            let cells = Cells { wet: &wet, air_mass: &fs.air_mass, cavitated: &fs.cavitated, volume: &fs.volume, volume_floor: &fs.volume_floor };
            let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
            add_network_forces(&fs.network, &cells, &cap, &pk.x, &pk.y, &pk.r, &mut fx, &mut fy);
            (fx, fy)
        };
        let forces = |sat: f64| {
            let fs = FluidState::new(net.clone(), 0, sat, &fp);
            let (fx, fy) = state_forces(&fs);
            (fs, fx, fy)
        };
        let (fs, fx, fy) = forces(0.5);
        let fmax = fx.iter().chain(&fy).fold(0.0f64, |m, f| m.max(f.abs()));
        assert!(fmax > 0.0);
        let (sx, sy): (f64, f64) = (fx.iter().sum(), fy.iter().sum());
        assert!(sx.abs() < 1e-12 * fmax && sy.abs() < 1e-12 * fmax, "net force {sx} {sy}");
        let (mut wet, mut corners) = (Vec::new(), Vec::new());
        fs.water_fractions_into(&fp, &mut wet);
        corner_counts(&net, &mut corners);
        let cells = Cells { wet: &wet, air_mass: &fs.air_mass, cavitated: &fs.cavitated, volume: &fs.volume, volume_floor: &fs.volume_floor };
        let volume = &fs.volume;
        let mut bridged = 0;
        for k in 0..net.n_channels() {
            let Some((i, j, f)) = channel_force(&net, k, &cells, &corners, &pk.x, &pk.y, &pk.r, &cap) else { continue };
            bridged += 1;
            // along the line of centres, towards j
            let (dx, dy) = (pk.x[j] - pk.x[i], pk.y[j] - pk.y[i]);
            assert!(f[0] * dx + f[1] * dy > 0.0 && (f[0] * dy - f[1] * dx).abs() < 1e-12 * fmax * r, "{f:?}");
            // the menisci of its two cells, each with its share of the cell's water
            let h = net.channel_width[k].max(net.residual_aperture);
            let want: f64 = net.channel_cells[k]
                .iter()
                .map(|&c| c as usize)
                .map(|c| bridge_force(0.072, 2.0 * r, r, r, h, wet[c] * volume[c].max(fs.volume_floor[c]) / (2.0 * r * corners[c] as f64), PI / 6.0))
                .sum();
            assert!(((f[0] * f[0] + f[1] * f[1]).sqrt() - want).abs() < 1e-12 * want);
        }
        assert!(bridged > 0);
        // dry (no water) and saturated (no gas) cells hold no menisci
        for sat in [0.0, 1.0] {
            let (_, gx, gy) = forces(sat);
            assert!(gx.iter().chain(&gy).all(|&f| f == 0.0), "saturation {sat}");
        }
        // nor cells outside the configured window
        let narrow = Capillary { saturation_max: 0.4, ..cap };
        let (mut gx, mut gy) = (vec![0.0; n], vec![0.0; n]);
        add_forces(&net, &cells, &corners, &pk.x, &pk.y, &pk.r, &narrow, &mut gx, &mut gy);
        assert!(gx.iter().chain(&gy).all(|&f| f == 0.0));
        // a cavitated water cell holds vapour: its menisci pull
        let mut cav = FluidState::new(net.clone(), 0, 1.0, &fp);
        cav.cavitated[0] = 1;
        cav.water_mass[0] *= 0.9;
        let (gx, gy) = state_forces(&cav);
        assert!(gx.iter().chain(&gy).any(|&f| f != 0.0));
        // the largest force against the bond strength T R^2
        let ratio = largest_over_bond(&net, &cells, &corners, &pk.x, &pk.y, &pk.r, &cap, 263e6);
        assert!(ratio > 0.0 && ratio < 1e-3, "{ratio}");
    }
}
