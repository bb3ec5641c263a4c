//! The env step on the GPU backend's device: after the physics steps, the vehicle's env
//! program (`shaders/env_*.wgsl`) assembles every drone's observation row, reward and end
//! reason (crash, divergence, out-of-bounds, tilt) in the same submission, and only those
//! rows come back — one upload of the actions (with the small per-drone inputs: targets,
//! look-ahead targets, this and the previous action, the control word) and one readback
//! per env step. The host keeps the episode bookkeeping (time limit, invalid actions,
//! returns, autoreset), and writes the first row of a new episode itself from the row it
//! just reset. The noise is keyed as on the host (`(seed, drone id, env step, column)`).

use super::core::{target_at, Env};
use super::observe::EndReason;
use super::vehicle::EnvVehicle;
use crate::error::{Error, Result};
use crate::gpu::passes::{EnvPass, EnvUniforms, ENV_HELD, ENV_MAX_OBS, ENV_NONE};

/// A vehicle's env program on the device and where its model element holds what the
/// observation reads (`f32` words).
#[derive(Clone, Copy, Debug)]
pub struct GpuEnvProgram {
    /// Cache name of the program.
    pub name: &'static str,
    /// Its WGSL source.
    pub source: &'static str,
    /// Its entry point.
    pub entry_point: &'static str,
    /// Words per model element.
    pub model_stride: u32,
    /// Word of the rotor thrust limit `T_max`.
    pub thrust_max: u32,
    /// Word of the thrust coefficient `k_f` (unused by the planar drone's program).
    pub k_f: u32,
}

/// The device evaluation of an env: its program, the uniforms that do not change
/// between steps, and the input rows (reused).
#[derive(Debug)]
pub(super) struct DeviceEval {
    program: GpuEnvProgram,
    uniforms: EnvUniforms,
    in_stride: usize,
    inputs: Vec<u32>,
}

impl DeviceEval {
    /// The device evaluation of `env`, or `None` when it runs on the host: the CPU
    /// backend, more than [`ENV_MAX_OBS`] columns, or rows over a storage binding.
    pub(super) fn new<V: EnvVehicle>(env: &Env<V>) -> Option<Self> {
        let sim = env.sim();
        let (c, l) = (&env.common, env.layout());
        let (dims, a) = (c.dims, env.action_dim());
        let in_stride = 1 + 2 * dims + l.lookahead.1 * dims + 2 * a;
        if !sim.on_device() || l.dim > ENV_MAX_OBS || !sim.env_fits(in_stride, l.dim + 2) {
            return None;
        }
        let program = V::gpu_env();
        let col = |r: &Option<std::ops::Range<usize>>| r.as_ref().map_or(ENV_NONE, |r| r.start as u32);
        let w = &c.reward;
        let uniforms = EnvUniforms {
            model_stride: program.model_stride,
            model_thrust_max: program.thrust_max,
            model_k_f: program.k_f,
            obs_dim: l.dim as u32,
            action_dim: a as u32,
            look_count: l.lookahead.1 as u32,
            dims: dims as u32,
            attitude_mode: u32::from(l.attitude.len() == 4 && dims == 3),
            prev_col: col(&l.previous_action),
            rotor_col: col(&l.rotor_speeds),
            look_col: l.lookahead.0 as u32,
            noise_position: c.noise.position,
            noise_velocity: c.noise.velocity,
            noise_attitude: c.noise.attitude,
            noise_rates: c.noise.rates,
            w_alive: w.alive,
            w_position: w.position,
            w_velocity: w.velocity,
            w_rates: w.rates,
            w_action: w.action,
            w_action_rate: w.action_rate,
            w_crash: w.crash,
            cos_max_tilt: c.max_tilt.cos(),
            tilt_on: u32::from(c.max_tilt < std::f32::consts::PI),
            centre_x: c.target[0],
            centre_y: c.target[1],
            centre_z: c.target[2],
            bound_x: c.bounds[0],
            bound_y: c.bounds[1],
            bound_z: c.bounds[2],
            att_col: l.attitude.start as u32,
            rates_col: l.rates.start as u32,
            att_count: l.attitude.len() as u32,
            rates_count: l.rates.len() as u32,
            rotors: V::ROTORS as u32,
            in_stride: in_stride as u32,
            ..EnvUniforms::default()
        };
        Some(DeviceEval { program, uniforms, in_stride, inputs: vec![0; env.num_envs() * in_stride] })
    }
}

