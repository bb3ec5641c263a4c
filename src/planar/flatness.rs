//! Differential flatness of the planar drone (`docs/model.md`, "Planar drone"): the map
//! from the flat output `p(t)` and its derivatives `(p, v, a, j, s)` to the state and inputs
//! `(p, v, θ, ω, T, τ)`, and back.
//!
//! # Derivation
//!
//! With `c = T/m` (mass-normalized thrust, m/s²) the dynamics read `a − g⃗ = c y_b`, and
//! the body axes turn as `ẋ_b = ω y_b`, `ẏ_b = −ω x_b` (differentiate `x_b`, `y_b`).
//! Then
//!
//! 1. `f = a − g⃗`: `c = ‖f‖`, `y_b = f / c`, `θ = atan2(−f_x, f_y)`, `T = m c`.
//! 2. `j = ḟ = ċ y_b − c ω x_b`, so `ċ = j·y_b` and **`ω = −(j·x_b) / c`**.
//! 3. `s = j̇ = (c̈ − c ω²) y_b − (2 ċ ω + c α) x_b`, so `c̈ = s·y_b + c ω²` and
//!    **`α = −(s·x_b + 2 (j·y_b) ω) / c`**, `τ = J α`.
//!
//! The torque is `J α` (dividing by the mass-normalized `c` gives an angular
//! acceleration, not a torque), and the minus sign matters: a feed-forward
//! `+(s·x_b + 2 (j·y_b) ω)/c` reverses the angular acceleration. The round-trip test in
//! `tests/planar/flatness.rs` (flat → inputs → integrate → flat) fails with that sign. The
//! form `θ = −arctan(f_x/f_y)` is only right for `f_y > 0`; `atan2` is used here.
//!
//! The map is singular where `a = g⃗` (free fall: no thrust direction); below
//! [`MIN_THRUST_ACC`] the feed-forward is zero and the host map returns an error.

use super::{PlanarBody, PlanarReference};
use crate::error::{check_positive, Error, Result};
use crate::math::Real;
use crate::model::GRAVITY;

/// Smallest `‖a − g⃗‖` (m/s²) for which the flatness map is evaluated.
pub const MIN_THRUST_ACC: f64 = 1e-3;

/// The attitude, body rate and angular acceleration that fly a flat-output sample
/// exactly (steps 1–3 of the derivation in the module docs), for the controller's
/// feed-forward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarFeedforward<R> {
    /// `sin θ` of the flat attitude.
    pub sin: R,
    /// `cos θ` of the flat attitude.
    pub cos: R,
    /// Mass-normalized thrust `c = ‖a − g⃗‖` (m/s²).
    pub thrust_acc: R,
    /// `ċ = j·y_b` (m/s³).
    pub thrust_acc_rate: R,
    /// `c̈ = s·y_b + c ω²` (m/s⁴).
    pub thrust_acc_accel: R,
    /// `ω = −(j·x_b) / c` (rad/s).
    pub omega: R,
    /// `α = −(s·x_b + 2 (j·y_b) ω) / c` (rad/s²).
    pub alpha: R,
}

/// The planar flatness map at one sample of acceleration (m/s²), jerk (m/s³) and
/// snap (m/s⁴), world frame; generic, branch-free, no trigonometry.
///
/// Where `‖a − g⃗‖ <` [`MIN_THRUST_ACC`] the attitude is upright and `ω = α = 0`. With
/// `j = s = 0` (a setpoint, or feed-forward off) `ω = α = 0` exactly.
#[inline(always)]
pub fn planar_flat_feedforward<R: Real>(acc: [R; 2], jerk: [R; 2], snap: [R; 2]) -> PlanarFeedforward<R> {
    let f = [acc[0], acc[1] + R::splat(GRAVITY)];
    let c = (f[0] * f[0] + f[1] * f[1]).sqrt();
    let valid = c.gt(R::splat(MIN_THRUST_ACC));
    let inv_c = R::one() / R::select(valid, c, R::one());
    // y_b = f / c = [−sin θ, cos θ]; x_b = [cos θ, sin θ].
    let sin = R::select(valid, -f[0] * inv_c, R::zero());
    let cos = R::select(valid, f[1] * inv_c, R::one());
    let j_x = jerk[0] * cos + jerk[1] * sin;
    let j_y = -jerk[0] * sin + jerk[1] * cos;
    let s_x = snap[0] * cos + snap[1] * sin;
    let s_y = -snap[0] * sin + snap[1] * cos;
    let omega = R::select(valid, -j_x * inv_c, R::zero());
    let alpha = R::select(valid, -(s_x + R::splat(2.0) * j_y * omega) * inv_c, R::zero());
    PlanarFeedforward {
        sin,
        cos,
        thrust_acc: c,
        thrust_acc_rate: j_y,
        thrust_acc_accel: s_y + c * omega * omega,
        omega,
        alpha,
    }
}

