//! Changing a planar batch's references between calls, as a learning loop does every
//! step (setpoints, or the packed commands of the pitch-rate loop), marking only them,
//! so the GPU backend uploads only those and the CPU backend lays out only them again.
//! The edits every vehicle has (parameters, reset, hold) are `sim/edit.rs`'s.

use super::{PlanarReference, PlanarSim};
use crate::batch::BatchVehicle;
use crate::error::Result;

impl PlanarSim {
    /// Replaces the references every drone's controller reads: 1 (shared) or one per
    /// drone, e.g. [`PlanarReference::at`] setpoints, or under
    /// [`ControllerKind::Rate`](crate::ControllerKind) the packed commands of
    /// [`PlanarReference::rate_command`]. Every component must be finite (the error names
    /// the first one that is not, e.g. `references[3].vel[0]`). Ignored while flying
    /// trajectories. [`Sim::set_setpoints`](crate::sim::Sim::set_setpoints) does the
    /// same with per-drone field names prepared for every drone; this is the per-step
    /// path. On the GPU backend only the references are uploaded again.
    pub fn set_references(&mut self, references: &[PlanarReference]) -> Result<()> {
        crate::sim::edit::check_references(references, self.drones(), reference_words, PlanarReference::FIELDS)?;
        let refs = &mut self.batch_mut().constants.refs;
        refs.clear();
        refs.extend_from_slice(references);
        self.batch_mut().touch_constants(<super::Planar as BatchVehicle>::REFERENCE_ARRAY);
        Ok(())
    }

    /// Every drone's reference slot and every model (1 or one per drone), for a caller
    /// that writes the next call's references in place (the vectorized environment, from
    /// clipped finite actions): shared references become one per drone, and the
    /// references are marked as changed, as by [`PlanarSim::set_references`]. Nothing
    /// checks what is written; a non-finite reference makes only its drone diverge.
    pub(crate) fn references_in_place(&mut self) -> (&mut [PlanarReference], &[super::PlanarModel]) {
        let n = self.drones();
        let batch = self.batch_mut();
        batch.touch_constants(<super::Planar as BatchVehicle>::REFERENCE_ARRAY);
        let c = &mut batch.constants;
        if c.refs.len() != n {
            let shared = c.refs.first().copied().unwrap_or_default();
            c.refs = vec![shared; n];
        }
        (&mut c.refs, &c.models)
    }
}

/// The 10 words of a planar reference, in field order (`PlanarReference::FIELDS`).
fn reference_words(r: &PlanarReference) -> [f32; 10] {
    let [p, v, a, j, s] = [r.pos, r.vel, r.acc, r.jerk, r.snap];
    [p[0], p[1], v[0], v[1], a[0], a[1], j[0], j[1], s[0], s[1]]
}
