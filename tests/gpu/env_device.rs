//! The env evaluated on the device (observation rows, rewards and end reasons written by
//! `shaders/env_*.wgsl`, read back instead of the state) against the CPU env: every
//! autoreset mode, with observation noise, randomization and look-ahead, for both
//! vehicles; a masked reset; and what one env step reads back.

use super::context;
use quadbatch::env::{AttitudeObs, AutoReset, Env, EnvConfig, EnvVehicle, PlanarEnvConfig, Task};
use quadbatch::{GpuContext, Planar, Quadrotor};
use std::sync::Arc;

/// Largest |cpu − gpu| of an observation column or a reward, relative to
/// `max(1, |cpu|)`: the physics parity tolerances, grown over the steps of an episode.
const TOLERANCE: f32 = 2e-3;

/// Random actions in `[-0.4, 0.4]` (some drones get a non-finite one at step 7).
fn actions(n: usize, a: usize, s: u32) -> Vec<f32> {
    (0..n * a)
        .map(|k| {
            if s == 7 && k / a % 97 == 5 {
                f32::NAN
            } else {
                quadbatch::rng::uniform_range(3, (k / a) as u32, s, (k % a) as u32, -0.4, 0.4)
            }
        })
        .collect()
}

/// Steps both envs 60 times; flags and reasons identical, obs and rewards within
/// [`TOLERANCE`]; the device env must evaluate on the device.
fn agree<V: EnvVehicle>(ctx: &Arc<GpuContext>, config: V::Config, what: &str) {
    let n = 200;
    let mut cpu = Env::<V>::new(n, config.clone()).expect("cpu env");
    let mut gpu = Env::<V>::on_gpu(n, config, ctx.clone()).expect("gpu env");
    assert!(gpu.evaluates_on_device(), "{what}: not on the device");
    let (d, a) = (cpu.obs_dim(), cpu.action_dim());
    let close = |p: f32, q: f32| (p - q).abs() <= TOLERANCE * p.abs().max(1.0);
    let (mut ended, mut worst) = (0, 0.0f32);
    for s in 0..60 {
        let act = actions(n, a, s);
        let (x, y) = (cpu.step(&act).expect("cpu"), gpu.step(&act).expect("gpu"));
        assert_eq!(x.reason, y.reason, "{what} step {s}: reasons");
        assert_eq!(x.terminated, y.terminated, "{what} step {s}");
        assert_eq!(x.truncated, y.truncated, "{what} step {s}");
        assert_eq!(x.has_final_obs, y.has_final_obs, "{what} step {s}");
        assert_eq!(x.episode_length, y.episode_length, "{what} step {s}");
        ended += x.reason.iter().filter(|&&r| r != 0).count();
        for k in 0..n * d {
            worst = worst.max((x.obs[k] - y.obs[k]).abs());
            assert!(
                close(x.obs[k], y.obs[k]),
                "{what} step {s} drone {} col {}: {} vs {}",
                k / d,
                k % d,
                x.obs[k],
                y.obs[k]
            );
            if x.has_final_obs[k / d] {
                assert!(close(x.final_obs[k], y.final_obs[k]), "{what} step {s}: final obs");
            }
        }
        for i in 0..n {
            assert!(close(x.reward[i], y.reward[i]), "{what} step {s} drone {i}: {} vs {}", x.reward[i], y.reward[i]);
        }
        if s == 30 {
            // A masked reset in the middle: the same rows on both.
            let mask: Vec<bool> = (0..n).map(|i| i % 3 == 0).collect();
            let (p, q) = (cpu.reset(None, Some(&mask)).expect("cpu"), gpu.reset(None, Some(&mask)).expect("gpu"));
            assert!(p.iter().zip(&q).all(|(p, q)| close(*p, *q)), "{what}: masked reset rows");
        }
    }
    assert!(ended >= n, "{what}: only {ended} episodes ended");
    // The host state, synced on request, is the device's (the CPU's within tolerance).
    let p = <V as quadbatch::batch::BatchVehicle>::position(cpu.synced_sim().expect("sync").state(), 0).to_vec();
    let q = <V as quadbatch::batch::BatchVehicle>::position(gpu.synced_sim().expect("sync").state(), 0).to_vec();
    assert!(p.iter().zip(&q).all(|(p, q)| close(*p, *q)), "{what}: synced positions");
    println!("{what}: worst |obs cpu − obs gpu| = {worst:.2e}");
}

