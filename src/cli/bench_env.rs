//! `quadbatch bench --env TASK [--vehicle planar]`: the vectorized environment's
//! throughput (the quadrotor's or the planar drone's), env steps/s and physics
//! drone-steps/s, next to a plain batch running the same controller with
//! the same steps per call in the same run (the env's overhead is the difference).

use quadbatch::env::{
    hover_collective_action, planar_hover_collective_action, ActionMode, Env, EnvConfig, EnvVehicle, PlanarActionMode,
    PlanarEnvConfig, PlanarVecEnv, StepResult, Task, VecEnv,
};
use quadbatch::{BackendKind, Integrator, Planar, PlanarSim, Quadrotor, Sim};
use serde::Serialize;
use std::time::Instant;

/// One measured configuration.
#[derive(Serialize)]
pub struct EnvRecord {
    vehicle: &'static str,
    backend: String,
    device: String,
    /// The processor's model string and the logical cores the process may use.
    cpu_model: String,
    cores: usize,
    task: &'static str,
    action: String,
    integrator: &'static str,
    drones: usize,
    decimation: u32,
    env_steps: u64,
    wall_s: f64,
    env_steps_per_s: f64,
    /// Env steps/s × drones × decimation.
    physics_drone_steps_per_s: f64,
    /// A plain batch with the same controller, steps per call and N, same run.
    batch_drone_steps_per_s: f64,
    /// Episodes that ended during the run (each reset on the host).
    episodes_ended: u64,
    /// Relative half-width of the domain randomization at reset (0 = off), for every
    /// parameter the vehicle has.
    randomize: f32,
    threads: usize,
}

/// Parses a task name.
pub fn parse_task(s: &str) -> Result<Task, String> {
    [Task::Hover, Task::Waypoint, Task::Track]
        .into_iter()
        .find(|t| t.name() == s)
        .ok_or_else(|| format!("unknown env task `{s}`; expected hover, waypoint or track"))
}

/// Which vehicle `bench --env` measures.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum EnvVehicleKind {
    /// The quadrotor's `VecEnv`.
    Quadrotor,
    /// The planar drone's `PlanarVecEnv`.
    Planar,
}

impl EnvVehicleKind {
    /// Name on the command line.
    pub fn name(self) -> &'static str {
        match self {
            EnvVehicleKind::Quadrotor => "quadrotor",
            EnvVehicleKind::Planar => "planar",
        }
    }
}

/// Parses a vehicle name.
pub fn parse_vehicle(s: &str) -> Result<EnvVehicleKind, String> {
    [EnvVehicleKind::Quadrotor, EnvVehicleKind::Planar]
        .into_iter()
        .find(|v| v.name() == s)
        .ok_or_else(|| format!("unknown vehicle `{s}`; expected quadrotor or planar"))
}

/// Parses an action-mode name (both vehicles have the same five names).
pub fn parse_action(s: &str) -> Result<String, String> {
    ActionMode::from_name(s).map(|m| m.name().to_string()).ok_or_else(|| {
        format!("unknown action mode `{s}`; expected rotor-thrusts, ctbr, attitude, velocity or position")
    })
}

/// What one configuration of `bench --env` is.
#[derive(Clone, Copy, Debug)]
pub struct EnvCase<'a> {
    /// Backend.
    pub backend: BackendKind,
    /// Integrator.
    pub integrator: Integrator,
    /// Task.
    pub task: Task,
    /// Action mode name.
    pub action: &'a str,
    /// Physics steps per env step.
    pub decimation: u32,
    /// Relative half-width of the randomization of every parameter the vehicle has.
    pub randomize: f32,
    /// Drones.
    pub drones: usize,
    /// Minimum wall time (s).
    pub min_time: f64,
}

