// requires: math.wgsl quat.wgsl model.wgsl dynamics.wgsl flatness.wgsl cascaded.wgsl
//
// Twin of the controller half of `src/control/lqr.rs`: the LQR controller about hover
// (docs/model.md, "LQR about hover") with the flat reference's inputs as feed-forward.
// The gains are designed on the host (Riccati solver); the shader applies `u = −K x` plus
// the feed-forward. `Reference`, `allocate` and `ControlOutput` are the ones of
// `cascaded.wgsl` (Rust: `src/control/cascaded.rs`, shared by both controllers).

/// `u = −K x` gains of the quadrotor LQR controller for one drone, as the batch stores
/// them: `k[input][state]`, inputs `[T − m g, τx, τy, τz]`, states `[p, v, θ, ω]`.
/// Same layout as Rust's `#[repr(C)] LqrGain<f32>`: 48 `f32`s, row-major.
struct LqrGain {
    /// Row-major 4 × 12 gain matrix.
    k: array<array<f32, 12>, 4>,
}

/// The LQR state error `[e_p, e_v, θ, ω]`: position and velocity errors in the
/// reference's yaw frame; `θ = 2 sign(w) v` of `q_e = q_d* ⊗ q = (v, w)` (the attitude
/// error from the reference attitude `q_d`); the rate error `ω − R_eᵀ ω_d`.
fn lqr_state_error(body: RigidBody, reference: Reference, quat_d: vec4<f32>, omega_d: vec3<f32>) -> array<f32, 12> {
    let q_yaw = vec4<f32>(0.0, 0.0, reference.yaw_sin_half, reference.yaw_cos_half);
    let e_p = quat_rotate_inv(q_yaw, body.pos - vec3_from_array(reference.pos));
    let e_v = quat_rotate_inv(q_yaw, body.vel - vec3_from_array(reference.vel));
    let q_e = quat_mul(quat_conjugate(quat_d), body.quat);
    let two = select(2.0, -2.0, q_e.w < 0.0);
    let w = body.omega - quat_rotate_inv(q_e, omega_d);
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

/// The LQR controller about a flat reference: the reference's specific force
/// `f = g e3 + a_d` (+ `ff_drag` × the drag of `v_d`) gives `q_d`, `ω_d`, `ω̇_d`
/// (`attitude_reference`); thrust `T = m ‖f‖ + u₀`, torque
/// `τ = u₁..₃ + J (R_eᵀ ω̇_d − ω × R_eᵀ ω_d) + ω × J ω`, then allocation with clamping.
fn lqr_control(body: RigidBody, reference: Reference, gain: LqrGain, model: DroneModel, ff_drag: f32) -> ControlOutput {
    let q = body.quat;
    let f = with_drag_feedforward(vec3<f32>(0.0, 0.0, GRAVITY) + vec3_from_array(reference.acc), q, reference, model, ff_drag);
    let att = reference_attitude(f, reference);
    let x = lqr_state_error(body, reference, att.quat, att.omega);
    let thrust = model.mass * vec3_norm(f) + lqr_row(gain.k[0], x);
    let q_e = quat_mul(quat_conjugate(att.quat), q);
    let omega_r = quat_rotate_inv(q_e, att.omega);
    let j = vec3_from_array(model.inertia);
    let w = body.omega;
    let torque_ff = (quat_rotate_inv(q_e, att.omega_dot) - vec3_cross(w, omega_r)) * j + vec3_cross(w, w * j);
    let torque = vec3<f32>(lqr_row(gain.k[1], x), lqr_row(gain.k[2], x), lqr_row(gain.k[3], x)) + torque_ff;
    let a = allocate(thrust, torque, model);
    return ControlOutput(a.thrusts, a.saturated, a.finite, vec3<f32>(0.0));
}
