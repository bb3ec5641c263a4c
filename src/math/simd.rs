//! Register types of the CPU backend's step: `W` lanes of `f32` held in the vector
//! registers of one instruction set, every [`Real`] operation one instruction per
//! register.
//!
//! [`Lanes`] spells every operation as a loop over `[f32; W]` and leaves it to LLVM to
//! vectorize: for a step of a few thousand operations that is `W` times more code for
//! the optimizer to digest (most of the build), and the registers it ends up in are the
//! SLP vectorizer's choice (it split an 8-lane AVX2 step into 128-bit halves and scalar
//! moves). These types name the vector operation instead:
//!
//! | type | lanes | registers | instruction set | `mul_add` |
//! |---|---:|---|---|---|
//! | [`F32x16x2`] | 32 | two `zmm` | AVX-512 F + DQ | fused |
//! | [`F32x16`] | 16 | one `zmm` | AVX-512 F + DQ | fused |
//! | [`F32x8x2`] | 16 | two `ymm` | AVX + FMA | fused |
//! | [`F32x8`] | 8 | one `ymm` | AVX + FMA | fused |
//! | [`F32x4Fma`] | 4 | one `xmm` | SSE, VEX-encoded + FMA | fused |
//! | [`F32x4`] | 4 | one `xmm` | SSE2 (the x86-64 baseline) | two roundings |
//!
//! Every other operation is the IEEE operation of the loop it replaces, so the bits are
//! those of [`Lanes`] and of the scalar `f32` step: `min`/`max` are `minps`/`maxps`
//! (`if a < b { a } else { b }`: the second operand where either is NaN, as
//! [`Lanes::min`](Real::min) is written), comparisons are ordered and quiet, negation
//! and absolute value only touch the sign bit. [`Real::mul_add`] is one fused
//! multiply-add (one rounding) on the types of processors with FMA, and a product and a
//! sum on [`F32x4`], as on [`Lanes`] and `f32`: every FMA type computes the same bits as
//! every other, and the unfused ones the same as each other.
//!
//! A value of these types may only exist on a processor with its instruction set: the
//! types are crate-private, and the CPU backend makes them only by [`recast`]ing its
//! [`Lanes`] inside the chunk loop it dispatched to that instruction set after run-time
//! detection. Each type has the size and alignment of `Lanes<W>` (aligned to 64 bytes), so a
//! `#[repr(C)]` struct generic over its scalar has one layout for both.

use super::{LaneReal, Lanes, Real};
use std::ops::{Add, AddAssign, BitAnd, BitOr, Div, Mul, MulAssign, Neg, Not, Sub, SubAssign};

/// The operations of one instruction set on its raw register (`V`) and mask (`M`)
/// types, under one set of names. Each is safe to run only on a processor with that
/// instruction set: only the register types below call them, and their values exist only
/// there (see the module docs).
#[allow(unused_unsafe)] // SSE2 intrinsics are safe to call on x86-64, AVX ones are not
mod isa {
    macro_rules! op {
        ($name:ident($($a:ident: $t:ty),*) -> $r:ty = $body:expr) => {
            #[inline(always)]
            pub(crate) fn $name($($a: $t),*) -> $r {
                // SAFETY: see the module docs of `isa`.
                unsafe { $body }
            }
        };
    }

