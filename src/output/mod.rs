//! Outputs: curve.csv, summary.json, pictures (PNG), VTK; every file written atomically.

pub mod curve;
pub mod damage;
pub mod inertia;
pub mod paraview;
pub mod pictures;
pub mod plot;
pub mod raster;
pub mod summary;
pub mod ticks;
pub mod vtk;

pub use crate::files::{atomic_write, write_atomic};
