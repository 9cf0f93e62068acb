//! A small RGB raster canvas for PNG pictures.
//!
//! Anti-aliased drawing primitives (lines, discs, circles; the coverage of a pixel is how far
//! its centre lies inside the shape's edge, clamped to one pixel), filled polygons without
//! anti-aliasing (so tiling triangles leave no seams), text in the bundled DejaVu Sans font
//! (`assets/fonts`, through ab_glyph: no system fonts, the same glyphs on every machine),
//! colour maps, a colour bar with ticks and a world-to-pixel [`View`].
//!
//! Pixel coordinates: x to the right, y downwards, pixel `(i, j)` has its centre at
//! `(i, j)`. Everything drawn outside the canvas is silently clipped, and
//! non-finite coordinates draw nothing. Drawing is deterministic: the same calls give the
//! same bytes.

use std::io;
use std::path::Path;
use std::sync::OnceLock;

use ab_glyph::{Font, FontRef, PxScale, ScaleFont, point};

/// An RGB colour, 8 bits per channel.
pub type Rgb = [u8; 3];

pub const WHITE: Rgb = [255, 255, 255];
pub const BLACK: Rgb = [0, 0, 0];
pub const GREY: Rgb = [128, 128, 128];
pub const LIGHT_GREY: Rgb = [225, 225, 225];

/// The bundled font (DejaVu Sans, Bitstream Vera licence, see `assets/fonts/LICENSE`).
pub const FONT_TTF: &[u8] = include_bytes!("../../assets/fonts/DejaVuSans.ttf");

/// Family name under which [`FONT_TTF`] is registered with plotters.
pub const FONT_FAMILY: &str = "sans-serif";

/// Line spacing of multi-line text, in units of the font size.
const LINE_SPACING: f64 = 1.25;

/// The parsed bundled font.
fn font() -> &'static FontRef<'static> {
    static FONT: OnceLock<FontRef<'static>> = OnceLock::new();
    FONT.get_or_init(|| FontRef::try_from_slice(FONT_TTF).expect("bundled font parses"))
}

/// Registers the bundled font with plotters as [`FONT_FAMILY`] (once per process).
pub fn register_plot_font() {
    static DONE: OnceLock<()> = OnceLock::new();
    DONE.get_or_init(|| {
        plotters::style::register_font(FONT_FAMILY, plotters::style::FontStyle::Normal, FONT_TTF).unwrap_or_else(|_| panic!("bundled font registers"));
    });
}

/// Lays out one line of `s` at font size `size` px and calls `f(u, v, coverage)` for every
/// covered pixel, `u` to the right from the start of the line, `v` down from the top of the
/// line box (ascent above the baseline).
fn layout_line(s: &str, size: f64, mut f: impl FnMut(i64, i64, f32)) {
    let font = font();
    let scale = PxScale::from(size as f32);
    let sf = font.as_scaled(scale);
    let baseline = sf.ascent();
    let mut caret = 0.0f32;
    let mut prev = None;
    for c in s.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            caret += sf.kern(p, id);
        }
        let glyph = id.with_scale_and_position(scale, point(caret, baseline));
        if let Some(outline) = font.outline_glyph(glyph) {
            let b = outline.px_bounds();
            let (ox, oy) = (b.min.x as i64, b.min.y as i64);
            outline.draw(|gx, gy, cov| f(ox + gx as i64, oy + gy as i64, cov));
        }
        caret += sf.h_advance(id);
        prev = Some(id);
    }
}

/// Width of one line of text, px (sum of advances and kerning).
fn line_width(s: &str, size: f64) -> f64 {
    let font = font();
    let sf = font.as_scaled(PxScale::from(size as f32));
    let mut w = 0.0f32;
    let mut prev = None;
    for c in s.chars() {
        let id = font.glyph_id(c);
        if let Some(p) = prev {
            w += sf.kern(p, id);
        }
        w += sf.h_advance(id);
        prev = Some(id);
    }
    w as f64
}

/// Height of one line box at font size `size` px (ascent minus descent), px.
pub fn line_height(size: f64) -> f64 {
    let sf = font().as_scaled(PxScale::from(size as f32));
    (sf.ascent() - sf.descent()) as f64
}

/// An RGB image, row-major from the top-left corner.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Canvas {
    /// Width, px.
    pub width: u32,
    /// Height, px.
    pub height: u32,
    /// `width * height` pixels, row by row from the top.
    pub pixels: Vec<[u8; 3]>,
}

impl Canvas {
    /// A `width` x `height` px canvas filled with `background`.
    pub fn new(width: u32, height: u32, background: Rgb) -> Canvas {
        Canvas { width, height, pixels: vec![background; width as usize * height as usize] }
    }

