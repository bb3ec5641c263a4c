//! [`PlanarEnvConfig`]: everything a [`PlanarVecEnv`](crate::env::PlanarVecEnv) is built
//! from — the quadrotor's tables cut to the plane (x horizontal, y up; one attitude angle
//! θ and its rate), with the same shared tables (task, autoreset, reward, observation
//! noise, randomization). A plain serde struct; every field has a default.

use crate::env::config::{check_half_widths, check_positive_all, check_tilt_limit, env_config, ObsNoise};
use crate::error::{check_non_negative, check_positive, Error, Result};
use crate::planar::{PlanarGains, PlanarParams, PlanarPreset};
use serde::{Deserialize, Serialize};

/// What a planar action means. Every component is in `[-1, 1]` (clipped) and is mapped
/// per drone with its own (possibly randomized) parameters; every mode has 2 components.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PlanarActionMode {
    /// 2 rotor thrusts, `T_i = T_min + (a_i + 1)/2 · (T_max − T_min)` (N); no controller.
    RotorThrusts,
    /// Collective thrust `c = (a_0 + 1)/2 · 2 T_max / m` (m/s²) and pitch rate
    /// `ω_d = a_1 · limits.rate` (rad/s), tracked by the pitch-rate loop at the physics
    /// rate.
    #[default]
    Ctbr,
    /// Collective thrust `c` as for CTBR and pitch `θ_d = a_1 · limits.tilt` (rad),
    /// tracked by the attitude loop of the planar cascaded controller.
    Attitude,
    /// Velocity setpoint `v_d = a ∘ limits.velocity` (m/s, world x and y), through the
    /// cascaded controller with its position gains off.
    Velocity,
    /// Position setpoint `p_d = p_target + a · limits.position` (m), through the cascaded
    /// controller.
    Position,
}

impl PlanarActionMode {
    /// Name as in config files.
    pub fn name(self) -> &'static str {
        match self {
            PlanarActionMode::RotorThrusts => "rotor-thrusts",
            PlanarActionMode::Ctbr => "ctbr",
            PlanarActionMode::Attitude => "attitude",
            PlanarActionMode::Velocity => "velocity",
            PlanarActionMode::Position => "position",
        }
    }

    /// Parses [`PlanarActionMode::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        use PlanarActionMode::*;
        [RotorThrusts, Ctbr, Attitude, Velocity, Position].into_iter().find(|m| m.name() == s)
    }

    /// Action components per drone (2 in every mode).
    pub fn dim(self) -> usize {
        2
    }
}

/// The planar observation layout (version [`PLANAR_OBS_LAYOUT_VERSION`]) and its noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarObsConfig {
    /// Append the previous action (the one the last step applied; zero after a reset).
    pub previous_action: bool,
    /// Append the two rotor speeds over their maximum, `sqrt(T_i / T_max)`.
    pub rotor_speeds: bool,
    /// Track task: append this many look-ahead targets, each `p_target(t + j Δ) − p`
    /// (m, x and y), `j = 1 ..= lookahead`.
    pub lookahead: u32,
    /// Spacing `Δ` of the look-ahead targets (s).
    pub lookahead_dt: f32,
    /// Gaussian noise standard deviations added to the observation (0 = none).
    pub noise: ObsNoise,
}

/// Version of the planar observation layout written in `docs/env.md`.
pub const PLANAR_OBS_LAYOUT_VERSION: u32 = 1;

impl Default for PlanarObsConfig {
    fn default() -> Self {
        PlanarObsConfig {
            previous_action: true,
            rotor_speeds: false,
            lookahead: 0,
            lookahead_dt: 0.1,
            noise: ObsNoise::default(),
        }
    }
}

