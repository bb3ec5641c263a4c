//! The quadrotor's environment ([`VecEnv`](crate::env::VecEnv)): its config
//! ([`EnvConfig`]), action maps, observation columns (attitude as a rotation matrix or a
//! quaternion, three body rates, four rotor speeds), reset sampling and randomized
//! parameters.

pub mod action;
pub mod config;

use self::config::{AttitudeObs, EnvConfig};
use super::config::Common;
use super::episode::{quat_from_euler, streams, Draws, EpisodeStart};
use super::observe::{DroneView, ObsSpec, ViewColumns, VIEW_LANES};
use super::vehicle::EnvVehicle;
use crate::batch::{of_drone, InitialState, SimConfig};
use crate::control::{Reference, Setpoint};
use crate::error::Result;
use crate::math::Lanes;
use crate::model::{DroneModel, QuadParams, GRAVITY};
use crate::scenario::TrajectorySpec;
use crate::{Quadrotor, Sim, SimBuilder};

/// Names of the rotation-matrix columns, row-major.
const MATRIX: [&str; 9] = ["R00", "R01", "R02", "R10", "R11", "R12", "R20", "R21", "R22"];

impl EnvVehicle for Quadrotor {
    type Config = EnvConfig;
    type Command = Reference;

    fn common(config: &EnvConfig) -> Common {
        config.common()
    }
    fn validate(config: &EnvConfig) -> Result<()> {
        config.validate()
    }
    fn trajectory(config: &EnvConfig) -> Option<&TrajectorySpec> {
        config.trajectory.as_ref()
    }
    fn action_dim(config: &EnvConfig) -> usize {
        config.action.dim()
    }
    fn rotor_actions(config: &EnvConfig) -> bool {
        config.action == config::ActionMode::RotorThrusts
    }
    fn nominal(config: &EnvConfig) -> QuadParams {
        config.nominal_params()
    }

    fn builder(config: &EnvConfig, num_envs: usize) -> SimBuilder {
        let sim_config = SimConfig {
            dt: config.dt,
            integrator: config.integrator,
            controller: action::controller(config.action),
            ground_z: config.termination.ground_z,
            feedforward: action::FEEDFORWARD,
            ..SimConfig::default()
        };
        Sim::builder(num_envs)
            .params(config.nominal_params())
            .gains(action::gains(config.action, config.nominal_gains()))
            .setpoints(Setpoint::at(config.reset.target, 0.0))
            .config(sim_config)
    }

    fn obs_spec(config: &EnvConfig) -> ObsSpec {
        let o = &config.observation;
        let attitude = match o.attitude {
            AttitudeObs::Matrix => MATRIX.iter().map(|s| s.to_string()).collect(),
            AttitudeObs::Quaternion => ["qx", "qy", "qz", "qw"].iter().map(|s| s.to_string()).collect(),
        };
        ObsSpec {
            axes: &["x", "y", "z"],
            attitude,
            rates: &["wx", "wy", "wz"],
            previous_action: o.previous_action.then_some(config.action.dim()),
            rotor_speeds: o.rotor_speeds.then_some(4),
            lookahead: o.lookahead,
        }
    }

    fn rotor_thrust(a: f32, model: &DroneModel) -> f32 {
        action::rotor_thrust(a, model)
    }
    fn hover_thrust(model: &DroneModel) -> f32 {
        model.mass * GRAVITY as f32 / 4.0
    }
    #[inline]
    fn command(config: &EnvConfig, a: &[f32], model: &DroneModel, target: [f32; 3]) -> Reference {
        action::reference(config.action, a, model, &config.limits, target)
    }
    fn commands_in_place(sim: &mut Sim) -> (&mut [Reference], &[DroneModel]) {
        sim.references_in_place()
    }