    #[inline]
    fn index(&self, x: i64, y: i64) -> Option<usize> {
        if x >= 0 && y >= 0 && x < self.width as i64 && y < self.height as i64 { Some(y as usize * self.width as usize + x as usize) } else { None }
    }

    /// Colour of pixel `(x, y)`, `None` outside the canvas.
    pub fn get(&self, x: i64, y: i64) -> Option<Rgb> {
        self.index(x, y).map(|i| self.pixels[i])
    }

    /// Sets pixel `(x, y)`; ignored outside the canvas.
    #[inline]
    pub fn set(&mut self, x: i64, y: i64, color: Rgb) {
        if let Some(i) = self.index(x, y) {
            self.pixels[i] = color;
        }
    }

    /// Mixes `color` into pixel `(x, y)` with opacity `alpha` in [0, 1]; ignored outside.
    #[inline]
    pub fn blend(&mut self, x: i64, y: i64, color: Rgb, alpha: f32) {
        if !(alpha > 0.0) {
            return;
        }
        if let Some(i) = self.index(x, y) {
            if alpha >= 1.0 {
                self.pixels[i] = color;
                return;
            }
            let p = &mut self.pixels[i];
            for c in 0..3 {
                let (a, b) = (p[c] as f32, color[c] as f32);
                p[c] = (a + alpha * (b - a)).round().clamp(0.0, 255.0) as u8;
            }
        }
    }

    /// Fills the whole canvas.
    pub fn fill(&mut self, color: Rgb) {
        self.pixels.fill(color);
    }

    /// The pixels as a flat RGB byte buffer (for plotters' bitmap backend).
    pub fn bytes_mut(&mut self) -> &mut [u8] {
        self.pixels.as_flattened_mut()
    }

    /// Fills the `w` x `h` px rectangle whose top-left pixel is `(x, y)`.
    pub fn fill_rect(&mut self, x: i64, y: i64, w: i64, h: i64, color: Rgb) {
        let x0 = x.max(0);
        let y0 = y.max(0);
        let x1 = x.saturating_add(w).min(self.width as i64);
        let y1 = y.saturating_add(h).min(self.height as i64);
        if x0 >= x1 || y0 >= y1 {
            return;
        }
        let width = self.width as usize;
        for j in y0..y1 {
            let row = j as usize * width;
            self.pixels[row + x0 as usize..row + x1 as usize].fill(color);
        }
    }

    /// 1 px outline of the `w` x `h` px rectangle whose top-left pixel is `(x, y)`.
    pub fn rect(&mut self, x: i64, y: i64, w: i64, h: i64, color: Rgb) {
        if w <= 0 || h <= 0 {
            return;
        }
        self.fill_rect(x, y, w, 1, color);
        self.fill_rect(x, y + h - 1, w, 1, color);
        self.fill_rect(x, y, 1, h, color);
        self.fill_rect(x + w - 1, y, 1, h, color);
    }

    /// Fills the pixels of row `y` whose centres lie in `[xa, xb]` (px).
    fn span(&mut self, xa: f64, xb: f64, y: i64, color: Rgb) {
        if y < 0 || y >= self.height as i64 || xa.is_nan() || xb.is_nan() || xa > xb {
            return;
        }
        let lo = xa.ceil().max(0.0);
        let hi = xb.floor().min(self.width as f64 - 1.0);
        if lo <= hi {
            self.fill_rect(lo as i64, y, hi as i64 - lo as i64 + 1, 1, color);
        }
    }

    /// Calls `coverage(px, py)` for every canvas pixel centre in the box `[x0, x1] x [y0, y1]`
    /// (px) and blends `color` in with the returned coverage.
    fn shade(&mut self, bbox: (f64, f64, f64, f64), color: Rgb, coverage: impl Fn(f64, f64) -> f64) {
        let (x0, y0, x1, y1) = bbox;
        let i0 = x0.floor().max(0.0);
        let i1 = x1.ceil().min(self.width as f64 - 1.0);
        let j0 = y0.floor().max(0.0);
        let j1 = y1.ceil().min(self.height as f64 - 1.0);
        if !(i0 <= i1 && j0 <= j1) {
            return;
        }
        for j in j0 as i64..=j1 as i64 {
            for i in i0 as i64..=i1 as i64 {
                let a = coverage(i as f64, j as f64);
                self.blend(i, j, color, a.clamp(0.0, 1.0) as f32);
            }
        }
    }

