//! `quadbatch bench --env TASK`: the vectorized environment's throughput, env steps/s
//! and physics drone-steps/s, next to a plain batch running the same controller with
//! the same steps per call in the same run (the env's overhead is the difference).

use quadbatch::env::{hover_collective_action, rotor_thrust, ActionMode, EnvConfig, StepResult, Task, VecEnv};
use quadbatch::{BackendKind, Integrator, Sim, SimConfig};
use serde::Serialize;
use std::time::Instant;

/// One measured configuration.
#[derive(Serialize)]
pub struct EnvRecord {
    backend: String,
    device: String,
    /// The processor's model string and the logical cores the process may use.
    cpu_model: String,
    cores: usize,
    task: &'static str,
    action: &'static str,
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
    /// Relative half-width of the domain randomization at reset (0 = off).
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

/// Parses an action-mode name.
pub fn parse_action(s: &str) -> Result<ActionMode, String> {
    ActionMode::from_name(s).ok_or_else(|| {
        format!("unknown action mode `{s}`; expected rotor-thrusts, ctbr, attitude, velocity or position")
    })
}

/// The action that holds a nominal drone level at its target in each mode.
fn hover_action(env: &VecEnv) -> Vec<f32> {
    let model = env.sim().batch().models()[0];
    let row: Vec<f32> = match env.config().action {
        ActionMode::Ctbr | ActionMode::Attitude => vec![hover_collective_action(&model), 0.0, 0.0, 0.0],
        ActionMode::RotorThrusts => {
            let t = model.mass * 9.80665 / 4.0;
            let a = 2.0 * (t - model.thrust_min) / (model.thrust_max - model.thrust_min) - 1.0;
            debug_assert!((rotor_thrust(a, &model) - t).abs() < 1e-4);
            vec![a; 4]
        }
        ActionMode::Velocity | ActionMode::Position => vec![0.0; 3],
    };
    row.repeat(env.num_envs())
}

/// Measures one configuration for at least `min_time` seconds.
#[allow(clippy::too_many_arguments)]
pub fn measure_env(
    backend: BackendKind,
    integrator: Integrator,
    task: Task,
    action: ActionMode,
    decimation: u32,
    randomize: f32,
    n: usize,
    min_time: f64,
) -> quadbatch::Result<EnvRecord> {
    let mut config = EnvConfig { task, action, decimation, integrator, backend, ..EnvConfig::default() };
    let r = &mut config.randomize;
    (r.mass, r.inertia, r.thrust_coeff, r.torque_ratio, r.rotor_tau, r.drag) =
        (randomize, randomize, randomize, randomize, randomize, randomize);
    let mut env = VecEnv::new(n, config)?;
    let actions = hover_action(&env);
    let mut out = StepResult::new(n, env.obs_dim());
    env.step_into(&actions, &mut out)?; // warm-up
    let (mut steps, mut ended) = (0u64, 0u64);
    let start = Instant::now();
    loop {
        env.step_into(&actions, &mut out)?;
        steps += 1;
        ended += out.reason.iter().filter(|&&r| r != 0).count() as u64;
        if start.elapsed().as_secs_f64() >= min_time {
            break;
        }
    }
    let wall = start.elapsed().as_secs_f64();
    let batch = measure_batch(env.sim(), decimation, n, min_time)?;
    Ok(EnvRecord {
        backend: env.sim().backend().name().to_string(),
        device: env.sim().backend_note().to_string(),
        cpu_model: super::machine::cpu_model(),
        cores: super::machine::cores(),
        task: task.name(),
        action: action.name(),
        integrator: integrator.name(),
        drones: n,
        decimation,
        env_steps: steps,
        wall_s: wall,
        env_steps_per_s: steps as f64 / wall,
        physics_drone_steps_per_s: steps as f64 * n as f64 * decimation as f64 / wall,
        batch_drone_steps_per_s: batch,
        episodes_ended: ended,
        randomize,
        threads: rayon::current_num_threads(),
    })
}

/// Drone-steps/s of a plain batch with the env's settings, `decimation` steps per call.
fn measure_batch(like: &Sim, decimation: u32, n: usize, min_time: f64) -> quadbatch::Result<f64> {
    let config = SimConfig { ..*like.config() };
    let mut sim = Sim::builder(n).config(config).backend(like.backend()).build()?;
    // The env's commands (e.g. the hover CTBR command), so the batch flies as the env does.
    sim.set_references(like.batch().references())?;
    sim.step(decimation)?;
    let mut steps = 0u64;
    let start = Instant::now();
    loop {
        sim.step(decimation)?;
        steps += decimation as u64;
        if start.elapsed().as_secs_f64() >= min_time {
            break;
        }
    }
    Ok(n as f64 * steps as f64 / start.elapsed().as_secs_f64())
}
