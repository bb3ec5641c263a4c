//! Flatness-based cascaded controller of the planar drone (`docs/model.md`, "Planar
//! drone").
//!
//! ```text
//! f_d   = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_r          (m/s², e = state − reference)
//! T     = m f_d · y_b                                       (N; f_d is an acceleration)
//! e_θ   = θ − θ_d = atan2(f_d × y_b, f_d · y_b) ∈ [−π, π]    (θ_d = atan2(−f_d,x, f_d,y))
//! τ     = J (−K_P,τ e_θ − K_D,τ (ω − ω_r) + α_r)             (N·m)
//! [T1, T2] = clamp(B⁻¹ [T, τ], T_min, T_max)
//! ```
//!
//! `ω_r`, `α_r` are the flatness map of the reference's `(a_r, j_r, s_r)`
//! ([`planar_flat_feedforward`]): `ω_r = −(j_r·x_r)/c_r`,
//! `α_r = −(s_r·x_r + 2 (j_r·y_r) ω_r)/c_r`; a `+(…)` sign there would be wrong
//! (derivation in [`super::flatness`]). Under perfect tracking `θ_d = θ_r` and the
//! feed-forward is exact; a reference with `j = s = 0` turns it off. The attitude error
//! is computed from `f_d` and the body axis directly, so no `θ_d` and no explicit angle
//! wrapping are needed, and it is the true angle difference (not its sine), so large
//! errors are not under-corrected.

use super::angle::{atan2, sin_cos};
use super::{planar_flat_feedforward, PlanarBody, PlanarFeedforward, PlanarModel, PlanarWrench};
use crate::error::{check_finite, check_non_negative, Result};
use crate::math::Real;
use crate::model::GRAVITY;
use serde::{Deserialize, Serialize};

crate::math::constant_struct! {
/// Gains of the planar cascaded controller. Position arrays are `[x, y]`, world frame.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
#[repr(C)]
pub struct PlanarGains<R = f32> {
    /// Position proportional gain `K_p` (1/s²).
    pub kp_pos: [R; 2],
    /// Velocity gain `K_d` (1/s).
    pub kd_pos: [R; 2],
    /// Position integral gain `K_i` (1/s³); 0 disables the integral term.
    pub ki_pos: [R; 2],
    /// Anti-windup limit on each component of the position-error integral (m·s): the
    /// integral is clamped to `[−i_limit, i_limit]` after every update.
    pub i_limit: [R; 2],
    /// Attitude proportional gain `K_P,τ` (1/s²): `α = −K_P,τ e_θ − K_D,τ (ω − ω_r) + α_r`.
    pub kp_att: R,
    /// Body-rate gain `K_D,τ` (1/s).
    pub kd_att: R,
}
}

/// Number of `f32` in a [`PlanarGains`].
pub const PLANAR_GAINS_FLOATS: usize = 10;
const _: () = assert!(std::mem::size_of::<PlanarGains<f32>>() == PLANAR_GAINS_FLOATS * 4);

impl PlanarGains<f32> {
    /// Checks that every gain is finite and non-negative; `field` prefixes the names.
    pub fn validate(&self, field: &str) -> Result<()> {
        let pairs: [(&str, &[f32; 2]); 4] =
            [("kp_pos", &self.kp_pos), ("kd_pos", &self.kd_pos), ("ki_pos", &self.ki_pos), ("i_limit", &self.i_limit)];
        for (name, values) in pairs {
            for (k, &v) in values.iter().enumerate() {
                check_finite(format!("{field}.{name}[{k}]"), v)?;
                check_non_negative(format!("{field}.{name}[{k}]"), v)?;
            }
        }
        check_non_negative(format!("{field}.kp_att"), self.kp_att)?;
        check_non_negative(format!("{field}.kd_att"), self.kd_att)
    }

    /// The same gains in another precision.
    pub fn cast<R: Real>(&self) -> PlanarGains<R> {
        let c = |x: f32| R::splat(x as f64);
        PlanarGains {
            kp_pos: self.kp_pos.map(c),
            kd_pos: self.kd_pos.map(c),
            ki_pos: self.ki_pos.map(c),
            i_limit: self.i_limit.map(c),
            kp_att: c(self.kp_att),
            kd_att: c(self.kd_att),
        }
    }
}