    /// Anti-aliased straight line from `(x0, y0)` to `(x1, y1)` (px) with round caps,
    /// `thickness` px wide (at least 1 px), so polylines join without gaps.
    pub fn line(&mut self, x0: f64, y0: f64, x1: f64, y1: f64, color: Rgb, thickness: f64) {
        if ![x0, y0, x1, y1, thickness].iter().all(|v| v.is_finite()) {
            return;
        }
        let half = 0.5 * thickness.max(1.0);
        let pad = half + 1.0;
        let clip = (-pad, -pad, self.width as f64 - 1.0 + pad, self.height as f64 - 1.0 + pad);
        let Some((x0, y0, x1, y1)) = clip_segment(x0, y0, x1, y1, clip) else {
            return;
        };
        let (dx, dy) = (x1 - x0, y1 - y0);
        let len2 = dx * dx + dy * dy;
        let bbox = (x0.min(x1) - pad, y0.min(y1) - pad, x0.max(x1) + pad, y0.max(y1) + pad);
        self.shade(bbox, color, |px, py| {
            let t = if len2 > 0.0 { (((px - x0) * dx + (py - y0) * dy) / len2).clamp(0.0, 1.0) } else { 0.0 };
            let d = (px - x0 - t * dx).hypot(py - y0 - t * dy);
            half + 0.5 - d
        });
    }

    /// Polyline through `points` (px); non-finite points break it.
    pub fn polyline(&mut self, points: &[(f64, f64)], color: Rgb, thickness: f64) {
        for w in points.windows(2) {
            self.line(w[0].0, w[0].1, w[1].0, w[1].1, color, thickness);
        }
    }

    /// Anti-aliased filled disc of radius `r` px centred at `(cx, cy)` px. Discs smaller
    /// than a pixel keep their area as the coverage of the nearest pixel.
    pub fn fill_circle(&mut self, cx: f64, cy: f64, r: f64, color: Rgb) {
        if !(cx.is_finite() && cy.is_finite() && r.is_finite()) || r < 0.0 {
            return;
        }
        if r < 0.5 {
            let a = (std::f64::consts::PI * r * r).min(1.0) as f32;
            self.blend(cx.round() as i64, cy.round() as i64, color, a.max(0.25));
            return;
        }
        let bbox = (cx - r - 1.0, cy - r - 1.0, cx + r + 1.0, cy + r + 1.0);
        self.shade(bbox, color, |px, py| r + 0.5 - (px - cx).hypot(py - cy));
    }

    /// Anti-aliased circle outline of radius `r` px centred at `(cx, cy)` px, `thickness`
    /// px wide (at least 1 px).
    pub fn circle(&mut self, cx: f64, cy: f64, r: f64, color: Rgb, thickness: f64) {
        if ![cx, cy, r, thickness].iter().all(|v| v.is_finite()) || r < 0.0 {
            return;
        }
        let half = 0.5 * thickness.max(1.0);
        let ro = r + half + 1.0;
        let bbox = (cx - ro, cy - ro, cx + ro, cy + ro);
        self.shade(bbox, color, |px, py| half + 0.5 - ((px - cx).hypot(py - cy) - r).abs());
    }

