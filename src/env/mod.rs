//! `quadbatch::env`: a vectorized reinforcement-learning environment over a quadrotor
//! [`Sim`], following gymnasium's vector conventions (`reset(seed, mask) -> obs`,
//! `step(actions) -> (obs, reward, terminated, truncated)` plus per-drone info), so a
//! Python layer is a thin shim.
//!
//! One env step applies each drone's action (in `[-1, 1]`, mapped per [`ActionMode`]),
//! advances the physics [`EnvConfig::decimation`] steps in one call (on the CPU each
//! chunk of drones stays in cache for all of them; on the GPU it is one dispatch), then
//! assembles observations, rewards and flags on the host and resets the drones whose
//! episodes ended according to the [`AutoReset`] mode. Every random draw (reset
//! distribution, domain randomization, observation noise) is keyed by (seed, drone,
//! episode or env step), so a seed reproduces every episode at any thread count, any
//! split of the population ([`EnvConfig::drone_id_offset`]) and on both backends. The
//! layout, units, reward terms and the autoreset timeline are in `docs/env.md`.
//!
//! ```
//! use quadbatch::env::{EnvConfig, VecEnv};
//! let mut env = VecEnv::new(64, EnvConfig::default())?; // hover, CTBR, 50 Hz policy
//! let obs = env.reset(Some(7), None)?;
//! assert_eq!(obs.len(), 64 * env.obs_dim());
//! let hover = vec![0.0f32; 64 * env.action_dim()];
//! let out = env.step(&hover)?;
//! assert_eq!(out.reward.len(), 64);
//! # Ok::<(), quadbatch::Error>(())
//! ```

mod action;
mod config;
pub mod episode;
mod observe;

pub use action::{collective, hover_collective_action, rotor_thrust};
pub use config::{
    ActionLimits, ActionMode, AttitudeObs, AutoReset, EnvConfig, ObsConfig, ObsNoise, Randomization, ResetConfig,
    RewardConfig, Task, TerminationConfig, OBS_LAYOUT_VERSION,
};
pub use observe::{EndReason, ObsLayout};

use crate::batch::{SimConfig, Status};
use crate::control::Reference;
use crate::error::{Error, Result};
use crate::model::{Disturbance, QuadParams};
use crate::scenario::TrajectorySpec;
use crate::trajectory::Trajectory;
use crate::Sim;
use observe::DroneView;
use rayon::prelude::*;

/// Below this many drones the host work of a step runs on one thread.
const PARALLEL_DRONES: usize = 2048;

/// What one env step returns, one entry (or row) per drone. [`VecEnv::step`] returns a
/// fresh one each call; [`VecEnv::step_into`] fills a caller's.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct StepResult {
    /// Observations, row-major `num_envs × obs_dim`.
    pub obs: Vec<f32>,
    /// Rewards of the transitions.
    pub reward: Vec<f32>,
    /// The episode ended in a terminal state (crash, divergence, limits, invalid action).
    pub terminated: Vec<bool>,
    /// The episode was cut at `max_episode_steps`.
    pub truncated: Vec<bool>,
    /// Same-step autoreset: the last observation of the episode that ended (rows valid
    /// where `has_final_obs`), row-major like `obs`.
    pub final_obs: Vec<f32>,
    /// Where `final_obs` holds a row.
    pub has_final_obs: Vec<bool>,
    /// Return of the episode that ended this step (valid where it ended).
    pub episode_return: Vec<f32>,
    /// Length in env steps of the episode that ended this step (valid where it ended).
    pub episode_length: Vec<u32>,
    /// Why it ended ([`EndReason`] as `u8`; 0 where it did not).
    pub reason: Vec<u8>,
}

impl StepResult {
    /// Buffers for `num_envs` drones with `obs_dim` observation columns.
    pub fn new(num_envs: usize, obs_dim: usize) -> Self {
        let mut r = StepResult::default();
        r.resize(num_envs, obs_dim);
        r
    }

    fn resize(&mut self, n: usize, d: usize) {
        self.obs.resize(n * d, 0.0);
        self.reward.resize(n, 0.0);
        self.terminated.resize(n, false);
        self.truncated.resize(n, false);
        self.final_obs.resize(n * d, 0.0);
        self.has_final_obs.resize(n, false);
        self.episode_return.resize(n, 0.0);
        self.episode_length.resize(n, 0);
        self.reason.resize(n, 0);
    }
}

