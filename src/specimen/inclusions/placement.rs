//! Aggregate placement: sizes from the grading curve, largest first, clear of the pores and of
//! each other.

use super::shapes::*;
use super::*;

/// An aggregate prepared for overlap tests: its boundary sampled at equal angle steps (offsets
/// from the centre), bounds of R, and its size.
pub(super) struct Shape {
    agg: Aggregate,
    /// Boundary offsets at phi_j = j * TAU / len.
    pts: Vec<(f64, f64)>,
    r_in: f64,
    r_out: f64,
    d: f64,
}

impl Shape {
    /// `spacing`: the largest allowed distance between boundary samples (m).
    pub(super) fn new(agg: Aggregate, spacing: f64) -> Shape {
        let r_out = agg.bounding_radius();
        let m = ((TAU * r_out / spacing).ceil() as usize).clamp(64, 1 << 14);
        let pts = (0..m)
            .map(|j| {
                let phi = TAU * j as f64 / m as f64;
                let r = agg.radius_at(phi);
                (r * libm::cos(phi), r * libm::sin(phi))
            })
            .collect();
        let (lo, _) = agg.radius_bounds();
        Shape { agg, pts, r_in: lo, r_out, d: agg.diameter() }
    }

    /// Extents of the boundary relative to the centre: (min dx, max dx, min dy, max dy), widened by
    /// a margin that covers the sampling error.
    pub(super) fn extents(&self) -> (f64, f64, f64, f64) {
        let mut e = (f64::INFINITY, f64::NEG_INFINITY, f64::INFINITY, f64::NEG_INFINITY);
        for &(dx, dy) in &self.pts {
            e = (e.0.min(dx), e.1.max(dx), e.2.min(dy), e.3.max(dy));
        }
        let m = 1e-3 * self.agg.r0;
        (e.0 - m, e.1 + m, e.2 - m, e.3 + m)
    }

    /// Calls `f` with the absolute boundary samples of this shape centred at (x, y) that face the
    /// disk of radius `reach` around (qx, qy) (all of them if (x, y) lies in that disk); true as
    /// soon as `f` returns true.
    pub(super) fn any_facing(&self, x: f64, y: f64, qx: f64, qy: f64, reach: f64, mut f: impl FnMut(f64, f64) -> bool) -> bool {
        let m = self.pts.len();
        let (dx, dy) = (qx - x, qy - y);
        let c = (dx * dx + dy * dy).sqrt();
        if c <= reach {
            return self.pts.iter().any(|&(px, py)| f(x + px, y + py));
        }
        let half = libm::asin(reach / c);
        let theta = libm::atan2(dy, dx);
        let step = TAU / m as f64;
        let j0 = ((theta - half) / step).floor() as i64 - 1;
        let j1 = ((theta + half) / step).ceil() as i64 + 1;
        (j0..=j1).any(|j| {
            let (px, py) = self.pts[j.rem_euclid(m as i64) as usize];
            f(x + px, y + py)
        })
    }

    /// True if the point is inside this shape centred at (cx, cy), grown radially by `g`.
    pub(super) fn inside_grown(&self, cx: f64, cy: f64, px: f64, py: f64, g: f64) -> bool {
        let (dx, dy) = (px - cx, py - cy);
        let rho2 = dx * dx + dy * dy;
        let (lo, hi) = (self.r_in + g, self.r_out + g);
        if rho2 < lo * lo {
            return true;
        }
        if rho2 >= hi * hi {
            return false;
        }
        let r = self.agg.radius_at(libm::atan2(dy, dx)) + g;
        rho2 < r * r
    }
}

/// True if shape `a` centred at (x, y) comes closer than the gap to the placed shape `b`.
pub(super) fn shapes_clash(a: &Shape, x: f64, y: f64, b: &Shape) -> bool {
    let g = GAP_FRACTION * a.d.min(b.d);
    let (bx, by) = (b.agg.x, b.agg.y);
    let s = a.r_out + b.r_out + g;
    if (bx - x) * (bx - x) + (by - y) * (by - y) >= s * s {
        return false;
    }
    a.any_facing(x, y, bx, by, b.r_out + g, |px, py| b.inside_grown(bx, by, px, py, g))
        || b.any_facing(bx, by, x, y, a.r_out + g, |px, py| a.inside_grown(x, y, px, py, g))
}

