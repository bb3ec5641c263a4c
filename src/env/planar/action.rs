//! Planar actions in `[-1, 1]` to physical commands, per drone with its own parameters
//! (the maps are written out on [`PlanarActionMode`]).

use super::config::{PlanarActionLimits, PlanarActionMode};
use crate::batch::ControllerKind;
use crate::model::GRAVITY;
use crate::planar::{PlanarGains, PlanarModel, PlanarReference};

/// The controller that runs a planar action mode.
pub fn planar_controller(mode: PlanarActionMode) -> ControllerKind {
    match mode {
        PlanarActionMode::RotorThrusts => ControllerKind::Direct,
        PlanarActionMode::Ctbr => ControllerKind::Rate,
        PlanarActionMode::Attitude | PlanarActionMode::Velocity | PlanarActionMode::Position => {
            ControllerKind::Cascaded
        }
    }
}

/// The gains a planar action mode runs with: the attitude mode switches the position
/// loop off, the velocity mode its position and integral terms.
pub fn planar_gains(mode: PlanarActionMode, gains: PlanarGains) -> PlanarGains {
    match mode {
        PlanarActionMode::Attitude => PlanarGains { kp_pos: [0.0; 2], kd_pos: [0.0; 2], ki_pos: [0.0; 2], ..gains },
        PlanarActionMode::Velocity => PlanarGains { kp_pos: [0.0; 2], ki_pos: [0.0; 2], ..gains },
        _ => gains,
    }
}

/// Mass-normalized collective thrust of `a ∈ [-1, 1]` (m/s²): `(a + 1)/2 · 2 T_max / m`.
pub fn planar_collective(a: f32, model: &PlanarModel) -> f32 {
    0.5 * (a + 1.0) * 2.0 * model.thrust_max / model.mass
}

/// The action that holds drone `model` in hover under the CTBR and attitude modes
/// (`c = g`), the inverse of [`planar_collective`].
pub fn planar_hover_collective_action(model: &PlanarModel) -> f32 {
    2.0 * GRAVITY as f32 * model.mass / (2.0 * model.thrust_max) - 1.0
}

/// Rotor thrust of `a ∈ [-1, 1]` (N).
pub fn planar_rotor_thrust(a: f32, model: &PlanarModel) -> f32 {
    model.thrust_min + 0.5 * (a + 1.0) * (model.thrust_max - model.thrust_min)
}

/// The reference a (clipped) action gives drone `model` whose task target is `target`
/// (x, y). Not used by [`PlanarActionMode::RotorThrusts`].
#[inline]
pub fn planar_reference(
    mode: PlanarActionMode,
    a: &[f32],
    model: &PlanarModel,
    limits: &PlanarActionLimits,
    target: [f32; 2],
) -> PlanarReference {
    match mode {
        PlanarActionMode::Ctbr => {
            PlanarReference::rate_command(target, planar_collective(a[0], model), a[1] * limits.rate)
        }
        PlanarActionMode::Attitude => {
            // f_d = g e_y + a_ref = c y_d: thrust c along the commanded body y axis
            // y_d = [−sin θ_d, cos θ_d].
            let c = planar_collective(a[0], model);
            let (s, co) = (a[1] * limits.tilt).sin_cos();
            let acc = [-c * s, c * co - GRAVITY as f32];
            PlanarReference { pos: target, acc, ..Default::default() }
        }
        PlanarActionMode::Velocity => PlanarReference {
            pos: target,
            vel: [a[0] * limits.velocity[0], a[1] * limits.velocity[1]],
            ..Default::default()
        },
        PlanarActionMode::Position => {
            PlanarReference::at([target[0] + a[0] * limits.position, target[1] + a[1] * limits.position])
        }
        PlanarActionMode::RotorThrusts => PlanarReference::at(target),
    }
}
