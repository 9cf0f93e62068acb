//! Two f64 lanes: the arithmetic of a hot loop written once, for one item ([`f64`]) or two at a
//! time ([`F2`]), with the same bits.
//!
//! [`F2`] is SSE2's 128-bit register on x86-64: SSE2 is part of every x86-64 CPU, so the code
//! is chosen at compile time and is the same on every machine (DETERMINISM.md: nothing chosen
//! at run time by CPU features). Each lane's add, subtract, multiply, divide, square root,
//! negation, compare and select is the IEEE operation the scalar code does, so a loop that
//! runs items two at a time gives every item the bits it gets alone, provided it spells the
//! same operations in the same order: the functions generic over [`Lanes`] are that one
//! spelling (the contact kernel's forces of a touching pair, `dem::contacts`, for one
//! interaction or two intact bonds at once). Sums across items stay serial, in item order, in
//! the caller (lane 0, then lane 1). On other targets `F2` is a pair of scalars.

use std::ops::{Add, Div, Mul, Neg, Sub};

/// What the generic kernels need of a number: f64 itself, or two of them.
pub trait Lanes: Copy + Add<Output = Self> + Sub<Output = Self> + Mul<Output = Self> + Div<Output = Self> + Neg<Output = Self> {
    /// Per-lane outcome of a comparison.
    type Mask: Copy;
    fn splat(v: f64) -> Self;
    /// self > o, per lane (false for NaN).
    fn gt(self, o: Self) -> Self::Mask;
    /// self < o, per lane (false for NaN).
    fn lt(self, o: Self) -> Self::Mask;
    /// `a` where the mask holds, else `b`, per lane.
    fn select(m: Self::Mask, a: Self, b: Self) -> Self;
    /// |self|: the sign bit cleared.
    fn abs(self) -> Self;
    /// The correctly rounded square root.
    fn sqrt(self) -> Self;
}

impl Lanes for f64 {
    type Mask = bool;
    #[inline(always)]
    fn splat(v: f64) -> f64 {
        v
    }
    #[inline(always)]
    fn gt(self, o: f64) -> bool {
        self > o
    }
    #[inline(always)]
    fn lt(self, o: f64) -> bool {
        self < o
    }
    #[inline(always)]
    fn select(m: bool, a: f64, b: f64) -> f64 {
        if m { a } else { b }
    }
    #[inline(always)]
    fn abs(self) -> f64 {
        f64::abs(self)
    }
    #[inline(always)]
    fn sqrt(self) -> f64 {
        f64::sqrt(self)
    }
}

#[cfg(all(target_arch = "x86_64", target_feature = "sse2"))]
mod imp {
    // SAFETY (every `unsafe` below): these SSE2 intrinsics only compute on registers, and SSE2
    // is enabled in every x86-64 build (the target's baseline; `cfg` above).
    use std::arch::x86_64::*;

    /// Lane-wise binary operations, each one SSE2 instruction.
    macro_rules! binary {
        ($($f:ident $op:ident),*) => {
            $(#[inline(always)]
            pub(super) fn $f(self, o: F2) -> F2 {
                F2(unsafe { $op(self.0, o.0) })
            })*
        };
    }

    /// Two f64 lanes in an SSE2 register; lane 0 is the first item.
    #[derive(Clone, Copy, Debug)]
    pub struct F2(pub(super) __m128d);

    impl F2 {
        /// Lanes (a, b).
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> F2 {
            F2(unsafe { _mm_set_pd(b, a) })
        }
        /// `s[0]`, `s[1]` (s must hold two).
        #[inline(always)]
        pub fn load(s: &[f64]) -> F2 {
            let s = &s[..2];
            // SAFETY: two f64 in bounds; an unaligned load
            F2(unsafe { _mm_loadu_pd(s.as_ptr()) })
        }
        /// Writes the lanes to `s[0]`, `s[1]` (s must hold two).
        #[inline(always)]
        pub fn store(self, s: &mut [f64]) {
            let s = &mut s[..2];
            // SAFETY: two f64 in bounds; an unaligned store
            unsafe { _mm_storeu_pd(s.as_mut_ptr(), self.0) }
        }
        /// Lane 0.
        #[inline(always)]
        pub fn lo(self) -> f64 {
            unsafe { _mm_cvtsd_f64(self.0) }
        }
        /// Lane 1.
        #[inline(always)]
        pub fn hi(self) -> f64 {
            unsafe { _mm_cvtsd_f64(_mm_unpackhi_pd(self.0, self.0)) }
        }
        binary!(add _mm_add_pd, sub _mm_sub_pd, mul _mm_mul_pd, div _mm_div_pd);
        #[inline(always)]
        pub(super) fn sqrt(self) -> F2 {
            F2(unsafe { _mm_sqrt_pd(self.0) })
        }
        /// The sign bit flipped, as the scalar negation does.
        #[inline(always)]
        pub(super) fn neg(self) -> F2 {
            F2(unsafe { _mm_xor_pd(self.0, _mm_set1_pd(-0.0)) })
        }
    }

