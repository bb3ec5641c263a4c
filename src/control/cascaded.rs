//! Cascaded position → attitude controller (Lee, Leok & McClamroch 2010; Mellinger & Kumar
//! 2011; `docs/model.md`, "Cascaded controller").
//!
//! `v_d`, `a_d` are inputs; `T = m f_d · (R e3)` is a dot product; the desired attitude is
//! `R_d = R_tilt(e3 → z_d) · R_z(ψ_d)` so that `R_d e3 = z_d` holds (the reverse order
//! `R_z(ψ_d) · R_tilt` rotates `z_d` about z by `ψ_d`; and a tilt angle from `arcsin`
//! loses tilts beyond 90°, the half-angle quaternion below does not); the
//! attitude error is `e_R = ½ vee(R_dᵀ R − Rᵀ R_d)` (Lee et al. 2010), which for
//! `q_e = q_d* ⊗ q = (v, w)` equals `2 w v`; and `τ = J α − (J ω) × ω`, the inverse of
//! `J ω̇ = (J ω) × ω + τ`.

use super::flatness::{attitude_reference, thrust_direction, AttitudeReference};
use crate::error::{check_finite, check_non_negative, Result};
use crate::math::{Quat, Real, Vec3};
use crate::model::{DroneModel, RigidBody, GRAVITY};
use serde::{Deserialize, Serialize};

crate::math::constant_struct! {
/// Gains of the cascaded controller. Per-axis arrays are `[x, y, z]` in the world frame
/// for position and `[roll, pitch, yaw]` (body axes) for attitude.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[repr(C)]
pub struct Gains<R = f32> {
    /// Position proportional gain (1/s²).
    pub kp_pos: [R; 3],
    /// Velocity (position derivative) gain (1/s).
    pub kd_pos: [R; 3],
    /// Position integral gain (1/s³); 0 disables the integral term.
    pub ki_pos: [R; 3],
    /// Anti-windup limit on the position error integral (m·s).
    pub i_limit: [R; 3],
    /// Attitude proportional gain (1/s²): `α = −kp_att ∘ e_R − kd_att ∘ ω`.
    pub kp_att: [R; 3],
    /// Body-rate gain (1/s).
    pub kd_att: [R; 3],
}
}

impl Gains<f32> {
    /// Checks that every gain is finite and non-negative.
    pub fn validate(&self, field: &str) -> Result<()> {
        let groups: [(&str, &[f32; 3]); 6] = [
            ("kp_pos", &self.kp_pos),
            ("kd_pos", &self.kd_pos),
            ("ki_pos", &self.ki_pos),
            ("i_limit", &self.i_limit),
            ("kp_att", &self.kp_att),
            ("kd_att", &self.kd_att),
        ];
        for (name, values) in groups {
            for (k, &v) in values.iter().enumerate() {
                check_finite(format_args!("{field}.{name}[{k}]"), v)?;
                check_non_negative(format_args!("{field}.{name}[{k}]"), v)?;
            }
        }
        Ok(())
    }
}

/// A setpoint: where a drone should be, with optional velocity and acceleration
/// feed-forward, and its heading.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Setpoint {
    /// Desired position, world frame (m).
    pub position: [f32; 3],
    /// Desired velocity, world frame (m/s).
    pub velocity: [f32; 3],
    /// Feed-forward acceleration, world frame (m/s²).
    pub acceleration: [f32; 3],
    /// Desired yaw (rad), rotation about world z.
    pub yaw: f32,
}

impl Setpoint {
    /// A setpoint at `position` (m; an array or e.g. a `glam::Vec3`) with heading `yaw`
    /// (rad), at rest.
    pub fn at(position: impl Into<[f32; 3]>, yaw: f32) -> Self {
        Setpoint { position: position.into(), yaw, ..Default::default() }
    }

    /// Checks that every component is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        for k in 0..3 {
            check_finite(format_args!("{field}.position[{k}]"), self.position[k])?;
            check_finite(format_args!("{field}.velocity[{k}]"), self.velocity[k])?;
            check_finite(format_args!("{field}.acceleration[{k}]"), self.acceleration[k])?;
        }
        check_finite(format_args!("{field}.yaw"), self.yaw)
    }

    /// The step's reference: the setpoint with `cos(ψ/2)`, `sin(ψ/2)` precomputed.
    pub fn reference(&self) -> Reference<f32> {
        let (s, c) = (0.5 * self.yaw as f64).sin_cos();
        Reference {
            pos: self.position,
            vel: self.velocity,
            acc: self.acceleration,
            yaw_cos_half: c as f32,
            yaw_sin_half: s as f32,
            jerk: [0.0; 3],
            snap: [0.0; 3],
            yaw_rate: 0.0,
            yaw_acc: 0.0,
        }
    }
}

