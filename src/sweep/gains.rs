//! Names of the sweepable parameters ([`GainName`]) and how a value is written into the
//! parameter set of a gain set ([`GainSet`]): the quadrotor's cascaded [`Gains`], the
//! planar drone's [`PlanarGains`], or the diagonal LQR weights ([`LqrWeights`]).

use crate::control::lqr::{QUAD_INPUTS, QUAD_STATES};
use crate::control::Gains;
use crate::error::{Error, Result};
use crate::planar::PlanarGains;
use std::fmt;

/// Which kind of parameter set a sweep varies; fixed by `vehicle.kind` and
/// `sim.controller`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum GainFamily {
    /// The quadrotor's cascaded controller ([`Gains`]).
    Cascaded,
    /// The planar drone's cascaded controller ([`PlanarGains`]).
    Planar,
    /// The quadrotor's LQR weights ([`LqrWeights`]); each gain set designs its own `K`.
    Lqr,
}

impl GainFamily {
    /// What the family is, for error messages.
    pub fn describe(self) -> &'static str {
        match self {
            GainFamily::Cascaded => "a cascaded-controller gain of the quadrotor",
            GainFamily::Planar => "a gain of the planar drone",
            GainFamily::Lqr => "an LQR weight",
        }
    }
}

/// One field of a parameter set (an array over one to three axes).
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
    /// Planar `kp_pos` (1/s²), axes x, y.
    PlanarKpPos,
    /// Planar `kd_pos` (1/s), axes x, y.
    PlanarKdPos,
    /// Planar `ki_pos` (1/s³), axes x, y.
    PlanarKiPos,
    /// Planar `i_limit` (m·s), axes x, y.
    PlanarILimit,
    /// Planar `kp_att` (1/s²), a scalar.
    PlanarKpAtt,
    /// Planar `kd_att` (1/s), a scalar.
    PlanarKdAtt,
    /// LQR `q_pos`: weight of the position error (1/m²), axes x, y, z (Q entries 0–2).
    QPos,
    /// LQR `q_vel`: weight of the velocity error (s²/m²), axes x, y, z (Q entries 3–5).
    QVel,
    /// LQR `q_att`: weight of the attitude error (1/rad²), axes roll, pitch, yaw (Q 6–8).
    QAtt,
    /// LQR `q_rate`: weight of the body rates (s²/rad²), axes roll, pitch, yaw (Q 9–11).
    QRate,
    /// LQR `r_thrust`: weight of the collective thrust minus hover (1/N²), R entry 0.
    RThrust,
    /// LQR `r_torque`: weight of the body torques (1/(N·m)²), axes roll, pitch, yaw
    /// (R entries 1–3).
    RTorque,
}

/// The suffixes of a three-axis position group, with their axis masks.
const XYZ: &[(&str, u8)] = &[("", 0b111), ("_xy", 0b011), ("_x", 0b001), ("_y", 0b010), ("_z", 0b100)];
/// The suffixes of a three-axis attitude group.
const RPY: &[(&str, u8)] = &[("", 0b111), ("_rp", 0b011), ("_roll", 0b001), ("_pitch", 0b010), ("_yaw", 0b100)];
/// The suffixes of a planar two-axis group.
const XY: &[(&str, u8)] = &[("", 0b11), ("_x", 0b01), ("_y", 0b10)];
/// A scalar.
const SCALAR: &[(&str, u8)] = &[("", 0b1)];

impl GainGroup {
    /// Every group, in the canonical order of sweep dimensions.
    pub const ALL: [GainGroup; 18] = [
        GainGroup::KpPos,
        GainGroup::KdPos,
        GainGroup::KiPos,
        GainGroup::ILimit,
        GainGroup::KpAtt,
        GainGroup::KdAtt,
        GainGroup::PlanarKpPos,
        GainGroup::PlanarKdPos,
        GainGroup::PlanarKiPos,
        GainGroup::PlanarILimit,
        GainGroup::PlanarKpAtt,
        GainGroup::PlanarKdAtt,
        GainGroup::QPos,
        GainGroup::QVel,
        GainGroup::QAtt,
        GainGroup::QRate,
        GainGroup::RThrust,
        GainGroup::RTorque,
    ];

