//! [`EnvConfig`]: everything a [`VecEnv`](super::VecEnv) is built from — task, action
//! mode, autoreset mode, decimation, episode length, observation layout and noise,
//! reward weights, termination limits, reset distribution and domain randomization. A
//! plain serde struct, so it reads from TOML (`EnvConfig::from_toml`) or, in the Python
//! package, from keyword arguments; every field has a default.

use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use crate::model::presets::Preset;
use crate::model::{Integrator, QuadParams};
use crate::scenario::TrajectorySpec;
use crate::sim::BackendKind;
use crate::Gains;
use serde::{Deserialize, Serialize};

/// What the drones are asked to do.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Task {
    /// Hold position at a per-drone target drawn at each reset (`reset.target` ±
    /// `reset.target_range`), starting `reset.position` away from it.
    #[default]
    Hover,
    /// Fly to a per-drone waypoint: start and target drawn independently in the box
    /// `reset.target` ± `reset.target_range`.
    Waypoint,
    /// Track [`EnvConfig::trajectory`], sampled at the episode's own time, starting
    /// `reset.position` away from its start.
    Track,
}

impl Task {
    /// Name as in config files.
    pub fn name(self) -> &'static str {
        match self {
            Task::Hover => "hover",
            Task::Waypoint => "waypoint",
            Task::Track => "track",
        }
    }
}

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

/// When a drone whose episode ended starts its next one (gymnasium's
/// `AutoresetMode`); see the timeline table in `docs/env.md`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum AutoReset {
    /// gymnasium's default: the step that ends an episode returns its last observation
    /// with the flags; the next `step` resets the drone (its action is ignored) and
    /// returns the first observation of the new episode with reward 0 and both flags
    /// false.
    #[default]
    NextStep,
    /// The ending step resets the drone itself: it returns the new episode's first
    /// observation, the ending transition's reward and flags, and the last observation
    /// of the ended episode in `final_obs`.
    SameStep,
    /// No automatic reset: an ended drone is held where it ended (reward 0, the same
    /// flags again) until the caller resets it with a mask.
    Disabled,
}

impl AutoReset {
    /// Name as in config files.
    pub fn name(self) -> &'static str {
        match self {
            AutoReset::NextStep => "next-step",
            AutoReset::SameStep => "same-step",
            AutoReset::Disabled => "disabled",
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

/// Standard deviations of the observation noise, per group, drawn from the
/// counter-based generator keyed by (seed, drone, env step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsNoise {
    /// Position error (m).
    pub position: f32,
    /// Velocity (m/s).
    pub velocity: f32,
    /// Each attitude component (rotation-matrix entry or quaternion component).
    pub attitude: f32,
    /// Body rates (rad/s).
    pub rates: f32,
}

/// Weights of the built-in shaped reward (`docs/env.md`, "Rewards"):
/// `r = alive − position ‖e_p‖ − velocity ‖v − v_target‖ − rates ‖ω‖ − action ‖a‖² −
/// action_rate ‖a − a_prev‖² − crash · [terminated]`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RewardConfig {
    /// Reward per step for staying in the air.
    pub alive: f32,
    /// Weight of the position error norm (1/m).
    pub position: f32,
    /// Weight of the velocity error norm (s/m).
    pub velocity: f32,
    /// Weight of the body-rate norm (s/rad).
    pub rates: f32,
    /// Weight of the squared action norm.
    pub action: f32,
    /// Weight of the squared change of the action since the last step.
    pub action_rate: f32,
    /// Penalty on the step that terminates an episode (crash, divergence, out of the
    /// box, tilt, invalid action).
    pub crash: f32,
}

