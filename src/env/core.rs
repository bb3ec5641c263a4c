//! [`Env`]: the episode machinery every vehicle's environment shares — apply actions,
//! step the physics `decimation` steps in one call, evaluate observations, rewards and
//! end conditions on the host (in parallel for large batches), keep episode counters and
//! returns, and reset the drones whose episodes ended by the autoreset mode.

use super::config::{AutoReset, Common, Task};
use super::episode::Draws;
use super::observe::{self, DroneView, EndReason, ObsLayout};
use super::vehicle::{EnvVehicle, MAX_ACTION_DIM};
use crate::error::{Error, Result};
use crate::scenario::TrajectorySpec;
use crate::sim::{Sim, SimBuilder};
use crate::trajectory::Trajectory;

/// What one env step returns, one entry (or row) per drone. [`Env::step`] returns a
/// fresh one each call; [`Env::step_into`] fills a caller's.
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

/// A vectorized environment of `num_envs` drones of vehicle `V` (see the module docs of
/// [`crate::env`]): [`VecEnv`](super::VecEnv) for quadrotors,
/// [`PlanarVecEnv`](super::PlanarVecEnv) for planar drones.
#[derive(Debug)]
pub struct Env<V: EnvVehicle> {
    pub(super) sim: Sim<V>,
    pub(super) config: V::Config,
    pub(super) common: Common,
    layout: ObsLayout,
    pub(super) trajectory: Option<Trajectory>,
    track_start: [f32; 3],
    nominal: V::Params,
    pub(super) seed: u64,
    /// Per drone: the target (hover, waypoint), episodes started, steps and return of
    /// the current episode, whether it ended and waits for a reset, and why.
    pub(super) targets: Vec<[f32; 3]>,
    episode: Vec<u32>,
    pub(super) ep_steps: Vec<u32>,
    ep_return: Vec<f32>,
    pub(super) ended: Vec<bool>,
    last_reason: Vec<EndReason>,
    /// The actions applied in the last step (clipped), and the ones before, `N × A`.
    pub(super) actions: Vec<f32>,
    pub(super) previous: Vec<f32>,
    pub(super) env_step: u64,
    /// Scratch: rotor thrusts of this step (rotor-thrust actions only; empty when a
    /// controller runs), and each drone's outcome.
    pub(super) thrusts: Vec<f32>,
    pub(super) outcomes: Vec<(f32, EndReason)>,
    /// The device evaluation (GPU backend), if the env uses it.
    #[cfg(feature = "gpu")]
    pub(super) device: Option<super::device::DeviceEval>,
}

impl<V: EnvVehicle> Env<V> {
    /// `num_envs` drones under `config` (validated; errors name the field), every one
    /// reset with the config's seed.
    pub fn new(num_envs: usize, config: V::Config) -> Result<Self> {
        let backend = V::common(&config).backend;
        Self::create(num_envs, config, |b| b.backend(backend))
    }

    /// [`Env::new`] with the GPU backend on a context the caller already has (shared
    /// with other envs, batches or a learning framework); the config's backend is
    /// ignored.
    #[cfg(feature = "gpu")]
    pub fn on_gpu(num_envs: usize, config: V::Config, context: std::sync::Arc<crate::GpuContext>) -> Result<Self> {
        Self::create(num_envs, config, |b| b.backend(crate::BackendKind::Gpu).gpu_context(context))
    }