/// The end reason of a device code (the device writes 0 to 5).
fn reason_of(code: u32) -> EndReason {
    match code {
        1 => EndReason::Crashed,
        2 => EndReason::Diverged,
        3 => EndReason::OutOfBounds,
        4 => EndReason::Tilted,
        5 => EndReason::InvalidAction,
        _ => EndReason::None,
    }
}

impl<V: EnvVehicle> Env<V> {
    /// Advances the physics `steps` physics steps (0: none) and evaluates every drone on
    /// the device: running drones (`ended` false) after their step, held ones as they
    /// are. Fills `obs` (every row) and, for running drones, `outcomes` (reward and end
    /// reason, the time limit added here). `Ok(false)` when the env evaluates on the
    /// host.
    pub(super) fn device_step(&mut self, steps: u32, obs: &mut [f32], all_held: bool) -> Result<bool> {
        let Some(mut dev) = self.device.take() else { return Ok(false) };
        let result = self.device_step_with(&mut dev, steps, obs, all_held);
        self.device = Some(dev);
        result.map(|_| true)
    }

    fn device_step_with(&mut self, dev: &mut DeviceEval, steps: u32, obs: &mut [f32], all_held: bool) -> Result<()> {
        let (n, a, d, dims) = (self.num_envs(), self.action_dim(), self.obs_dim(), self.common.dims);
        let (stride, look) = (dev.in_stride, self.layout().lookahead.1);
        let env_dt = self.common.env_dt();
        for i in 0..n {
            let held = all_held || self.ended[i];
            let steps_now = if held { self.ep_steps[i] } else { self.ep_steps[i] + 1 };
            let (target, velocity) = target_at(&self.common, &self.trajectory, &self.targets, i, steps_now);
            let row = &mut dev.inputs[i * stride..(i + 1) * stride];
            row[0] = if held { ENV_HELD } else { self.outcomes[i].1 as u32 };
            let mut k = 1;
            for v in target[..dims].iter().chain(&velocity[..dims]) {
                row[k] = v.to_bits();
                k += 1;
            }
            let t = steps_now as f32 * env_dt;
            for j in 1..=look {
                let p = match &self.trajectory {
                    Some(tr) => tr.sample(t + j as f32 * self.common.lookahead_dt).pos,
                    None => target,
                };
                for v in &p[..dims] {
                    row[k] = v.to_bits();
                    k += 1;
                }
            }
            for v in self.actions[i * a..(i + 1) * a].iter().chain(&self.previous[i * a..(i + 1) * a]) {
                row[k] = v.to_bits();
                k += 1;
            }
        }
        let mut uniforms = dev.uniforms;
        uniforms.env_step = self.env_step as u32;
        uniforms.seed_lo = self.seed as u32;
        uniforms.seed_hi = (self.seed >> 32) as u32;
        let pass = EnvPass {
            name: dev.program.name,
            source: dev.program.source,
            entry_point: dev.program.entry_point,
            model_array: V::MODEL_ARRAY,
            uniforms,
            inputs: &dev.inputs,
        };
        let words = self
            .sim
            .advance_and_evaluate(steps, &pass)?
            .ok_or_else(|| Error::Backend { backend: "gpu".into(), message: "the env is not on the GPU".into() })?;
        for (i, row) in words.chunks_exact(d + 2).enumerate() {
            for (dst, &w) in obs[i * d..(i + 1) * d].iter_mut().zip(&row[..d]) {
                *dst = f32::from_bits(w);
            }
            if all_held || self.ended[i] {
                continue;
            }
            let mut reason = reason_of(row[d + 1]);
            if reason == EndReason::None && self.ep_steps[i] + 1 >= self.common.max_episode_steps {
                reason = EndReason::TimeLimit;
            }
            self.outcomes[i] = (f32::from_bits(row[d]), reason);
        }
        Ok(())
    }

    /// The physics batch with its host state brought up to date first (on the GPU
    /// backend the env step reads back only observations, rewards and end reasons, so
    /// the host state of [`Env::sim`] lags behind until this is called).
    pub fn synced_sim(&mut self) -> Result<&crate::sim::Sim<V>> {
        self.sim.sync()?;
        Ok(&self.sim)
    }

    /// True when observations, rewards and end reasons are computed on the device (the
    /// GPU backend, unless the observation is wider than the device pass allows).
    pub fn evaluates_on_device(&self) -> bool {
        self.device.is_some()
    }
}
