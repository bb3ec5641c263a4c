// requires: math.wgsl
//
// Twin of `src/math/quat.rs`. A `Quat<f32>` is a `vec4<f32>` `(x, y, z, w)` (glam's
// order): attitude is the rotation body → world.

/// The identity rotation (`Quat::identity`).
fn quat_identity() -> vec4<f32> {
    return vec4<f32>(0.0, 0.0, 0.0, 1.0);
}

/// The vector part `(x, y, z)` (`Quat::vector`).
fn quat_vector(q: vec4<f32>) -> vec3<f32> {
    return q.xyz;
}

/// The conjugate `(−v, w)`: the inverse rotation of a unit quaternion (`Quat::conjugate`).
fn quat_conjugate(q: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(-q.x, -q.y, -q.z, q.w);
}

/// Hamilton product `s ⊗ o` (apply `o` first, then `s`) (`Quat::mul`).
fn quat_mul(s: vec4<f32>, o: vec4<f32>) -> vec4<f32> {
    return vec4<f32>(
        s.w * o.x + s.x * o.w + s.y * o.z - s.z * o.y,
        s.w * o.y - s.x * o.z + s.y * o.w + s.z * o.x,
        s.w * o.z + s.x * o.y - s.y * o.x + s.z * o.w,
        s.w * o.w - s.x * o.x - s.y * o.y - s.z * o.z,
    );
}

/// Squared norm (`Quat::norm_sq`).
fn quat_norm_sq(q: vec4<f32>) -> f32 {
    return q.x * q.x + q.y * q.y + q.z * q.z + q.w * q.w;
}

/// Every component times `s` (`Quat::scale`).
fn quat_scale(q: vec4<f32>, s: f32) -> vec4<f32> {
    return q * s;
}

/// Component-wise sum (for integrators; the result is not a rotation until normalized)
/// (`Quat::add`).
fn quat_add(a: vec4<f32>, b: vec4<f32>) -> vec4<f32> {
    return a + b;
}

/// The quaternion scaled to unit norm (`Quat::normalize`).
fn quat_normalize(q: vec4<f32>) -> vec4<f32> {
    let inv = 1.0 / sqrt(quat_norm_sq(q));
    return quat_scale(q, inv);
}

/// `R v`: rotates a body-frame vector into the world frame (`Quat::rotate`):
/// `v' = v + 2 w (u × v) + 2 u × (u × v)`, with `u` the vector part.
fn quat_rotate(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    let u = quat_vector(q);
    let t = vec3_cross(u, v) * 2.0;
    return v + t * q.w + vec3_cross(u, t);
}

/// `Rᵀ v`: rotates a world-frame vector into the body frame (`Quat::rotate_inv`).
fn quat_rotate_inv(q: vec4<f32>, v: vec3<f32>) -> vec3<f32> {
    return quat_rotate(quat_conjugate(q), v);
}

/// `R e3`: the body z axis (thrust direction) in the world frame (`Quat::body_z`).
fn quat_body_z(q: vec4<f32>) -> vec3<f32> {
    return vec3<f32>(
        2.0 * (q.x * q.z + q.w * q.y),
        2.0 * (q.y * q.z - q.w * q.x),
        1.0 - 2.0 * (q.x * q.x + q.y * q.y),
    );
}

/// The rotation matrix of `q`; WGSL matrices are column-major, so `m[c]` is column `c`
/// of `R` (`Quat::to_matrix`, which is rows first).
fn quat_to_matrix(q: vec4<f32>) -> mat3x3<f32> {
    let x = q.x;
    let y = q.y;
    let z = q.z;
    let w = q.w;
    return mat3x3<f32>(
        vec3<f32>(1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y + w * z), 2.0 * (x * z - w * y)),
        vec3<f32>(2.0 * (x * y - w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z + w * x)),
        vec3<f32>(2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)),
    );
}

/// Time derivative `q̇ = ½ q ⊗ (ω, 0)` for a body-frame angular velocity `ω`
/// (the quaternion form of `Ṙ = R S(ω)`) (`Quat::derivative`).
fn quat_derivative(q: vec4<f32>, omega: vec3<f32>) -> vec4<f32> {
    // q ⊗ (ω, 0) without the products of the zero component.
    let d = vec4<f32>(
        q.w * omega.x + q.y * omega.z - q.z * omega.y,
        q.w * omega.y - q.x * omega.z + q.z * omega.x,
        q.w * omega.z + q.x * omega.y - q.y * omega.x,
        -(q.x * omega.x) - q.y * omega.y - q.z * omega.z,
    );
    return quat_scale(d, 0.5);
}