    /// The field's name (in [`Gains`], [`PlanarGains`], or the LQR weight's name).
    pub fn name(self) -> &'static str {
        match self {
            GainGroup::KpPos | GainGroup::PlanarKpPos => "kp_pos",
            GainGroup::KdPos | GainGroup::PlanarKdPos => "kd_pos",
            GainGroup::KiPos | GainGroup::PlanarKiPos => "ki_pos",
            GainGroup::ILimit | GainGroup::PlanarILimit => "i_limit",
            GainGroup::KpAtt | GainGroup::PlanarKpAtt => "kp_att",
            GainGroup::KdAtt | GainGroup::PlanarKdAtt => "kd_att",
            GainGroup::QPos => "q_pos",
            GainGroup::QVel => "q_vel",
            GainGroup::QAtt => "q_att",
            GainGroup::QRate => "q_rate",
            GainGroup::RThrust => "r_thrust",
            GainGroup::RTorque => "r_torque",
        }
    }

    /// The parameter set this group belongs to.
    pub fn family(self) -> GainFamily {
        use GainGroup::*;
        match self {
            KpPos | KdPos | KiPos | ILimit | KpAtt | KdAtt => GainFamily::Cascaded,
            PlanarKpPos | PlanarKdPos | PlanarKiPos | PlanarILimit | PlanarKpAtt | PlanarKdAtt => GainFamily::Planar,
            QPos | QVel | QAtt | QRate | RThrust | RTorque => GainFamily::Lqr,
        }
    }

    /// True for the attitude groups of the quadrotor (axes roll, pitch, yaw).
    pub fn is_attitude(self) -> bool {
        matches!(self, GainGroup::KpAtt | GainGroup::KdAtt | GainGroup::QAtt | GainGroup::QRate | GainGroup::RTorque)
    }

    /// True for the LQR input weights (R), which must be > 0.
    pub fn is_input_weight(self) -> bool {
        matches!(self, GainGroup::RThrust | GainGroup::RTorque)
    }

    /// The axis suffixes this group accepts, with their axis masks (bit k = axis k), in
    /// canonical order.
    fn suffixes(self) -> &'static [(&'static str, u8)] {
        use GainGroup::*;
        match self {
            KpPos | KdPos | KiPos | ILimit | QPos | QVel => XYZ,
            KpAtt | KdAtt | QAtt | QRate | RTorque => RPY,
            PlanarKpPos | PlanarKdPos | PlanarKiPos | PlanarILimit => XY,
            PlanarKpAtt | PlanarKdAtt | RThrust => SCALAR,
        }
    }
}

/// Diagonal LQR weights of the quadrotor: `Q = diag(q)` over the states
/// `[p, v, θ, ω]` and `R = diag(r)` over the inputs `[T − m g, τx, τy, τz]` (the order
/// of [`LqrGain::design`](crate::control::lqr::LqrGain::design)).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LqrWeights {
    /// State weights: position (1/m²), velocity (s²/m²), attitude (1/rad²), rates
    /// (s²/rad²), three each.
    pub q: [f64; QUAD_STATES],
    /// Input weights: thrust (1/N²), then the three torques (1/(N·m)²).
    pub r: [f64; QUAD_INPUTS],
}

/// The full parameter set of one gain set: the base values with the swept ones written in.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum GainSet {
    /// Quadrotor cascaded-controller gains.
    Cascaded(Gains),
    /// Planar-drone gains.
    Planar(PlanarGains),
    /// LQR weights (the gain `K` is designed from them per gain set).
    Lqr(LqrWeights),
}

impl GainSet {
    /// Its family.
    pub fn family(&self) -> GainFamily {
        match self {
            GainSet::Cascaded(_) => GainFamily::Cascaded,
            GainSet::Planar(_) => GainFamily::Planar,
            GainSet::Lqr(_) => GainFamily::Lqr,
        }
    }

    /// The cascaded gains, if this is a quadrotor cascaded set.
    pub fn cascaded(&self) -> Option<&Gains> {
        match self {
            GainSet::Cascaded(g) => Some(g),
            _ => None,
        }
    }