/// State and inputs of the planar drone that realize a flat-output sample (host, `f64`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarFlatState {
    /// `(p, v, θ, ω)`: position (m), velocity (m/s), attitude (rad, in `(−π, π]`), body
    /// rate (rad/s).
    pub body: PlanarBody<f64>,
    /// Angular acceleration `θ̈` (rad/s²).
    pub alpha: f64,
    /// Collective thrust `T = m ‖a − g⃗‖` (N).
    pub thrust: f64,
    /// `Ṫ` (N/s).
    pub thrust_rate: f64,
    /// `T̈` (N/s²).
    pub thrust_accel: f64,
    /// Torque `τ = J α` (N·m).
    pub torque: f64,
}

fn check_vec(field: &str, name: &str, v: [f64; 2]) -> Result<()> {
    for (k, &x) in v.iter().enumerate() {
        if !x.is_finite() {
            return Err(Error::invalid(format!("{field}.{name}[{k}]"), x, "a finite number"));
        }
    }
    Ok(())
}

/// Flat output `(p, v, a, j, s)` → `(p, v, θ, ω, T, τ)`, host version:
/// mass `m` (kg), inertia `J` (kg·m²).
///
/// Errors: a non-finite input, `m` or `J` not positive, or `‖a − g⃗‖ <`
/// [`MIN_THRUST_ACC`] (free fall: the thrust direction is undefined).
pub fn flat_to_state(flat: &PlanarReference<f64>, mass: f64, inertia: f64) -> Result<PlanarFlatState> {
    check_positive("mass", mass as f32)?;
    check_positive("inertia", inertia as f32)?;
    for (name, v) in [("pos", flat.pos), ("vel", flat.vel), ("acc", flat.acc), ("jerk", flat.jerk), ("snap", flat.snap)]
    {
        check_vec("flat", name, v)?;
    }
    let c = (flat.acc[0] * flat.acc[0] + (flat.acc[1] + GRAVITY).powi(2)).sqrt();
    if c <= MIN_THRUST_ACC {
        return Err(Error::invalid(
            "flat.acc",
            format!("[{}, {}]", flat.acc[0], flat.acc[1]),
            format!("an acceleration with ‖a − g⃗‖ > {MIN_THRUST_ACC} m/s² (free fall has no thrust direction)"),
        ));
    }
    let ff = planar_flat_feedforward(flat.acc, flat.jerk, flat.snap);
    Ok(PlanarFlatState {
        body: PlanarBody { pos: flat.pos, vel: flat.vel, theta: ff.sin.atan2(ff.cos), omega: ff.omega },
        alpha: ff.alpha,
        thrust: mass * ff.thrust_acc,
        thrust_rate: mass * ff.thrust_acc_rate,
        thrust_accel: mass * ff.thrust_acc_accel,
        torque: inertia * ff.alpha,
    })
}

/// `(p, v, θ, ω, T, Ṫ, T̈, τ)` → flat output `(p, v, a, j, s)`, the inverse of
/// [`flat_to_state`] (host, `f64`): `a = g⃗ + c y_b`, `j = ċ y_b − c ω x_b`,
/// `s = (c̈ − c ω²) y_b − (2 ċ ω + c α) x_b` with `c = T/m` and `α = τ/J` (the `alpha`
/// field is not read: the inverse goes through the input `τ`).
pub fn state_to_flat(state: &PlanarFlatState, mass: f64, inertia: f64) -> PlanarReference<f64> {
    let (s, c_th) = state.body.theta.sin_cos();
    let (x_b, y_b) = ([c_th, s], [-s, c_th]);
    let w = state.body.omega;
    let c = state.thrust / mass;
    let c_dot = state.thrust_rate / mass;
    let c_ddot = state.thrust_accel / mass;
    let alpha = state.torque / inertia;
    let comb = |ky: f64, kx: f64| [ky * y_b[0] + kx * x_b[0], ky * y_b[1] + kx * x_b[1]];
    let acc = comb(c, 0.0);
    PlanarReference {
        pos: state.body.pos,
        vel: state.body.vel,
        acc: [acc[0], acc[1] - GRAVITY],
        jerk: comb(c_dot, -c * w),
        snap: comb(c_ddot - c * w * w, -(2.0 * c_dot * w + c * alpha)),
    }
}
