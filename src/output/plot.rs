//! Line plots into a [`Canvas`]: nice 1-2-5 ticks, optional log-x with decade ticks and a
//! minor grid, axis titles with units, title, legend and labelled markers. The axes are drawn
//! by plotters (bitmap backend) in the bundled font; the curves are anti-aliased.
//!
//! Robust to bad data: NaN/infinite points (and x <= 0 on a log axis) are skipped
//! and break the line; empty series give an empty frame with a default range.

use super::raster::{BLACK, Canvas, FONT_FAMILY, LIGHT_GREY, Rgb, WHITE, clip_segment};
use super::raster::{fit_size, line_height, register_plot_font, text_width};
use super::ticks::pow10;
pub use super::ticks::{Ticks, format_decade, format_ticks, log_ticks, nice_step, nice_ticks};

/// How a series is drawn.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub enum Style {
    #[default]
    Line,
    Points,
    LinePoints,
}

/// One curve: `points` are `(x, y)` in the plot's units.
#[derive(Clone, Debug, PartialEq)]
pub struct Series {
    /// Legend text; an empty label keeps the series out of the legend.
    pub label: String,
    pub points: Vec<(f64, f64)>,
    pub color: [u8; 3],
    pub style: Style,
}

/// A labelled point of interest (e.g. the peak stress), drawn as a circle.
#[derive(Clone, Debug, PartialEq)]
pub struct Marker {
    pub x: f64,
    pub y: f64,
    pub label: String,
}

/// Everything a plot shows.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PlotSpec {
    pub title: String,
    pub x_label: String,
    pub y_label: String,
    pub series: Vec<Series>,
    pub markers: Vec<Marker>,
    /// Logarithmic x axis (points with x <= 0 are skipped).
    pub log_x: bool,
    /// The y axis includes 0.
    pub y_min_zero: bool,
}

/// Distinct series colours (Tableau 10).
pub const PALETTE: [Rgb; 8] = [[31, 119, 180], [255, 127, 14], [44, 160, 44], [214, 39, 40], [148, 103, 189], [140, 86, 75], [227, 119, 194], [127, 127, 127]];

/// Marker circle colour.
const MARKER_COLOR: Rgb = [200, 0, 0];

/// One plot on a new white `width` x `height` px canvas.
pub fn line_plot(spec: &PlotSpec, width: u32, height: u32) -> Canvas {
    let mut canvas = Canvas::new(width, height, WHITE);
    draw_plot(&mut canvas, spec, 0, 0, width, height);
    canvas
}

/// Two plots side by side (e.g. stress-strain left, broken bonds right), each
/// taking half of the `width` x `height` px canvas.
pub fn side_by_side(a: &PlotSpec, b: &PlotSpec, width: u32, height: u32) -> Canvas {
    let mut canvas = Canvas::new(width, height, WHITE);
    let half = width / 2;
    draw_plot(&mut canvas, a, 0, 0, half, height);
    draw_plot(&mut canvas, b, half as i64, 0, width - half, height);
    canvas
}

/// Data range of the usable points and markers, with the plot's rules: y includes 0 when
/// asked, 3 % headroom (an extreme at exactly 0 stays the limit), defaults when empty.
fn data_range(spec: &PlotSpec) -> (f64, f64, f64, f64) {
    let pts = spec.series.iter().flat_map(|s| s.points.iter().copied()).chain(spec.markers.iter().map(|m| (m.x, m.y))).filter(|&p| usable(spec, p));
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
    for (px, py) in pts {
        (xmin, xmax, ymin, ymax) = (xmin.min(px), xmax.max(px), ymin.min(py), ymax.max(py));
    }
    if xmin > xmax {
        (xmin, xmax) = if spec.log_x { (1.0, 10.0) } else { (0.0, 1.0) };
        (ymin, ymax) = (0.0, 1.0);
    }
    if spec.y_min_zero {
        (ymin, ymax) = (ymin.min(0.0), ymax.max(0.0));
    }
    let span = ymax - ymin;
    if span > 0.0 {
        if ymax != 0.0 {
            ymax += 0.03 * span;
        }
        if ymin != 0.0 {
            ymin -= 0.03 * span;
        }
    }
    (xmin, xmax, ymin, ymax)
}

/// Whether a point can be drawn: finite, and x > 0 on a log axis.
fn usable(spec: &PlotSpec, p: (f64, f64)) -> bool {
    p.0.is_finite() && p.1.is_finite() && (!spec.log_x || p.0 > 0.0)
}

