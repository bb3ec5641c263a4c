//! The config tables every vehicle's environment shares — task, autoreset mode,
//! observation noise, reward weights, domain randomization — and [`Common`], the
//! settings the episode machinery reads out of a vehicle's config, with their
//! validation (errors name the field, e.g. `env.decimation`).

use super::distribution::ScaleDistribution;
use crate::error::{check_finite, check_non_negative, check_positive, Error, Result};
use crate::model::Integrator;
use crate::sim::BackendKind;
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
    /// Track the config's `trajectory`, sampled at the episode's own time, starting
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

/// Standard deviations of the observation noise, per group, drawn from the
/// counter-based generator keyed by (seed, drone, env step).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ObsNoise {
    /// Position error (m).
    pub position: f32,
    /// Velocity (m/s).
    pub velocity: f32,
    /// Each attitude column (rotation-matrix entry, quaternion component, or the planar
    /// drone's sine and cosine).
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

/// Domain randomization at each reset: every parameter is its nominal value times a
/// factor drawn per drone and per episode from its [`ScaleDistribution`] (a bare number
/// `f`: uniform in `[1 − f, 1 + f)`; 0 = off).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct Randomization {
    /// Mass.
    pub mass: ScaleDistribution,
    /// Each principal moment of inertia (drawn per axis; the planar drone has one).
    pub inertia: ScaleDistribution,
    /// Thrust coefficient `k_f`, with the rotor thrust limits scaled alike (the planar
    /// drone, which has no `k_f`: its rotor thrust limits).
    pub thrust_coeff: ScaleDistribution,
    /// Torque ratio `k_τ` (the quadrotor only).
    pub torque_ratio: ScaleDistribution,
    /// Rotor time constants (spin-up and spin-down by the same factor).
    pub rotor_tau: ScaleDistribution,
    /// Each linear drag coefficient (drawn per axis).
    pub drag: ScaleDistribution,
}

impl Randomization {
    /// True if any parameter is randomized.
    pub fn any(&self) -> bool {
        self.fields().iter().any(|(_, d)| d.is_on())
    }

    /// Every field with its name.
    pub fn fields(&self) -> [(&'static str, ScaleDistribution); 6] {
        [
            ("mass", self.mass),
            ("inertia", self.inertia),
            ("thrust_coeff", self.thrust_coeff),
            ("torque_ratio", self.torque_ratio),
            ("rotor_tau", self.rotor_tau),
            ("drag", self.drag),
        ]
    }

    /// Checks every distribution (errors name `env.randomize.<field>…`).
    pub fn validate(&self) -> Result<()> {
        for (name, d) in self.fields() {
            d.validate(&format!("env.randomize.{name}"))?;
        }
        Ok(())
    }
}

/// The settings every vehicle's environment reads the same way, taken out of its config
/// ([`EnvVehicle::common`](super::EnvVehicle::common)). Vectors have the vehicle's
/// position axes first (`dims` of them: 3, or 2 in the plane) and zeros after.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Common {
    /// The task.
    pub task: Task,
    /// When ended episodes restart.
    pub autoreset: AutoReset,
    /// Physics steps per env step.
    pub decimation: u32,
    /// Env steps after which an episode is truncated.
    pub max_episode_steps: u32,
    /// Seed of the reset, randomization and observation-noise streams.
    pub seed: u64,
    /// Random-stream id of drone 0.
    pub drone_id_offset: u32,
    /// Physics time step (s).
    pub dt: f32,
    /// Integrator.
    pub integrator: Integrator,
    /// Which backend steps the physics.
    pub backend: BackendKind,
    /// Reward weights.
    pub reward: RewardConfig,
    /// Observation noise.
    pub noise: ObsNoise,
    /// Look-ahead targets in the observation (track task).
    pub lookahead: u32,
    /// Their spacing (s).
    pub lookahead_dt: f32,
    /// Position axes (3, or 2 for the planar drone).
    pub dims: usize,
    /// Centre of the targets and of the termination box (m).
    pub target: [f32; 3],
    /// Half-widths of the termination box (m).
    pub bounds: [f32; 3],
    /// Tilt limit (rad; π or more: off).
    pub max_tilt: f32,
    /// Ground height along the vertical axis (m), if any.
    pub ground_z: Option<f32>,
    /// Domain randomization at reset.
    pub randomize: Randomization,
}

impl Common {
    /// Duration of one env step (s).
    pub fn env_dt(&self) -> f32 {
        self.dt * self.decimation as f32
    }

    /// Checks every shared field; errors name it (e.g. `env.termination.bounds[1]`).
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
        if self.lookahead > 64 {
            return Err(Error::invalid("env.observation.lookahead", self.lookahead, "at most 64 targets"));
        }
        if self.lookahead > 0 {
            check_positive("env.observation.lookahead_dt", self.lookahead_dt)?;
        }
        let n = &self.noise;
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
        for k in 0..self.dims {
            check_positive(format_args!("env.termination.bounds[{k}]"), self.bounds[k])?;
            check_finite(format_args!("env.reset.target[{k}]"), self.target[k])?;
        }
        check_positive("env.termination.max_tilt", self.max_tilt)?;
        if let Some(z) = self.ground_z {
            check_finite("env.termination.ground_z", z)?;
        }
        self.randomize.validate()
    }
}

/// Checks that every half-width of `values` is finite and non-negative; errors name
/// `{field}[k]`.
pub(crate) fn check_half_widths(field: &str, values: &[f32]) -> Result<()> {
    for (k, &v) in values.iter().enumerate() {
        check_non_negative(format_args!("{field}[{k}]"), v)?;
    }
    Ok(())
}

