//! The scenario file's schema: the TOML tables of a run and their defaults, and parsing.

use crate::batch::{ControllerKind, FeedForward, RandomDisturbance, SimConfig};
use crate::control::Setpoint;
use crate::error::Result;
use crate::model::presets::Preset;
use crate::model::{Integrator, RotorLayout};
use crate::sim::BackendKind;
use serde::{Deserialize, Serialize};
use std::path::Path;

/// A run described in TOML. Every table and key is optional except where noted; unknown
/// keys are errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Scenario {
    /// Number of drones.
    #[serde(default = "default_drones")]
    pub drones: usize,
    /// Seed of the initial-state spread.
    #[serde(default)]
    pub seed: u64,
    /// Backend (`cpu`, `gpu`, `auto`).
    #[serde(default)]
    pub backend: BackendKind,
    /// Vehicle preset and parameter overrides.
    #[serde(default)]
    pub vehicle: VehicleSpec,
    /// Gain overrides (missing gains keep the preset's defaults).
    #[serde(default)]
    pub gains: GainOverrides,
    /// Time step, integrator, control rate, duration.
    #[serde(default)]
    pub sim: SimSpec,
    /// Initial states: a nominal state plus a uniform spread.
    #[serde(default)]
    pub initial: InitialSpec,
    /// The setpoint every drone flies to.
    #[serde(default)]
    pub setpoint: Setpoint,
    /// LQR weights, for `sim.controller = "lqr"` (default: Bryson's rule).
    #[serde(default)]
    pub lqr: Option<LqrSpec>,
    /// A trajectory every drone flies instead of the setpoint's position (the setpoint
    /// still gives the yaw). With one, drones start at its first point (plus the initial
    /// spread) unless `initial.position` is given.
    #[serde(default)]
    pub trajectory: Option<TrajectorySpec>,
    /// Random gusts and impulses (see [`RandomDisturbance`]; off by default).
    #[serde(default)]
    pub disturbance: RandomDisturbance,
}

/// A trajectory in a scenario file: `kind` picks a built-in curve or waypoints.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "kebab-case", deny_unknown_fields)]
pub enum TrajectorySpec {
    /// Figure-8 (lemniscate of Gerono) `x = a sin φ`, `y = b sin φ cos φ` about `center`.
    Figure8 {
        /// Centre (m).
        #[serde(default = "default_center")]
        center: [f64; 3],
        /// Half-width `a` along x (m).
        #[serde(default = "one")]
        a: f64,
        /// `b` of `y = b sin φ cos φ` (m): the half-height is `b / 2`.
        #[serde(default = "half")]
        b: f64,
        /// Time per lap at full speed (s).
        #[serde(default = "default_period")]
        period: f64,
        /// Number of laps (plus one period of ramps up and down).
        #[serde(default = "one_u32")]
        laps: u32,
    },
    /// Horizontal circle about `center`.
    Circle {
        /// Centre (m).
        #[serde(default = "default_center")]
        center: [f64; 3],
        /// Radius (m).
        #[serde(default = "one")]
        radius: f64,
        /// Time per lap at full speed (s).
        #[serde(default = "default_period")]
        period: f64,
        /// Number of laps.
        #[serde(default = "one_u32")]
        laps: u32,
    },
    /// Lemniscate of Bernoulli with half-width `a` about `center`.
    Lemniscate {
        /// Centre (m).
        #[serde(default = "default_center")]
        center: [f64; 3],
        /// Half-width (m).
        #[serde(default = "one")]
        a: f64,
        /// Time per lap at full speed (s).
        #[serde(default = "default_period")]
        period: f64,
        /// Number of laps.
        #[serde(default = "one_u32")]
        laps: u32,
    },
    /// Minimum-snap spline through `points` reached at `times` (s, strictly increasing
    /// from 0), at rest at both ends.
    Waypoints {
        /// Waypoints (m).
        points: Vec<[f64; 3]>,
        /// Arrival time at each waypoint (s); the first must be 0.
        times: Vec<f64>,
    },
}