    fn view<'a>(config: &EnvConfig, sim: &Sim, i: usize, previous_action: &'a [f32]) -> DroneView<'a> {
        let mut columns = ViewColumns::default();
        Self::view_columns(config, sim, i, 1, &mut columns);
        columns.get(0, previous_action)
    }

    /// The one formula of the quadrotor's views, a component at a time over the block's
    /// lanes; the lanes past `len` (a short block, or [`EnvVehicle::view`]'s one drone)
    /// repeat drone `start`, and nothing reads them.
    fn view_columns(config: &EnvConfig, sim: &Sim, start: usize, len: usize, out: &mut ViewColumns) {
        let len = len.min(VIEW_LANES);
        if len == 0 {
            return;
        }
        let s = sim.state();
        let lanes = |c: &[f32]| -> Lanes<VIEW_LANES> {
            // A whole block is one fixed-size load (a copy of `len` elements was a call
            // to `memcpy` per column).
            match c[start..].first_chunk::<VIEW_LANES>() {
                Some(block) if len == VIEW_LANES => Lanes(*block),
                _ => {
                    let mut l = Lanes([c[start]; VIEW_LANES]);
                    l.0[..len].copy_from_slice(&c[start..start + len]);
                    l
                }
            }
        };
        let [x, y, z, w] = std::array::from_fn(|k| lanes(&s.quat[k]));
        let clamp = |v: Lanes<VIEW_LANES>| v.0.map(|v| v.clamp(-1.0, 1.0));
        match config.observation.attitude {
            AttitudeObs::Matrix => {
                let r = crate::math::Quat::new(x, y, z, w).to_matrix();
                for (dst, &v) in out.attitude.iter_mut().zip(r.iter().flatten()) {
                    *dst = clamp(v);
                }
            }
            AttitudeObs::Quaternion => {
                // q and −q are the same attitude: w ≥ 0 makes the observation unique.
                let sign: [f32; VIEW_LANES] = w.0.map(|w| if w < 0.0 { -1.0 } else { 1.0 });
                for (dst, v) in out.attitude.iter_mut().zip([x, y, z, w]) {
                    *dst = std::array::from_fn(|j| (sign[j] * v.0[j]).clamp(-1.0, 1.0));
                }
            }
        }
        for k in 0..3 {
            out.pos[k] = lanes(&s.pos[k]).0;
            out.vel[k] = lanes(&s.vel[k]).0;
            out.rates[k] = lanes(&s.omega[k]).0;
        }
        // (R e3)_z = 1 − 2 (x² + y²).
        out.cos_tilt = std::array::from_fn(|j| 1.0 - 2.0 * (x.0[j] * x.0[j] + y.0[j] * y.0[j]));
        let models = sim.batch().models();
        let n_max = |m: &DroneModel| (m.thrust_max / m.k_f).sqrt();
        let n_max: [f32; VIEW_LANES] = match models {
            [m] => [n_max(m); VIEW_LANES],
            _ => std::array::from_fn(|j| n_max(of_drone(models, start + if j < len { j } else { 0 }))),
        };
        for k in 0..4 {
            let speed = lanes(&s.rotor_speed[k]);
            out.rotor_speeds[k] = std::array::from_fn(|j| speed.0[j] / n_max[j]);
        }
    }

    #[cfg(feature = "gpu")]
    fn gpu_env() -> super::GpuEnvProgram {
        super::GpuEnvProgram {
            name: "quadbatch env quadrotor",
            source: crate::gpu::passes::ENV_QUAD_PROGRAM,
            entry_point: "env_quad",
            model_stride: (std::mem::size_of::<DroneModel>() / 4) as u32,
            thrust_max: (std::mem::offset_of!(DroneModel, thrust_max) / 4) as u32,
            k_f: (std::mem::offset_of!(DroneModel, k_f) / 4) as u32,
        }
    }

    fn draw(config: &EnvConfig, nominal: &QuadParams, track_start: [f32; 3], d: &Draws) -> EpisodeStart<Quadrotor> {
        let r = &config.reset;
        let (target, position) = d.target_and_start(config.task, r.target, r.target_range, r.position, track_start);
        let velocity = d.around([0.0; 3], r.velocity, streams::VELOCITY);
        let [roll, pitch, yaw] = d.around([0.0; 3], r.attitude, streams::ATTITUDE);
        let omega = d.around([0.0; 3], r.rates, streams::RATES);
        let initial = InitialState { position, velocity, attitude: quat_from_euler(roll, pitch, yaw), omega };
        let params = config.randomize.any().then(|| randomize(nominal, config, d));
        EpisodeStart { target, initial, params }
    }
}

/// `nominal` with every randomized parameter scaled by its factor.
fn randomize(nominal: &QuadParams, config: &EnvConfig, d: &Draws) -> QuadParams {
    let r = &config.randomize;
    let mut p = *nominal;
    p.mass *= d.factor(&r.mass, streams::MASS);
    for k in 0..3 {
        p.inertia[k] *= d.factor(&r.inertia, streams::INERTIA + k as u32);
        p.drag[k] *= d.factor(&r.drag, streams::DRAG + k as u32);
    }
    // T = k_f n²: the thrust limits are the rotor's, so they scale with k_f too.
    let kf = d.factor(&r.thrust_coeff, streams::THRUST_COEFF);
    p.thrust_coeff *= kf;
    p.thrust_min *= kf;
    p.thrust_max *= kf;
    p.torque_ratio *= d.factor(&r.torque_ratio, streams::TORQUE_RATIO);
    let tau = d.factor(&r.rotor_tau, streams::ROTOR_TAU);
    p.tau_up *= tau;
    p.tau_down *= tau;
    p
}