crate::math::constant_struct! {
/// What the controller tracks at one instant (host/GPU layout for `R = f32`).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct Reference<R = f32> {
    /// Desired position, world frame (m).
    pub pos: [R; 3],
    /// Desired velocity, world frame (m/s).
    pub vel: [R; 3],
    /// Feed-forward acceleration, world frame (m/s²).
    pub acc: [R; 3],
    /// `cos(ψ_d / 2)`.
    pub yaw_cos_half: R,
    /// `sin(ψ_d / 2)`.
    pub yaw_sin_half: R,
    /// Feed-forward jerk, world frame (m/s³): body-rate feed-forward.
    pub jerk: [R; 3],
    /// Feed-forward snap, world frame (m/s⁴): angular-acceleration feed-forward.
    pub snap: [R; 3],
    /// Feed-forward yaw rate (rad/s).
    pub yaw_rate: R,
    /// Feed-forward yaw acceleration (rad/s²).
    pub yaw_acc: R,
}
}

impl Reference<f32> {
    /// The command of [`ControllerKind::Rate`](crate::batch::ControllerKind) packed into a
    /// reference (see [`rate_control`]): `pos` is `target`, which only the metrics read
    /// (the position error is measured against it), `vel` the body-rate command (rad/s,
    /// body frame), `acc = [0, 0, c]` with `c` the mass-normalized collective thrust
    /// (m/s²); the other fields are zero and the yaw is 0.
    pub fn rate_command(target: [f32; 3], collective: f32, rates: [f32; 3]) -> Self {
        Reference {
            pos: target,
            vel: rates,
            acc: [0.0, 0.0, collective],
            yaw_cos_half: 1.0,
            yaw_sin_half: 0.0,
            jerk: [0.0; 3],
            snap: [0.0; 3],
            yaw_rate: 0.0,
            yaw_acc: 0.0,
        }
    }
}

/// Result of one controller update.
#[derive(Clone, Copy, Debug)]
pub struct ControlOutput<R: Real> {
    /// Commanded rotor thrusts after clamping to `[thrust_min, thrust_max]` (N).
    pub thrusts: [R; 4],
    /// True where at least one rotor command was clamped.
    pub saturated: R::Mask,
    /// False where the controller produced a non-finite command (a diverging drone).
    pub finite: R::Mask,
    /// Updated position-error integral (m·s).
    pub pos_int: Vec3<R>,
}

/// Position loop: the desired acceleration
/// `f_d = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_d` (m/s²) and the updated, clamped
/// error integral.
#[inline(always)]
pub fn position_control<R: Real>(
    body: &RigidBody<R>,
    reference: &Reference<R>,
    gains: &Gains<R>,
    pos_int: Vec3<R>,
    dt_ctrl: R,
) -> (Vec3<R>, Vec3<R>) {
    let e_p = body.pos - Vec3::from_array(reference.pos);
    let e_v = body.vel - Vec3::from_array(reference.vel);
    let pos_int = e_p.mul_add(dt_ctrl, pos_int).clamp_abs(Vec3::from_array(gains.i_limit));
    let g = Vec3::new(R::zero(), R::zero(), R::splat(GRAVITY));
    let f_d = (-pos_int).mul_elem_add(
        Vec3::from_array(gains.ki_pos),
        (-e_v).mul_elem_add(Vec3::from_array(gains.kd_pos), (-e_p).mul_elem_add(Vec3::from_array(gains.kp_pos), g)),
    ) + Vec3::from_array(reference.acc);
    (f_d, pos_int)
}

/// Desired attitude from the desired thrust direction `z_d` (unit) and yaw:
/// `q_d = q_tilt ⊗ q_yaw`, where `q_tilt` is the shortest rotation taking `e3` to `z_d`,
/// `(e3 × z_d, 1 + e3·z_d) / ‖·‖ = (−z_y, z_x, 0, 1 + z_z) / sqrt(2 (1 + z_z))`, and
/// `q_yaw = (0, 0, sin(ψ/2), cos(ψ/2))`. For `z_d = −e3` the tilt is π about body x.
#[inline(always)]
pub fn desired_attitude<R: Real>(z_d: Vec3<R>, yaw_cos_half: R, yaw_sin_half: R) -> Quat<R> {
    let one_plus = R::one() + z_d.z;
    let upright = one_plus.gt(R::splat(1e-6));
    let safe = R::select(upright, one_plus, R::one());
    let inv = R::one() / (R::splat(2.0) * safe).sqrt();
    // The tilt (x, y, 0, w), times the yaw quaternion written out without the products
    // of their zero components (the same operations on the others, so the same bits as
    // the general product).
    let tx = R::select(upright, -z_d.y * inv, R::one());
    let ty = R::select(upright, z_d.x * inv, R::zero());
    let tw = R::select(upright, one_plus * inv, R::zero());
    let (c, s) = (yaw_cos_half, yaw_sin_half);
    Quat::new(ty.mul_add(s, tx * c), (-tx).mul_add(s, ty * c), tw * s, tw * c)
}

