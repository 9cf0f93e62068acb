//! Equations of state and the per-cell pressure closure.
//!
//! Water: rho_w = rho_w0 (1 + (p - p0) / K_w). Air: ideal gas, isothermal, rho_a = p / (R_a T).
//! Closure: m_w / rho_w(p) + m_a / rho_a(p) = V, solved for p (a cell with air: clamped into
//! [VAPOUR_PRESSURE, p_max]; a water-only cell: see the cavitation below). With the
//! linear water EOS, m_w / rho_w(p) = A / (p + s), A = m_w K_w / rho_w0, s = K_w - p0, and
//! the air's volume is B / p, B = m_a R_a T; multiplied out, the closure is the quadratic
//! p^2 - beta p - gamma = 0 with beta = (A + B) / V - s and gamma = B s / V > 0, whose one
//! positive root is the pressure (the left side is strictly decreasing in p > 0, so it is
//! unique). It is taken in closed form, in whichever of the two equal expressions adds
//! positive terms only (`pressure_with_air`). Robustness as V -> 0: the caller passes V_eff =
//! max(V, V_floor) (V_floor a fixed fraction of the cell's mesh volume); the pressure is
//! clamped to p_max (a cell squeezed to nothing stays finite).
//!
//! Water may carry tension: a water-only cell follows the linear EOS down to p_floor, the
//! cavitation pressure (absolute, may be negative; water confined in micro-pores sustains tens
//! of MPa of tension). Pulled below it the water breaks: the cell cavitates, the rest of it is
//! vapour at VAPOUR_PRESSURE, and it stays cavitated (at the vapour pressure) until its water
//! fills it again at p >= VAPOUR_PRESSURE (`pressure_cavitating`, with the flag kept in the
//! fluid state). A cell holding any air has a positive pressure: its gas holds at least the
//! vapour pressure, so its bracket starts at VAPOUR_PRESSURE; an empty cell is vapour.

/// Fluid constants (SI).
#[derive(Clone, Copy, Debug)]
pub struct Eos {
    /// Water density at p0 (kg/m^3); default 998.2.
    pub rho_w0: f64,
    /// Water bulk modulus K_w (Pa); default 2.2e9.
    pub k_w: f64,
    /// Reference (atmospheric) pressure p0 (Pa); default 1e5.
    pub p0: f64,
    /// R_a T of air (J/kg = m^2/s^2); default 287.05 * 293.15.
    pub r_a_t: f64,
    /// Cavitation pressure (Pa, absolute): the lowest pressure of a water-only cell; may be
    /// negative (water in tension) but above p0 - K_w (where rho_w would vanish). Default
    /// `CAVITATION_PRESSURE`.
    pub p_floor: f64,
    /// Highest pressure (Pa) the closure returns; default 1e9.
    pub p_max: f64,
}

impl Default for Eos {
    fn default() -> Self {
        Eos { rho_w0: 998.2, k_w: 2.2e9, p0: 1e5, r_a_t: 287.05 * 293.15, p_floor: CAVITATION_PRESSURE, p_max: 1e9 }
    }
}

/// Vapour pressure of water at 20 C (Pa): the pressure of the void left in a cavitated cell.
pub const VAPOUR_PRESSURE: f64 = 2.34e3;

/// Default cavitation pressure (Pa, absolute): -28 MPa, the tensile strength of water measured
/// by Briggs (J. Appl. Phys. 21, 721, 1950; -277 atm at 10 C).
pub const CAVITATION_PRESSURE: f64 = -28.0e6;

