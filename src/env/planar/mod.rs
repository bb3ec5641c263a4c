//! The planar drone's environment ([`PlanarVecEnv`](crate::env::PlanarVecEnv)): its
//! config ([`PlanarEnvConfig`]), action maps, observation columns (position error and
//! velocity in x and y, the attitude as `sin θ, cos θ`, the pitch rate, two rotor
//! speeds), reset sampling and randomized parameters. The plane is the engine's planar
//! plane: x horizontal, y up.

pub mod action;
pub mod config;

use self::config::{PlanarActionMode, PlanarEnvConfig};
use super::config::Common;
use super::episode::{streams, Draws, EpisodeStart};
use super::observe::{DroneView, ObsSpec};
use super::vehicle::EnvVehicle;
use crate::batch::SimConfig;
use crate::error::Result;
use crate::model::GRAVITY;
use crate::planar::{
    Planar, PlanarInitialState, PlanarModel, PlanarParams, PlanarReference, PlanarSim, PlanarSimBuilder,
};
use crate::scenario::TrajectorySpec;

impl EnvVehicle for Planar {
    type Config = PlanarEnvConfig;
    type Command = PlanarReference;

    fn common(config: &PlanarEnvConfig) -> Common {
        config.common()
    }
    fn validate(config: &PlanarEnvConfig) -> Result<()> {
        config.validate()
    }
    fn trajectory(config: &PlanarEnvConfig) -> Option<&TrajectorySpec> {
        config.trajectory.as_ref()
    }
    fn action_dim(config: &PlanarEnvConfig) -> usize {
        config.action.dim()
    }
    fn rotor_actions(config: &PlanarEnvConfig) -> bool {
        config.action == PlanarActionMode::RotorThrusts
    }
    fn nominal(config: &PlanarEnvConfig) -> PlanarParams {
        config.nominal_params()
    }

    fn builder(config: &PlanarEnvConfig, num_envs: usize) -> PlanarSimBuilder {
        let sim_config = SimConfig {
            dt: config.dt,
            integrator: config.integrator,
            controller: action::planar_controller(config.action),
            ground_z: config.termination.ground_z,
            feedforward: crate::batch::FeedForward::Acceleration,
            ..SimConfig::default()
        };
        PlanarSim::builder(num_envs)
            .params(config.nominal_params())
            .gains(action::planar_gains(config.action, config.nominal_gains()))
            .setpoints(PlanarReference::at(config.reset.target))
            .config(sim_config)
    }

    fn obs_spec(config: &PlanarEnvConfig) -> ObsSpec {
        let o = &config.observation;
        ObsSpec {
            axes: &["x", "y"],
            attitude: vec!["sin_theta".into(), "cos_theta".into()],
            rates: &["omega"],
            previous_action: o.previous_action.then_some(config.action.dim()),
            rotor_speeds: o.rotor_speeds.then_some(2),
            lookahead: o.lookahead,
        }
    }

    fn rotor_thrust(a: f32, model: &PlanarModel) -> f32 {
        action::planar_rotor_thrust(a, model)
    }
    fn hover_thrust(model: &PlanarModel) -> f32 {
        model.mass * GRAVITY as f32 / 2.0
    }
    #[inline]
    fn command(config: &PlanarEnvConfig, a: &[f32], model: &PlanarModel, [x, y, _]: [f32; 3]) -> PlanarReference {
        action::planar_reference(config.action, a, model, &config.limits, [x, y])
    }
    fn commands_in_place(sim: &mut PlanarSim) -> (&mut [PlanarReference], &[PlanarModel]) {
        sim.references_in_place()
    }

    fn view<'a>(_: &PlanarEnvConfig, sim: &PlanarSim, i: usize, previous_action: &'a [f32]) -> DroneView<'a> {
        let s = sim.state();
        let models = sim.models();
        let m = crate::batch::of_drone(models, i);
        let (sin, cos) = (s.theta[0][i] as f64).sin_cos();
        let mut attitude = [0.0; 9];
        attitude[0] = (sin as f32).clamp(-1.0, 1.0);
        attitude[1] = (cos as f32).clamp(-1.0, 1.0);
        // T = k_f n², so n / n_max = sqrt(T / T_max).
        let speed = |r: usize| (s.thrust[r][i].max(0.0) / m.thrust_max).sqrt();
        DroneView {
            pos: [s.pos[0][i], s.pos[1][i], 0.0],
            vel: [s.vel[0][i], s.vel[1][i], 0.0],
            attitude,
            rates: [s.omega[0][i], 0.0, 0.0],
            cos_tilt: cos as f32,
            rotor_speeds: [speed(0), speed(1), 0.0, 0.0],
            previous_action,
        }
    }

    #[cfg(feature = "gpu")]
    fn gpu_env() -> super::GpuEnvProgram {
        use crate::planar::PlanarModel;
        super::GpuEnvProgram {
            name: "quadbatch env planar",
            source: crate::gpu::passes::ENV_PLANAR_PROGRAM,
            entry_point: "env_planar",
            model_stride: (std::mem::size_of::<PlanarModel>() / 4) as u32,
            thrust_max: (std::mem::offset_of!(PlanarModel, thrust_max) / 4) as u32,
            k_f: 0,
        }
    }

    fn draw(
        config: &PlanarEnvConfig,
        nominal: &PlanarParams,
        [sx, sy, _]: [f32; 3],
        d: &Draws,
    ) -> EpisodeStart<Planar> {
        let r = &config.reset;
        let (target, position) = d.target_and_start(config.task, r.target, r.target_range, r.position, [sx, sy]);
        let initial = PlanarInitialState {
            position,
            velocity: d.around([0.0; 2], r.velocity, streams::VELOCITY),
            theta: r.attitude * d.signed(streams::ATTITUDE),
            omega: r.rates * d.signed(streams::RATES),
        };
        let params = config.randomize.any().then(|| randomize(nominal, config, d));
        EpisodeStart { target: [target[0], target[1], 0.0], initial, params }
    }
}

/// `nominal` with every randomized parameter scaled by its factor (the thrust
/// coefficient's factor scales the rotor thrust limits, as `T = k_f n²` does).
fn randomize(nominal: &PlanarParams, config: &PlanarEnvConfig, d: &Draws) -> PlanarParams {
    let r = &config.randomize;
    let mut p = *nominal;
    p.mass *= d.factor(&r.mass, streams::MASS);
    p.inertia *= d.factor(&r.inertia, streams::INERTIA);
    for k in 0..2 {
        p.drag[k] *= d.factor(&r.drag, streams::DRAG + k as u32);
    }
    let kf = d.factor(&r.thrust_coeff, streams::THRUST_COEFF);
    p.thrust_min *= kf;
    p.thrust_max *= kf;
    let tau = d.factor(&r.rotor_tau, streams::ROTOR_TAU);
    p.tau_up *= tau;
    p.tau_down *= tau;
    p
}
