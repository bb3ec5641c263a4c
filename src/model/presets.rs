//! Vehicle presets with their sources, and default gains that hover and track a 1 m
//! step out of the box.

use super::{QuadParams, RotorLayout};
use serde::{Deserialize, Serialize};

/// A named vehicle: its parameters and default controller gains.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Preset {
    /// Bitcraze Crazyflie 2.x, 27 g, "X" layout.
    Crazyflie,
    /// AscTec Hummingbird class, 0.68 kg, "+" layout.
    Hummingbird,
}

impl Preset {
    /// All presets.
    pub const ALL: [Preset; 2] = [Preset::Crazyflie, Preset::Hummingbird];

    /// Physical parameters.
    pub fn params(self) -> QuadParams {
        match self {
            Preset::Crazyflie => crazyflie(),
            Preset::Hummingbird => hummingbird(),
        }
    }

    /// Lower-case name, as used in scenario files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Preset::Crazyflie => "crazyflie",
            Preset::Hummingbird => "hummingbird",
        }
    }
}

/// Crazyflie 2.x.
///
/// Sources: mass, inertia and the linear drag model from J. Förster, "System
/// Identification of the Crazyflie 2.0 Nano Quadrocopter", ETH Zürich, 2015
/// (I = diag(1.395, 1.436, 2.173)·1e-5 kg·m², drag −9.1785e-7 / −10.311e-7 kg/rad
/// times the sum of rotor speeds, evaluated here at hover, Σn ≈ 6060 rad/s).
/// Arm 46 mm (92 mm motor-to-motor diagonal, Bitcraze datasheet). Thrust coefficient
/// 3.16e-10 N/rpm² = 2.88e-8 N·s²/rad², torque coefficient 7.94e-12 N·m/rpm² (so
/// k_τ = 0.0251 m) and thrust-to-weight 2.25 from gym-pybullet-drones' `cf2x.urdf`.
/// Motor time constants are not identified in those sources: 20 ms up / 40 ms down is
/// an assumed, conservative value (RotorPy uses 5 ms).
fn crazyflie() -> QuadParams {
    let mass = 0.027;
    let t_max = 2.25 * mass * super::GRAVITY as f32 / 4.0;
    QuadParams {
        mass,
        inertia: [1.395e-5, 1.436e-5, 2.173e-5],
        rotors: [super::Rotor { position: [0.0, 0.0], spin: super::Spin::Cw }; 4],
        thrust_coeff: 2.88e-8,
        torque_ratio: 7.94e-12 / 3.16e-10,
        thrust_min: 0.0,
        thrust_max: t_max,
        tau_up: 0.02,
        tau_down: 0.04,
        drag: [9.1785e-7 * 6060.0, 9.1785e-7 * 6060.0, 10.311e-7 * 6060.0],
    }
    .with_layout(RotorLayout::X, 0.046)
}

/// AscTec Hummingbird.
///
/// Source: the RotorS simulator's `hummingbird.yaml` / `hummingbird.xacro` (ETH ASL):
/// mass 0.68 kg, inertia diag(0.007, 0.007, 0.012) kg·m², arm 0.17 m, "+" layout, motor
/// constant 8.54858e-6 N·s²/rad², moment constant 0.016 m, time constants 12.5 ms up and
/// 25 ms down, maximum rotor speed 838 rad/s (≈ 6.0 N per rotor). Body drag: RotorS'
/// rotor drag coefficient 8.06428e-5 N·s/m per rad/s at the hover speed (≈ 442 rad/s),
/// times four rotors, horizontally; the vertical value is assumed.
fn hummingbird() -> QuadParams {
    let k_f = 8.54858e-6;
    QuadParams {
        mass: 0.68,
        inertia: [0.007, 0.007, 0.012],
        rotors: [super::Rotor { position: [0.0, 0.0], spin: super::Spin::Cw }; 4],
        thrust_coeff: k_f,
        torque_ratio: 0.016,
        thrust_min: 0.0,
        thrust_max: k_f * 838.0 * 838.0,
        tau_up: 0.0125,
        tau_down: 0.025,
        drag: [4.0 * 8.06428e-5 * 442.0, 4.0 * 8.06428e-5 * 442.0, 0.05],
    }
    .with_layout(RotorLayout::Plus, 0.17)
}
