//! Aggregate shapes: smooth star-shaped outlines and grading curves.

use super::*;

/// Grading curve of the aggregate (passing area fraction against diameter).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Grading {
    /// Fuller curve: passing fraction P(d) = sqrt(d / d_max).
    Fuller,
    /// Linear curve P(d) = d / d_max: equal aggregate area per unit of diameter.
    Uniform,
}

impl Grading {
    /// Passing fraction P(d) of the full curve (before truncation to [d_min, d_max]).
    pub fn passing(self, d: f64, d_max: f64) -> f64 {
        match self {
            Grading::Fuller => (d / d_max).sqrt(),
            Grading::Uniform => d / d_max,
        }
    }
}

/// Irregular star-shaped aggregate: boundary radius R(phi) = r0 * (1 + sum_k a_k cos(k*phi + p_k)),
/// k = 2..=6 (`amp[k-2]`, `phase[k-2]`), amplitudes seeded and small enough that the shape is
/// smooth and R > 0.5 r0. Centre `(x, y)` and `r0` in m, phases in rad.
/// Its size ("diameter") is the diameter of the circle of equal area, [`Aggregate::diameter`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Aggregate {
    pub x: f64,
    pub y: f64,
    pub r0: f64,
    pub amp: [f64; 5],
    pub phase: [f64; 5],
}

impl Aggregate {
    /// Random shape of equal-area diameter `d` centred at the origin (10 draws from the stream).
    pub(super) fn random(d: f64, rng: &mut Pcg64) -> Aggregate {
        let mut amp = [0.0; 5];
        let mut phase = [0.0; 5];
        for k in 0..5 {
            amp[k] = AMP_MAX[k] * rng.random::<f64>();
            phase[k] = TAU * rng.random::<f64>();
        }
        let s2: f64 = amp.iter().map(|a| a * a).sum();
        Aggregate { x: 0.0, y: 0.0, r0: 0.5 * d / (1.0 + 0.5 * s2).sqrt(), amp, phase }
    }

    /// Boundary radius R(phi) in m (phi in rad, measured from +x, counter-clockwise).
    pub fn radius_at(&self, phi: f64) -> f64 {
        let mut s = 1.0;
        for k in 0..5 {
            s += self.amp[k] * libm::cos((k + 2) as f64 * phi + self.phase[k]);
        }
        self.r0 * s
    }

    /// Lower and upper bounds of R from the amplitudes: r0 (1 -+ sum |a_k|).
    pub(super) fn radius_bounds(&self) -> (f64, f64) {
        let s: f64 = self.amp.iter().map(|a| a.abs()).sum();
        (self.r0 * (1.0 - s), self.r0 * (1.0 + s))
    }

    /// True if (x, y) lies inside or on the boundary (angle via `libm::atan2`).
    pub fn contains(&self, x: f64, y: f64) -> bool {
        let (dx, dy) = (x - self.x, y - self.y);
        let rho2 = dx * dx + dy * dy;
        let (lo, hi) = self.radius_bounds();
        if rho2 <= lo * lo {
            return true;
        }
        if rho2 > hi * hi {
            return false;
        }
        let r = self.radius_at(libm::atan2(dy, dx));
        rho2 <= r * r
    }

    /// max over phi of R(phi), in m, to round-off (rounded up by 1e-12 relative, so that it bounds
    /// every `radius_at` value). About 1-2 us: hoist it out of per-particle loops.
    ///
    /// Method: R/r0 = 1 + sum_k (c_k cos k phi - s_k sin k phi) is sampled at 32 angles; an interval
    /// can hold the maximum only if its larger end value plus M h²/8 (M = sum k² |a_k| bounds
    /// |R''|/r0) reaches the best sample; such intervals are bisected until R' changes sign from +
    /// to - across them, and that root of R' is found by safeguarded Newton.
    pub fn bounding_radius(&self) -> f64 {
        let h = Harmonics::new(self);
        const N: usize = 32;
        let step = TAU / N as f64;
        // Sample angles by rotation (error ~N ulp; the samples only bracket, values that count are
        // re-evaluated directly).
        let (w_re, w_im) = (libm::cos(step), libm::sin(step));
        let (mut z_re, mut z_im) = (1.0, 0.0);
        let mut samples: Vec<(f64, f64, f64)> = Vec::with_capacity(N + 1);
        for _ in 0..=N {
            samples.push(h.eval_z(z_re, z_im));
            (z_re, z_im) = (z_re * w_re - z_im * w_im, z_re * w_im + z_im * w_re);
        }
        let mut best = samples.iter().map(|v| v.0).fold(f64::NEG_INFINITY, f64::max);
        for i in 0..N {
            let (l, u) = (i as f64 * step, (i + 1) as f64 * step);
            h.refine(l, u, samples[i], samples[i + 1], 0, &mut best);
        }
        self.r0 * best * (1.0 + 1e-12)
    }