fn default_center() -> [f64; 3] {
    [0.0, 0.0, 1.0]
}
fn one() -> f64 {
    1.0
}
fn half() -> f64 {
    0.5
}
fn one_u32() -> u32 {
    1
}
fn default_period() -> f64 {
    5.0
}

/// Diagonal LQR weights.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LqrSpec {
    /// Diagonal of Q: 12 state weights `[p, v, θ, ω]`.
    pub q_diag: Vec<f64>,
    /// Diagonal of R: 4 input weights `[T − m g, τx, τy, τz]`.
    pub r_diag: Vec<f64>,
}

fn default_drones() -> usize {
    4096
}

/// Which vehicle a scenario flies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum VehicleKind {
    /// The quadrotor ([`Sim`](crate::Sim)); the default.
    #[default]
    Quadrotor,
    /// The planar (2-D) drone ([`PlanarSim`](crate::planar::PlanarSim), on the scenario's
    /// `backend` like the quadrotor).
    ///
    /// Read as follows: `vehicle.preset` must be `crazyflie` (the planar preset
    /// [`PlanarPreset::Crazyflie`](crate::planar::PlanarPreset::Crazyflie) and its gains
    /// are used); of the overrides, `mass`, `arm_length`, `thrust_min`, `thrust_max`,
    /// `tau_up` and `tau_down` apply, the others (`inertia`, `layout`, `thrust_coeff`,
    /// `torque_ratio`, `drag`) and `[gains]` overrides are errors. Positions, velocities
    /// and trajectories use their x and y components as the planar `(x, y)`, y up (so a
    /// trajectory's x–y plane is the drone's vertical plane); the z components of the
    /// initial spreads must be 0, and `initial.yaw_spread` is the spread of θ.
    /// `[disturbance]` applies as for the quadrotor in the plane (`gust_std[0]` along x,
    /// `gust_std[1]` along y, `gust_std[2]` unused). `sim.controller = "lqr"` and `[lqr]`
    /// are not supported yet; `sim.ground_z` is a height along y.
    Planar,
}

impl VehicleKind {
    /// Name as used in scenario files.
    pub fn name(self) -> &'static str {
        match self {
            VehicleKind::Quadrotor => "quadrotor",
            VehicleKind::Planar => "planar",
        }
    }

    /// Host bytes per drone of a batch of this vehicle with its constants given per drone
    /// (what scenarios and sweeps build); `lqr` when the quadrotors carry LQR gains.
    pub fn footprint(self, lqr: bool) -> crate::memory::Footprint {
        match self {
            VehicleKind::Quadrotor => crate::quadrotor::footprint(true, lqr),
            VehicleKind::Planar => crate::planar::footprint(true),
        }
    }
}

/// Vehicle preset and overrides of its physical parameters.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct VehicleSpec {
    /// Vehicle kind (`quadrotor` or `planar`); default `quadrotor`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub kind: Option<VehicleKind>,
    /// Preset (`crazyflie` or `hummingbird`); default `crazyflie`.
    #[serde(default)]
    pub preset: Option<Preset>,
    /// Mass (kg).
    pub mass: Option<f32>,
    /// Principal inertia (kg·m²).
    pub inertia: Option<[f32; 3]>,
    /// Rotor layout (`plus` or `x`); needs `arm_length` too if the preset's differs.
    pub layout: Option<RotorLayout>,
    /// Arm length, centre to rotor (m).
    pub arm_length: Option<f32>,
    /// Thrust coefficient (N·s²/rad²).
    pub thrust_coeff: Option<f32>,
    /// Thrust-to-torque ratio (m).
    pub torque_ratio: Option<f32>,
    /// Minimum thrust per rotor (N).
    pub thrust_min: Option<f32>,
    /// Maximum thrust per rotor (N).
    pub thrust_max: Option<f32>,
    /// Rotor lag time constant spinning up (s).
    pub tau_up: Option<f32>,
    /// Rotor lag time constant spinning down (s).
    pub tau_down: Option<f32>,
    /// Linear body drag (N·s/m).
    pub drag: Option<[f32; 3]>,
}

