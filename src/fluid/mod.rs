//! Pore fluid of mesofrac (SPEC.md section 5; issues 5 and 6). Self-contained: it only takes
//! plain slices from the DEM and depends on faer, spade, rayon and rkyv.
//!
//! # Stages (one file each)
//! - `mesh`: points on particle boundaries (spacing `MeshParams::spacing`), at contacts (one
//!   vertex when touching, the two surface points across a gap, the two circle intersections
//!   when overlapping) and on the plates; spade Delaunay (`bulk_load_stable`); triangles classed
//!   solid (all three vertices share an owner particle) or fluid; exact fluid area per triangle
//!   (triangle minus its exact intersections with the nearby disks); exterior = fluid triangles
//!   with circumradius > alpha connected to the convex hull through fluid edges (so enclosed
//!   macropores stay fluid).
//! - `network`: cells (`Triangle` or `Merged`), T2T and S2S channels with g = w^3 t / (12 L),
//!   wall vectors (owner, cell) for forces and volume rates; the `Network` SoA (rkyv).
//! - `permeability`: steady incompressible flow, kappa = Q mu L / (A dp), `calibrate_w0`.
//! - `remesh`: `needs_remesh` (pure function) and the conservative area-overlap `transfer`.
//! - `eos`: water / air equations of state and the per-cell pressure closure.
//! - `pressure`: `SpdSolver` (faer sparse Cholesky with symbolic reuse, or Jacobi CG with a
//!   warm start and a deterministic Cholesky fallback) and the pressure-step system.
//! - `transport`: explicit upwind phase transport with sub-steps.
//! - `forces`: fluid forces on particles and plates, cell volume rates.
//! - `state`: `FluidParams`, `FluidState` (the snapshot part) and the coupled step.
//! - `geom`: portable trigonometry (no libm, no FMA) and exact clipping kernels.
//! - `inertia` (issue 13): Reynolds, Forchheimer and Womersley numbers of the channel flows
//!   and the secant factor of the entrance/exit losses (`FluidParams::channel_loss`, default
//!   0 = cubic law).
//! - `lubrication` (issue 13): squeeze-film forces of the wet contact slits
//!   (`FluidParams::lubrication`, default off), added to the wall forces by the coupling.
//! - The depth of the fluid slab is `Network::thickness` (scene key `fluid.depth`, default the
//!   specimen thickness): volumes and conductances scale with it, pressures do not.
//!
//! # Coupled step (call once per DEM step, after the DEM has updated positions and the
//! mid-step velocities)
//! 1. remesh check: `state.needs_remesh(x, y, remesh_distance, broken_bonds, &fp)`; if due:
//!    `build_network(&packing, &params)` then `state.remesh(net, x, y, plates, broken, &fp)`
//!    (masses move by area overlap; volumes restart from the new mesh);
//! 2. `state.step(&mut solver, vx, vy, plate_vy, dt, &fp)`, which does in order:
//!    - every step (local, undrained): V += dt dV/dt with dV/dt = sum over wall vectors
//!      a(owner, cell) . v_owner; drained cells back to p0 (excess content leaves with the
//!      cell's mix, a deficit is filled with `fp.inflow`); closure p(m_w, m_a, V_eff);
//!    - every `fp.flow_interval`-th step (exchange, over h = time since the last one):
//!      fractions, compressibility c = alpha_w / K_w + (1 - alpha_w) / p, upwind mobility
//!      lambda = alpha_w / mu_w + alpha_a / mu_a; implicit pressure diffusion
//!      c_i V_i (p_i' - p_i) / h = -sum_j g_ij lambda_ij (p_i' - p_j'), drained cells fixed
//!      at p0; SPD, solved by Cholesky or CG (increment form, warm start); explicit upwind
//!      transport over h, split into sub-steps so that no cell loses more than `cfl` of a
//!      phase per sub-step; drained cells and closure again.
//!
//!    The split is first order (Lie); the exchange is implicit, so any interval is stable and
//!    the interval only sets the accuracy of the inter-cell relaxation (tested on one slit).
//! 3. `state.forces(&fp)` -> per-particle fx, fy (and plate forces) from (p - p0) on the
//!    wetted chords; add them to the DEM forces of the next step.
//!
//! `fluid_mass_error` for summary.json: `state.mass_error(initial_total_mass)`.
//! The permeability mode: `build_network` on the fixed particles, then
//! `permeability(&net, FlowAxis::X, dp, mu, &mut SpdSolver::new(), LinearSolver::Cholesky)`
//! and `calibrate_w0(&mut net, 4e-16, FlowAxis::X, ...)`.
//!
//! # Determinism
//! - Canonical order everywhere: vertices by (particle, angle index), then contacts, then plate
//!   points; triangles sorted by their vertex triple (counter-clockwise, smallest first), never
//!   spade's face order; merged cells numbered by their smallest triangle; channels sorted by
//!   (cell_a, cell_b, kind, contact); walls by (owner, cell) with stable sorts.
//! - Parallel work (rayon) only computes per-item values that are collected in order (loops
//!   over fewer than `PAR_MIN` items run serially, with the same results); every
//!   floating-point sum runs serially in the stored order (gathers via CSR lists, one output
//!   per task); CG dot products use fixed chunks of 4096; no float atomics, no HashMap.
//! - No platform sin/cos/atan2: `geom` uses series with basic IEEE arithmetic; no mul_add.
//! - The Cholesky uses faer's fixed ordering; the CG start vector (`dp_warm`) is part of the
//!   state; the CG -> Cholesky fallback depends only on the iteration count.
//! - `FluidState` (rkyv, only u32/u64/f64 and Vecs of them) holds everything fluid that
//!   influences the next step; `SpdSolver` is only a cache (results do not depend on it).
//! - Mesh and flow states are tested bit-identical with 1 and 3 thread pools.
pub mod eos;
pub mod forces;
pub mod geom;
pub mod inertia;
pub mod lubrication;
pub mod mesh;
pub mod network;
pub mod params;
pub mod permeability;
pub mod pressure;
pub mod remesh;
pub mod state;
pub mod step;
pub mod transport;

