//! Fixed-chunk loops: the one way the crate runs a loop serially or in parallel with the same
//! results (DETERMINISM.md, floating point).
//!
//! A loop over n items is cut into consecutive chunks of a fixed size (a constant below, never
//! the thread count); the chunk k covers items `k * size .. min((k + 1) * size, n)`. Each chunk
//! is handled by one call, its result kept in chunk order, so a reduction that adds the
//! per-chunk partials in chunk order ([`sum`]) gives the same bits on any thread count, and
//! whether the chunks ran in parallel or not. The same pieces, the same calls, the same order:
//! the parallel and the serial loop are one function here, never two copies at a call site.

use rayon::prelude::*;

/// Items per chunk of the DEM loops (particles, interactions). 512 rather than 2048: on the
/// reference specimen (17k particles, 9 chunks of 2048) two threads split the particle loop
/// 5:4 and waited for the longer half; with 34 chunks the dry step on two threads went from
/// 481 to 413 us (`cargo bench --bench dem -- dry_step_reference`), one thread unchanged.
pub const DEM: usize = 512;

/// Rows per chunk of the pore-fluid loops (cells, unknowns of the pressure system).
pub const FLUID: usize = 4096;

/// `acc.max(x)` for a running maximum that is never NaN (it starts at a number and takes only
/// values of x greater than itself), as one compare and select: `f64::max`'s rule for NaN puts
/// five dependent instructions on the chain carried from item to item. A NaN x is skipped, as
/// `f64::max` skips it; the two differ only for zeros of opposite signs, which the callers'
/// maxima (of squares, pressures, loss fractions) never compare.
#[inline(always)]
pub fn running_max(acc: f64, x: f64) -> f64 {
    if x > acc { x } else { acc }
}

/// Data cut into the same consecutive pieces: a slice, an index range, or a tuple of them. A
/// tuple is as long as its shortest member (as with `zip`); the callers pass equal lengths.
pub trait Split: Sized + Send {
    /// Number of items.
    fn items(&self) -> usize;
    /// The first `mid` items and the rest (`mid <= items`).
    fn cut(self, mid: usize) -> (Self, Self);
}

impl<T: Send> Split for &mut [T] {
    #[inline]
    fn items(&self) -> usize {
        <[T]>::len(self)
    }
    #[inline]
    fn cut(self, mid: usize) -> (Self, Self) {
        self.split_at_mut(mid)
    }
}

impl<T: Sync> Split for &[T] {
    #[inline]
    fn items(&self) -> usize {
        <[T]>::len(self)
    }
    #[inline]
    fn cut(self, mid: usize) -> (Self, Self) {
        <[T]>::split_at(self, mid)
    }
}

impl Split for std::ops::Range<usize> {
    #[inline]
    fn items(&self) -> usize {
        self.end.saturating_sub(self.start)
    }
    #[inline]
    fn cut(self, mid: usize) -> (Self, Self) {
        let m = self.start + mid;
        (self.start..m, m..self.end)
    }
}

macro_rules! split_tuple {
    ($($t:ident $a:ident $b:ident),+) => {
        impl<$($t: Split),+> Split for ($($t,)+) {
            #[inline]
            fn items(&self) -> usize {
                let ($($a,)+) = self;
                let mut n = usize::MAX;
                $(n = n.min($a.items());)+
                n
            }
            #[inline]
            fn cut(self, mid: usize) -> (Self, Self) {
                let ($($a,)+) = self;
                $(let $a = $a.cut(mid);)+
                (($($a.0,)+), ($($a.1,)+))
            }
        }
    };
}

split_tuple!(A a0 b0, B a1 b1);
split_tuple!(A a0 b0, B a1 b1, C a2 b2);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4, F a5 b5);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4, F a5 b5, G a6 b6);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4, F a5 b5, G a6 b6, H a7 b7);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4, F a5 b5, G a6 b6, H a7 b7, I a8 b8);
split_tuple!(A a0 b0, B a1 b1, C a2 b2, D a3 b3, E a4 b4, F a5 b5, G a6 b6, H a7 b7, I a8 b8, J a9 b9);

/// `f(k, chunk k of data)` for every chunk of `size` items (the last one shorter), in
/// parallel when `par`; the results in chunk order. The first item of chunk k is `k * size`.
pub fn map<S: Split, R: Send>(par: bool, size: usize, data: S, f: impl Fn(usize, S) -> R + Sync) -> Vec<R> {
    assert!(size > 0, "chunk size 0");
    let mut rest = data;
    if !par {
        let mut out = Vec::with_capacity(rest.items().div_ceil(size));
        let mut k = 0;
        while rest.items() > 0 {
            let m = size.min(rest.items());
            let (head, tail) = rest.cut(m);
            out.push(f(k, head));
            rest = tail;
            k += 1;
        }
        return out;
    }
    let mut pieces = Vec::with_capacity(rest.items().div_ceil(size));
    while rest.items() > 0 {
        let m = size.min(rest.items());
        let (head, tail) = rest.cut(m);
        pieces.push(head);
        rest = tail;
    }
    map_pieces(true, pieces, f)
}