impl Eos {
    /// Water density (kg/m^3) at p (Pa).
    #[inline]
    pub fn rho_w(&self, p: f64) -> f64 {
        self.rho_w0 * (1.0 + (p - self.p0) / self.k_w)
    }
    /// Air density (kg/m^3) at p (Pa).
    #[inline]
    pub fn rho_a(&self, p: f64) -> f64 {
        p / self.r_a_t
    }
    /// Fluid volume (m^3) the masses occupy at pressure p.
    #[inline]
    pub fn fluid_volume(&self, m_w: f64, m_a: f64, p: f64) -> f64 {
        m_w / self.rho_w(p) + m_a * self.r_a_t / p
    }
    /// Volume fractions (alpha_w, alpha_a) of a cell of volume v (m^3) at p.
    #[inline]
    pub fn fractions(&self, m_w: f64, m_a: f64, v: f64, p: f64) -> (f64, f64) {
        (m_w / (self.rho_w(p) * v), m_a * self.r_a_t / (p * v))
    }
    /// Compressibility c (1/Pa) of the cell content: alpha_w / K_w + (1 - alpha_w) / p
    /// (air, and any void left by cavitation, behave as an ideal gas at p; a void in water
    /// under tension is taken at the vapour pressure, so c stays positive).
    #[inline]
    pub fn compressibility(&self, alpha_w: f64, p: f64) -> f64 {
        let aw = alpha_w.clamp(0.0, 1.0);
        aw / self.k_w + (1.0 - aw) / p.max(VAPOUR_PRESSURE)
    }
    /// Pressure (Pa) closing m_w / rho_w(p) + m_a / rho_a(p) = v (v > 0), of a cell that was
    /// not cavitated: see `pressure_cavitating`.
    pub fn pressure(&self, m_w: f64, m_a: f64, v: f64) -> f64 {
        self.pressure_cavitating(m_w, m_a, v, false).0
    }

    /// Pressure (Pa) and cavitation flag of a cell whose flag was `cavitated`. A water-only
    /// cell: linear EOS p_lin; not cavitated: p_lin if p_lin >= p_floor, else it cavitates
    /// (VAPOUR_PRESSURE, true); cavitated: VAPOUR_PRESSURE until p_lin >= VAPOUR_PRESSURE
    /// (refilled). Cells with air, or empty, are never flagged.
    #[inline]
    pub fn pressure_cavitating(&self, m_w: f64, m_a: f64, v: f64, cavitated: bool) -> (f64, bool) {
        let hi0 = self.p_max;
        if m_a <= 0.0 {
            if m_w <= 0.0 {
                return (VAPOUR_PRESSURE, false);
            }
            // water only: explicit
            let p = self.p0 + self.k_w * (m_w / (self.rho_w0 * v) - 1.0);
            let refill = if cavitated { VAPOUR_PRESSURE } else { self.p_floor };
            return if p < refill { (VAPOUR_PRESSURE, true) } else { (p.min(hi0), false) };
        }
        (self.pressure_with_air(m_w, m_a, v), false)
    }

