//! Phases and regions of a grey image, lookups at world points, and rasterizing a phase
//! classifier back into an image.

use super::*;

/// The phase whose level is nearest to `g`; ties go to the first of pore, mortar, aggregate.
pub(super) fn nearest(g: u8, levels: Levels) -> PixelPhase {
    let mut best = (PixelPhase::Pore, g.abs_diff(levels.pore));
    for (phase, level) in [(PixelPhase::Mortar, levels.mortar), (PixelPhase::Aggregate, levels.aggregate)] {
        let d = g.abs_diff(level);
        if d < best.1 {
            best = (phase, d);
        }
    }
    best.0
}

/// Checks the common image parameters; returns the pixel count.
pub(super) fn check_size(width: usize, height: usize, pixel_size: f64) -> Result<usize, String> {
    if width == 0 || height == 0 {
        return Err(format!("image is empty ({width} x {height} pixels)"));
    }
    if !(pixel_size.is_finite() && pixel_size > 0.0) {
        return Err(format!("pixel size {pixel_size} m; allowed: a positive length"));
    }
    width.checked_mul(height).ok_or_else(|| format!("image of {width} x {height} pixels is too large"))
}

/// Classifies each pixel to the phase whose level is nearest (ties: pore before mortar before
/// aggregate, i.e. a grey level exactly between pore and mortar is pore), then labels the
/// aggregate regions by 4-connectivity (iterative flood fill, no recursion).
///
/// `grey` is in raster order (row 0 = top), `width * height` long; `pixel_size` [m] > 0.
/// Errors: empty image, wrong `grey` length, bad pixel size, two phases with the same level.
pub fn classify(width: usize, height: usize, grey: &[u8], levels: Levels, pixel_size: f64) -> Result<LabelImage, String> {
    let n = check_size(width, height, pixel_size)?;
    if grey.len() != n {
        return Err(format!("{} grey levels for a {width} x {height} image (expected {n})", grey.len()));
    }
    let Levels { aggregate, mortar, pore } = levels;
    if aggregate == mortar || aggregate == pore || mortar == pore {
        return Err(format!("grey levels aggregate {aggregate}, mortar {mortar}, pore {pore} are not distinct; each phase needs its own level"));
    }
    let mut lut = [PixelPhase::Pore; 256];
    for (g, slot) in lut.iter_mut().enumerate() {
        *slot = nearest(g as u8, levels);
    }
    let phase = grey.iter().map(|&g| lut[g as usize]).collect();
    Ok(LabelImage::from_phases(width, height, pixel_size, phase))
}

/// Labels the 4-connected aggregate regions of a raster-order phase image: ids 1.. in the raster
/// order of each region's first pixel, 0 elsewhere. Breadth-first flood fill with an explicit
/// queue: each pixel is queued at most once, so memory is bounded by the pixel count and no
/// recursion depth is involved. Returns `(region, regions)`.
pub(super) fn label_regions(width: usize, height: usize, phase: &[PixelPhase]) -> (Vec<u32>, u32) {
    let n = width * height;
    debug_assert_eq!(phase.len(), n);
    let agg = |i: usize| phase[i] == PixelPhase::Aggregate;
    let mut region = vec![0u32; n];
    let mut regions: u32 = 0;
    let mut queue = VecDeque::new();
    for start in 0..n {
        if !agg(start) || region[start] != 0 {
            continue;
        }
        regions = regions.checked_add(1).expect("more than u32::MAX aggregate regions");
        region[start] = regions;
        queue.push_back(start);
        while let Some(i) = queue.pop_front() {
            let (row, col) = (i / width, i % width);
            let mut visit = |j: usize| {
                if agg(j) && region[j] == 0 {
                    region[j] = regions;
                    queue.push_back(j);
                }
            };
            if col > 0 {
                visit(i - 1);
            }
            if col + 1 < width {
                visit(i + 1);
            }
            if row > 0 {
                visit(i - width);
            }
            if row + 1 < height {
                visit(i + width);
            }
        }
    }
    (region, regions)
}

impl LabelImage {
    /// Builds a label image from raster-order phases, labelling the aggregate regions.
    fn from_phases(width: usize, height: usize, pixel_size: f64, phase: Vec<PixelPhase>) -> LabelImage {
        let (region, regions) = label_regions(width, height, &phase);
        LabelImage { width, height, pixel_size, phase, region, regions }
    }

    /// World point [m] of the centre of pixel (`col`, `row`), row 0 = top: `((col + 0.5) *
    /// pixel_size, (height - 1 - row + 0.5) * pixel_size)`.
    pub fn pixel_centre(&self, col: usize, row: usize) -> (f64, f64) {
        centre(self.height, self.pixel_size, col, row)
    }