    /// All ones in a lane where a comparison held.
    #[derive(Clone, Copy, Debug)]
    pub struct M2(pub(super) __m128d);

    impl M2 {
        /// Whether the comparison held in either lane.
        #[inline(always)]
        pub fn any(self) -> bool {
            unsafe { _mm_movemask_pd(self.0) != 0 }
        }
        /// Either lane of self or o.
        #[inline(always)]
        pub fn or(self, o: M2) -> M2 {
            M2(unsafe { _mm_or_pd(self.0, o.0) })
        }
    }

    impl super::Lanes for F2 {
        type Mask = M2;
        #[inline(always)]
        fn splat(v: f64) -> F2 {
            F2(unsafe { _mm_set1_pd(v) })
        }
        #[inline(always)]
        fn gt(self, o: F2) -> M2 {
            M2(unsafe { _mm_cmpgt_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn lt(self, o: F2) -> M2 {
            M2(unsafe { _mm_cmplt_pd(self.0, o.0) })
        }
        #[inline(always)]
        fn select(m: M2, a: F2, b: F2) -> F2 {
            F2(unsafe { _mm_or_pd(_mm_and_pd(m.0, a.0), _mm_andnot_pd(m.0, b.0)) })
        }
        #[inline(always)]
        fn abs(self) -> F2 {
            F2(unsafe { _mm_andnot_pd(_mm_set1_pd(-0.0), self.0) })
        }
        #[inline(always)]
        fn sqrt(self) -> F2 {
            F2::sqrt(self)
        }
    }
}

#[cfg(not(all(target_arch = "x86_64", target_feature = "sse2")))]
mod imp {
    /// Two f64 lanes; lane 0 is the first item.
    #[derive(Clone, Copy, Debug)]
    pub struct F2(pub(super) [f64; 2]);

    impl F2 {
        /// Lanes (a, b).
        #[inline(always)]
        pub fn new(a: f64, b: f64) -> F2 {
            F2([a, b])
        }
        /// `s[0]`, `s[1]` (s must hold two).
        #[inline(always)]
        pub fn load(s: &[f64]) -> F2 {
            F2([s[0], s[1]])
        }
        /// Writes the lanes to `s[0]`, `s[1]` (s must hold two).
        #[inline(always)]
        pub fn store(self, s: &mut [f64]) {
            s[..2].copy_from_slice(&self.0);
        }
        /// Lane 0.
        #[inline(always)]
        pub fn lo(self) -> f64 {
            self.0[0]
        }
        /// Lane 1.
        #[inline(always)]
        pub fn hi(self) -> f64 {
            self.0[1]
        }
        #[inline(always)]
        pub(super) fn add(self, o: F2) -> F2 {
            F2([self.0[0] + o.0[0], self.0[1] + o.0[1]])
        }
        #[inline(always)]
        pub(super) fn sub(self, o: F2) -> F2 {
            F2([self.0[0] - o.0[0], self.0[1] - o.0[1]])
        }
        #[inline(always)]
        pub(super) fn mul(self, o: F2) -> F2 {
            F2([self.0[0] * o.0[0], self.0[1] * o.0[1]])
        }
        #[inline(always)]
        pub(super) fn div(self, o: F2) -> F2 {
            F2([self.0[0] / o.0[0], self.0[1] / o.0[1]])
        }
        #[inline(always)]
        pub(super) fn sqrt(self) -> F2 {
            F2([self.0[0].sqrt(), self.0[1].sqrt()])
        }
        #[inline(always)]
        pub(super) fn neg(self) -> F2 {
            F2([-self.0[0], -self.0[1]])
        }
    }

    /// Per lane: the comparison held.
    #[derive(Clone, Copy, Debug)]
    pub struct M2([bool; 2]);

    impl M2 {
        /// Whether the comparison held in either lane.
        #[inline(always)]
        pub fn any(self) -> bool {
            self.0[0] | self.0[1]
        }
        /// Either lane of self or o.
        #[inline(always)]
        pub fn or(self, o: M2) -> M2 {
            M2([self.0[0] | o.0[0], self.0[1] | o.0[1]])
        }
    }

    impl super::Lanes for F2 {
        type Mask = M2;
        #[inline(always)]
        fn splat(v: f64) -> F2 {
            F2([v, v])
        }
        #[inline(always)]
        fn gt(self, o: F2) -> M2 {
            M2([self.0[0] > o.0[0], self.0[1] > o.0[1]])
        }
        #[inline(always)]
        fn lt(self, o: F2) -> M2 {
            M2([self.0[0] < o.0[0], self.0[1] < o.0[1]])
        }
        #[inline(always)]
        fn select(m: M2, a: F2, b: F2) -> F2 {
            F2([if m.0[0] { a.0[0] } else { b.0[0] }, if m.0[1] { a.0[1] } else { b.0[1] }])
        }
        #[inline(always)]
        fn abs(self) -> F2 {
            F2([self.0[0].abs(), self.0[1].abs()])
        }
        #[inline(always)]
        fn sqrt(self) -> F2 {
            F2::sqrt(self)
        }
    }
}

pub use imp::{F2, M2};

/// The operators of two lanes, each the lane-wise operation of `imp`.
macro_rules! lane_ops {
    ($($op:ident $f:ident),*) => {
        $(impl $op for F2 {
            type Output = F2;
            #[inline(always)]
            fn $f(self, o: F2) -> F2 {
                F2::$f(self, o)
            }
        })*
    };
}

lane_ops!(Add add, Sub sub, Mul mul, Div div);

impl Neg for F2 {
    type Output = F2;
    #[inline(always)]
    fn neg(self) -> F2 {
        F2::neg(self)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Values that tell IEEE operations apart: zeros of both signs, subnormals, huge and tiny
    /// magnitudes, infinities and NaN.
    const VALUES: [f64; 14] = [0.0, -0.0, 1.0, -1.0, 0.1, -3.7e5, 1e-100, -1e-101, 5e-324, -2.2e-308, 1.7e308, f64::INFINITY, f64::NEG_INFINITY, f64::NAN];

    fn same(a: f64, b: f64) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Every operation of two lanes gives each lane the bits of the scalar operation, for
    /// every pair of values (both lane orders).
    #[test]
    fn each_lane_has_the_bits_of_the_scalar_operation() {
        for &a in &VALUES {
            for &b in &VALUES {
                for &c in &VALUES {
                    let (x, y) = (F2::new(a, c), F2::new(b, a));
                    let want = [(a, b), (c, a)];
                    let lanes = |v: F2| [v.lo(), v.hi()];
                    let ops: [(&str, F2, fn(f64, f64) -> f64); 9] = [
                        ("add", x + y, |p, q| p + q),
                        ("sub", x - y, |p, q| p - q),
                        ("mul", x * y, |p, q| p * q),
                        ("div", x / y, |p, q| p / q),
                        ("neg", -x, |p, _| -p),
                        ("sqrt", Lanes::sqrt(x), |p, _| p.sqrt()),
                        ("select gt", F2::select(x.gt(y), x, y), |p, q| f64::select(p.gt(q), p, q)),
                        ("select lt", F2::select(x.lt(y), y, x), |p, q| f64::select(p.lt(q), q, p)),
                        ("abs", x.abs(), |p, _| p.abs()),
                    ];
                    for (name, v, f) in ops {
                        for (lane, (p, q)) in want.iter().enumerate() {
                            let got = lanes(v)[lane];
                            assert!(same(got, f(*p, *q)), "{name} lane {lane} of ({p:e}, {q:e}): {got:e} vs {:e}", f(*p, *q));
                        }
                    }
                }
            }
        }
        assert_eq!(F2::splat(2.5).hi().to_bits(), 2.5f64.to_bits());
        // loads and stores of two slots, lane 0 first; any and or of the comparisons
        let mut v = [1.0, 2.0, 3.0];
        let l = F2::load(&v[1..]);
        assert_eq!((l.lo(), l.hi()), (2.0, 3.0));
        F2::new(-4.0, 5.0).store(&mut v[..2]);
        assert_eq!(v, [-4.0, 5.0, 3.0]);
        let (a, b) = (F2::new(1.0, 2.0), F2::new(2.0, 1.0));
        assert!(a.lt(b).any() && a.gt(b).any() && a.lt(b).or(a.gt(b)).any());
        assert!(!a.lt(a).any() && !a.lt(a).or(a.gt(a)).any());
        assert!(!F2::splat(f64::NAN).gt(F2::splat(0.0)).any());
        // the sign bit of abs and of select's masked-out lane
        assert_eq!(F2::new(-0.0, 1.0).abs().lo().to_bits(), 0);
        assert_eq!(F2::select(F2::new(1.0, 1.0).gt(F2::splat(2.0)), F2::splat(3.0), F2::new(-0.0, 4.0)).lo().to_bits(), (-0.0f64).to_bits());
    }
}
