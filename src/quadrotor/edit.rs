//! Changing a quadrotor batch between calls, as a learning loop does: the references the
//! controller reads (setpoints, or packed rate commands), one drone's parameters
//! (domain randomization at reset) and one drone's state (a reset). Each marks only what
//! it changed, so the GPU backend uploads only that and the CPU backend lays out only
//! the constant arrays that moved.

use super::{hover_state, Sim};
use crate::batch::InitialState;
use crate::control::Reference;
use crate::error::{Error, Result};
use crate::model::{Disturbance, DroneModel, QuadParams};

/// Index of the models among the quadrotor's constant arrays.
const MODELS: usize = 0;

impl Sim {
    /// Replaces the references every drone's controller reads: 1 (shared) or one per
    /// drone, e.g. [`Setpoint::reference`](crate::Setpoint::reference)s, or under
    /// [`ControllerKind::Rate`](crate::ControllerKind) the packed commands of
    /// [`Reference::rate_command`]. Every component must be finite. Ignored while flying
    /// trajectories. On the GPU backend only the references are uploaded again.
    pub fn set_references(&mut self, references: &[Reference]) -> Result<()> {
        let n = self.batch().drones;
        if references.len() != 1 && references.len() != n {
            return Err(Error::Length { field: "references".into(), got: references.len(), expected: n });
        }
        for (i, r) in references.iter().enumerate() {
            let words = reference_words(r);
            if let Some(k) = words.iter().position(|x| !x.is_finite()) {
                let (name, _, _) = Reference::FIELDS.iter().rev().find(|f| f.1 <= k).copied().unwrap_or(("?", 0, 0));
                return Err(Error::invalid(format!("references[{i}].{name}"), words[k], "a finite value"));
            }
        }
        let refs = &mut self.batch_mut().constants.refs;
        refs.clear();
        refs.extend_from_slice(references);
        self.batch_mut().touch_constants(super::REFERENCES);
        Ok(())
    }

    /// Gives drone `i` new physical parameters and constant disturbance (e.g. drawn at a
    /// reset for domain randomization), validated like the builder's (errors name
    /// `params[i]`). A shared model array becomes per drone. The drone's state is left as
    /// it is; LQR gains are not redesigned. On the GPU backend the models are uploaded
    /// again before the next step.
    pub fn set_drone_params(&mut self, i: usize, params: &QuadParams, disturbance: &Disturbance) -> Result<()> {
        let n = self.batch().drones;
        if i >= n {
            return Err(Error::invalid("drone", i, format!("an index below {n}")));
        }
        let model = DroneModel::new(params, disturbance, self.batch().config.dt, &format!("params[{i}]"))?;
        let models = &mut self.batch_mut().constants.models;
        if models.len() != n {
            let shared = models[0];
            models.resize(n, shared);
        }
        models[i] = model;
        self.batch_mut().touch_constants(MODELS);
        Ok(())
    }

    /// Restarts drone `i` from `initial` (attitude normalized, rotors spinning at hover,
    /// error integral zero, the gust process restarted from its stationary draw), with
    /// status [`Running`](crate::Status::Running) and its metrics zeroed; the other
    /// drones are untouched. On the GPU backend the host copy is brought up to date
    /// first, and the batch's data is uploaded again before the next step.
    pub fn reset_drone(&mut self, i: usize, initial: &InitialState) -> Result<()> {
        let n = self.batch().drones;
        if i >= n {
            return Err(Error::invalid("drone", i, format!("an index below {n}")));
        }
        initial.validate(&format!("initial[{i}]"))?;
        self.sync()?;
        let b = self.batch_mut();
        let model = &b.constants.models[i % b.constants.models.len()];
        let state = hover_state(initial, model, &b.config, b.id_offset.wrapping_add(i as u32));
        b.state.set_drone(i, &state);
        let _ = b.metrics.map_mut(|v| v[i] = 0.0);
        b.status[i] = crate::Status::Running as u32;
        b.touch_data();
        Ok(())
    }
}

impl Sim {
    /// Holds drone `i` where it is (status [`Done`](crate::Status::Done)): the step leaves
    /// it untouched until [`Sim::reset_drone`]. A drone that already failed keeps its
    /// status.
    pub fn hold_drone(&mut self, i: usize) -> Result<()> {
        let n = self.batch().drones;
        if i >= n {
            return Err(Error::invalid("drone", i, format!("an index below {n}")));
        }
        self.sync()?;
        let b = self.batch_mut();
        if b.status[i] == crate::Status::Running as u32 {
            b.status[i] = crate::Status::Done as u32;
            b.touch_data();
        }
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