    /// The planar gains, if this is a planar set.
    pub fn planar(&self) -> Option<&PlanarGains> {
        match self {
            GainSet::Planar(g) => Some(g),
            _ => None,
        }
    }

    /// The LQR weights, if this is an LQR set.
    pub fn lqr(&self) -> Option<&LqrWeights> {
        match self {
            GainSet::Lqr(w) => Some(w),
            _ => None,
        }
    }
}

/// A sweepable scalar: one [`GainGroup`] on a set of axes, e.g. `kp_pos_xy` (x and y of
/// `kp_pos`), `kd_pos` (all axes), `kp_att_rp` (roll and pitch of `kp_att`), `q_pos_z`,
/// `r_torque_yaw`.
///
/// Which names exist depends on the [`GainFamily`]:
/// - cascaded (quadrotor): `kp_pos`, `kd_pos`, `ki_pos`, `i_limit` with the suffixes
///   `""` (x, y and z), `_xy`, `_x`, `_y`, `_z`; `kp_att`, `kd_att` with `""` (roll,
///   pitch and yaw), `_rp`, `_roll`, `_pitch`, `_yaw`;
/// - planar: `kp_pos`, `kd_pos`, `ki_pos`, `i_limit` with `""` (x and y), `_x`, `_y`;
///   `kp_att`, `kd_att` (scalars);
/// - LQR: `q_pos`, `q_vel` with the position suffixes, `q_att`, `q_rate`, `r_torque`
///   with the attitude suffixes, `r_thrust` (a scalar).
///
/// Names order canonically (group as in [`GainGroup::ALL`], then suffix as listed),
/// which is the order of the dimensions of a sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct GainName {
    group: GainGroup,
    /// Position of the suffix in the group's list (canonical order).
    suffix: u8,
}

impl GainName {
    /// Parses a quadrotor cascaded-gain name such as `kp_pos_xy`; `None` if it names no
    /// gain.
    pub fn parse(s: &str) -> Option<GainName> {
        GainName::parse_in(s, GainFamily::Cascaded)
    }

    /// Parses a name of `family`; `None` if it names none of its parameters.
    pub fn parse_in(s: &str, family: GainFamily) -> Option<GainName> {
        // No group name of one family is a prefix of another's, so the first match is it.
        GainGroup::ALL.into_iter().filter(|g| g.family() == family).find_map(|group| {
            let rest = s.strip_prefix(group.name())?;
            let k = group.suffixes().iter().position(|(suffix, _)| *suffix == rest)?;
            Some(GainName { group, suffix: k as u8 })
        })
    }

    /// Every valid quadrotor cascaded-gain name, in canonical order.
    pub fn all() -> Vec<GainName> {
        GainName::all_in(GainFamily::Cascaded)
    }

    /// Every valid name of `family`, in canonical order (for error messages and docs).
    pub fn all_in(family: GainFamily) -> Vec<GainName> {
        GainGroup::ALL
            .into_iter()
            .filter(|g| g.family() == family)
            .flat_map(|group| (0..group.suffixes().len()).map(move |k| GainName { group, suffix: k as u8 }))
            .collect()
    }

    /// Parses a name of `family`, or an error listing the valid names (`field` names
    /// the key).
    pub fn parse_field(s: &str, family: GainFamily, field: &str) -> Result<GainName> {
        GainName::parse_in(s, family).ok_or_else(|| {
            let names = GainName::all_in(family).iter().map(|n| n.to_string()).collect::<Vec<_>>().join(", ");
            Error::invalid(field, s, format!("{} (one of {names})", family.describe()))
        })
    }

    /// The field this name writes.
    pub fn group(self) -> GainGroup {
        self.group
    }

    /// The parameter set it belongs to.
    pub fn family(self) -> GainFamily {
        self.group.family()
    }

    /// The axes it writes (bit k = axis k of the field).
    pub fn axes(self) -> u8 {
        self.group.suffixes().get(self.suffix as usize).map_or(0, |s| s.1)
    }

    /// True if two names write a common component.
    pub fn overlaps(self, other: GainName) -> bool {
        self.group == other.group && self.axes() & other.axes() != 0
    }

