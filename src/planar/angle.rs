//! Branch-free angle functions over any [`Real`]: wrapping, sine and cosine, `atan2`.
//!
//! [`Real`] has no trigonometry (the quadrotor needs none: its attitude is a quaternion),
//! but the planar drone's state is an angle. These functions use only `Real` arithmetic,
//! comparisons and `select`, so one source runs on `f32`, `f64` and [`Lanes`]
//! (bit-identical between `f32` and `Lanes`, no FMA) and reads like its WGSL twin.
//! The polynomials are truncated Taylor series on small reduced ranges, with enough terms
//! for `f64` (error below 1 ulp of the result's scale, tested); on `f32` the extra terms
//! cost a few multiplications.
//!
//! [`Lanes`]: crate::math::Lanes

use crate::math::Real;
use std::f64::consts::{FRAC_PI_2, FRAC_PI_4, PI, TAU};

/// Largest `|θ|` (rad) that [`wrap_angle`] and [`sin_cos`] reduce exactly: 16π.
pub const MAX_REDUCED_ANGLE: f64 = 16.0 * PI;

/// `c0 + z (c1 + z (c2 + …))`, written out (no loop over `Real` arithmetic).
macro_rules! horner {
    ($r:ty, $z:expr; $c:expr) => { <$r>::splat($c) };
    ($r:ty, $z:expr; $c:expr, $($rest:expr),+) => { <$r>::splat($c) + $z * horner!($r, $z; $($rest),+) };
}

/// One reduction by `period`: brings `t ∈ [−period, period]` into `[−period/2, period/2]`.
#[inline(always)]
fn reduce_by<R: Real>(t: R, period: f64) -> R {
    let half = R::splat(0.5 * period);
    let p = R::splat(period);
    let t = R::select(t.gt(half), t - p, t);
    R::select(t.lt(-half), t + p, t)
}

/// Wraps an angle into `[−π, π]` (rad): `θ − 2π k` for the integer `k` that does it.
///
/// Four branch-free halvings (periods 16π, 8π, 4π, 2π): exact for
/// `|θ| ≤` [`MAX_REDUCED_ANGLE`]; a larger angle comes back reduced by 30π only (still
/// finite; the planar state is wrapped every step, so it never gets there).
#[inline(always)]
pub fn wrap_angle<R: Real>(theta: R) -> R {
    let t = reduce_by(theta, 8.0 * TAU);
    let t = reduce_by(t, 4.0 * TAU);
    let t = reduce_by(t, 2.0 * TAU);
    reduce_by(t, TAU)
}

/// `(sin θ, cos θ)` for `|θ| ≤` [`MAX_REDUCED_ANGLE`] (rad).
///
/// Reduction: wrap into `[−π, π]`, fold `|θ| > π/2` onto `π − |θ|` (cosine changes sign)
/// and `> π/4` onto `π/2 − ·` (sine and cosine swap), then Taylor polynomials on
/// `[0, π/4]`: sine through `b¹⁵`, cosine through `b¹⁶` (next terms < 7e-17).
#[inline(always)]
pub fn sin_cos<R: Real>(theta: R) -> (R, R) {
    let t = wrap_angle(theta);
    let negative = t.lt(R::zero());
    let a = t.abs();
    let back = a.gt(R::splat(FRAC_PI_2));
    let a = R::select(back, R::splat(PI) - a, a);
    let swap = a.gt(R::splat(FRAC_PI_4));
    let b = R::select(swap, R::splat(FRAC_PI_2) - a, a);
    let z = b * b;
    let s = b * horner!(R, z;
        1.0,
        -1.0 / 6.0,
        1.0 / 120.0,
        -1.0 / 5040.0,
        1.0 / 362_880.0,
        -1.0 / 39_916_800.0,
        1.0 / 6_227_020_800.0,
        -1.0 / 1_307_674_368_000.0);
    let c = horner!(R, z;
        1.0,
        -0.5,
        1.0 / 24.0,
        -1.0 / 720.0,
        1.0 / 40_320.0,
        -1.0 / 3_628_800.0,
        1.0 / 479_001_600.0,
        -1.0 / 87_178_291_200.0,
        1.0 / 20_922_789_888_000.0);
    let (sin_a, cos_a) = (R::select(swap, c, s), R::select(swap, s, c));
    (R::select(negative, -sin_a, sin_a), R::select(back, -cos_a, cos_a))
}

