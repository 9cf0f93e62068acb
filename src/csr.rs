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

#[cfg(test)]
mod tests {
    use super::*;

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
