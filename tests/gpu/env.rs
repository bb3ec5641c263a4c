//! The vectorized environment on the GPU backend against the CPU's: the same seed and
//! actions give the same episodes (resets, randomized parameters, observations, rewards
//! and flags) within the parity tolerances, through body-rate and rotor-thrust actions,
//! for the quadrotor and the planar drone (one generic check).

use super::context;
use quadbatch::env::{
    ActionMode, AutoReset, Env, EnvConfig, EnvVehicle, PlanarActionMode, PlanarEnvConfig, ScaleDistribution,
};
use quadbatch::{GpuContext, Planar, Quadrotor};
use std::sync::Arc;

/// Steps a CPU and a GPU env of 300 drones under `config` for 40 steps with the same
/// small random actions about hover; every flag equal, every observation and reward
/// within 2e-3, at least one episode boundary per drone crossed.
fn parity<V: EnvVehicle>(ctx: &Arc<GpuContext>, config: V::Config, what: &str) {
    let n = 300;
    let mut cpu = Env::<V>::new(n, config.clone()).expect("cpu env");
    let mut gpu = Env::<V>::on_gpu(n, config, ctx.clone()).expect("gpu env");
    assert_eq!(gpu.sim().backend(), quadbatch::BackendKind::Gpu);
    let (d, a) = (cpu.obs_dim(), cpu.action_dim());
    let (mut worst_obs, mut ended) = (0.0f32, 0);
    for s in 0..40 {
        // Small random actions about hover, so every drone flies a different path.
        let actions: Vec<f32> = (0..n * a)
            .map(|k| quadbatch::rng::uniform_range(8, (k / a) as u32, s, (k % a) as u32, -0.3, 0.3))
            .collect();
        let (x, y) = (cpu.step(&actions).expect("cpu"), gpu.step(&actions).expect("gpu"));
        assert_eq!(x.terminated, y.terminated, "{what} step {s}: terminated");
        assert_eq!(x.truncated, y.truncated, "{what} step {s}: truncated");
        assert_eq!(x.has_final_obs, y.has_final_obs, "{what} step {s}");
        ended += x.truncated.iter().filter(|&&t| t).count();
        for i in 0..n {
            for c in 0..d {
                let (p, q) = (x.obs[i * d + c], y.obs[i * d + c]);
                worst_obs = worst_obs.max((p - q).abs());
                assert!((p - q).abs() < 2e-3, "{what} step {s}, drone {i}, column {c}: cpu {p}, gpu {q}");
            }
            assert!((x.reward[i] - y.reward[i]).abs() < 2e-3, "{what} step {s}, drone {i}: reward");
        }
    }
    assert!(ended >= n, "{what}: no episode boundary was crossed");
    println!("{what}: worst |obs cpu − obs gpu| over 40 env steps = {worst_obs:.2e}");
}

#[test]
fn the_env_on_the_gpu_matches_the_cpu() {
    let Some(ctx) = context() else { return };
    for (action, autoreset) in
        [(ActionMode::Ctbr, AutoReset::NextStep), (ActionMode::RotorThrusts, AutoReset::SameStep)]
    {
        let mut config = EnvConfig { action, autoreset, max_episode_steps: 15, seed: 21, ..EnvConfig::default() };
        config.randomize.mass = 0.2.into();
        config.randomize.thrust_coeff = 0.1.into();
        config.observation.noise.position = 0.01;
        parity::<Quadrotor>(&ctx, config, &format!("quadrotor {action:?}"));
    }
}

/// The planar pitch-rate loop (CTBR) and rotor thrusts, with an explicit distribution.
#[test]
fn the_planar_env_on_the_gpu_matches_the_cpu() {
    let Some(ctx) = context() else { return };
    for (action, autoreset) in
        [(PlanarActionMode::Ctbr, AutoReset::NextStep), (PlanarActionMode::RotorThrusts, AutoReset::SameStep)]
    {
        let mut config =
            PlanarEnvConfig { action, autoreset, max_episode_steps: 15, seed: 23, ..PlanarEnvConfig::default() };
        config.randomize.mass = ScaleDistribution::Uniform([0.8, 1.2]);
        config.randomize.thrust_coeff = 0.1.into();
        config.observation.noise.position = 0.01;
        parity::<Planar>(&ctx, config, &format!("planar {action:?}"));
    }
}