    /// Filled polygon (px vertices, implicitly closed), even-odd rule: a pixel is
    /// filled when its centre is inside. Not anti-aliased, so polygons sharing edges
    /// tile without seams.
    pub fn fill_polygon(&mut self, points: &[(f64, f64)], color: Rgb) {
        if points.len() < 3 || !points.iter().all(|p| p.0.is_finite() && p.1.is_finite()) {
            return;
        }
        let (ymin, ymax) = points.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), p| (lo.min(p.1), hi.max(p.1)));
        let j0 = ymin.ceil().max(0.0);
        let j1 = ymax.floor().min(self.height as f64 - 1.0);
        if j0 > j1 {
            return;
        }
        let n = points.len();
        let mut xs: Vec<f64> = Vec::with_capacity(8);
        for j in j0 as i64..=j1 as i64 {
            let y = j as f64;
            xs.clear();
            for i in 0..n {
                let (xa, ya) = points[i];
                let (xb, yb) = points[(i + 1) % n];
                if (ya <= y && y < yb) || (yb <= y && y < ya) {
                    xs.push(xa + (y - ya) / (yb - ya) * (xb - xa));
                }
            }
            xs.sort_by(f64::total_cmp);
            for pair in xs.chunks_exact(2) {
                // Half-open [xa, xb): centres exactly on the right edge stay empty.
                self.span(pair[0], pair[1].ceil() - 1.0, j, color);
            }
        }
    }

    /// Draws `s` in the bundled font at `size` px with the top-left corner of its first
    /// line box at `(x, y)` px. `'\n'` starts a new line.
    pub fn text(&mut self, x: i64, y: i64, s: &str, color: Rgb, size: f64) {
        for (k, line) in s.split('\n').enumerate() {
            let top = y + (k as f64 * LINE_SPACING * size).round() as i64;
            layout_line(line, size, |u, v, a| self.blend(x + u, top + v, color, a));
        }
    }

    /// Draws `s` horizontally centred on `cx`, top at `y` (px).
    pub fn text_centered(&mut self, cx: i64, y: i64, s: &str, color: Rgb, size: f64) {
        let x = cx - (text_width(s, size) / 2.0).round() as i64;
        self.text(x, y, s, color, size);
    }

    /// Draws one line of text rotated 90 degrees counter-clockwise (reading upwards),
    /// e.g. a y-axis label. `(x, y)` is the bottom-left corner of the rotated box,
    /// which is [`line_height`] px wide and [`text_width`] px tall.
    pub fn text_vertical(&mut self, x: i64, y: i64, s: &str, color: Rgb, size: f64) {
        let line = s.split('\n').next().unwrap_or("");
        layout_line(line, size, |u, v, a| self.blend(x + v, y - 1 - u, color, a));
    }

    /// Horizontal colour bar in the box `rect = (x, y, w, h)` px. `map` gets the
    /// fraction `t` in [0, 1] from left to right (e.g. [`colormap`], or
    /// `|t| diverging(2.0 * t - 1.0)`). `range = (min, max)` is the value at the ends;
    /// nicely rounded ticks with labels (`size` px) go under the bar and `label`
    /// (the quantity with its unit) centred above it.
    pub fn colorbar(&mut self, rect: (i64, i64, u32, u32), range: (f64, f64), label: &str, size: f64, map: impl Fn(f64) -> Rgb) {
        let (x, y, w, h) = rect;
        if w == 0 || h == 0 {
            return;
        }
        for i in 0..w {
            let t = if w > 1 { i as f64 / (w - 1) as f64 } else { 0.5 };
            self.fill_rect(x + i as i64, y, 1, h as i64, map(t));
        }
        self.rect(x - 1, y - 1, w as i64 + 2, h as i64 + 2, BLACK);
        let (min, max) = range;
        let tick = (0.4 * size).round() as i64;
        let ty = y + h as i64 + tick + 2;
        if min.is_finite() && max.is_finite() && max > min {
            let target = ((w as f64 / (6.0 * size)) as usize).clamp(2, 8);
            let ticks = super::ticks::nice_ticks(min, max, target);
            let labels = super::ticks::format_ticks(&ticks.values, ticks.step);
            let eps = 1e-9 * (max - min);
            for (v, s) in ticks.values.iter().zip(&labels) {
                if *v < min - eps || *v > max + eps {
                    continue;
                }
                let pos = x + ((v - min) / (max - min) * (w as f64 - 1.0)).round() as i64;
                self.fill_rect(pos, y + h as i64, 1, tick, BLACK);
                self.text_centered(pos, ty, s, BLACK, size);
            }
        } else {
            self.text_centered(x + w as i64 / 2, ty, &format_compact(min), BLACK, size);
        }
        if !label.is_empty() {
            let ly = y - 4 - line_height(size).ceil() as i64;
            self.text_centered(x + w as i64 / 2, ly, label, BLACK, size);
        }
    }

    /// Writes the canvas as an 8-bit RGB PNG, atomically (see [`write_atomic`]).
    pub fn save_png(&self, path: &Path) -> io::Result<()> {
        if self.width == 0 || self.height == 0 {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, "cannot save an empty canvas"));
        }
        if self.pixels.len() != self.width as usize * self.height as usize {
            return Err(io::Error::new(io::ErrorKind::InvalidInput, "pixel count does not match size"));
        }
        write_atomic(path, |w| {
            let mut encoder = png::Encoder::new(w, self.width, self.height);
            encoder.set_color(png::ColorType::Rgb);
            encoder.set_depth(png::BitDepth::Eight);
            // fdeflate's fast mode: the pictures of a run in a third of the time of the default
            // (0.33 -> 0.10 s for the five of dry_100), files about 40 % larger
            encoder.set_compression(png::Compression::Fast);
            let mut writer = encoder.write_header()?;
            writer.write_image_data(self.pixels.as_flattened())?;
            writer.finish()?;
            Ok(())
        })
    }
}