#[test]
fn the_device_evaluated_quadrotor_env_matches_the_cpu_in_every_autoreset_mode() {
    let Some(ctx) = context() else { return };
    for (autoreset, attitude, task) in [
        (AutoReset::NextStep, AttitudeObs::Matrix, Task::Hover),
        (AutoReset::SameStep, AttitudeObs::Quaternion, Task::Track),
        (AutoReset::Disabled, AttitudeObs::Matrix, Task::Waypoint),
    ] {
        let mut c = EnvConfig { autoreset, task, max_episode_steps: 20, seed: 5, ..EnvConfig::default() };
        c.observation.attitude = attitude;
        c.observation.rotor_speeds = true;
        c.observation.lookahead = if task == Task::Track { 2 } else { 0 };
        c.observation.noise.position = 0.01;
        c.observation.noise.rates = 0.02;
        c.randomize.mass = 0.2.into();
        c.randomize.thrust_coeff = 0.1.into();
        c.termination.max_tilt = 0.5;
        agree::<Quadrotor>(&ctx, c, &format!("quadrotor {autoreset:?} {task:?}"));
    }
}

#[test]
fn the_device_evaluated_planar_env_matches_the_cpu_in_every_autoreset_mode() {
    let Some(ctx) = context() else { return };
    for (autoreset, task) in
        [(AutoReset::NextStep, Task::Track), (AutoReset::SameStep, Task::Hover), (AutoReset::Disabled, Task::Hover)]
    {
        let mut c = PlanarEnvConfig { autoreset, task, max_episode_steps: 20, seed: 9, ..PlanarEnvConfig::default() };
        c.observation.rotor_speeds = true;
        c.observation.lookahead = if task == Task::Track { 3 } else { 0 };
        c.observation.noise.velocity = 0.01;
        c.observation.noise.attitude = 0.01;
        c.randomize.mass = 0.2.into();
        agree::<Planar>(&ctx, c, &format!("planar {autoreset:?} {task:?}"));
    }
}

/// One env step on the device reads back the observation, reward and reason rows of the
/// batch — `(obs_dim + 2) · 4` bytes per drone — and not the state (27 + 6 + 1 words per
/// quadrotor drone); a reset reads nothing back.
#[test]
fn an_env_step_on_the_device_reads_back_only_obs_reward_and_flags() {
    let Some(ctx) = context() else { return };
    let n = 512;
    let mut env =
        Env::<Quadrotor>::on_gpu(n, EnvConfig { max_episode_steps: 5, ..EnvConfig::default() }, ctx).expect("env");
    let d = env.obs_dim();
    let per_step = (n * (d + 2) * 4) as u64;
    let state_bytes =
        (n * (quadbatch::gpu::STATE_COMPONENTS as usize + quadbatch::gpu::METRIC_COMPONENTS as usize + 1) * 4) as u64;
    assert!(per_step < state_bytes);
    let read = |env: &Env<Quadrotor>| env.sim().gpu_bytes_read_back().expect("gpu");
    for s in 0..12 {
        let before = read(&env);
        env.step(&vec![0.0; n * env.action_dim()]).expect("step");
        let step = read(&env) - before;
        assert!(step <= per_step, "step {s}: {step} bytes read back, obs + reward + flags are {per_step}");
        assert!(step > 0, "step {s}: nothing read back");
    }
    let before = read(&env);
    env.reset(Some(3), None).expect("reset");
    assert_eq!(read(&env), before, "a reset of every drone read something back");
}
