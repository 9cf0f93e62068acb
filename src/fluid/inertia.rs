//! How much the fluid's inertia matters in the channels (issue 13, hypothesis 1): Reynolds,
//! Forchheimer and Womersley numbers of the channel flows, from the model's own pressures.
//! Diagnostics only: nothing here reaches the state.
//!
//! The cubic law drops the fluid's inertia. For a slit of aperture w, length L, mean speed u,
//! density rho and viscosity mu (per unit depth, Poiseuille: dp_visc = 12 mu L u / w^2):
//! - Reynolds number Re = rho u w / mu (the fracture-flow convention, Zimmerman, Al-Yaarubi,
//!   Pain and Grattoni, Int. J. Rock Mech. Min. Sci. 41, 384 (2004); the cubic law departs
//!   by 10 % from the measured flow at Re of order 10 in rough fractures there).
//! - Convective inertia of a uniform slit vanishes in fully developed flow; what remains are
//!   the entrance and exit losses (developing flow, contraction, expansion), K rho u^2 / 2 with
//!   K of order 1 (K = 0.674 for the developing flow between parallel plates, Shah and London,
//!   Laminar Flow Forced Convection in Ducts, 1978, plus about 0.5 for a sudden contraction
//!   and 1 for the expansion). Their ratio to the viscous drop is the Forchheimer number
//!   Fo = (K rho u^2 / 2) / (12 mu L u / w^2) = K Re w / (24 L).
//! - Transient inertia: the Womersley number Wo = (w / 2) sqrt(omega rho / mu), omega the
//!   angular frequency of the flow's change; Wo^2 < 1 means the velocity profile settles
//!   (viscous diffusion across the gap, time w^2 / (4 nu)) faster than the flow changes, so the
//!   quasi-steady cubic law holds.

use super::network::CHANNEL_S2S;
use super::params::FluidParams;
use super::state::FluidState;

/// Loss coefficient K of the entrance and exit of a slit (developing flow 0.674, sudden
/// contraction about 0.5, sudden expansion 1), the value the estimates use.
pub const SLIT_LOSS_COEFFICIENT: f64 = 2.2;

/// Reynolds number rho u w / mu of a slit flow of mean speed u (m/s), aperture w (m).
#[inline]
pub fn reynolds(rho: f64, u: f64, w: f64, mu: f64) -> f64 {
    rho * u.abs() * w / mu
}

/// Forchheimer number K Re w / (24 L): the entrance and exit losses K rho u^2 / 2 over the
/// viscous drop 12 mu L u / w^2 of a slit of aperture w and length L (m).
#[inline]
pub fn forchheimer(re: f64, w: f64, l: f64, k: f64) -> f64 {
    k * re * w / (24.0 * l)
}

/// Womersley number (w / 2) sqrt(omega rho / mu) of a slit flow changing at angular frequency
/// omega (1/s).
#[inline]
pub fn womersley(w: f64, omega: f64, rho: f64, mu: f64) -> f64 {
    0.5 * w * (omega.abs() * rho / mu).sqrt()
}

/// Secant factor f in (0, 1] of a slit's cubic-law conductance when the entrance and exit
/// losses are added (scene key `fluid.channel_loss`): with dp = a u + b u^2 (a = 12 mu L / w^2 the
/// Poiseuille resistance per speed, b = K rho / 2), the speed a pressure drop dp drives is
/// u = f dp / a, f = 2 / (1 + sqrt(1 + 4 Fo_v)), where Fo_v = b (dp / a) / a is the
/// Forchheimer number of the cubic-law speed dp / a (`forchheimer` of that speed).
#[inline]
pub fn forchheimer_factor(fo_v: f64) -> f64 {
    2.0 / (1.0 + (1.0 + 4.0 * fo_v.max(0.0)).sqrt())
}

/// Inertia numbers of one channel flow.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ChannelFlow {
    /// Volumetric flux (m^3/s, >= 0), mean speed (m/s), aperture and length (m).
    pub q: f64,
    pub u: f64,
    pub w: f64,
    pub l: f64,
    /// Density and viscosity of the upwind mix (kg/m^3, Pa s).
    pub rho: f64,
    pub mu: f64,
    pub re: f64,
    pub fo: f64,
    /// S2S (a contact slit or crack) or T2T.
    pub s2s: bool,
}

/// Summary of the channel inertia of a fluid state.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct InertiaSummary {
    /// Channels that flow.
    pub flowing: usize,
    /// Largest Reynolds and Forchheimer numbers, and the aperture (m) of the channel with the
    /// largest Reynolds number.
    pub max_re: f64,
    pub max_fo: f64,
    pub w_at_max_re: f64,
    /// Flux-weighted mean Forchheimer number (sum q Fo / sum q) and the share of the total flux
    /// carried by channels with Fo > 0.1.
    pub flux_weighted_fo: f64,
    pub flux_share_fo_above_0_1: f64,
    /// Total flux (m^3/s).
    pub total_q: f64,
}