impl Default for RewardConfig {
    fn default() -> Self {
        RewardConfig {
            alive: 1.0,
            position: 1.0,
            velocity: 0.1,
            rates: 0.02,
            action: 0.01,
            action_rate: 0.01,
            crash: 10.0,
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

/// Domain randomization at each reset: every value is the nominal parameter times
/// `1 + u`, `u` uniform in `±` the given relative half-width (0 = off), drawn per drone
/// and per episode.
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Mass.
    pub mass: f32,
    /// Each principal moment of inertia (drawn per axis).
    pub inertia: f32,
    /// Thrust coefficient `k_f`.
    pub thrust_coeff: f32,
    /// Torque ratio `k_τ`.
    pub torque_ratio: f32,
    /// Rotor time constants (spin-up and spin-down by the same factor).
    pub rotor_tau: f32,
    /// Each linear drag coefficient (drawn per axis).
    pub drag: f32,
}

impl Randomization {
    /// True if any parameter is randomized.
    pub fn any(&self) -> bool {
        [self.mass, self.inertia, self.thrust_coeff, self.torque_ratio, self.rotor_tau, self.drag]
            .iter()
            .any(|&x| x > 0.0)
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

/// Everything a [`VecEnv`](super::VecEnv) is built from.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EnvConfig {
    /// The task.
    pub task: Task,
    /// What an action means.
    pub action: ActionMode,
    /// When ended episodes restart.
    pub autoreset: AutoReset,
    /// Physics steps per env step (e.g. 10: 500 Hz physics, 50 Hz policy).
    pub decimation: u32,
    /// Env steps after which an episode is truncated.
    pub max_episode_steps: u32,
    /// Seed of the reset, randomization and observation-noise streams.
    pub seed: u64,
    /// Random-stream id of drone 0 (drone `i` draws as `drone_id_offset + i`), so a
    /// population split over several envs draws what one env would.
    pub drone_id_offset: u32,
    /// Physics time step (s).
    pub dt: f32,
    /// Integrator.
    pub integrator: Integrator,
    /// Nominal airframe.
    pub preset: Preset,
    /// Nominal parameters replacing the preset's, if given.
    pub params: Option<QuadParams>,
    /// Controller gains of the attitude, velocity and position modes and rate gains
    /// (`kd_att`) of CTBR; the preset's if not given.
    pub gains: Option<Gains>,
    /// Which backend steps the physics.
    pub backend: BackendKind,
    /// Observation layout and noise.
    pub observation: ObsConfig,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Termination limits.
    pub termination: TerminationConfig,
    /// Reset distribution.
    pub reset: ResetConfig,
    /// Domain randomization at reset.
    pub randomize: Randomization,
    /// Action scales.
    pub limits: ActionLimits,
    /// The track task's trajectory (a figure-8 about `reset.target` if not given).
    pub trajectory: Option<TrajectorySpec>,
}

impl Default for EnvConfig {
    fn default() -> Self {
        EnvConfig {
            task: Task::Hover,
            action: ActionMode::Ctbr,
            autoreset: AutoReset::NextStep,
            decimation: 10,
            max_episode_steps: 500,
            seed: 0,
            drone_id_offset: 0,
            dt: 0.002,
            integrator: Integrator::Rk4,
            preset: Preset::Crazyflie,
            params: None,
            gains: None,
            backend: BackendKind::Cpu,
            observation: ObsConfig::default(),
            reward: RewardConfig::default(),
            termination: TerminationConfig::default(),
            reset: ResetConfig::default(),
            randomize: Randomization::default(),
            limits: ActionLimits::default(),
            trajectory: None,
        }
    }
}

impl EnvConfig {
    /// Reads a config from TOML (unknown keys are errors naming the key).
    pub fn from_toml(text: &str) -> Result<Self> {
        let config: EnvConfig = toml::from_str(text).map_err(|e| Error::Config {
            path: "<env config>".into(),
            message: e.to_string().trim_end().to_string(),
        })?;
        config.validate()?;
        Ok(config)
    }

    /// The nominal parameters.
    pub fn nominal_params(&self) -> QuadParams {
        self.params.unwrap_or_else(|| self.preset.params())
    }

    /// The gains.
    pub fn nominal_gains(&self) -> Gains {
        self.gains.unwrap_or_else(|| self.preset.gains())
    }

    /// Checks every field; errors name it (e.g. `env.reset.position[2]`).
    pub fn validate(&self) -> Result<()> {
        if self.decimation == 0 {
            return Err(Error::invalid("env.decimation", 0, "an integer >= 1 (physics steps per env step)"));
        }
        if self.max_episode_steps == 0 {
            return Err(Error::invalid("env.max_episode_steps", 0, "an integer >= 1"));
        }
        check_positive("env.dt", self.dt)?;
        if self.dt > 0.1 {
            return Err(Error::invalid("env.dt", self.dt, "at most 0.1 s"));
        }
        self.nominal_params().validate("env.params")?;
        self.nominal_gains().validate("env.gains")?;
        let o = &self.observation;
        if o.lookahead > 64 {
            return Err(Error::invalid("env.observation.lookahead", o.lookahead, "at most 64 targets"));
        }
        if o.lookahead > 0 {
            check_positive("env.observation.lookahead_dt", o.lookahead_dt)?;
        }
        let n = &o.noise;
        for (name, v) in
            [("position", n.position), ("velocity", n.velocity), ("attitude", n.attitude), ("rates", n.rates)]
        {
            check_non_negative(format_args!("env.observation.noise.{name}"), v)?;
        }
        let r = &self.reward;
        for (name, v) in [
            ("alive", r.alive),
            ("position", r.position),
            ("velocity", r.velocity),
            ("rates", r.rates),
            ("action", r.action),
            ("action_rate", r.action_rate),
            ("crash", r.crash),
        ] {
            check_finite(format_args!("env.reward.{name}"), v)?;
        }
        let t = &self.termination;
        for (k, &b) in t.bounds.iter().enumerate() {
            check_positive(format_args!("env.termination.bounds[{k}]"), b)?;
        }
        check_positive("env.termination.max_tilt", t.max_tilt)?;
        if let Some(z) = t.ground_z {
            check_finite("env.termination.ground_z", z)?;
        }
        let s = &self.reset;
        let groups: [(&str, &[f32; 3]); 6] = [
            ("target", &s.target),
            ("target_range", &s.target_range),
            ("position", &s.position),
            ("velocity", &s.velocity),
            ("attitude", &s.attitude),
            ("rates", &s.rates),
        ];
        for (name, values) in groups {
            for (k, &v) in values.iter().enumerate() {
                check_finite(format_args!("env.reset.{name}[{k}]"), v)?;
                if name != "target" {
                    check_non_negative(format_args!("env.reset.{name}[{k}]"), v)?;
                }
            }
        }
        let d = &self.randomize;
        for (name, v) in [
            ("mass", d.mass),
            ("inertia", d.inertia),
            ("thrust_coeff", d.thrust_coeff),
            ("torque_ratio", d.torque_ratio),
            ("rotor_tau", d.rotor_tau),
            ("drag", d.drag),
        ] {
            check_non_negative(format_args!("env.randomize.{name}"), v)?;
            if v >= 1.0 {
                return Err(Error::invalid(format!("env.randomize.{name}"), v, "a relative half-width below 1"));
            }
        }
        let l = &self.limits;
        for (k, &v) in l.rates.iter().enumerate() {
            check_positive(format_args!("env.limits.rates[{k}]"), v)?;
        }
        for (k, &v) in l.velocity.iter().enumerate() {
            check_positive(format_args!("env.limits.velocity[{k}]"), v)?;
        }
        check_positive("env.limits.tilt", l.tilt)?;
        if l.tilt >= std::f32::consts::FRAC_PI_2 {
            return Err(Error::invalid("env.limits.tilt", l.tilt, "below π/2 rad"));
        }
        check_positive("env.limits.position", l.position)?;
        Ok(())
    }
}
