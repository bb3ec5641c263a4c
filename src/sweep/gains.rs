//! Names of the sweepable gains ([`GainName`]) and how a value is written into
//! [`Gains`].

use crate::control::Gains;
use crate::error::{Error, Result};
use std::fmt;

/// One field of [`Gains`] (an array over three axes).
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum GainGroup {
    /// `kp_pos` (1/s²), axes x, y, z.
    KpPos,
    /// `kd_pos` (1/s), axes x, y, z.
    KdPos,
    /// `ki_pos` (1/s³), axes x, y, z.
    KiPos,
    /// `i_limit` (m·s), axes x, y, z.
    ILimit,
    /// `kp_att` (1/s²), axes roll, pitch, yaw.
    KpAtt,
    /// `kd_att` (1/s), axes roll, pitch, yaw.
    KdAtt,
}

impl GainGroup {
    /// Every group, in the canonical order of sweep dimensions.
    pub const ALL: [GainGroup; 6] =
        [GainGroup::KpPos, GainGroup::KdPos, GainGroup::KiPos, GainGroup::ILimit, GainGroup::KpAtt, GainGroup::KdAtt];

    /// The field's name in [`Gains`].
    pub fn name(self) -> &'static str {
        match self {
            GainGroup::KpPos => "kp_pos",
            GainGroup::KdPos => "kd_pos",
            GainGroup::KiPos => "ki_pos",
            GainGroup::ILimit => "i_limit",
            GainGroup::KpAtt => "kp_att",
            GainGroup::KdAtt => "kd_att",
        }
    }

    /// True for the attitude groups (axes roll, pitch, yaw).
    pub fn is_attitude(self) -> bool {
        matches!(self, GainGroup::KpAtt | GainGroup::KdAtt)
    }

    /// The axis suffixes this group accepts, with their axis masks (bit k = axis k), in
    /// canonical order.
    fn suffixes(self) -> &'static [(&'static str, u8)] {
        if self.is_attitude() {
            &[("", 0b111), ("_rp", 0b011), ("_roll", 0b001), ("_pitch", 0b010), ("_yaw", 0b100)]
        } else {
            &[("", 0b111), ("_xy", 0b011), ("_x", 0b001), ("_y", 0b010), ("_z", 0b100)]
        }
    }

    fn field_mut(self, g: &mut Gains) -> &mut [f32; 3] {
        match self {
            GainGroup::KpPos => &mut g.kp_pos,
            GainGroup::KdPos => &mut g.kd_pos,
            GainGroup::KiPos => &mut g.ki_pos,
            GainGroup::ILimit => &mut g.i_limit,
            GainGroup::KpAtt => &mut g.kp_att,
            GainGroup::KdAtt => &mut g.kd_att,
        }
    }

    fn field(self, g: &Gains) -> &[f32; 3] {
        match self {
            GainGroup::KpPos => &g.kp_pos,
            GainGroup::KdPos => &g.kd_pos,
            GainGroup::KiPos => &g.ki_pos,
            GainGroup::ILimit => &g.i_limit,
            GainGroup::KpAtt => &g.kp_att,
            GainGroup::KdAtt => &g.kd_att,
        }
    }
}

/// A sweepable scalar: one [`GainGroup`] on a set of axes, e.g. `kp_pos_xy` (x and y of
/// `kp_pos`), `kd_pos` (all three axes), `kp_att_rp` (roll and pitch of `kp_att`),
/// `kd_att_yaw`.
///
/// Position groups take the suffixes `""` (x, y and z), `_xy`, `_x`, `_y`, `_z`;
/// attitude groups `""` (roll, pitch and yaw), `_rp`, `_roll`, `_pitch`, `_yaw`.
/// Names order canonically (group as in [`GainGroup::ALL`], then suffix as listed), which
/// is the order of the dimensions of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GainName {
    group: GainGroup,
    /// Position of the suffix in the group's list (canonical order).
    suffix: u8,
}

impl GainName {
    /// Parses a name such as `kp_pos_xy`; `None` if it names no gain.
    pub fn parse(s: &str) -> Option<GainName> {
        // Longest group prefix first does not matter: no group name is a prefix of another.
        GainGroup::ALL.into_iter().find_map(|group| {
            let rest = s.strip_prefix(group.name())?;
            let k = group.suffixes().iter().position(|(suffix, _)| *suffix == rest)?;
            Some(GainName { group, suffix: k as u8 })
        })
    }

    /// Every valid name, in canonical order (for error messages and docs).
    pub fn all() -> Vec<GainName> {
        GainGroup::ALL
            .into_iter()
            .flat_map(|group| (0..group.suffixes().len()).map(move |k| GainName { group, suffix: k as u8 }))
            .collect()
    }

    /// The field this name writes.
    pub fn group(self) -> GainGroup {
        self.group
    }

    /// The axes it writes (bit k = axis k of the field).
    pub fn axes(self) -> u8 {
        self.group.suffixes()[self.suffix as usize].1
    }

    /// True if two names write a common component.
    pub fn overlaps(self, other: GainName) -> bool {
        self.group == other.group && self.axes() & other.axes() != 0
    }

    /// Writes `value` into every component this name covers.
    pub fn apply(self, gains: &mut Gains, value: f32) {
        let axes = self.axes();
        let field = self.group.field_mut(gains);
        for (k, v) in field.iter_mut().enumerate() {
            if axes & (1 << k) != 0 {
                *v = value;
            }
        }
    }

    /// The value of the first component this name covers.
    pub fn read(self, gains: &Gains) -> f32 {
        let axes = self.axes();
        let field = self.group.field(gains);
        (0..3).find(|k| axes & (1 << k) != 0).map(|k| field[k]).unwrap_or(0.0)
    }
}

impl fmt::Display for GainName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}{}", self.group.name(), self.group.suffixes()[self.suffix as usize].0)
    }
}

impl std::str::FromStr for GainName {
    type Err = Error;
    fn from_str(s: &str) -> Result<Self> {
        GainName::parse(s).ok_or_else(|| {
            Error::invalid(
                "gain name",
                s,
                format!("one of {}", GainName::all().iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ")),
            )
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_apply_to_their_axes() {
        for n in GainName::all() {
            assert_eq!(GainName::parse(&n.to_string()), Some(n));
        }
        assert_eq!(GainName::parse("kp_pos_q"), None);
        assert_eq!(GainName::parse("kp_att_xy"), None);
        let mut g = crate::Preset::Crazyflie.gains();
        GainName::parse("kp_pos_xy").unwrap().apply(&mut g, 1.5);
        GainName::parse("kd_att_yaw").unwrap().apply(&mut g, 2.5);
        assert_eq!(g.kp_pos, [1.5, 1.5, 8.0]);
        assert_eq!(g.kd_att, [28.0, 28.0, 2.5]);
        let (a, b) = (GainName::parse("kp_pos").unwrap(), GainName::parse("kp_pos_z").unwrap());
        assert!(a.overlaps(b) && !b.overlaps(GainName::parse("kp_pos_xy").unwrap()));
        assert!(a < GainName::parse("kd_pos").unwrap(), "kp before kd in canonical order");
    }
}
