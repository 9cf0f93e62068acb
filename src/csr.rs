//! Compressed sparse rows: the one way the crate groups items by row (interactions by
//! particle, particles by grid cell, channels and walls by pore cell, transfer weights by old
//! cell). A row's items are `items[start[r]..start[r + 1]]`; rows are filled in item order,
//! so every list built here is deterministic and stable.

/// Turns per-row counts stored at `start[r + 1]` (with `start[0] = 0`) into row starts, in
/// place: `start[r + 1] = start[r] + count(r)`.
#[inline]
pub fn accumulate<T: Copy + std::ops::AddAssign>(start: &mut [T]) {
    for r in 1..start.len() {
        let prev = start[r - 1];
        start[r] += prev;
    }
}

/// Row starts (`rows + 1` entries) of items whose rows are `rows_of_items` (any order).
pub fn starts(rows: usize, rows_of_items: impl Iterator<Item = usize>) -> Vec<u32> {
    let mut s = vec![0u32; rows + 1];
    for r in rows_of_items {
        s[r + 1] += 1;
    }
    accumulate(&mut s);
    s
}

/// The inverse of a list of distinct indices below n: `slot[list[k]] = k`, u32::MAX for an
/// index not in the list.
pub fn positions(list: &[u32], n: usize) -> Vec<u32> {
    let mut slot = vec![u32::MAX; n];
    for (k, &i) in list.iter().enumerate() {
        slot[i as usize] = k as u32;
    }
    slot
}

/// The symmetric pattern of `pairs` over n nodes: (row starts (n + 1), column, index of the
/// pair that put the entry there). Row i lists, in pair order, j for every pair {i, j}.
pub fn symmetric(n: usize, pairs: &[[u32; 2]]) -> (Vec<u32>, Vec<u32>, Vec<u32>) {
    let start = starts(n, pairs.iter().flat_map(|&[i, j]| [i as usize, j as usize]));
    let mut fill = start.clone();
    let mut col = vec![0u32; start[n] as usize];
    let mut src = vec![0u32; start[n] as usize];
    for (k, &[i, j]) in pairs.iter().enumerate() {
        for (a, c) in [(i, j), (j, i)] {
            let p = fill[a as usize] as usize;
            col[p] = c;
            src[p] = k as u32;
            fill[a as usize] += 1;
        }
    }
    (start, col, src)
}

/// In pair columns `i`, `j` sorted by (i, j) (rows by i, as the interactions are): the first index at or after `from` whose pair is
/// not before `pair` (`i.len()` if none). `from` must not be past that index (a merge cursor);
/// `None` starts at the first entry of `pair`'s particle i, found by bisection.
pub fn first_pair_not_before(i: &[u32], j: &[u32], from: Option<usize>, pair: [u32; 2]) -> usize {
    let mut k = from.unwrap_or_else(|| i.partition_point(|&a| a < pair[0]));
    while k < i.len() && [i[k], j[k]] < pair {
        k += 1;
    }
    k
}

/// Share of the rows allowed past a [`Padded`] layout's width: the width is the smallest that
/// holds every item of all other rows (5 for the rows of wet_100's pressure matrix with merged
/// cells, 98.6 % of which have at most 5 entries).
pub const PAD_OVERFLOW: f64 = 0.03;

/// Share of the rows that must be shorter than the padded width for [`Padded::if_irregular`]
/// to make the layout: a loop over rows that nearly all have the same length predicts its exit
/// (the triangle model's rows and cells: 3 neighbours, 3 channels, but at the boundary), and
/// then the pads only cost (2 % of the flow on wet_100 with triangle cells, for the pressure
/// matrix's rows and their second copy of the values).
pub const PAD_SHORT_ROWS: f64 = 0.10;

/// Short rows laid out for a loop whose trip count is the same in every row: a row's first
/// `width` items in `width` slots of its own (`head[r * width + q]`), then pads, and the items
/// past the first `width` of a longer row in a tail CSR (`tail_start`, `tail`), in row order.
/// A loop over CSR rows of 3-6 items at random pays a mispredicted exit per row; one over
/// `width` slots does not. The pad of row r is `pad(r)`, an item the kernel chooses so that it
/// leaves the kernel's sums bit for bit as they are (x - (+0.0) == x and x + (-0.0) == x for
/// every x, -0.0 included; the CG's product, `fluid::pressure::PaddedPattern`, is the user).
/// Kernels run `head` with the width as a constant ([`padded_dispatch`](crate::padded_dispatch)).
/// It pays where a loop runs again and again over rows in the cache; a loop that streams its
/// rows once from memory reads the pads' bytes too (docs/performance.md, "Padded rows").
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Padded<T> {
    /// Slots per row, 1-8.
    pub width: usize,
    pub head: Vec<T>,
    pub tail_start: Vec<u32>,
    pub tail: Vec<T>,
}

/// The width of [`Padded`] for CSR rows starting at `start`: the smallest in 1-8 past which
/// at most [`PAD_OVERFLOW`] of the rows reach.
pub fn padded_width(start: &[u32]) -> usize {
    let n = start.len().saturating_sub(1);
    // count[l]: rows of l items (9: more than 8)
    let mut count = [0usize; 10];
    for w in start.windows(2) {
        count[((w[1] - w[0]) as usize).min(9)] += 1;
    }
    let mut width = 8;
    // rows longer than w, for w from 8 down
    let mut past = count[9];
    for w in (1..=8).rev() {
        if past as f64 > PAD_OVERFLOW * n as f64 {
            break;
        }
        width = w;
        past += count[w];
    }
    width
}

