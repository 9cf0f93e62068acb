//! mesofrac: 2D mesoscale DEM of concrete under dynamic uniaxial compression, optionally coupled
//! to a compressible two-phase pore-fluid network; every run bit-reproducible.
//!
//! Layout (one module per stage; state separate from the pipeline):
//! - [`scene`]: the TOML scene schema, defaults, validation; [`presets`]: the numerics presets;
//! - [`specimen`]: generation (macropores, aggregates, packing), CSV import, initial state;
//! - [`state`]: structure-of-arrays storage (particles, interactions, clumps, plates, fluid);
//! - [`dem`]: the DEM stages (collide, contacts, gather, clumps, integrate, loading, timestep);
//! - [`fluid`]: the pore-fluid network (mesh, cells, channels, remesh, pressure, transport,
//!   forces, permeability), coupled to the DEM by [`coupling`];
//! - [`pipeline`]: the step as a list of stages assembled from the scene;
//! - [`replay`]: hashes, snapshots, manifests, diff, bisect;
//! - [`output`]: curve.csv, summary.json, pictures, VTK;
//! - [`run`]: the run driver; [`accuracy`]: the accuracy-against-cost study and the scaling
//!   curve; [`bench`]: the `bench` command; [`profile`]: machine description and the Chrome
//!   trace of `run --profile` (with the worker spans of [`spans`]); [`cli`]: the command line.

pub mod accuracy;
pub mod awake;
pub mod bench;
pub mod builders;
pub mod chunks;
pub mod cli;
pub mod console;
pub mod coupling;
pub mod csr;
pub mod dem;
pub mod error;
pub mod files;
pub mod fluid;
pub mod grid;
pub mod interrupt;
pub mod lanes;
pub mod output;
pub mod permeameter;
pub mod pipeline;
pub mod presets;
pub mod profile;
pub mod replay;
pub mod run;
pub mod runlock;
pub mod scene;
pub mod spans;
pub mod specimen;
pub mod state;
pub mod sweep;