/// Font sizes of a plot in a box of `width` x `height` px: tick labels, axis titles, title.
fn font_sizes(width: u32, height: u32) -> (f64, f64, f64) {
    let base = (width.min(height) as f64 / 36.0).clamp(11.0, 24.0).round();
    (base, base + 1.0, base + 3.0)
}

/// The axes of a plot: tick values in axis units (log10 of x on a log axis), their labels
/// and the minor (light grid) positions.
struct Axes {
    x: Ticks,
    x_text: Vec<String>,
    x_minor: Vec<f64>,
    y: Ticks,
    y_text: Vec<String>,
}

/// Chooses the ticks: as many as fit without overlapping labels across `fw` px.
fn choose_axes(spec: &PlotSpec, range: (f64, f64, f64, f64), fw: f64, fh: f64, size: f64) -> Axes {
    let (xmin, xmax, ymin, ymax) = range;
    let y_target = ((fh / (4.0 * size)) as usize).clamp(2, 10);
    let y = nice_ticks(ymin, ymax, y_target);
    let y_text = format_ticks(&y.values, y.step);
    if spec.log_x {
        let mut n = 12usize;
        loop {
            let t = log_ticks(xmin, xmax, n);
            let labels: Vec<String> = t.values.iter().map(|v| format_decade(v.log10().round() as i32)).collect();
            if n <= 1 || fits(&labels, fw, size) {
                let (e0, e1) = (t.lo.log10().round() as i32, t.hi.log10().round() as i32);
                let minor = (e0..e1).flat_map(|e| (2..10).map(move |m| (m as f64 * pow10(e)).log10())).collect();
                let x = Ticks { lo: t.lo.log10(), hi: t.hi.log10(), step: t.step, values: t.values.iter().map(|v| v.log10()).collect() };
                return Axes { x, x_text: labels, x_minor: minor, y, y_text };
            }
            n -= 1;
        }
    }
    let mut n = ((fw / (5.0 * size)) as usize).clamp(2, 10);
    loop {
        let t = nice_ticks(xmin, xmax, n);
        let labels = format_ticks(&t.values, t.step);
        if n <= 1 || fits(&labels, fw, size) {
            return Axes { x: t, x_text: labels, x_minor: Vec::new(), y, y_text };
        }
        n -= 1;
    }
}

/// The label of the tick nearest to `v`.
fn tick_label(values: &[f64], labels: &[String], v: f64) -> String {
    let i = values.iter().enumerate().min_by(|a, b| (a.1 - v).abs().total_cmp(&(b.1 - v).abs())).map(|(i, _)| i);
    i.and_then(|i| labels.get(i)).cloned().unwrap_or_default()
}

/// Draws a plot into the `width` x `height` px box whose top-left pixel is `(x, y)`:
/// plotters draws the title, grid, ticks, tick labels and axis titles in the bundled font;
/// the curves (anti-aliased), the frame, the legend and the markers are drawn on the canvas.
/// Does nothing when the box is too small for a frame.
pub fn draw_plot(canvas: &mut Canvas, spec: &PlotSpec, x: i64, y: i64, width: u32, height: u32) {
    let (tick_size, desc_size, title_size) = font_sizes(width, height);
    let range = data_range(spec);
    let pad = (0.6 * tick_size).round();
    let title = !spec.title.is_empty();
    let title_size = if title { fit_size(&spec.title, title_size, 8.0, width as f64 - 2.0 * pad) } else { title_size };
    // Space below and left of the frame for tick labels and axis titles.
    let x_area = line_height(tick_size) + pad + if spec.x_label.is_empty() { 0.0 } else { line_height(desc_size) + pad };
    let top_h = pad + if title { line_height(title_size) + pad } else { 0.0 };
    let fh = height as f64 - top_h - x_area - pad;
    // y ticks first (their labels set the left margin), with a first guess of the width.
    let guess = choose_axes(spec, range, width as f64 * 0.7, fh, tick_size);
    let y_text_w = guess.y_text.iter().map(|t| text_width(t, tick_size)).fold(0.0, f64::max);
    let y_area = y_text_w + 1.5 * pad + if spec.y_label.is_empty() { 0.0 } else { line_height(desc_size) + pad };
    let right_pad = (2.5 * tick_size).round();
    let fw = width as f64 - pad - y_area - right_pad;
    if fh < 4.0 * tick_size || fw < 4.0 * tick_size || x < 0 || y < 0 {
        return;
    }
    let axes = choose_axes(spec, range, fw, fh, tick_size);
    let Some(frame) = draw_axes(canvas, spec, (x, y, width, height), &axes, (x_area, y_area, pad, right_pad), (tick_size, desc_size, title_size)) else {
        return;
    };
    let polylines = draw_series(canvas, spec, &frame, tick_size);
    canvas.rect(frame.left, frame.top, frame.fw + 1, frame.fh + 1, BLACK);
    draw_legend(canvas, spec, &frame, &polylines, tick_size);
    draw_markers(canvas, spec, &frame, tick_size);
}

