//! Scalar-generic math: the [`Real`] trait, 3-vectors and quaternions.
//!
//! Every physics and control function in this crate is written once, generic over
//! [`Real`]. The same source then runs
//! - on `f32` (one drone: the readable twin of the WGSL shader functions),
//! - on `f64` (reference computations on the host, e.g. mixer inversion),
//! - on [`Lanes`] (a lane group of drones at a time: what the CPU backend vectorizes).
//!
//! Branches are written as [`Real::select`] on masks so that one code path serves all
//! lanes of a SIMD vector.

mod fields;
mod lanes;
mod quat;
#[cfg(target_arch = "x86_64")]
pub(crate) mod simd;
mod vec3;

pub(crate) use fields::constant_struct;
pub use fields::LaneField;
pub(crate) use lanes::{recast, recast_mut};
pub use lanes::{LaneIndex, LaneMask, LaneReal, Lanes, Mask16, LANES};
pub use quat::Quat;
pub use vec3::Vec3;

use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// `[f(0), f(1), …, f(K − 1)]` (`fill` is only the initial value of the slots), as a
/// plain loop that always inlines into its caller. What the step builds arrays with:
/// `std::array::from_fn` and `array::map` go through an internal function that LLVM may
/// leave out of line, and an out-of-line generic function is compiled for the baseline
/// instruction set, not for the AVX2 or AVX-512 step loop that calls it (measured: the
/// gust and impulse draws of an AVX2 step ran in SSE2 code, `pmulld` emulated by
/// `pmuludq` and shuffles, in a call per draw). `f` itself is a closure, which cannot be
/// forced inline: keep it small, and put a large body in an `#[inline(always)]` function.
#[inline(always)]
pub(crate) fn array_fn<T: Copy, const K: usize>(fill: T, mut f: impl FnMut(usize) -> T) -> [T; K] {
    let mut out = [fill; K];
    for (k, slot) in out.iter_mut().enumerate() {
        *slot = f(k);
    }
    out
}

/// A real number type, or a fixed-width vector of them, that the physics is generic over.
///
/// All operations are element-wise. Implementations must not contract `a * b + c` into a
/// fused multiply-add behind the caller's back: the only fused operation is
/// [`Real::mul_add`], and it is fused exactly on the register types of processors with
/// FMA (the CPU backend's AVX2 and AVX-512 levels), so that results are bit-identical
/// among those levels, and among the unfused ones (`f32`, `f64`, [`Lanes`], the baseline
/// level).
pub trait Real:
    Copy
    + Add<Output = Self>
    + Sub<Output = Self>
    + Mul<Output = Self>
    + Div<Output = Self>
    + Neg<Output = Self>
    + AddAssign
    + SubAssign
    + MulAssign
{
    /// The result of a comparison: one boolean per element.
    type Mask: Copy + BitAnd<Output = Self::Mask> + BitOr<Output = Self::Mask> + Not<Output = Self::Mask>;

    /// All elements equal to `x` (rounded to this type's precision).
    fn splat(x: f64) -> Self;
    /// Element-wise square root (IEEE correctly rounded).
    fn sqrt(self) -> Self;
    /// Element-wise absolute value.
    fn abs(self) -> Self;
    /// Element-wise minimum; where `self` is NaN, `other` is returned.
    fn min(self, other: Self) -> Self;
    /// Element-wise maximum; where `self` is NaN, `other` is returned.
    fn max(self, other: Self) -> Self;
    /// Element-wise `self < other`.
    fn lt(self, other: Self) -> Self::Mask;
    /// Element-wise `self > other`.
    fn gt(self, other: Self) -> Self::Mask;
    /// Element-wise: finite (neither NaN nor infinite).
    fn is_finite(self) -> Self::Mask;
    /// Element-wise `if mask { a } else { b }`.
    fn select(mask: Self::Mask, a: Self, b: Self) -> Self;
    /// A mask with every element set to `value`.
    fn mask_splat(value: bool) -> Self::Mask;
    /// True if any element of `mask` is set (a reduction: the one branch the step takes
    /// on values, to skip terms that are zero in every element).
    fn any(mask: Self::Mask) -> bool;
    /// Element-wise `self · a + b`: one fused multiply-add (a single rounding) on the
    /// register types of processors with FMA, a product and a sum (two roundings) on
    /// `f32`, `f64`, [`Lanes`] and the baseline level. The step's dot products,
    /// rotations, integrator updates and control laws are written with it.
    #[inline(always)]
    fn mul_add(self, a: Self, b: Self) -> Self {
        self * a + b
    }
    /// Element-wise `(sin x, cos x)` (the platform's `f32`/`f64` functions; not used in
    /// the hot path except for a trajectory's yaw).
    fn sin_cos(self) -> (Self, Self);

    /// `0`.
    #[inline(always)]
    fn zero() -> Self {
        Self::splat(0.0)
    }
    /// `1`.
    #[inline(always)]
    fn one() -> Self {
        Self::splat(1.0)
    }
    /// Clamps every element into `[lo, hi]` (NaN maps to `lo`).
    #[inline(always)]
    fn clamp(self, lo: Self, hi: Self) -> Self {
        self.max(lo).min(hi)
    }
}

/// Expands `$body` once for each index `$i` in `0..N`, written out (N = 1, 3 or 4).
///
/// Hot code loops over rotors or vector components with this instead of `for`: a `for`
/// around [`Lanes`] arithmetic lets LLVM vectorize the wrong loop (across rotors, with
/// gathers) instead of across the drones of a lane group.
#[macro_export]
#[doc(hidden)]
macro_rules! unroll {
    (1, |$i:ident| $body:expr) => {{
        {
            let $i = 0usize;
            $body;
        }
    }};
    (3, |$i:ident| $body:expr) => {{
        {
            let $i = 0usize;
            $body;
        }
        {
            let $i = 1usize;
            $body;
        }
        {
            let $i = 2usize;
            $body;
        }
    }};
    (4, |$i:ident| $body:expr) => {{
        {
            let $i = 0usize;
            $body;
        }
        {
            let $i = 1usize;
            $body;
        }
        {
            let $i = 2usize;
            $body;
        }
        {
            let $i = 3usize;
            $body;
        }
    }};
}

macro_rules! impl_real_for_float {
    ($t:ty) => {
        impl Real for $t {
            type Mask = bool;
            #[inline(always)]
            fn splat(x: f64) -> Self {
                x as $t
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                <$t>::sqrt(self)
            }
            #[inline(always)]
            fn abs(self) -> Self {
                <$t>::abs(self)
            }
            #[inline(always)]
            fn min(self, other: Self) -> Self {
                <$t>::min(self, other)
            }
            #[inline(always)]
            fn max(self, other: Self) -> Self {
                <$t>::max(self, other)
            }
            #[inline(always)]
            fn lt(self, other: Self) -> bool {
                self < other
            }
            #[inline(always)]
            fn gt(self, other: Self) -> bool {
                self > other
            }
            #[inline(always)]
            fn is_finite(self) -> bool {
                <$t>::is_finite(self)
            }
            #[inline(always)]
            fn select(mask: bool, a: Self, b: Self) -> Self {
                if mask {
                    a
                } else {
                    b
                }
            }
            #[inline(always)]
            fn mask_splat(value: bool) -> bool {
                value
            }
            #[inline(always)]
            fn any(mask: bool) -> bool {
                mask
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                <$t>::sin_cos(self)
            }
        }
    };
}

impl_real_for_float!(f32);
impl_real_for_float!(f64);
