//! Pore fluid of mesofrac (docs/model.md section 5; issues 5, 6 and 10). Self-contained: it takes
//! plain slices from the DEM and depends on faer, spade, rayon, rkyv and libm, and on the
//! crate's leaf modules `csr`, `chunks` and `spans` only (the last marks the chunks of its
//! parallel loops in a profile, `mesofrac run --profile`).
//!
//! # Stages (one file each)
//! - `mesh`: constrained Delaunay triangulation (spade) of the particle centres, every DEM
//!   contact a constraint edge, plus plate vertices; the exterior removed by a flood from the
//!   hull across gaps wider than `MeshParams::alpha`. One vertex per particle, so a rebuild is
//!   one triangulation of n points.
//! - `network`: cells (`PoreModel::Merged`: a face of the contact graph, one pore; or
//!   `Triangle`), reservoir cells for drained outline sides, S2S channels across contacts and
//!   T2T channels across free edges with g = w^3 t / (12 L); the fluid area of a triangle in
//!   closed form (triangle minus its corner sectors); wall vectors (corner arc chords, plate
//!   edges, edge sweeps) that give both the exact volume rate dV/dt = sum a . v and the
//!   pressure forces; `update_geometry` keeps them on the moving particles between rebuilds.
//! - `remesh`: the rebuild criterion (`topology_changed`: collapsed triangle, separated or new
//!   contact) and the transfer to a new network (triangles matched by vertex triple, else exact
//!   polygon clipping), masses and volumes moved together so cell pressures stay continuous.
//! - `eos`: water / air equations of state and the per-cell pressure closure.
//! - `pressure`: the pressure system assembled in CSR row order, `SpdSolver` (CG with Jacobi
//!   or block-Jacobi preconditioning, warm start (the last two increments extrapolated),
//!   fixed-chunk reductions; or faer's sparse
//!   Cholesky with symbolic reuse, sequential, as an explicit option).
//! - `transport`: upwind phase transport, explicit in every cell that loses at most half a
//!   phase, backward Euler in the others (visited in upwind, Kahn, order).
//! - `forces`: fluid forces on particles and plates and per-cell volume rates.
//! - `params`: `FluidParams` (the scene's fluid keys in SI units); `state`: `FluidState` (the
//!   snapshot part); `step`: the coupled step and its `StepScratch` (owned by the pipeline).
//! - `geom`: portable trigonometry (`libm`'s atan2, not the platform's) and exact clipping kernels.
//! - `inertia` (issue 13): Reynolds, Forchheimer and Womersley numbers of the channel flows
//!   and the secant factor of the entrance/exit losses (`FluidParams::channel_loss`, default
//!   0 = cubic law).
//! - `lubrication` (issue 13): squeeze-film forces of the wet contact slits
//!   (`FluidParams::lubrication`, default off), added to the wall forces by the coupling.
//! - `capillary` (issue 13): meniscus forces of the slits whose cells hold water and gas
//!   (`FluidParams::capillary`, default off), added to the wall forces by the coupling.
//! - The depth of the fluid slab is `Network::thickness` (scene key `fluid.depth`, default the
//!   specimen thickness): volumes and conductances scale with it, pressures do not.
//!
//! # Coupled step (once per DEM step, after the DEM moved the particles; `step`)
//! 1. every `remesh_check_interval` steps: `update_geometry`, then the rebuild criterion; if due,
//!    `build_network` and `FluidState::remesh` (masses and volumes transferred);
//! 2. `FluidState::step`: a local pass every step (V += dt dV/dt; drained cells back to p0;
//!    closure p(m_w, m_a, V_eff)) and an exchange every `flow_interval` steps over the time since
//!    the last one (implicit pressure diffusion c_i V_i (p_i' - p_i) / h = -sum_j T_ij (p_i' -
//!    p_j'), upwind transport, closure). The exchange is implicit, so the pore fluid sets no
//!    bound on the time step: a wet run uses the DEM's dt;
//! 3. `FluidState::forces`: (p - p0) on the wall vectors, added to the next DEM step's forces.
//!
//! `fluid_mass_error` for summary.json: `state.mass_error(initial_total_mass)`.
//! The permeability mode: `build_network` on the fixed particles, then `permeability` and
//! `calibrate_w0`.
//!
//! # Determinism
//! - Canonical order everywhere: triangles counter-clockwise with the smallest vertex first,
//!   sorted by vertex triple (never spade's face order); cells numbered by their smallest
//!   triangle; channels sorted by (cell_a, cell_b, kind, key); walls by (owner, cell).
//! - Parallel work (rayon) computes per-item values collected in order (loops under `PAR_MIN`
//!   items, or on a one-thread pool, run serially with the same results); floating-point sums
//!   run serially in stored order or over fixed chunks (`crate::chunks`, `chunks::FLUID` rows)
//!   combined in chunk order; no float atomics, no HashMap order.
//! - No code chosen at run time by CPU features reaches the hashed state under the default CG
//!   solver (tests/portable_bits.rs replays the wet golden run on emulated CPUs without AVX);
//!   the Cholesky option runs faer with `Par::Seq` and is recorded in run.json
//!   (`pressure_solver`, `tied_to_cpu_type`). No platform sin/cos/atan2 (`geom` calls `libm`); no mul_add.
//! - `FluidState` (rkyv) holds everything fluid that influences the next step, including the CG
//!   warm start (the last two pressure increments); `StepScratch` and `SpdSolver` are caches (results do not depend on them).
//! - Mesh and flow states are tested bit-identical with 1 and 3 thread pools.
pub mod capillary;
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

