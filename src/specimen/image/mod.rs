//! Segmented micro-CT slices: the image side of `specimen.from_image`.
//!
//! - [`read_grey`] reads an 8-bit grey image (PNG or PGM P2/P5) into grey levels 0..=255;
//! - [`classify`] maps each grey level to the nearest phase level ([`Levels`]) and labels the
//!   aggregate regions by 4-connectivity into a [`LabelImage`];
//! - [`LabelImage::at`] answers "which phase / region is at world point (x, y)";
//! - [`LabelImage::rasterize`] and [`LabelImage::write_png`] turn any phase classifier (e.g. a
//!   generated specimen) into an example slice.
//!
//! Geometry: pixels are squares of side `pixel_size` [m]. Row 0 is the TOP row of the file and
//! column 0 the left column; world x grows to the right and world y grows UPWARD, with the
//! image's bottom-left corner at the world origin. The centre of pixel (col, row) is
//! `x = (col + 0.5) * pixel_size`, `y = (height - 1 - row + 0.5) * pixel_size`.
//!
//! Everything is deterministic: no hashing, no threads, plain raster-order loops.
//!
//! Files: `decode` (PNG and PGM to grey levels), `label` (phases, regions, lookups, and the
//! way back to an image); the types are here.

mod decode;
mod label;
#[cfg(test)]
mod tests;

pub use decode::{decode_grey, read_grey};
pub use label::classify;

use std::collections::VecDeque;
use std::fs;
use std::io::{self, Cursor};
use std::path::Path;

/// Phase of a pixel.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PixelPhase {
    Pore = 0,
    Mortar = 1,
    Aggregate = 2,
}

/// A classified image.
///
/// Row 0 is the TOP row of the file; world y grows upward, so pixel (col, row) has its centre at
/// `((col + 0.5) * pixel_size, (height - 1 - row + 0.5) * pixel_size)` [m]. Per-pixel vectors
/// are in raster order (index `row * width + col`).
#[derive(Clone, Debug, PartialEq)]
pub struct LabelImage {
    /// Columns [px].
    pub width: usize,
    /// Rows [px].
    pub height: usize,
    /// Side of a square pixel [m].
    pub pixel_size: f64,
    /// Phase per pixel, raster order.
    pub phase: Vec<PixelPhase>,
    /// Aggregate region id per pixel: 0 = not aggregate, 1.. numbered in the raster order of
    /// each region's first pixel (4-connectivity).
    pub region: Vec<u32>,
    /// Number of aggregate regions (the largest id in `region`).
    pub regions: u32,
}

/// Grey levels of the three phases (0..=255).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Levels {
    pub aggregate: u8,
    pub mortar: u8,
    pub pore: u8,
}

impl Default for Levels {
    /// The scene defaults: aggregate 255, mortar 128, pore 0.
    fn default() -> Self {
        Levels { aggregate: 255, mortar: 128, pore: 0 }
    }
}
