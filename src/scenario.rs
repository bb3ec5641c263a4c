//! Scenarios: a TOML description of a run (vehicle, gains, settings, initial spread,
//! setpoint), validated into a [`SimBuilder`], and the [`RunSummary`] of a finished run.

use crate::batch::{ControllerKind, FeedForward, InitialState, PerDrone, RandomDisturbance, SimConfig, Status};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Setpoint};
use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::model::presets::Preset;
use crate::model::{Integrator, QuadParams, RotorLayout};
use crate::planar::{
    PlanarGains, PlanarInitialState, PlanarParams, PlanarPreset, PlanarReference, PlanarSim, PlanarSimBuilder,
};
use crate::rng::uniform_range;
use crate::trajectory::{min_snap, Boundary, Trajectory};
use crate::{BackendKind, Sim, SimBuilder};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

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

impl TrajectorySpec {
    /// Solves the trajectory on the host.
    pub fn build(&self) -> Result<Trajectory> {
        let prefix = |e: Error| match e {
            Error::InvalidValue { field, value, expected } => {
                Error::InvalidValue { field: format!("trajectory.{field}"), value, expected }
            }
            Error::Length { field, got, expected } => {
                Error::Length { field: format!("trajectory.{field}"), got, expected }
            }
            other => other,
        };
        let positive = |name: &str, x: f64| {
            if x.is_finite() && x > 0.0 {
                Ok(())
            } else {
                Err(Error::invalid(format!("trajectory.{name}"), x, "a finite value > 0"))
            }
        };
        match *self {
            TrajectorySpec::Figure8 { center, a, b, period, laps } => {
                positive("a", a)?;
                positive("b", b)?;
                Trajectory::figure8(center, a, b, period, laps).map_err(prefix)
            }
            TrajectorySpec::Circle { center, radius, period, laps } => {
                positive("radius", radius)?;
                Trajectory::circle(center, radius, period, laps).map_err(prefix)
            }
            TrajectorySpec::Lemniscate { center, a, period, laps } => {
                positive("a", a)?;
                Trajectory::lemniscate(center, a, period, laps).map_err(prefix)
            }
            TrajectorySpec::Waypoints { ref points, ref times } => {
                if times.len() != points.len() {
                    return Err(Error::Length {
                        field: "trajectory.times".into(),
                        got: times.len(),
                        expected: points.len(),
                    });
                }
                if times.first().is_some_and(|&t| t != 0.0) {
                    return Err(Error::invalid("trajectory.times[0]", times[0], "0 (the start)"));
                }
                let durations: Vec<f64> = times.windows(2).map(|w| w[1] - w[0]).collect();
                let traj = min_snap(points, &durations, Boundary::Rest, Boundary::Rest).map_err(|e| match e {
                    Error::InvalidValue { field, value, expected } if field.starts_with("durations[") => {
                        let i: usize = field["durations[".len()..field.len() - 1].parse().unwrap_or(0);
                        Error::InvalidValue { field: format!("trajectory.times[{}]", i + 1), value, expected }
                    }
                    Error::InvalidValue { field, value, expected } if field.starts_with("waypoints") => {
                        Error::InvalidValue {
                            field: format!("trajectory.points{}", &field["waypoints".len()..]),
                            value,
                            expected,
                        }
                    }
                    other => prefix(other),
                })?;
                Trajectory::from_min_snap(&traj).map_err(prefix)
            }
        }
    }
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
    /// The quadrotor ([`Sim`]); the default.
    #[default]
    Quadrotor,
    /// The planar (2-D) drone ([`PlanarSim`], on the scenario's `backend` like the quadrotor).
    ///
    /// Read as follows: `vehicle.preset` must be `crazyflie` (the planar preset
    /// [`PlanarPreset::Crazyflie`] and its gains are used); of the overrides, `mass`,
    /// `arm_length`, `thrust_min`, `thrust_max`, `tau_up` and `tau_down` apply, the others
    /// (`inertia`, `layout`, `thrust_coeff`, `torque_ratio`, `drag`) and `[gains]`
    /// overrides are errors. Positions, velocities and trajectories use their x and y
    /// components as the planar `(x, y)`, y up (so a trajectory's x–y plane is the
    /// drone's vertical plane); the z components of the initial spreads must be 0, and
    /// `initial.yaw_spread` is the spread of θ. `[disturbance]` applies as for the
    /// quadrotor in the plane (`gust_std[0]` along x, `gust_std[1]` along y,
    /// `gust_std[2]` unused; see [`PlanarSim`]). `sim.controller = "lqr"` and `[lqr]` are
    /// not supported yet; `sim.ground_z` is a height along y.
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
    /// Parses a scenario from TOML text; `path` is only used in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        let s: Scenario = toml::from_str(text)
            .map_err(|e| Error::Config { path: path.to_path_buf(), message: e.to_string().trim_end().to_string() })?;
        s.validate(path)?;
        Ok(s)
    }

    /// Reads and parses a scenario file.
    pub fn load(path: &Path) -> Result<Self> {
        let text = std::fs::read_to_string(path).map_err(|source| Error::Io { path: path.to_path_buf(), source })?;
        Self::from_toml(&text, path)
    }

    /// Checks what the TOML types do not.
    pub fn validate(&self, path: &Path) -> Result<()> {
        let wrap = |e: Error| Error::Config { path: path.to_path_buf(), message: e.to_string() };
        if self.drones == 0 {
            return Err(wrap(Error::invalid("drones", 0, "at least 1")));
        }
        if let Some(d) = self.sim.duration {
            check_positive("sim.duration", d).map_err(wrap)?;
        }
        if let Some(t) = &self.trajectory {
            t.build().map_err(wrap)?;
        }
        for k in 0..3 {
            check_non_negative(format_args!("initial.position_spread[{k}]"), self.initial.position_spread[k])
                .map_err(wrap)?;
            check_non_negative(format_args!("initial.velocity_spread[{k}]"), self.initial.velocity_spread[k])
                .map_err(wrap)?;
        }
        check_non_negative("initial.yaw_spread", self.initial.yaw_spread).map_err(wrap)?;
        if self.vehicle_kind() == VehicleKind::Planar {
            return self.validate_planar().map_err(wrap);
        }
        self.params().validate("vehicle").map_err(wrap)?;
        self.gains().validate("gains").map_err(wrap)?;
        self.config().validate().map_err(wrap)?;
        self.setpoint.validate("setpoint").map_err(wrap)?;
        self.lqr_gain().map_err(wrap)?;
        Ok(())
    }

    /// The checks of a planar scenario (after the common ones of [`Scenario::validate`]).
    fn validate_planar(&self) -> Result<()> {
        let not_planar = |field: &str, why: &str| {
            Error::invalid(field, "given", format!("absent for vehicle.kind = \"planar\" ({why})"))
        };
        self.planar_params()?.validate("vehicle")?;
        self.planar_gains()?.validate("gains")?;
        let planar_plane = "0 for the planar drone (its plane is x–y)";
        if self.initial.position_spread[2] != 0.0 {
            return Err(Error::invalid("initial.position_spread[2]", self.initial.position_spread[2], planar_plane));
        }
        if self.initial.velocity_spread[2] != 0.0 {
            return Err(Error::invalid("initial.velocity_spread[2]", self.initial.velocity_spread[2], planar_plane));
        }
        if self.lqr.is_some() {
            return Err(not_planar("lqr", "the planar batch has no LQR controller yet"));
        }
        self.config().validate()?;
        if self.sim.controller == ControllerKind::Lqr {
            return Err(Error::invalid(
                "sim.controller",
                "lqr",
                "cascaded or direct (the planar batch has no LQR controller yet)",
            ));
        }
        self.setpoint.validate("setpoint")
    }

    /// The vehicle kind (default quadrotor).
    pub fn vehicle_kind(&self) -> VehicleKind {
        self.vehicle.kind.unwrap_or_default()
    }

    /// Physical parameters of a planar scenario: the planar preset with the overrides
    /// that apply to it (see [`VehicleKind::Planar`]); an error names an override that
    /// does not apply.
    pub fn planar_params(&self) -> Result<PlanarParams> {
        let v = &self.vehicle;
        let preset = match v.preset.unwrap_or(Preset::Crazyflie) {
            Preset::Crazyflie => PlanarPreset::Crazyflie,
            other => return Err(Error::invalid("vehicle.preset", other.name(), "crazyflie (the only planar preset)")),
        };
        let reject = |field: &str, given: bool| {
            if given {
                Err(Error::invalid(
                    format!("vehicle.{field}"),
                    "given",
                    "absent for vehicle.kind = \"planar\" (not a planar parameter)",
                ))
            } else {
                Ok(())
            }
        };
        reject("inertia", v.inertia.is_some())?;
        reject("layout", v.layout.is_some())?;
        reject("thrust_coeff", v.thrust_coeff.is_some())?;
        reject("torque_ratio", v.torque_ratio.is_some())?;
        reject("drag", v.drag.is_some())?;
        let mut p = preset.params();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = v.$f { p.$f = x; } )* };
        }
        set!(mass, thrust_min, thrust_max, tau_up, tau_down);
        if let Some(arm) = v.arm_length {
            p.arm = arm;
        }
        Ok(p)
    }

    /// Gains of a planar scenario: the planar preset's (`[gains]` overrides are not
    /// supported for the planar drone yet, and are an error).
    pub fn planar_gains(&self) -> Result<PlanarGains> {
        if self.gains != GainOverrides::default() {
            return Err(Error::invalid(
                "gains",
                "overrides",
                "absent for vehicle.kind = \"planar\" (the planar preset's gains are used)",
            ));
        }
        Ok(PlanarPreset::Crazyflie.gains())
    }

    /// Initial states of a planar scenario, from the same generator streams as
    /// [`Scenario::initial_states`] (x, y: streams 0, 1; vx, vy: 3, 4; θ: 6, spread
    /// `yaw_spread`), around the x–y of `initial.position`, else of the trajectory's
    /// start, else `(0, 1)`.
    pub fn planar_initial_states(&self) -> Vec<PlanarInitialState> {
        let s = &self.initial;
        let nominal = match (s.position, self.trajectory().ok().flatten()) {
            (Some(p), _) => [p[0], p[1]],
            (None, Some(t)) => {
                let p = t.sample(0.0).pos;
                [p[0], p[1]]
            }
            (None, None) => [0.0, 1.0],
        };
        (0..self.drones)
            .map(|i| {
                let u = |stream: u32, half: f32| {
                    if half == 0.0 {
                        0.0
                    } else {
                        uniform_range(self.seed, i as u32, 0, stream, -half, half)
                    }
                };
                PlanarInitialState {
                    position: std::array::from_fn(|k| nominal[k] + u(k as u32, s.position_spread[k])),
                    velocity: std::array::from_fn(|k| u(3 + k as u32, s.velocity_spread[k])),
                    theta: u(6, s.yaw_spread),
                    omega: 0.0,
                }
            })
            .collect()
    }

    /// A planar builder for this scenario (see [`VehicleKind::Planar`]).
    pub fn planar_builder(&self) -> Result<PlanarSimBuilder> {
        let p = self.setpoint;
        let builder = PlanarSim::builder(self.drones)
            .backend(self.backend)
            .params(self.planar_params()?)
            .gains(self.planar_gains()?)
            .config(self.config())
            .setpoints(PlanarReference {
                pos: [p.position[0], p.position[1]],
                vel: [p.velocity[0], p.velocity[1]],
                acc: [p.acceleration[0], p.acceleration[1]],
                ..Default::default()
            })
            .initial(PerDrone::each(self.planar_initial_states()));
        Ok(match self.trajectory()? {
            Some(t) => builder.trajectories(t),
            None => builder,
        })
    }

    /// The vehicle preset.
    pub fn preset(&self) -> Preset {
        self.vehicle.preset.unwrap_or(Preset::Crazyflie)
    }

    /// Physical parameters: the preset with the overrides applied.
    pub fn params(&self) -> QuadParams {
        let v = &self.vehicle;
        let mut p = self.preset().params();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = v.$f { p.$f = x; } )* };
        }
        set!(mass, inertia, thrust_coeff, torque_ratio, thrust_min, thrust_max, tau_up, tau_down, drag);
        if v.layout.is_some() || v.arm_length.is_some() {
            let preset_layout = match self.preset() {
                Preset::Crazyflie => RotorLayout::X,
                Preset::Hummingbird => RotorLayout::Plus,
            };
            let arm = p.rotors[0].position[0].hypot(p.rotors[0].position[1]);
            p = p.with_layout(v.layout.unwrap_or(preset_layout), v.arm_length.unwrap_or(arm));
        }
        p
    }

    /// Gains: the preset's defaults with the overrides applied.
    pub fn gains(&self) -> Gains {
        let o = &self.gains;
        let mut g = self.preset().gains();
        macro_rules! set {
            ($($f:ident),*) => { $( if let Some(x) = o.$f { g.$f = x; } )* };
        }
        set!(kp_pos, kd_pos, ki_pos, i_limit, kp_att, kd_att);
        g
    }

    /// The batch settings.
    pub fn config(&self) -> SimConfig {
        SimConfig {
            dt: self.sim.dt,
            integrator: self.sim.integrator,
            controller: self.sim.controller,
            ctrl_decimation: self.sim.ctrl_decimation,
            settle_band: self.sim.settle_band,
            ground_z: self.sim.ground_z,
            feedforward: self.sim.feedforward,
            disturbance: self.disturbance,
            ..SimConfig::default()
        }
    }

    /// The trajectory, solved (`None` without a `[trajectory]` table).
    pub fn trajectory(&self) -> Result<Option<Trajectory>> {
        self.trajectory.as_ref().map(|t| t.build()).transpose()
    }

    /// Simulated duration (s): `sim.duration`, else the trajectory's duration + 1 s, else 5 s.
    pub fn duration(&self) -> f64 {
        match (self.sim.duration, self.trajectory().ok().flatten()) {
            (Some(d), _) => d as f64,
            (None, Some(t)) => t.duration() + 1.0,
            (None, None) => 5.0,
        }
    }

    /// Number of physics steps in the duration.
    pub fn steps(&self) -> u64 {
        (self.duration() / self.sim.dt as f64).round().max(1.0) as u64
    }

    /// Initial states, drawn from the counter-based generator (stream 0–6), around
    /// `initial.position` (or the trajectory's start when the file gives no position).
    pub fn initial_states(&self) -> Vec<InitialState> {
        let s = &self.initial;
        let nominal = match (s.position, self.trajectory().ok().flatten()) {
            (Some(p), _) => p,
            (None, Some(t)) => t.sample(0.0).pos,
            (None, None) => [0.0, 0.0, 1.0],
        };
        (0..self.drones)
            .map(|i| {
                let u = |stream: u32, half: f32| {
                    if half == 0.0 {
                        0.0
                    } else {
                        uniform_range(self.seed, i as u32, 0, stream, -half, half)
                    }
                };
                let yaw = u(6, s.yaw_spread) as f64;
                InitialState {
                    position: std::array::from_fn(|k| nominal[k] + u(k as u32, s.position_spread[k])),
                    velocity: std::array::from_fn(|k| u(3 + k as u32, s.velocity_spread[k])),
                    attitude: [0.0, 0.0, (0.5 * yaw).sin() as f32, (0.5 * yaw).cos() as f32],
                    omega: [0.0; 3],
                }
            })
            .collect()
    }

    /// The LQR gain of `[lqr]`, if given (designed for the scenario's vehicle).
    pub fn lqr_gain(&self) -> Result<Option<LqrGain>> {
        match &self.lqr {
            None => Ok(None),
            Some(spec) => {
                LqrGain::design(&self.params(), &spec.q_diag, &spec.r_diag).map(|(g, _)| Some(g)).map_err(|e| match e {
                    Error::Length { field, got, expected } => {
                        Error::Length { field: format!("lqr.{field}"), got, expected }
                    }
                    other => other,
                })
            }
        }
    }

    /// A builder for this scenario (backend included).
    pub fn builder(&self) -> SimBuilder {
        let builder = Sim::builder(self.drones);
        let builder = match self.lqr_gain() {
            Ok(Some(g)) => builder.lqr_gains(g),
            _ => builder,
        };
        let builder = match self.trajectory() {
            Ok(Some(t)) => builder.trajectories(t),
            _ => builder,
        };
        builder
            .params(self.params())
            .gains(self.gains())
            .config(self.config())
            .setpoints(self.setpoint)
            .initial(PerDrone::each(self.initial_states()))
            .backend(self.backend)
    }
}