    /// AVX-512 F + DQ: 16 lanes, masks in `k` registers.
    pub(crate) mod avx512 {
        use std::arch::x86_64::*;
        pub(crate) type V = __m512;
        pub(crate) type M = __mmask16;
        op!(add(a: V, b: V) -> V = _mm512_add_ps(a, b));
        op!(sub(a: V, b: V) -> V = _mm512_sub_ps(a, b));
        op!(mul(a: V, b: V) -> V = _mm512_mul_ps(a, b));
        op!(mul_add(a: V, b: V, c: V) -> V = _mm512_fmadd_ps(a, b, c));
        op!(div(a: V, b: V) -> V = _mm512_div_ps(a, b));
        op!(min(a: V, b: V) -> V = _mm512_min_ps(a, b));
        op!(max(a: V, b: V) -> V = _mm512_max_ps(a, b));
        op!(sqrt(a: V) -> V = _mm512_sqrt_ps(a));
        op!(abs(a: V) -> V = _mm512_abs_ps(a));
        op!(neg(a: V) -> V = _mm512_xor_ps(a, _mm512_set1_ps(-0.0)));
        op!(splat(x: f32) -> V = _mm512_set1_ps(x));
        op!(lt(a: V, b: V) -> M = _mm512_cmp_ps_mask::<_CMP_LT_OQ>(a, b));
        op!(gt(a: V, b: V) -> M = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(a, b));
        op!(select(m: M, a: V, b: V) -> V = _mm512_mask_blend_ps(m, b, a));
        op!(and(m: M, n: M) -> M = m & n);
        op!(or(m: M, n: M) -> M = m | n);
        op!(not(m: M) -> M = !m);
        op!(mask_splat(v: bool) -> M = if v { !0 } else { 0 });
        op!(any(m: M) -> bool = m != 0);
    }

    /// AVX with FMA: 8 lanes, masks as all-ones lanes.
    pub(crate) mod avx {
        use std::arch::x86_64::*;
        pub(crate) type V = __m256;
        pub(crate) type M = __m256;
        op!(add(a: V, b: V) -> V = _mm256_add_ps(a, b));
        op!(sub(a: V, b: V) -> V = _mm256_sub_ps(a, b));
        op!(mul(a: V, b: V) -> V = _mm256_mul_ps(a, b));
        op!(mul_add(a: V, b: V, c: V) -> V = _mm256_fmadd_ps(a, b, c));
        op!(div(a: V, b: V) -> V = _mm256_div_ps(a, b));
        op!(min(a: V, b: V) -> V = _mm256_min_ps(a, b));
        op!(max(a: V, b: V) -> V = _mm256_max_ps(a, b));
        op!(sqrt(a: V) -> V = _mm256_sqrt_ps(a));
        op!(abs(a: V) -> V = _mm256_andnot_ps(_mm256_set1_ps(-0.0), a));
        op!(neg(a: V) -> V = _mm256_xor_ps(a, _mm256_set1_ps(-0.0)));
        op!(splat(x: f32) -> V = _mm256_set1_ps(x));
        op!(lt(a: V, b: V) -> M = _mm256_cmp_ps::<_CMP_LT_OQ>(a, b));
        op!(gt(a: V, b: V) -> M = _mm256_cmp_ps::<_CMP_GT_OQ>(a, b));
        op!(select(m: M, a: V, b: V) -> V = _mm256_blendv_ps(b, a, m));
        op!(and(m: M, n: M) -> M = _mm256_and_ps(m, n));
        op!(or(m: M, n: M) -> M = _mm256_or_ps(m, n));
        op!(not(m: M) -> M = _mm256_xor_ps(m, mask_splat(true)));
        op!(mask_splat(v: bool) -> M = _mm256_castsi256_ps(_mm256_set1_epi32(-(v as i32))));
        op!(any(m: M) -> bool = _mm256_movemask_ps(m) != 0);
    }

    /// SSE2: 4 lanes, masks as all-ones lanes.
    pub(crate) mod sse {
        use std::arch::x86_64::*;
        pub(crate) type V = __m128;
        pub(crate) type M = __m128;
        op!(add(a: V, b: V) -> V = _mm_add_ps(a, b));
        op!(sub(a: V, b: V) -> V = _mm_sub_ps(a, b));
        op!(mul(a: V, b: V) -> V = _mm_mul_ps(a, b));
        op!(mul_add(a: V, b: V, c: V) -> V = _mm_add_ps(_mm_mul_ps(a, b), c));
        op!(div(a: V, b: V) -> V = _mm_div_ps(a, b));
        op!(min(a: V, b: V) -> V = _mm_min_ps(a, b));
        op!(max(a: V, b: V) -> V = _mm_max_ps(a, b));
        op!(sqrt(a: V) -> V = _mm_sqrt_ps(a));
        op!(abs(a: V) -> V = _mm_andnot_ps(_mm_set1_ps(-0.0), a));
        op!(neg(a: V) -> V = _mm_xor_ps(a, _mm_set1_ps(-0.0)));
        op!(splat(x: f32) -> V = _mm_set1_ps(x));
        op!(lt(a: V, b: V) -> M = _mm_cmplt_ps(a, b));
        op!(gt(a: V, b: V) -> M = _mm_cmpgt_ps(a, b));
        op!(select(m: M, a: V, b: V) -> V = _mm_or_ps(_mm_and_ps(m, a), _mm_andnot_ps(m, b)));
        op!(and(m: M, n: M) -> M = _mm_and_ps(m, n));
        op!(or(m: M, n: M) -> M = _mm_or_ps(m, n));
        op!(not(m: M) -> M = _mm_xor_ps(m, mask_splat(true)));
        op!(mask_splat(v: bool) -> M = _mm_castsi128_ps(_mm_set1_epi32(-(v as i32))));
        op!(any(m: M) -> bool = _mm_movemask_ps(m) != 0);
    }

