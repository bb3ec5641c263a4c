//! [`Lanes`]: `W` `f32` values (16 by default), one per drone, operated on element-wise.
#![allow(clippy::needless_range_loop)] // index loops over lanes are what LLVM vectorizes predictably
//!
//! The operations are plain loops over a `[f32; W]`, which LLVM may vectorize. They are
//! the reference for the CPU backend's register types (`math::simd` on x86-64: the same
//! operations, one intrinsic per register), which its step runs on after reinterpreting
//! its `Lanes` ([`LaneReal`], `recast`); off x86-64 the step runs on `Lanes` itself.
//! No operation is fused, and no operation mixes lanes, so every instruction set and
//! lane count gives the same bits.

use super::Real;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// The widest lane count the CPU backend uses (AVX-512: sixteen `f32` per register), and
/// the default of [`Lanes`].
pub const LANES: usize = 16;

/// `W` `f32` lanes, one drone each (16 unless named).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes<const W: usize = LANES>(pub [f32; W]);

/// Which element of a per-drone slice each lane reads: `start + lane` for a slice of one
/// value per drone (clamped to the last drone in a short tail group), `0` for a shared
/// value. Computed once per group, so gathers need no division.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneIndex<const W: usize = LANES> {
    /// The element each lane reads.
    pub index: [usize; W],
    /// True when the slice holds one shared value (every lane reads element 0).
    pub shared: bool,
    /// True when lane `l` reads element `index[0] + l` (a whole group of a per-drone
    /// slice): the gathers read one run of elements.
    pub contiguous: bool,
}

impl<const W: usize> LaneIndex<W> {
    /// Indices of drones `start .. start + W` into a slice of length `len` (1 or N).
    #[inline(always)]
    pub fn new(start: usize, len: usize) -> Self {
        let last = len.saturating_sub(1);
        LaneIndex {
            index: std::array::from_fn(|l| if len <= 1 { 0 } else { (start + l).min(last) }),
            shared: len <= 1,
            contiguous: len > 1 && start.saturating_add(W) <= len,
        }
    }

    /// Builds lanes from `read(element)` for each lane's element (a broadcast when the
    /// value is shared).
    #[inline(always)]
    pub fn gather<T>(&self, src: &[T], read: impl Fn(&T) -> f32) -> Lanes<W> {
        if self.shared {
            return Lanes([read(&src[0]); W]);
        }
        if self.contiguous {
            if let Some(run) = src.get(self.index[0]..self.index[0] + W) {
                return Lanes(std::array::from_fn(|l| read(&run[l])));
            }
        }
        Lanes(self.index.map(|i| read(&src[i])))
    }
}

/// `W` booleans, the result of comparing two [`Lanes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneMask<const W: usize = LANES>(pub [bool; W]);

/// The mask of 16 lanes.
pub type Mask16 = LaneMask<LANES>;

impl<const W: usize> Lanes<W> {
    /// Builds lanes from a function of the lane index.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        Lanes(super::array_fn(0.0, f))
    }

    /// Loads `W` values from `src`; missing values (a short tail) repeat the last one.
    #[inline(always)]
    pub fn load(src: &[f32]) -> Self {
        if src.len() >= W {
            let mut out = [0.0; W];
            out.copy_from_slice(&src[..W]);
            Lanes(out)
        } else {
            load_tail(src)
        }
    }

    /// Stores the first `dst.len().min(W)` lanes into `dst`.
    #[inline(always)]
    pub fn store(self, dst: &mut [f32]) {
        if dst.len() >= W {
            // A copy of a constant length: vector stores. (With the short tail in line,
            // LLVM merged both into a `memcpy` call of `min(len, W)` per component and
            // group.)
            dst[..W].copy_from_slice(&self.0);
        } else {
            store_tail(&self, dst);
        }
    }
}

/// [`Lanes::load`] of a short tail (out of line: the group loop's common case stays
/// a few vector loads).
#[cold]
#[inline(never)]
fn load_tail<const W: usize>(src: &[f32]) -> Lanes<W> {
    Lanes::load_short(src)
}

/// [`Lanes::store`] into a short tail (out of line, as [`load_tail`], so that LLVM does
/// not merge it with the full store into one `memcpy` call).
#[cold]
#[inline(never)]
fn store_tail<const W: usize>(src: &Lanes<W>, dst: &mut [f32]) {
    src.store_short(dst)
}