    /// The axes (component indices of the field) this name covers.
    fn components(self) -> impl Iterator<Item = usize> {
        let axes = self.axes();
        (0..3).filter(move |k| axes & (1 << k) != 0)
    }

    /// Writes `value` into every component of `gains` this name covers (a quadrotor
    /// cascaded name; a name of another family writes nothing).
    pub fn apply(self, gains: &mut Gains, value: f32) {
        let mut set = GainSet::Cascaded(*gains);
        self.apply_to(&mut set, value);
        if let GainSet::Cascaded(g) = set {
            *gains = g;
        }
    }

    /// Writes `value` into every component of `set` this name covers. Returns false (and
    /// writes nothing) if the name belongs to another family than `set`.
    pub fn apply_to(self, set: &mut GainSet, value: f32) -> bool {
        use GainGroup::*;
        let comps = self.components();
        match (self.group, set) {
            (g @ (KpPos | KdPos | KiPos | ILimit | KpAtt | KdAtt), GainSet::Cascaded(gains)) => {
                let field = match g {
                    KpPos => &mut gains.kp_pos,
                    KdPos => &mut gains.kd_pos,
                    KiPos => &mut gains.ki_pos,
                    ILimit => &mut gains.i_limit,
                    KpAtt => &mut gains.kp_att,
                    _ => &mut gains.kd_att,
                };
                comps.for_each(|k| field[k] = value);
            }
            (g @ (PlanarKpPos | PlanarKdPos | PlanarKiPos | PlanarILimit), GainSet::Planar(gains)) => {
                let field = match g {
                    PlanarKpPos => &mut gains.kp_pos,
                    PlanarKdPos => &mut gains.kd_pos,
                    PlanarKiPos => &mut gains.ki_pos,
                    _ => &mut gains.i_limit,
                };
                comps.filter(|&k| k < 2).for_each(|k| field[k] = value);
            }
            (PlanarKpAtt, GainSet::Planar(gains)) => gains.kp_att = value,
            (PlanarKdAtt, GainSet::Planar(gains)) => gains.kd_att = value,
            (g @ (QPos | QVel | QAtt | QRate), GainSet::Lqr(w)) => {
                let first = match g {
                    QPos => 0,
                    QVel => 3,
                    QAtt => 6,
                    _ => 9,
                };
                comps.for_each(|k| w.q[first + k] = value as f64);
            }
            (RThrust, GainSet::Lqr(w)) => w.r[0] = value as f64,
            (RTorque, GainSet::Lqr(w)) => comps.for_each(|k| w.r[1 + k] = value as f64),
            _ => return false,
        }
        true
    }

    /// The value of the first component of `set` this name covers (`None` for a name of
    /// another family).
    pub fn read_from(self, set: &GainSet) -> Option<f32> {
        let k = self.components().next()?;
        use GainGroup::*;
        let v = match (self.group, set) {
            (KpPos, GainSet::Cascaded(g)) => g.kp_pos[k],
            (KdPos, GainSet::Cascaded(g)) => g.kd_pos[k],
            (KiPos, GainSet::Cascaded(g)) => g.ki_pos[k],
            (ILimit, GainSet::Cascaded(g)) => g.i_limit[k],
            (KpAtt, GainSet::Cascaded(g)) => g.kp_att[k],
            (KdAtt, GainSet::Cascaded(g)) => g.kd_att[k],
            (PlanarKpPos, GainSet::Planar(g)) => *g.kp_pos.get(k)?,
            (PlanarKdPos, GainSet::Planar(g)) => *g.kd_pos.get(k)?,
            (PlanarKiPos, GainSet::Planar(g)) => *g.ki_pos.get(k)?,
            (PlanarILimit, GainSet::Planar(g)) => *g.i_limit.get(k)?,
            (PlanarKpAtt, GainSet::Planar(g)) => g.kp_att,
            (PlanarKdAtt, GainSet::Planar(g)) => g.kd_att,
            (QPos, GainSet::Lqr(w)) => w.q[k] as f32,
            (QVel, GainSet::Lqr(w)) => w.q[3 + k] as f32,
            (QAtt, GainSet::Lqr(w)) => w.q[6 + k] as f32,
            (QRate, GainSet::Lqr(w)) => w.q[9 + k] as f32,
            (RThrust, GainSet::Lqr(w)) => w.r[0] as f32,
            (RTorque, GainSet::Lqr(w)) => w.r[1 + k] as f32,
            _ => return None,
        };
        Some(v)
    }

