//! The uniform cell grid: the one way the crate bins points by position (contact detection,
//! the disk packing, the inclusion placement, the CSV overlap check, test packings).
//!
//! Cell (cx, cy) covers x in [x0 + cx s, x0 + (cx + 1) s), y likewise, s the cell side [m];
//! its id is `cy * nx + cx` (row-major). The cell of a point is computed as
//! `((x - x0) * (1 / s))` truncated and clamped to the grid, so points outside the grid (and
//! NaN) land in the border cells: the map is monotone, and two points closer than s are in the
//! same or adjacent cells wherever they are. Neighbour cells are visited in one fixed order,
//! rows (y) ascending, then columns (x) ascending, so every search over them is deterministic.

use crate::csr;

/// A uniform grid of nx x ny square cells from (x0, y0) [m].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Grid {
    x0: f64,
    y0: f64,
    /// 1 / cell side [1/m].
    inv: f64,
    nx: usize,
    ny: usize,
}

impl Grid {
    /// nx x ny cells (each at least 1) of side `cell` [m] from (x0, y0).
    pub fn new(x0: f64, y0: f64, cell: f64, nx: usize, ny: usize) -> Grid {
        Grid { x0, y0, inv: 1.0 / cell, nx: nx.max(1), ny: ny.max(1) }
    }

    /// The box [x0, x1] x [y0, y1] [m] in cells at least `h` [m] wide: ceil(side / h) cells a
    /// side, at most `max_side`; when clamped, the cells widen to cover the box.
    pub fn covering(x0: f64, y0: f64, x1: f64, y1: f64, h: f64, max_side: usize) -> Grid {
        let nx = (((x1 - x0) / h).ceil() as usize).clamp(1, max_side);
        let ny = (((y1 - y0) / h).ceil() as usize).clamp(1, max_side);
        let cell = h.max((x1 - x0) / nx as f64).max((y1 - y0) / ny as f64);
        Grid::new(x0, y0, cell, nx, ny)
    }

    /// A grid for n points whose bounding box is [x0, x1] x [y0, y1] [m], cells at least
    /// `reach` [m] wide. Wider when the points are sparse over their box (a CSV with a huge
    /// extent for its radii), so that the grid has at most max(4 n, 1024) cells: a search
    /// within `reach` over the neighbour cells finds the same points whatever the cell size.
    pub fn around(x0: f64, y0: f64, x1: f64, y1: f64, reach: f64, n: usize) -> Grid {
        let (w, h) = (x1 - x0, y1 - y0);
        let cells_max = (4 * n).max(1024) as f64;
        let mut size = reach;
        while (w / size + 1.0) * (h / size + 1.0) > cells_max {
            size *= 1.5;
        }
        let nx = ((w / size) as usize + 1).min(1 << 15);
        let ny = ((h / size) as usize + 1).min(1 << 15);
        Grid::new(x0, y0, size, nx, ny)
    }

    /// Number of cells (at least 1).
    #[inline]
    pub fn n_cells(&self) -> usize {
        self.nx * self.ny
    }

    /// Columns and rows.
    #[inline]
    pub fn shape(&self) -> (usize, usize) {
        (self.nx, self.ny)
    }

    /// Column of x [m], clamped to the grid (NaN: column 0).
    #[inline]
    pub fn column(&self, x: f64) -> usize {
        // `as usize` saturates: negative and NaN give 0, huge values usize::MAX
        (((x - self.x0) * self.inv) as usize).min(self.nx - 1)
    }

    /// Row of y [m], clamped to the grid (NaN: row 0).
    #[inline]
    pub fn row(&self, y: f64) -> usize {
        (((y - self.y0) * self.inv) as usize).min(self.ny - 1)
    }

    /// (column, row) of the point (x, y) [m].
    #[inline]
    pub fn cell(&self, x: f64, y: f64) -> (usize, usize) {
        (self.column(x), self.row(y))
    }

    /// Id of cell (cx, cy).
    #[inline]
    pub fn id(&self, cx: usize, cy: usize) -> usize {
        cy * self.nx + cx
    }

    /// (column, row) of the cell with id `c`.
    #[inline]
    pub fn coords(&self, c: usize) -> (usize, usize) {
        (c % self.nx, c / self.nx)
    }

    /// The cells within `reach` cells of (cx, cy) (a (2 reach + 1)^2 block cut by the border),
    /// rows ascending, then columns ascending.
    #[inline]
    pub fn near(&self, cx: usize, cy: usize, reach: usize) -> Cells {
        let cols = (cx.saturating_sub(reach), (cx + reach).min(self.nx - 1));
        let rows = (cy.saturating_sub(reach), (cy + reach).min(self.ny - 1));
        Cells::new(cols, rows, self.nx)
    }