/// Width of the widest line of `s` drawn with [`Canvas::text`] at `size` px, px.
pub fn text_width(s: &str, size: f64) -> f64 {
    s.split('\n').map(|l| line_width(l, size)).fold(0.0, f64::max)
}

/// Height of `s` drawn with [`Canvas::text`] at `size` px (all lines), px.
pub fn text_height(s: &str, size: f64) -> f64 {
    let lines = s.split('\n').count() as f64;
    (lines - 1.0) * LINE_SPACING * size + line_height(size)
}

/// The largest font size up to `size` px (down to `min` px) at which `s` is at most
/// `width` px wide.
pub fn fit_size(s: &str, size: f64, min: f64, width: f64) -> f64 {
    let w = text_width(s, size);
    if w <= width || w <= 0.0 { size } else { (size * width / w).floor().max(min) }
}

/// Clips the segment `(x0, y0)-(x1, y1)` to the box `(xmin, ymin, xmax, ymax)`
/// (Liang-Barsky); `None` when nothing is left or a coordinate is not finite.
pub fn clip_segment(x0: f64, y0: f64, x1: f64, y1: f64, (xmin, ymin, xmax, ymax): (f64, f64, f64, f64)) -> Option<(f64, f64, f64, f64)> {
    if ![x0, y0, x1, y1].iter().all(|v| v.is_finite()) {
        return None;
    }
    let (dx, dy) = (x1 - x0, y1 - y0);
    let (mut t0, mut t1) = (0.0f64, 1.0f64);
    for (p, q) in [(-dx, x0 - xmin), (dx, xmax - x0), (-dy, y0 - ymin), (dy, ymax - y0)] {
        if p == 0.0 {
            if q < 0.0 {
                return None;
            }
        } else {
            let r = q / p;
            if p < 0.0 {
                t0 = t0.max(r);
            } else {
                t1 = t1.min(r);
            }
        }
    }
    if t0 > t1 {
        return None;
    }
    Some((x0 + t0 * dx, y0 + t0 * dy, x0 + t1 * dx, y0 + t1 * dy))
}

/// Linear interpolation in a table of evenly spaced colours, `t` in [0, 1].
fn lerp_table(table: &[Rgb], t: f64) -> Rgb {
    let t = t.clamp(0.0, 1.0) * (table.len() - 1) as f64;
    let i = (t.floor() as usize).min(table.len() - 2);
    let f = t - i as f64;
    let (a, b) = (table[i], table[i + 1]);
    std::array::from_fn(|c| (a[c] as f64 + f * (b[c] as f64 - a[c] as f64)).round() as u8)
}

/// Viridis-like sequential colour map: dark purple at `t = 0`, yellow at `t = 1`;
/// `t` is clamped to [0, 1] and NaN gives grey.
pub fn colormap(t: f64) -> Rgb {
    const VIRIDIS: [Rgb; 9] =
        [[68, 1, 84], [72, 40, 120], [62, 73, 137], [49, 104, 142], [38, 130, 142], [31, 158, 137], [53, 183, 121], [110, 206, 88], [253, 231, 37]];
    if t.is_nan() { GREY } else { lerp_table(&VIRIDIS, t) }
}

/// Diverging blue-white-red colour map: blue at `t = -1`, white at 0, red at 1;
/// `t` is clamped to [-1, 1] and NaN gives grey.
pub fn diverging(t: f64) -> Rgb {
    const BWR: [Rgb; 5] = [[33, 102, 172], [120, 175, 214], [255, 255, 255], [236, 138, 104], [178, 24, 43]];
    if t.is_nan() { GREY } else { lerp_table(&BWR, 0.5 * (t + 1.0)) }
}

/// Short human-readable number: up to 4 significant digits, trailing zeros
/// trimmed, exponent form outside [1e-3, 1e5): `0`, `0.005`, `120`, `2.5e-4`, `3e7`.
pub fn format_compact(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    let v = v + 0.0; // no "-0"
    let a = v.abs();
    if a == 0.0 {
        return "0".to_string();
    }
    if (1e-3..1e5).contains(&a) {
        let decimals = (3 - a.log10().floor() as i32).max(0) as usize;
        trim_decimal(&format!("{v:.decimals$}"))
    } else {
        trim_exponent(&format!("{v:.3e}"))
    }
}

use super::ticks::{trim_decimal, trim_exponent};

pub use super::write_atomic;

/// Maps world coordinates (m, y up) to canvas pixels (y down): fits a world
/// rectangle into the canvas minus a margin, same scale on both axes, centred.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct View {
    /// World point mapped to `(px0, py0)`, m.
    x0: f64,
    y0: f64,
    /// Pixel position of the world point `(x0, y0)`, px.
    px0: f64,
    py0: f64,
    /// Pixels per metre.
    scale: f64,
}

