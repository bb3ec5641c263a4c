//! Physical parameters of the planar drone ([`PlanarParams`]), its constant disturbance,
//! and the preset with its default gains.

use super::PlanarGains;
use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use crate::model::GRAVITY;
use serde::{Deserialize, Serialize};

/// Physical parameters of one planar drone (never part of the state).
///
/// Two rotors sit on the body x axis, rotor 1 at `−arm`, rotor 2 at `+arm`; both thrust
/// along body +y (body x = `[cos θ, sin θ]`, body y = `[−sin θ, cos θ]`).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarParams {
    /// Mass (kg).
    pub mass: f32,
    /// Moment of inertia about the axis normal to the plane (kg·m²).
    pub inertia: f32,
    /// Arm length (m): distance of each rotor from the centre of mass along body x.
    pub arm: f32,
    /// Smallest thrust one rotor can produce (N).
    pub thrust_min: f32,
    /// Largest thrust one rotor can produce (N).
    pub thrust_max: f32,
    /// Time constant of the rotor thrust lag when the thrust rises (s); 0 = no lag.
    pub tau_up: f32,
    /// Time constant of the rotor thrust lag when the thrust falls (s); 0 = no lag.
    pub tau_down: f32,
    /// Linear drag coefficients along body x and body y (N·s/m):
    /// `f_body = −c ∘ (velocity in body axes)`; `[0, 0]` = no drag.
    pub drag: [f32; 2],
}

impl PlanarParams {
    /// Thrust of one rotor at hover (N): `m g / 2`.
    pub fn hover_thrust_per_rotor(&self) -> f32 {
        (self.mass as f64 * GRAVITY / 2.0) as f32
    }

    /// Checks every field; `field` prefixes the names in the error (e.g. `planar[3]`).
    pub fn validate(&self, field: &str) -> Result<()> {
        check_positive(format_args!("{field}.mass"), self.mass)?;
        check_positive(format_args!("{field}.inertia"), self.inertia)?;
        check_positive(format_args!("{field}.arm"), self.arm)?;
        check_non_negative(format_args!("{field}.thrust_min"), self.thrust_min)?;
        check_positive(format_args!("{field}.thrust_max"), self.thrust_max)?;
        if self.thrust_max <= self.thrust_min {
            return Err(Error::invalid(
                format!("{field}.thrust_max"),
                self.thrust_max,
                format!("greater than thrust_min ({})", self.thrust_min),
            ));
        }
        check_non_negative(format_args!("{field}.tau_up"), self.tau_up)?;
        check_non_negative(format_args!("{field}.tau_down"), self.tau_down)?;
        for (k, &d) in self.drag.iter().enumerate() {
            check_non_negative(format_args!("{field}.drag[{k}]"), d)?;
        }
        Ok(())
    }
}

/// Constant external disturbance on one planar drone (e.g. steady wind).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct PlanarDisturbance {
    /// Force, world frame (N).
    pub force: [f32; 2],
    /// Torque about the plane normal (N·m).
    pub torque: f32,
}

impl PlanarDisturbance {
    /// Checks that every component is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        check_finite(format_args!("{field}.force[0]"), self.force[0])?;
        check_finite(format_args!("{field}.force[1]"), self.force[1])?;
        check_finite(format_args!("{field}.torque"), self.torque)
    }
}

/// A named planar vehicle: its parameters and default controller gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlanarPreset {
    /// A Crazyflie-class drone cut to the plane: 30 g, two rotor pairs.
    Crazyflie,
}

impl PlanarPreset {
    /// All presets.
    pub const ALL: [PlanarPreset; 1] = [PlanarPreset::Crazyflie];

    /// Physical parameters.
    ///
    /// Crazyflie-class, sources: inertia about body y `1.436e-5 ≈ 1.4e-5 kg·m²` and the
    /// linear drag model from J. Förster, "System Identification of the Crazyflie 2.0
    /// Nano Quadrocopter", ETH Zürich, 2015 (drag −9.1785e-7 kg/rad in body x and
    /// −10.311e-7 kg/rad along the thrust axis, times the hover rotor-speed sum ≈ 6060
    /// rad/s, as in the quadrotor preset); arm 46 mm (Bitcraze datasheet, motor to
    /// centre); mass 30 g (the 27 g Crazyflie 2.x with a small payload, the
    /// 0.027–0.030 kg class); thrust-to-weight 2.25 from gym-pybullet-drones' `cf2x.urdf`,
    /// so each planar rotor (one pair of the real drone's four) gives at most
    /// `2.25 m g / 2 ≈ 0.331 N`. The rotor time constants (20 ms up, 40 ms down) are the
    /// same assumed values as the quadrotor preset's.
    pub fn params(self) -> PlanarParams {
        match self {
            PlanarPreset::Crazyflie => {
                let mass = 0.03f32;
                PlanarParams {
                    mass,
                    inertia: 1.4e-5,
                    arm: 0.046,
                    thrust_min: 0.0,
                    thrust_max: (2.25 * mass as f64 * GRAVITY / 2.0) as f32,
                    tau_up: 0.02,
                    tau_down: 0.04,
                    drag: [9.1785e-7 * 6060.0, 10.311e-7 * 6060.0],
                }
            }
        }
    }

    /// Default gains: a 1 m step settles into a 5 cm band in about 1.5 s without
    /// saturating; the 5 s figure-8 of `tests/planar/control.rs` is tracked to about
    /// 2–3 cm RMS with the preset's rotor lag (under 1 mm with instant rotors).
    ///
    /// Position loop `ω_n ≈ 2.4 rad/s`, `ζ ≈ 0.8`; attitude loop `ω_n ≈ 16 rad/s`,
    /// `ζ ≈ 0.9`, below the 25–50 rad/s of the rotor lag.
    pub fn gains(self) -> PlanarGains {
        match self {
            PlanarPreset::Crazyflie => PlanarGains {
                kp_pos: [6.0, 6.0],
                kd_pos: [4.0, 4.0],
                ki_pos: [0.0; 2],
                i_limit: [1.0; 2],
                kp_att: 250.0,
                kd_att: 28.0,
            },
        }
    }

    /// Name as used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            PlanarPreset::Crazyflie => "crazyflie",
        }
    }
}
