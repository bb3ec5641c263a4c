//! Changing one drone of a batch between calls, as a learning loop does, for every
//! vehicle: new physical parameters (domain randomization at reset), a restart from a
//! given state (a reset), and holding a drone where it is. Each marks only what it
//! changed, so the GPU backend uploads only that and the CPU backend lays out only the
//! constant arrays that moved.

use super::{Sim, Vehicle};
use crate::batch::{RowEdit, Validate};
use crate::error::{Error, Result};

/// Checks a replacement of a batch's references, as a learning loop sends every step: 1
/// or `drones` of them, every word finite. `words` gives a reference's `f32`s in field
/// order, `fields` its `FIELDS` table (name, byte offset, byte size); the error names the
/// first non-finite word, e.g. `references[3].vel[1]`. No string is built unless one is
/// bad.
pub(crate) fn check_references<T, const W: usize>(
    references: &[T],
    drones: usize,
    words: impl Fn(&T) -> [f32; W],
    fields: &[(&'static str, usize, usize)],
) -> Result<()> {
    if references.len() != 1 && references.len() != drones {
        return Err(Error::Length { field: "references".into(), got: references.len(), expected: drones });
    }
    for (i, r) in references.iter().enumerate() {
        let w = words(r);
        if let Some(k) = w.iter().position(|x| !x.is_finite()) {
            let byte = 4 * k;
            let (name, offset, size) = fields.iter().rev().find(|f| f.1 <= byte).copied().unwrap_or(("?", 0, 4));
            let name = if size > 4 { format!("{name}[{}]", (byte - offset) / 4) } else { name.to_string() };
            return Err(Error::invalid(format!("references[{i}].{name}"), w[k], "a finite value"));
        }
    }
    Ok(())
}

impl<V: Vehicle> Sim<V> {
    /// Checks that `i` names a drone of the batch.
    fn check_drone(&self, i: usize) -> Result<()> {
        let n = self.batch.drones;
        if i >= n {
            return Err(Error::invalid("drone", i, format!("an index below {n}")));
        }
        Ok(())
    }

    /// Gives drone `i` new physical parameters and constant disturbance (e.g. drawn at a
    /// reset for domain randomization), validated like the builder's (errors name
    /// `params[i]`). A shared model array becomes per drone. The drone's state is left as
    /// it is; a quadrotor's LQR gains are not redesigned. On the GPU backend the models
    /// are uploaded again before the next step.
    pub fn set_drone_params(&mut self, i: usize, params: &V::Params, disturbance: &V::Disturbance) -> Result<()> {
        self.check_drone(i)?;
        let n = self.batch.drones;
        let model = V::model(params, disturbance, self.batch.config.dt, &format!("params[{i}]"))?;
        let models = V::models_mut(&mut self.batch.constants);
        if models.len() != n {
            let shared = models[0];
            models.resize(n, shared);
        }
        models[i] = model;
        self.batch.touch_constants(V::MODEL_ARRAY);
        Ok(())
    }

    /// Restarts drone `i` from `initial` (rotors at hover, error integral zero, the gust
    /// process restarted from its stationary draw; a quadrotor's attitude normalized),
    /// with status [`Running`](crate::Status::Running) and its metrics zeroed; the other
    /// drones are untouched. On the GPU backend nothing is read back: the host writes the
    /// drone's row (state, metrics, status) into its copy and only that row is uploaded
    /// before the next step or sync (the other host rows stay as stale as they were until
    /// a [`Sim::sync`]).
    pub fn reset_drone(&mut self, i: usize, initial: &V::Initial) -> Result<()> {
        self.check_drone(i)?;
        initial.validate(&format!("initial[{i}]"))?;
        let on_device = self.on_device();
        let b = &mut self.batch;
        let models = V::models(&b.constants);
        let model = models[i % models.len()];
        V::write_start(initial, &model, &b.config, b.id_offset.wrapping_add(i as u32), &mut b.state, i);
        let _ = b.metrics.map_mut(|v| v[i] = 0.0);
        b.status[i] = crate::Status::Running as u32;
        if on_device {
            b.rows.set(i, b.drones, RowEdit::Row);
        } else {
            b.touch_data();
        }
        Ok(())
    }

    /// Holds drone `i` where it is (status [`Done`](crate::Status::Done)): the step leaves
    /// it untouched until [`Sim::reset_drone`]. A drone that already failed keeps its
    /// status. On the GPU backend nothing is read back: the hold is applied on the device
    /// to the device's own status before the next step (the host status of the drone is
    /// then stale until a [`Sim::sync`]), or on the host row if the host holds a current
    /// one (a drone reset since the last upload, or a synced batch).
    pub fn hold_drone(&mut self, i: usize) -> Result<()> {
        self.check_drone(i)?;
        let on_device = self.on_device();
        let host_row_current = !on_device || self.host_current() || self.batch.rows.get(i) == Some(RowEdit::Row);
        let b = &mut self.batch;
        if !host_row_current {
            b.rows.set(i, b.drones, RowEdit::Hold);
            return Ok(());
        }
        if b.status[i] == crate::Status::Running as u32 {
            b.status[i] = crate::Status::Done as u32;
            if on_device {
                b.rows.set(i, b.drones, RowEdit::Row);
            } else {
                b.touch_data();
            }
        }
        Ok(())
    }
}
