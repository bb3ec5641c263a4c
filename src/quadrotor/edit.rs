//! Changing a quadrotor batch between calls, as a learning loop does: the references the
//! controller reads (setpoints, or packed rate commands), marking only them, so the GPU
//! backend uploads only those and the CPU backend lays out only them again. The edits
//! every vehicle has (parameters, reset, hold) are `sim/edit.rs`'s.

use super::Sim;
use crate::control::Reference;
use crate::error::Result;

impl Sim {
    /// Replaces the references every drone's controller reads: 1 (shared) or one per
    /// drone, e.g. [`Setpoint::reference`](crate::Setpoint::reference)s, or under
    /// [`ControllerKind::Rate`](crate::ControllerKind) the packed commands of
    /// [`Reference::rate_command`]. Every component must be finite. Ignored while flying
    /// trajectories. On the GPU backend only the references are uploaded again.
    pub fn set_references(&mut self, references: &[Reference]) -> Result<()> {
        crate::sim::edit::check_references(references, self.batch().drones, reference_words, Reference::FIELDS)?;
        let refs = &mut self.batch_mut().constants.refs;
        refs.clear();
        refs.extend_from_slice(references);
        self.batch_mut().touch_constants(super::REFERENCES);
        Ok(())
    }
}

/// The 19 words of a reference, in field order (the order of `Reference::FIELDS`).
fn reference_words(r: &Reference) -> [f32; 19] {
    let mut w = [0.0; 19];
    w[0..3].copy_from_slice(&r.pos);
    w[3..6].copy_from_slice(&r.vel);
    w[6..9].copy_from_slice(&r.acc);
    w[9] = r.yaw_cos_half;
    w[10] = r.yaw_sin_half;
    w[11..14].copy_from_slice(&r.jerk);
    w[14..17].copy_from_slice(&r.snap);
    w[17] = r.yaw_rate;
    w[18] = r.yaw_acc;
    w
}