impl<T: Copy> Padded<T> {
    /// The rows of a CSR with row starts `start` whose item at index p is `item(p)`, `width`
    /// slots per row (1-8), row r padded with `pad(r)`.
    pub fn with_width(start: &[u32], width: usize, item: impl Fn(usize) -> T, pad: impl Fn(usize) -> T) -> Padded<T> {
        assert!((1..=8).contains(&width), "padded width {width}");
        let n = start.len() - 1;
        let mut p = Padded { width, head: Vec::with_capacity(n * width), tail_start: Vec::with_capacity(n + 1), tail: Vec::new() };
        p.tail_start.push(0);
        for r in 0..n {
            let (s, e) = (start[r] as usize, start[r + 1] as usize);
            let h = s + (e - s).min(width);
            p.head.extend((s..h).map(&item));
            p.head.extend((h - s..width).map(|_| pad(r)));
            p.tail.extend((h..e).map(&item));
            p.tail_start.push(p.tail.len() as u32);
        }
        p
    }

    /// As [`Padded::with_width`] with [`padded_width`], or None when fewer than
    /// [`PAD_SHORT_ROWS`] of the rows are shorter than that width (rows that nearly all have
    /// the same length predict their loop exit, and the pads would only cost).
    pub fn if_irregular(start: &[u32], item: impl Fn(usize) -> T, pad: impl Fn(usize) -> T) -> Option<Padded<T>> {
        let n = start.len() - 1;
        let width = padded_width(start);
        let short = start.windows(2).filter(|w| ((w[1] - w[0]) as usize) < width).count();
        (short as f64 >= PAD_SHORT_ROWS * n as f64).then(|| Self::with_width(start, width, item, pad))
    }

    /// As [`Padded::with_width`], with [`padded_width`].
    pub fn of(start: &[u32], item: impl Fn(usize) -> T, pad: impl Fn(usize) -> T) -> Padded<T> {
        Self::with_width(start, padded_width(start), item, pad)
    }

    /// Rows.
    pub fn len(&self) -> usize {
        self.tail_start.len().saturating_sub(1)
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The `W` (= `width`) slots of row r.
    #[inline(always)]
    pub fn head_of<const W: usize>(&self, r: usize) -> &[T; W] {
        debug_assert_eq!(W, self.width);
        self.head[r * W..(r + 1) * W].try_into().unwrap()
    }

    /// The items of row r past its first `width`.
    #[inline(always)]
    pub fn tail_of(&self, r: usize) -> &[T] {
        &self.tail[self.tail_start[r] as usize..self.tail_start[r + 1] as usize]
    }
}

/// Calls `$f::<W>($args)` with `W` the constant equal to `$width` (1-8): the loops of a
/// [`Padded`] layout then run a trip count the compiler knows.
#[macro_export]
macro_rules! padded_dispatch {
    ($width:expr, $f:ident ( $($args:expr),* $(,)? )) => {
        match $width {
            1 => $f::<1>($($args),*),
            2 => $f::<2>($($args),*),
            3 => $f::<3>($($args),*),
            4 => $f::<4>($($args),*),
            5 => $f::<5>($($args),*),
            6 => $f::<6>($($args),*),
            7 => $f::<7>($($args),*),
            _ => $f::<8>($($args),*),
        }
    };
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn padded_rows_keep_the_row_order_and_overflow_into_the_tail() {
        // rows of 2, 0, 4 and 1 items; width 2
        let start = [0u32, 2, 2, 6, 7];
        let p = Padded::with_width(&start, 2, |k| k as i32, |r| -(r as i32) - 1);
        assert_eq!(p.head, vec![0, 1, -2, -2, 2, 3, 6, -4]);
        assert_eq!(p.tail, vec![4, 5]);
        assert_eq!(p.tail_of(2), &[4, 5]);
        assert!(p.tail_of(0).is_empty() && p.tail_of(3).is_empty());
        assert_eq!(p.head_of::<2>(3), &[6, -4]);
        // 100 rows of 4 items, 2 of 6 and 3 of 7: width 6 (3 rows past it), 5 past 5
        let mut lens = vec![4u32; 100];
        lens.extend([6, 6, 7, 7, 7]);
        let mut st = vec![0u32];
        for l in lens {
            st.push(st.last().unwrap() + l);
        }
        assert_eq!(padded_width(&st), 6);
        assert_eq!(padded_width(&[0, 3, 6, 9]), 3);
    }

    #[test]
    fn starts_and_symmetric_rows() {
        assert_eq!(starts(3, [2, 0, 2].into_iter()), vec![0, 1, 1, 3]);
        let (s, c, k) = symmetric(3, &[[0, 1], [1, 2], [0, 2]]);
        assert_eq!(s, vec![0, 2, 4, 6]);
        assert_eq!(c, vec![1, 2, 0, 2, 1, 0]);
        assert_eq!(k, vec![0, 2, 0, 1, 1, 2]);
        let mut a = [0usize, 2, 0, 3];
        accumulate(&mut a);
        assert_eq!(a, [0, 2, 2, 5]);
    }
}