/// Attitude error on SO(3), `e_R = ½ vee(R_dᵀ R − Rᵀ R_d)`, computed from quaternions:
/// with `q_e = q_d* ⊗ q = (v, w)`, `e_R = 2 w v` (rad for small errors).
#[inline(always)]
pub fn attitude_error<R: Real>(quat: Quat<R>, quat_d: Quat<R>) -> Vec3<R> {
    let q_e = quat_d.conjugate().mul(quat);
    q_e.vector().scale(R::splat(2.0) * q_e.w)
}

/// Attitude loop with rate and angular-acceleration feed-forward (Lee et al. 2010):
/// `e_ω = ω − Rᵀ R_d ω_d`, `α = −K_P,τ e_R − K_D,τ e_ω − ω × (Rᵀ R_d ω_d) + Rᵀ R_d ω̇_d`,
/// then `τ = J α − (J ω) × ω` (N·m). `q_e = q_d* ⊗ q` (i.e. `R_dᵀ R`) rotates the desired
/// rates into the body frame. With `ω_d = ω̇_d = 0` this is `α = −K_P,τ e_R − K_D,τ ω`.
#[inline(always)]
pub fn attitude_control<R: Real>(
    e_r: Vec3<R>,
    q_e: Quat<R>,
    omega: Vec3<R>,
    omega_d: Vec3<R>,
    omega_dot_d: Vec3<R>,
    gains: &Gains<R>,
    model: &DroneModel<R>,
) -> Vec3<R> {
    let omega_r = q_e.rotate_inv(omega_d);
    let alpha = attitude_pd(e_r, omega - omega_r, gains) - omega.cross(omega_r) + q_e.rotate_inv(omega_dot_d);
    body_torque(alpha, omega, model)
}

/// [`attitude_control`] without body-rate and angular-acceleration feed-forward
/// (`ω_d = ω̇_d = 0`): `α = −K_P,τ e_R − K_D,τ ω`, `τ = J α − (J ω) × ω`.
#[inline(always)]
pub fn attitude_hold<R: Real>(e_r: Vec3<R>, omega: Vec3<R>, gains: &Gains<R>, model: &DroneModel<R>) -> Vec3<R> {
    body_torque(attitude_pd(e_r, omega, gains), omega, model)
}

/// The feedback term of both attitude laws, `−K_P,τ e_R − K_D,τ e_ω`: one function, so
/// that [`attitude_control`] with zero feed-forward (`e_ω = ω − 0`) computes
/// [`attitude_hold`]'s bits on every level, fused or not.
#[inline(always)]
fn attitude_pd<R: Real>(e_r: Vec3<R>, e_omega: Vec3<R>, gains: &Gains<R>) -> Vec3<R> {
    (-e_omega).mul_elem_add(Vec3::from_array(gains.kd_att), -e_r.mul_elem(Vec3::from_array(gains.kp_att)))
}

/// The body torque that gives angular acceleration `α` at body rates `ω`:
/// `τ = J α − (J ω) × ω` (N·m), the inverse of `J ω̇ = (J ω) × ω + τ`.
#[inline(always)]
pub fn body_torque<R: Real>(alpha: Vec3<R>, omega: Vec3<R>, model: &DroneModel<R>) -> Vec3<R> {
    let j = Vec3::from_array(model.inertia);
    alpha.mul_elem_add(j, -omega.mul_elem(j).cross(omega))
}

/// The flatness map ([`attitude_reference`]) of the specific force `f` with the
/// reference's jerk, snap and yaw (`ḟ ≈ j_ref`, `f̈ ≈ s_ref`).
#[inline(always)]
pub fn reference_attitude<R: Real>(f: Vec3<R>, reference: &Reference<R>) -> AttitudeReference<R> {
    let r = reference;
    attitude_reference(
        f,
        Vec3::from_array(r.jerk),
        Vec3::from_array(r.snap),
        r.yaw_cos_half,
        r.yaw_sin_half,
        r.yaw_rate,
        r.yaw_acc,
    )
}

