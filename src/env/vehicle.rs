//! [`EnvVehicle`]: what the episode machinery of [`Env`](super::Env) needs from a
//! vehicle — its config, action mapping, observation columns, reset sampling and
//! randomized parameters. Everything else (autoreset modes, episode counters, returns,
//! termination vs truncation, final observations, masks, seeding, decimation, the
//! shared config checks) is written once, in `core.rs`.

use super::config::Common;
use super::episode::EpisodeStart;
use super::observe::{DroneView, ObsSpec, ViewColumns};
use crate::error::Result;
use crate::scenario::TrajectorySpec;
use crate::sim::{Sim, SimBuilder, Vehicle};

/// The most action components per drone of any vehicle's action mode (the quadrotor's
/// rotor thrusts, CTBR and attitude modes: 4); an env whose vehicle asks for more is
/// refused when it is built.
pub const MAX_ACTION_DIM: usize = 4;

/// A vehicle a vectorized environment can be built over (the quadrotor and the planar
/// drone implement it, in `env/quad/` and `env/planar/`).
pub trait EnvVehicle: Vehicle {
    /// The env config: a flat serde struct, every field with a default.
    type Config: Clone + std::fmt::Debug + PartialEq + Send + Sync;
    /// The command the controller reads under the action modes that run one (set every
    /// env step for every drone).
    type Command: Copy + std::fmt::Debug + Send + Sync;

    /// The settings the episode machinery reads.
    fn common(config: &Self::Config) -> Common;
    /// Checks the vehicle's own fields (the shared ones are checked through
    /// [`Common::validate`]); errors name the field.
    fn validate(config: &Self::Config) -> Result<()>;
    /// The track task's trajectory, if the config gives one.
    fn trajectory(config: &Self::Config) -> Option<&TrajectorySpec>;
    /// Action components per drone (at most [`MAX_ACTION_DIM`]).
    fn action_dim(config: &Self::Config) -> usize;
    /// True when the actions are rotor thrusts (no controller; commands through
    /// [`Sim::set_rotor_thrusts`]).
    fn rotor_actions(config: &Self::Config) -> bool;
    /// The nominal parameters.
    fn nominal(config: &Self::Config) -> Self::Params;
    /// The batch: nominal parameters, the action mode's gains and controller, setpoints
    /// at `reset.target`, the physics settings (the caller adds the backend and the
    /// drone ids).
    fn builder(config: &Self::Config, num_envs: usize) -> SimBuilder<Self>;
    /// The observation's columns.
    fn obs_spec(config: &Self::Config) -> ObsSpec;

    /// Rotor thrust (N) of a clipped action component `a`, for `model`.
    fn rotor_thrust(a: f32, model: &Self::Model) -> f32;
    /// Thrust per rotor that holds `model` in hover (N), for held drones.
    fn hover_thrust(model: &Self::Model) -> f32;
    /// The command of the clipped action `a` for `model`, whose task target is `target`.
    fn command(config: &Self::Config, a: &[f32], model: &Self::Model, target: [f32; 3]) -> Self::Command;
    /// Every drone's command slot in the batch, for this step's commands to be written in
    /// place (marked as changed for the next call), and the models (1 or one per drone).
    fn commands_in_place(sim: &mut Sim<Self>) -> (&mut [Self::Command], &[Self::Model]);

    /// Drone `i` of `sim` as the observation under `config` reads it.
    fn view<'a>(config: &Self::Config, sim: &Sim<Self>, i: usize, previous_action: &'a [f32]) -> DroneView<'a>;
    /// The views of drones `start..start + len` (`len` at most [`VIEW_LANES`](super::observe::VIEW_LANES)) in the
    /// lanes `0..len` of `out`, the same values as [`EnvVehicle::view`] gives. This
    /// builds each drone's view (the planar drone); the quadrotor computes a block a
    /// component at a time, and its `view` is a block of one.
    fn view_columns(config: &Self::Config, sim: &Sim<Self>, start: usize, len: usize, out: &mut ViewColumns) {
        for j in 0..len {
            out.set(j, &Self::view(config, sim, start + j, &[]));
        }
    }
    /// The vehicle's env evaluation program on the GPU backend (`shaders/env_*.wgsl`).
    #[cfg(feature = "gpu")]
    fn gpu_env() -> super::GpuEnvProgram;
    /// The start of episode `draws.episode` of drone `draws.id`; `track_start` is the
    /// track task's trajectory position at time 0.
    fn draw(
        config: &Self::Config,
        nominal: &Self::Params,
        track_start: [f32; 3],
        draws: &super::episode::Draws,
    ) -> EpisodeStart<Self>;
}

#[cfg(test)]
mod tests {
    use super::MAX_ACTION_DIM;
    use crate::env::{ActionMode, PlanarActionMode};

    /// Every action mode of both vehicles fits the clipped-action buffer of the env step.
    #[test]
    fn every_action_mode_fits_max_action_dim() {
        for name in ["rotor-thrusts", "ctbr", "attitude", "velocity", "position"] {
            let quad = ActionMode::from_name(name).map(|m| m.dim());
            let planar = PlanarActionMode::from_name(name).map(|m| m.dim());
            assert!(quad.is_some() && planar.is_some(), "{name} names a mode of both vehicles");
            assert!(quad.into_iter().chain(planar).all(|d| (1..=MAX_ACTION_DIM).contains(&d)), "{name}");
        }
    }
}