/// A vectorized environment of `num_envs` quadrotors (see the module docs).
#[derive(Debug)]
pub struct VecEnv {
    sim: Sim,
    config: EnvConfig,
    layout: ObsLayout,
    trajectory: Option<Trajectory>,
    track_start: [f32; 3],
    nominal: QuadParams,
    seed: u64,
    /// Per drone: the target (hover, waypoint), episodes started, steps and return of
    /// the current episode, whether it ended and waits for a reset, and why.
    targets: Vec<[f32; 3]>,
    episode: Vec<u32>,
    ep_steps: Vec<u32>,
    ep_return: Vec<f32>,
    ended: Vec<bool>,
    last_reason: Vec<EndReason>,
    /// The actions applied in the last step (clipped), and the ones before, `N × A`.
    actions: Vec<f32>,
    previous: Vec<f32>,
    env_step: u64,
    /// Scratch: references or rotor thrusts of this step, and each drone's outcome.
    refs: Vec<Reference>,
    thrusts: Vec<f32>,
    outcomes: Vec<(f32, EndReason)>,
}

impl VecEnv {
    /// `num_envs` drones under `config` (validated; errors name the field), every one
    /// reset with `config.seed`.
    pub fn new(num_envs: usize, config: EnvConfig) -> Result<Self> {
        Self::create(num_envs, config, |b| b)
    }

    /// [`VecEnv::new`] with the GPU backend on a context the caller already has (shared
    /// with other envs, batches or a learning framework); `config.backend` is ignored.
    #[cfg(feature = "gpu")]
    pub fn on_gpu(num_envs: usize, config: EnvConfig, context: std::sync::Arc<crate::GpuContext>) -> Result<Self> {
        Self::create(num_envs, config, |b| b.backend(crate::BackendKind::Gpu).gpu_context(context))
    }