/// True if shape `a` centred at (x, y) comes closer than the gap to the pore.
pub(super) fn pore_clash(a: &Shape, x: f64, y: f64, p: &Macropore) -> bool {
    let g = GAP_FRACTION * a.d.min(2.0 * p.r);
    let s = a.r_out + p.r + g;
    if (p.x - x) * (p.x - x) + (p.y - y) * (p.y - y) >= s * s {
        return false;
    }
    let mut c = a.agg;
    c.x = x;
    c.y = y;
    if c.contains(p.x, p.y) {
        return true;
    }
    let reach = p.r + g;
    a.any_facing(x, y, p.x, p.y, reach, |px, py| (px - p.x) * (px - p.x) + (py - p.y) * (py - p.y) < reach * reach)
}

/// Sizes from the grading curve between d_min and d_max (size = diameter of the circle of equal
/// area), placed largest first at random positions, without overlapping each other (gap of
/// [`GAP_FRACTION`] of the smaller size) or the macropores (same gap rule), fully inside the box,
/// until sum(area) / box area reaches `area_fraction` (the last one overshoots by at most one
/// small aggregate's area).
///
/// The diameter range is split into classes of ratio 2^(1/4); class k receives the area
/// `A * (P(hi_k) - P(lo_k)) / (P(d_max) - P(d_min))` of the grading curve P, with diameters
/// uniform inside the class. A shortfall (an aggregate that found no place in [`MAX_TRIES`]
/// positions is skipped) carries over to the next, smaller class; the smallest class is topped up.
/// Err if the inputs are invalid (area_fraction outside [0, 1), d_max larger than the box) or if
/// the target is missed by more than 0.01 absolute, naming the sizes that could not be placed.
#[allow(clippy::too_many_arguments)]
pub fn place_aggregates(
    width: f64,
    height: f64,
    area_fraction: f64,
    d_min: f64,
    d_max: f64,
    grading: Grading,
    pores: &[Macropore],
    rng: &mut Pcg64,
) -> Result<Vec<Aggregate>, String> {
    const WHAT: &str = "aggregates";
    check_box(WHAT, width, height)?;
    if !(area_fraction.is_finite() && (0.0..1.0).contains(&area_fraction)) {
        return Err(format!("{WHAT}: area_fraction must be in [0, 1), got {area_fraction}"));
    }
    if area_fraction == 0.0 {
        return Ok(Vec::new());
    }
    check_sizes(WHAT, "diameter", width, height, d_min, d_max)?;

    let box_area = width * height;
    let target = area_fraction * box_area;
    let mut pl = Placer::new(width, height, d_min, d_max, pores);
    let n_cls = (libm::log2(d_max / d_min) * CLASSES_PER_OCTAVE).ceil().max(1.0) as usize;
    let (p_lo, p_hi) = (grading.passing(d_min, d_max), grading.passing(d_max, d_max));
    for k in 0..n_cls {
        if pl.gave_up() {
            break;
        }
        let (hi, lo) = (class_bound(k, n_cls, d_min, d_max), class_bound(k + 1, n_cls, d_min, d_max));
        let last = k + 1 == n_cls;
        // Cumulative area target once classes 0..=k are placed.
        let goal = if last { target } else { target * (p_hi - grading.passing(lo, d_max)) / (p_hi - p_lo) };
        loop {
            let mut batch: Vec<Aggregate> = Vec::new();
            let mut acc = pl.area;
            while acc < goal {
                let a = Aggregate::random(uniform(rng, lo, hi), rng);
                acc += a.area();
                batch.push(a);
            }
            if batch.is_empty() {
                break;
            }
            let placed_any = pl.place_batch(batch, rng);
            // Only the last class tops up its own shortfall, while placements still succeed.
            if pl.gave_up() || !last || pl.area >= goal || !placed_any {
                break;
            }
        }
    }

    let achieved = pl.area / box_area;
    if achieved < area_fraction - 0.01 {
        let (fmin, fmax) = pl.failed.iter().fold((f64::INFINITY, 0.0f64), |m, &d| (m.0.min(d), m.1.max(d)));
        return Err(format!(
            "{WHAT}: reached area fraction {achieved:.4} of target {area_fraction:.4} with {} aggregates; \
             {} aggregates of diameter {:.2}-{:.2} mm found no free place in {MAX_TRIES} random positions each; \
             lower area_fraction, macroporosity or diameter_max",
            pl.placed.len(),
            pl.failed.len(),
            fmin * 1e3,
            fmax * 1e3
        ));
    }
    Ok(pl.placed.into_iter().map(|s| s.agg).collect())
}