impl<const W: usize> Lanes<W> {
    /// The lanes of a short tail (fewer than `W` values): `src`'s values, then its last
    /// value repeated (all 0 for an empty `src`). One load per lane, unrolled, with no
    /// call: a copy of a run-time length, `copy_from_slice` or its loop, is a `memcpy`
    /// call per component. A single value (a batch of one drone) is one broadcast: the
    /// lanes then leave in one wide store, where lanes assembled one at a time leave in
    /// narrow stores that a wide load of them waits for.
    #[inline(always)]
    pub fn load_short(src: &[f32]) -> Self {
        match src.len() {
            0 => Lanes([0.0; W]),
            1 => Lanes([src[0]; W]),
            n => Lanes::from_fn(|i| src[i.min(n - 1)]),
        }
    }

    /// Stores the first `dst.len().min(W)` lanes into `dst`, one conditional store per
    /// lane (no `memcpy` call, as [`Lanes::load_short`]).
    #[inline(always)]
    pub fn store_short(&self, dst: &mut [f32]) {
        let n = dst.len();
        for (i, &v) in self.0.iter().enumerate() {
            if i < n {
                dst[i] = v;
            }
        }
    }
}

macro_rules! lanewise_binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl<const W: usize> $tr for Lanes<W> {
            type Output = Lanes<W>;
            #[inline(always)]
            fn $f(self, o: Lanes<W>) -> Lanes<W> {
                let mut out = [0.0f32; W];
                for i in 0..W {
                    out[i] = self.0[i] $op o.0[i];
                }
                Lanes(out)
            }
        }
        impl<const W: usize> $atr for Lanes<W> {
            #[inline(always)]
            fn $af(&mut self, o: Lanes<W>) {
                *self = *self $op o;
            }
        }
    };
}

lanewise_binop!(Add, add, AddAssign, add_assign, +);
lanewise_binop!(Sub, sub, SubAssign, sub_assign, -);
lanewise_binop!(Mul, mul, MulAssign, mul_assign, *);

impl<const W: usize> Div for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn div(self, o: Lanes<W>) -> Lanes<W> {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = self.0[i] / o.0[i];
        }
        Lanes(out)
    }
}

impl<const W: usize> Neg for Lanes<W> {
    type Output = Lanes<W>;
    #[inline(always)]
    fn neg(self) -> Lanes<W> {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = -self.0[i];
        }
        Lanes(out)
    }
}

// The element-wise loops below are written out (no closures): closures are not always
// inlined, and an out-of-line call would run without the dispatched target features.

macro_rules! mask_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl<const W: usize> $tr for LaneMask<W> {
            type Output = LaneMask<W>;
            #[inline(always)]
            fn $f(self, o: LaneMask<W>) -> LaneMask<W> {
                let mut out = [false; W];
                for i in 0..W {
                    out[i] = self.0[i] $op o.0[i];
                }
                LaneMask(out)
            }
        }
    };
}

mask_binop!(BitAnd, bitand, &);
mask_binop!(BitOr, bitor, |);

impl<const W: usize> Not for LaneMask<W> {
    type Output = LaneMask<W>;
    #[inline(always)]
    fn not(self) -> LaneMask<W> {
        let mut out = [false; W];
        for i in 0..W {
            out[i] = !self.0[i];
        }
        LaneMask(out)
    }
}

