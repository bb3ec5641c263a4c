//! [`Sim`]: the library's front door. Build a batch with [`SimBuilder`], advance it with
//! [`Sim::step`], read state, status and metrics.

use crate::batch::{ControllerKind, InitialState, Metrics, PerDrone, QuadState, SimConfig, Status};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Reference, Setpoint};
use crate::cpu::CpuBackend;
use crate::error::{Error, Result};
use crate::model::presets::Preset;
use crate::model::{speed_from_thrust, Disturbance, DroneModel, QuadParams};
use crate::sweep::GainSetStats;
use crate::trajectory::{TrajHeader, TrajSegment, Trajectory};

/// Everything a backend advances: per-drone constants (1 or N values each), SoA state,
/// metrics and status, and the step counter.
#[derive(Clone, Debug)]
pub struct Batch {
    pub(crate) drones: usize,
    pub(crate) models: Vec<DroneModel>,
    pub(crate) gains: Vec<Gains>,
    pub(crate) lqr: Vec<LqrGain>,
    pub(crate) refs: Vec<Reference>,
    /// One header per trajectory (empty: the drones fly their setpoints).
    pub(crate) traj_headers: Vec<TrajHeader>,
    /// The segments of every trajectory, back to back.
    pub(crate) traj_segments: Vec<TrajSegment>,
    pub(crate) config: SimConfig,
    pub(crate) state: QuadState,
    pub(crate) metrics: Metrics,
    pub(crate) status: Vec<u32>,
    pub(crate) step: u64,
    /// Id of drone 0 in the random streams (drone `i` draws with id `id_offset + i`).
    pub(crate) id_offset: u32,
    /// Incremented whenever the host changes per-drone constants or state, so that a
    /// device-resident copy knows to upload again.
    pub(crate) host_version: u64,
}

impl Batch {
    /// Number of drones.
    pub fn drones(&self) -> usize {
        self.drones
    }
    /// Per-drone step constants (1 or N), `DroneModel` layout.
    pub fn models(&self) -> &[DroneModel] {
        &self.models
    }
    /// Per-drone gains (1 or N).
    pub fn gains(&self) -> &[Gains] {
        &self.gains
    }
    /// Per-drone LQR gains (1 or N; empty unless the controller is LQR).
    pub fn lqr_gains(&self) -> &[LqrGain] {
        &self.lqr
    }
    /// Per-drone references (1 or N).
    pub fn references(&self) -> &[Reference] {
        &self.refs
    }
    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.config
    }
    /// Physics steps taken so far.
    pub fn steps_taken(&self) -> u64 {
        self.step
    }
    /// Host memory of the batch (bytes): state, metrics and status, plus the per-drone
    /// constants actually stored (1 or N of each).
    pub fn memory_bytes(&self) -> usize {
        self.drones * crate::batch::STATE_BYTES_PER_DRONE
            + std::mem::size_of_val(self.models.as_slice())
            + std::mem::size_of_val(self.gains.as_slice())
            + std::mem::size_of_val(self.lqr.as_slice())
            + std::mem::size_of_val(self.refs.as_slice())
    }
}

/// Which compute backend runs the batch.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BackendKind {
    /// The rayon CPU backend (the reference).
    #[default]
    Cpu,
    /// The WGSL compute backend (wgpu); an error if no adapter exists.
    Gpu,
    /// The GPU when an adapter exists, else the CPU ([`Sim::backend_note`] says why).
    Auto,
}

impl BackendKind {
    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            BackendKind::Cpu => "cpu",
            BackendKind::Gpu => "gpu",
            BackendKind::Auto => "auto",
        }
    }

    /// Parses [`BackendKind::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        [BackendKind::Cpu, BackendKind::Gpu, BackendKind::Auto].into_iter().find(|b| b.name() == s)
    }
}

/// The engine that advances a batch.
#[derive(Debug)]
enum Engine {
    Cpu(CpuBackend),
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::gpu::GpuBackend>),
}

