// requires: math.wgsl quat.wgsl model.wgsl dynamics.wgsl cascaded.wgsl
//
// Twin of the controller half of `src/control/lqr.rs`: the LQR controller about hover
// (notes §2.4). The gains are designed on the host (Riccati solver); the shader only
// applies `u = −K x`. `Reference`, `allocate` and `ControlOutput` are the ones of
// `cascaded.wgsl` (Rust: `src/control/cascaded.rs`, shared by both controllers).

/// `u = −K x` gains of the quadrotor LQR controller for one drone, as the batch stores
/// them: `k[input][state]`, inputs `[T − m g, τx, τy, τz]`, states `[p, v, θ, ω]`.
/// Same layout as Rust's `#[repr(C)] LqrGain<f32>`: 48 `f32`s, row-major.
struct LqrGain {
    /// Row-major 4 × 12 gain matrix.
    k: array<array<f32, 12>, 4>,
}

/// The LQR state error `[e_p, e_v, θ, ω]` in the reference's yaw frame: position and
/// velocity errors rotated by `R_z(ψ_d)ᵀ`, and `θ = 2 sign(w) v` of
/// `q_e = q_yaw* ⊗ q = (v, w)` (the rotation vector to first order; bounded for large
/// errors).
fn lqr_state_error(body: RigidBody, reference: Reference) -> array<f32, 12> {
    let q_yaw = vec4<f32>(0.0, 0.0, reference.yaw_sin_half, reference.yaw_cos_half);
    let e_p = quat_rotate_inv(q_yaw, body.pos - vec3_from_array(reference.pos));
    let e_v = quat_rotate_inv(q_yaw, body.vel - vec3_from_array(reference.vel));
    let q_e = quat_mul(quat_conjugate(q_yaw), body.quat);
    let two = select(2.0, -2.0, q_e.w < 0.0);
    let w = body.omega;
    return array<f32, 12>(e_p.x, e_p.y, e_p.z, e_v.x, e_v.y, e_v.z, q_e.x * two, q_e.y * two, q_e.z * two, w.x, w.y, w.z);
}

/// `u_i = −Σ_j K_ij x_j` for one input row, written out for the vectorizer (summed left
/// to right like the Rust twin).
fn lqr_row(k: array<f32, 12>, x: array<f32, 12>) -> f32 {
    return -(k[0] * x[0]
        + k[1] * x[1]
        + k[2] * x[2]
        + k[3] * x[3]
        + k[4] * x[4]
        + k[5] * x[5]
        + k[6] * x[6]
        + k[7] * x[7]
        + k[8] * x[8]
        + k[9] * x[9]
        + k[10] * x[10]
        + k[11] * x[11]);
}

/// The LQR controller: `u = −K x` on `lqr_state_error`, thrust `T = m g + u₀`
/// (hover thrust as feed-forward), torques `u₁..₃`, then the usual allocation with
/// clamping.
fn lqr_control(body: RigidBody, reference: Reference, gain: LqrGain, model: DroneModel) -> ControlOutput {
    let x = lqr_state_error(body, reference);
    let thrust = model.mass * GRAVITY + lqr_row(gain.k[0], x);
    let torque = vec3<f32>(lqr_row(gain.k[1], x), lqr_row(gain.k[2], x), lqr_row(gain.k[3], x));
    let a = allocate(thrust, torque, model);
    return ControlOutput(a.thrusts, a.saturated, a.finite, vec3<f32>(0.0));
}