    fn create(
        num_envs: usize,
        config: EnvConfig,
        backend: impl FnOnce(crate::SimBuilder) -> crate::SimBuilder,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(Error::invalid("num_envs", 0, "at least 1 drone"));
        }
        config.validate()?;
        let trajectory = match config.task {
            Task::Track => Some(track_spec(&config).build()?),
            _ => None,
        };
        let track_start = trajectory.as_ref().map_or(config.reset.target, |t| t.sample(0.0).pos);
        let nominal = config.nominal_params();
        let sim_config = SimConfig {
            dt: config.dt,
            integrator: config.integrator,
            controller: action::controller(config.action),
            ground_z: config.termination.ground_z,
            feedforward: action::FEEDFORWARD,
            ..SimConfig::default()
        };
        let builder = Sim::builder(num_envs)
            .params(nominal)
            .gains(action::gains(config.action, config.nominal_gains()))
            .setpoints(crate::Setpoint::at(config.reset.target, 0.0))
            .config(sim_config)
            .backend(config.backend)
            .drone_id_offset(config.drone_id_offset);
        let sim = backend(builder).build()?;
        let a = config.action.dim();
        let layout = ObsLayout::new(&config.observation, a);
        let seed = config.seed;
        let mut env = VecEnv {
            sim,
            layout,
            trajectory,
            track_start,
            nominal,
            seed,
            targets: vec![config.reset.target; num_envs],
            episode: vec![0; num_envs],
            ep_steps: vec![0; num_envs],
            ep_return: vec![0.0; num_envs],
            ended: vec![false; num_envs],
            last_reason: vec![EndReason::None; num_envs],
            actions: vec![0.0; num_envs * a],
            previous: vec![0.0; num_envs * a],
            env_step: 0,
            refs: vec![crate::Setpoint::at(config.reset.target, 0.0).reference(); num_envs],
            thrusts: vec![0.0; num_envs * 4],
            outcomes: vec![(0.0, EndReason::None); num_envs],
            config,
        };
        env.reset(Some(seed), None)?;
        Ok(env)
    }

    /// Number of drones.
    pub fn num_envs(&self) -> usize {
        self.targets.len()
    }
    /// Observation columns per drone.
    pub fn obs_dim(&self) -> usize {
        self.layout.dim
    }
    /// Action components per drone.
    pub fn action_dim(&self) -> usize {
        self.config.action.dim()
    }
    /// The config.
    pub fn config(&self) -> &EnvConfig {
        &self.config
    }
    /// The observation layout.
    pub fn layout(&self) -> &ObsLayout {
        &self.layout
    }
    /// One name per observation column (`ex`, `ey`, `ez`, `vx`, …, see `docs/env.md`).
    pub fn observation_names(&self) -> Vec<String> {
        self.layout.names.clone()
    }
    /// Lower and upper bound per observation column (±∞ where unbounded).
    pub fn observation_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        self.layout.bounds(&self.config.observation)
    }
    /// The physics batch (state, per-drone models, status) as of the last call.
    pub fn sim(&self) -> &Sim {
        &self.sim
    }
    /// The seed of the current episodes' streams.
    pub fn seed(&self) -> u64 {
        self.seed
    }
    /// Episodes drone `i` has started (the current one is this minus 1).
    pub fn episodes_started(&self, i: usize) -> u32 {
        self.episode[i]
    }
    /// Env steps taken in drone `i`'s current episode.
    pub fn episode_steps(&self, i: usize) -> u32 {
        self.ep_steps[i]
    }
    /// Where drone `i` should be now (m).
    pub fn target(&self, i: usize) -> [f32; 3] {
        self.target_at(i, self.ep_steps[i]).0
    }

    /// Starts new episodes and returns every drone's observation (row-major
    /// `num_envs × obs_dim`, a fresh buffer). `seed` restarts the streams: every drone's
    /// episode counter and the noise's step counter go back to 0, so the same seed gives
    /// the same episodes and the same noise. `mask`
    /// (one flag per drone) resets only the drones it marks; the others are untouched
    /// (their rows are their current observations).
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<Vec<f32>> {
        let mut obs = vec![0.0; self.num_envs() * self.obs_dim()];
        self.reset_into(seed, mask, &mut obs)?;
        Ok(obs)
    }

    /// [`VecEnv::reset`] into the caller's buffer of `num_envs × obs_dim`.
    pub fn reset_into(&mut self, seed: Option<u64>, mask: Option<&[bool]>, obs: &mut [f32]) -> Result<()> {
        let n = self.num_envs();
        if let Some(m) = mask {
            if m.len() != n {
                return Err(Error::Length { field: "reset mask".into(), got: m.len(), expected: n });
            }
        }
        check_obs_len(obs, n * self.obs_dim())?;
        if let Some(s) = seed {
            self.seed = s;
            self.episode.fill(0);
            self.env_step = 0;
        }
        for i in 0..n {
            if mask.is_none_or(|m| m[i]) {
                self.start_episode(i)?;
            }
        }
        self.write_all_obs(obs);
        Ok(())
    }

    /// One env step with `actions` (row-major `num_envs × action_dim`, each in `[-1, 1]`;
    /// values outside are clipped, a non-finite one terminates that drone with
    /// [`EndReason::InvalidAction`]). Returns fresh buffers.
    pub fn step(&mut self, actions: &[f32]) -> Result<StepResult> {
        let mut out = StepResult::new(self.num_envs(), self.obs_dim());
        self.step_into(actions, &mut out)?;
        Ok(out)
    }

    /// [`VecEnv::step`] into the caller's buffers (resized if they are not
    /// `num_envs` long).
    pub fn step_into(&mut self, actions: &[f32], out: &mut StepResult) -> Result<()> {
        let (n, a) = (self.num_envs(), self.action_dim());
        if actions.len() != n * a {
            return Err(Error::Length {
                field: format!("actions ({n} drones × {a})"),
                got: actions.len(),
                expected: n * a,
            });
        }
        out.resize(n, self.obs_dim());
        self.env_step += 1;
        std::mem::swap(&mut self.actions, &mut self.previous);
        self.apply_actions(actions)?;
        self.sim.step(self.config.decimation)?;
        self.evaluate(out);
        self.finish(out)
    }

    /// Clips and maps the actions of the drones that run, holds the others, and hands
    /// the commands to the batch.
    fn apply_actions(&mut self, actions: &[f32]) -> Result<()> {
        let a = self.action_dim();
        let mode = self.config.action;
        let models = self.sim.batch().models();
        let mut hold = Vec::new();
        for i in 0..self.num_envs() {
            let row = &actions[i * a..(i + 1) * a];
            let model = &models[i % models.len()];
            let applied = &mut self.actions[i * a..(i + 1) * a];
            self.outcomes[i] = (0.0, EndReason::None);
            if self.ended[i] {
                // Held: its previous action stays what it was.
                applied.copy_from_slice(&self.previous[i * a..(i + 1) * a]);
                self.thrusts[4 * i..4 * i + 4].fill(model.mass * crate::model::GRAVITY as f32 / 4.0);
                continue;
            }
            if !row.iter().all(|x| x.is_finite()) {
                self.outcomes[i].1 = EndReason::InvalidAction;
                hold.push(i);
                applied.fill(0.0);
                self.thrusts[4 * i..4 * i + 4].fill(model.mass * crate::model::GRAVITY as f32 / 4.0);
                continue;
            }
            for (dst, &x) in applied.iter_mut().zip(row) {
                *dst = x.clamp(-1.0, 1.0);
            }
            if mode == ActionMode::RotorThrusts {
                for (t, &x) in self.thrusts[4 * i..4 * i + 4].iter_mut().zip(applied.iter()) {
                    *t = action::rotor_thrust(x, model);
                }
            } else {
                let target = target_at(&self.config, &self.trajectory, &self.targets, i, self.ep_steps[i]).0;
                self.refs[i] = action::reference(mode, applied, model, &self.config.limits, target);
            }
        }
        for i in hold {
            self.sim.hold_drone(i)?;
        }
        if mode == ActionMode::RotorThrusts {
            self.sim.set_rotor_thrusts(&self.thrusts)
        } else {
            self.sim.set_references(&self.refs)
        }
    }

    /// Observation rows, rewards and end reasons of the drones that ran (on several
    /// threads for large batches); the held ones are settled in [`VecEnv::finish`].
    fn evaluate(&mut self, out: &mut StepResult) {
        let d = self.obs_dim();
        let work = |this: &VecEnv, (i, (row, outcome)): (usize, (&mut [f32], &mut (f32, EndReason)))| {
            if this.ended[i] {
                return;
            }
            let view = this.view(i);
            let steps = this.ep_steps[i] + 1;
            let (target, target_vel) = this.target_at(i, steps);
            let mut reason = outcome.1;
            if reason == EndReason::None {
                reason = match this.sim.status(i) {
                    Status::Crashed => EndReason::Crashed,
                    Status::Diverged => EndReason::Diverged,
                    _ => observe::check_limits(&this.config, view.pos, view.quat),
                };
            }
            if reason == EndReason::None && steps >= this.config.max_episode_steps {
                reason = EndReason::TimeLimit;
            }
            let a = this.action_dim();
            let e = std::array::from_fn(|k| view.pos[k] - target[k]);
            let v_err = std::array::from_fn(|k| view.vel[k] - target_vel[k]);
            let applied = &this.actions[i * a..(i + 1) * a];
            let before = &this.previous[i * a..(i + 1) * a];
            let r = observe::reward(&this.config.reward, e, v_err, view.omega, applied, before, reason.terminated());
            *outcome = (if r.is_finite() { r } else { -this.config.reward.crash }, reason);
            this.write_row(i, steps, row);
        };
        let mut outcomes = std::mem::take(&mut self.outcomes);
        let this = &*self;
        if this.num_envs() >= PARALLEL_DRONES {
            out.obs.par_chunks_mut(d).zip(outcomes.par_iter_mut()).enumerate().for_each(|x| work(this, x));
        } else {
            out.obs.chunks_mut(d).zip(outcomes.iter_mut()).enumerate().for_each(|x| work(this, x));
        }
        self.outcomes = outcomes;
    }

    /// Flags, episode statistics and the resets of the autoreset mode.
    fn finish(&mut self, out: &mut StepResult) -> Result<()> {
        let d = self.obs_dim();
        for i in 0..self.num_envs() {
            out.has_final_obs[i] = false;
            out.episode_return[i] = 0.0;
            out.episode_length[i] = 0;
            if self.ended[i] {
                // Ended before this step: reset now (next-step) or held (disabled).
                let repeat = self.last_reason[i];
                let reset = self.config.autoreset != AutoReset::Disabled;
                if reset {
                    self.start_episode(i)?;
                }
                self.write_row(i, self.ep_steps[i], &mut out.obs[i * d..(i + 1) * d]);
                let reason = if reset { EndReason::None } else { repeat };
                set_flags(out, i, 0.0, reason);
                continue;
            }
            let (r, reason) = self.outcomes[i];
            self.ep_steps[i] += 1;
            self.ep_return[i] += r;
            set_flags(out, i, r, reason);
            if reason == EndReason::None {
                continue;
            }
            out.episode_return[i] = self.ep_return[i];
            out.episode_length[i] = self.ep_steps[i];
            self.last_reason[i] = reason;
            if self.config.autoreset == AutoReset::SameStep {
                out.final_obs[i * d..(i + 1) * d].copy_from_slice(&out.obs[i * d..(i + 1) * d]);
                out.has_final_obs[i] = true;
                self.start_episode(i)?;
                self.write_row(i, 0, &mut out.obs[i * d..(i + 1) * d]);
            } else {
                self.ended[i] = true;
                self.sim.hold_drone(i)?;
            }
        }
        Ok(())
    }

    /// Starts the next episode of drone `i`.
    fn start_episode(&mut self, i: usize) -> Result<()> {
        let e = self.episode[i];
        self.episode[i] = e.wrapping_add(1);
        let id = self.config.drone_id_offset.wrapping_add(i as u32);
        let start = episode::draw(&self.config, &self.nominal, self.track_start, self.seed, id, e);
        if let Some(p) = &start.params {
            self.sim.set_drone_params(i, p, &Disturbance::default())?;
        }
        self.sim.reset_drone(i, &start.initial)?;
        self.targets[i] = start.target;
        self.ep_steps[i] = 0;
        self.ep_return[i] = 0.0;
        self.ended[i] = false;
        self.last_reason[i] = EndReason::None;
        let a = self.action_dim();
        self.actions[i * a..(i + 1) * a].fill(0.0);
        self.previous[i * a..(i + 1) * a].fill(0.0);
        Ok(())
    }

    /// The target position and velocity of drone `i` after `steps` env steps of its
    /// episode.
    fn target_at(&self, i: usize, steps: u32) -> ([f32; 3], [f32; 3]) {
        target_at(&self.config, &self.trajectory, &self.targets, i, steps)
    }

    /// Drone `i` as the observation reads it.
    fn view(&self, i: usize) -> DroneView<'_> {
        let s = self.sim.state();
        let models = self.sim.batch().models();
        let m = &models[i % models.len()];
        let n_max = (m.thrust_max / m.k_f).sqrt();
        let a = self.action_dim();
        DroneView {
            pos: std::array::from_fn(|k| s.pos[k][i]),
            vel: std::array::from_fn(|k| s.vel[k][i]),
            quat: std::array::from_fn(|k| s.quat[k][i]),
            omega: std::array::from_fn(|k| s.omega[k][i]),
            rotor_speeds: std::array::from_fn(|k| s.rotor_speed[k][i] / n_max),
            previous_action: &self.actions[i * a..(i + 1) * a],
        }
    }

    /// Writes drone `i`'s observation after `steps` steps of its episode into `row`.
    fn write_row(&self, i: usize, steps: u32, row: &mut [f32]) {
        let (target, _) = self.target_at(i, steps);
        let dt_env = self.config.dt * self.config.decimation as f32;
        let t = steps as f32 * dt_env;
        let look_dt = self.config.observation.lookahead_dt;
        let look = (1..).map(move |j| match &self.trajectory {
            Some(tr) => tr.sample(t + j as f32 * look_dt).pos,
            None => target,
        });
        let id = self.config.drone_id_offset.wrapping_add(i as u32);
        let view = self.view(i);
        observe::write_row(
            row,
            &self.layout,
            &self.config.observation,
            &view,
            target,
            look,
            self.seed,
            id,
            self.env_step as u32,
        );
    }

    fn write_all_obs(&self, obs: &mut [f32]) {
        let d = self.obs_dim();
        for (i, row) in obs.chunks_mut(d).enumerate() {
            self.write_row(i, self.ep_steps[i], row);
        }
    }
}