    fn create(
        num_envs: usize,
        config: V::Config,
        backend: impl FnOnce(SimBuilder<V>) -> SimBuilder<V>,
    ) -> Result<Self> {
        if num_envs == 0 {
            return Err(Error::invalid("num_envs", 0, "at least 1 drone"));
        }
        let common = V::common(&config);
        common.validate()?;
        V::validate(&config)?;
        let trajectory = match common.task {
            Task::Track => Some(track_spec(&common, V::trajectory(&config)).build()?),
            _ => None,
        };
        let track_start = trajectory.as_ref().map_or(common.target, |t| t.sample(0.0).pos);
        let builder = V::builder(&config, num_envs).drone_id_offset(common.drone_id_offset);
        let sim = backend(builder).build()?;
        let a = V::action_dim(&config);
        if !(1..=MAX_ACTION_DIM).contains(&a) {
            return Err(Error::InvalidValue {
                field: "action_dim".into(),
                value: a.to_string(),
                expected: format!("1 to {MAX_ACTION_DIM} action components per drone"),
            });
        }
        let layout = ObsLayout::new(&V::obs_spec(&config));
        let mut env = Env {
            sim,
            layout,
            trajectory,
            track_start,
            nominal: V::nominal(&config),
            seed: common.seed,
            targets: vec![common.target; num_envs],
            episode: vec![0; num_envs],
            ep_steps: vec![0; num_envs],
            ep_return: vec![0.0; num_envs],
            ended: vec![false; num_envs],
            last_reason: vec![EndReason::None; num_envs],
            actions: vec![0.0; num_envs * a],
            previous: vec![0.0; num_envs * a],
            env_step: 0,
            thrusts: vec![0.0; if V::rotor_actions(&config) { num_envs * V::ROTORS } else { 0 }],
            outcomes: vec![(0.0, EndReason::None); num_envs],
            config,
            common,
            #[cfg(feature = "gpu")]
            device: None,
        };
        #[cfg(feature = "gpu")]
        {
            env.device = super::device::DeviceEval::new(&env);
        }
        env.reset(Some(common.seed), None)?;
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
        V::action_dim(&self.config)
    }
    /// The config.
    pub fn config(&self) -> &V::Config {
        &self.config
    }
    /// The observation layout.
    pub fn layout(&self) -> &ObsLayout {
        &self.layout
    }
    /// One name per observation column (`ex`, `ey`, …, see `docs/env.md`).
    pub fn observation_names(&self) -> Vec<String> {
        self.layout.names.clone()
    }
    /// Lower and upper bound per observation column (±∞ where unbounded).
    pub fn observation_bounds(&self) -> (Vec<f32>, Vec<f32>) {
        self.layout.bounds(&self.common.noise)
    }
    /// The physics batch (state, per-drone models, status) as of the last call. On the
    /// GPU backend, where observations, rewards and end reasons are computed on the
    /// device, its host state is as of the last sync: [`Env::synced_sim`] brings it up
    /// to date.
    pub fn sim(&self) -> &Sim<V> {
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
    /// Where drone `i` should be now (m; the planar drone's `[x, y, 0]`).
    pub fn target(&self, i: usize) -> [f32; 3] {
        self.target_at(i, self.ep_steps[i]).0
    }

    /// Starts new episodes and returns every drone's observation (row-major
    /// `num_envs × obs_dim`, a fresh buffer). `seed` restarts the streams: every drone's
    /// episode counter and the noise's step counter go back to 0, so the same seed gives
    /// the same episodes and the same noise. `mask` (one flag per drone) resets only the
    /// drones it marks; the others are untouched (their rows are their current
    /// observations).
    pub fn reset(&mut self, seed: Option<u64>, mask: Option<&[bool]>) -> Result<Vec<f32>> {
        let mut obs = vec![0.0; self.num_envs() * self.obs_dim()];
        self.reset_into(seed, mask, &mut obs)?;
        Ok(obs)
    }

    /// [`Env::reset`] into the caller's buffer of `num_envs × obs_dim`.
    pub fn reset_into(&mut self, seed: Option<u64>, mask: Option<&[bool]>, obs: &mut [f32]) -> Result<()> {
        let n = self.num_envs();
        if let Some(m) = mask {
            if m.len() != n {
                return Err(Error::Length { field: "reset mask".into(), got: m.len(), expected: n });
            }
        }
        let expected = n * self.obs_dim();
        if obs.len() != expected {
            return Err(Error::Length { field: "observation buffer".into(), got: obs.len(), expected });
        }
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
        // On the device path the rows of drones that were not reset come from the
        // device (their host rows are stale); a reset drone's host row is its own.
        let from_device = mask.is_some() && self.device_step(0, obs, true)?;
        let d = self.obs_dim();
        for (i, row) in obs.chunks_mut(d).enumerate() {
            if !from_device || mask.is_some_and(|m| m[i]) {
                self.write_row(i, self.ep_steps[i], row);
            }
        }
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

    /// [`Env::step`] into the caller's buffers (resized if they are not `num_envs`
    /// long).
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
        if !self.device_step(self.common.decimation, &mut out.obs, false)? {
            self.sim.step(self.common.decimation)?;
            self.evaluate(&mut out.obs);
        }
        self.finish(out)
    }

    /// Flags, episode statistics and the resets of the autoreset mode.
    fn finish(&mut self, out: &mut StepResult) -> Result<()> {
        let d = self.obs_dim();
        let on_device = self.evaluates_on_device();
        for i in 0..self.num_envs() {
            out.has_final_obs[i] = false;
            out.episode_return[i] = 0.0;
            out.episode_length[i] = 0;
            if self.ended[i] {
                // Ended before this step: reset now (next-step) or held (disabled).
                let repeat = self.last_reason[i];
                let reset = self.common.autoreset != AutoReset::Disabled;
                if reset {
                    self.start_episode(i)?;
                }
                // A held drone's row came from the device when it evaluates there.
                if reset || !on_device {
                    self.write_row(i, self.ep_steps[i], &mut out.obs[i * d..(i + 1) * d]);
                }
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
            if self.common.autoreset == AutoReset::SameStep {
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
        let id = self.common.drone_id_offset.wrapping_add(i as u32);
        let draws = Draws { seed: self.seed, id, episode: e };
        let start = V::draw(&self.config, &self.nominal, self.track_start, &draws);
        if let Some(p) = &start.params {
            self.sim.set_drone_params(i, p, &V::Disturbance::default())?;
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
    pub(super) fn target_at(&self, i: usize, steps: u32) -> ([f32; 3], [f32; 3]) {
        target_at(&self.common, &self.trajectory, &self.targets, i, steps)
    }

    /// Writes drone `i`'s observation after `steps` steps of its episode into `row`.
    fn write_row(&self, i: usize, steps: u32, row: &mut [f32]) {
        let a = self.action_dim();
        let view = V::view(&self.config, &self.sim, i, &self.actions[i * a..(i + 1) * a]);
        self.write_view_row(i, steps, &view, self.target_at(i, steps).0, row);
    }

    /// [`Env::write_row`] from drone `i`'s view and its target after `steps` steps,
    /// already at hand.
    pub(super) fn write_view_row(&self, i: usize, steps: u32, view: &DroneView<'_>, target: [f32; 3], row: &mut [f32]) {
        let t = steps as f32 * self.common.env_dt();
        let look_dt = self.common.lookahead_dt;
        let look = (1..).map(move |j| match &self.trajectory {
            Some(tr) => tr.sample(t + j as f32 * look_dt).pos,
            None => target,
        });
        let id = self.common.drone_id_offset.wrapping_add(i as u32);
        let noise = &self.common.noise;
        observe::write_row(row, &self.layout, noise, view, target, look, self.seed, id, self.env_step as u32);
    }
}

fn set_flags(out: &mut StepResult, i: usize, reward: f32, reason: EndReason) {
    out.reward[i] = reward;
    out.terminated[i] = reason.terminated();
    out.truncated[i] = reason == EndReason::TimeLimit;
    out.reason[i] = reason as u8;
}

/// The target position and velocity of drone `i` after `steps` env steps.
pub(super) fn target_at(
    c: &Common,
    trajectory: &Option<Trajectory>,
    targets: &[[f32; 3]],
    i: usize,
    steps: u32,
) -> ([f32; 3], [f32; 3]) {
    match trajectory {
        Some(tr) => {
            let s = tr.sample(steps as f32 * c.dt * c.decimation as f32);
            (s.pos, s.vel)
        }
        None => (targets[i], [0.0; 3]),
    }
}

/// The track task's trajectory: the config's, or a figure-8 (1 m × 0.5 m, 5 s laps)
/// about `reset.target` as long as an episode (in the planar drone's plane: x and y).
fn track_spec(c: &Common, given: Option<&TrajectorySpec>) -> TrajectorySpec {
    given.cloned().unwrap_or_else(|| {
        let episode = c.max_episode_steps as f64 * c.decimation as f64 * c.dt as f64;
        TrajectorySpec::Figure8 {
            center: c.target.map(|x| x as f64),
            a: 1.0,
            b: 0.5,
            period: 5.0,
            laps: ((episode / 5.0).ceil() as u32).clamp(1, crate::trajectory::MAX_LAPS),
        }
    })
}

#[cfg(not(feature = "gpu"))]
impl<V: EnvVehicle> Env<V> {
    /// Without the GPU backend every env evaluates on the host.
    fn device_step(&mut self, _steps: u32, _obs: &mut [f32], _all_held: bool) -> Result<bool> {
        Ok(false)
    }

    /// False: without the GPU backend every env evaluates on the host.
    pub fn evaluates_on_device(&self) -> bool {
        false
    }

    /// The physics batch (its host state is always current on the CPU backend).
    pub fn synced_sim(&mut self) -> Result<&Sim<V>> {
        Ok(&self.sim)
    }
}