/// Plotters' part of a plot: title, light grid, ticks, tick labels and axis titles inside
/// `area = (x, y, w, h)` px; `margins = (x_area, y_area, pad, right)` px. Returns the frame
/// (the plotting area in canvas pixels), `None` when plotters failed.
fn draw_axes(
    canvas: &mut Canvas,
    spec: &PlotSpec,
    area: (i64, i64, u32, u32),
    axes: &Axes,
    margins: (f64, f64, f64, f64),
    sizes: (f64, f64, f64),
) -> Option<Frame> {
    use plotters::prelude::*;
    register_plot_font();
    let (x, y, width, height) = area;
    let (x_area, y_area, pad, right) = margins;
    let (tick_size, desc_size, title_size) = sizes;
    let (cw, ch) = (canvas.width, canvas.height);
    let backend = BitMapBackend::with_buffer(canvas.bytes_mut(), (cw, ch));
    let root = backend.into_drawing_area();
    let sub = root.clone().shrink((x as u32, y as u32), (width, height));
    let font = |s: f64| (FONT_FAMILY, s).into_font().color(&RGBColor(0, 0, 0));
    let mut b = ChartBuilder::on(&sub);
    if !spec.title.is_empty() {
        b.caption(&spec.title, font(title_size));
    }
    b.margin_top(pad as u32)
        .margin_left(pad as u32)
        .margin_right(right as u32)
        .margin_bottom(pad as u32)
        .x_label_area_size(x_area as u32)
        .y_label_area_size(y_area as u32);
    let xr = TickAxis { ticks: &axes.x, minor: &axes.x_minor };
    let yr = TickAxis { ticks: &axes.y, minor: &[] };
    let mut chart = b.build_cartesian_2d(xr, yr).ok()?;
    let x_fmt = |v: &f64| tick_label(&axes.x.values, &axes.x_text, *v);
    let y_fmt = |v: &f64| tick_label(&axes.y.values, &axes.y_text, *v);
    let mut mesh = chart.configure_mesh();
    mesh.x_label_formatter(&x_fmt)
        .y_label_formatter(&y_fmt)
        .label_style(font(tick_size))
        .axis_desc_style(font(desc_size))
        .bold_line_style(RGBColor(LIGHT_GREY[0], LIGHT_GREY[1], LIGHT_GREY[2]))
        .light_line_style(RGBColor(242, 242, 242))
        .axis_style(RGBColor(0, 0, 0))
        .set_all_tick_mark_size((0.4 * tick_size) as u32);
    if !spec.x_label.is_empty() {
        mesh.x_desc(&spec.x_label);
    }
    if !spec.y_label.is_empty() {
        mesh.y_desc(&spec.y_label);
    }
    mesh.draw().ok()?;
    let (px, py) = chart.plotting_area().get_pixel_range();
    drop(chart);
    root.present().ok()?;
    Some(Frame {
        left: px.start as i64,
        top: py.start as i64,
        fw: (px.end - 1 - px.start) as i64,
        fh: (py.end - 1 - py.start) as i64,
        x: axes.x.clone(),
        y: axes.y.clone(),
        log_x: spec.log_x,
    })
}

/// A linear plotters axis over `ticks.lo..ticks.hi` with our tick positions (bold grid) and
/// `minor` positions (light grid).
struct TickAxis<'a> {
    ticks: &'a Ticks,
    minor: &'a [f64],
}

impl plotters::coord::ranged1d::Ranged for TickAxis<'_> {
    type FormatOption = plotters::coord::ranged1d::DefaultFormatting;
    type ValueType = f64;

    fn map(&self, value: &f64, limit: (i32, i32)) -> i32 {
        plotters::coord::types::RangedCoordf64::from(self.ticks.lo..self.ticks.hi).map(value, limit)
    }

    fn key_points<Hint: plotters::coord::ranged1d::KeyPointHint>(&self, hint: Hint) -> Vec<f64> {
        if hint.weight().allow_light_points() { self.minor.to_vec() } else { self.ticks.values.clone() }
    }

    fn range(&self) -> std::ops::Range<f64> {
        self.ticks.lo..self.ticks.hi
    }
}