/// Diameter bound i of the grading classes (0 = d_max, n_cls = d_min), ratio (d_min /
/// d_max)^(1 / n_cls) between neighbours.
fn class_bound(i: usize, n_cls: usize, d_min: f64, d_max: f64) -> f64 {
    if i == 0 {
        d_max
    } else if i == n_cls {
        d_min
    } else {
        d_max * libm::pow(d_min / d_max, i as f64 / n_cls as f64)
    }
}

/// The placement so far: pores are objects 0..n_p of the grid, aggregates follow.
struct Placer<'a> {
    width: f64,
    height: f64,
    pores: &'a [Macropore],
    grid: BoxGrid,
    placed: Vec<Shape>,
    /// Area of the placed aggregates [m^2].
    area: f64,
    /// Diameters of the aggregates that found no place [m].
    failed: Vec<f64>,
    /// Boundary sample spacing of the shapes [m].
    spacing: f64,
    /// Largest gap [m] (the grid's reach margin).
    g_max: f64,
}

impl<'a> Placer<'a> {
    fn new(width: f64, height: f64, d_min: f64, d_max: f64, pores: &'a [Macropore]) -> Self {
        let d_pore_min = pores.iter().map(|p| 2.0 * p.r).fold(d_min, f64::min);
        let g_max = GAP_FRACTION * d_max;
        let mut grid = BoxGrid::new(width, height, d_min);
        for (i, p) in pores.iter().enumerate() {
            grid.insert(i, p.x, p.y, p.r + g_max);
        }
        Placer { width, height, pores, grid, placed: Vec::new(), area: 0.0, failed: Vec::new(), spacing: GAP_FRACTION * d_pore_min, g_max }
    }

    /// True once too many aggregates found no place.
    fn gave_up(&self) -> bool {
        self.failed.len() >= MAX_FAILED_AGGREGATES
    }

    /// Places a batch largest first (a stable sort keeps the draw order between equal sizes);
    /// true if any found a place.
    fn place_batch(&mut self, mut batch: Vec<Aggregate>, rng: &mut Pcg64) -> bool {
        batch.sort_by(|a, b| b.diameter().total_cmp(&a.diameter()));
        let mut placed_any = false;
        let n_p = self.pores.len();
        for a in batch {
            let shape = Shape::new(a, self.spacing);
            match try_place(&shape, self.width, self.height, self.pores, &self.placed, n_p, &mut self.grid, rng) {
                Some((x, y)) => {
                    let mut s = shape;
                    s.agg.x = x;
                    s.agg.y = y;
                    self.grid.insert(n_p + self.placed.len(), x, y, s.r_out + self.g_max);
                    self.area += s.agg.area();
                    self.placed.push(s);
                    placed_any = true;
                }
                None => self.failed.push(a.diameter()),
            }
            if self.gave_up() {
                break;
            }
        }
        placed_any
    }
}

/// Random positions for `shape` until one is free (inside the box, clear of pores and placed
/// aggregates); None after [`MAX_TRIES`].
#[allow(clippy::too_many_arguments)]
pub(super) fn try_place(
    shape: &Shape,
    width: f64,
    height: f64,
    pores: &[Macropore],
    placed: &[Shape],
    n_p: usize,
    grid: &mut BoxGrid,
    rng: &mut Pcg64,
) -> Option<(f64, f64)> {
    let (ex0, ex1, ey0, ey1) = shape.extents();
    let (x_lo, x_hi, y_lo, y_hi) = (-ex0, width - ex1, -ey0, height - ey1);
    if !(x_lo <= x_hi && y_lo <= y_hi) {
        return None;
    }
    let reach = shape.r_out + GAP_FRACTION * shape.d;
    for _ in 0..MAX_TRIES {
        let x = uniform(rng, x_lo, x_hi);
        let y = uniform(rng, y_lo, y_hi);
        let clash = grid.any_near(x, y, reach, |id| if id < n_p { pore_clash(shape, x, y, &pores[id]) } else { shapes_clash(shape, x, y, &placed[id - n_p]) });
        if !clash {
            return Some((x, y));
        }
    }
    None
}