/// The angle of the vector `(x, y)`, in `[−π, π]` (rad), like `f64::atan2(y, x)`
/// (`atan2(0, 0) = 0`; a zero `y` of either sign with `x < 0` gives `+π`).
///
/// Reduction: `t = min(|x|, |y|) / max(|x|, |y|) ∈ [0, 1]`, two half-angle steps
/// `atan t = 2 atan(t / (1 + √(1 + t²)))` to `|u| ≤ tan(π/16)`, the Taylor series of
/// `atan u` through `u²¹` (next term < 4e-18), then the octant is restored.
#[inline(always)]
pub fn atan2<R: Real>(y: R, x: R) -> R {
    let (ax, ay) = (x.abs(), y.abs());
    let hi = ax.max(ay);
    let lo = ax.min(ay);
    let nonzero = hi.gt(R::zero());
    let t = lo / R::select(nonzero, hi, R::one());
    let one = R::one();
    let u = t / (one + (one + t * t).sqrt());
    let u = u / (one + (one + u * u).sqrt());
    let z = u * u;
    let r = R::splat(4.0)
        * u
        * horner!(R, z;
            1.0,
            -1.0 / 3.0,
            1.0 / 5.0,
            -1.0 / 7.0,
            1.0 / 9.0,
            -1.0 / 11.0,
            1.0 / 13.0,
            -1.0 / 15.0,
            1.0 / 17.0,
            -1.0 / 19.0,
            1.0 / 21.0);
    let r = R::select(ay.gt(ax), R::splat(FRAC_PI_2) - r, r);
    let r = R::select(x.lt(R::zero()), R::splat(PI) - r, r);
    R::select(y.lt(R::zero()), -r, r)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::{Lanes, LANES};

    #[test]
    fn sin_cos_matches_std_in_f64_and_f32() {
        let (mut e64, mut e32) = (0.0f64, 0.0f64);
        for i in 0..=20_000 {
            let th = -MAX_REDUCED_ANGLE + 2.0 * MAX_REDUCED_ANGLE * i as f64 / 20_000.0;
            let (s, c) = sin_cos(th);
            e64 = e64.max((s - th.sin()).abs()).max((c - th.cos()).abs());
            let (s, c) = sin_cos(th as f32);
            let th32 = th as f32 as f64;
            e32 = e32.max((s as f64 - th32.sin()).abs()).max((c as f64 - th32.cos()).abs());
        }
        // f64: the reduction subtracts rounded multiples of 2π from |θ| ≤ 50: a few ulp of 50.
        assert!(e64 < 5e-14, "f64 sin_cos error {e64}");
        // f32: ulp of 50 is 3.8e-6; within [−π, π] the error is ~1e-7.
        assert!(e32 < 1e-5, "f32 sin_cos error {e32}");
        let mut e = 0.0f64;
        for i in 0..=20_000 {
            let th = -PI + TAU * i as f64 / 20_000.0;
            let (s, c) = sin_cos(th);
            e = e.max((s - th.sin()).abs()).max((c - th.cos()).abs());
        }
        assert!(e < 4e-16, "f64 sin_cos error on [-π, π]: {e}");
    }

    #[test]
    fn atan2_matches_std_in_every_octant() {
        let (mut e64, mut e32) = (0.0f64, 0.0f64);
        for i in 0..4000 {
            let phi = -PI + TAU * (i as f64 + 0.5) / 4000.0;
            for r in [1e-3, 1.0, 37.0] {
                let (x, y) = (r * phi.cos(), r * phi.sin());
                e64 = e64.max((atan2(y, x) - y.atan2(x)).abs());
                let (x32, y32) = (x as f32, y as f32);
                e32 = e32.max((atan2(y32, x32) as f64 - (y32 as f64).atan2(x32 as f64)).abs());
            }
        }
        assert!(e64 < 1e-15, "f64 atan2 error {e64}");
        assert!(e32 < 1e-6, "f32 atan2 error {e32}");
        assert_eq!(atan2(0.0f64, 0.0), 0.0);
        assert_eq!(atan2(0.0f64, -1.0), PI);
        assert!((atan2(-1.0f64, 0.0) + FRAC_PI_2).abs() < 1e-16);
    }

    #[test]
    fn lanes_give_the_bits_of_f32() {
        let th = Lanes::<LANES>::from_fn(|i| -45.0 + 6.1 * i as f32);
        let (s, c) = sin_cos(th);
        let a = atan2(s, c);
        for i in 0..LANES {
            let (s1, c1) = sin_cos(th.0[i]);
            assert_eq!((s.0[i], c.0[i]), (s1, c1));
            assert_eq!(a.0[i], atan2(s1, c1));
            assert_eq!(wrap_angle(th).0[i], wrap_angle(th.0[i]));
        }
    }

    #[test]
    fn wrap_angle_lands_in_minus_pi_pi() {
        for i in 0..=1000 {
            let th = -MAX_REDUCED_ANGLE + 2.0 * MAX_REDUCED_ANGLE * i as f64 / 1000.0;
            let w = wrap_angle(th);
            assert!((-PI..=PI).contains(&w), "{th} -> {w}");
            let k = (th - w) / TAU;
            assert!((k - k.round()).abs() < 1e-12, "{th} -> {w}: not a multiple of 2π");
        }
    }
}
