//! The sweep spec: a TOML file, typed (unknown keys are errors) and validated into
//! [`Dimension`]s and settings. Every error names the key, e.g.
//! `sweep.gains.kp_pos_xy.min`.

use super::gains::{GainFamily, GainName, GainSet, LqrWeights};
use crate::batch::{ControllerKind, FeedForward, RandomDisturbance, SimConfig};
use crate::control::lqr::{LqrGain, QUAD_INPUTS, QUAD_STATES};
use crate::control::Gains;
use crate::error::{Error, Result};
use crate::model::{Integrator, QuadParams};
use crate::planar::{PlanarParams, PlanarPreset};
use crate::scenario::{GainOverrides, LqrSpec, Scenario, TrajectorySpec, VehicleKind, VehicleSpec};
use crate::sim::BackendKind;
use crate::trajectory::Trajectory;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::Path;

/// The built-in sweep (`quadbatch sweep` without a spec): a Crazyflie, position `kp × kd`
/// on all three axes, a 32 × 32 log grid, 16 randomized drones per gain set, a step of
/// about 1 m from a scattered start, 5 s under gusts and impulses.
pub const BUILTIN_SPEC: &str = include_str!("builtin.toml");

/// Most gain sets in one sweep (every gain set's result is kept in memory, ~300 bytes
/// each; the drones are flown in bounded batches).
pub const MAX_GAIN_SETS: u64 = 1 << 26;

/// A Monte-Carlo gain sweep. Every table is optional except `[sweep]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepSpec {
    /// Seed of every random draw: gain samples, per-drone spread, gusts and impulses.
    #[serde(default = "default_seed")]
    pub seed: u64,
    /// Backend (`cpu`, `gpu`, `auto`); the command line's `--backend` overrides it.
    #[serde(default)]
    pub backend: BackendKind,
    /// Vehicle kind (`quadrotor`, `planar`), preset and parameter overrides (as in a
    /// scenario file; see [`VehicleKind::Planar`] for which overrides the planar drone
    /// takes).
    #[serde(default)]
    pub vehicle: VehicleSpec,
    /// Base gains of the quadrotor's cascaded controller: the preset's, with these
    /// overrides; swept gains replace them. Not allowed for the planar drone (its
    /// preset's gains are the base).
    #[serde(default)]
    pub gains: GainOverrides,
    /// Base LQR weights for `sim.controller = "lqr"` (`q_diag`: 12, `r_diag`: 4; default
    /// Bryson's rule for the nominal vehicle); swept weights replace their entries.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub lqr: Option<LqrSpec>,
    /// Time step, integrator, control rate, horizon, failure thresholds.
    #[serde(default)]
    pub sim: SimSettings,
    /// Which gains to sweep and how.
    pub sweep: SweepTable,
    /// What every drone flies.
    #[serde(default)]
    pub task: TaskSpec,
    /// The trajectory of `task.kind = "trajectory"`: the `[trajectory]` table of scenario
    /// files ([`TrajectorySpec`]: `figure8`, `circle`, `lemniscate`, `waypoints`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub trajectory: Option<TrajectorySpec>,
    /// Per-drone spread of parameters and initial state (the Monte-Carlo part).
    #[serde(default)]
    pub randomize: RandomizeSpec,
    /// Constant wind, gusts and impulses.
    #[serde(default)]
    pub disturbance: DisturbanceSpec,
    /// How gain sets are ranked.
    #[serde(default)]
    pub cost: CostSpec,
    /// What is written.
    #[serde(default)]
    pub output: OutputSpec,
}

fn default_seed() -> u64 {
    1
}