/// Checks that every component of `values` is finite and positive; errors name
/// `{field}[k]`.
pub(crate) fn check_positive_all(field: &str, values: &[f32]) -> Result<()> {
    for (k, &v) in values.iter().enumerate() {
        check_positive(format_args!("{field}[{k}]"), v)?;
    }
    Ok(())
}

/// Checks a tilt limit of an action (finite, in `(0, π/2)`).
pub(crate) fn check_tilt_limit(field: &str, tilt: f32) -> Result<()> {
    check_positive(field, tilt)?;
    if tilt >= std::f32::consts::FRAC_PI_2 {
        return Err(Error::invalid(field, tilt, "below π/2 rad"));
    }
    Ok(())
}

/// `[v0, v1, …]` padded with zeros to three components.
pub(crate) fn pad<const D: usize>(v: [f32; D]) -> [f32; 3] {
    std::array::from_fn(|k| if k < D { v[k] } else { 0.0 })
}

/// Declares a vehicle's env config: a flat serde struct (unknown keys rejected, every
/// field defaulted) with the same fields for every vehicle, in this order — the task,
/// the vehicle's action mode, the autoreset mode, decimation, episode length, seed,
/// drone ids, time step, integrator, the vehicle's preset, parameters and gains, the
/// backend, the vehicle's observation, termination, reset and limits tables, reward,
/// randomization and trajectory — with its `Default`, `from_toml`, `nominal_params`,
/// `nominal_gains` and `common` (the reset target and termination box have the
/// vehicle's axes; the observation table has `noise`, `lookahead`, `lookahead_dt`; the
/// termination table `max_tilt`, `ground_z`).
macro_rules! env_config {
    (
        $(#[$meta:meta])*
        pub struct $name:ident {
            action: $action:ty,
            preset: $preset:ty = $preset_default:expr,
            params: $params:ty,
            gains: $gains:ty,
            observation: $obs:ty,
            termination: $term:ty,
            reset: $reset:ty,
            limits: $limits:ty $(,)?
        }
    ) => {
        $(#[$meta])*
        #[derive(Clone, Debug, PartialEq, ::serde::Serialize, ::serde::Deserialize)]
        #[serde(deny_unknown_fields, default)]
        pub struct $name {
            /// The task.
            pub task: $crate::env::Task,
            /// What an action means.
            pub action: $action,
            /// When ended episodes restart.
            pub autoreset: $crate::env::AutoReset,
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
            pub integrator: $crate::model::Integrator,
            /// Nominal airframe.
            pub preset: $preset,
            /// Nominal parameters replacing the preset's, if given.
            pub params: Option<$params>,
            /// Controller gains of the attitude, velocity and position modes and the rate
            /// gains (`kd_att`) of CTBR; the preset's if not given.
            pub gains: Option<$gains>,
            /// Which backend steps the physics.
            pub backend: $crate::sim::BackendKind,
            /// Observation layout and noise.
            pub observation: $obs,
            /// Reward weights.
            pub reward: $crate::env::RewardConfig,
            /// Termination limits.
            pub termination: $term,
            /// Reset distribution.
            pub reset: $reset,
            /// Domain randomization at reset.
            pub randomize: $crate::env::Randomization,
            /// Action scales.
            pub limits: $limits,
            /// The track task's trajectory (a figure-8 about `reset.target` if not given).
            pub trajectory: Option<$crate::scenario::TrajectorySpec>,
        }

        impl Default for $name {
            fn default() -> Self {
                $name {
                    task: $crate::env::Task::Hover,
                    action: <$action>::default(),
                    autoreset: $crate::env::AutoReset::NextStep,
                    decimation: 10,
                    max_episode_steps: 500,
                    seed: 0,
                    drone_id_offset: 0,
                    dt: 0.002,
                    integrator: $crate::model::Integrator::Rk4,
                    preset: $preset_default,
                    params: None,
                    gains: None,
                    backend: $crate::sim::BackendKind::Cpu,
                    observation: <$obs>::default(),
                    reward: $crate::env::RewardConfig::default(),
                    termination: <$term>::default(),
                    reset: <$reset>::default(),
                    randomize: $crate::env::Randomization::default(),
                    limits: <$limits>::default(),
                    trajectory: None,
                }
            }
        }

        impl $name {
            /// Reads a config from TOML (unknown keys are errors naming the key) and
            /// validates it.
            pub fn from_toml(text: &str) -> $crate::error::Result<Self> {
                $crate::config_file::parse(text, std::path::Path::new("<env config>"), |c: &$name, _| c.validate())
            }

            /// The nominal parameters.
            pub fn nominal_params(&self) -> $params {
                self.params.unwrap_or_else(|| self.preset.params())
            }

            /// The gains.
            pub fn nominal_gains(&self) -> $gains {
                self.gains.unwrap_or_else(|| self.preset.gains())
            }

            /// The settings the episode machinery reads (vectors on the vehicle's axes,
            /// zeros after).
            pub fn common(&self) -> $crate::env::Common {
                use $crate::env::config::pad;
                $crate::env::Common {
                    task: self.task,
                    autoreset: self.autoreset,
                    decimation: self.decimation,
                    max_episode_steps: self.max_episode_steps,
                    seed: self.seed,
                    drone_id_offset: self.drone_id_offset,
                    dt: self.dt,
                    integrator: self.integrator,
                    backend: self.backend,
                    reward: self.reward,
                    noise: self.observation.noise,
                    lookahead: self.observation.lookahead,
                    lookahead_dt: self.observation.lookahead_dt,
                    dims: self.reset.target.len(),
                    target: pad(self.reset.target),
                    bounds: pad(self.termination.bounds),
                    max_tilt: self.termination.max_tilt,
                    ground_z: self.termination.ground_z,
                    randomize: self.randomize,
                }
            }
        }
    };
}
pub(crate) use env_config;