impl<const W: usize> Real for Lanes<W> {
    type Mask = LaneMask<W>;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x as f32; W])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = self.0[i].sqrt();
        }
        Lanes(out)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = self.0[i].abs();
        }
        Lanes(out)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // A compare-and-select (not `f32::min`) lowers to one vminps; NaN in `self`
        // yields `o`, like `f32::min`.
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = if self.0[i] < o.0[i] { self.0[i] } else { o.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = if self.0[i] > o.0[i] { self.0[i] } else { o.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> LaneMask<W> {
        let mut out = [false; W];
        for i in 0..W {
            out[i] = self.0[i] < o.0[i];
        }
        LaneMask(out)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> LaneMask<W> {
        let mut out = [false; W];
        for i in 0..W {
            out[i] = self.0[i] > o.0[i];
        }
        LaneMask(out)
    }
    #[inline(always)]
    fn is_finite(self) -> LaneMask<W> {
        // |x| < inf is false for NaN and for ±inf.
        let mut out = [false; W];
        for i in 0..W {
            out[i] = self.0[i].abs() < f32::INFINITY;
        }
        LaneMask(out)
    }
    #[inline(always)]
    fn select(mask: LaneMask<W>, a: Self, b: Self) -> Self {
        let mut out = [0.0f32; W];
        for i in 0..W {
            out[i] = if mask.0[i] { a.0[i] } else { b.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn mask_splat(value: bool) -> LaneMask<W> {
        LaneMask([value; W])
    }
    #[inline(always)]
    fn any(mask: LaneMask<W>) -> bool {
        mask.0.iter().any(|&m| m)
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0f32; W], [0.0f32; W]);
        for i in 0..W {
            (s[i], c[i]) = self.0[i].sin_cos();
        }
        (Lanes(s), Lanes(c))
    }
}

/// A type laid out exactly as `Lanes<W>`, whose operations give the bits of `Lanes<W>`'s:
/// what the CPU backend's step runs on (`Lanes<W>` itself, or a register type of the
/// dispatched instruction set).
///
/// # Safety
/// Implementors must have the size and alignment of `Lanes<W>`, with lane `i` in the
/// bytes of `Lanes<W>.0[i]`, and compute every [`Real`] operation as `Lanes<W>` does.
pub unsafe trait LaneReal<const W: usize>: Real {}

// SAFETY: the identity.
unsafe impl<const W: usize> LaneReal<W> for Lanes<W> {}

/// Reinterprets `a` (a value, an array or a `#[repr(C)]` struct over `Lanes<W>`) as the
/// same over a [`LaneReal<W>`].
///
/// # Safety
/// `B` must be `A` with every `Lanes<W>` replaced by one `LaneReal<W>` type, `A` a
/// `Lanes<W>`, an array of them or a `#[repr(C)]` struct of such fields, and the processor
/// must support that type's instruction set.
#[inline(always)]
pub(crate) unsafe fn recast<A, B>(a: &A) -> &B {
    const { assert!(size_of::<A>() == size_of::<B>() && align_of::<A>() == align_of::<B>()) };
    // SAFETY: the caller's contract; size and alignment are checked above.
    unsafe { &*(a as *const A).cast::<B>() }
}

/// [`recast`] for a mutable reference.
///
/// # Safety
/// As [`recast`].
#[inline(always)]
pub(crate) unsafe fn recast_mut<A, B>(a: &mut A) -> &mut B {
    const { assert!(size_of::<A>() == size_of::<B>() && align_of::<A>() == align_of::<B>()) };
    // SAFETY: as in `recast`.
    unsafe { &mut *(a as *mut A).cast::<B>() }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Whole groups (read as one run), short tails (the last element repeated) and
    /// shared values each read what `values[min(start + lane, len - 1)]` or
    /// `values[0]` holds.
    #[test]
    fn lane_index_gathers_runs_tails_and_shared_values() {
        let values: Vec<[f32; 2]> = (0..37).map(|i| [i as f32, -(i as f32)]).collect();
        for start in [0, 4, 16, 32, 33, 36] {
            let idx = LaneIndex::<8>::new(start, values.len());
            assert_eq!(idx.contiguous, start + 8 <= values.len(), "start {start}");
            let got = idx.gather(&values, |v| v[1]);
            for l in 0..8 {
                assert_eq!(got.0[l], values[(start + l).min(36)][1], "start {start}, lane {l}");
            }
        }
        let shared = LaneIndex::<8>::new(16, 1);
        assert!(shared.shared && !shared.contiguous);
        assert_eq!(shared.gather(&values[..1], |v| v[0]).0, [0.0; 8]);
    }

    #[test]
    fn lanes_match_scalar_ops() {
        let a = Lanes::<LANES>::from_fn(|i| i as f32 - 7.5);
        let b = Lanes::from_fn(|i| 0.25 * i as f32 + 1.0);
        let sum = a + b;
        let quo = a / b;
        let mn = a.min(b);
        for i in 0..LANES {
            assert_eq!(sum.0[i], a.0[i] + b.0[i]);
            assert_eq!(quo.0[i], a.0[i] / b.0[i]);
            assert_eq!(mn.0[i], a.0[i].min(b.0[i]));
        }
        let nan = Lanes::<LANES>::from_fn(|i| if i == 3 { f32::NAN } else { 1.0 });
        let fin = nan.is_finite();
        assert!(!fin.0[3] && fin.0[2]);
        // NaN clamps to the lower bound, as the scalar `Real::clamp` does.
        assert_eq!(nan.clamp(Lanes::splat(-1.0), Lanes::splat(2.0)).0[3], -1.0);
        assert_eq!(f32::NAN.clamp_real(-1.0, 2.0), -1.0);
    }

    trait ClampReal {
        fn clamp_real(self, lo: f32, hi: f32) -> f32;
    }
    impl ClampReal for f32 {
        fn clamp_real(self, lo: f32, hi: f32) -> f32 {
            Real::clamp(self, lo, hi)
        }
    }

    #[test]
    fn short_loads_repeat_the_last_value() {
        let l = Lanes::<LANES>::load(&[1.0, 2.0, 3.0]);
        assert_eq!(l.0[2], 3.0);
        assert_eq!(l.0[15], 3.0);
        let mut dst = [0.0; 3];
        l.store(&mut dst);
        assert_eq!(dst, [1.0, 2.0, 3.0]);
    }
}
