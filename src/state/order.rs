//! The canonical particle order: along a Hilbert curve over the specimen.
//!
//! The force kernel visits the interactions in particle order and reads both particles of
//! each; along a Hilbert curve neighbours in space are neighbours in memory in both directions
//! (a row-major order puts the particles of the next row a whole row away), and a block of
//! consecutive particles is a compact patch with a short border, which keeps the cross-block
//! share of the parallel force kernel small (`crate::dem::contacts`).
//!
//! The order is fixed once at creation, before bonds and the pore network are built (both
//! refer to particles by index), and is a function of the positions alone: the curve index of
//! the particle's cell (cells of r_min), then y, x (bit patterns) and the original index.

/// Hilbert index of cell (x, y) on a 2^order x 2^order grid (order <= 31).
pub fn hilbert_index(order: u32, mut x: u64, mut y: u64) -> u64 {
    let n = 1u64 << order;
    let mut d = 0u64;
    let mut s = n >> 1;
    while s > 0 {
        let rx = u64::from(x & s != 0);
        let ry = u64::from(y & s != 0);
        d += s * s * ((3 * rx) ^ ry);
        if ry == 0 {
            if rx == 1 {
                x = n - 1 - x;
                y = n - 1 - y;
            }
            std::mem::swap(&mut x, &mut y);
        }
        s >>= 1;
    }
    d
}

/// The permutation that puts particles at (x, y) with smallest radius `r_min` [m] into
/// Hilbert order: `perm[new] = old`.
pub fn hilbert_order(x: &[f64], y: &[f64], r_min: f64) -> Vec<usize> {
    let n = x.len();
    if n == 0 {
        return Vec::new();
    }
    let (mut xmin, mut xmax, mut ymin, mut ymax) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for k in 0..n {
        xmin = xmin.min(x[k]);
        xmax = xmax.max(x[k]);
        ymin = ymin.min(y[k]);
        ymax = ymax.max(y[k]);
    }
    // cells of about one small radius, coarser where that would need more than 2^31 a side
    let extent = (xmax - xmin).max(ymax - ymin);
    let mut cell = if r_min > 0.0 && r_min.is_finite() { r_min } else { extent.max(1.0) };
    while extent / cell >= (1u64 << 31) as f64 {
        cell *= 2.0;
    }
    let cells = ((extent / cell) as u64 + 1).max(1);
    let order = (64 - (cells - 1).leading_zeros()).max(1);
    let key = |k: usize| {
        let cx = ((x[k] - xmin) / cell) as u64;
        let cy = ((y[k] - ymin) / cell) as u64;
        (hilbert_index(order, cx, cy), y[k].to_bits(), x[k].to_bits(), k)
    };
    let mut keys: Vec<_> = (0..n).map(key).collect();
    keys.sort_unstable();
    keys.into_iter().map(|t| t.3).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    /// On a 16 x 16 grid the index is a bijection onto 0..256 and consecutive indices are
    /// neighbouring cells (the defining property of the curve).
    #[test]
    fn hilbert_index_is_a_continuous_bijection() {
        let order = 4;
        let n = 1u64 << order;
        let mut at = vec![(u64::MAX, u64::MAX); (n * n) as usize];
        for x in 0..n {
            for y in 0..n {
                let d = hilbert_index(order, x, y) as usize;
                assert_eq!(at[d], (u64::MAX, u64::MAX), "index {d} twice");
                at[d] = (x, y);
            }
        }
        for w in at.windows(2) {
            let (a, b) = (w[0], w[1]);
            assert_eq!(a.0.abs_diff(b.0) + a.1.abs_diff(b.1), 1, "{a:?} -> {b:?}");
        }
        assert_eq!(at[0], (0, 0));
    }

    /// Particles on a grid come out in curve order; the order is a permutation and ties in
    /// a cell are broken by position, never by chance.
    #[test]
    fn order_is_a_permutation_along_the_curve() {
        let (mut x, mut y) = (Vec::new(), Vec::new());
        for k in 0..64 {
            x.push((k % 8) as f64 * 2.0 + 0.5);
            y.push((k / 8) as f64 * 2.0 + 0.5);
        }
        let p = hilbert_order(&x, &y, 2.0);
        let mut sorted = p.clone();
        sorted.sort_unstable();
        assert_eq!(sorted, (0..64).collect::<Vec<_>>());
        for w in p.windows(2) {
            let d = (x[w[0]] - x[w[1]]).abs() + (y[w[0]] - y[w[1]]).abs();
            assert_eq!(d, 2.0, "consecutive particles are grid neighbours");
        }
        assert_eq!(hilbert_order(&x, &y, 2.0), p);
    }
}
