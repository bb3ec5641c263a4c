//! [`EnvConfig`]: everything a quadrotor [`VecEnv`](crate::env::VecEnv) is built from —
//! task, action mode, autoreset mode, decimation, episode length, observation layout and
//! noise, reward weights, termination limits, reset distribution and domain
//! randomization. A plain serde struct, so it reads from TOML (`EnvConfig::from_toml`)
//! or, in the Python package, from keyword arguments; every field has a default.

use crate::env::config::{
    check_half_widths, check_positive_all, check_tilt_limit, env_config, ObsNoise, Randomization,
};
use crate::error::{check_positive, Error, Result};
use crate::model::presets::Preset;
use crate::model::QuadParams;
use crate::Gains;
use serde::{Deserialize, Serialize};

/// What an action means. Every action component is in `[-1, 1]` (values outside are
/// clipped) and is mapped to a physical command per drone, with that drone's own
/// (possibly randomized) parameters.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum ActionMode {
    /// 4 rotor thrusts, `T_i = T_min + (a_i + 1)/2 · (T_max − T_min)` (N), held by the
    /// rotors (with their lag) over the env step; no controller.
    RotorThrusts,
    /// Collective thrust + body rates (4): `c = (a_0 + 1)/2 · c_max` with
    /// `c_max = 4 T_max / m` (m/s², mass-normalized), `ω_d = a_{1..3} ∘ limits.rates`
    /// (rad/s, body frame), tracked by a body-rate loop at the physics rate.
    #[default]
    Ctbr,
    /// Collective thrust + attitude (4): `c` as for CTBR, roll `a_1 · limits.tilt`, pitch
    /// `a_2 · limits.tilt` (rad, Z-Y-X Euler angles, giving the thrust direction) and yaw
    /// `a_3 · π`, tracked by the cascaded controller's attitude loop.
    Attitude,
    /// Velocity setpoint (3): `v_d = a ∘ limits.velocity` (m/s, world frame), yaw 0,
    /// through the cascaded controller with its position gains off.
    Velocity,
    /// Position setpoint (3): `p_d = p_target + a · limits.position` (m, world frame),
    /// yaw 0, through the cascaded controller.
    Position,
}

impl ActionMode {
    /// Name as in config files.
    pub fn name(self) -> &'static str {
        match self {
            ActionMode::RotorThrusts => "rotor-thrusts",
            ActionMode::Ctbr => "ctbr",
            ActionMode::Attitude => "attitude",
            ActionMode::Velocity => "velocity",
            ActionMode::Position => "position",
        }
    }

    /// Parses [`ActionMode::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        use ActionMode::*;
        [RotorThrusts, Ctbr, Attitude, Velocity, Position].into_iter().find(|m| m.name() == s)
    }

    /// Action components per drone.
    pub fn dim(self) -> usize {
        match self {
            ActionMode::RotorThrusts | ActionMode::Ctbr | ActionMode::Attitude => 4,
            ActionMode::Velocity | ActionMode::Position => 3,
        }
    }
}

/// How the attitude enters the observation.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AttitudeObs {
    /// Rotation matrix body → world, row-major (9).
    #[default]
    Matrix,
    /// Unit quaternion `[x, y, z, w]` body → world with `w ≥ 0` (4).
    Quaternion,
}

/// The observation layout (version [`OBS_LAYOUT_VERSION`]) and its noise.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsConfig {
    /// Attitude as a rotation matrix or a quaternion.
    pub attitude: AttitudeObs,
    /// Append the previous action (the one the last step applied; zero after a reset).
    pub previous_action: bool,
    /// Append the four rotor speeds divided by their maximum `sqrt(T_max / k_f)`.
    pub rotor_speeds: bool,
    /// Track task: append this many look-ahead targets, each `p_target(t + j Δ) − p`
    /// (m, world), `j = 1 ..= lookahead`.
    pub lookahead: u32,
    /// Spacing `Δ` of the look-ahead targets (s).
    pub lookahead_dt: f32,
    /// Gaussian noise standard deviations added to the observation (0 = none).
    pub noise: ObsNoise,
}

/// Version of the observation layout written in `docs/env.md`; bumped when it changes.
pub const OBS_LAYOUT_VERSION: u32 = 1;

impl Default for ObsConfig {
    fn default() -> Self {
        ObsConfig {
            attitude: AttitudeObs::Matrix,
            previous_action: true,
            rotor_speeds: false,
            lookahead: 0,
            lookahead_dt: 0.1,
            noise: ObsNoise::default(),
        }
    }
}