/// Simulation settings of a sweep.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimSettings {
    /// Physics time step (s), in (0, 0.1].
    pub dt: f32,
    /// Integrator (`euler`, `semi-implicit-euler`, `rk4`).
    pub integrator: Integrator,
    /// Controller: `cascaded` (sweeps its gains) or `lqr` (quadrotor only; sweeps the
    /// LQR weights, one design per gain set).
    pub controller: ControllerKind,
    /// The controller runs every this many physics steps (≥ 1).
    pub ctrl_decimation: i64,
    /// Feed-forward terms of a trajectory's reference the cascaded controller uses
    /// (`off`, `acceleration`, `full`); a setpoint has none, so step and hover tasks do
    /// not depend on it.
    pub feedforward: FeedForward,
    /// Horizon: simulated time per drone (s).
    pub duration: f32,
    /// A drone counts as settled once its position error stays below this (m).
    pub settle_band: f32,
    /// Flag drones that go below `ground_z` as crashed.
    pub ground: bool,
    /// Ground height (m, world z).
    pub ground_z: f32,
    /// A drone farther than this from the origin is flagged diverged (m).
    pub max_position: f32,
    /// A drone spinning faster than this about a body axis is flagged diverged (rad/s).
    pub max_rate: f32,
}

/// How gain sets are generated.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Method {
    /// Every combination of each gain's values (the last gain varies fastest).
    #[default]
    Grid,
    /// `samples` independent uniform draws in each gain's `[min, max]`.
    Random,
    /// Latin hypercube: `samples` draws, each gain's range cut into `samples` strata
    /// with exactly one draw in each.
    Lhs,
    /// The first `samples` points of the Sobol sequence (Joe–Kuo direction numbers,
    /// unscrambled; at most 15 gains).
    Sobol,
}

impl Method {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            Method::Grid => "grid",
            Method::Random => "random",
            Method::Lhs => "lhs",
            Method::Sobol => "sobol",
        }
    }
}

/// `[sweep]`: the gains and the Monte-Carlo repetitions.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SweepTable {
    /// `grid` (default), `random`, `lhs` or `sobol`.
    #[serde(default)]
    pub method: Method,
    /// Number of gain sets for `random`, `lhs`, `sobol` (a grid has the product of its
    /// steps).
    #[serde(default)]
    pub samples: Option<i64>,
    /// Randomized drones per gain set (≥ 1).
    #[serde(default = "default_repetitions")]
    pub repetitions: i64,
    /// The swept gains by name (see [`GainName`]), e.g. `[sweep.gains.kp_pos_xy]`.
    pub gains: BTreeMap<String, GainRange>,
}

fn default_repetitions() -> i64 {
    16
}

/// Spacing of a range.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Scale {
    /// Evenly spaced (grid) or uniform (samples) in the value.
    #[default]
    Linear,
    /// Evenly spaced or uniform in the logarithm; bounds must be > 0.
    Log,
}

/// One swept gain: explicit `values` (grid only) or `min`/`max` (with `steps` for a
/// grid) and a `scale`.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GainRange {
    /// Explicit grid values (each ≥ 0).
    pub values: Option<Vec<f64>>,
    /// Lower bound (≥ 0).
    pub min: Option<f64>,
    /// Upper bound (≥ min).
    pub max: Option<f64>,
    /// Grid points from `min` to `max` inclusive (≥ 1; 1 needs `min == max`).
    pub steps: Option<i64>,
    /// `linear` (default) or `log`.
    #[serde(default)]
    pub scale: Scale,
}

/// What a drone flies.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum TaskKind {
    /// Fly from `start` (± the position spread) to the setpoint `target`.
    #[default]
    Step,
    /// Hold `start` (the setpoint) from a scattered start, under wind and gusts.
    Hover,
    /// Fly the spec's `[trajectory]` from its start (± the position spread); the metrics
    /// measure the error against the trajectory's position at each step.
    Trajectory,
}

/// `[task]`. Without the table: a step from (0, 0, 1) to (1, 0, 1.5).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TaskSpec {
    /// `step` (default), `hover` or `trajectory`.
    pub kind: TaskKind,
    /// Nominal start position, world frame (m); for `hover` also the setpoint. Default
    /// (0, 0, 1), or (0, 1, 0) for the planar drone (its plane is x–y, y up). Not
    /// allowed for `trajectory` (the drones start at the trajectory's start).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub start: Option<[f32; 3]>,
    /// Setpoint of a `step` (m), required in a `[task]` table of kind `step`; not allowed
    /// for the other kinds. (Without a `[task]` table the task is the default step.)
    #[serde(default)]
    pub target: Option<[f32; 3]>,
    /// Setpoint yaw (rad); with a trajectory (which has no yaw of its own) the yaw held.
    /// Quadrotor only.
    pub yaw: f32,
}