/// Collects and validates what a batch of drones needs.
#[derive(Clone, Debug)]
pub struct SimBuilder {
    drones: usize,
    params: PerDrone<QuadParams>,
    gains: PerDrone<Gains>,
    lqr: Option<PerDrone<LqrGain>>,
    setpoints: PerDrone<Setpoint>,
    trajectories: Option<PerDrone<Trajectory>>,
    initial: PerDrone<InitialState>,
    disturbances: PerDrone<Disturbance>,
    config: SimConfig,
    cpu: CpuBackend,
    backend: BackendKind,
    id_offset: u32,
    #[cfg(feature = "gpu")]
    gpu_context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl SimBuilder {
    /// `drones` Crazyflies with default gains, hovering at (0, 0, 1) with that setpoint.
    pub fn new(drones: usize) -> Self {
        SimBuilder {
            drones,
            params: Preset::Crazyflie.params().into(),
            gains: Preset::Crazyflie.gains().into(),
            lqr: None,
            setpoints: Setpoint::at([0.0, 0.0, 1.0], 0.0).into(),
            trajectories: None,
            initial: InitialState::at([0.0, 0.0, 1.0]).into(),
            disturbances: Disturbance::default().into(),
            config: SimConfig::default(),
            cpu: CpuBackend::default(),
            backend: BackendKind::Cpu,
            id_offset: 0,
            #[cfg(feature = "gpu")]
            gpu_context: None,
        }
    }

    /// Which backend runs the batch (default: CPU).
    pub fn backend(mut self, backend: BackendKind) -> Self {
        self.backend = backend;
        self
    }

    /// Runs the GPU backend on a context (device and queue) the caller already has,
    /// e.g. shared with a renderer or a learning framework.
    #[cfg(feature = "gpu")]
    pub fn gpu_context(mut self, context: std::sync::Arc<crate::gpu::GpuContext>) -> Self {
        self.gpu_context = Some(context);
        self
    }

    /// Uses a preset's parameters and default gains for every drone.
    pub fn preset(mut self, preset: Preset) -> Self {
        self.params = preset.params().into();
        self.gains = preset.gains().into();
        self
    }

    /// Physical parameters (shared or per drone).
    pub fn params(mut self, params: impl Into<PerDrone<QuadParams>>) -> Self {
        self.params = params.into();
        self
    }

    /// Controller gains (shared or per drone).
    pub fn gains(mut self, gains: impl Into<PerDrone<Gains>>) -> Self {
        self.gains = gains.into();
        self
    }

    /// LQR gains (shared or per drone), used with
    /// [`ControllerKind::Lqr`]. Without them, each parameter set
    /// gets [`LqrGain::default_for`].
    pub fn lqr_gains(mut self, gains: impl Into<PerDrone<LqrGain>>) -> Self {
        self.lqr = Some(gains.into());
        self
    }

    /// Setpoints (shared or per drone).
    pub fn setpoints(mut self, setpoints: impl Into<PerDrone<Setpoint>>) -> Self {
        self.setpoints = setpoints.into();
        self
    }

    /// Trajectories to fly (shared or per drone), sampled inside the step at the
    /// simulation time (trajectory time 0 = step 0) and held at their end. They replace
    /// the setpoints' position; a trajectory without yaw keeps the setpoint's yaw.
    pub fn trajectories(mut self, trajectories: impl Into<PerDrone<Trajectory>>) -> Self {
        self.trajectories = Some(trajectories.into());
        self
    }

    /// Initial states (shared or per drone). Rotors start at hover speed.
    pub fn initial(mut self, initial: impl Into<PerDrone<InitialState>>) -> Self {
        self.initial = initial.into();
        self
    }

    /// Constant external disturbances (shared or per drone).
    pub fn disturbances(mut self, disturbances: impl Into<PerDrone<Disturbance>>) -> Self {
        self.disturbances = disturbances.into();
        self
    }

    /// Time step, integrator, control rate and status thresholds.
    pub fn config(mut self, config: SimConfig) -> Self {
        self.config = config;
        self
    }

    /// Id of this batch's drone 0 in the random streams of
    /// [`SimConfig::disturbance`](crate::SimConfig): drone `i` draws its noise as drone
    /// `offset + i`. A large job split into several batches (or shards) gives each part
    /// its global offset and gets the same noise as one batch would (default 0).
    pub fn drone_id_offset(mut self, offset: u32) -> Self {
        self.id_offset = offset;
        self
    }

    /// The CPU backend to use (e.g. with a forced instruction set).
    pub fn cpu_backend(mut self, cpu: CpuBackend) -> Self {
        self.cpu = cpu;
        self
    }

    /// Validates everything and lays out the batch.
    pub fn build(self) -> Result<Sim> {
        let n = self.drones;
        if n == 0 {
            return Err(Error::invalid("drones", 0, "at least 1 drone"));
        }
        self.config.validate()?;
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
                DroneModel::new(
                    &p.unwrap_or_else(|| Preset::Crazyflie.params()),
                    &d.unwrap_or_default(),
                    self.config.dt,
                    &field,
                )
            })
            .collect::<Result<Vec<_>>>()?;
        let gains = self.gains.try_map("gains", |g, f| g.validate(f).map(|_| *g))?.into_values();
        let lqr = match (&self.lqr, self.config.controller) {
            (Some(l), _) => {
                l.check_len("lqr_gains", n)?;
                l.try_map("lqr_gains", |g, f| g.validate(f).map(|_| *g))?.into_values()
            }
            (None, ControllerKind::Lqr) => self.params.try_map("params", |p, _| LqrGain::default_for(p))?.into_values(),
            (None, _) => Vec::new(),
        };
        let (traj_headers, traj_segments) = match &self.trajectories {
            None => (Vec::new(), Vec::new()),
            Some(t) => {
                t.check_len("trajectories", n)?;
                trajectory_tables(t.values())
            }
        };
        let refs = self.setpoints.try_map("setpoints", |s, f| s.validate(f).map(|_| s.reference()))?.into_values();
        for (k, s) in self.initial.values().iter().enumerate() {
            s.validate(&indexed("initial", k, self.initial.len()))?;
        }

