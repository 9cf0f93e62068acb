//! Hot per-particle kinematics packed into one cache line each (scratch, not state).
//!
//! The force kernel reads both particles of every interaction at random; reading x, y, v, w, r
//! from six separate arrays costs six cache misses per particle, one 64-byte `Body` costs one.
//! The pack is derived data: rebuilt from the state whenever the pipeline's scratch is invalid,
//! and kept current by the stages that move particles (integrate, clumps). The SoA state stays
//! the single source of truth; the pack holds the same bits.

use crate::state::Particles;
use rayon::prelude::*;

/// Kinematics of one particle for the force kernel.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
#[repr(C, align(64))]
pub struct Body {
    /// Centre [m].
    pub x: f64,
    pub y: f64,
    /// Half-step velocities [m/s], [rad/s].
    pub vx: f64,
    pub vy: f64,
    pub omega: f64,
    /// Radius [m].
    pub r: f64,
    /// 1 / mass [1/kg].
    pub inv_m: f64,
    /// 1 / moment of inertia [1/(kg m^2)].
    pub inv_i: f64,
}

/// Packs the particles' kinematics.
pub fn pack(p: &Particles, out: &mut Vec<Body>) {
    out.resize(p.len(), Body::default());
    out.par_iter_mut().enumerate().for_each(|(q, b)| {
        *b = Body { x: p.x[q], y: p.y[q], vx: p.vx[q], vy: p.vy[q], omega: p.omega[q], r: p.radius[q], inv_m: 1.0 / p.mass[q], inv_i: 1.0 / p.inertia[q] };
    });
}