/// `[randomize]`: per-drone spread, uniform in `±` the given half-width. Relative
/// spreads scale the preset value by `U(1 − s, 1 + s)`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RandomizeSpec {
    /// Common random numbers: repetition `r` of every gain set flies the same drone
    /// (parameters, start, constant wind), so gain sets are compared on equal terms.
    /// `false` draws every drone independently (keyed by its global index). Gusts and
    /// impulses are always independent per drone.
    pub common: bool,
    /// Relative mass spread, in [0, 1).
    pub mass: f32,
    /// Relative inertia spread (one factor for all three axes), in [0, 1).
    pub inertia: f32,
    /// Relative thrust-coefficient spread, in [0, 1).
    pub thrust_coeff: f32,
    /// Relative spread of each rotor time constant (up and down drawn apart), in [0, 1).
    pub rotor_tau: f32,
    /// Relative arm-length spread (rotor positions scaled), in [0, 1).
    pub arm_length: f32,
    /// Start position half-width per world axis (m).
    pub position: [f32; 3],
    /// Start velocity half-width per world axis (m/s).
    pub velocity: [f32; 3],
    /// Start roll and pitch half-width (rad).
    pub tilt: f32,
    /// Start yaw half-width (rad).
    pub yaw: f32,
    /// Constant wind force half-width per world axis (N), added to `disturbance.wind`.
    pub wind: [f32; 3],
}

impl RandomizeSpec {
    /// True if any physical parameter is spread.
    pub fn spreads_params(&self) -> bool {
        self.mass > 0.0
            || self.inertia > 0.0
            || self.thrust_coeff > 0.0
            || self.rotor_tau > 0.0
            || self.arm_length > 0.0
    }

    /// True if the initial state is spread.
    pub fn spreads_initial(&self) -> bool {
        self.position.iter().chain(&self.velocity).any(|&s| s > 0.0) || self.tilt > 0.0 || self.yaw > 0.0
    }

    /// True if the constant wind is spread.
    pub fn spreads_wind(&self) -> bool {
        self.wind.iter().any(|&s| s > 0.0)
    }
}

/// `[disturbance]`: constant wind plus the in-step random process of
/// [`RandomDisturbance`] (keyed by the sweep's seed and each drone's global index).
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DisturbanceSpec {
    /// Constant wind force, world frame (N).
    pub wind: [f32; 3],
    /// Stationary standard deviation of the gust force per world axis (N).
    pub gust_std: [f32; 3],
    /// Gust correlation time (s); > 0 when gusts are on.
    pub gust_tau: f32,
    /// Mean number of random impulses per second (1/s).
    pub impulse_rate: f32,
    /// Standard deviation of each force-impulse component (N·s).
    pub impulse_force_std: f32,
    /// Standard deviation of each torque-impulse component (N·m·s).
    pub impulse_torque_std: f32,
}

/// Which order statistic of a gain set's drones enters the cost.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Statistic {
    /// Mean over the drones that did not fail.
    #[default]
    Mean,
    /// Median.
    P50,
    /// 90th percentile (a robust "worst typical" drone).
    P90,
    /// Worst drone.
    Max,
}

/// `[cost]`: `cost = Σ weight · statistic(metric) + failure_rate · (crashed or diverged
/// fraction)`, over the drones that did not fail; a gain set whose drones all fail costs
/// `inf`. Defaults: `rms_error = 1`, `failure_rate = 10`, the rest 0, statistic `mean`:
/// the mean RMS position error in metres plus 0.1 m per percent of failed drones.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct CostSpec {
    /// Statistic over a gain set's drones: `mean` (default), `p50`, `p90`, `max`.
    pub statistic: Statistic,
    /// Weight of the RMS position error (1/m).
    pub rms_error: f64,
    /// Weight of the integrated squared position error (1/(m²·s)).
    pub ise: f64,
    /// Weight of the largest position error (1/m).
    pub max_error: f64,
    /// Weight of the position error at the end of the horizon (1/m).
    pub final_error: f64,
    /// Weight of the settle time (1/s).
    pub settle_time: f64,
    /// Weight of the effort relative to hovering (`∫ΣT² dt` over that of hover thrust).
    pub effort: f64,
    /// Weight of the fraction of time a rotor command was saturated.
    pub saturation: f64,
    /// Weight of the fraction of drones that crashed or diverged.
    pub failure_rate: f64,
}