    /// Closure of a cell holding air (m_a > 0), clamped into [VAPOUR_PRESSURE, p_max]: the
    /// positive root of p^2 - beta p - gamma = 0 (module header). With D = beta^2 + 4 gamma
    /// the root is (beta + sqrt D) / 2 = 2 gamma / (sqrt D - beta); the first is taken for
    /// beta >= 0, the second for beta < 0, so that no difference of near-equal terms is formed
    /// after beta. beta = (A + B) / V - s itself cancels when A / V is near s (a nearly
    /// saturated cell), which is the conditioning of the problem: the closure's answer moves by
    /// K_w per unit of V - V_w. No iteration: a division by V, one of the constants K_w /
    /// rho_w0, one square root and at most one more division (the safeguarded Newton this
    /// replaces took 20-30 divisions per cell). Kept out of line: inlined, it made
    /// `pressure_cavitating` too large to inline into the local pass, whose water-only cells
    /// (every cell of a saturated run) then paid a call each.
    #[inline(never)]
    fn pressure_with_air(&self, m_w: f64, m_a: f64, v: f64) -> f64 {
        let (lo0, hi0) = (VAPOUR_PRESSURE, self.p_max);
        if m_w <= 0.0 {
            return (m_a * self.r_a_t / v).clamp(lo0, hi0);
        }
        let s = self.k_w - self.p0;
        let a = m_w * (self.k_w / self.rho_w0);
        let b = m_a * self.r_a_t;
        let inv_v = 1.0 / v;
        let beta = (a + b) * inv_v - s;
        let gamma = b * s * inv_v;
        let root = (beta * beta + 4.0 * gamma).sqrt();
        let p = if beta >= 0.0 { 0.5 * (beta + root) } else { 2.0 * gamma / (root - beta) };
        p.clamp(lo0, hi0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn closed_water_cell_rises_by_kw_dv_over_v() {
        let e = Eos::default();
        let v = 1e-12;
        let m = e.rho_w(e.p0) * v;
        for &s in &[1e-6, 1e-5, 1e-4] {
            let p = e.pressure(m, 0.0, v * (1.0 - s));
            // exact: p - p0 = K_w (1/(1-s) - 1) = K_w s (1 + s + ...)
            let dp = p - e.p0;
            assert!((dp - e.k_w * s).abs() < 1.01 * e.k_w * s * s + 1e-6 * e.k_w * s, "dp {dp} vs {}", e.k_w * s);
        }
    }

    #[test]
    fn air_cell_keeps_pv() {
        let e = Eos::default();
        let v = 2e-12;
        let m = e.rho_a(e.p0) * v;
        for &f in &[0.5, 0.9, 1.3, 2.0] {
            let p = e.pressure(0.0, m, v * f);
            assert!((p * v * f - e.p0 * v).abs() < 1e-12 * e.p0 * v);
        }
    }

    #[test]
    fn mixed_cell_obeys_closure() {
        let e = Eos::default();
        let v = 1e-12;
        for &aw in &[0.01, 0.3, 0.7, 0.99, 0.999999] {
            let mw = aw * v * e.rho_w(e.p0);
            let ma = (1.0 - aw) * v * e.rho_a(e.p0);
            assert!((e.pressure(mw, ma, v) - e.p0).abs() < 1e-9 * e.p0);
            for &f in &[0.5, 0.999, 1.001, 1.7] {
                let p = e.pressure(mw, ma, v * f);
                let res = e.fluid_volume(mw, ma, p) - v * f;
                if p > e.p_floor.max(VAPOUR_PRESSURE) && p < e.p_max {
                    assert!(res.abs() < 1e-12 * v, "aw {aw} f {f} residual {res}");
                }
            }
        }
        // squeezed to almost nothing: finite and clamped
        let p = e.pressure(0.5 * v * e.rho_w0, 0.5 * v * e.rho_a(e.p0), 1e-9 * v);
        assert!(p.is_finite() && p == e.p_max);
        // not enough fluid to fill the cell: it cavitates, the void is vapour
        assert_eq!(e.pressure_cavitating(0.1 * v * e.rho_w0, 0.0, v, false), (VAPOUR_PRESSURE, true));
        assert_eq!(e.pressure(0.0, 0.0, v), VAPOUR_PRESSURE);
    }

    /// The closed-form closure against bisection of the volume balance itself (200 halvings of
    /// [VAPOUR_PRESSURE, p_max]), over water fractions 1e-9 to 1 - 1e-9 at p0, cells squeezed
    /// or expanded 0.3 to 3 times, and cell volumes 1e-15 to 1e-9 m^3. The two agree to 1e-12
    /// of p plus what the balance's own rounding allows (a few ulps of V over |dV/dp|: a
    /// nearly saturated cell's pressure moves by K_w per unit of V - V_w).
    #[test]
    fn closure_is_the_root_of_the_volume_balance() {
        let e = Eos::default();
        let bisect = |mw: f64, ma: f64, v: f64| {
            let (mut lo, mut hi) = (VAPOUR_PRESSURE, e.p_max);
            for _ in 0..200 {
                let mid = 0.5 * (lo + hi);
                if e.fluid_volume(mw, ma, mid) > v { lo = mid } else { hi = mid }
            }
            0.5 * (lo + hi)
        };
        let mut worst: f64 = 0.0;
        let mut inside = 0;
        for v0 in [1e-15, 1e-12, 1e-9] {
            for aw in [1e-9, 1e-3, 0.1, 0.5, 0.9, 0.999, 1.0 - 1e-6, 1.0 - 1e-9] {
                let (mw, ma) = (aw * v0 * e.rho_w(e.p0), (1.0 - aw) * v0 * e.rho_a(e.p0));
                for f in [0.3, 0.7, 0.99, 0.9999, 1.0, 1.0001, 1.01, 1.5, 3.0] {
                    let v = v0 * f;
                    let (p, r) = (e.pressure(mw, ma, v), bisect(mw, ma, v));
                    let rw = e.rho_w(r);
                    let slope = mw * e.rho_w0 / (e.k_w * rw * rw) + ma * e.r_a_t / (r * r);
                    let tol = 1e-12 * r + 8.0 * f64::EPSILON * v / slope;
                    assert!((p - r).abs() <= tol, "aw {aw} f {f} v {v:e}: closed form {p} against bisection {r} (tol {tol:e})");
                    if r > VAPOUR_PRESSURE && r < e.p_max {
                        inside += 1;
                        worst = worst.max((p - r).abs() / r);
                    }
                }
            }
        }
        // most cases are real roots, not the clamps, and those agree closely
        assert!(inside >= 150, "only {inside} roots inside the bracket");
        assert!(worst < 1e-10, "largest relative difference {worst:e}");
        // expanded far: the air holds the vapour pressure at least; squeezed far: p_max
        let v = 1e-12;
        assert_eq!(e.pressure(1e-6 * v * e.rho_w0, 1e-9 * v * e.rho_a(e.p0), v), VAPOUR_PRESSURE);
        assert_eq!(e.pressure(0.99 * v * e.rho_w0, 0.01 * v * e.rho_a(e.p0), 1e-6 * v), e.p_max);
    }

    #[test]
    fn water_carries_tension_down_to_the_cavitation_pressure() {
        let e = Eos { p_floor: -30e6, ..Eos::default() };
        let v = 1e-12;
        let m = e.rho_w(e.p0) * v;
        // a 0.1 % expansion: p - p0 = K_w (1/1.001 - 1) = -2.198 MPa, in tension below zero
        let p = e.pressure(m, 0.0, v * 1.001);
        assert!((p - (e.p0 + e.k_w * (1.0 / 1.001 - 1.0))).abs() < 1e-6 * e.k_w * 1e-3, "p {p}");
        assert!(p < 0.0);
        // 2 % expansion would need -44 MPa: the water breaks and the cell holds vapour
        assert_eq!(e.pressure_cavitating(m, 0.0, v * 1.02, false), (VAPOUR_PRESSURE, true));
        // compressed back to a 1 % expansion (-22 MPa if it were intact): still cavitated
        assert_eq!(e.pressure_cavitating(m, 0.0, v * 1.01, true), (VAPOUR_PRESSURE, true));
        // refilled (water at p >= vapour pressure again): the linear EOS again, flag cleared
        let (p, c) = e.pressure_cavitating(m, 0.0, v * 0.999, true);
        assert!(!c && (p - (e.p0 + e.k_w * (1.0 / 0.999 - 1.0))).abs() < 1e-3, "p {p}");
        // the compressibility of a cavitated cell stays positive
        assert!(e.compressibility(0.98, e.p_floor) > 0.0);
        // any air keeps the pressure positive: the gas takes up the expansion
        let p = e.pressure(m, 1e-9 * e.rho_a(e.p0) * v, v * 1.02);
        assert!(p > 0.0 && p < e.p0, "p {p}");
    }
}
