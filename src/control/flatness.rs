//! Differential flatness of the quadrotor (Mellinger & Kumar 2011; `docs/model.md`):
//! from the flat outputs — position and yaw with their derivatives — to attitude, body
//! rates, angular acceleration, thrust and torque. Used on the host ([`flat_to_state`])
//! and as feed-forward inside the cascaded controller ([`attitude_reference`]); WGSL twin
//! in `shaders/flatness.wgsl`.
//!
//! Derivation (no drag). The specific force the thrust must supply is
//! `f = a + g e3 = (T/m) z_b`, so `z_b = f / ‖f‖` and `T = m ‖f‖`. The attitude is
//! `R = R_tilt(e3 → z_b) · R_z(ψ)` (the same construction as the controller's
//! [`desired_attitude`]). With `n = ‖f‖`, `ż = (ḟ − z (z·ḟ)) / n` and
//! `z̈ = (f̈ − z n̈ − 2 ż ṅ) / n`, `ṅ = z·ḟ`, `n̈ = ż·ḟ + z·f̈`.
//! Since `ż = R (ω × e3)`: `ω_x = −ż·y_b`, `ω_y = ż·x_b`; and `z̈ = R (ω × (ω × e3) + ω̇ × e3)`
//! gives `ω̇_x = −b_y`, `ω̇_y = b_x` with `b = Rᵀ z̈ − ω × (ω × e3)`. The yaw-axis rate of
//! `R_tilt` (half-angle quaternion `(−z_y, z_x, 0, 1 + z_z)/√(2(1+z_z))`) is
//! `−(z_x ż_y − z_y ż_x)/(1 + z_z)`; a rotation about z leaves the z component alone, so
//! `ω_z = ψ̇ − (z_x ż_y − z_y ż_x)/(1 + z_z)` and its derivative gives `ω̇_z`. Finally
//! `τ = J ω̇ − (J ω) × ω` inverts `J ω̇ = (J ω) × ω + τ`. Tested against finite
//! differences and by integrating the dynamics with these inputs (`tests/flatness.rs`).

use super::desired_attitude;
use crate::math::{Quat, Real, Vec3};
use crate::model::GRAVITY;

/// Desired attitude with its body rates and angular acceleration.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct AttitudeReference<R> {
    /// Attitude body → world.
    pub quat: Quat<R>,
    /// Body rates, desired body frame (rad/s).
    pub omega: Vec3<R>,
    /// Angular acceleration, desired body frame (rad/s²).
    pub omega_dot: Vec3<R>,
}

/// The unit direction `z = f / ‖f‖` of the specific force and `1/‖f‖`; `(e3, 0)` where
/// `‖f‖ ≈ 0`.
#[inline(always)]
pub fn thrust_direction<R: Real>(f: Vec3<R>) -> (Vec3<R>, R) {
    let n = f.norm();
    let has_dir = n.gt(R::splat(1e-6));
    let inv_n = R::select(has_dir, R::one() / R::select(has_dir, n, R::one()), R::zero());
    (Vec3::select(has_dir, f.scale(inv_n), Vec3::new(R::zero(), R::zero(), R::one())), inv_n)
}

/// The attitude that points body z along the specific force `f` (m/s², gravity
/// included) with yaw `ψ` (given as `cos(ψ/2)`, `sin(ψ/2)`), and the body rates and
/// angular acceleration that follow from `ḟ` (jerk), `f̈` (snap), `ψ̇` and `ψ̈`.
///
/// Degenerate inputs stay finite: with `‖f‖ ≈ 0` the direction is `e3` and the rates are
/// zero; upside down (`z_z ≈ −1`) the yaw-axis term is dropped.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn attitude_reference<R: Real>(
    f: Vec3<R>,
    f_dot: Vec3<R>,
    f_ddot: Vec3<R>,
    yaw_cos_half: R,
    yaw_sin_half: R,
    yaw_rate: R,
    yaw_acc: R,
) -> AttitudeReference<R> {
    let (z, inv_n) = thrust_direction(f);
    let quat = desired_attitude(z, yaw_cos_half, yaw_sin_half);

    let n_dot = z.dot(f_dot);
    let z_dot = (f_dot - z.scale(n_dot)).scale(inv_n);
    let n_ddot = z_dot.dot(f_dot) + z.dot(f_ddot);
    let z_ddot = (f_ddot - z.scale(n_ddot) - z_dot.scale(R::splat(2.0) * n_dot)).scale(inv_n);

    let x_b = quat.rotate(Vec3::new(R::one(), R::zero(), R::zero()));
    let y_b = quat.rotate(Vec3::new(R::zero(), R::one(), R::zero()));
    let one_plus = R::one() + z.z;
    let upright = one_plus.gt(R::splat(1e-6));
    let inv_op = R::select(upright, R::one() / R::select(upright, one_plus, R::one()), R::zero());
    let c1 = z.x * z_dot.y - z.y * z_dot.x;
    let omega = Vec3::new(-z_dot.dot(y_b), z_dot.dot(x_b), yaw_rate - c1 * inv_op);

    let e3 = Vec3::new(R::zero(), R::zero(), R::one());
    let b = quat.rotate_inv(z_ddot) - omega.cross(omega.cross(e3));
    let c1_dot = z.x * z_ddot.y - z.y * z_ddot.x;
    let omega_dot = Vec3::new(-b.y, b.x, yaw_acc - (c1_dot * one_plus - c1 * z_dot.z) * inv_op * inv_op);
    AttitudeReference { quat, omega, omega_dot }
}

