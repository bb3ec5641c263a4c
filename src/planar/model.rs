//! [`PlanarModel`]: what the planar step reads about one drone, precomputed once per
//! batch; and the actuation matrix.
//!
//! # Actuation, derived
//!
//! Rotor `i` sits at `r_i = s_i d x_b` (`s_1 = −1`, `s_2 = +1`, `d` the arm) and pushes
//! with `F_i = T_i y_b`. The torque about the plane normal is the z component of
//! `r_i × F_i = s_i d T_i (x_b × y_b)`, and `x_b × y_b = cos²θ + sin²θ = +1`, so
//!
//! ```text
//! [T]   [ 1   1] [T1]          [T1]   1   [d  −1] [T]
//! [τ] = [−d   d] [T2],   B⁻¹:  [T2] = —— [d   1] [τ]
//!                                       2d
//! ```
//!
//! i.e. `τ = d (T2 − T1)`. A positive `τ` turns the drone
//! counter-clockwise (`θ` grows, body y tilts towards −x), tested by simulation.

use super::{PlanarDisturbance, PlanarParams, PlanarWrench};
use crate::error::{check_positive, Result};
use crate::math::{Lanes, Real};
use crate::model::lag_factor;

/// The actuation matrix `B` (`[T, τ] = B [T1, T2]`), rows `[T; τ]`.
pub fn actuation_matrix(arm: f64) -> [[f64; 2]; 2] {
    [[1.0, 1.0], [-arm, arm]]
}

/// `B⁻¹ = [[1/2, −1/(2d)], [1/2, 1/(2d)]]` (`[T1, T2] = B⁻¹ [T, τ]`).
pub fn actuation_inverse(arm: f64) -> [[f64; 2]; 2] {
    [[0.5, -0.5 / arm], [0.5, 0.5 / arm]]
}

crate::math::constant_struct! {
/// Per-drone constants of the planar step, derived from [`PlanarParams`], the time step
/// and the constant [`PlanarDisturbance`].
///
/// Generic so that a CPU loop can hold one value per lane (`PlanarModel<Lanes>`);
/// `PlanarModel<f32>` is the host (and GPU buffer) layout: `#[repr(C)]`, 15 `f32`s, no
/// padding (every field has 4-byte alignment in WGSL too).
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct PlanarModel<R = f32> {
    /// Mass (kg).
    pub mass: R,
    /// `1 / mass` (1/kg).
    pub inv_mass: R,
    /// Moment of inertia (kg·m²).
    pub inertia: R,
    /// `1 / inertia` (1/(kg·m²)).
    pub inv_inertia: R,
    /// Arm length `d` (m).
    pub arm: R,
    /// `1 / (2 d)` (1/m), the torque column of `B⁻¹`.
    pub inv_two_arm: R,
    /// Linear drag along body x, y (N·s/m).
    pub drag: [R; 2],
    /// Smallest per-rotor thrust (N).
    pub thrust_min: R,
    /// Largest per-rotor thrust (N).
    pub thrust_max: R,
    /// `e^{−dt/τ_up}`: thrust lag factor when the thrust rises.
    pub lag_up: R,
    /// `e^{−dt/τ_down}`: thrust lag factor when the thrust falls.
    pub lag_down: R,
    /// Constant external force, world frame (N).
    pub ext_force: [R; 2],
    /// Constant external torque (N·m).
    pub ext_torque: R,
}
}

/// Number of `f32` in a [`PlanarModel`].
pub const PLANAR_MODEL_FLOATS: usize = 15;
const _: () = assert!(std::mem::size_of::<PlanarModel<f32>>() == PLANAR_MODEL_FLOATS * 4);

impl PlanarModel<f32> {
    /// Derives the step constants for time step `dt` (s). `field` names the parameter set
    /// in errors.
    pub fn new(params: &PlanarParams, disturbance: &PlanarDisturbance, dt: f32, field: &str) -> Result<Self> {
        params.validate(field)?;
        disturbance.validate(&format!("{field}.disturbance"))?;
        check_positive("config.dt", dt)?;
        let m = params.mass as f64;
        let j = params.inertia as f64;
        let d = params.arm as f64;
        Ok(PlanarModel {
            mass: params.mass,
            inv_mass: (1.0 / m) as f32,
            inertia: params.inertia,
            inv_inertia: (1.0 / j) as f32,
            arm: params.arm,
            inv_two_arm: (0.5 / d) as f32,
            drag: params.drag,
            thrust_min: params.thrust_min,
            thrust_max: params.thrust_max,
            lag_up: lag_factor(params.tau_up, dt),
            lag_down: lag_factor(params.tau_down, dt),
            ext_force: disturbance.force,
            ext_torque: disturbance.torque,
        })
    }

    /// The same constants in another precision (e.g. `f64` for host checks).
    pub fn cast<R: Real>(&self) -> PlanarModel<R> {
        let c = |x: f32| R::splat(x as f64);
        PlanarModel {
            mass: c(self.mass),
            inv_mass: c(self.inv_mass),
            inertia: c(self.inertia),
            inv_inertia: c(self.inv_inertia),
            arm: c(self.arm),
            inv_two_arm: c(self.inv_two_arm),
            drag: self.drag.map(c),
            thrust_min: c(self.thrust_min),
            thrust_max: c(self.thrust_max),
            lag_up: c(self.lag_up),
            lag_down: c(self.lag_down),
            ext_force: self.ext_force.map(c),
            ext_torque: c(self.ext_torque),
        }
    }
}

impl PlanarModel<Lanes> {}

impl<R: Real> PlanarModel<R> {
    /// `B · [T1, T2]`: `T = T1 + T2` (N), `τ = d (T2 − T1)` (N·m).
    #[inline(always)]
    pub fn wrench_from_thrusts(&self, t: [R; 2]) -> PlanarWrench<R> {
        PlanarWrench { thrust: t[0] + t[1], torque: self.arm * (t[1] - t[0]) }
    }

    /// `B⁻¹ · [T, τ]`: rotor thrusts (N) `T1 = T/2 − τ/(2d)`, `T2 = T/2 + τ/(2d)`, before
    /// clamping.
    #[inline(always)]
    pub fn thrusts_from_wrench(&self, w: &PlanarWrench<R>) -> [R; 2] {
        let half = w.thrust * R::splat(0.5);
        let diff = w.torque * self.inv_two_arm;
        [half - diff, half + diff]
    }
}