/// The optional terms of [`cascaded_control`] that some drone of a lane group needs: the
/// drag feed-forward (a reference velocity) and the flatness map's rates (jerk, snap or
/// yaw derivatives). A group skips a term that is zero for every drone in it, as for a
/// setpoint. Decided once per reference ([`FeedForwardTerms::of`]: once per call for a
/// setpoint, on each control step along a trajectory), not at every step.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FeedForwardTerms {
    /// Some drone has a non-zero reference velocity.
    pub drag: bool,
    /// Some drone has a non-zero reference jerk, snap, yaw rate or yaw acceleration.
    pub rates: bool,
}

impl FeedForwardTerms {
    /// The terms `reference` (as the controller reads it) needs.
    #[inline(always)]
    pub fn of<R: Real>(reference: &Reference<R>) -> Self {
        let r = reference;
        let rates = [r.jerk[0], r.jerk[1], r.jerk[2], r.snap[0], r.snap[1], r.snap[2], r.yaw_rate, r.yaw_acc];
        FeedForwardTerms { drag: any_nonzero(r.vel), rates: any_nonzero(rates) }
    }
}

/// True if any element of any of `values` is non-zero: a lane group's test for
/// feed-forward terms that it can skip because they are zero for every drone in it.
#[inline(always)]
fn any_nonzero<R: Real, const N: usize>(values: [R; N]) -> bool {
    let mut nonzero = R::mask_splat(false);
    for v in values {
        nonzero = nonzero | v.abs().gt(R::zero());
    }
    R::any(nonzero)
}

/// Allocation: rotor thrusts `B⁻¹ [T, τ]`, clamped to the per-rotor limits. Returns the
/// clamped thrusts, whether any was clamped, and whether all were finite before clamping.
#[inline(always)]
pub fn allocate<R: Real>(thrust: R, torque: Vec3<R>, model: &DroneModel<R>) -> ([R; 4], R::Mask, R::Mask) {
    let raw = model.thrusts_from_wrench(thrust, torque.to_array());
    let mut saturated = R::mask_splat(false);
    let mut finite = R::mask_splat(true);
    let mut clamped = raw;
    crate::unroll!(4, |i| {
        saturated = saturated | raw[i].lt(model.thrust_min) | raw[i].gt(model.thrust_max);
        finite = finite & raw[i].is_finite();
        clamped[i] = raw[i].clamp(model.thrust_min, model.thrust_max);
    });
    (clamped, saturated, finite)
}

/// The whole cascaded controller: position loop, thrust `T = m f_d · (R e3)`, desired
/// attitude with body-rate and angular-acceleration feed-forward from the reference's
/// jerk and snap (the flatness map of [`attitude_reference`], applied to `f_d` with
/// `ḟ ≈ j_ref`, `f̈ ≈ s_ref`), SO(3) error, attitude loop, allocation with clamping.
///
/// `ff_drag` (0 or 1) adds the drag the reference velocity meets to the desired force,
/// `R (c ∘ Rᵀ v_d) / m` at the current attitude: with it, a drone following the
/// reference exactly needs no position error to overcome drag.
///
/// The terms that `terms` ([`FeedForwardTerms::of`] the reference) leaves out are not
/// computed: the drag feed-forward without a reference velocity, and the flatness map's
/// rates ([`attitude_hold`] instead of [`attitude_control`]) without jerk, snap and yaw
/// derivatives, as for a setpoint. The results are those of the whole formula (up to the
/// sign of a zero that no later operation reads), so a drone's trajectory does not
/// depend on its neighbours in the group.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn cascaded_control<R: Real>(
    body: &RigidBody<R>,
    reference: &Reference<R>,
    terms: FeedForwardTerms,
    gains: &Gains<R>,
    model: &DroneModel<R>,
    pos_int: Vec3<R>,
    dt_ctrl: R,
    ff_drag: R,
) -> ControlOutput<R> {
    let (f_d, pos_int) = position_control(body, reference, gains, pos_int, dt_ctrl);
    let q = body.quat;
    let r = reference;
    let f_d = if terms.drag {
        let drag = q.rotate(q.rotate_inv(Vec3::from_array(r.vel)).mul_elem(Vec3::from_array(model.drag)));
        drag.mul_add(model.inv_mass * ff_drag, f_d)
    } else {
        f_d
    };
    let thrust = model.mass * f_d.dot(q.body_z());
    let torque = if terms.rates {
        let att = reference_attitude(f_d, r);
        let q_e = att.quat.conjugate().mul(q);
        let e_r = q_e.vector().scale(R::splat(2.0) * q_e.w);
        attitude_control(e_r, q_e, body.omega, att.omega, att.omega_dot, gains, model)
    } else {
        let q_d = desired_attitude(thrust_direction(f_d).0, r.yaw_cos_half, r.yaw_sin_half);
        attitude_hold(attitude_error(q, q_d), body.omega, gains, model)
    };
    let (thrusts, saturated, finite) = allocate(thrust, torque, model);
    ControlOutput { thrusts, saturated, finite, pos_int }
}