/// What `quadbatch run` reports.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RunSummary {
    /// Scenario file, or `<built-in>`.
    pub scenario: PathBuf,
    /// Backend that ran it and why.
    pub backend: String,
    /// Number of drones.
    pub drones: usize,
    /// Physics steps.
    pub steps: u64,
    /// Simulated time (s).
    pub sim_time_s: f64,
    /// Integrator name.
    pub integrator: String,
    /// Drones running at the end within the settle band of their target.
    pub converged: usize,
    /// Drones flagged diverged.
    pub diverged: usize,
    /// Drones flagged crashed.
    pub crashed: usize,
    /// Per-drone RMS position error over the run (m): mean.
    pub rms_position_error_m: f64,
    /// Per-drone RMS position error: 50th, 90th, 99th percentile and maximum (m).
    pub rms_position_error_percentiles_m: Percentiles,
    /// Final position error: 50th, 90th, 99th percentile and maximum (m).
    pub final_position_error_percentiles_m: Percentiles,
    /// Settle time: 50th, 90th, 99th percentile and maximum (s).
    pub settle_time_percentiles_s: Percentiles,
    /// Wall-clock time of the stepping (s), excluding setup.
    pub wall_s: f64,
    /// Drone-steps per second of wall-clock time.
    pub drone_steps_per_s: f64,
}