/// `(a[i], b[i]) = f(i, b[i])` for i in 0..n: [`map_into`] for two outputs made in one pass,
/// the second from its own old value (each vector resized to n, its allocation reused; an
/// item past the old length starts at its default), in fixed chunks, in parallel when
/// `parallel(n)`, each chunk marked `name` in a profile (`crate::spans`). Each item is
/// computed alone, so the results do not depend on it.
pub(crate) fn map_pair_into<A, B, F>(name: &'static str, a: &mut Vec<A>, b: &mut Vec<B>, n: usize, f: F)
where
    A: Send + Clone + Default,
    B: Send + Clone + Default,
    F: Fn(usize, &B) -> (A, B) + Sync,
{
    a.resize(n, A::default());
    b.resize(n, B::default());
    crate::chunks::map(parallel(n), crate::chunks::FLUID, (&mut a[..], &mut b[..]), |k, (ac, bc)| {
        let _span = crate::spans::chunk(name, k);
        for (i, (x, y)) in ac.iter_mut().zip(bc.iter_mut()).enumerate() {
            (*x, *y) = f(k * crate::chunks::FLUID + i, y);
        }
    });
}

/// `out = (0..n).map(f).collect()` into an existing vector (its allocation is reused), in
/// fixed chunks, in parallel when `parallel(n)`, each chunk marked `name` in a profile. Each
/// item is computed alone, so the results do not depend on it. (Fixed chunks rather than
/// rayon's `par_extend`, which had no chunk for a profile to mark; the two measured the same.)
pub(crate) fn map_into<T: Send + Clone + Default, F: Fn(usize) -> T + Sync>(name: &'static str, out: &mut Vec<T>, n: usize, f: F) {
    // a shorter vector is first extended with defaults (a longer one cut); every item is then
    // overwritten
    out.resize(n, T::default());
    crate::chunks::map(parallel(n), crate::chunks::FLUID, &mut out[..], |k, chunk| {
        let _span = crate::spans::chunk(name, k);
        for (i, x) in chunk.iter_mut().enumerate() {
            *x = f(k * crate::chunks::FLUID + i);
        }
    });
}

pub use eos::Eos;
pub use forces::{FluidForces, fluid_forces, volume_rates};
pub use mesh::{Mesh, MeshParams, Packing, build_mesh};
pub use network::{CHANNEL_S2S, CHANNEL_T2T, Network, NetworkParams, PoreModel, build_network, network_from_mesh, update_geometry};
pub use params::{Boundary, Distribution, FluidParams, Inflow, Phases};
pub use permeability::{FlowAxis, PermeabilityResult, calibrate_w0, permeability};
pub use pressure::{LinearSolver, SolveInfo, SpdSolver};
pub use remesh::{TriangleKeys, transfer, transfer_weights, triangle_keys};
pub use state::FluidState;
pub use step::{ApertureScratch, StepInfo, StepScratch};