    /// SSE registers with FMA (VEX-encoded, on processors with AVX2 and FMA): the `sse`
    /// operations, but `mul_add` fused.
    pub(crate) mod sse_fma {
        pub(crate) use super::sse::*;
        use std::arch::x86_64::*;
        op!(mul_add(a: V, b: V, c: V) -> V = _mm_fmadd_ps(a, b, c));
    }
}

/// Declares a register type of `$parts` registers of instruction set `$isa` (`$w` lanes
/// in all) and its mask, with [`Real`] on them.
macro_rules! register_type {
    ($(#[$doc:meta])* $t:ident, $(#[$mdoc:meta])* $mask:ident, $isa:ident, lanes = $w:literal, parts = $parts:tt) => {
        $(#[$doc])*
        #[derive(Clone, Copy, Debug)]
        #[repr(C, align(64))]
        pub(crate) struct $t([isa::$isa::V; $parts]);

        $(#[$mdoc])*
        #[derive(Clone, Copy, Debug)]
        pub(crate) struct $mask([isa::$isa::M; $parts]);

        // SAFETY: `[V; parts]` holds the `$w` lanes in order (the `transmute`s below check
        // the size), and `repr(C, align(64))` gives `Lanes<$w>`'s size and alignment.
        unsafe impl LaneReal<$w> for $t {}

        impl $t {
            /// The lanes as an array.
            #[inline(always)]
            pub(crate) fn to_array(self) -> [f32; $w] {
                // SAFETY: `parts` registers of `$w / parts` `f32` each, no padding.
                unsafe { std::mem::transmute::<[isa::$isa::V; $parts], [f32; $w]>(self.0) }
            }
            /// The type from an array of lanes.
            #[inline(always)]
            pub(crate) fn from_array(a: [f32; $w]) -> Self {
                // SAFETY: as in `to_array`.
                $t(unsafe { std::mem::transmute::<[f32; $w], [isa::$isa::V; $parts]>(a) })
            }
        }

        register_type!(@binop $t, $isa, $parts, Add, add, AddAssign, add_assign);
        register_type!(@binop $t, $isa, $parts, Sub, sub, SubAssign, sub_assign);
        register_type!(@binop $t, $isa, $parts, Mul, mul, MulAssign, mul_assign);

        impl Div for $t {
            type Output = $t;
            #[inline(always)]
            fn div(self, o: $t) -> $t {
                register_type!(@parts $t, $isa, $parts, div(self, o))
            }
        }

        impl Neg for $t {
            type Output = $t;
            #[inline(always)]
            fn neg(self) -> $t {
                register_type!(@parts $t, $isa, $parts, neg(self))
            }
        }

        impl BitAnd for $mask {
            type Output = $mask;
            #[inline(always)]
            fn bitand(self, o: $mask) -> $mask {
                register_type!(@parts $mask, $isa, $parts, and(self, o))
            }
        }

        impl BitOr for $mask {
            type Output = $mask;
            #[inline(always)]
            fn bitor(self, o: $mask) -> $mask {
                register_type!(@parts $mask, $isa, $parts, or(self, o))
            }
        }

        impl Not for $mask {
            type Output = $mask;
            #[inline(always)]
            fn not(self) -> $mask {
                register_type!(@parts $mask, $isa, $parts, not(self))
            }
        }

        impl Real for $t {
            type Mask = $mask;

            #[inline(always)]
            fn splat(x: f64) -> Self {
                $t([isa::$isa::splat(x as f32); $parts])
            }
            #[inline(always)]
            fn sqrt(self) -> Self {
                register_type!(@parts $t, $isa, $parts, sqrt(self))
            }
            #[inline(always)]
            fn abs(self) -> Self {
                register_type!(@parts $t, $isa, $parts, abs(self))
            }
            #[inline(always)]
            fn min(self, o: Self) -> Self {
                register_type!(@parts $t, $isa, $parts, min(self, o))
            }
            #[inline(always)]
            fn max(self, o: Self) -> Self {
                register_type!(@parts $t, $isa, $parts, max(self, o))
            }
            #[inline(always)]
            fn lt(self, o: Self) -> $mask {
                register_type!(@parts $mask, $isa, $parts, lt(self, o))
            }
            #[inline(always)]
            fn gt(self, o: Self) -> $mask {
                register_type!(@parts $mask, $isa, $parts, gt(self, o))
            }
            #[inline(always)]
            fn is_finite(self) -> $mask {
                // |x| < ∞ is false for NaN and for ±∞.
                self.abs().lt(Self::splat(f64::INFINITY))
            }
            #[inline(always)]
            fn select(mask: $mask, a: Self, b: Self) -> Self {
                register_type!(@parts $t, $isa, $parts, select(mask, a, b))
            }
            #[inline(always)]
            fn mask_splat(value: bool) -> $mask {
                $mask([isa::$isa::mask_splat(value); $parts])
            }
            #[inline(always)]
            fn any(mask: $mask) -> bool {
                let mut any = false;
                for m in mask.0 {
                    any |= isa::$isa::any(m);
                }
                any
            }
            #[inline(always)]
            fn mul_add(self, a: Self, b: Self) -> Self {
                register_type!(@parts $t, $isa, $parts, mul_add(self, a, b))
            }
            #[inline(always)]
            fn sin_cos(self) -> (Self, Self) {
                let (s, c) = Lanes(self.to_array()).sin_cos();
                ($t::from_array(s.0), $t::from_array(c.0))
            }
        }
    };
    (@binop $t:ident, $isa:ident, $parts:tt, $tr:ident, $f:ident, $atr:ident, $af:ident) => {
        impl $tr for $t {
            type Output = $t;
            #[inline(always)]
            fn $f(self, o: $t) -> $t {
                register_type!(@parts $t, $isa, $parts, $f(self, o))
            }
        }
        impl $atr for $t {
            #[inline(always)]
            fn $af(&mut self, o: $t) {
                *self = $tr::$f(*self, o);
            }
        }
    };
    // `$out` of the instruction set's `$op` applied to each register of the arguments
    // (written out: no closure that might stay out of line).
    (@parts $out:ident, $isa:ident, 1, $op:ident($($arg:ident),*)) => {
        $out([isa::$isa::$op($($arg.0[0]),*)])
    };
    (@parts $out:ident, $isa:ident, 2, $op:ident($($arg:ident),*)) => {
        $out([isa::$isa::$op($($arg.0[0]),*), isa::$isa::$op($($arg.0[1]),*)])
    };
}

register_type!(
    /// 16 lanes in one AVX-512 register.
    F32x16,
    /// The mask of [`F32x16`]: one `k` register.
    M16,
    avx512,
    lanes = 16,
    parts = 1
);
register_type!(
    /// 32 lanes in two AVX-512 registers.
    F32x16x2,
    /// The mask of [`F32x16x2`]: two `k` registers.
    M16x2,
    avx512,
    lanes = 32,
    parts = 2
);
register_type!(
    /// 16 lanes in two AVX registers.
    F32x8x2,
    /// The mask of [`F32x8x2`]: two all-ones-lane registers.
    M8x2,
    avx,
    lanes = 16,
    parts = 2
);
register_type!(
    /// 8 lanes in one AVX register.
    F32x8,
    /// The mask of [`F32x8`].
    M8,
    avx,
    lanes = 8,
    parts = 1
);
register_type!(
    /// 4 lanes in one SSE register.
    F32x4,
    /// The mask of [`F32x4`].
    M4,
    sse,
    lanes = 4,
    parts = 1
);
register_type!(
    /// 4 lanes in one SSE register, `mul_add` fused (AVX2 + FMA processors).
    F32x4Fma,
    /// The mask of [`F32x4Fma`].
    M4Fma,
    sse_fma,
    lanes = 4,
    parts = 1
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::recast;

    /// Special values (signed zeros, infinities, NaN, subnormal, extremes) and a spread of
    /// pseudo-random bit patterns, `n` of them.
    fn values(n: usize, seed: u32) -> Vec<f32> {
        let special = [0.0, -0.0, 1.0, -1.5, f32::INFINITY, f32::NEG_INFINITY, f32::NAN, 1e-40, f32::MAX, -3.25];
        let mut x = seed.wrapping_mul(2_654_435_761).wrapping_add(1);
        (0..n)
            .map(|i| {
                x ^= x << 13;
                x ^= x >> 17;
                x ^= x << 5;
                match i % 3 {
                    0 => special[(x as usize) % special.len()],
                    1 => f32::from_bits(x),
                    _ => (x % 2001) as f32 / 100.0 - 10.0,
                }
            })
            .collect()
    }

    /// Equal bits, or both NaN.
    fn same(a: f32, b: f32) -> bool {
        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan())
    }

    /// Every `Real` operation of a register type against the same on `Lanes`, lane by
    /// lane, on many inputs; `mul_add` against `f32::mul_add` (one rounding) where the
    /// type is `fused`, against a product and a sum where not.
    macro_rules! check_against_lanes {
        ($t:ident, $w:literal, fused = $fused:literal) => {{
            for round in 0..200u32 {
                let [a, b, c] = [0, 1, 2].map(|k| {
                    let v = values($w, round * 3 + k);
                    let mut arr = [0.0f32; $w];
                    arr.copy_from_slice(&v);
                    arr
                });
                let (la, lb, lc) = (Lanes(a), Lanes(b), Lanes(c));
                let (ra, rb, rc) = ($t::from_array(a), $t::from_array(b), $t::from_array(c));
                let pairs: Vec<(&str, Lanes<$w>, $t)> = vec![
                    ("add", la + lb, ra + rb),
                    ("sub", la - lb, ra - rb),
                    ("mul", la * lb, ra * rb),
                    ("div", la / lb, ra / rb),
                    ("neg", -la, -ra),
                    ("sqrt", la.sqrt(), ra.sqrt()),
                    ("abs", la.abs(), ra.abs()),
                    ("min", la.min(lb), ra.min(rb)),
                    ("max", la.max(lb), ra.max(rb)),
                    ("clamp", la.clamp(lb, lc), ra.clamp(rb, rc)),
                    ("splat", Lanes::splat(a[0] as f64), $t::splat(a[0] as f64)),
                    ("select lt", Real::select(la.lt(lb), lb, lc), Real::select(ra.lt(rb), rb, rc)),
                    ("select gt", Real::select(la.gt(lb), la, lc), Real::select(ra.gt(rb), ra, rc)),
                    ("select finite", Real::select(la.is_finite(), la, lb), Real::select(ra.is_finite(), ra, rb)),
                    (
                        "select and/or/not",
                        Real::select((la.lt(lb) & !lb.gt(lc)) | la.is_finite(), lb, lc),
                        Real::select((ra.lt(rb) & !rb.gt(rc)) | ra.is_finite(), rb, rc),
                    ),
                    (
                        "select mask_splat",
                        Real::select(<Lanes<$w> as Real>::mask_splat(round % 2 == 0), la, lb),
                        Real::select(<$t as Real>::mask_splat(round % 2 == 0), ra, rb),
                    ),
                    ("sin", la.sin_cos().0, ra.sin_cos().0),
                    ("cos", la.sin_cos().1, ra.sin_cos().1),
                    (
                        "assign ops",
                        {
                            let mut x = la;
                            x += lb;
                            x *= lc;
                            x -= la;
                            x
                        },
                        {
                            let mut x = ra;
                            x += rb;
                            x *= rc;
                            x -= ra;
                            x
                        },
                    ),
                ];
                let fma = ra.mul_add(rb, rc).to_array();
                for l in 0..$w {
                    let want = if $fused { a[l].mul_add(b[l], c[l]) } else { a[l] * b[l] + c[l] };
                    assert!(
                        same(want, fma[l]),
                        "{} mul_add lane {l}: {} vs {want} for {}, {}, {}",
                        stringify!($t),
                        fma[l],
                        a[l],
                        b[l],
                        c[l]
                    );
                }
                for (want, got) in [(la.lt(lb), ra.lt(rb)), (la.is_finite(), ra.is_finite())] {
                    assert_eq!(<Lanes<$w> as Real>::any(want), <$t as Real>::any(got), "{} any", stringify!($t));
                }
                for (op, want, got) in pairs {
                    let got = got.to_array();
                    for l in 0..$w {
                        assert!(
                            same(want.0[l], got[l]),
                            "{} {op} lane {l}: {} vs {} for {} and {}",
                            stringify!($t),
                            want.0[l],
                            got[l],
                            a[l],
                            b[l]
                        );
                    }
                }
            }
            // `any` sees every lane of every register, and nothing where no lane is set.
            assert!(!<$t as Real>::any($t::zero().gt($t::zero())), "{} any of none", stringify!($t));
            for l in 0..$w {
                let mut one = [0.0f32; $w];
                one[l] = 1.0;
                assert!(<$t as Real>::any($t::from_array(one).gt($t::zero())), "{} any of lane {l}", stringify!($t));
            }
        }};
    }

    #[test]
    fn sse_registers_compute_the_bits_of_lanes() {
        check_against_lanes!(F32x4, 4, fused = false);
    }

    #[test]
    fn sse_registers_with_fma_compute_the_bits_of_lanes_and_fuse() {
        if !is_x86_feature_detected!("fma") {
            eprintln!("skipped: this processor has no FMA");
            return;
        }
        check_against_lanes!(F32x4Fma, 4, fused = true);
    }

    #[test]
    fn avx_registers_compute_the_bits_of_lanes() {
        if !(is_x86_feature_detected!("avx") && is_x86_feature_detected!("fma")) {
            eprintln!("skipped: this processor has no AVX and FMA");
            return;
        }
        check_against_lanes!(F32x8, 8, fused = true);
        check_against_lanes!(F32x8x2, 16, fused = true);
    }

    #[test]
    fn avx512_registers_compute_the_bits_of_lanes() {
        if !(is_x86_feature_detected!("avx512f") && is_x86_feature_detected!("avx512dq")) {
            eprintln!("skipped: this processor has no AVX-512");
            return;
        }
        check_against_lanes!(F32x16, 16, fused = true);
        check_against_lanes!(F32x16x2, 32, fused = true);
    }

    #[test]
    fn register_types_have_the_layout_of_lanes() {
        assert_eq!((size_of::<F32x4>(), align_of::<F32x4>()), (size_of::<Lanes<4>>(), align_of::<Lanes<4>>()));
        assert_eq!((size_of::<F32x4Fma>(), align_of::<F32x4Fma>()), (size_of::<Lanes<4>>(), align_of::<Lanes<4>>()));
        assert_eq!((size_of::<F32x8>(), align_of::<F32x8>()), (size_of::<Lanes<8>>(), align_of::<Lanes<8>>()));
        assert_eq!((size_of::<F32x8x2>(), align_of::<F32x8x2>()), (size_of::<Lanes<16>>(), align_of::<Lanes<16>>()));
        assert_eq!((size_of::<F32x16>(), align_of::<F32x16>()), (size_of::<Lanes<16>>(), align_of::<Lanes<16>>()));
        assert_eq!((size_of::<F32x16x2>(), align_of::<F32x16x2>()), (size_of::<Lanes<32>>(), align_of::<Lanes<32>>()));
        let lanes = Lanes::<16>::from_fn(|i| i as f32 * 1.5 - 4.0);
        // SAFETY: the same layout (asserted above); AVX only checked for when used.
        let r: &F32x8x2 = unsafe { recast(&lanes) };
        assert_eq!(r.to_array(), lanes.0);
    }
}