/// The curves, anti-aliased and clipped to the frame; returns them in pixels (for the
/// legend's placement).
fn draw_series(canvas: &mut Canvas, spec: &PlotSpec, frame: &Frame, size: f64) -> Vec<Vec<(f64, f64)>> {
    let clip = (frame.left as f64, frame.top as f64, (frame.left + frame.fw) as f64, (frame.top + frame.fh) as f64);
    let thickness = (size / 7.0).max(2.0);
    let dot = 1.4 * thickness + 1.0;
    let mut polylines: Vec<Vec<(f64, f64)>> = Vec::new();
    for series in &spec.series {
        let mapped: Vec<Option<(f64, f64)>> = series.points.iter().map(|&p| usable(spec, p).then(|| (frame.px(p.0), frame.py(p.1)))).collect();
        if series.style != Style::Points {
            for w in mapped.windows(2) {
                if let [Some(a), Some(b)] = w
                    && let Some((x0, y0, x1, y1)) = clip_segment(a.0, a.1, b.0, b.1, clip)
                {
                    canvas.line(x0, y0, x1, y1, series.color, thickness);
                }
            }
        }
        let lone = series.style == Style::Line && mapped.iter().flatten().count() == 1;
        if series.style != Style::Line || lone {
            for &(px, py) in mapped.iter().flatten() {
                if px >= clip.0 && px <= clip.2 && py >= clip.1 && py <= clip.3 {
                    canvas.fill_circle(px, py, dot, series.color);
                }
            }
        }
        polylines.push(mapped.into_iter().flatten().collect());
    }
    polylines
}

/// Whether tick labels spread over `fw` px leave at least two glyphs between them.
fn fits(labels: &[String], fw: f64, size: f64) -> bool {
    if labels.len() < 2 {
        return true;
    }
    let widest = labels.iter().map(|t| text_width(t, size)).fold(0.0, f64::max);
    let spacing = fw / (labels.len() as f64 - 1.0);
    widest + 1.5 * size <= spacing
}

/// The plotting frame in pixels and its axes (x in log10 units on a log axis).
struct Frame {
    left: i64,
    top: i64,
    fw: i64,
    fh: i64,
    x: Ticks,
    y: Ticks,
    log_x: bool,
}

impl Frame {
    fn px(&self, v: f64) -> f64 {
        let u = if self.log_x { v.log10() } else { v };
        let t = (u - self.x.lo) / (self.x.hi - self.x.lo);
        self.left as f64 + t * self.fw as f64
    }

    fn py(&self, v: f64) -> f64 {
        let t = (v - self.y.lo) / (self.y.hi - self.y.lo);
        (self.top + self.fh) as f64 - t * self.fh as f64
    }
}

