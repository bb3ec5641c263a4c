//! [`PlanarSim`]: a batch of planar drones on the CPU or the GPU backend, built and
//! validated by [`PlanarSimBuilder`] the way [`SimBuilder`](crate::SimBuilder) builds a
//! quadrotor batch.
//!
//! It reuses the quadrotor machinery: [`PerDrone`] for shared or per-drone values,
//! [`SimConfig`] for the settings, [`Metrics`] and [`Status`]
//! for the results, [`Trajectory`] for what the drones fly, [`BackendKind`] for the
//! choice of backend, the CPU backend's instruction-set dispatch ([`CpuBackend`],
//! [`SimdLevel`](crate::cpu::SimdLevel)) and the GPU backend's slabs, uploads and
//! readbacks (`src/gpu/`, on the planar WGSL program).
//!
//! [`PlanarSim`]'s docs say how the [`SimConfig`] fields and trajectories read for the
//! planar drone.

use super::cpu;
use super::{PlanarDisturbance, PlanarGains, PlanarModel, PlanarParams, PlanarPreset, PlanarReference, PlanarState};
use crate::batch::{ControllerKind, Metrics, PerDrone, SimConfig, Status};
use crate::cpu::CpuBackend;
use crate::error::{check_finite, Error, Result};
use crate::math::Real;
use crate::sim::BackendKind;
use crate::sweep::GainSetStats;
use crate::trajectory::{find_segment, sample_position, seg_tau, TrajHeader, TrajSample, TrajSegment, Trajectory};
use serde::{Deserialize, Serialize};

/// Initial state of one planar drone. Both rotors start commanded to, and producing, the
/// hover thrust `m g / 2` (clamped to the rotor's limits).
#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlanarInitialState {
    /// Position `[x, y]`, world frame, y up (m).
    pub position: [f32; 2],
    /// Velocity `[vx, vy]` (m/s).
    pub velocity: [f32; 2],
    /// Attitude θ (rad), wrapped into `(−π, π]` when the batch is built.
    pub theta: f32,
    /// Angular velocity θ̇ (rad/s).
    pub omega: f32,
}

impl PlanarInitialState {
    /// At rest, level, at `position`.
    pub fn at(position: [f32; 2]) -> Self {
        PlanarInitialState { position, ..Default::default() }
    }

    /// Checks that every component is finite; `field` prefixes the names.
    pub fn validate(&self, field: &str) -> Result<()> {
        for k in 0..2 {
            check_finite(format!("{field}.position[{k}]"), self.position[k])?;
            check_finite(format!("{field}.velocity[{k}]"), self.velocity[k])?;
        }
        check_finite(format!("{field}.theta"), self.theta)?;
        check_finite(format!("{field}.omega"), self.omega)
    }
}

/// The planar reference of a trajectory sample: its x and y axes as `(px, py)`, position
/// through snap (z and yaw are dropped). What the batch tracks on a trajectory.
#[inline(always)]
pub fn planar_trajectory_reference<R: Real>(s: &TrajSample<R>) -> PlanarReference<R> {
    let xy = |v: [R; 3]| [v[0], v[1]];
    PlanarReference { pos: xy(s.pos), vel: xy(s.vel), acc: xy(s.acc), jerk: xy(s.jerk), snap: xy(s.snap) }
}

/// Everything a backend (CPU or GPU) advances for a planar batch: per-drone constants (1 or N
/// values each), SoA state, metrics, status and the step counter.
#[derive(Clone, Debug)]
pub(crate) struct PlanarBatch {
    pub(crate) drones: usize,
    pub(crate) models: Vec<PlanarModel>,
    pub(crate) gains: Vec<PlanarGains>,
    pub(crate) refs: Vec<PlanarReference>,
    /// One header per trajectory (empty: the drones fly their setpoints).
    pub(crate) traj_headers: Vec<TrajHeader>,
    /// The segments of every trajectory, back to back.
    pub(crate) traj_segments: Vec<TrajSegment>,
    pub(crate) config: SimConfig,
    pub(crate) state: PlanarState,
    pub(crate) metrics: Metrics,
    pub(crate) status: Vec<u32>,
    pub(crate) step: u64,
    /// Id of drone 0 in the random streams (drone `i` draws with id `id_offset + i`;
    /// [`PlanarSimBuilder::drone_id_offset`]).
    pub(crate) id_offset: u32,
    /// Incremented whenever the host changes per-drone constants or state, so that a
    /// device-resident copy knows to upload again.
    pub(crate) host_version: u64,
}