/// Body-rate loop of [`ControllerKind::Rate`](crate::batch::ControllerKind): collective
/// thrust and body rates in, rotor thrusts out. The command is read from the reference
/// ([`Reference::rate_command`]): `vel` holds the body-rate command `ω_d` (rad/s, body
/// frame) and `acc[2]` the mass-normalized collective thrust `c` (m/s²). Then
/// `α = K_D,τ ∘ (ω_d − ω)`, `τ = J α − (J ω) × ω` (the attitude loop's inner rate term,
/// with its `kd_att` gains), `T = m c`, and allocation with clamping. The position-error
/// integral is left as it is.
#[inline(always)]
pub fn rate_control<R: Real>(
    body: &RigidBody<R>,
    command: &Reference<R>,
    gains: &Gains<R>,
    model: &DroneModel<R>,
    pos_int: Vec3<R>,
) -> ControlOutput<R> {
    let omega = body.omega;
    let alpha = (Vec3::from_array(command.vel) - omega).mul_elem(Vec3::from_array(gains.kd_att));
    let torque = body_torque(alpha, omega, model);
    let (thrusts, saturated, finite) = allocate(model.mass * command.acc[2], torque, model);
    ControlOutput { thrusts, saturated, finite, pos_int }
}

impl crate::model::presets::Preset {
    /// Default cascaded-controller gains of the preset (defined here, in the control
    /// layer, since the model layer knows no controller).
    pub fn gains(self) -> Gains {
        match self {
            Self::Crazyflie => Gains {
                kp_pos: [6.0, 6.0, 8.0],
                kd_pos: [4.0, 4.0, 5.0],
                ki_pos: [0.0; 3],
                i_limit: [1.0; 3],
                kp_att: [250.0, 250.0, 60.0],
                kd_att: [28.0, 28.0, 14.0],
            },
            Self::Hummingbird => Gains {
                kp_pos: [5.0, 5.0, 7.0],
                kd_pos: [4.0, 4.0, 4.5],
                ki_pos: [0.0; 3],
                i_limit: [1.0; 3],
                // Yaw authority is small (k_τ = 0.016 m): about 9 rad/s² at hover before a
                // rotor pair saturates, so the yaw loop is slow.
                kp_att: [200.0, 200.0, 6.0],
                kd_att: [25.0, 25.0, 5.0],
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn desired_attitude_points_body_z_along_z_d_with_yaw() {
        for &(zx, zy, zz, yaw) in
            &[(0.3f64, -0.2, 0.9, 0.7f64), (0.0, 0.0, 1.0, -2.0), (0.9, 0.1, -0.3, 1.0), (0.0, 0.0, -1.0, 0.4)]
        {
            let n = (zx * zx + zy * zy + zz * zz).sqrt();
            let z = Vec3::new(zx / n, zy / n, zz / n);
            let q = desired_attitude(z, (0.5 * yaw).cos(), (0.5 * yaw).sin());
            let bz = q.body_z();
            assert!((bz - z).norm() < 1e-12, "z_d {z:?} -> {bz:?}");
            assert!((q.norm_sq() - 1.0).abs() < 1e-12);
            if zz == 1.0 {
                // Upright: b1 = [cos ψ, sin ψ, 0].
                let b1 = q.rotate(Vec3::new(1.0, 0.0, 0.0));
                assert!((b1.x - yaw.cos()).abs() < 1e-12 && (b1.y - yaw.sin()).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn attitude_error_is_half_vee_of_rotation_difference() {
        let q = Quat::<f64>::from_axis_angle([0.2, 0.5, -0.3], 0.8);
        let qd = Quat::<f64>::from_axis_angle([-0.4, 0.1, 0.9], 0.5);
        let (r, rd) = (q.to_matrix(), qd.to_matrix());
        // M = Rd^T R - R^T Rd
        let m = |i: usize, j: usize| (0..3).map(|k| rd[k][i] * r[k][j] - r[k][i] * rd[k][j]).sum::<f64>();
        let vee = Vec3::new(m(2, 1), m(0, 2), m(1, 0)).scale(0.5);
        let e = attitude_error(q, qd);
        assert!((e - vee).norm() < 1e-12, "{e:?} vs {vee:?}");
    }
}
