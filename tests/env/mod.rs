//! The vectorized environment (`quadbatch::env`): autoreset semantics, resets and
//! their determinism, observations and rewards against hand computations, closed loops
//! through the API, randomization distributions, and bad input — for the quadrotor and
//! (`planar.rs`) the planar drone.

mod autoreset;
mod control;
mod distribution;
mod errors;
mod observe;
mod planar;
mod reset;

use quadbatch::env::{EnvConfig, StepResult, VecEnv};

/// Steps `env` with `policy(step, obs)` for `steps` steps, returning every result.
pub fn rollout(env: &mut VecEnv, steps: usize, mut policy: impl FnMut(usize, &[f32]) -> Vec<f32>) -> Vec<StepResult> {
    let mut obs = env.reset(None, Some(&vec![false; env.num_envs()])).expect("current obs");
    let mut out = Vec::new();
    for s in 0..steps {
        let r = env.step(&policy(s, &obs)).expect("step");
        obs = r.obs.clone();
        out.push(r);
    }
    out
}

/// A config with observation noise, randomization and short episodes: everything
/// random switched on.
pub fn busy_config() -> EnvConfig {
    let mut c = EnvConfig { max_episode_steps: 12, seed: 99, ..EnvConfig::default() };
    c.randomize.mass = 0.2.into();
    c.randomize.inertia = 0.1.into();
    c.randomize.thrust_coeff = 0.1.into();
    c.randomize.rotor_tau = 0.3.into();
    c.randomize.drag = 0.5.into();
    c.observation.noise.position = 0.01;
    c.observation.noise.rates = 0.05;
    c.observation.rotor_speeds = true;
    c
}

/// Pseudo-random actions in [-1.2, 1.2] (some clipped) for drone `i` at step `s`.
pub fn random_action(i: usize, s: usize, k: usize) -> f32 {
    quadbatch::rng::uniform_range(1234, i as u32, s as u32, k as u32, -1.2, 1.2)
}