impl View {
    /// Fits the world rectangle with corners `(x0, y0)` and `(x1, y1)` (m) into a
    /// `width` x `height` px canvas, leaving `margin` px on every side.
    /// A degenerate rectangle is widened to a square around it.
    pub fn fit(x0: f64, y0: f64, x1: f64, y1: f64, width: u32, height: u32, margin: u32) -> View {
        let (xa, xb) = (x0.min(x1), x0.max(x1));
        let (ya, yb) = (y0.min(y1), y0.max(y1));
        let (mut ww, mut wh) = (xb - xa, yb - ya);
        let ok = |v: f64| v.is_finite() && v > 0.0;
        match (ok(ww), ok(wh)) {
            (true, true) => {}
            (true, false) => wh = ww,
            (false, true) => ww = wh,
            (false, false) => (ww, wh) = (1.0, 1.0),
        }
        let (cx, cy) = (0.5 * (xa + xb), 0.5 * (ya + yb));
        let (cx, cy) = (if cx.is_finite() { cx } else { 0.0 }, if cy.is_finite() { cy } else { 0.0 });
        let aw = (width as f64 - 2.0 * margin as f64).max(1.0);
        let ah = (height as f64 - 2.0 * margin as f64).max(1.0);
        let scale = (aw / ww).min(ah / wh);
        View { x0: cx, y0: cy, px0: 0.5 * width as f64, py0: 0.5 * height as f64, scale }
    }

    /// Pixels per metre.
    pub fn scale(&self) -> f64 {
        self.scale
    }

    /// Pixel position of the world point `(x, y)` (m).
    pub fn to_px(&self, x: f64, y: f64) -> (f64, f64) {
        (self.px0 + (x - self.x0) * self.scale, self.py0 - (y - self.y0) * self.scale)
    }

    /// World point (m) at pixel position `(px, py)`.
    pub fn to_world(&self, px: f64, py: f64) -> (f64, f64) {
        (self.x0 + (px - self.px0) / self.scale, self.y0 - (py - self.py0) / self.scale)
    }