/// Flat outputs at one instant: position and yaw with their derivatives.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct FlatOutput {
    /// Position, world frame (m).
    pub pos: [f64; 3],
    /// Velocity (m/s).
    pub vel: [f64; 3],
    /// Acceleration (m/s²).
    pub acc: [f64; 3],
    /// Jerk (m/s³).
    pub jerk: [f64; 3],
    /// Snap (m/s⁴).
    pub snap: [f64; 3],
    /// Yaw (rad).
    pub yaw: f64,
    /// Yaw rate (rad/s).
    pub yaw_rate: f64,
    /// Yaw acceleration (rad/s²).
    pub yaw_acc: f64,
}

/// State and inputs that fly a flat output exactly (drag-free model).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FlatState {
    /// Position (m).
    pub pos: [f64; 3],
    /// Velocity (m/s).
    pub vel: [f64; 3],
    /// Attitude body → world `[x, y, z, w]`.
    pub quat: [f64; 4],
    /// Body rates (rad/s).
    pub omega: [f64; 3],
    /// Angular acceleration, body frame (rad/s²).
    pub omega_dot: [f64; 3],
    /// Collective thrust (N).
    pub thrust: f64,
    /// Body torque (N·m).
    pub torque: [f64; 3],
}

/// The flatness map `(p, v, a, j, s, ψ, ψ̇, ψ̈) → (p, v, R, ω, ω̇, T, τ)` for a
/// quadrotor of `mass` (kg) and diagonal `inertia` (kg·m²).
pub fn flat_to_state(flat: &FlatOutput, mass: f64, inertia: [f64; 3]) -> FlatState {
    let v = |a: [f64; 3]| Vec3::from_array(a);
    let f = v(flat.acc) + Vec3::new(0.0, 0.0, GRAVITY);
    let (s, c) = (0.5 * flat.yaw).sin_cos();
    let att = attitude_reference(f, v(flat.jerk), v(flat.snap), c, s, flat.yaw_rate, flat.yaw_acc);
    let j = v(inertia);
    let torque = att.omega_dot.mul_elem(j) - att.omega.mul_elem(j).cross(att.omega);
    FlatState {
        pos: flat.pos,
        vel: flat.vel,
        quat: [att.quat.x, att.quat.y, att.quat.z, att.quat.w],
        omega: att.omega.to_array(),
        omega_dot: att.omega_dot.to_array(),
        thrust: mass * f.norm(),
        torque: torque.to_array(),
    }
}

/// The inverse direction for the translational part: the acceleration and jerk a state
/// and its thrust produce, `a = (T/m) z_b − g e3`, `j = (Ṫ/m) z_b + (T/m) R (ω × e3)`.
pub fn state_to_flat_acc_jerk(
    quat: [f64; 4],
    omega: [f64; 3],
    thrust: f64,
    thrust_rate: f64,
    mass: f64,
) -> [[f64; 3]; 2] {
    let q = Quat::new(quat[0], quat[1], quat[2], quat[3]);
    let z_b = q.body_z();
    let w = Vec3::from_array(omega);
    let a = z_b.scale(thrust / mass) - Vec3::new(0.0, 0.0, GRAVITY);
    let j = z_b.scale(thrust_rate / mass) + q.rotate(w.cross(Vec3::new(0.0, 0.0, 1.0))).scale(thrust / mass);
    [a.to_array(), j.to_array()]
}
