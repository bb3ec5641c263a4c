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

    /// Every drone's reference slot and every model (1 or one per drone), for a caller
    /// that writes the next call's references in place (the vectorized environment, from
    /// clipped finite actions): shared references become one per drone, and the
    /// references are marked as changed, as by [`Sim::set_references`]. Nothing checks
    /// what is written; a non-finite reference makes only its drone diverge.
    pub(crate) fn references_in_place(&mut self) -> (&mut [Reference], &[crate::model::DroneModel]) {
        let n = self.batch().drones;
        let batch = self.batch_mut();
        batch.touch_constants(super::REFERENCES);
        let c = &mut batch.constants;
        if c.refs.len() != n {
            let shared = c.refs.first().copied().unwrap_or_else(|| crate::Setpoint::default().reference());
            c.refs = vec![shared; n];
        }
        (&mut c.refs, &c.models)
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::error::Error;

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

    /// The field a failed check names, or `None` when it passed.
    fn named_field(r: &Reference) -> Option<String> {
        match crate::sim::edit::check_references(std::slice::from_ref(r), 1, reference_words, Reference::FIELDS) {
            Ok(()) => None,
            Err(Error::InvalidValue { field, .. }) => Some(field),
            Err(e) => panic!("unexpected error {e}"),
        }
    }

    #[test]
    fn reference_words_follow_the_wgsl_struct_and_name_the_bad_component() {
        let members = wgsl_reference_members();
        assert_eq!(members.iter().map(|m| m.1).sum::<usize>(), 19, "{members:?}");
        let base = crate::Setpoint::at([1.0, 2.0, 3.0], 0.5).reference();
        assert_eq!(named_field(&base), None);
        let mut word = 0;
        for (name, words) in &members {
            for k in 0..*words {
                let mut r = base;
                set_component(&mut r, name, k, 7.5);
                assert_eq!(reference_words(&r)[word], 7.5, "{name}[{k}] is not word {word}");
                let expected = if *words == 1 { name.clone() } else { format!("{name}[{k}]") };
                for bad in [f32::NAN, f32::INFINITY] {
                    set_component(&mut r, name, k, bad);
                    assert_eq!(named_field(&r), Some(format!("references[0].{expected}")));
                }
                word += 1;
            }
        }
        // The first bad component is the one named.
        let mut r = base;
        r.yaw_acc = f32::NAN;
        r.vel[2] = f32::NEG_INFINITY;
        assert_eq!(named_field(&r).as_deref(), Some("references[0].vel[2]"));
    }
}
