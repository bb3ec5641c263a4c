//! [`Lanes`]: 16 `f32` values, one per drone, operated on element-wise.
#![allow(clippy::needless_range_loop)] // index loops over lanes are what LLVM vectorizes predictably
//!
//! The operations are plain loops over a `[f32; 16]`. Inlined into a function compiled
//! with AVX-512 (or AVX2) enabled, LLVM turns each into one (or two) vector
//! instructions; the CPU backend picks such a function at run time. No operation is
//! fused, so every instruction set gives the same bits.

use super::Real;
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// Number of drones advanced together by the CPU backend's inner loops.
pub const LANES: usize = 16;

/// Sixteen `f32` lanes, one drone each.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C, align(64))]
pub struct Lanes(pub [f32; LANES]);

/// Which element of a per-drone slice each lane reads: `start + lane` for a slice of one
/// value per drone (clamped to the last drone in a short tail group), `0` for a shared
/// value. Computed once per group, so gathers need no division.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct LaneIndex {
    /// The element each lane reads.
    pub index: [usize; LANES],
    /// True when the slice holds one shared value (every lane reads element 0).
    pub shared: bool,
}

impl LaneIndex {
    /// Indices of drones `start .. start + LANES` into a slice of length `len` (1 or N).
    #[inline(always)]
    pub fn new(start: usize, len: usize) -> Self {
        let last = len.saturating_sub(1);
        LaneIndex { index: std::array::from_fn(|l| if len <= 1 { 0 } else { (start + l).min(last) }), shared: len <= 1 }
    }

    /// Builds lanes from `read(element)` for each lane's element (a broadcast when the
    /// value is shared).
    #[inline(always)]
    pub fn gather<T>(&self, src: &[T], read: impl Fn(&T) -> f32) -> Lanes {
        if self.shared {
            Lanes([read(&src[0]); LANES])
        } else {
            Lanes(self.index.map(|i| read(&src[i])))
        }
    }
}

/// Sixteen booleans, the result of comparing two [`Lanes`].
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Mask16(pub [bool; LANES]);

impl Lanes {
    /// Builds lanes from a function of the lane index.
    #[inline(always)]
    pub fn from_fn(f: impl FnMut(usize) -> f32) -> Self {
        Lanes(std::array::from_fn(f))
    }

    /// Loads `LANES` values from `src`; missing values (a short tail) repeat the last one.
    #[inline(always)]
    pub fn load(src: &[f32]) -> Self {
        if src.len() >= LANES {
            let mut out = [0.0; LANES];
            out.copy_from_slice(&src[..LANES]);
            Lanes(out)
        } else {
            let last = src.last().copied().unwrap_or(0.0);
            Lanes::from_fn(|i| src.get(i).copied().unwrap_or(last))
        }
    }

    /// Stores the first `dst.len().min(LANES)` lanes into `dst`.
    #[inline(always)]
    pub fn store(self, dst: &mut [f32]) {
        let n = dst.len().min(LANES);
        dst[..n].copy_from_slice(&self.0[..n]);
    }
}

macro_rules! lanewise_binop {
    ($tr:ident, $f:ident, $atr:ident, $af:ident, $op:tt) => {
        impl $tr for Lanes {
            type Output = Lanes;
            #[inline(always)]
            fn $f(self, o: Lanes) -> Lanes {
                let mut out = [0.0f32; LANES];
                for i in 0..LANES {
                    out[i] = self.0[i] $op o.0[i];
                }
                Lanes(out)
            }
        }
        impl $atr for Lanes {
            #[inline(always)]
            fn $af(&mut self, o: Lanes) {
                *self = *self $op o;
            }
        }
    };
}

lanewise_binop!(Add, add, AddAssign, add_assign, +);
lanewise_binop!(Sub, sub, SubAssign, sub_assign, -);
lanewise_binop!(Mul, mul, MulAssign, mul_assign, *);

impl Div for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn div(self, o: Lanes) -> Lanes {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = self.0[i] / o.0[i];
        }
        Lanes(out)
    }
}

impl Neg for Lanes {
    type Output = Lanes;
    #[inline(always)]
    fn neg(self) -> Lanes {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = -self.0[i];
        }
        Lanes(out)
    }
}