/// When a planar episode terminates (besides a crash into the ground or a divergence).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarTerminationConfig {
    /// Terminate when the position leaves `reset.target ± bounds` on x or y (m).
    pub bounds: [f32; 2],
    /// Terminate when `|θ|` (the thrust axis from the vertical) exceeds this (rad); π or
    /// more disables the check.
    pub max_tilt: f32,
    /// Ground height along y (m): below it a drone has crashed; `None` disables.
    pub ground_z: Option<f32>,
}

impl Default for PlanarTerminationConfig {
    fn default() -> Self {
        PlanarTerminationConfig { bounds: [3.0, 2.0], max_tilt: 1.4, ground_z: Some(0.0) }
    }
}

/// The planar reset distribution: each value uniform in `centre ± range`, keyed by
/// (seed, drone, episode).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarResetConfig {
    /// Centre of the targets and of the termination box (m, x and y).
    pub target: [f32; 2],
    /// Half-widths of the target box (m).
    pub target_range: [f32; 2],
    /// Half-widths of the start position about the target or the trajectory's start (m).
    pub position: [f32; 2],
    /// Half-widths of the start velocity (m/s).
    pub velocity: [f32; 2],
    /// Half-width of the start attitude θ (rad).
    pub attitude: f32,
    /// Half-width of the start pitch rate (rad/s).
    pub rates: f32,
}

impl Default for PlanarResetConfig {
    fn default() -> Self {
        PlanarResetConfig {
            target: [0.0, 1.0],
            target_range: [0.5, 0.3],
            position: [0.3, 0.2],
            velocity: [0.2; 2],
            attitude: 0.2,
            rates: 0.5,
        }
    }
}

/// Scales of the planar actions (see [`PlanarActionMode`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarActionLimits {
    /// Pitch rate at `|a| = 1` (rad/s).
    pub rate: f32,
    /// Pitch at `|a| = 1` (rad).
    pub tilt: f32,
    /// Velocity at `|a| = 1`, x and y (m/s).
    pub velocity: [f32; 2],
    /// Position offset from the target at `|a| = 1` (m).
    pub position: f32,
}

impl Default for PlanarActionLimits {
    fn default() -> Self {
        PlanarActionLimits { rate: 6.0, tilt: 0.6, velocity: [2.0; 2], position: 1.0 }
    }
}

env_config! {
    /// Everything a [`PlanarVecEnv`](crate::env::PlanarVecEnv) is built from. The
    /// track task's trajectory is flown by its x and y axes; `randomize.torque_ratio`
    /// must stay off (the planar drone has none).
    pub struct PlanarEnvConfig {
        action: PlanarActionMode,
        preset: PlanarPreset = PlanarPreset::Crazyflie,
        params: PlanarParams,
        gains: PlanarGains,
        observation: PlanarObsConfig,
        termination: PlanarTerminationConfig,
        reset: PlanarResetConfig,
        limits: PlanarActionLimits,
    }
}

impl PlanarEnvConfig {
    /// Checks every field; errors name it (e.g. `env.reset.position[1]`).
    pub fn validate(&self) -> Result<()> {
        self.common().validate()?;
        self.nominal_params().validate("env.params")?;
        self.nominal_gains().validate("env.gains")?;
        let s = &self.reset;
        for (name, values) in [("target_range", &s.target_range), ("position", &s.position), ("velocity", &s.velocity)]
        {
            check_half_widths(&format!("env.reset.{name}"), values)?;
        }
        check_non_negative("env.reset.attitude", s.attitude)?;
        check_non_negative("env.reset.rates", s.rates)?;
        if self.randomize.torque_ratio.is_on() {
            return Err(Error::invalid(
                "env.randomize.torque_ratio",
                "a distribution",
                "0 (off): the planar drone has no torque ratio",
            ));
        }
        let l = &self.limits;
        check_positive("env.limits.rate", l.rate)?;
        check_positive_all("env.limits.velocity", &l.velocity)?;
        check_tilt_limit("env.limits.tilt", l.tilt)?;
        check_positive("env.limits.position", l.position)
    }
}