/// Legend box in the frame corner that hides the fewest curve points.
fn draw_legend(canvas: &mut Canvas, spec: &PlotSpec, f: &Frame, polylines: &[Vec<(f64, f64)>], size: f64) {
    let entries: Vec<&Series> = spec.series.iter().filter(|se| !se.label.is_empty()).collect();
    if entries.is_empty() {
        return;
    }
    let lh = line_height(size).ceil() as i64;
    let row = lh + (0.3 * size) as i64;
    let gap = (0.4 * size).round() as i64;
    let swatch = (2.0 * size).round() as i64;
    let label_w = entries.iter().map(|e| text_width(&e.label, size).ceil() as i64).max().unwrap_or(0);
    let bw = gap + swatch + gap + label_w + gap;
    let bh = gap + row * entries.len() as i64;
    let inset = gap + 2;
    if bw + 2 * inset > f.fw || bh + 2 * inset > f.fh {
        return;
    }
    let xs = [f.left + f.fw - inset - bw, f.left + inset];
    let ys = [f.top + inset, f.top + f.fh - inset - bh];
    let corners = [(xs[0], ys[0]), (xs[1], ys[0]), (xs[0], ys[1]), (xs[1], ys[1])];
    let hidden = |(bx, by): (i64, i64)| -> usize {
        let inside = |p: (f64, f64)| p.0 >= bx as f64 && p.0 <= (bx + bw) as f64 && p.1 >= by as f64 && p.1 <= (by + bh) as f64;
        let mut n = 0;
        for line in polylines {
            for w in line.windows(2) {
                // Sample segments every few pixels so long segments count too.
                let steps = ((w[1].0 - w[0].0).hypot(w[1].1 - w[0].1) / 4.0).clamp(1.0, 1000.0) as usize;
                for i in 0..steps {
                    let t = i as f64 / steps as f64;
                    n += inside((w[0].0 + t * (w[1].0 - w[0].0), w[0].1 + t * (w[1].1 - w[0].1))) as usize;
                }
            }
            n += line.last().is_some_and(|&p| inside(p)) as usize;
        }
        n
    };
    // Markers and their labels must stay visible: a corner that covers one costs more than
    // any number of curve points.
    let markers: Vec<(i64, i64, i64, i64)> = spec
        .markers
        .iter()
        .filter_map(|m| marker_layout(spec, m, f, size))
        .flat_map(|((px, py), label)| {
            let r = (0.4 * size).ceil() as i64 + 2;
            let dot = (px.round() as i64 - r, py.round() as i64 - r, 2 * r, 2 * r);
            std::iter::once(dot).chain(label)
        })
        .collect();
    let covers = |(bx, by): (i64, i64)| markers.iter().filter(|&&(x, y, w, h)| x < bx + bw && bx < x + w && y < by + bh && by < y + h).count();
    let (bx, by) = corners.into_iter().min_by_key(|&c| (covers(c), hidden(c))).unwrap();
    canvas.fill_rect(bx, by, bw, bh, WHITE);
    canvas.rect(bx, by, bw, bh, [160, 160, 160]);
    let thickness = (size / 7.0).max(2.0);
    for (i, e) in entries.iter().enumerate() {
        let ry = by + gap / 2 + i as i64 * row + (row - lh) / 2;
        let cy = ry as f64 + 0.55 * lh as f64;
        let (sx0, sx1) = ((bx + gap) as f64, (bx + gap + swatch) as f64);
        if e.style != Style::Points {
            canvas.line(sx0, cy, sx1, cy, e.color, thickness);
        }
        if e.style != Style::Line {
            canvas.fill_circle(0.5 * (sx0 + sx1), cy, 1.4 * thickness + 1.0, e.color);
        }
        canvas.text(bx + 2 * gap + swatch, ry, &e.label, BLACK, size);
    }
}

/// Where a marker goes: its centre (px) and, when it has a label, the label's box
/// `(x, y, w, h)` px: up-right of the point, flipped left/down when it would leave the frame.
/// `None` for a marker that cannot be drawn.
fn marker_layout(spec: &PlotSpec, m: &Marker, f: &Frame, size: f64) -> Option<((f64, f64), Option<(i64, i64, i64, i64)>)> {
    if !(m.x.is_finite() && m.y.is_finite()) || (spec.log_x && m.x <= 0.0) {
        return None;
    }
    let (px, py) = (f.px(m.x), f.py(m.y));
    if m.label.is_empty() {
        return Some(((px, py), None));
    }
    let lh = line_height(size).ceil() as i64;
    let tw = text_width(&m.label, size).ceil() as i64;
    let gap = (0.7 * size) as i64;
    let (pxi, pyi) = (px.round() as i64, py.round() as i64);
    let mut tx = pxi + gap;
    if tx + tw > f.left + f.fw {
        tx = pxi - gap - tw;
    }
    let mut ty = pyi - gap - lh;
    if ty < f.top {
        ty = pyi + gap;
    }
    let tx = tx.clamp(f.left + 2, (f.left + f.fw - tw - 2).max(f.left + 2));
    Some(((px, py), Some((tx, ty, tw, lh))))
}