/// The engine that advances a planar batch.
#[derive(Debug)]
enum PlanarEngine {
    Cpu(CpuBackend),
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::gpu::SlabEngine>),
}

/// Collects and validates what a batch of planar drones needs.
#[derive(Clone, Debug)]
pub struct PlanarSimBuilder {
    drones: usize,
    params: PerDrone<PlanarParams>,
    gains: PerDrone<PlanarGains>,
    setpoints: PerDrone<PlanarReference>,
    trajectories: Option<PerDrone<Trajectory>>,
    initial: PerDrone<PlanarInitialState>,
    disturbances: PerDrone<PlanarDisturbance>,
    config: SimConfig,
    id_offset: u32,
    cpu: CpuBackend,
    backend: BackendKind,
    #[cfg(feature = "gpu")]
    gpu_context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl PlanarSimBuilder {
    /// `drones` planar Crazyflies ([`PlanarPreset::Crazyflie`], its default gains),
    /// hovering at `(0, 1)` with that setpoint, default [`SimConfig`].
    pub fn new(drones: usize) -> Self {
        PlanarSimBuilder {
            drones,
            params: PlanarPreset::Crazyflie.params().into(),
            gains: PlanarPreset::Crazyflie.gains().into(),
            setpoints: PlanarReference::at([0.0, 1.0]).into(),
            trajectories: None,
            initial: PlanarInitialState::at([0.0, 1.0]).into(),
            disturbances: PlanarDisturbance::default().into(),
            config: SimConfig::default(),
            id_offset: 0,
            cpu: CpuBackend::default(),
            backend: BackendKind::Cpu,
            #[cfg(feature = "gpu")]
            gpu_context: None,
        }
    }

    /// Which backend runs the batch (default: CPU), as for the quadrotor
    /// ([`SimBuilder::backend`](crate::SimBuilder::backend)): [`BackendKind::Gpu`] fails
    /// to build without a usable adapter, [`BackendKind::Auto`] falls back to the CPU and
    /// [`PlanarSim::backend_note`] says why.
    pub fn backend(mut self, backend: BackendKind) -> Self {
        self.backend = backend;
        self
    }

    /// Runs the GPU backend on a context (device and queue) the caller already has, e.g.
    /// shared with quadrotor batches (one context compiles each program once).
    #[cfg(feature = "gpu")]
    pub fn gpu_context(mut self, context: std::sync::Arc<crate::gpu::GpuContext>) -> Self {
        self.gpu_context = Some(context);
        self
    }

    /// Uses a preset's parameters and default gains for every drone.
    pub fn preset(mut self, preset: PlanarPreset) -> Self {
        self.params = preset.params().into();
        self.gains = preset.gains().into();
        self
    }

    /// Physical parameters (shared or per drone).
    pub fn params(mut self, params: impl Into<PerDrone<PlanarParams>>) -> Self {
        self.params = params.into();
        self
    }

    /// Controller gains (shared or per drone).
    pub fn gains(mut self, gains: impl Into<PerDrone<PlanarGains>>) -> Self {
        self.gains = gains.into();
        self
    }

    /// Setpoints (shared or per drone): a reference held constant, position and
    /// optionally velocity … snap feed-forward (a plain setpoint is
    /// [`PlanarReference::at`]).
    pub fn setpoints(mut self, setpoints: impl Into<PerDrone<PlanarReference>>) -> Self {
        self.setpoints = setpoints.into();
        self
    }

    /// Trajectories to fly (shared or per drone): their x and y axes are the planar
    /// drone's `(px, py)` (see [`PlanarSim`]). They replace the setpoints.
    pub fn trajectories(mut self, trajectories: impl Into<PerDrone<Trajectory>>) -> Self {
        self.trajectories = Some(trajectories.into());
        self
    }

    /// Initial states (shared or per drone). Rotors start at hover thrust.
    pub fn initial(mut self, initial: impl Into<PerDrone<PlanarInitialState>>) -> Self {
        self.initial = initial.into();
        self
    }

    /// Constant external force and torque (shared or per drone).
    pub fn disturbances(mut self, disturbances: impl Into<PerDrone<PlanarDisturbance>>) -> Self {
        self.disturbances = disturbances.into();
        self
    }

    /// Time step, integrator, controller, control rate, status thresholds and random
    /// disturbances (see [`PlanarSim`]: LQR is rejected).
    pub fn config(mut self, config: SimConfig) -> Self {
        self.config = config;
        self
    }

    /// Id of this batch's drone 0 in the random streams of
    /// [`SimConfig::disturbance`](crate::SimConfig): drone `i` draws its noise as drone
    /// `offset + i`, as [`SimBuilder::drone_id_offset`](crate::SimBuilder::drone_id_offset)
    /// does for the quadrotor. A large job split into several batches (or shards) gives
    /// each part its global offset and gets the same noise as one batch would (default 0).
    pub fn drone_id_offset(mut self, offset: u32) -> Self {
        self.id_offset = offset;
        self
    }

    /// The CPU backend to use (e.g. with a forced instruction set).
    pub fn cpu_backend(mut self, cpu: CpuBackend) -> Self {
        self.cpu = cpu;
        self
    }

    /// Validates everything (errors name the field) and lays out the batch.
    pub fn build(self) -> Result<PlanarSim> {
        let n = self.drones;
        if n == 0 {
            return Err(Error::invalid("drones", 0, "at least 1 drone"));
        }
        self.config.validate()?;
        if self.config.controller == ControllerKind::Lqr {
            return Err(Error::invalid(
                "config.controller",
                "lqr",
                "cascaded or direct (the planar batch has no LQR controller yet)",
            ));
        }
        self.params.check_len("params", n)?;
        self.gains.check_len("gains", n)?;
        self.setpoints.check_len("setpoints", n)?;
        self.initial.check_len("initial", n)?;
        self.disturbances.check_len("disturbances", n)?;

        for (k, d) in self.disturbances.values().iter().enumerate() {
            d.validate(&indexed("disturbances", k, self.disturbances.len()))?;
        }
        // One model per distinct (params, disturbance) index: 1 if both are shared.
        let model_len = self.params.len().max(self.disturbances.len());
        let models = (0..model_len)
            .map(|i| {
                let field = indexed("params", i, self.params.len());
                let (p, d) = (self.params.get(i).copied(), self.disturbances.get(i).copied());
                PlanarModel::new(
                    &p.unwrap_or_else(|| PlanarPreset::Crazyflie.params()),
                    &d.unwrap_or_default(),
                    self.config.dt,
                    &field,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let gains = self.gains.try_map("gains", |g, f| g.validate(f).map(|_| *g))?.into_values();
        let (traj_headers, traj_segments) = match &self.trajectories {
            None => (Vec::new(), Vec::new()),
            Some(t) => {
                t.check_len("trajectories", n)?;
                crate::sim::trajectory_tables(t.values())
            }
        };
        let refs = self.setpoints.try_map("setpoints", |s, f| s.validate(f).map(|_| *s))?.into_values();
        for (k, s) in self.initial.values().iter().enumerate() {
            s.validate(&indexed("initial", k, self.initial.len()))?;
        }

        let mut state = PlanarState::zeros(n);
        for i in 0..n {
            let init = self.initial.get(i).copied().unwrap_or_default();
            let p = self.params.get(i).copied().unwrap_or_else(|| PlanarPreset::Crazyflie.params());
            let mut s = PlanarState::at_rest(init.position, init.theta, &p);
            let hover = s.thrust[0].clamp(p.thrust_min, p.thrust_max);
            s.thrust = [hover; 2];
            s.thrust_cmd = [hover; 2];
            s.vel = init.velocity;
            s.omega = [init.omega];
            // The quadrotor's stationary start (same key and stream), x and y.
            let [gx, gy, _] = crate::sim::gust_start(&self.config, self.id_offset.wrapping_add(i as u32));
            s.gust = [gx, gy];
            state.set_drone(i, &s);
        }

        let batch = PlanarBatch {
            drones: n,
            models,
            gains,
            refs,
            traj_headers,
            traj_segments,
            config: self.config,
            state,
            metrics: Metrics::zeros(n),
            status: vec![Status::Running as u32; n],
            step: 0,
            id_offset: self.id_offset,
            host_version: 0,
        };
        let (engine, note) = self.make_engine(&batch)?;
        Ok(PlanarSim { batch, cpu: self.cpu, engine, note })
    }

    /// The engine [`PlanarSimBuilder::backend`] asks for, and the note that says which
    /// one runs (the quadrotor `SimBuilder`'s choice, on the planar program).
    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn make_engine(&self, batch: &PlanarBatch) -> Result<(PlanarEngine, String)> {
        let cpu_note = || {
            format!(
                "cpu backend ({} lanes, {} threads), planar drone",
                self.cpu.simd().name(),
                rayon::current_num_threads()
            )
        };
        match self.backend {
            BackendKind::Cpu => Ok((PlanarEngine::Cpu(self.cpu), cpu_note())),
            #[cfg(feature = "gpu")]
            BackendKind::Gpu | BackendKind::Auto => {
                let context = match &self.gpu_context {
                    Some(c) => Ok(c.clone()),
                    None => crate::gpu::GpuContext::new().map(std::sync::Arc::new),
                };
                match context.and_then(|c| crate::gpu::SlabEngine::new(c, batch)) {
                    Ok(gpu) => {
                        let note = format!("gpu backend on {}, planar drone", gpu.adapter_name());
                        Ok((PlanarEngine::Gpu(Box::new(gpu)), note))
                    }
                    Err(e) if self.backend == BackendKind::Auto => {
                        Ok((PlanarEngine::Cpu(self.cpu), format!("{} (auto: no usable GPU: {e})", cpu_note())))
                    }
                    Err(e) => Err(e),
                }
            }
            #[cfg(not(feature = "gpu"))]
            BackendKind::Gpu => Err(Error::Backend {
                backend: "gpu".into(),
                message: "quadbatch was built without the `gpu` feature".into(),
            }),
            #[cfg(not(feature = "gpu"))]
            BackendKind::Auto => {
                Ok((PlanarEngine::Cpu(self.cpu), format!("{} (auto: built without the `gpu` feature)", cpu_note())))
            }
        }
    }
}

fn indexed(field: &str, k: usize, len: usize) -> String {
    if len == 1 {
        field.to_string()
    } else {
        format!("{field}[{k}]")
    }
}

/// A batch of planar drones and the backend (CPU or GPU) that advances it.
///
/// Both backends run the same step (`planar_step` and its WGSL twin in
/// `shaders/planar_step.wgsl`) in the same order; the CPU is the reference and the GPU
/// agrees within the named tolerances of `tests/gpu/planar.rs`.
///
/// # How the [`SimConfig`] fields read for the planar drone
///
/// - `dt`, `integrator`, `ctrl_decimation`, `settle_band`, `max_position`, `feedforward`:
///   as for the quadrotor (`feedforward = acceleration` keeps `a_r` and drops jerk and
///   snap, `off` drops all three).
/// - `controller`: [`ControllerKind::Cascaded`] (the flatness-based controller of
///   [`planar_control`](super::planar_control)) or [`ControllerKind::Direct`] (rotor
///   thrusts set with [`PlanarSim::set_rotor_thrusts`]). [`ControllerKind::Lqr`] is
///   rejected (`config.controller`): the planar batch has no LQR controller yet.
/// - `ground_z`: the ground height along world **y**, the planar drone's vertical axis.
/// - `max_rate`: the bound on `|ω|`.
/// - `disturbance`: random gusts and impulses, as for the quadrotor restricted to the
///   plane, with the same generator, key (`drone_key(seed, id_offset + i)`,
///   [`PlanarSimBuilder::drone_id_offset`]) and streams ([`crate::step::streams`]), so a
///   planar drone draws the very numbers a quadrotor with the same id draws on those
///   streams. The gust is a world-frame force in x and y, an Ornstein–Uhlenbeck process
///   kept in the state ([`PlanarState::gust`]) and started from its stationary
///   distribution: **`gust_std[0]` is its σ along x and `gust_std[1]` along y;
///   `gust_std[2]` is not used** (the plane has no z). An impulse adds a world force
///   (`impulse_force_std`, x and y components of the force streams) and a torque about
///   the plane normal (`impulse_torque_std`, the first torque-stream component), each
///   held over one step. Constant forces and torques are set per drone with
///   [`PlanarSimBuilder::disturbances`]; the random ones add to them.
///
/// # Trajectories
///
/// A [`Trajectory`] is three-dimensional; the planar drone flies its **x and y axes** as
/// `(px, py)` and ignores z and yaw. The trajectory's x–y plane is the planar drone's
/// vertical plane (world y up): a figure-8 centred at `(0, 1, 0)`, e.g.
/// `Trajectory::figure8([0.0, 1.0, 0.0], 1.0, 0.5, 5.0, 1)`, is flown 1 m above the
/// origin. As for the quadrotor, trajectory time is simulation time, the full reference
/// (position … snap) is sampled on control steps and held in between, the metrics compare
/// the position at the end of each step with the trajectory's position at that time, and
/// the trajectory is held at its end. With a trajectory the setpoints are not used.
#[derive(Debug)]
pub struct PlanarSim {
    batch: PlanarBatch,
    cpu: CpuBackend,
    engine: PlanarEngine,
    note: String,
}

impl PlanarSim {
    /// Starts building a batch of `drones` planar drones.
    pub fn builder(drones: usize) -> PlanarSimBuilder {
        PlanarSimBuilder::new(drones)
    }

    /// Advances every running drone by `steps` physics steps. Host state, metrics and
    /// status are current when it returns. On the CPU: rayon over chunks of 256 drones,
    /// 16 at a time in registers, bit-identical for any thread count and instruction
    /// set. On the GPU: one invocation per drone, results read back once.
    pub fn step(&mut self, steps: u32) -> Result<()> {
        self.advance(steps, true)
    }

    /// Like [`PlanarSim::step`], but on the GPU backend leaves the results on the device
    /// (no readback); host state, metrics and status are stale until
    /// [`PlanarSim::sync`]. On the CPU backend this is the same as `step`.
    pub fn step_on_device(&mut self, steps: u32) -> Result<()> {
        self.advance(steps, false)
    }

    /// Brings host state, metrics and status up to date after
    /// [`PlanarSim::step_on_device`].
    pub fn sync(&mut self) -> Result<()> {
        match &mut self.engine {
            PlanarEngine::Cpu(_) => Ok(()),
            #[cfg(feature = "gpu")]
            PlanarEngine::Gpu(gpu) => gpu.read_back(&mut self.batch),
        }
    }

    /// The sweep's reduction per gain set of `reps` consecutive drones on the device, as
    /// [`Sim::reduce_gain_sets_on_device`](crate::Sim::reduce_gain_sets_on_device) does
    /// for the quadrotor (final errors in x–y from [`PlanarSim::target_position`]`(0)`,
    /// `Σ T_i²` at hover `(m g)²/2`); `Ok(None)` on the CPU backend or when the device
    /// cannot.
    pub fn reduce_gain_sets_on_device(&mut self, reps: usize) -> Result<Option<Vec<GainSetStats>>> {
        #[cfg(feature = "gpu")]
        let target = self.target_position(0);
        match &mut self.engine {
            PlanarEngine::Cpu(_) => {
                let _ = reps;
                Ok(None)
            }
            #[cfg(feature = "gpu")]
            PlanarEngine::Gpu(gpu) => gpu.reduce_sets(&mut self.batch, reps, [target[0], target[1], 0.0]),
        }
    }

    /// The statistics of [`PlanarSim::reduce_gain_sets_on_device`], computed on the host
    /// in `f64` after a [`PlanarSim::sync`].
    pub fn reduce_gain_sets_on_host(&mut self, reps: usize) -> Result<Vec<GainSetStats>> {
        self.sync()?;
        let target = self.target_position(0);
        let b = &self.batch;
        let pos = &b.state.pos;
        let final_error = |i: usize| (0..2).map(|k| (pos[k][i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt();
        // Two rotors at m g / 2: Σ T_i² = (m g)² / 2.
        let hover = |i: usize| (b.models[i % b.models.len()].mass as f64 * crate::model::GRAVITY).powi(2) / 2.0;
        Ok(crate::sweep::reduce_host(&b.metrics, &b.status, reps, final_error, hover))
    }

    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn advance(&mut self, steps: u32, readback: bool) -> Result<()> {
        match &mut self.engine {
            PlanarEngine::Cpu(cpu) => {
                cpu::advance(cpu.simd(), &mut self.batch, steps);
                Ok(())
            }
            #[cfg(feature = "gpu")]
            PlanarEngine::Gpu(gpu) => gpu.advance(&mut self.batch, steps, readback),
        }
    }

    /// Which backend runs this batch ([`BackendKind::Cpu`] or [`BackendKind::Gpu`]).
    pub fn backend(&self) -> BackendKind {
        match &self.engine {
            PlanarEngine::Cpu(_) => BackendKind::Cpu,
            #[cfg(feature = "gpu")]
            PlanarEngine::Gpu(_) => BackendKind::Gpu,
        }
    }

    /// Number of sub-batches the GPU backend splits the batch into (1 unless a buffer
    /// would exceed the device's storage-binding limit); `None` on the CPU backend.
    pub fn gpu_slab_count(&self) -> Option<usize> {
        match &self.engine {
            PlanarEngine::Cpu(_) => None,
            #[cfg(feature = "gpu")]
            PlanarEngine::Gpu(gpu) => Some(gpu.slab_count()),
        }
    }

    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.batch.drones
    }

    /// Physics steps taken so far.
    pub fn steps_taken(&self) -> u64 {
        self.batch.step
    }

    /// Simulated time (s).
    pub fn time(&self) -> f64 {
        self.batch.step as f64 * self.batch.config.dt as f64
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.batch.config
    }

    /// Per-drone step constants (1 or N).
    pub fn models(&self) -> &[PlanarModel] {
        &self.batch.models
    }

    /// The state of every drone (structure of arrays).
    pub fn state(&self) -> &PlanarState {
        &self.batch.state
    }

    /// The metrics of every drone (position error is the 2-D error in the plane).
    pub fn metrics(&self) -> &Metrics {
        &self.batch.metrics
    }

    /// Raw status codes (see [`Status`]), one per drone.
    pub fn status_codes(&self) -> &[u32] {
        &self.batch.status
    }

    /// Status of drone `i`.
    pub fn status(&self, i: usize) -> Status {
        Status::from_code(self.batch.status[i])
    }

    /// Where drone `i` should be now (m, `[x, y]`): its trajectory's x–y position at the
    /// current time, or its setpoint's position.
    pub fn target_position(&self, i: usize) -> [f32; 2] {
        let b = &self.batch;
        if b.traj_headers.is_empty() {
            return b.refs[i % b.refs.len()].pos;
        }
        let h = &b.traj_headers[i % b.traj_headers.len()];
        let segs = &b.traj_segments[h.first as usize..(h.first + h.count) as usize];
        let t = self.time() as f32;
        let seg = &segs[find_segment(segs, t)];
        let p = sample_position(&seg.coeffs, seg_tau(seg, t));
        [p[0], p[1]]
    }

    /// Replaces the setpoints (shared or per drone); ignored while flying trajectories.
    pub fn set_setpoints(&mut self, setpoints: impl Into<PerDrone<PlanarReference>>) -> Result<()> {
        let sp = setpoints.into();
        sp.check_len("setpoints", self.batch.drones)?;
        self.batch.refs = sp.try_map("setpoints", |s, f| s.validate(f).map(|_| *s))?.into_values();
        self.batch.host_version += 1;
        Ok(())
    }

    /// Sets both rotors' commanded thrust (N) of every drone, e.g. a policy's actions, as
    /// `thrusts[2 * drone + rotor]` (rotor 0 at `−arm`, rotor 1 at `+arm`); values are
    /// clamped to the rotor's thrust limits and held until changed. With
    /// [`ControllerKind::Cascaded`] the next control step overwrites them.
    pub fn set_rotor_thrusts(&mut self, thrusts: &[f32]) -> Result<()> {
        let n = self.batch.drones;
        if thrusts.len() != 2 * n {
            return Err(Error::Length { field: "rotor thrusts".into(), got: thrusts.len(), expected: 2 * n });
        }
        if let Some(k) = thrusts.iter().position(|t| !t.is_finite()) {
            return Err(Error::invalid(format!("rotor thrusts[{k}]"), thrusts[k], "a finite thrust (N)"));
        }
        self.sync()?;
        for i in 0..n {
            let m = &self.batch.models[i % self.batch.models.len()];
            for r in 0..2 {
                self.batch.state.thrust_cmd[r][i] = thrusts[2 * i + r].clamp(m.thrust_min, m.thrust_max);
            }
        }
        self.batch.host_version += 1;
        Ok(())
    }

    /// The instruction set of the CPU backend (the one the batch runs on, or would
    /// run on, when the GPU backend runs it).
    pub fn cpu_simd(&self) -> crate::cpu::SimdLevel {
        self.cpu.simd()
    }

    /// Which backend runs the batch and why, in words (e.g. for a run summary; the
    /// reason `auto` fell back to the CPU). Always names the planar drone.
    pub fn backend_note(&self) -> String {
        self.note.clone()
    }
}