fn set_flags(out: &mut StepResult, i: usize, reward: f32, reason: EndReason) {
    out.reward[i] = reward;
    out.terminated[i] = reason.terminated();
    out.truncated[i] = reason == EndReason::TimeLimit;
    out.reason[i] = reason as u8;
}

fn check_obs_len(obs: &[f32], expected: usize) -> Result<()> {
    if obs.len() != expected {
        return Err(Error::Length { field: "observation buffer".into(), got: obs.len(), expected });
    }
    Ok(())
}

/// The target position and velocity of drone `i` after `steps` env steps.
fn target_at(
    config: &EnvConfig,
    trajectory: &Option<Trajectory>,
    targets: &[[f32; 3]],
    i: usize,
    steps: u32,
) -> ([f32; 3], [f32; 3]) {
    match trajectory {
        Some(tr) => {
            let s = tr.sample(steps as f32 * config.dt * config.decimation as f32);
            (s.pos, s.vel)
        }
        None => (targets[i], [0.0; 3]),
    }
}

/// The track task's trajectory: the config's, or a figure-8 (1 m × 0.5 m, 5 s laps)
/// about `reset.target` as long as an episode.
fn track_spec(config: &EnvConfig) -> TrajectorySpec {
    config.trajectory.clone().unwrap_or_else(|| {
        let episode = config.max_episode_steps as f64 * config.decimation as f64 * config.dt as f64;
        TrajectorySpec::Figure8 {
            center: config.reset.target.map(|x| x as f64),
            a: 1.0,
            b: 0.5,
            period: 5.0,
            laps: ((episode / 5.0).ceil() as u32).clamp(1, crate::trajectory::MAX_LAPS),
        }
    })
}
