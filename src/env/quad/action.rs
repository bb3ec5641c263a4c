//! Actions in `[-1, 1]` to physical commands, per drone with its own parameters (the
//! maps are written out on [`ActionMode`]).

use super::config::{ActionLimits, ActionMode};
use crate::batch::{ControllerKind, FeedForward};
use crate::control::{Gains, Reference, Setpoint};
use crate::env::episode::quat_from_euler;
use crate::model::{DroneModel, GRAVITY};

/// The controller that runs an action mode.
pub fn controller(mode: ActionMode) -> ControllerKind {
    match mode {
        ActionMode::RotorThrusts => ControllerKind::Direct,
        ActionMode::Ctbr => ControllerKind::Rate,
        ActionMode::Attitude | ActionMode::Velocity | ActionMode::Position => ControllerKind::Cascaded,
    }
}

/// The feed-forward the modes need: the attitude mode passes its thrust vector as the
/// reference's acceleration; no mode sets jerk or snap.
pub const FEEDFORWARD: FeedForward = FeedForward::Acceleration;

/// The gains an action mode runs with: the attitude mode switches the position loop
/// off, the velocity mode its position and integral terms.
pub fn gains(mode: ActionMode, gains: Gains) -> Gains {
    match mode {
        ActionMode::Attitude => Gains { kp_pos: [0.0; 3], kd_pos: [0.0; 3], ki_pos: [0.0; 3], ..gains },
        ActionMode::Velocity => Gains { kp_pos: [0.0; 3], ki_pos: [0.0; 3], ..gains },
        _ => gains,
    }
}

/// Mass-normalized collective thrust of `a ∈ [-1, 1]` (m/s²): `(a + 1)/2 · 4 T_max / m`.
pub fn collective(a: f32, model: &DroneModel) -> f32 {
    0.5 * (a + 1.0) * 4.0 * model.thrust_max / model.mass
}

/// The action that holds drone `model` in hover under CTBR and attitude modes
/// (`c = g`), the inverse of [`collective`].
pub fn hover_collective_action(model: &DroneModel) -> f32 {
    2.0 * GRAVITY as f32 * model.mass / (4.0 * model.thrust_max) - 1.0
}

/// Rotor thrust `i` of `a ∈ [-1, 1]` (N).
pub fn rotor_thrust(a: f32, model: &DroneModel) -> f32 {
    model.thrust_min + 0.5 * (a + 1.0) * (model.thrust_max - model.thrust_min)
}

/// The reference a (clipped) action gives drone `model` whose task target is `target`
/// (the position the metrics measure from). Not used by [`ActionMode::RotorThrusts`].
#[inline]
pub fn reference(
    mode: ActionMode,
    a: &[f32],
    model: &DroneModel,
    limits: &ActionLimits,
    target: [f32; 3],
) -> Reference {
    match mode {
        ActionMode::Ctbr => Reference::rate_command(
            target,
            collective(a[0], model),
            std::array::from_fn(|k| a[k + 1] * limits.rates[k]),
        ),
        ActionMode::Attitude => {
            let c = collective(a[0], model);
            let yaw = a[3] * std::f32::consts::PI;
            let q = quat_from_euler(a[1] * limits.tilt, a[2] * limits.tilt, yaw);
            let (x, y, z, w) = (q[0], q[1], q[2], q[3]);
            // R e3 of the commanded attitude: the thrust direction.
            let z_d = [2.0 * (x * z + w * y), 2.0 * (y * z - w * x), 1.0 - 2.0 * (x * x + y * y)];
            let acc = [c * z_d[0], c * z_d[1], c * z_d[2] - GRAVITY as f32];
            Setpoint { position: target, velocity: [0.0; 3], acceleration: acc, yaw }.reference()
        }
        ActionMode::Velocity => {
            let velocity = std::array::from_fn(|k| a[k] * limits.velocity[k]);
            Setpoint { position: target, velocity, acceleration: [0.0; 3], yaw: 0.0 }.reference()
        }
        ActionMode::Position => {
            let position = std::array::from_fn(|k| target[k] + a[k] * limits.position);
            Setpoint::at(position, 0.0).reference()
        }
        ActionMode::RotorThrusts => Setpoint::at(target, 0.0).reference(),
    }
}