    /// The value of the first component of quadrotor cascaded `gains` this name covers
    /// (0 for a name of another family).
    pub fn read(self, gains: &Gains) -> f32 {
        self.read_from(&GainSet::Cascaded(*gains)).unwrap_or(0.0)
    }
}

impl fmt::Display for GainName {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let suffix = self.group.suffixes().get(self.suffix as usize).map_or("", |s| s.0);
        write!(f, "{}{suffix}", self.group.name())
    }
}

impl std::str::FromStr for GainName {
    type Err = Error;
    /// Parses a quadrotor cascaded-gain name.
    fn from_str(s: &str) -> Result<Self> {
        GainName::parse_field(s, GainFamily::Cascaded, "gain name")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn name(s: &str, family: GainFamily) -> GainName {
        GainName::parse_in(s, family).unwrap_or_else(|| panic!("{s} is a {family:?} name"))
    }

    #[test]
    fn names_round_trip_and_apply_to_their_axes() {
        for family in [GainFamily::Cascaded, GainFamily::Planar, GainFamily::Lqr] {
            for n in GainName::all_in(family) {
                assert_eq!(GainName::parse_in(&n.to_string(), family), Some(n));
                assert_eq!(n.family(), family);
            }
        }
        assert_eq!(GainName::parse("kp_pos_q"), None);
        assert_eq!(GainName::parse("kp_att_xy"), None);
        assert_eq!(GainName::parse_in("kp_pos_z", GainFamily::Planar), None, "the planar drone has no z");
        assert_eq!(GainName::parse_in("kp_att_roll", GainFamily::Planar), None, "planar kp_att is a scalar");
        assert_eq!(GainName::parse("q_pos"), None, "LQR weights are not cascaded gains");
        let mut g = crate::Preset::Crazyflie.gains();
        name("kp_pos_xy", GainFamily::Cascaded).apply(&mut g, 1.5);
        name("kd_att_yaw", GainFamily::Cascaded).apply(&mut g, 2.5);
        assert_eq!(g.kp_pos, [1.5, 1.5, 8.0]);
        assert_eq!(g.kd_att, [28.0, 28.0, 2.5]);
        let (a, b) = (name("kp_pos", GainFamily::Cascaded), name("kp_pos_z", GainFamily::Cascaded));
        assert!(a.overlaps(b) && !b.overlaps(name("kp_pos_xy", GainFamily::Cascaded)));
        assert!(a < name("kd_pos", GainFamily::Cascaded), "kp before kd in canonical order");

        let mut p = GainSet::Planar(crate::planar::PlanarPreset::Crazyflie.gains());
        assert!(name("kp_pos_y", GainFamily::Planar).apply_to(&mut p, 3.0));
        assert!(name("kd_att", GainFamily::Planar).apply_to(&mut p, 9.0));
        assert!(!a.apply_to(&mut p, 1.0), "a cascaded name does not write planar gains");
        let pg = p.planar().copied().unwrap_or_else(|| panic!("planar"));
        assert_eq!((pg.kp_pos, pg.kd_att), ([6.0, 3.0], 9.0));
        assert_eq!(name("kp_pos_y", GainFamily::Planar).read_from(&p), Some(3.0));

        let mut w = GainSet::Lqr(LqrWeights { q: [1.0; 12], r: [1.0; 4] });
        name("q_pos_z", GainFamily::Lqr).apply_to(&mut w, 4.0);
        name("q_rate_rp", GainFamily::Lqr).apply_to(&mut w, 5.0);
        name("r_thrust", GainFamily::Lqr).apply_to(&mut w, 6.0);
        name("r_torque_yaw", GainFamily::Lqr).apply_to(&mut w, 7.0);
        let lw = w.lqr().copied().unwrap_or_else(|| panic!("lqr"));
        assert_eq!(lw.q, [1.0, 1.0, 4.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 5.0, 5.0, 1.0]);
        assert_eq!(lw.r, [6.0, 1.0, 1.0, 7.0]);
    }
}
