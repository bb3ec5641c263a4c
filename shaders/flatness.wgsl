// requires: math.wgsl quat.wgsl cascaded.wgsl
//
// Twin of `src/control/flatness.rs` (the part the step runs): differential flatness of
// the quadrotor (Mellinger & Kumar 2011; docs/model.md), from the specific force and
// its derivatives to attitude, body rates and angular acceleration, used as feed-forward
// by `cascaded_control`. The host-only maps (`flat_to_state`, `state_to_flat_acc_jerk`)
// have no twin.
//
// Derivation (see the Rust module): `z_b = f / ‖f‖`, `R = R_tilt(e3 → z_b) · R_z(ψ)`
// (`desired_attitude` of `cascaded.wgsl`). With `n = ‖f‖`, `ż = (ḟ − z (z·ḟ)) / n`,
// `z̈ = (f̈ − z n̈ − 2 ż ṅ) / n`, `ṅ = z·ḟ`, `n̈ = ż·ḟ + z·f̈`; `ω_x = −ż·y_b`,
// `ω_y = ż·x_b`, `ω_z = ψ̇ − (z_x ż_y − z_y ż_x)/(1 + z_z)`; `ω̇_x = −b_y`, `ω̇_y = b_x`
// with `b = Rᵀ z̈ − ω × (ω × e3)`, and `ω̇_z` the derivative of `ω_z`.

/// Desired attitude with its body rates and angular acceleration
/// (Rust: `AttitudeReference<f32>`).
struct AttitudeReference {
    /// Attitude body → world, `(x, y, z, w)`.
    quat: vec4<f32>,
    /// Body rates, desired body frame (rad/s).
    omega: vec3<f32>,
    /// Angular acceleration, desired body frame (rad/s²).
    omega_dot: vec3<f32>,
}

/// The unit direction of a specific force and its inverse norm (`thrust_direction`).
struct ThrustDirection {
    /// `f / ‖f‖`, or `e3` where `‖f‖ ≈ 0`.
    z: vec3<f32>,
    /// `1 / ‖f‖`, or 0 where `‖f‖ ≈ 0`.
    inv_n: f32,
}

/// The unit direction `z = f / ‖f‖` of the specific force `f` and `1/‖f‖`; `(e3, 0)`
/// where `‖f‖ ≈ 0`.
fn thrust_direction(f: vec3<f32>) -> ThrustDirection {
    let n = vec3_norm(f);
    let has_dir = n > 1e-6;
    let inv_n = select(0.0, 1.0 / select(1.0, n, has_dir), has_dir);
    return ThrustDirection(select(vec3<f32>(0.0, 0.0, 1.0), f * inv_n, has_dir), inv_n);
}

/// The attitude that points body z along the specific force `f` (m/s², gravity
/// included) with yaw `ψ` (given as `cos(ψ/2)`, `sin(ψ/2)`), and the body rates and
/// angular acceleration that follow from `ḟ` (jerk), `f̈` (snap), `ψ̇` and `ψ̈`.
///
/// Degenerate inputs stay finite: with `‖f‖ ≈ 0` the direction is `e3` and the rates are
/// zero; upside down (`z_z ≈ −1`) the yaw-axis term is dropped.
fn attitude_reference(
    f: vec3<f32>,
    f_dot: vec3<f32>,
    f_ddot: vec3<f32>,
    yaw_cos_half: f32,
    yaw_sin_half: f32,
    yaw_rate: f32,
    yaw_acc: f32,
) -> AttitudeReference {
    let dir = thrust_direction(f);
    let z = dir.z;
    let inv_n = dir.inv_n;
    let quat = desired_attitude(z, yaw_cos_half, yaw_sin_half);

    let n_dot = vec3_dot(z, f_dot);
    let z_dot = (f_dot - z * n_dot) * inv_n;
    let n_ddot = vec3_dot(z_dot, f_dot) + vec3_dot(z, f_ddot);
    let z_ddot = (f_ddot - z * n_ddot - z_dot * (2.0 * n_dot)) * inv_n;

    let x_b = quat_rotate(quat, vec3<f32>(1.0, 0.0, 0.0));
    let y_b = quat_rotate(quat, vec3<f32>(0.0, 1.0, 0.0));
    let one_plus = 1.0 + z.z;
    let upright = one_plus > 1e-6;
    let inv_op = select(0.0, 1.0 / select(1.0, one_plus, upright), upright);
    let c1 = z.x * z_dot.y - z.y * z_dot.x;
    let omega = vec3<f32>(-vec3_dot(z_dot, y_b), vec3_dot(z_dot, x_b), yaw_rate - c1 * inv_op);

    let e3 = vec3<f32>(0.0, 0.0, 1.0);
    let b = quat_rotate_inv(quat, z_ddot) - vec3_cross(omega, vec3_cross(omega, e3));
    let c1_dot = z.x * z_ddot.y - z.y * z_ddot.x;
    let omega_dot = vec3<f32>(-b.y, b.x, yaw_acc - (c1_dot * one_plus - c1 * z_dot.z) * inv_op * inv_op);
    return AttitudeReference(quat, omega, omega_dot);
}
