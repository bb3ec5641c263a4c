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
            if let Some((name, value)) = non_finite_component(r) {
                return Err(Error::invalid(format!("references[{i}].{name}"), value, "a finite value"));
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

/// `f32` words in a [`Reference`].
const REFERENCE_WORDS: usize = std::mem::size_of::<Reference>() / 4;

// `Reference::FIELDS` (generated from the struct's one field list) tiles the struct:
// every field starts where the previous one ended, spans whole `f32` words, and the last
// ends at the struct's size. So the struct is its fields' words in order, with no
// padding, which `reference_words` relies on.
const _: () = {
    let fields = Reference::FIELDS;
    let mut end = 0;
    let mut k = 0;
    while k < fields.len() {
        assert!(fields[k].1 == end && fields[k].2 % 4 == 0);
        end += fields[k].2;
        k += 1;
    }
    assert!(end == std::mem::size_of::<Reference>() && std::mem::align_of::<Reference>() == 4);
};

/// The words of a reference, in field order (the order of `Reference::FIELDS`, which is
/// the WGSL struct's).
fn reference_words(r: &Reference) -> &[f32; REFERENCE_WORDS] {
    // SAFETY: `Reference<f32>` is `#[repr(C)]`, 4-aligned and exactly its fields' `f32`
    // words with no padding (asserted above from `FIELDS`), so it has the size, the
    // alignment and the initialized bytes of `[f32; REFERENCE_WORDS]`, every bit pattern
    // of which is valid; the borrow keeps `r` alive and unchanged.
    unsafe { &*(r as *const Reference).cast::<[f32; REFERENCE_WORDS]>() }
}

/// The first component of `r` that is not finite, as its field name (with the index in
/// an array field, e.g. `vel[1]`) and value.
fn non_finite_component(r: &Reference) -> Option<(String, f32)> {
    let words = reference_words(r);
    let k = words.iter().position(|x| !x.is_finite())?;
    let byte = 4 * k;
    let name = match Reference::FIELDS.iter().find(|&&(_, offset, size)| (offset..offset + size).contains(&byte)) {
        Some(&(name, _, 4)) => name.to_string(),
        Some(&(name, offset, _)) => format!("{name}[{}]", (byte - offset) / 4),
        None => format!("word {k}"),
    };
    Some((name, words[k]))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The members of the WGSL `struct Reference` (`cascaded.wgsl`), as (name, words), in
    /// declaration order: the layout the GPU reads, parsed from the shader source.
    fn wgsl_reference_members() -> Vec<(String, usize)> {
        let source = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/cascaded.wgsl"));
        let body = source.split("struct Reference {").nth(1).expect("cascaded.wgsl declares `struct Reference`");
        let body = &body[..body.find('}').expect("the struct closes")];
        body.lines()
            .map(str::trim)
            .filter(|l| !l.is_empty() && !l.starts_with("//"))
            .map(|l| {
                let (name, ty) = l.trim_end_matches(',').split_once(':').expect("a `name: type` member");
                let words = match ty.trim() {
                    "f32" => 1,
                    t => t
                        .strip_prefix("array<f32,")
                        .and_then(|n| n.trim().strip_suffix('>'))
                        .and_then(|n| n.trim().parse().ok())
                        .unwrap_or_else(|| panic!("unexpected member type `{t}`")),
                };
                (name.trim().to_string(), words)
            })
            .collect()
    }

    /// Sets component `k` of the field called `name` (a hand-written map, independent of
    /// the layout).
    fn set_component(r: &mut Reference, name: &str, k: usize, value: f32) {
        match name {
            "pos" => r.pos[k] = value,
            "vel" => r.vel[k] = value,
            "acc" => r.acc[k] = value,
            "yaw_cos_half" => r.yaw_cos_half = value,
            "yaw_sin_half" => r.yaw_sin_half = value,
            "jerk" => r.jerk[k] = value,
            "snap" => r.snap[k] = value,
            "yaw_rate" => r.yaw_rate = value,
            "yaw_acc" => r.yaw_acc = value,
            other => panic!("the WGSL Reference has a member `{other}` this test does not know"),
        }
    }

    #[test]
    fn reference_words_follow_the_wgsl_struct_and_name_the_bad_component() {
        let members = wgsl_reference_members();
        assert_eq!(members.iter().map(|m| m.1).sum::<usize>(), REFERENCE_WORDS, "{members:?}");
        let base = crate::Setpoint::at([1.0, 2.0, 3.0], 0.5).reference();
        assert_eq!(non_finite_component(&base), None);
        let mut word = 0;
        for (name, words) in &members {
            for k in 0..*words {
                let mut r = base;
                set_component(&mut r, name, k, 7.5);
                assert_eq!(reference_words(&r)[word], 7.5, "{name}[{k}] is not word {word}");
                set_component(&mut r, name, k, f32::NAN);
                let expected = if *words == 1 { name.clone() } else { format!("{name}[{k}]") };
                let (got, value) = non_finite_component(&r).expect("a NaN is found");
                assert_eq!(got, expected);
                assert!(value.is_nan());
                set_component(&mut r, name, k, f32::INFINITY);
                assert_eq!(non_finite_component(&r), Some((expected, f32::INFINITY)));
                word += 1;
            }
        }
        // The first bad component is the one named.
        let mut r = base;
        r.yaw_acc = f32::NAN;
        r.vel[2] = f32::NEG_INFINITY;
        assert_eq!(non_finite_component(&r), Some(("vel[2]".to_string(), f32::NEG_INFINITY)));
    }
}
