// requires: (none)
//
// Twins of `src/math/mod.rs` (the `Real` operations, as the CPU backend's `Lanes`
// implements them) and `src/math/vec3.rs`. A `Vec3<f32>` is a `vec3<f32>` here; its
// `scale`, `mul_elem`, `+`, `-` and unary `-` are WGSL's component-wise operators.

/// Element-wise minimum; where `a` is NaN, `b` is returned (`Real::min`).
fn real_min(a: f32, b: f32) -> f32 {
    return select(b, a, a < b);
}

/// Element-wise maximum; where `a` is NaN, `b` is returned (`Real::max`).
fn real_max(a: f32, b: f32) -> f32 {
    return select(b, a, a > b);
}

/// Clamps `x` into `[lo, hi]` (NaN maps to `lo`) (`Real::clamp`).
fn real_clamp(x: f32, lo: f32, hi: f32) -> f32 {
    return real_min(real_max(x, lo), hi);
}

/// Finite (neither NaN nor infinite) (`Real::is_finite`). Tested on the bit pattern, so
/// that no driver's fast-math assumptions can fold it away.
fn real_is_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) != 0x7f800000u;
}

/// A vector from an array `[x, y, z]` (`Vec3::from_array`).
fn vec3_from_array(a: array<f32, 3>) -> vec3<f32> {
    return vec3<f32>(a[0], a[1], a[2]);
}

/// Dot product (`Vec3::dot`), summed left to right like the Rust twin.
fn vec3_dot(a: vec3<f32>, b: vec3<f32>) -> f32 {
    return a.x * b.x + a.y * b.y + a.z * b.z;
}

/// Cross product `a × b` (`Vec3::cross`).
fn vec3_cross(a: vec3<f32>, b: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(a.y * b.z - a.z * b.y, a.z * b.x - a.x * b.z, a.x * b.y - a.y * b.x);
}

/// Squared Euclidean norm (`Vec3::norm_sq`).
fn vec3_norm_sq(a: vec3<f32>) -> f32 {
    return vec3_dot(a, a);
}

/// Euclidean norm (`Vec3::norm`).
fn vec3_norm(a: vec3<f32>) -> f32 {
    return sqrt(vec3_norm_sq(a));
}

/// Component-wise clamp of every component to `[-limit, limit]` (`Vec3::clamp_abs`).
fn vec3_clamp_abs(a: vec3<f32>, limit: vec3<f32>) -> vec3<f32> {
    return vec3<f32>(
        real_clamp(a.x, -limit.x, limit.x),
        real_clamp(a.y, -limit.y, limit.y),
        real_clamp(a.z, -limit.z, limit.z),
    );
}