impl FluidState {
    /// The flow of every channel at the current pressures (upwind mix, cubic law), in channel
    /// order.
    pub fn channel_flows(&self, fp: &FluidParams) -> Vec<ChannelFlow> {
        let net = &self.network;
        let e = fp.eos;
        let (p, wm, am, v, fl) = (&self.pressure, &self.water_mass, &self.air_mass, &self.volume, &self.volume_floor);
        (0..net.n_channels())
            .map(|k| {
                let [a, b] = net.channel_cells[k];
                let (a, b) = (a as usize, b as usize);
                let up = if p[a] >= p[b] { a } else { b };
                let (aw, aa) = e.fractions(wm[up], am[up], v[up].max(fl[up]), p[up]);
                let (aw, aa) = (aw.clamp(0.0, 1.0), aa.clamp(0.0, 1.0));
                let lambda = aw / fp.mu_w + aa / fp.mu_a;
                let rho = aw * e.rho_w(p[up]) + aa * e.rho_a(p[up]);
                let w = net.channel_width[k];
                let l = net.channel_length[k];
                let q = net.channel_conductance[k] * lambda * (p[a] - p[b]).abs();
                let u = if w > 0.0 { q / (w * net.thickness) } else { 0.0 };
                let mu = if lambda > 0.0 { 1.0 / lambda } else { fp.mu_w };
                let re = reynolds(rho, u, w, mu);
                let fo = if l > 0.0 { forchheimer(re, w, l, SLIT_LOSS_COEFFICIENT) } else { 0.0 };
                ChannelFlow { q, u, w, l, rho, mu, re, fo, s2s: net.channel_kind[k] == CHANNEL_S2S }
            })
            .collect()
    }

    /// Summary of `channel_flows` (reservoir channels included: the outline drains through
    /// them).
    pub fn inertia_summary(&self, fp: &FluidParams) -> InertiaSummary {
        summarize(&self.channel_flows(fp))
    }
}

/// Summary of a list of channel flows (serial sums in list order).
pub fn summarize(flows: &[ChannelFlow]) -> InertiaSummary {
    let mut s = InertiaSummary::default();
    let (mut qfo, mut q_hi) = (0.0, 0.0);
    for f in flows {
        if f.q <= 0.0 {
            continue;
        }
        s.flowing += 1;
        s.total_q += f.q;
        qfo += f.q * f.fo;
        if f.fo > 0.1 {
            q_hi += f.q;
        }
        if f.re > s.max_re {
            s.max_re = f.re;
            s.w_at_max_re = f.w;
        }
        s.max_fo = s.max_fo.max(f.fo);
    }
    if s.total_q > 0.0 {
        s.flux_weighted_fo = qfo / s.total_q;
        s.flux_share_fo_above_0_1 = q_hi / s.total_q;
    }
    s
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn numbers_of_a_poiseuille_slit() {
        // water in a 10 um slit, 0.4 mm long, 1 MPa: u = w^2 dp / (12 mu L) = 20.83 m/s
        let (w, l, mu, rho, dp): (f64, f64, f64, f64, f64) = (10e-6, 0.4e-3, 1e-3, 1000.0, 1e6);
        let u = w * w * dp / (12.0 * mu * l);
        assert!((u - 20.833333333333332).abs() < 1e-12);
        let re = reynolds(rho, u, w, mu);
        assert!((re - 208.33333333333331).abs() < 1e-9);
        // Fo = K Re w / (24 L) equals the loss K rho u^2 / 2 over the viscous drop dp
        let fo = forchheimer(re, w, l, 2.0);
        assert!((fo - 2.0 * 0.5 * rho * u * u / dp).abs() < 1e-12 * fo, "{fo}");
        // Womersley: Wo^2 = omega w^2 / (4 nu); at omega = 4 nu / w^2 it is 1
        let omega = 4.0 * (mu / rho) / (w * w);
        assert!((womersley(w, omega, rho, mu) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn forchheimer_factor_solves_the_quadratic_drop() {
        // water, 5 um slit, 0.4 mm: for each dp the speed u = f dp / a must give a u + b u^2 = dp
        let (w, l, mu, rho, k): (f64, f64, f64, f64, f64) = (5e-6, 0.4e-3, 1e-3, 998.2, 2.2);
        let a = 12.0 * mu * l / (w * w);
        let b = 0.5 * k * rho;
        for dp in [1e2, 1e5, 1e6, 3e7] {
            let uv = dp / a;
            let fo = forchheimer(reynolds(rho, uv, w, mu), w, l, k);
            assert!((fo - b * uv / a).abs() < 1e-12 * fo);
            let u = forchheimer_factor(fo) * uv;
            assert!((a * u + b * u * u - dp).abs() < 1e-12 * dp, "dp {dp}: {} ", a * u + b * u * u);
        }
        assert_eq!(forchheimer_factor(0.0), 1.0);
        // strong inertia: u -> sqrt(dp / b), f -> 1 / sqrt(Fo)
        let f = forchheimer_factor(1e8);
        assert!((f - 1e-4).abs() < 1e-8);
    }

    #[test]
    fn summary_weights_by_flux() {
        let f = |q: f64, fo: f64, re: f64, w: f64| ChannelFlow { q, fo, re, w, ..Default::default() };
        let s = summarize(&[f(1.0, 0.0, 1.0, 1e-6), f(3.0, 0.4, 50.0, 5e-6), f(0.0, 9.0, 99.0, 1.0)]);
        assert_eq!(s.flowing, 2);
        assert_eq!(s.max_re, 50.0);
        assert_eq!(s.w_at_max_re, 5e-6);
        assert!((s.flux_weighted_fo - 0.3).abs() < 1e-15);
        assert!((s.flux_share_fo_above_0_1 - 0.75).abs() < 1e-15);
    }
}