// The element-wise loops below are written out (no closures): closures are not always
// inlined, and an out-of-line call would run without the dispatched target features.

macro_rules! mask_binop {
    ($tr:ident, $f:ident, $op:tt) => {
        impl $tr for Mask16 {
            type Output = Mask16;
            #[inline(always)]
            fn $f(self, o: Mask16) -> Mask16 {
                let mut out = [false; LANES];
                for i in 0..LANES {
                    out[i] = self.0[i] $op o.0[i];
                }
                Mask16(out)
            }
        }
    };
}

mask_binop!(BitAnd, bitand, &);
mask_binop!(BitOr, bitor, |);

impl Not for Mask16 {
    type Output = Mask16;
    #[inline(always)]
    fn not(self) -> Mask16 {
        let mut out = [false; LANES];
        for i in 0..LANES {
            out[i] = !self.0[i];
        }
        Mask16(out)
    }
}

impl Real for Lanes {
    type Mask = Mask16;

    #[inline(always)]
    fn splat(x: f64) -> Self {
        Lanes([x as f32; LANES])
    }
    #[inline(always)]
    fn sqrt(self) -> Self {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = self.0[i].sqrt();
        }
        Lanes(out)
    }
    #[inline(always)]
    fn abs(self) -> Self {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = self.0[i].abs();
        }
        Lanes(out)
    }
    #[inline(always)]
    fn min(self, o: Self) -> Self {
        // A compare-and-select (not `f32::min`) lowers to one vminps; NaN in `self`
        // yields `o`, like `f32::min`.
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = if self.0[i] < o.0[i] { self.0[i] } else { o.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn max(self, o: Self) -> Self {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = if self.0[i] > o.0[i] { self.0[i] } else { o.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn lt(self, o: Self) -> Mask16 {
        let mut out = [false; LANES];
        for i in 0..LANES {
            out[i] = self.0[i] < o.0[i];
        }
        Mask16(out)
    }
    #[inline(always)]
    fn gt(self, o: Self) -> Mask16 {
        let mut out = [false; LANES];
        for i in 0..LANES {
            out[i] = self.0[i] > o.0[i];
        }
        Mask16(out)
    }
    #[inline(always)]
    fn is_finite(self) -> Mask16 {
        // |x| < inf is false for NaN and for ±inf.
        let mut out = [false; LANES];
        for i in 0..LANES {
            out[i] = self.0[i].abs() < f32::INFINITY;
        }
        Mask16(out)
    }
    #[inline(always)]
    fn select(mask: Mask16, a: Self, b: Self) -> Self {
        let mut out = [0.0f32; LANES];
        for i in 0..LANES {
            out[i] = if mask.0[i] { a.0[i] } else { b.0[i] };
        }
        Lanes(out)
    }
    #[inline(always)]
    fn mask_splat(value: bool) -> Mask16 {
        Mask16([value; LANES])
    }
    #[inline(always)]
    fn sin_cos(self) -> (Self, Self) {
        let (mut s, mut c) = ([0.0f32; LANES], [0.0f32; LANES]);
        for i in 0..LANES {
            (s[i], c[i]) = self.0[i].sin_cos();
        }
        (Lanes(s), Lanes(c))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lanes_match_scalar_ops() {
        let a = Lanes::from_fn(|i| i as f32 - 7.5);
        let b = Lanes::from_fn(|i| 0.25 * i as f32 + 1.0);
        let sum = a + b;
        let quo = a / b;
        let mn = a.min(b);
        for i in 0..LANES {
            assert_eq!(sum.0[i], a.0[i] + b.0[i]);
            assert_eq!(quo.0[i], a.0[i] / b.0[i]);
            assert_eq!(mn.0[i], a.0[i].min(b.0[i]));
        }
        let nan = Lanes::from_fn(|i| if i == 3 { f32::NAN } else { 1.0 });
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
        let l = Lanes::load(&[1.0, 2.0, 3.0]);
        assert_eq!(l.0[2], 3.0);
        assert_eq!(l.0[15], 3.0);
        let mut dst = [0.0; 3];
        l.store(&mut dst);
        assert_eq!(dst, [1.0, 2.0, 3.0]);
    }
}