/// Overrides of the preset's gains.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainOverrides {
    /// Position P gain (1/s²).
    pub kp_pos: Option<[f32; 3]>,
    /// Velocity gain (1/s).
    pub kd_pos: Option<[f32; 3]>,
    /// Position I gain (1/s³).
    pub ki_pos: Option<[f32; 3]>,
    /// Integral limit (m·s).
    pub i_limit: Option<[f32; 3]>,
    /// Attitude P gain (1/s²).
    pub kp_att: Option<[f32; 3]>,
    /// Body-rate gain (1/s).
    pub kd_att: Option<[f32; 3]>,
}

/// Simulation settings of a scenario.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSpec {
    /// Physics time step (s).
    pub dt: f32,
    /// Integrator (`euler`, `semi-implicit-euler`, `rk4`).
    pub integrator: Integrator,
    /// Controller (`cascaded`, `lqr`, `direct`).
    pub controller: ControllerKind,
    /// Controller every this many physics steps.
    pub ctrl_decimation: u32,
    /// Simulated duration (s); default 5 s, or the trajectory's duration + 1 s.
    pub duration: Option<f32>,
    /// Feed-forward terms (`off`, `acceleration`, `full`).
    pub feedforward: FeedForward,
    /// Settle band (m).
    pub settle_band: f32,
    /// Ground height (m); absent = no ground.
    pub ground_z: Option<f32>,
}

impl Default for SimSpec {
    fn default() -> Self {
        let c = SimConfig::default();
        SimSpec {
            dt: c.dt,
            integrator: c.integrator,
            controller: c.controller,
            ctrl_decimation: c.ctrl_decimation,
            duration: None,
            feedforward: c.feedforward,
            settle_band: c.settle_band,
            ground_z: None,
        }
    }
}

/// Initial states: nominal values plus a uniform spread `± spread` per component.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct InitialSpec {
    /// Nominal position (m); default (0, 0, 1), or the trajectory's start.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub position: Option<[f32; 3]>,
    /// Half-width of the uniform position spread per axis (m).
    pub position_spread: [f32; 3],
    /// Half-width of the uniform velocity spread per axis (m/s).
    pub velocity_spread: [f32; 3],
    /// Half-width of the uniform yaw spread (rad).
    pub yaw_spread: f32,
}

impl Default for InitialSpec {
    fn default() -> Self {
        InitialSpec { position: None, position_spread: [0.0; 3], velocity_spread: [0.0; 3], yaw_spread: 0.0 }
    }
}

impl Default for Scenario {
    /// The built-in default: 4096 Crazyflies scattered ±1 m around (0, 0, 1) with ±0.5 m/s
    /// and ±0.5 rad of yaw, flying to (0, 0, 1) for 5 s (RK4, 500 Hz).
    fn default() -> Self {
        Scenario {
            drones: default_drones(),
            seed: 1,
            backend: BackendKind::Cpu,
            vehicle: VehicleSpec::default(),
            gains: GainOverrides::default(),
            sim: SimSpec::default(),
            initial: InitialSpec {
                position: None,
                position_spread: [1.0, 1.0, 0.5],
                velocity_spread: [0.5; 3],
                yaw_spread: 0.5,
            },
            setpoint: Setpoint::at([0.0, 0.0, 1.0], 0.0),
            lqr: None,
            trajectory: None,
            disturbance: RandomDisturbance::default(),
        }
    }
}

impl Scenario {
    /// Parses a scenario from TOML text and validates it; `path` is only used in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        crate::config_file::parse(text, path, Self::validate)
    }

    /// Reads, parses and validates a scenario file.
    pub fn load(path: &Path) -> Result<Self> {
        crate::config_file::load(path, Self::validate)
    }
}