    /// Area in m²: 0.5 * integral R² dphi = pi r0² (1 + 0.5 sum a_k²) (exact: the harmonics are
    /// orthogonal and all of order >= 2).
    pub fn area(&self) -> f64 {
        let s2: f64 = self.amp.iter().map(|a| a * a).sum();
        PI * self.r0 * self.r0 * (1.0 + 0.5 * s2)
    }

    /// Size of the aggregate: diameter of the circle of equal area, in m.
    pub fn diameter(&self) -> f64 {
        2.0 * (self.area() / PI).sqrt()
    }

    /// `n` boundary points (absolute coordinates, m) at phi = 2 pi i / n, counter-clockwise.
    pub fn outline(&self, n: usize) -> Vec<(f64, f64)> {
        (0..n)
            .map(|i| {
                let phi = TAU * i as f64 / n as f64;
                let r = self.radius_at(phi);
                (self.x + r * libm::cos(phi), self.y + r * libm::sin(phi))
            })
            .collect()
    }
}

/// R(phi) / r0 = 1 + sum_k (c_k cos k phi - s_k sin k phi) with its derivatives, for the maximum
/// search of [`Aggregate::bounding_radius`].
pub(super) struct Harmonics {
    c: [f64; 5],
    s: [f64; 5],
    /// sum k² |a_k|: bound on |R''| / r0.
    m2: f64,
}

impl Harmonics {
    pub(super) fn new(a: &Aggregate) -> Harmonics {
        let mut h = Harmonics { c: [0.0; 5], s: [0.0; 5], m2: 0.0 };
        for k in 0..5 {
            h.c[k] = a.amp[k] * libm::cos(a.phase[k]);
            h.s[k] = a.amp[k] * libm::sin(a.phase[k]);
            h.m2 += ((k + 2) * (k + 2)) as f64 * a.amp[k].abs();
        }
        h
    }

    /// (R/r0, R'/r0, R''/r0) at phi.
    pub(super) fn eval(&self, phi: f64) -> (f64, f64, f64) {
        self.eval_z(libm::cos(phi), libm::sin(phi))
    }

    /// (R/r0, R'/r0, R''/r0) at the angle whose (cos, sin) is (z_re, z_im).
    pub(super) fn eval_z(&self, z_re: f64, z_im: f64) -> (f64, f64, f64) {
        // z^2 .. z^6 by complex multiplication.
        let (mut re, mut im) = (z_re * z_re - z_im * z_im, 2.0 * z_re * z_im);
        let (mut f, mut d1, mut d2) = (1.0, 0.0, 0.0);
        for k in 0..5 {
            let kf = (k + 2) as f64;
            let v = self.c[k] * re - self.s[k] * im;
            f += v;
            d1 -= kf * (self.c[k] * im + self.s[k] * re);
            d2 -= kf * kf * v;
            let t = re * z_re - im * z_im;
            im = re * z_im + im * z_re;
            re = t;
        }
        (f, d1, d2)
    }

    /// Raises `best` to the maximum of f on [l, u] if that can exceed it (end values given).
    pub(super) fn refine(&self, l: f64, u: f64, fl: (f64, f64, f64), fu: (f64, f64, f64), depth: u32, best: &mut f64) {
        let w = u - l;
        if fl.0.max(fu.0) + self.m2 * w * w / 8.0 <= *best {
            return;
        }
        if fl.1 > 0.0 && fu.1 < 0.0 {
            // f' falls from + to - : a maximum inside. Safeguarded Newton on f'.
            let (mut a, mut b) = (l, u);
            let mut x = 0.5 * (l + u);
            for _ in 0..100 {
                let v = self.eval(x);
                *best = best.max(v.0);
                if v.1 > 0.0 {
                    a = x;
                } else {
                    b = x;
                }
                let newton = if v.2 < 0.0 { x - v.1 / v.2 } else { f64::NAN };
                let next = if newton > a && newton < b { newton } else { 0.5 * (a + b) };
                if (next - x).abs() <= 1e-15 * (1.0 + x.abs()) || b - a <= 1e-15 {
                    break;
                }
                x = next;
            }
            *best = best.max(self.eval(x).0);
            return;
        }
        if depth >= 12 {
            // Interval of 2^-12 of a sample step: the bound itself is round-off close.
            *best = best.max(fl.0.max(fu.0) + self.m2 * w * w / 8.0);
            return;
        }
        let mid = 0.5 * (l + u);
        let fm = self.eval(mid);
        *best = best.max(fm.0);
        self.refine(l, mid, fl, fm, depth + 1, best);
        self.refine(mid, u, fm, fu, depth + 1, best);
    }
}