crate::math::constant_struct! {
/// What the planar controller tracks at one instant: a sample of the flat output and its
/// derivatives, world frame (host/GPU layout for `R = f32`: `#[repr(C)]`, 10 `f32`s).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
#[repr(C)]
pub struct PlanarReference<R = f32> {
    /// Position (m).
    pub pos: [R; 2],
    /// Velocity (m/s).
    pub vel: [R; 2],
    /// Acceleration (m/s²), fed forward in the position loop.
    pub acc: [R; 2],
    /// Jerk (m/s³), fed forward through `ω_r`.
    pub jerk: [R; 2],
    /// Snap (m/s⁴), fed forward through `α_r`.
    pub snap: [R; 2],
}
}

/// Number of `f32` in a [`PlanarReference`].
pub const PLANAR_REFERENCE_FLOATS: usize = 10;
const _: () = assert!(std::mem::size_of::<PlanarReference<f32>>() == PLANAR_REFERENCE_FLOATS * 4);

impl PlanarReference<f32> {
    /// A setpoint at `pos` (m; an array or e.g. a `glam::Vec2`), at rest.
    pub fn at(pos: impl Into<[f32; 2]>) -> Self {
        PlanarReference { pos: pos.into(), ..Default::default() }
    }

    /// Checks that every component is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        for (name, v) in
            [("pos", self.pos), ("vel", self.vel), ("acc", self.acc), ("jerk", self.jerk), ("snap", self.snap)]
        {
            check_finite(format!("{field}.{name}[0]"), v[0])?;
            check_finite(format!("{field}.{name}[1]"), v[1])?;
        }
        Ok(())
    }
}

impl PlanarReference<f32> {
    /// The command of [`ControllerKind::Rate`](crate::batch::ControllerKind) packed into
    /// a reference (read by [`planar_rate_control`]): `target` is the position the
    /// metrics measure from (m), `collective` the mass-normalized collective thrust `c`
    /// (m/s², in `acc[1]`), `rate` the pitch-rate command `ω_d` (rad/s, in `vel[0]`).
    pub fn rate_command(target: [f32; 2], collective: f32, rate: f32) -> Self {
        PlanarReference { pos: target, vel: [rate, 0.0], acc: [0.0, collective], ..Default::default() }
    }
}

impl<R: Real> PlanarReference<R> {
    /// The same sample with the flatness feed-forward removed (`j = s = 0`, so
    /// `ω_r = α_r = 0`); position, velocity and acceleration are kept.
    #[inline(always)]
    pub fn without_flatness_feedforward(&self) -> Self {
        PlanarReference { jerk: [R::zero(); 2], snap: [R::zero(); 2], ..*self }
    }
}

/// Result of one planar controller update.
#[derive(Clone, Copy, Debug)]
pub struct PlanarControlOutput<R: Real> {
    /// Commanded rotor thrusts after clamping to `[thrust_min, thrust_max]` (N).
    pub thrusts: [R; 2],
    /// True where at least one rotor command was clamped.
    pub saturated: R::Mask,
    /// False where the controller produced a non-finite command.
    pub finite: R::Mask,
    /// Updated position-error integral (m·s).
    pub pos_int: [R; 2],
}

/// Position loop: the desired acceleration
/// `f_d = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_r` (m/s²) and the updated, clamped error
/// integral (m·s).
#[inline(always)]
pub fn planar_position_control<R: Real>(
    body: &PlanarBody<R>,
    reference: &PlanarReference<R>,
    gains: &PlanarGains<R>,
    pos_int: [R; 2],
    dt_ctrl: R,
) -> ([R; 2], [R; 2]) {
    let e_p = [body.pos[0] - reference.pos[0], body.pos[1] - reference.pos[1]];
    let e_v = [body.vel[0] - reference.vel[0], body.vel[1] - reference.vel[1]];
    let int = [
        (pos_int[0] + e_p[0] * dt_ctrl).clamp(-gains.i_limit[0], gains.i_limit[0]),
        (pos_int[1] + e_p[1] * dt_ctrl).clamp(-gains.i_limit[1], gains.i_limit[1]),
    ];
    let f_d = [
        -gains.kp_pos[0] * e_p[0] - gains.kd_pos[0] * e_v[0] - gains.ki_pos[0] * int[0] + reference.acc[0],
        R::splat(GRAVITY) - gains.kp_pos[1] * e_p[1] - gains.kd_pos[1] * e_v[1] - gains.ki_pos[1] * int[1]
            + reference.acc[1],
    ];
    (f_d, int)
}

