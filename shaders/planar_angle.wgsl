// requires: math.wgsl
//
// Twin of `src/planar/angle.rs`: branch-free angle functions (wrapping, sine and cosine,
// `atan2`) from arithmetic, comparisons and `select` only, so that they give the CPU's
// result to rounding (the driver may fuse the polynomials' multiply-adds) instead of
// the driver's own `sin`/`cos`/`atan2`. The polynomial coefficients are written as the
// Rust twin's `f64` expressions; WGSL evaluates them as abstract floats and rounds once
// to `f32`, as `R::splat` does.

/// `π` (rad).
const ANGLE_PI: f32 = 3.141592653589793;
/// `π/2` (rad).
const ANGLE_FRAC_PI_2: f32 = 1.5707963267948966;
/// `π/4` (rad).
const ANGLE_FRAC_PI_4: f32 = 0.7853981633974483;
/// `2π` (rad).
const ANGLE_TAU: f32 = 6.283185307179586;

/// One reduction by `period`: brings `t ∈ [−period, period]` into `[−period/2, period/2]`.
fn reduce_by(t_in: f32, period: f32) -> f32 {
    let half = 0.5 * period;
    let t = select(t_in, t_in - period, t_in > half);
    return select(t, t + period, t < -half);
}

/// Wraps an angle into `[−π, π]` (rad): four branch-free halvings (periods 16π, 8π, 4π,
/// 2π), exact for `|θ| ≤ 16π` (`MAX_REDUCED_ANGLE`).
fn wrap_angle(theta: f32) -> f32 {
    let t1 = reduce_by(theta, 8.0 * 6.283185307179586);
    let t2 = reduce_by(t1, 4.0 * 6.283185307179586);
    let t3 = reduce_by(t2, 2.0 * 6.283185307179586);
    return reduce_by(t3, ANGLE_TAU);
}

/// `(sin θ, cos θ)` as `vec2(sin, cos)` for `|θ| ≤ 16π` (rad). Reduction: wrap into
/// `[−π, π]`, fold `|θ| > π/2` onto `π − |θ|` (cosine changes sign) and `> π/4` onto
/// `π/2 − ·` (sine and cosine swap), then Taylor polynomials on `[0, π/4]` (sine through
/// `b¹⁵`, cosine through `b¹⁶`), by Horner's rule in `z = b²`.
fn sin_cos(theta: f32) -> vec2<f32> {
    let t = wrap_angle(theta);
    let negative = t < 0.0;
    let a0 = abs(t);
    let back = a0 > ANGLE_FRAC_PI_2;
    let a = select(a0, ANGLE_PI - a0, back);
    let swap = a > ANGLE_FRAC_PI_4;
    let b = select(a, ANGLE_FRAC_PI_2 - a, swap);
    let z = b * b;
    let s = b * (1.0 + z * (-1.0 / 6.0 + z * (1.0 / 120.0 + z * (-1.0 / 5040.0 + z * (1.0 / 362880.0
        + z * (-1.0 / 39916800.0 + z * (1.0 / 6227020800.0 + z * (-1.0 / 1307674368000.0))))))));
    let c = 1.0 + z * (-0.5 + z * (1.0 / 24.0 + z * (-1.0 / 720.0 + z * (1.0 / 40320.0 + z * (-1.0 / 3628800.0
        + z * (1.0 / 479001600.0 + z * (-1.0 / 87178291200.0 + z * (1.0 / 20922789888000.0))))))));
    let sin_a = select(s, c, swap);
    let cos_a = select(c, s, swap);
    return vec2<f32>(select(sin_a, -sin_a, negative), select(cos_a, -cos_a, back));
}

/// The angle of the vector `(x, y)`, in `[−π, π]` (rad), like `atan2(y, x)`
/// (`atan2(0, 0) = 0`) (Rust: `angle::atan2`; renamed, `atan2` is a WGSL built-in).
/// Reduction: `t = min(|x|, |y|) / max(|x|, |y|)`, two half-angle steps
/// `atan t = 2 atan(t / (1 + √(1 + t²)))`, the Taylor series of `atan u` through `u²¹`,
/// then the octant is restored.
fn angle_atan2(y: f32, x: f32) -> f32 {
    let ax = abs(x);
    let ay = abs(y);
    let hi = real_max(ax, ay);
    let lo = real_min(ax, ay);
    let nonzero = hi > 0.0;
    let t = lo / select(1.0, hi, nonzero);
    let u1 = t / (1.0 + sqrt(1.0 + t * t));
    let u = u1 / (1.0 + sqrt(1.0 + u1 * u1));
    let z = u * u;
    let r0 = 4.0 * u * (1.0 + z * (-1.0 / 3.0 + z * (1.0 / 5.0 + z * (-1.0 / 7.0 + z * (1.0 / 9.0 + z * (-1.0 / 11.0
        + z * (1.0 / 13.0 + z * (-1.0 / 15.0 + z * (1.0 / 17.0 + z * (-1.0 / 19.0 + z * (1.0 / 21.0)))))))))));
    let r1 = select(r0, ANGLE_FRAC_PI_2 - r0, ay > ax);
    let r = select(r1, ANGLE_PI - r1, x < 0.0);
    return select(r, -r, y < 0.0);
}
