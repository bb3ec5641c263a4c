//! The vectorized environment on the GPU backend against the CPU's: the same seed and
//! actions give the same episodes (resets, randomized parameters, observations, rewards
//! and flags) within the parity tolerances, through body-rate and rotor-thrust actions.

use super::context;
use quadbatch::env::{ActionMode, AutoReset, EnvConfig, VecEnv};

#[test]
fn the_env_on_the_gpu_matches_the_cpu() {
    let Some(ctx) = context() else { return };
    for (action, autoreset) in
        [(ActionMode::Ctbr, AutoReset::NextStep), (ActionMode::RotorThrusts, AutoReset::SameStep)]
    {
        let mut config = EnvConfig { action, autoreset, max_episode_steps: 15, seed: 21, ..EnvConfig::default() };
        config.randomize.mass = 0.2;
        config.randomize.thrust_coeff = 0.1;
        config.observation.noise.position = 0.01;
        let n = 300;
        let mut cpu = VecEnv::new(n, config.clone()).expect("cpu env");
        let mut gpu = VecEnv::on_gpu(n, config, ctx.clone()).expect("gpu env");
        assert_eq!(gpu.sim().backend(), quadbatch::BackendKind::Gpu);
        let d = cpu.obs_dim();
        let mut worst_obs = 0.0f32;
        let mut ended = 0;
        for s in 0..40 {
            // Small random actions about hover, so every drone flies a different path.
            let actions: Vec<f32> = (0..n * 4)
                .map(|k| quadbatch::rng::uniform_range(8, (k / 4) as u32, s, (k % 4) as u32, -0.3, 0.3))
                .collect();
            let (a, b) = (cpu.step(&actions).expect("cpu"), gpu.step(&actions).expect("gpu"));
            assert_eq!(a.terminated, b.terminated, "{action:?} step {s}: terminated");
            assert_eq!(a.truncated, b.truncated, "{action:?} step {s}: truncated");
            assert_eq!(a.has_final_obs, b.has_final_obs, "{action:?} step {s}");
            ended += a.truncated.iter().filter(|&&t| t).count();
            for i in 0..n {
                for c in 0..d {
                    let (x, y) = (a.obs[i * d + c], b.obs[i * d + c]);
                    worst_obs = worst_obs.max((x - y).abs());
                    assert!((x - y).abs() < 2e-3, "{action:?} step {s}, drone {i}, column {c}: cpu {x}, gpu {y}");
                }
                assert!((a.reward[i] - b.reward[i]).abs() < 2e-3, "{action:?} step {s}, drone {i}: reward");
            }
        }
        assert!(ended >= n, "{action:?}: no episode boundary was crossed");
        println!("{action:?}: worst |obs cpu − obs gpu| over 40 env steps = {worst_obs:.2e}");
    }
}