/// A vehicle `bench --env` can measure: its config for a case, the action that holds a
/// nominal drone level at its target, and a plain batch flying the env's commands.
trait BenchEnv: EnvVehicle {
    fn config(case: &EnvCase<'_>) -> Self::Config;
    fn hover_action(env: &Env<Self>) -> Vec<f32>;
    /// Drone-steps/s of a plain batch with the env's settings and commands,
    /// `decimation` steps per call.
    fn plain_batch(like: &quadbatch::sim::Sim<Self>, case: &EnvCase<'_>) -> quadbatch::Result<f64>;
}

impl BenchEnv for Quadrotor {
    fn config(c: &EnvCase<'_>) -> EnvConfig {
        let action = ActionMode::from_name(c.action).unwrap_or_default();
        let (task, decimation, integrator, backend) = (c.task, c.decimation, c.integrator, c.backend);
        let mut config = EnvConfig { task, action, decimation, integrator, backend, ..EnvConfig::default() };
        let r = &mut config.randomize;
        let f = c.randomize.into();
        (r.mass, r.inertia, r.thrust_coeff, r.torque_ratio, r.rotor_tau, r.drag) = (f, f, f, f, f, f);
        config
    }

    fn hover_action(env: &VecEnv) -> Vec<f32> {
        let model = env.sim().batch().models()[0];
        let row: Vec<f32> = match env.config().action {
            ActionMode::Ctbr | ActionMode::Attitude => vec![hover_collective_action(&model), 0.0, 0.0, 0.0],
            ActionMode::RotorThrusts => {
                let t = model.mass * 9.80665 / 4.0;
                vec![2.0 * (t - model.thrust_min) / (model.thrust_max - model.thrust_min) - 1.0; 4]
            }
            ActionMode::Velocity | ActionMode::Position => vec![0.0; 3],
        };
        row.repeat(env.num_envs())
    }

    fn plain_batch(like: &Sim, c: &EnvCase<'_>) -> quadbatch::Result<f64> {
        let mut sim = Sim::builder(c.drones).config(*like.config()).backend(like.backend()).build()?;
        // The env's commands (e.g. the hover CTBR command), so the batch flies as the env does.
        sim.set_references(like.batch().references())?;
        time_batch(|steps| sim.step(steps), c)
    }
}

impl BenchEnv for Planar {
    fn config(c: &EnvCase<'_>) -> PlanarEnvConfig {
        let action = PlanarActionMode::from_name(c.action).unwrap_or_default();
        let (task, decimation, integrator, backend) = (c.task, c.decimation, c.integrator, c.backend);
        let mut config = PlanarEnvConfig { task, action, decimation, integrator, backend, ..Default::default() };
        let r = &mut config.randomize;
        let f = c.randomize.into();
        (r.mass, r.inertia, r.thrust_coeff, r.rotor_tau, r.drag) = (f, f, f, f, f);
        config
    }

    fn hover_action(env: &PlanarVecEnv) -> Vec<f32> {
        let model = env.sim().models()[0];
        let row = match env.config().action {
            PlanarActionMode::Ctbr | PlanarActionMode::Attitude => [planar_hover_collective_action(&model), 0.0],
            PlanarActionMode::RotorThrusts => {
                let t = model.mass * 9.80665 / 2.0;
                [2.0 * (t - model.thrust_min) / (model.thrust_max - model.thrust_min) - 1.0; 2]
            }
            PlanarActionMode::Velocity | PlanarActionMode::Position => [0.0; 2],
        };
        row.repeat(env.num_envs())
    }

    fn plain_batch(like: &PlanarSim, c: &EnvCase<'_>) -> quadbatch::Result<f64> {
        let mut sim = PlanarSim::builder(c.drones).config(*like.config()).backend(like.backend()).build()?;
        sim.set_references(like.batch().references())?;
        time_batch(|steps| sim.step(steps), c)
    }
}

/// Drone-steps/s of `step(decimation)` calls for at least `min_time` seconds.
fn time_batch(mut step: impl FnMut(u32) -> quadbatch::Result<()>, c: &EnvCase<'_>) -> quadbatch::Result<f64> {
    step(c.decimation)?;
    let mut steps = 0u64;
    let start = Instant::now();
    loop {
        step(c.decimation)?;
        steps += c.decimation as u64;
        if start.elapsed().as_secs_f64() >= c.min_time {
            break;
        }
    }
    Ok(c.drones as f64 * steps as f64 / start.elapsed().as_secs_f64())
}

/// Measures one configuration for at least `min_time` seconds.
pub fn measure_env(vehicle: EnvVehicleKind, case: &EnvCase<'_>) -> quadbatch::Result<EnvRecord> {
    match vehicle {
        EnvVehicleKind::Quadrotor => measure::<Quadrotor>(case),
        EnvVehicleKind::Planar => measure::<Planar>(case),
    }
}

fn measure<V: BenchEnv>(c: &EnvCase<'_>) -> quadbatch::Result<EnvRecord> {
    let n = c.drones;
    let mut env = Env::<V>::new(n, V::config(c))?;
    let actions = V::hover_action(&env);
    let mut out = StepResult::new(n, env.obs_dim());
    env.step_into(&actions, &mut out)?; // warm-up
    let (mut steps, mut ended) = (0u64, 0u64);
    let start = Instant::now();
    loop {
        env.step_into(&actions, &mut out)?;
        steps += 1;
        ended += out.reason.iter().filter(|&&r| r != 0).count() as u64;
        if start.elapsed().as_secs_f64() >= c.min_time {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let batch = V::plain_batch(env.sim(), c)?;
    Ok(EnvRecord {
        vehicle: V::NAME,
        backend: env.sim().backend().name().to_string(),
        device: env.sim().backend_note().to_string(),
        cpu_model: super::machine::cpu_model(),
        cores: super::machine::cores(),
        task: c.task.name(),
        action: c.action.to_string(),
        integrator: c.integrator.name(),
        drones: n,
        decimation: c.decimation,
        env_steps: steps,
        wall_s: wall,
        env_steps_per_s: steps as f64 / wall,
        physics_drone_steps_per_s: steps as f64 * n as f64 * c.decimation as f64 / wall,
        batch_drone_steps_per_s: batch,
        episodes_ended: ended,
        randomize: c.randomize,
        threads: rayon::current_num_threads(),
    })
}