/// Attitude error `e_θ = θ − θ_d` wrapped into `[−π, π]` (rad), with `θ_d` the attitude
/// whose body y points along `f_d`: `atan2(f_d × y_b, f_d · y_b)`, since
/// `f_d × y_b = ‖f_d‖ sin(θ − θ_d)` and `f_d · y_b = ‖f_d‖ cos(θ − θ_d)`. Zero for
/// `f_d = 0`. `y_b = [−sin θ, cos θ]` is the current body y axis.
#[inline(always)]
pub fn planar_attitude_error<R: Real>(f_d: [R; 2], y_b: [R; 2]) -> R {
    let cross = f_d[0] * y_b[1] - f_d[1] * y_b[0];
    let dot = f_d[0] * y_b[0] + f_d[1] * y_b[1];
    atan2(cross, dot)
}

/// Pitch-rate loop of [`ControllerKind::Rate`](crate::batch::ControllerKind): the
/// command packed by [`PlanarReference::rate_command`] (`vel[0]` = `ω_d` (rad/s),
/// `acc[1]` = `c` (m/s²)). `α = K_D,τ (ω_d − ω)`, `τ = J α` (no gyroscopic term in the
/// plane), `T = m c`, then allocation with clamping. The quadrotor's
/// [`rate_control`](crate::control::rate_control) in the plane; the error integral is
/// left as it is.
#[inline(always)]
pub fn planar_rate_control<R: Real>(
    body: &PlanarBody<R>,
    command: &PlanarReference<R>,
    gains: &PlanarGains<R>,
    model: &PlanarModel<R>,
    pos_int: [R; 2],
) -> PlanarControlOutput<R> {
    let alpha = gains.kd_att * (command.vel[0] - body.omega);
    let wrench = PlanarWrench { thrust: model.mass * command.acc[1], torque: model.inertia * alpha };
    let (thrusts, saturated, finite) = planar_allocate(&wrench, model);
    PlanarControlOutput { thrusts, saturated, finite, pos_int }
}

/// Attitude loop with flatness feed-forward: `τ = J (−K_P,τ e_θ − K_D,τ (ω − ω_r) + α_r)`
/// (N·m). In the plane `J ω̇ = τ` exactly, so no gyroscopic term.
#[inline(always)]
pub fn planar_attitude_control<R: Real>(
    e_theta: R,
    omega: R,
    ff: &PlanarFeedforward<R>,
    gains: &PlanarGains<R>,
    model: &PlanarModel<R>,
) -> R {
    model.inertia * (ff.alpha - gains.kp_att * e_theta - gains.kd_att * (omega - ff.omega))
}

/// Allocation: rotor thrusts `B⁻¹ [T, τ]`, clamped to the per-rotor limits.
/// Returns the clamped thrusts (N), whether any was clamped, and whether both were
/// finite before clamping.
#[inline(always)]
pub fn planar_allocate<R: Real>(wrench: &PlanarWrench<R>, model: &PlanarModel<R>) -> ([R; 2], R::Mask, R::Mask) {
    let raw = model.thrusts_from_wrench(wrench);
    let saturated = raw[0].lt(model.thrust_min)
        | raw[0].gt(model.thrust_max)
        | raw[1].lt(model.thrust_min)
        | raw[1].gt(model.thrust_max);
    let finite = raw[0].is_finite() & raw[1].is_finite();
    (
        [raw[0].clamp(model.thrust_min, model.thrust_max), raw[1].clamp(model.thrust_min, model.thrust_max)],
        saturated,
        finite,
    )
}

/// The whole planar controller: position loop, thrust projection
/// `T = m f_d · y_b`, attitude error, attitude loop with flatness feed-forward from the
/// reference, allocation with clamping.
#[inline(always)]
pub fn planar_control<R: Real>(
    body: &PlanarBody<R>,
    reference: &PlanarReference<R>,
    gains: &PlanarGains<R>,
    model: &PlanarModel<R>,
    pos_int: [R; 2],
    dt_ctrl: R,
) -> PlanarControlOutput<R> {
    let (f_d, pos_int) = planar_position_control(body, reference, gains, pos_int, dt_ctrl);
    let (s, c) = sin_cos(body.theta);
    let y_b = [-s, c];
    let thrust = model.mass * (f_d[0] * y_b[0] + f_d[1] * y_b[1]);
    let e_theta = planar_attitude_error(f_d, y_b);
    let ff = planar_flat_feedforward(reference.acc, reference.jerk, reference.snap);
    let torque = planar_attitude_control(e_theta, body.omega, &ff, gains, model);
    let (thrusts, saturated, finite) = planar_allocate(&PlanarWrench { thrust, torque }, model);
    PlanarControlOutput { thrusts, saturated, finite, pos_int }
}