    /// Phase and region id at world point (x, y) [m], y up; `None` outside the image. Pixels
    /// are half-open squares: x in `[0, width * pixel_size)`, y in `[0, height * pixel_size)`,
    /// so the right and top edges are outside. NaN is outside.
    pub fn at(&self, x: f64, y: f64) -> Option<(PixelPhase, u32)> {
        let (ex, ey) = self.extent();
        if !(x >= 0.0 && x < ex && y >= 0.0 && y < ey) {
            return None;
        }
        // `min` guards the rounding of x / pixel_size just below the edge.
        let col = ((x / self.pixel_size) as usize).min(self.width - 1);
        let up = ((y / self.pixel_size) as usize).min(self.height - 1);
        let i = (self.height - 1 - up) * self.width + col;
        Some((self.phase[i], self.region[i]))
    }

    /// World size `(width * pixel_size, height * pixel_size)` [m].
    pub fn extent(&self) -> (f64, f64) {
        (self.width as f64 * self.pixel_size, self.height as f64 * self.pixel_size)
    }

    /// Area fraction of each phase, `[pore, mortar, aggregate]` (pixel counts / pixel count;
    /// all zero for an image without pixels).
    pub fn fractions(&self) -> [f64; 3] {
        let mut count = [0usize; 3];
        for &p in &self.phase {
            count[p as usize] += 1;
        }
        let n = self.phase.len();
        if n == 0 {
            return [0.0; 3];
        }
        count.map(|c| c as f64 / n as f64)
    }

    /// Writes the image as an 8-bit greyscale PNG, each phase drawn with its grey level in
    /// `levels`, atomically: the data go to `.<file name>.tmp<pid>` in the same directory, which
    /// is synced and renamed over `path` (removed on error). Reading it back with [`read_grey`]
    /// and [`classify`] with the same (distinct) levels reproduces `phase` and `region` exactly.
    /// Errors: no pixels, more than `u32::MAX` columns or rows, inconsistent `phase` length,
    /// and I/O errors.
    pub fn write_png(&self, path: &Path, levels: Levels) -> io::Result<()> {
        let invalid = |msg: String| io::Error::new(io::ErrorKind::InvalidInput, msg);
        if self.width == 0 || self.height == 0 {
            return Err(invalid(format!("cannot write an empty image ({} x {})", self.width, self.height)));
        }
        let (w, h) = match (u32::try_from(self.width), u32::try_from(self.height)) {
            (Ok(w), Ok(h)) => (w, h),
            _ => {
                return Err(invalid(format!("image {} x {} is too large for PNG", self.width, self.height)));
            }
        };
        if self.phase.len() != self.width * self.height {
            return Err(invalid(format!("{} phases for a {} x {} image", self.phase.len(), self.width, self.height)));
        }
        let grey: Vec<u8> = self
            .phase
            .iter()
            .map(|p| match p {
                PixelPhase::Pore => levels.pore,
                PixelPhase::Mortar => levels.mortar,
                PixelPhase::Aggregate => levels.aggregate,
            })
            .collect();
        crate::files::write_atomic(path, |out| {
            let mut encoder = png::Encoder::new(out, w, h);
            encoder.set_color(png::ColorType::Grayscale);
            encoder.set_depth(png::BitDepth::Eight);
            let mut writer = encoder.write_header()?;
            writer.write_image_data(&grey)?;
            writer.finish()?;
            Ok(())
        })
    }

    /// Builds a label image by sampling `phase_at(x, y)` (world point [m], y up) once at each
    /// pixel centre, in raster order, then labelling the aggregate regions as [`classify`] does.
    /// Used to turn a generated specimen into an example slice. A zero `width` or `height`
    /// gives an image without pixels.
    ///
    /// Panics if `pixel_size` [m] is not positive and finite or `width * height` overflows.
    pub fn rasterize(width: usize, height: usize, pixel_size: f64, phase_at: impl Fn(f64, f64) -> PixelPhase) -> LabelImage {
        assert!(pixel_size.is_finite() && pixel_size > 0.0, "pixel size {pixel_size} m must be positive");
        let n = width.checked_mul(height).expect("image size overflows");
        let mut phase = Vec::with_capacity(n);
        for row in 0..height {
            for col in 0..width {
                let (x, y) = centre(height, pixel_size, col, row);
                phase.push(phase_at(x, y));
            }
        }
        LabelImage::from_phases(width, height, pixel_size, phase)
    }
}

/// Centre [m] of pixel (`col`, `row`) of an image `height` rows high, y up.
pub(super) fn centre(height: usize, pixel_size: f64, col: usize, row: usize) -> (f64, f64) {
    ((col as f64 + 0.5) * pixel_size, ((height - 1 - row) as f64 + 0.5) * pixel_size)
}