    /// A world length (m) in pixels.
    pub fn len_px(&self, d: f64) -> f64 {
        d * self.scale
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::fs::{self, File};

    fn count(c: &Canvas, color: Rgb) -> usize {
        c.pixels.iter().filter(|&&p| p == color).count()
    }

    #[test]
    fn set_get_and_clipping() {
        let mut c = Canvas::new(10, 5, WHITE);
        c.set(3, 2, BLACK);
        c.set(-1, 0, BLACK);
        c.set(10, 0, BLACK);
        c.set(0, 5, BLACK);
        assert_eq!(c.get(3, 2), Some(BLACK));
        assert_eq!(c.get(10, 0), None);
        assert_eq!(count(&c, BLACK), 1);
        c.fill_rect(-5, -5, 100, 100, BLACK);
        assert_eq!(count(&c, BLACK), 50);
        c.fill_rect(8, 3, -2, 4, WHITE);
        assert_eq!(count(&c, WHITE), 0);
    }

    #[test]
    fn lines() {
        let mut c = Canvas::new(20, 20, WHITE);
        c.line(0.0, 0.0, 19.0, 19.0, BLACK, 1.0);
        assert_eq!(count(&c, BLACK), 20);
        for i in 0..20 {
            assert_eq!(c.get(i, i), Some(BLACK));
        }
        let mut c = Canvas::new(20, 20, WHITE);
        c.line(2.0, 10.0, 17.0, 10.0, BLACK, 3.0);
        assert_eq!(c.get(10, 9), Some(BLACK));
        assert_eq!(c.get(10, 11), Some(BLACK));
        assert_eq!(c.get(10, 13), Some(WHITE));
        // Far outside, huge and non-finite coordinates: no panic, no hang.
        c.line(-1e300, 5.0, 1e300, 5.0, BLACK, 1.0);
        c.line(f64::NAN, 0.0, 1.0, 1.0, BLACK, 1.0);
        c.line(-50.0, -50.0, -40.0, -45.0, BLACK, 5.0);
        assert_eq!(c.get(0, 5), Some(BLACK));
    }

    /// Amount of ink: the sum over pixels of how far each is from white towards black.
    fn ink(c: &Canvas) -> f64 {
        c.pixels.iter().map(|p| p.iter().map(|&v| 255.0 - v as f64).sum::<f64>() / (3.0 * 255.0)).sum()
    }

    #[test]
    fn circles_and_polygons() {
        // An anti-aliased disc carries its area in ink, and its inside is solid.
        let mut c = Canvas::new(41, 41, WHITE);
        c.fill_circle(20.3, 19.8, 10.0, BLACK);
        let n = ink(&c);
        assert!((n - std::f64::consts::PI * 100.0).abs() < 3.0, "{n}");
        assert_eq!(c.get(20, 20), Some(BLACK));
        assert_eq!(c.get(20, 31), Some(WHITE));
        // Edge pixels are partly covered.
        assert!(c.pixels.iter().any(|p| p[0] > 20 && p[0] < 235));
        // A sub-pixel disc still shows.
        let mut c = Canvas::new(5, 5, WHITE);
        c.fill_circle(2.0, 2.0, 0.2, BLACK);
        assert!(ink(&c) > 0.1);
        let mut c = Canvas::new(41, 41, WHITE);
        c.circle(20.0, 20.0, 10.0, BLACK, 1.0);
        assert_eq!(c.get(20, 20), Some(WHITE));
        assert_eq!(c.get(30, 20), Some(BLACK));
        assert_eq!(c.get(20, 10), Some(BLACK));
        let n = ink(&c);
        assert!((n - 2.0 * std::f64::consts::PI * 10.0).abs() < 3.0, "{n}");
        // Square 10x10 px and a square with a square hole (even-odd).
        let mut c = Canvas::new(41, 41, WHITE);
        c.fill_polygon(&[(0.0, 0.0), (10.0, 0.0), (10.0, 10.0), (0.0, 10.0)], BLACK);
        assert_eq!(count(&c, BLACK), 100);
        let mut c = Canvas::new(41, 41, WHITE);
        let ring = [(0.0, 0.0), (20.0, 0.0), (20.0, 20.0), (0.0, 20.0), (0.0, 0.0), (5.0, 5.0), (5.0, 15.0), (15.0, 15.0), (15.0, 5.0), (5.0, 5.0)];
        c.fill_polygon(&ring, BLACK);
        assert_eq!(count(&c, BLACK), 400 - 100);
        assert_eq!(c.get(10, 10), Some(WHITE));
    }

    #[test]
    fn thick_line_has_its_area() {
        // 20 px long, 4 px wide, round caps: 80 + pi * 4 px of ink.
        let mut c = Canvas::new(40, 20, WHITE);
        c.line(10.0, 10.0, 30.0, 10.0, BLACK, 4.0);
        let n = ink(&c);
        let want = 80.0 + std::f64::consts::PI * 4.0;
        assert!((n - want).abs() < 3.0, "{n} vs {want}");
    }

    #[test]
    fn text_draws_glyphs() {
        let size = 16.0;
        let w = text_width("Hi", size);
        assert!(w > 10.0 && w < 30.0, "{w}");
        assert!(text_width("ab\nabcd", size) > text_width("ab", size));
        assert!((text_height("a\nb", size) - (LINE_SPACING * size + line_height(size))).abs() < 1e-9);
        let mut c = Canvas::new(60, 30, WHITE);
        c.text(2, 2, "Hi", BLACK, size);
        let n = ink(&c);
        assert!(n > 20.0, "{n}");
        // All ink inside the text box.
        let (bw, bh) = (2 + w.ceil() as i64 + 1, 2 + line_height(size).ceil() as i64 + 1);
        for y in 0..30 {
            for x in 0..60 {
                if x >= bw || y >= bh {
                    assert_eq!(c.get(x, y), Some(WHITE), "({x}, {y})");
                }
            }
        }
        // A larger size has more ink; Greek and symbols have glyphs.
        let mut c2 = Canvas::new(120, 60, WHITE);
        c2.text(0, 0, "Hi", BLACK, 2.0 * size);
        assert!(ink(&c2) > 3.0 * n);
        let mut c3 = Canvas::new(60, 30, WHITE);
        c3.text(0, 0, "σε°", BLACK, size);
        assert!(ink(&c3) > 20.0);
        // Vertical text has the same ink, in a box above (0, 59).
        let mut v = Canvas::new(30, 60, WHITE);
        v.text_vertical(0, 59, "Hi", BLACK, size);
        assert!((ink(&v) - n).abs() < 0.05 * n, "{} vs {n}", ink(&v));
        for y in 0..60 {
            for x in 0..30 {
                if x > line_height(size).ceil() as i64 || y < 59 - w.ceil() as i64 - 1 {
                    assert_eq!(v.get(x, y), Some(WHITE), "({x}, {y})");
                }
            }
        }
        // Shrinking to fit.
        let s = fit_size("a long legend line", 20.0, 8.0, 100.0);
        assert!(text_width("a long legend line", s) <= 100.0 && s >= 8.0);
        assert_eq!(fit_size("x", 20.0, 8.0, 100.0), 20.0);
    }

    #[test]
    fn colour_maps() {
        assert_eq!(colormap(0.0), [68, 1, 84]);
        assert_eq!(colormap(1.0), [253, 231, 37]);
        assert_eq!(colormap(-3.0), colormap(0.0));
        assert_eq!(colormap(7.0), colormap(1.0));
        assert_eq!(colormap(f64::NAN), GREY);
        assert_eq!(diverging(0.0), WHITE);
        let (b, r) = (diverging(-1.0), diverging(1.0));
        assert!(b[2] > b[0] && r[0] > r[2]);
        assert_eq!(diverging(-5.0), b);
        // Brightness of viridis increases monotonically.
        let lum = |c: Rgb| 0.3 * c[0] as f64 + 0.59 * c[1] as f64 + 0.11 * c[2] as f64;
        for i in 0..100 {
            assert!(lum(colormap(i as f64 / 100.0)) <= lum(colormap((i + 1) as f64 / 100.0)) + 1.0);
        }
    }

    #[test]
    fn colorbar_draws() {
        let mut c = Canvas::new(300, 60, WHITE);
        c.colorbar((20, 20, 260, 12), (0.0, 2.5e7), "stress (Pa)", 12.0, colormap);
        assert_eq!(c.get(21, 25), Some(colormap(1.0 / 259.0)));
        assert_eq!(c.get(279, 25), Some(colormap(1.0)));
        assert!(count(&c, BLACK) > 100);
    }

    #[test]
    fn compact_numbers() {
        assert_eq!(format_compact(0.0), "0");
        assert_eq!(format_compact(-0.0), "0");
        assert_eq!(format_compact(0.005), "0.005");
        assert_eq!(format_compact(120.0), "120");
        assert_eq!(format_compact(-1.5), "-1.5");
        assert_eq!(format_compact(12345.678), "12346");
        assert_eq!(format_compact(0.00025), "2.5e-4");
        assert_eq!(format_compact(3.0e7), "3e7");
        assert_eq!(format_compact(1.23456e-9), "1.235e-9");
        assert_eq!(format_compact(f64::NAN), "NaN");
    }

    #[test]
    fn view_fits_and_inverts() {
        // 0.1 m x 0.05 m specimen into 220 x 120 px with 10 px margin: 2000 px/m.
        let v = View::fit(0.0, 0.0, 0.1, 0.05, 220, 120, 10);
        assert!((v.scale() - 2000.0).abs() < 1e-9);
        let (px, py) = v.to_px(0.0, 0.0);
        assert!((px - 10.0).abs() < 1e-9 && (py - 110.0).abs() < 1e-9);
        let (px, py) = v.to_px(0.1, 0.05);
        assert!((px - 210.0).abs() < 1e-9 && (py - 10.0).abs() < 1e-9);
        let (x, y) = v.to_world(57.0, 33.0);
        let (px, py) = v.to_px(x, y);
        assert!((px - 57.0).abs() < 1e-9 && (py - 33.0).abs() < 1e-9);
        assert!((v.len_px(0.01) - 20.0).abs() < 1e-9);
        // Degenerate rectangles give a finite scale.
        let d = View::fit(1.0, 1.0, 1.0, 1.0, 100, 100, 0);
        assert!(d.scale().is_finite() && d.scale() > 0.0);
    }

    #[test]
    fn png_round_trip_is_atomic() {
        let dir = std::env::temp_dir().join(format!("raster_test_{}", std::process::id()));
        fs::create_dir_all(&dir).unwrap();
        let path = dir.join("pic.png");
        let mut c = Canvas::new(7, 3, WHITE);
        c.set(6, 2, [1, 2, 3]);
        c.save_png(&path).unwrap();
        let names: Vec<_> = fs::read_dir(&dir).unwrap().map(|e| e.unwrap().file_name()).collect();
        assert_eq!(names, ["pic.png"], "no temporary left");
        let decoder = png::Decoder::new(io::BufReader::new(File::open(&path).unwrap()));
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (7, 3));
        assert_eq!(&buf[info.buffer_size() - 3..info.buffer_size()], &[1, 2, 3]);
        assert!(Canvas::new(0, 3, WHITE).save_png(&path).is_err());
        assert!(c.save_png(&dir.join("missing_dir").join("x.png")).is_err());
        fs::remove_dir_all(&dir).unwrap();
    }
}