#[cfg(test)]
pub mod testutil;

/// Loops over fewer items than this run serially: on small networks rayon's wake-up cost
/// exceeds the work. Only per-item loops are switched (each item computed the same way and
/// collected in order), so the results do not depend on it.
pub(crate) const PAR_MIN: usize = 8192;

/// True when a loop over n items runs in parallel: n >= PAR_MIN and the pool has more than one
/// thread (on one thread the serial loop does the same work without rayon's bookkeeping).
/// Only loops whose results do not depend on it are switched.
#[inline]
pub(crate) fn parallel(n: usize) -> bool {
    n >= PAR_MIN && rayon::current_num_threads() > 1
}

/// `out = (0..n).map(f).collect()` into an existing vector (its allocation is reused), in
/// parallel (ordered) when `parallel(n)`.
pub(crate) fn map_into<T: Send, F: Fn(usize) -> T + Sync + Send>(out: &mut Vec<T>, n: usize, f: F) {
    use rayon::prelude::*;
    out.clear();
    if parallel(n) {
        out.par_extend((0..n).into_par_iter().map(f));
    } else {
        out.extend((0..n).map(f));
    }
}

pub use eos::Eos;
pub use forces::{fluid_forces, volume_rates, FluidForces};
pub use mesh::{build_mesh, Mesh, MeshParams, Packing};
pub use network::{build_network, network_from_mesh, update_geometry, Network, NetworkParams, PoreModel, CHANNEL_S2S, CHANNEL_T2T};
pub use permeability::{calibrate_w0, permeability, FlowAxis, PermeabilityResult};
pub use pressure::{LinearSolver, SolveInfo, SpdSolver};
pub use remesh::{transfer, transfer_weights};
pub use params::{Boundary, FluidParams, Phases};
pub use state::FluidState;
pub use step::{StepInfo, StepScratch};