/// When an episode terminates (besides a crash into the ground or a divergence of the
/// physics, which always do).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct TerminationConfig {
    /// Terminate when the position leaves `reset.target ± bounds` on any axis (m).
    pub bounds: [f32; 3],
    /// Terminate when the body z axis tilts more than this from the vertical (rad);
    /// π or more disables the check.
    pub max_tilt: f32,
    /// Ground height (m): below it a drone has crashed; `None` disables.
    pub ground_z: Option<f32>,
}

impl Default for TerminationConfig {
    fn default() -> Self {
        TerminationConfig { bounds: [3.0, 3.0, 2.0], max_tilt: 1.4, ground_z: Some(0.0) }
    }
}

/// The reset distribution: each value is drawn uniformly in `centre ± range`, keyed by
/// (seed, drone, episode).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ResetConfig {
    /// Centre of the targets (hover, waypoint) and of the termination box (m).
    pub target: [f32; 3],
    /// Half-widths of the target box (m).
    pub target_range: [f32; 3],
    /// Half-widths of the start position about the target (hover) or the trajectory's
    /// start (track) (m).
    pub position: [f32; 3],
    /// Half-widths of the start velocity (m/s).
    pub velocity: [f32; 3],
    /// Half-widths of the start roll, pitch and yaw (rad).
    pub attitude: [f32; 3],
    /// Half-widths of the start body rates (rad/s).
    pub rates: [f32; 3],
}

impl Default for ResetConfig {
    fn default() -> Self {
        ResetConfig {
            target: [0.0, 0.0, 1.0],
            target_range: [0.5, 0.5, 0.3],
            position: [0.3, 0.3, 0.2],
            velocity: [0.2; 3],
            attitude: [0.2, 0.2, 0.5],
            rates: [0.5; 3],
        }
    }
}

/// Scales of the actions (see [`ActionMode`]).
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ActionLimits {
    /// Body rates at `|a| = 1`, roll, pitch, yaw (rad/s).
    pub rates: [f32; 3],
    /// Roll and pitch at `|a| = 1` (rad).
    pub tilt: f32,
    /// Velocity at `|a| = 1`, per world axis (m/s).
    pub velocity: [f32; 3],
    /// Position offset from the target at `|a| = 1` (m).
    pub position: f32,
}

impl Default for ActionLimits {
    fn default() -> Self {
        ActionLimits { rates: [6.0, 6.0, 3.0], tilt: 0.6, velocity: [2.0; 3], position: 1.0 }
    }
}

env_config! {
    /// Everything a quadrotor [`VecEnv`](crate::env::VecEnv) is built from.
    pub struct EnvConfig {
        action: ActionMode,
        preset: Preset = Preset::Crazyflie,
        params: QuadParams,
        gains: Gains,
        observation: ObsConfig,
        termination: TerminationConfig,
        reset: ResetConfig,
        limits: ActionLimits,
    }
}

impl EnvConfig {
    /// Checks every field; errors name it (e.g. `env.reset.position[2]`).
    pub fn validate(&self) -> Result<()> {
        self.common().validate()?;
        let nominal = self.nominal_params();
        nominal.validate("env.params")?;
        self.nominal_gains().validate("env.gains")?;
        let s = &self.reset;
        let ranges: [(&str, &[f32; 3]); 5] = [
            ("target_range", &s.target_range),
            ("position", &s.position),
            ("velocity", &s.velocity),
            ("attitude", &s.attitude),
            ("rates", &s.rates),
        ];
        for (name, values) in ranges {
            check_half_widths(&format!("env.reset.{name}"), values)?;
        }
        check_inertia_range(&nominal, &self.randomize)?;
        let l = &self.limits;
        check_positive_all("env.limits.rates", &l.rates)?;
        check_positive_all("env.limits.velocity", &l.velocity)?;
        check_tilt_limit("env.limits.tilt", l.tilt)?;
        check_positive("env.limits.position", l.position)
    }
}

/// Every draw of the inertia factors keeps the principal moments a real body's: the
/// triangle inequality holds in the worst case, one moment at the top of the range and
/// the other two at the bottom.
fn check_inertia_range(nominal: &QuadParams, randomize: &Randomization) -> Result<()> {
    if !randomize.inertia.is_on() {
        return Ok(());
    }
    let [lo, hi] = randomize.inertia.support();
    for k in 0..3 {
        let mut p = *nominal;
        p.inertia = std::array::from_fn(|j| nominal.inertia[j] * if j == k { hi } else { lo });
        if p.validate("env.params").is_err() {
            return Err(Error::invalid(
                "env.randomize.inertia",
                format!("factors in [{lo}, {hi}]"),
                format!(
                    "a range that keeps the principal moments valid: inertia[{k}] × {hi} must stay at most the sum of \
                     the other two × {lo}"
                ),
            ));
        }
    }
    Ok(())
}
