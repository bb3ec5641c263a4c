//! `quadbatch::env`: a vectorized reinforcement-learning environment over a batch of
//! drones — [`VecEnv`] for quadrotors, [`PlanarVecEnv`] for planar drones — following
//! gymnasium's vector conventions (`reset(seed, mask) -> obs`,
//! `step(actions) -> (obs, reward, terminated, truncated)` plus per-drone info), so a
//! Python layer is a thin shim.
//!
//! One env step applies each drone's action (in `[-1, 1]`, mapped per [`ActionMode`]),
//! advances the physics [`EnvConfig::decimation`] steps in one call (on the CPU each
//! chunk of drones stays in cache for all of them; on the GPU it is one dispatch), then
//! assembles observations, rewards and flags on the host and resets the drones whose
//! episodes ended according to the [`AutoReset`] mode. Every random draw (reset
//! distribution, domain randomization, observation noise) is keyed by (seed, drone,
//! episode or env step), so a seed reproduces every episode at any thread count, any
//! split of the population ([`EnvConfig::drone_id_offset`]) and on both backends. The
//! layout, units, reward terms and the autoreset timeline are in `docs/env.md`.
//!
//! The episode machinery is written once ([`Env`], generic over [`EnvVehicle`]); each
//! vehicle supplies its config, action maps, observation columns, reset sampling and
//! randomized parameters (`env/quad/`, `env/planar/`).
//!
//! ```
//! use quadbatch::env::{EnvConfig, VecEnv};
//! let mut env = VecEnv::new(64, EnvConfig::default())?; // hover, CTBR, 50 Hz policy
//! let obs = env.reset(Some(7), None)?;
//! assert_eq!(obs.len(), 64 * env.obs_dim());
//! let hover = vec![0.0f32; 64 * env.action_dim()];
//! let out = env.step(&hover)?;
//! assert_eq!(out.reward.len(), 64);
//! # Ok::<(), quadbatch::Error>(())
//! ```

mod config;
mod core;
#[cfg(feature = "gpu")]
mod device;
pub mod distribution;
pub mod episode;
mod observe;
mod passes;
mod planar;
mod quad;
mod vehicle;

pub use self::core::{Env, StepResult};
pub use config::{AutoReset, Common, ObsNoise, Randomization, RewardConfig, Task};
#[cfg(feature = "gpu")]
pub use device::GpuEnvProgram;
pub use distribution::ScaleDistribution;
pub use observe::{DroneView, EndReason, ObsLayout, ObsSpec, ViewColumns, VIEW_LANES};
pub use planar::action::{planar_collective, planar_hover_collective_action, planar_rotor_thrust};
pub use planar::config::{
    PlanarActionLimits, PlanarActionMode, PlanarEnvConfig, PlanarObsConfig, PlanarResetConfig, PlanarTerminationConfig,
    PLANAR_OBS_LAYOUT_VERSION,
};
pub use quad::action::{collective, hover_collective_action, rotor_thrust};
pub use quad::config::{
    ActionLimits, ActionMode, AttitudeObs, EnvConfig, ObsConfig, ResetConfig, TerminationConfig, OBS_LAYOUT_VERSION,
};
pub use vehicle::{EnvVehicle, MAX_ACTION_DIM};

/// A vectorized environment of quadrotors (see the module docs).
pub type VecEnv = Env<crate::Quadrotor>;

/// A vectorized environment of planar drones: the same episode machinery as [`VecEnv`]
/// over a [`PlanarSim`](crate::PlanarSim), configured by [`PlanarEnvConfig`].
///
/// ```
/// use quadbatch::env::{PlanarEnvConfig, PlanarVecEnv};
/// let mut env = PlanarVecEnv::new(32, PlanarEnvConfig::default())?; // hover, CTBR
/// let obs = env.reset(Some(3), None)?;
/// assert_eq!(env.observation_names()[..7], ["ex", "ey", "vx", "vy", "sin_theta", "cos_theta", "omega"]);
/// let out = env.step(&vec![0.0; 32 * env.action_dim()])?;
/// assert_eq!(out.obs.len(), obs.len());
/// # Ok::<(), quadbatch::Error>(())
/// ```
pub type PlanarVecEnv = Env<crate::Planar>;