    /// The cells of [`Grid::near`] as one run of consecutive ids per row, rows ascending:
    /// (first, last) ids of each row's cells. The runs concatenated are `near`'s cells in its
    /// order, so the points of [`Bins::run`] over them come in the order of `near`.
    #[inline]
    pub fn near_rows(&self, cx: usize, cy: usize, reach: usize) -> impl Iterator<Item = (usize, usize)> + use<> {
        debug_assert!(cx < self.nx && cy < self.ny, "cell ({cx}, {cy}) outside the {} x {} grid", self.nx, self.ny);
        let (c0, c1) = (cx.saturating_sub(reach), (cx + reach).min(self.nx - 1));
        let (r0, r1) = (cy.saturating_sub(reach), (cy + reach).min(self.ny - 1));
        let nx = self.nx;
        (r0..=r1).map(move |r| (r * nx + c0, r * nx + c1))
    }

    /// The cells that meet the box [x_lo, x_hi] x [y_lo, y_hi] [m] (clamped to the grid), in
    /// the order of [`Grid::near`].
    #[inline]
    pub fn meeting(&self, x_lo: f64, x_hi: f64, y_lo: f64, y_hi: f64) -> Cells {
        Cells::new((self.column(x_lo), self.column(x_hi)), (self.row(y_lo), self.row(y_hi)), self.nx)
    }

    /// Bins the points (x[k], y[k]) into `bins` (its buffers reused): the points of a cell in
    /// ascending index order.
    pub fn bin(&self, x: &[f64], y: &[f64], bins: &mut Bins) {
        let n = x.len().min(y.len());
        bins.cell_of.clear();
        bins.cell_of.extend((0..n).map(|k| {
            let (cx, cy) = self.cell(x[k], y[k]);
            self.id(cx, cy) as u32
        }));
        bins.start.clear();
        bins.start.resize(self.n_cells() + 1, 0);
        for &c in &bins.cell_of {
            bins.start[c as usize + 1] += 1;
        }
        csr::accumulate(&mut bins.start);
        bins.fill.clear();
        bins.fill.extend_from_slice(&bins.start[..self.n_cells()]);
        bins.items.clear();
        bins.items.resize(n, 0);
        for (k, &c) in bins.cell_of.iter().enumerate() {
            let f = &mut bins.fill[c as usize];
            bins.items[*f as usize] = k as u32;
            *f += 1;
        }
    }
}

/// A block of cells, rows ascending, then columns ascending (an iterator of cell ids).
#[derive(Clone, Debug)]
pub struct Cells {
    i0: usize,
    i1: usize,
    j1: usize,
    nx: usize,
    i: usize,
    j: usize,
}

impl Cells {
    /// Columns `cols` and rows `rows` (inclusive bounds; empty when a lower bound exceeds its upper).
    fn new(cols: (usize, usize), rows: (usize, usize), nx: usize) -> Cells {
        let empty = cols.0 > cols.1 || rows.0 > rows.1;
        Cells { i0: cols.0, i1: cols.1, j1: rows.1, nx, i: cols.0, j: if empty { usize::MAX } else { rows.0 } }
    }
}

impl Iterator for Cells {
    type Item = usize;
    #[inline]
    fn next(&mut self) -> Option<usize> {
        if self.j == usize::MAX || self.j > self.j1 {
            return None;
        }
        let c = self.j * self.nx + self.i;
        if self.i == self.i1 {
            self.i = self.i0;
            self.j += 1;
        } else {
            self.i += 1;
        }
        Some(c)
    }
}

/// Points binned by cell (compressed sparse rows, `crate::csr`): the points of cell c are
/// `items[start[c]..start[c + 1]]` in ascending index order; `cell_of[k]` is the cell of point k.
#[derive(Clone, Debug, Default)]
pub struct Bins {
    pub start: Vec<u32>,
    pub items: Vec<u32>,
    pub cell_of: Vec<u32>,
    /// Scratch of the fill.
    fill: Vec<u32>,
}

impl Bins {
    /// The points of cell `c`, ascending.
    #[inline]
    pub fn of(&self, c: usize) -> &[u32] {
        &self.items[self.start[c] as usize..self.start[c + 1] as usize]
    }