/// `[output]`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct OutputSpec {
    /// Gain sets shown in the terminal table and listed in `summary.json` (≥ 1).
    pub top: i64,
    /// Bins per axis of a heat map over a non-grid gain (2 – 256).
    pub heatmap_bins: i64,
    /// Pairs of swept gains to draw heat maps of, `[["kp_pos", "kd_pos"]]`; default
    /// every pair (at most 6).
    pub heatmaps: Option<Vec<[String; 2]>>,
}

/// A validated swept gain.
#[derive(Clone, Debug, PartialEq)]
pub struct Dimension {
    /// The gain.
    pub name: GainName,
    /// Grid values (for a grid), as the gains use them (f32).
    pub values: Vec<f32>,
    /// Range for sampled methods (and the extent of a grid).
    pub min: f64,
    /// Upper end of the range.
    pub max: f64,
    /// Spacing.
    pub scale: Scale,
}

impl Dimension {
    /// Maps `u ∈ [0, 1)` into the range.
    pub fn at(&self, u: f64) -> f32 {
        let v = match self.scale {
            Scale::Linear => self.min + (self.max - self.min) * u,
            Scale::Log => (self.min.ln() + (self.max / self.min).ln() * u).exp(),
        };
        v.clamp(self.min, self.max) as f32
    }
}

impl SweepSpec {
    /// Parses and validates a spec from TOML text; `path` is only used in errors.
    pub fn from_toml(text: &str, path: &Path) -> Result<Self> {
        crate::config_file::parse(text, path, Self::validate)
    }

    /// Reads, parses and validates a spec file.
    pub fn load(path: &Path) -> Result<Self> {
        crate::config_file::load(path, Self::validate)
    }

    /// The built-in spec ([`BUILTIN_SPEC`]).
    pub fn builtin() -> Result<Self> {
        Self::from_toml(BUILTIN_SPEC, Path::new("<built-in>"))
    }

    /// Checks everything the TOML types do not; errors are [`Error::Config`] naming the
    /// key.
    pub fn validate(&self, path: &Path) -> Result<()> {
        self.check().map_err(|e| Error::Config { path: path.to_path_buf(), message: e.to_string() })
    }

    /// Physics steps per drone: `round(duration / dt)`, at least 1.
    pub fn steps(&self) -> u64 {
        (self.sim.duration as f64 / self.sim.dt as f64).round().max(1.0) as u64
    }

    fn scenario(&self) -> Scenario {
        Scenario { vehicle: self.vehicle.clone(), gains: self.gains.clone(), ..Scenario::default() }
    }

    /// The vehicle kind (`vehicle.kind`, default quadrotor).
    pub fn vehicle_kind(&self) -> VehicleKind {
        self.vehicle.kind.unwrap_or_default()
    }

    /// What the swept names refer to: planar gains for the planar drone, LQR weights for
    /// `sim.controller = "lqr"`, cascaded gains otherwise.
    pub fn family(&self) -> GainFamily {
        match (self.vehicle_kind(), self.sim.controller) {
            (VehicleKind::Planar, _) => GainFamily::Planar,
            (VehicleKind::Quadrotor, ControllerKind::Lqr) => GainFamily::Lqr,
            (VehicleKind::Quadrotor, _) => GainFamily::Cascaded,
        }
    }

    /// The nominal quadrotor: the preset with the `[vehicle]` overrides.
    pub fn params(&self) -> QuadParams {
        self.scenario().params()
    }

    /// The nominal planar drone: the planar preset with the `[vehicle]` overrides that
    /// apply to it (an error names one that does not).
    pub fn planar_params(&self) -> Result<PlanarParams> {
        self.scenario().planar_params()
    }

    /// The base gains of the quadrotor's cascaded controller: the preset's defaults with
    /// the `[gains]` overrides.
    pub fn base_gains(&self) -> Gains {
        self.scenario().gains()
    }

