//! Squeeze-film (lubrication) force between two particles across a water-filled contact slit
//! (issue 13, hypothesis 2; scene key `fluid.lubrication`).
//!
//! The fluid domain is a slab of depth t (cells are areas times t, slits have depth t), so the
//! particles are, for the fluid, parallel cylinders of length t: the right form is the
//! cylinder-cylinder one, not the sphere-sphere F = 6 pi mu R*^2 v / h.
//! Derivation (Reynolds lubrication, per unit length of the cylinders): near the contact the
//! gap is h(x) = h + x^2 / (2 R*), R* = r_i r_j / (r_i + r_j), x across the line of centres.
//! The gap closes at v (v < 0: opens); continuity gives the flux q(x) = v x and Poiseuille in
//! the gap dp/dx = -12 mu q / h(x)^3, so with p = p_far far away
//!   p(x) - p_far = 12 mu v int_x^inf s / h(s)^3 ds = 6 mu v R* / h(x)^2,
//!   F / t = int p dx = 6 mu v R* int dx / (h + x^2 / (2 R*))^2 = 6 mu v R* pi sqrt(2 R*) / (2 h^(3/2)),
//! i.e. F = 3 sqrt(2) pi mu t v (R* / h)^(3/2). This is the known lubrication force of two
//! parallel cylinders (a cylinder near a plane for R* = R; e.g. Jeffrey and Onishi, Q. J. Mech.
//! Appl. Math. 34, 129 (1981)); it repels approaching particles and pulls separating ones
//! together (a suction in the film) before any pore pressure builds.
//!
//! In the model: every S2S channel (a contact slit, bonded or broken) between particles i and
//! j, with gap h = its current aperture (w0 + opening: regularised at the residual aperture,
//! the film never gets thinner than w0), relative normal speed v_n = (v_j - v_i) . n (> 0
//! opening, n from i to j), and the water fraction s_w of the slit (the mean of the two cells'
//! water fractions: a slit holds the mix of the pores it joins), gets
//!   F_i = c v_n n,  F_j = -c v_n n,  c = s_w 3 sqrt(2) pi mu_w t (R* / h)^(3/2),
//! equal and opposite (momentum conserved), dissipative (F . v = -c v_n^2). Computed per
//! channel in channel order and added into the fluid forces in that order (deterministic).

use super::forces::{SlitForce, add_slit_forces, largest_slit_force_over_bond};
use super::network::Network;

/// Coefficient c (N s/m) of the squeeze-film force F = c v of two parallel cylinders of radii
/// r1, r2 (m) and length t (m) at gap h (m) in a fluid of viscosity mu (Pa s):
/// 3 sqrt(2) pi mu t (R* / h)^(3/2), R* = r1 r2 / (r1 + r2).
#[inline]
pub fn cylinder_coefficient(mu: f64, t: f64, r1: f64, r2: f64, h: f64) -> f64 {
    let rs = r1 * r2 / (r1 + r2);
    let q = rs / h;
    3.0 * std::f64::consts::SQRT_2 * std::f64::consts::PI * mu * t * q * q.sqrt()
}

/// Particle data the force needs (plain slices, m and m/s).
#[derive(Clone, Copy)]
pub struct Kinematics<'a> {
    pub x: &'a [f64],
    pub y: &'a [f64],
    pub vx: &'a [f64],
    pub vy: &'a [f64],
    pub r: &'a [f64],
}

/// The squeeze-film force of S2S channel k: (i, j, f) with f the force on i (N, x and y; j
/// gets -f), for the cells' water fractions `wet` and water viscosity mu (Pa s). None for a
/// T2T channel or a plate vertex.
#[inline]
pub fn channel_force(net: &Network, k: usize, wet: &[f64], p: &Kinematics, mu: f64) -> Option<SlitForce> {
    let (i, j) = net.slit_particles(k)?;
    let [a, b] = net.channel_cells[k];
    let sw = 0.5 * (wet[a as usize] + wet[b as usize]);
    let h = net.channel_width[k].max(net.residual_aperture);
    if !(sw > 0.0) || !(h > 0.0) {
        return None;
    }
    let (dx, dy) = (p.x[j] - p.x[i], p.y[j] - p.y[i]);
    let d = (dx * dx + dy * dy).sqrt();
    if !(d > 0.0) {
        return None;
    }
    let (nx, ny) = (dx / d, dy / d);
    let vn = (p.vx[j] - p.vx[i]) * nx + (p.vy[j] - p.vy[i]) * ny;
    let c = sw * cylinder_coefficient(mu, net.thickness, p.r[i], p.r[j], h);
    Some((i, j, [c * vn * nx, c * vn * ny]))
}

/// Adds the squeeze-film forces of all S2S channels into fx, fy (N): each computed alone (in
/// parallel), summed channel by channel in channel order (`add_slit_forces`: the same sums on
/// any thread count).
pub fn add_forces(net: &Network, wet: &[f64], p: &Kinematics, mu: f64, fx: &mut [f64], fy: &mut [f64]) {
    add_slit_forces(net.n_channels(), |k| channel_force(net, k, wet, p, mu), fx, fy);
}