/// Order statistics of a per-drone quantity.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Percentiles {
    /// Median.
    pub p50: f64,
    /// 90th percentile.
    pub p90: f64,
    /// 99th percentile.
    pub p99: f64,
    /// Maximum.
    pub max: f64,
}

impl Percentiles {
    /// Nearest-rank percentiles of `values` (NaN-free; empty gives zeros).
    pub fn of(mut values: Vec<f64>) -> Self {
        if values.is_empty() {
            return Percentiles { p50: 0.0, p90: 0.0, p99: 0.0, max: 0.0 };
        }
        values.sort_by(f64::total_cmp);
        let at = |q: f64| values[((q * values.len() as f64).ceil() as usize).clamp(1, values.len()) - 1];
        Percentiles { p50: at(0.5), p90: at(0.9), p99: at(0.99), max: values[values.len() - 1] }
    }
}

impl RunSummary {
    /// Summarizes a finished run (errors against each drone's setpoint or trajectory).
    pub fn new(scenario: PathBuf, sim: &Sim, wall_s: f64) -> Self {
        let state = sim.state();
        let error = |i: usize| {
            let target = sim.target_position(i);
            (0..3).map(|k| (state.pos[k][i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt()
        };
        let run = RunFacts {
            backend: sim.backend_note().to_string(),
            drones: sim.drones(),
            steps: sim.steps_taken(),
            sim_time_s: sim.time(),
            config: sim.config(),
            metrics: sim.metrics(),
        };
        Self::summarize(scenario, run, |i| sim.status(i), error, wall_s)
    }

    /// Summarizes a finished planar run (errors in the plane against each drone's
    /// setpoint or trajectory x–y).
    pub fn new_planar(scenario: PathBuf, sim: &PlanarSim, wall_s: f64) -> Self {
        let state = sim.state();
        let error = |i: usize| {
            let target = sim.target_position(i);
            (0..2).map(|k| (state.pos[k][i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt()
        };
        let run = RunFacts {
            backend: sim.backend_note().to_string(),
            drones: sim.drones(),
            steps: sim.steps_taken(),
            sim_time_s: sim.time(),
            config: sim.config(),
            metrics: sim.metrics(),
        };
        Self::summarize(scenario, run, |i| sim.status(i), error, wall_s)
    }

    fn summarize(
        scenario: PathBuf,
        run: RunFacts<'_>,
        status: impl Fn(usize) -> Status,
        final_error: impl Fn(usize) -> f64,
        wall_s: f64,
    ) -> Self {
        let n = run.drones;
        let metrics = run.metrics;
        let band = run.config.settle_band as f64;
        let mut rms = Vec::with_capacity(n);
        let mut fin = Vec::with_capacity(n);
        let mut settle = Vec::with_capacity(n);
        let (mut converged, mut diverged, mut crashed) = (0, 0, 0);
        for i in 0..n {
            let e = final_error(i);
            match status(i) {
                Status::Diverged => diverged += 1,
                Status::Crashed => crashed += 1,
                _ => {
                    if e < band {
                        converged += 1;
                    }
                    rms.push(metrics.rms_error(i) as f64);
                    fin.push(e);
                    settle.push(metrics.settle_time[0][i] as f64);
                }
            }
        }
        let mean = if rms.is_empty() { 0.0 } else { rms.iter().sum::<f64>() / rms.len() as f64 };
        let steps = run.steps;
        RunSummary {
            scenario,
            backend: run.backend,
            drones: n,
            steps,
            sim_time_s: run.sim_time_s,
            integrator: run.config.integrator.name().to_string(),
            converged,
            diverged,
            crashed,
            rms_position_error_m: mean,
            rms_position_error_percentiles_m: Percentiles::of(rms),
            final_position_error_percentiles_m: Percentiles::of(fin),
            settle_time_percentiles_s: Percentiles::of(settle),
            wall_s,
            drone_steps_per_s: n as f64 * steps as f64 / wall_s.max(1e-12),
        }
    }
}

/// What a summary reads about a finished run of either vehicle.
struct RunFacts<'a> {
    backend: String,
    drones: usize,
    steps: u64,
    sim_time_s: f64,
    config: &'a SimConfig,
    metrics: &'a crate::batch::Metrics,
}

/// Runs a scenario to its end, stepping in calls of at most `chunk` steps (the callback
/// sees the progress after each), and summarizes it. A planar scenario
/// (`vehicle.kind = "planar"`) runs a [`PlanarSim`] and is summarized the same way.
pub fn run_scenario(
    scenario: &Scenario,
    name: PathBuf,
    chunk: u32,
    mut progress: impl FnMut(u64, u64),
) -> Result<RunSummary> {
    if scenario.vehicle_kind() == VehicleKind::Planar {
        let mut sim = scenario.planar_builder()?.build()?;
        let total = scenario.steps();
        let start = std::time::Instant::now();
        let mut done = 0u64;
        while done < total {
            let k = (total - done).min(chunk.max(1) as u64) as u32;
            sim.step(k)?;
            done += k as u64;
            progress(done, total);
        }
        let wall = start.elapsed().as_secs_f64();
        return Ok(RunSummary::new_planar(name, &sim, wall));
    }
    let mut sim = scenario.builder().build()?;
    let total = scenario.steps();
    let start = std::time::Instant::now();
    let mut done = 0u64;
    while done < total {
        let k = (total - done).min(chunk.max(1) as u64) as u32;
        sim.step(k)?;
        done += k as u64;
        progress(done, total);
    }
    let wall = start.elapsed().as_secs_f64();
    Ok(RunSummary::new(name, &sim, wall))
}