    /// The base LQR weights: `[lqr]`'s `q_diag` and `r_diag`, else Bryson's rule for
    /// the nominal vehicle ([`LqrGain::default_weights`]).
    pub fn lqr_weights(&self) -> Result<LqrWeights> {
        match &self.lqr {
            None => {
                let (q, r) = LqrGain::default_weights(&self.params());
                Ok(LqrWeights { q, r })
            }
            Some(spec) => {
                let q = <[f64; QUAD_STATES]>::try_from(spec.q_diag.as_slice()).map_err(|_| Error::Length {
                    field: "lqr.q_diag".into(),
                    got: spec.q_diag.len(),
                    expected: QUAD_STATES,
                })?;
                let r = <[f64; QUAD_INPUTS]>::try_from(spec.r_diag.as_slice()).map_err(|_| Error::Length {
                    field: "lqr.r_diag".into(),
                    got: spec.r_diag.len(),
                    expected: QUAD_INPUTS,
                })?;
                Ok(LqrWeights { q, r })
            }
        }
    }

    /// The base parameter set the swept values are written into, of [`SweepSpec::family`].
    pub fn base_set(&self) -> Result<GainSet> {
        Ok(match self.family() {
            GainFamily::Cascaded => GainSet::Cascaded(self.base_gains()),
            GainFamily::Planar => GainSet::Planar(PlanarPreset::Crazyflie.gains()),
            GainFamily::Lqr => GainSet::Lqr(self.lqr_weights()?),
        })
    }

    /// The trajectory of a `trajectory` task, solved on the host (`None` for the other
    /// kinds). Errors name the `trajectory.*` key.
    pub fn trajectory(&self) -> Result<Option<Trajectory>> {
        if self.task.kind != TaskKind::Trajectory {
            return Ok(None);
        }
        match &self.trajectory {
            Some(t) => t.build().map(Some),
            None => Err(Error::invalid(
                "trajectory",
                "(missing)",
                "a [trajectory] table (kind = figure8 | circle | lemniscate | waypoints) for task.kind = trajectory",
            )),
        }
    }

    /// The nominal start position (m): the trajectory's start for a trajectory task,
    /// else `task.start` (default (0, 0, 1), or (0, 1, 0) for the planar drone).
    pub fn start(&self) -> Result<[f32; 3]> {
        if let Some(t) = self.trajectory()? {
            return Ok(t.sample(0.0).pos);
        }
        Ok(self.task.start.unwrap_or(match self.vehicle_kind() {
            VehicleKind::Planar => [0.0, 1.0, 0.0],
            VehicleKind::Quadrotor => [0.0, 0.0, 1.0],
        }))
    }

    /// The setpoint position of a step or hover task (m): `task.target` for a step, the
    /// start for a hover (and, unused, for a trajectory).
    pub fn setpoint(&self) -> Result<[f32; 3]> {
        match (self.task.kind, self.task.target) {
            (TaskKind::Step, Some(t)) => Ok(t),
            _ => self.start(),
        }
    }

    /// The batch settings (the random disturbance keyed by [`SweepSpec::seed`]). For the
    /// planar drone, a disturbance without gusts and impulses is
    /// [`RandomDisturbance::default`] (the seed of a process that is off is not kept, so
    /// a planar batch without random disturbances sees none).
    pub fn config(&self) -> SimConfig {
        let s = &self.sim;
        let d = &self.disturbance;
        let disturbance = RandomDisturbance {
            seed: self.seed,
            gust_std: d.gust_std,
            gust_tau: d.gust_tau,
            impulse_rate: d.impulse_rate,
            impulse_force_std: d.impulse_force_std,
            impulse_torque_std: d.impulse_torque_std,
        };
        let off = RandomDisturbance { seed: RandomDisturbance::default().seed, ..disturbance };
        let disturbance = if self.vehicle_kind() == VehicleKind::Planar && off == RandomDisturbance::default() {
            off
        } else {
            disturbance
        };
        SimConfig {
            dt: s.dt,
            integrator: s.integrator,
            controller: s.controller,
            ctrl_decimation: s.ctrl_decimation.clamp(1, u32::MAX as i64) as u32,
            feedforward: s.feedforward,
            settle_band: s.settle_band,
            ground_z: s.ground.then_some(s.ground_z),
            max_position: s.max_position,
            max_rate: s.max_rate,
            disturbance,
        }
    }
}
