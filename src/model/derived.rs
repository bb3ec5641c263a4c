//! [`DroneModel`]: what the step reads about one drone, precomputed once per batch
//! from [`QuadParams`], the time step and the drone's constant [`Disturbance`].

use super::{lag_factor, Disturbance, QuadParams};
use crate::error::Result;
use crate::math::{Lanes, Real};

crate::math::constant_struct! {
/// Per-drone constants of the step, derived from the physical parameters.
///
/// Generic so that the CPU backend can hold one value per lane (`DroneModel<Lanes>`);
/// `DroneModel<f32>` is the host (and GPU buffer) layout: `#[repr(C)]`, 55 `f32`s, no
/// padding.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct DroneModel<R = f32> {
    /// Mass (kg).
    pub mass: R,
    /// `1 / mass` (1/kg).
    pub inv_mass: R,
    /// Principal inertia (kg·m²), body axes.
    pub inertia: [R; 3],
    /// `1 / inertia` (1/(kg·m²)).
    pub inv_inertia: [R; 3],
    /// Linear body drag coefficients (N·s/m).
    pub drag: [R; 3],
    /// Actuation matrix `B`, row-major (`[T, τx, τy, τz] = B · thrusts`).
    pub mix: [R; 16],
    /// `B⁻¹`, row-major.
    pub mix_inv: [R; 16],
    /// Thrust coefficient `k_f` (N·s²/rad²).
    pub k_f: R,
    /// `1 / k_f`.
    pub inv_k_f: R,
    /// Per-rotor thrust limits (N).
    pub thrust_min: R,
    /// Per-rotor thrust limits (N).
    pub thrust_max: R,
    /// `e^{−dt/τ_up}`: rotor lag factor when spinning up.
    pub lag_up: R,
    /// `e^{−dt/τ_down}`: rotor lag factor when spinning down.
    pub lag_down: R,
    /// Constant external force, world frame (N).
    pub ext_force: [R; 3],
    /// Constant external torque, body frame (N·m).
    pub ext_torque: [R; 3],
}
}

/// Number of `f32` in a [`DroneModel`].
pub const DRONE_MODEL_FLOATS: usize = 55;
const _: () = assert!(std::mem::size_of::<DroneModel<f32>>() == DRONE_MODEL_FLOATS * 4);

impl DroneModel<f32> {
    /// Derives the step constants for time step `dt` (s). `field` names the parameter set
    /// in errors.
    pub fn new(params: &QuadParams, disturbance: &Disturbance, dt: f32, field: &str) -> Result<Self> {
        params.validate(field)?;
        let mixer = params.mixer_named(field)?;
        let flat = |m: &[[f64; 4]; 4]| -> [f32; 16] { std::array::from_fn(|k| m[k / 4][k % 4] as f32) };
        Ok(DroneModel {
            mass: params.mass,
            inv_mass: 1.0 / params.mass,
            inertia: params.inertia,
            inv_inertia: params.inertia.map(|j| 1.0 / j),
            drag: params.drag,
            mix: flat(&mixer.matrix),
            mix_inv: flat(&mixer.inverse),
            k_f: params.thrust_coeff,
            inv_k_f: 1.0 / params.thrust_coeff,
            thrust_min: params.thrust_min,
            thrust_max: params.thrust_max,
            lag_up: lag_factor(params.tau_up, dt),
            lag_down: lag_factor(params.tau_down, dt),
            ext_force: disturbance.force,
            ext_torque: disturbance.torque,
        })
    }
}

impl DroneModel<Lanes> {}

impl<R: Real> DroneModel<R> {
    /// `B · thrusts`: collective thrust (N) and body torque (N·m) of four rotor thrusts.
    #[inline(always)]
    pub fn wrench_from_thrusts(&self, t: [R; 4]) -> (R, [R; 3]) {
        let b = &self.mix;
        // Products and sums, not fused: a fused multiply-add would keep the rounding
        // error of one rotor's torque where an opposite rotor's equal torque cancels it,
        // and a symmetric drone at hover would feel a spurious torque.
        (
            b[0] * t[0] + b[1] * t[1] + b[2] * t[2] + b[3] * t[3],
            [
                b[4] * t[0] + b[5] * t[1] + b[6] * t[2] + b[7] * t[3],
                b[8] * t[0] + b[9] * t[1] + b[10] * t[2] + b[11] * t[3],
                b[12] * t[0] + b[13] * t[1] + b[14] * t[2] + b[15] * t[3],
            ],
        )
    }

    /// `B⁻¹ · [T, τ]`: rotor thrusts (N) for a wrench, before clamping.
    #[inline(always)]
    pub fn thrusts_from_wrench(&self, thrust: R, torque: [R; 3]) -> [R; 4] {
        let b = &self.mix_inv;
        let [tx, ty, tz] = torque;
        let u = [thrust, tx, ty, tz];
        [row4(b, 0, u), row4(b, 4, u), row4(b, 8, u), row4(b, 12, u)]
    }
}

/// Row `r / 4` of the row-major 4×4 matrix `m` (`m[r..r + 4]`) times `u`, summed from the
/// first column on with [`Real::mul_add`].
#[inline(always)]
fn row4<R: Real>(m: &[R; 16], r: usize, u: [R; 4]) -> R {
    m[r + 3].mul_add(u[3], m[r + 2].mul_add(u[2], m[r + 1].mul_add(u[1], m[r] * u[0])))
}