        let mut state = QuadState::zeros(n);
        for i in 0..n {
            let init = self.initial.get(i).copied().unwrap_or_default();
            let m = &models[i % models.len()];
            let qn = init.attitude.iter().map(|x| x * x).sum::<f32>().sqrt();
            let hover = speed_from_thrust(
                m.inv_k_f,
                (m.mass * crate::model::GRAVITY as f32 / 4.0).clamp(m.thrust_min, m.thrust_max),
            );
            let s = QuadState {
                pos: init.position,
                vel: init.velocity,
                quat: init.attitude.map(|x| x / qn),
                omega: init.omega,
                rotor_speed: [hover; 4],
                rotor_cmd: [hover; 4],
                pos_int: [0.0; 3],
                gust: gust_start(&self.config, self.id_offset.wrapping_add(i as u32)),
            };
            state.set_drone(i, &s);
        }

        let batch = Batch {
            drones: n,
            models,
            gains,
            lqr,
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
        Ok(Sim { batch, engine, note })
    }

    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn make_engine(&self, batch: &Batch) -> Result<(Engine, String)> {
        let cpu_note =
            || format!("cpu backend ({} lanes, {} threads)", self.cpu.simd().name(), rayon::current_num_threads());
        match self.backend {
            BackendKind::Cpu => Ok((Engine::Cpu(self.cpu), cpu_note())),
            #[cfg(feature = "gpu")]
            BackendKind::Gpu | BackendKind::Auto => {
                let context = match &self.gpu_context {
                    Some(c) => Ok(c.clone()),
                    None => crate::gpu::GpuContext::new().map(std::sync::Arc::new),
                };
                match context.and_then(|c| crate::gpu::GpuBackend::new(c, batch)) {
                    Ok(gpu) => {
                        let note = format!("gpu backend on {}", gpu.adapter_name());
                        Ok((Engine::Gpu(Box::new(gpu)), note))
                    }
                    Err(e) if self.backend == BackendKind::Auto => {
                        Ok((Engine::Cpu(self.cpu), format!("{} (auto: no usable GPU: {e})", cpu_note())))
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
                Ok((Engine::Cpu(self.cpu), format!("{} (auto: built without the `gpu` feature)", cpu_note())))
            }
        }
    }
}

/// The device tables of a set of trajectories: one header each, segments back to back
/// (both vehicles' batches; the planar drone records `has_yaw` but does not use it).
pub(crate) fn trajectory_tables(trajectories: &[Trajectory]) -> (Vec<TrajHeader>, Vec<TrajSegment>) {
    let mut headers = Vec::with_capacity(trajectories.len());
    let mut segments = Vec::new();
    for t in trajectories {
        headers.push(TrajHeader {
            first: segments.len() as u32,
            count: t.segments().len() as u32,
            has_yaw: t.has_yaw() as u32,
            pad: 0,
        });
        segments.extend_from_slice(t.segments());
    }
    (headers, segments)
}

/// The gust force drone `id` starts with: a draw from the process's stationary
/// distribution (σ per axis), so a run starts in steady gusts rather than calm.
/// Used by the planar builder too (its x and y).
pub(crate) fn gust_start(config: &SimConfig, id: u32) -> [f32; 3] {
    let d = &config.disturbance;
    if !d.has_gust() {
        return [0.0; 3];
    }
    let key = crate::rng::drone_key(d.seed, id);
    std::array::from_fn(|a| {
        d.gust_std[a] * crate::rng::normal_fast_keyed(key, 0, crate::step::streams::GUST_INIT + a as u32)
    })
}

fn indexed(field: &str, k: usize, len: usize) -> String {
    if len == 1 {
        field.to_string()
    } else {
        format!("{field}[{k}]")
    }
}

/// A batch of drones and the backend that advances it.
#[derive(Debug)]
pub struct Sim {
    batch: Batch,
    engine: Engine,
    note: String,
}

impl Sim {
    /// Starts building a batch of `drones` drones.
    pub fn builder(drones: usize) -> SimBuilder {
        SimBuilder::new(drones)
    }

    /// Advances every running drone by `steps` physics steps. Host state, metrics and
    /// status are current when it returns.
    pub fn step(&mut self, steps: u32) -> Result<()> {
        match &mut self.engine {
            Engine::Cpu(cpu) => {
                cpu.advance(&mut self.batch, steps);
                Ok(())
            }
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.advance(&mut self.batch, steps, true),
        }
    }

    /// Like [`Sim::step`], but on the GPU backend leaves the results on the device (no
    /// readback); host state, metrics and status are stale until [`Sim::sync`]. On the
    /// CPU backend this is the same as `step`.
    pub fn step_on_device(&mut self, steps: u32) -> Result<()> {
        match &mut self.engine {
            Engine::Cpu(cpu) => {
                cpu.advance(&mut self.batch, steps);
                Ok(())
            }
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.advance(&mut self.batch, steps, false),
        }
    }

    /// Brings host state, metrics and status up to date after [`Sim::step_on_device`].
    pub fn sync(&mut self) -> Result<()> {
        match &mut self.engine {
            Engine::Cpu(_) => Ok(()),
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.read_back(&mut self.batch),
        }
    }

    /// Reduces the batch per gain set of `reps` consecutive drones on the device: the
    /// sweep's statistics ([`GainSetStats`]: crashed and diverged counts, and mean, p50,
    /// p90 and max of every [`Metric`](crate::sweep::Metric) over the drones that did not
    /// fail; final errors measured from [`Sim::target_position`]`(0)`), reading back only
    /// the per-set results, not the per-drone state. Computed in `f32`: it agrees with
    /// [`Sim::reduce_gain_sets_on_host`] within `f32` rounding.
    ///
    /// `Ok(None)` on the CPU backend, or when the device cannot: `reps` is 0, above
    /// [`REDUCE_MAX_REPS`](crate::gpu::layout::REDUCE_MAX_REPS) (256) or does not divide
    /// the batch, or a gain set would straddle two sub-batches. The host copy of the
    /// batch is not synced.
    pub fn reduce_gain_sets_on_device(&mut self, reps: usize) -> Result<Option<Vec<GainSetStats>>> {
        #[cfg(feature = "gpu")]
        let target = self.target_position(0);
        match &mut self.engine {
            Engine::Cpu(_) => {
                let _ = reps;
                Ok(None)
            }
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.reduce_sets(&mut self.batch, reps, target),
        }
    }

    /// The statistics of [`Sim::reduce_gain_sets_on_device`], computed on the host in
    /// `f64` after a [`Sim::sync`] (in parallel over gain sets). `Σ T_i²` at hover is
    /// `(m g)²/4` with each drone's mass.
    pub fn reduce_gain_sets_on_host(&mut self, reps: usize) -> Result<Vec<GainSetStats>> {
        self.sync()?;
        let target = self.target_position(0);
        let b = &self.batch;
        let pos = &b.state.pos;
        let final_error = |i: usize| (0..3).map(|k| (pos[k][i] as f64 - target[k] as f64).powi(2)).sum::<f64>().sqrt();
        // Four rotors at m g / 4: Σ T_i² = (m g)² / 4.
        let hover = |i: usize| (b.models[i % b.models.len()].mass as f64 * crate::model::GRAVITY).powi(2) / 4.0;
        Ok(crate::sweep::reduce_host(&b.metrics, &b.status, reps, final_error, hover))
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

    /// The state of every drone (structure of arrays).
    pub fn state(&self) -> &QuadState {
        &self.batch.state
    }

    /// The metrics of every drone.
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

    /// Where drone `i` should be now (m): its trajectory's position at the current time,
    /// or its setpoint's position.
    pub fn target_position(&self, i: usize) -> [f32; 3] {
        let b = &self.batch;
        if b.traj_headers.is_empty() {
            return b.refs[i % b.refs.len()].pos;
        }
        let h = &b.traj_headers[i % b.traj_headers.len()];
        let segs = &b.traj_segments[h.first as usize..(h.first + h.count) as usize];
        let t = self.time() as f32;
        let seg = &segs[crate::trajectory::find_segment(segs, t)];
        crate::trajectory::sample_position(&seg.coeffs, crate::trajectory::seg_tau(seg, t))
    }

    /// Replaces the setpoints (shared or per drone).
    pub fn set_setpoints(&mut self, setpoints: impl Into<PerDrone<Setpoint>>) -> Result<()> {
        let sp = setpoints.into();
        sp.check_len("setpoints", self.batch.drones)?;
        self.batch.refs = sp.try_map("setpoints", |s, f| s.validate(f).map(|_| s.reference()))?.into_values();
        self.batch.host_version += 1;
        Ok(())
    }

    /// Sets every rotor's commanded thrust (N), e.g. a policy's actions, as
    /// `thrusts[4 * drone + rotor]`; values are clamped to the rotor's thrust limits and
    /// held until changed. With [`ControllerKind::Cascaded`](crate::batch::ControllerKind)
    /// the next control step overwrites them.
    pub fn set_rotor_thrusts(&mut self, thrusts: &[f32]) -> Result<()> {
        let n = self.batch.drones;
        if thrusts.len() != 4 * n {
            return Err(Error::Length { field: "rotor thrusts".into(), got: thrusts.len(), expected: 4 * n });
        }
        if let Some(k) = thrusts.iter().position(|t| !t.is_finite()) {
            return Err(Error::invalid(format!("rotor thrusts[{k}]"), thrusts[k], "a finite thrust (N)"));
        }
        self.sync()?;
        for i in 0..n {
            let m = &self.batch.models[i % self.batch.models.len()];
            for r in 0..4 {
                let t = thrusts[4 * i + r].clamp(m.thrust_min, m.thrust_max);
                self.batch.state.rotor_cmd[r][i] = speed_from_thrust(m.inv_k_f, t);
            }
        }
        self.batch.host_version += 1;
        Ok(())
    }

    /// Which backend runs this batch ([`BackendKind::Cpu`] or [`BackendKind::Gpu`]).
    pub fn backend(&self) -> BackendKind {
        match &self.engine {
            Engine::Cpu(_) => BackendKind::Cpu,
            #[cfg(feature = "gpu")]
            Engine::Gpu(_) => BackendKind::Gpu,
        }
    }

    /// Which backend was picked and why (e.g. the reason `auto` fell back to the CPU).
    pub fn backend_note(&self) -> &str {
        &self.note
    }

    /// The instruction set of the CPU backend, if that is the backend in use.
    pub fn cpu_simd(&self) -> Option<crate::cpu::SimdLevel> {
        match &self.engine {
            Engine::Cpu(cpu) => Some(cpu.simd()),
            #[cfg(feature = "gpu")]
            Engine::Gpu(_) => None,
        }
    }

    /// The batch itself (per-drone constants, state, metrics, status).
    pub fn batch(&self) -> &Batch {
        &self.batch
    }
}