/// Largest squeeze-film force of any S2S channel over the bond tensile strength T R^2 of its
/// pair (R the smaller radius; `tensile` T in Pa): how much the film could matter.
pub fn largest_over_bond(net: &Network, wet: &[f64], p: &Kinematics, mu: f64, tensile: f64) -> f64 {
    largest_slit_force_over_bond(net.n_channels(), |k| channel_force(net, k, wet, p, mu), p.r, tensile)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Reynolds lubrication solved numerically on the exact gap of two circles (no parabolic
    /// approximation): d/dx (h^3 dp/dx) = 12 mu v, p = 0 where the gap is wide; the force per
    /// length is int p dx. Must approach the closed form as h / R* -> 0.
    fn numerical_force_per_length(mu: f64, v: f64, r1: f64, r2: f64, h: f64) -> f64 {
        // gap of two circles whose surfaces are h apart on the line of centres, at height x
        let gap = |x: f64| h + (r1 - (r1 * r1 - x * x).sqrt()) + (r2 - (r2 * r2 - x * x).sqrt());
        let xmax = 0.5 * r1.min(r2);
        // p(x) = 12 mu v int_x^xmax s / h(s)^3 ds (symmetric), F = 2 int_0^xmax p dx
        //      = 2 * 12 mu v int_0^xmax s^2 / h(s)^3 ds (integration by parts)
        // on a grid refined near x = 0 (x = xmax u^2)
        let n = 200_000;
        let mut s = 0.0;
        for k in 0..n {
            let u = (k as f64 + 0.5) / n as f64;
            let x = xmax * u * u;
            let dx = xmax * 2.0 * u / n as f64;
            let g = gap(x);
            s += x * x / (g * g * g) * dx;
        }
        24.0 * mu * v * s
    }

    #[test]
    fn cylinder_force_matches_reynolds_lubrication() {
        let (mu, v) = (1e-3, 0.1);
        for (r1, r2) in [(0.2e-3, 0.2e-3), (0.125e-3, 0.25e-3)] {
            for h in [1e-7, 1e-6] {
                let exact = cylinder_coefficient(mu, 1.0, r1, r2, h) * v;
                let num = numerical_force_per_length(mu, v, r1, r2, h);
                let rs: f64 = r1 * r2 / (r1 + r2);
                // the closed form is the leading term in h / R*: relative error O(sqrt(h / R*))
                let tol = 3.0 * (h / rs).sqrt();
                assert!((num - exact).abs() < tol * exact, "r {r1} {r2} h {h}: numerical {num}, closed form {exact}");
            }
        }
        // the closed form itself: 3 sqrt(2) pi mu t v (R*/h)^1.5 for R* = 1e-4, h = 1e-6
        let c = cylinder_coefficient(1e-3, 0.5e-3, 0.2e-3, 0.2e-3, 1e-6);
        assert!((c - 3.0 * 2f64.sqrt() * std::f64::consts::PI * 1e-3 * 0.5e-3 * 1000.0).abs() < 1e-12 * c);
    }

    /// On a 3 x 3 lattice: the forces are equal and opposite per pair (no net force),
    /// dissipative, vanish in dry slits and for a rigid motion, and follow c v_n on a pair.
    #[test]
    fn network_forces_conserve_momentum_and_dissipate() {
        let r = 0.2e-3;
        let (pk, net) = super::super::testutil::lattice_network(3, 3, r);
        let n = pk.x.len();
        // expansion about the centre plus a rigid translation
        let vx: Vec<f64> = pk.x.iter().map(|&x| 0.05 * (x - 2.0 * r) / r + 0.3).collect();
        let vy: Vec<f64> = pk.y.iter().map(|&y| 0.02 * (y - 2.0 * r) / r - 0.1).collect();
        let kin = Kinematics { x: &pk.x, y: &pk.y, vx: &vx, vy: &vy, r: &pk.r };
        let wet = vec![1.0; net.n_cells()];
        let (mut fx, mut fy) = (vec![0.0; n], vec![0.0; n]);
        add_forces(&net, &wet, &kin, 1e-3, &mut fx, &mut fy);
        let (sx, sy): (f64, f64) = (fx.iter().sum(), fy.iter().sum());
        let fmax = fx.iter().chain(&fy).fold(0.0f64, |m, f| m.max(f.abs()));
        assert!(fmax > 0.0);
        assert!(sx.abs() < 1e-12 * fmax && sy.abs() < 1e-12 * fmax, "net force {sx} {sy}");
        let power: f64 = (0..n).map(|i| fx[i] * vx[i] + fy[i] * vy[i]).sum();
        assert!(power < 0.0, "the film must dissipate: {power}");
        // separating particles are pulled together: on the interior pair (1, 4) (y neighbours,
        // v_n = 0.02 * 2 = 0.04 m/s) the force on the lower one points up with c v_n
        let k = (0..net.n_channels()).find(|&k| matches!(net.slit_particles(k), Some((1, 4) | (4, 1)))).unwrap();
        let (i, _, f) = channel_force(&net, k, &wet, &kin, 1e-3).unwrap();
        let c = cylinder_coefficient(1e-3, 2.0 * r, r, r, net.channel_width[k].max(net.residual_aperture));
        let up = if i == 1 { 1.0 } else { -1.0 };
        assert!((f[1] - up * c * 0.04).abs() < 1e-9 * c * 0.04 && f[0].abs() < 1e-12 * c, "{f:?}");
        // dry slits carry nothing; a rigid translation shears no film
        let (mut gx, mut gy) = (vec![0.0; n], vec![0.0; n]);
        add_forces(&net, &vec![0.0; net.n_cells()], &kin, 1e-3, &mut gx, &mut gy);
        assert!(gx.iter().chain(&gy).all(|&f| f == 0.0));
        let (ux, uy) = (vec![0.3; n], vec![-0.1; n]);
        let rigid = Kinematics { x: &pk.x, y: &pk.y, vx: &ux, vy: &uy, r: &pk.r };
        add_forces(&net, &wet, &rigid, 1e-3, &mut gx, &mut gy);
        assert!(gx.iter().chain(&gy).all(|&f| f.abs() < 1e-12 * fmax));
    }
}