/// Markers: a circle at the point and its label on a white patch beside it.
fn draw_markers(canvas: &mut Canvas, spec: &PlotSpec, f: &Frame, size: f64) {
    for m in &spec.markers {
        let Some(((px, py), label)) = marker_layout(spec, m, f, size) else {
            continue;
        };
        canvas.circle(px, py, 0.4 * size, MARKER_COLOR, 2.0);
        if let Some((tx, ty, tw, lh)) = label {
            canvas.fill_rect(tx - 2, ty - 1, tw + 4, lh + 2, WHITE);
            canvas.text(tx, ty, &m.label, BLACK, size);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: &[f64], b: &[f64]) -> bool {
        a.len() == b.len() && a.iter().zip(b).all(|(x, y)| (x - y).abs() <= 1e-12 * (1.0 + y.abs()))
    }

    #[test]
    fn nice_steps() {
        assert_eq!(nice_step(10.0, 10), 1.0);
        assert_eq!(nice_step(10.0, 5), 2.0);
        assert_eq!(nice_step(10.0, 3), 5.0);
        assert_eq!(nice_step(0.003, 6), 0.0005);
        assert_eq!(nice_step(7.0e7, 5), 2.0e7);
        assert_eq!(nice_step(95.0, 10), 10.0);
        assert_eq!(nice_step(0.0, 5), 1.0);
        assert_eq!(nice_step(f64::NAN, 5), 1.0);
    }

    #[test]
    fn nice_tick_sets() {
        let t = nice_ticks(0.0, 0.0031, 7);
        assert_eq!(t.step, 0.0005);
        assert_eq!(t.lo, 0.0);
        assert!((t.hi - 0.0035).abs() < 1e-15);
        assert_eq!(t.values.len(), 8);
        let t = nice_ticks(0.3, 0.9, 6);
        assert!(close(&t.values, &[0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9]), "{:?}", t.values);
        let t = nice_ticks(-12.0, 47.0, 6);
        assert_eq!(t.values, vec![-20.0, -10.0, 0.0, 10.0, 20.0, 30.0, 40.0, 50.0]);
        // Degenerate and non-finite ranges still give a usable axis.
        let t = nice_ticks(5.0, 5.0, 5);
        assert!(t.lo < 5.0 && t.hi > 5.0 && t.values.len() >= 2);
        let t = nice_ticks(0.0, 0.0, 5);
        assert!(t.lo <= -1.0 && t.hi >= 1.0);
        let t = nice_ticks(f64::NAN, 1.0, 5);
        assert_eq!((t.lo, t.hi), (0.0, 1.0));
        // Negative zero never shows up.
        let t = nice_ticks(-1.0, 1.0, 4);
        assert!(t.values.iter().all(|v| v.to_bits() != (-0.0f64).to_bits()));
    }

    #[test]
    fn decade_ticks() {
        let t = log_ticks(2e-4, 30.0, 12);
        assert_eq!(t.values.len(), 7);
        assert!(close(&t.values, &[1e-4, 1e-3, 1e-2, 1e-1, 1.0, 10.0, 100.0]));
        let t = log_ticks(1.0, 1.0, 12);
        assert!(close(&t.values, &[1.0, 10.0]));
        let t = log_ticks(1e-10, 1e10, 5);
        assert_eq!(t.step, 4.0);
        assert!(close(&t.values, &[1e-12, 1e-8, 1e-4, 1.0, 1e4, 1e8, 1e12]), "{:?}", t.values);
        let t = log_ticks(-1.0, 0.0, 5);
        assert!(close(&t.values, &[1.0, 10.0]));
    }

    #[test]
    fn tick_formatting() {
        let f = |v: &[f64], s: f64| format_ticks(v, s);
        assert_eq!(f(&[0.0, 0.001, 0.002, 0.003, 0.004, 0.005], 0.001), ["0", "0.001", "0.002", "0.003", "0.004", "0.005"]);
        assert_eq!(f(&[0.0, 0.0005, 0.001, 0.0015], 0.0005), ["0", "0.0005", "0.001", "0.0015"]);
        assert_eq!(f(&[0.0, 40.0, 80.0, 120.0], 40.0), ["0", "40", "80", "120"]);
        assert_eq!(f(&[0.0, 0.5, 1.0, 1.5], 0.5), ["0", "0.5", "1", "1.5"]);
        assert_eq!(f(&[-0.2, 0.0, 0.2], 0.2), ["-0.2", "0", "0.2"]);
        assert_eq!(f(&[0.0, 1e7, 2e7, 3e7], 1e7), ["0", "1e7", "2e7", "3e7"]);
        assert_eq!(f(&[0.0, 2.5e5, 5e5], 2.5e5), ["0", "2.5e5", "5e5"]);
        assert_eq!(f(&[0.0, 1e-4, 2e-4, 3e-4], 1e-4), ["0", "1e-4", "2e-4", "3e-4"]);
        assert_eq!(f(&[0.0, 5e-5, 1e-4, 1.5e-4], 5e-5), ["0", "5e-5", "1e-4", "1.5e-4"]);
        assert_eq!(f(&[0.0, 0.25, 0.5], 0.25), ["0", "0.25", "0.5"]);
        // Float noise from k * step does not leak into labels.
        let t = nice_ticks(0.0, 0.9, 9);
        assert_eq!(format_ticks(&t.values, t.step)[3], "0.3");
        assert_eq!(format_decade(-3), "1e-3");
        assert_eq!(format_decade(-2), "0.01");
        assert_eq!(format_decade(0), "1");
        assert_eq!(format_decade(3), "1000");
        assert_eq!(format_decade(4), "1e4");
    }

    fn inside_frame_non_background(c: &Canvas) -> usize {
        // The middle 60 % of the picture lies inside the frame for these sizes.
        let (w, h) = (c.width as i64, c.height as i64);
        let mut n = 0;
        for y in h / 5..h * 4 / 5 {
            for x in w / 5..w * 4 / 5 {
                let p = c.get(x, y).unwrap();
                if p != WHITE && p != LIGHT_GREY {
                    n += 1;
                }
            }
        }
        n
    }

    fn curve_spec() -> PlotSpec {
        let pts: Vec<(f64, f64)> = (0..=200)
            .map(|i| {
                let e = i as f64 * 2e-5; // strain
                (e, 40.0 * (e / 2e-3) * (1.0 - e / 4e-3).max(0.0) * 2.0)
            })
            .collect();
        PlotSpec {
            title: "Stress-strain".into(),
            x_label: "strain (-)".into(),
            y_label: "stress (MPa)".into(),
            series: vec![Series { label: "sim".into(), points: pts, color: PALETTE[0], style: Style::Line }],
            markers: vec![Marker { x: 2e-3, y: 40.0, label: "peak 40 MPa".into() }],
            log_x: false,
            y_min_zero: true,
        }
    }

    #[test]
    fn known_curve_is_drawn() {
        let spec = curve_spec();
        let c = line_plot(&spec, 640, 480);
        assert_eq!((c.width, c.height), (640, 480));
        let series_px = c.pixels.iter().filter(|&&p| p == PALETTE[0]).count();
        assert!(series_px > 300, "{series_px}");
        assert!(inside_frame_non_background(&c) > 300);
        assert!(c.pixels.contains(&MARKER_COLOR));
        // Without series nothing is drawn in their colour.
        let mut empty = spec.clone();
        empty.series.clear();
        empty.markers.clear();
        let e = line_plot(&empty, 640, 480);
        assert_eq!(e.pixels.iter().filter(|&&p| p == PALETTE[0]).count(), 0);
    }

    #[test]
    fn bad_data_does_not_panic() {
        let mut spec = curve_spec();
        spec.series.push(Series { label: "empty".into(), points: vec![], color: PALETTE[1], style: Style::Line });
        spec.series.push(Series { label: "one".into(), points: vec![(1e-3, 5.0)], color: PALETTE[2], style: Style::Line });
        spec.series.push(Series {
            label: "nan".into(),
            points: vec![(f64::NAN, 1.0), (1e-3, f64::NAN), (f64::INFINITY, 2.0), (2e-3, 10.0), (f64::NAN, f64::NAN), (3e-3, 12.0)],
            color: PALETTE[3],
            style: Style::LinePoints,
        });
        spec.markers.push(Marker { x: f64::NAN, y: 1.0, label: "bad".into() });
        let c = line_plot(&spec, 500, 400);
        assert!(c.pixels.contains(&PALETTE[2]), "single point shown");
        assert!(c.pixels.contains(&PALETTE[3]));
        // Only bad data, tiny and huge canvases, log axis with x <= 0.
        let only_nan = PlotSpec {
            series: vec![Series { label: String::new(), points: vec![(f64::NAN, f64::NAN)], color: BLACK, style: Style::Points }],
            log_x: true,
            ..Default::default()
        };
        line_plot(&only_nan, 300, 200);
        let extreme = PlotSpec {
            series: vec![Series { label: "x".into(), points: vec![(1e-320, -1e308), (1e308, 1e308)], color: BLACK, style: Style::Line }],
            ..Default::default()
        };
        line_plot(&extreme, 300, 200);
        line_plot(&PlotSpec { log_x: true, ..extreme }, 300, 200);
        line_plot(&spec, 10, 10);
        line_plot(&spec, 0, 0);
        let mut log = spec.clone();
        log.log_x = true;
        log.series[0].points.insert(0, (0.0, 0.0));
        log.series[0].points.insert(0, (-1.0, 0.0));
        let c = line_plot(&log, 600, 400);
        assert!(c.pixels.contains(&PALETTE[0]));
        let constant = PlotSpec {
            series: vec![Series { label: "c".into(), points: vec![(1.0, 3.0), (1.0, 3.0)], color: PALETTE[4], style: Style::LinePoints }],
            ..Default::default()
        };
        let c = line_plot(&constant, 300, 200);
        assert!(c.pixels.contains(&PALETTE[4]));
    }

    #[test]
    fn side_by_side_has_both() {
        let a = curve_spec();
        let mut b = curve_spec();
        b.series[0].color = PALETTE[1];
        b.log_x = true;
        b.y_min_zero = false;
        let c = side_by_side(&a, &b, 1000, 400);
        assert_eq!((c.width, c.height), (1000, 400));
        let left = (0..400).flat_map(|y| (0..500).map(move |x| (x, y)));
        let right = (0..400).flat_map(|y| (500..1000).map(move |x| (x, y)));
        assert!(left.clone().any(|(x, y)| c.get(x, y) == Some(PALETTE[0])));
        assert!(!left.clone().any(|(x, y)| c.get(x, y) == Some(PALETTE[1])));
        assert!(right.clone().any(|(x, y)| c.get(x, y) == Some(PALETTE[1])));
        assert!(!right.clone().any(|(x, y)| c.get(x, y) == Some(PALETTE[0])));
    }

    /// Decodes a PNG file: (width, height, RGB bytes).
    fn decode(path: &std::path::Path) -> (u32, u32, Vec<u8>) {
        let file = std::io::BufReader::new(std::fs::File::open(path).unwrap());
        let mut reader = png::Decoder::new(file).read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size().unwrap()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!(info.color_type, png::ColorType::Rgb);
        buf.truncate(info.buffer_size());
        (info.width, info.height, buf)
    }

    /// Dark pixels (text, not grid) in the box `[x0, x1) x [y0, y1)` of an RGB buffer.
    fn dark_pixels(rgb: &[u8], width: u32, (x0, y0, x1, y1): (u32, u32, u32, u32)) -> usize {
        (y0..y1).flat_map(|y| (x0..x1).map(move |x| ((y * width + x) * 3) as usize)).filter(|&i| rgb[i] < 100 && rgb[i + 1] < 100 && rgb[i + 2] < 100).count()
    }

    #[test]
    fn chart_png_has_its_size_and_axis_text() {
        let dir = tempfile::tempdir().unwrap();
        let spec = curve_spec();
        let path = dir.path().join("chart.png");
        line_plot(&spec, 900, 600).save_png(&path).unwrap();
        if let Ok(d) = std::env::var("MESOFRAC_KEEP_TEST_CHART") {
            std::fs::copy(&path, std::path::Path::new(&d).join("chart.png")).unwrap();
        }
        let (w, h, rgb) = decode(&path);
        assert_eq!((w, h), (900, 600));
        // The x-axis title sits in the bottom strip under the tick labels, centred; the
        // y-axis title in the left strip. Both need the bundled font to show.
        let x_title = (300, 560, 600, 600);
        let y_title = (0, 150, 30, 450);
        assert!(dark_pixels(&rgb, w, x_title) > 50, "x-axis title");
        assert!(dark_pixels(&rgb, w, y_title) > 50, "y-axis title");
        // Tick labels under the frame.
        assert!(dark_pixels(&rgb, w, (60, 530, 880, 560)) > 50, "x tick labels");
        // With blank titles (same layout, no glyphs) those strips are blank: the ink above
        // is the text.
        let mut bare = spec.clone();
        bare.x_label = " ".into();
        bare.y_label = " ".into();
        let bare_path = dir.path().join("bare.png");
        line_plot(&bare, 900, 600).save_png(&bare_path).unwrap();
        if let Ok(d) = std::env::var("MESOFRAC_KEEP_TEST_CHART") {
            std::fs::copy(&bare_path, std::path::Path::new(&d).join("bare.png")).unwrap();
        }
        let (_, _, rgb) = decode(&bare_path);
        assert_eq!(dark_pixels(&rgb, w, x_title), 0);
        assert_eq!(dark_pixels(&rgb, w, y_title), 0);
    }

    #[test]
    fn rendering_is_deterministic() {
        let dir = tempfile::tempdir().unwrap();
        let a = curve_spec();
        let mut b = curve_spec();
        b.log_x = true;
        let (pa, pb) = (dir.path().join("a.png"), dir.path().join("b.png"));
        side_by_side(&a, &b, 1400, 600).save_png(&pa).unwrap();
        side_by_side(&a, &b, 1400, 600).save_png(&pb).unwrap();
        if let Ok(d) = std::env::var("MESOFRAC_KEEP_TEST_CHART") {
            std::fs::copy(&pb, std::path::Path::new(&d).join("side_by_side.png")).unwrap();
        }
        assert_eq!(std::fs::read(&pa).unwrap(), std::fs::read(&pb).unwrap());
    }
}
