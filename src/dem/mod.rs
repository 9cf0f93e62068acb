//! The DEM stages of a step, one module each: contact-list rebuild (`collide`), the bond and
//! contact force kernel (`contacts`), the per-particle force gather with plates (`gather`), rigid
//! clumps (`clumps`), damping and leapfrog (`integrate`), plate motion and the stress monitor
//! (`loading`), and the stable time step (`timestep`).
//!
//! Determinism (ARCHITECTURE.md, determinism): every parallel loop writes per-item results into its own slot;
//! floating-point reductions are done in fixed chunks of `chunks::DEM` items (`crate::chunks`),
//! combined serially in chunk order, so results never depend on the number of threads.

pub mod bodies;
pub mod clumps;
pub mod collide;
pub mod contacts;
pub mod gather;
pub mod integrate;
pub mod law;
pub mod loading;
pub mod monitor;
pub mod timestep;

/// Free velocity components (m/s, rad/s) smaller than this in magnitude are set to zero after
/// each update (`flush_tiny`).
pub const TINY_VELOCITY: f64 = 1e-100;

/// `v`, or 0 when |v| < `TINY_VELOCITY`. Ahead of a stress wave the explicit scheme carries a
/// precursor that decays by orders of magnitude from one particle layer to the next; without
/// this floor it runs down through the subnormal range (below 2.2e-308), where x86 arithmetic
/// is many times slower: on the reference specimen at steps 100-200, while the loading wave
/// crosses it, the contact kernel took 624 us a step instead of 352 and the integrate pass 993
/// instead of 415 (`mesofrac run --profile`, per-chunk spans). A velocity this small does not
/// move a coordinate of normal size (dt v is far below its last place; an angle that starts at
/// 0 does change, by 1e-100 rad), and the forces it would make are 90 orders below the
/// loading's. The floor applies to free particles and clump bodies (clump members' velocities
/// follow from their clump's). A select, not a branch; NaN passes through (and is caught by
/// the state checks).
#[inline(always)]
pub fn flush_tiny(v: f64) -> f64 {
    if v.abs() < TINY_VELOCITY { 0.0 } else { v }
}

/// Sign that is 0 for +-0 (YADE's Mathr::Sign), so damping never depends on the sign of zero.
#[inline(always)]
pub fn sign(x: f64) -> f64 {
    // branch-free: the sign of F v is unpredictable, a branch would mispredict half the time
    (x > 0.0) as u8 as f64 - (x < 0.0) as u8 as f64
}