    /// Where the points of the cells `first..=last` lie in `items` (cell by cell, each
    /// ascending): one range, since a cell's points follow the previous cell's.
    #[inline]
    pub fn run(&self, first: usize, last: usize) -> std::ops::Range<usize> {
        self.start[first] as usize..self.start[last + 1] as usize
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A splitmix64 stream of points in [-0.1, 1.1)^2 (some outside the grid).
    fn points(n: usize) -> (Vec<f64>, Vec<f64>) {
        let mut s = 7u64;
        let mut next = || {
            s = s.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = s;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            ((z ^ (z >> 31)) >> 11) as f64 / (1u64 << 53) as f64 * 1.2 - 0.1
        };
        (0..n).map(|_| (next(), next())).unzip()
    }

    /// Binning against brute force: every point is in the cell `cell` names, each cell lists
    /// exactly its points in ascending order; points outside land in the border cells.
    #[test]
    fn binning_matches_brute_force() {
        let (x, y) = points(500);
        let g = Grid::new(0.0, 0.0, 0.1, 10, 7);
        let mut b = Bins::default();
        g.bin(&x, &y, &mut b);
        assert_eq!(b.start.len(), 71);
        for c in 0..g.n_cells() {
            let want: Vec<u32> = (0..x.len() as u32).filter(|&k| g.id(g.column(x[k as usize]), g.row(y[k as usize])) == c).collect();
            assert_eq!(b.of(c), &want[..], "cell {c}");
        }
        for k in 0..x.len() {
            let cx = ((x[k] / 0.1).floor().max(0.0) as usize).min(9);
            let cy = ((y[k] / 0.1).floor().max(0.0) as usize).min(6);
            assert_eq!(g.cell(x[k], y[k]), (cx, cy), "point {k}");
            assert_eq!(b.cell_of[k] as usize, g.id(cx, cy));
        }
        assert_eq!(g.cell(f64::NAN, -5.0), (0, 0));
        assert_eq!(g.cell(1e300, f64::INFINITY), (9, 6));
    }

    /// Neighbour cells: the block around a cell, cut by the border, rows then columns.
    #[test]
    fn neighbour_order_is_rows_then_columns() {
        let g = Grid::new(0.0, 0.0, 1.0, 5, 4);
        for (cx, cy, r) in [(0, 0, 1), (4, 3, 1), (2, 1, 1), (2, 2, 2), (1, 3, 7)] {
            let want: Vec<usize> = (0..4)
                .flat_map(|j: usize| (0..5).map(move |i: usize| (i, j)))
                .filter(|&(i, j)| i.abs_diff(cx) <= r && j.abs_diff(cy) <= r)
                .map(|(i, j)| j * 5 + i)
                .collect();
            assert_eq!(g.near(cx, cy, r).collect::<Vec<_>>(), want, "({cx}, {cy}) reach {r}");
        }
        assert_eq!(g.near(0, 0, 0).collect::<Vec<_>>(), vec![0]);
        // the rows of `near_rows` are `near`'s cells, a run of consecutive ids per row, on any
        // grid shape and reach
        for (nx, ny) in [(1, 1), (1, 5), (5, 1), (5, 4), (7, 7)] {
            let g = Grid::new(0.0, 0.0, 1.0, nx, ny);
            for c in 0..nx * ny {
                let (cx, cy) = g.coords(c);
                for r in 0..9 {
                    let runs: Vec<usize> = g.near_rows(cx, cy, r).flat_map(|(a, b)| a..=b).collect();
                    assert_eq!(runs, g.near(cx, cy, r).collect::<Vec<_>>(), "{nx} x {ny}, ({cx}, {cy}) reach {r}");
                }
            }
        }
        assert_eq!(g.meeting(1.5, 2.5, -1.0, 0.5).collect::<Vec<_>>(), vec![1, 2]);
        assert_eq!(g.meeting(2.5, 1.5, 0.0, 0.0).count(), 0);
    }

    /// Pairs within reach over the neighbour cells equal the brute-force pairs, also when the
    /// grid had to widen its cells (sparse points over a large box).
    #[test]
    fn neighbour_search_finds_every_close_pair() {
        let (mut x, mut y) = points(400);
        x.push(1e3);
        y.push(-2e3);
        let reach = 0.03;
        let (x0, x1) = (x.iter().cloned().fold(f64::INFINITY, f64::min), x.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        let (y0, y1) = (y.iter().cloned().fold(f64::INFINITY, f64::min), y.iter().cloned().fold(f64::NEG_INFINITY, f64::max));
        let g = Grid::around(x0, y0, x1, y1, reach, x.len());
        // at reach-wide cells the box would need some 2e9 of them
        assert!(g.n_cells() <= 4 * x.len(), "{} cells", g.n_cells());
        let mut b = Bins::default();
        g.bin(&x, &y, &mut b);
        let close = |i: usize, j: usize| (x[i] - x[j]).powi(2) + (y[i] - y[j]).powi(2) < reach * reach;
        let mut found = Vec::new();
        for i in 0..x.len() {
            let (cx, cy) = g.coords(b.cell_of[i] as usize);
            for c in g.near(cx, cy, 1) {
                found.extend(b.of(c).iter().map(|&j| j as usize).filter(|&j| j > i && close(i, j)).map(|j| (i, j)));
            }
        }
        found.sort_unstable();
        let brute: Vec<(usize, usize)> = (0..x.len()).flat_map(|i| (i + 1..x.len()).map(move |j| (i, j))).filter(|&(i, j)| close(i, j)).collect();
        assert!(brute.len() > 50);
        assert_eq!(found, brute);
    }

    #[test]
    fn covering_widens_clamped_cells() {
        let g = Grid::covering(0.0, 0.0, 1.0, 0.25, 0.1, 4);
        assert_eq!(g.shape(), (4, 3));
        assert_eq!(g.cell(0.26, 0.24), (1, 0));
        assert_eq!(g.cell(0.99, 0.1), (3, 0));
    }
}