/// `v` cut into `pieces` consecutive slices, piece k from `bound(k)` to `bound(k + 1)`
/// (`bound(0)` = 0, `bound(pieces)` = v.len()): the pieces of [`map_pieces`] for chunks of
/// uneven length.
pub fn cut_at<T>(v: &mut [T], pieces: usize, bound: impl Fn(usize) -> usize) -> Vec<&mut [T]> {
    let mut out = Vec::with_capacity(pieces);
    let mut rest = v;
    for k in 0..pieces {
        let (head, tail) = rest.split_at_mut(bound(k + 1) - bound(k));
        out.push(head);
        rest = tail;
    }
    out
}

/// `f(k, pieces[k])` for every piece (cut by the caller, e.g. rows of uneven length), in
/// parallel when `par`; the results in piece order.
pub fn map_pieces<S: Send, R: Send>(par: bool, pieces: Vec<S>, f: impl Fn(usize, S) -> R + Sync) -> Vec<R> {
    if par { pieces.into_par_iter().enumerate().map(|(k, s)| f(k, s)).collect() } else { pieces.into_iter().enumerate().map(|(k, s)| f(k, s)).collect() }
}

/// The per-chunk partials `f(k, chunk k)` of [`map`] added in chunk order, starting from 0:
/// the same bits serially, in parallel and on any thread count.
pub fn sum<const K: usize, S: Split>(par: bool, size: usize, data: S, f: impl Fn(usize, S) -> [f64; K] + Sync) -> [f64; K] {
    let mut s = [0.0; K];
    for part in map(par, size, data, f) {
        for q in 0..K {
            s[q] += part[q];
        }
    }
    s
}

/// Asks the CPU to bring the cache line of `item` into the cache ahead of its use: a hint
/// (SSE's `prefetcht0`, part of every x86-64 CPU, chosen at compile time), which changes no
/// value and no result; nothing on other targets. For gathers whose addresses the hardware
/// prefetcher cannot guess, such as particle j of an interaction some places ahead in the
/// contact kernel (where the records are out of the cache; where they are in it, a prefetch
/// only costs: docs/performance.md, "The preconditioner's blocks by size").
#[inline(always)]
pub fn prefetch<T>(item: &T) {
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch reads nothing the program sees and cannot fault; the pointer is that
    // of a live reference.
    unsafe {
        std::arch::x86_64::_mm_prefetch::<{ std::arch::x86_64::_MM_HINT_T0 }>((item as *const T).cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = item;
}

/// The per-chunk lists of [`map`] joined in chunk order.
pub fn concat<T>(parts: Vec<Vec<T>>) -> Vec<T> {
    let mut all = Vec::with_capacity(parts.iter().map(Vec::len).sum());
    for p in parts {
        all.extend(p);
    }
    all
}

#[cfg(test)]
mod tests {
    use super::*;

    fn values(n: usize) -> Vec<f64> {
        (0..n).map(|i| ((i * 7919) % 1013) as f64 * 1e-3 - 0.3 + 1e-9 * i as f64).collect()
    }

    /// The chunked sum equals the serial chunk-by-chunk sum, bit for bit, serially and in
    /// parallel on 1 and 2 threads; and it differs from the plain serial sum (so the test
    /// would see a change of the summation order).
    #[test]
    fn chunked_sum_is_the_chunk_order_sum_on_any_pool() {
        let n = 5 * DEM + 17;
        let v = values(n);
        let mut want = 0.0;
        for c in v.chunks(DEM) {
            want += c.iter().fold(0.0, |a, b| a + b);
        }
        let chunked = |par: bool| sum(par, DEM, &v[..], |_, c| [c.iter().fold(0.0, |a, b| a + b)])[0];
        for th in [1, 2] {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(th).build().unwrap();
            for par in [false, true] {
                assert_eq!(pool.install(|| chunked(par)).to_bits(), want.to_bits(), "{th} threads, par {par}");
            }
        }
        let plain = v.iter().fold(0.0, |a, b| a + b);
        assert_ne!(plain.to_bits(), want.to_bits(), "the data do not tell the orders apart");
    }

    /// Chunks cover the items in order, the last one shorter; tuples and ranges are cut alike;
    /// writes through the pieces land in the right slots.
    #[test]
    fn chunks_cover_the_items_in_order() {
        let n = 2 * FLUID + 5;
        let mut a = vec![0usize; n];
        let mut b = vec![0.0f64; n];
        for par in [false, true] {
            let spans = map(par, FLUID, (&mut a[..], &mut b[..], 0..n), |k, (x, y, r)| {
                for (q, i) in r.clone().enumerate() {
                    x[q] = i;
                    y[q] = k as f64;
                }
                (r.start, r.end, x.len())
            });
            assert_eq!(spans, vec![(0, FLUID, FLUID), (FLUID, 2 * FLUID, FLUID), (2 * FLUID, n, 5)]);
            assert!(a.iter().enumerate().all(|(i, &v)| v == i));
            assert!(b.iter().enumerate().all(|(i, &v)| v == (i / FLUID) as f64));
        }
        assert!(map(true, DEM, 0..0, |_, r| r.len()).is_empty());
        assert_eq!(concat(map(false, 3, 0..7, |_, r| r.collect::<Vec<_>>())), (0..7).collect::<Vec<_>>());
        assert_eq!(map_pieces(true, vec![3, 1, 2], |k, v| k * 10 + v), vec![3, 11, 22]);
    }
}
