//! [`SimBuilder`]: collects a batch's inputs, validates them once (errors name the
//! field), lays out the batch and picks the engine (CPU, GPU or auto).

use super::{BackendKind, Engine, Sim, Vehicle};
use crate::batch::{Batch, PerDrone, SimConfig, TrajTables, Validate};
use crate::cpu::CpuBackend;
use crate::error::{Error, Result};
use crate::trajectory::Trajectory;

/// Collects and validates what a batch of `V` drones needs.
#[derive(Clone, Debug)]
pub struct SimBuilder<V: Vehicle> {
    pub(crate) drones: usize,
    pub(crate) params: PerDrone<V::Params>,
    pub(crate) gains: PerDrone<V::Gains>,
    pub(crate) setpoints: PerDrone<V::Setpoint>,
    pub(crate) trajectories: Option<PerDrone<Trajectory>>,
    pub(crate) initial: PerDrone<V::Initial>,
    pub(crate) disturbances: PerDrone<V::Disturbance>,
    pub(crate) extra: V::Extra,
    pub(crate) config: SimConfig,
    pub(crate) cpu: CpuBackend,
    pub(crate) backend: BackendKind,
    pub(crate) id_offset: u32,
    #[cfg(feature = "gpu")]
    pub(crate) gpu_context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl<V: Vehicle> SimBuilder<V> {
    /// `drones` drones with the vehicle's default parameters and gains, at rest at its
    /// default setpoint.
    pub fn new(drones: usize) -> Self {
        SimBuilder {
            drones,
            params: V::default_params().into(),
            gains: V::default_gains().into(),
            setpoints: V::default_setpoint().into(),
            trajectories: None,
            initial: V::default_initial().into(),
            disturbances: V::Disturbance::default().into(),
            extra: V::Extra::default(),
            config: SimConfig::default(),
            cpu: CpuBackend::default(),
            backend: BackendKind::Cpu,
            id_offset: 0,
            #[cfg(feature = "gpu")]
            gpu_context: None,
        }
    }

    /// Which backend runs the batch (default: CPU). [`BackendKind::Gpu`] fails to build
    /// without a usable adapter; [`BackendKind::Auto`] falls back to the CPU and
    /// [`Sim::backend_note`] says why.
    pub fn backend(mut self, backend: BackendKind) -> Self {
        self.backend = backend;
        self
    }

    /// Runs the GPU backend on a context (device and queue) the caller already has, e.g.
    /// shared with a renderer, a learning framework or other batches (one context
    /// compiles each program once).
    #[cfg(feature = "gpu")]
    pub fn gpu_context(mut self, context: std::sync::Arc<crate::gpu::GpuContext>) -> Self {
        self.gpu_context = Some(context);
        self
    }

    /// Physical parameters (shared or per drone).
    pub fn params(mut self, params: impl Into<PerDrone<V::Params>>) -> Self {
        self.params = params.into();
        self
    }

    /// Controller gains (shared or per drone).
    pub fn gains(mut self, gains: impl Into<PerDrone<V::Gains>>) -> Self {
        self.gains = gains.into();
        self
    }

    /// Setpoints (shared or per drone).
    pub fn setpoints(mut self, setpoints: impl Into<PerDrone<V::Setpoint>>) -> Self {
        self.setpoints = setpoints.into();
        self
    }

    /// Trajectories to fly (shared or per drone), sampled inside the step at the
    /// simulation time (trajectory time 0 = step 0) and held at their end. They replace
    /// the setpoints' position (the planar drone flies their x and y axes).
    pub fn trajectories(mut self, trajectories: impl Into<PerDrone<Trajectory>>) -> Self {
        self.trajectories = Some(trajectories.into());
        self
    }

    /// Initial states (shared or per drone). Rotors start at hover.
    pub fn initial(mut self, initial: impl Into<PerDrone<V::Initial>>) -> Self {
        self.initial = initial.into();
        self
    }

    /// Constant external disturbances (shared or per drone).
    pub fn disturbances(mut self, disturbances: impl Into<PerDrone<V::Disturbance>>) -> Self {
        self.disturbances = disturbances.into();
        self
    }

    /// Time step, integrator, controller, control rate, status thresholds and random
    /// disturbances.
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
    pub fn build(self) -> Result<Sim<V>> {
        let n = self.drones;
        if n == 0 {
            return Err(Error::invalid("drones", 0, "at least 1 drone"));
        }
        self.config.validate()?;
        V::check_config(&self.config)?;
        self.params.check_len("params", n)?;
        self.gains.check_len("gains", n)?;
        self.setpoints.check_len("setpoints", n)?;
        self.initial.check_len("initial", n)?;
        self.disturbances.check_len("disturbances", n)?;
        // Before anything per drone is allocated: a batch that cannot fit is an error that
        // says what it needs and what is available, not an allocation abort.
        let lens =
            [self.params.len(), self.gains.len(), self.setpoints.len(), self.initial.len(), self.disturbances.len()];
        let footprint = V::footprint(&self, lens.iter().any(|&l| l > 1));
        crate::memory::check_host(&format!("a batch of {n} drones"), n as u64, &footprint)?;

        for (k, d) in self.disturbances.values().iter().enumerate() {
            d.validate(&indexed("disturbances", k, self.disturbances.len()))?;
        }
        // One model per distinct (params, disturbance) index: 1 if both are shared.
        let model_len = self.params.len().max(self.disturbances.len());
        let models = (0..model_len)
            .map(|i| {
                let field = indexed("params", i, self.params.len());
                let (p, d) = (self.params.get(i).copied(), self.disturbances.get(i).copied());
                V::model(&p.unwrap_or_else(V::default_params), &d.unwrap_or_default(), self.config.dt, &field)
            })
            .collect::<Result<Vec<_>>>()?;
        let gains = self.gains.try_map("gains", |g, f| g.validate(f).map(|_| *g))?.into_values();
        let constants = V::constants(&self, models, gains)?;
        let traj = match &self.trajectories {
            None => TrajTables::default(),
            Some(t) => {
                t.check_len("trajectories", n)?;
                TrajTables::of(t.values())
            }
        };
        for (k, s) in self.initial.values().iter().enumerate() {
            s.validate(&indexed("initial", k, self.initial.len()))?;
        }
        let state = V::initial_state(&self, &constants);
        let batch = Batch::new(constants, traj, self.config, state, n, self.id_offset);
        let (engine, note) = self.make_engine(&batch)?;
        Ok(Sim { batch, engine, note, lanes: Default::default() })
    }

    /// The engine [`SimBuilder::backend`] asks for, and the note that says which one
    /// runs (and why `auto` fell back to the CPU).
    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn make_engine(&self, batch: &Batch<V>) -> Result<(Engine, String)> {
        let cpu_note = || {
            format!(
                "cpu backend ({}, {} lanes, {} threads){}",
                self.cpu.simd().name(),
                crate::cpu::group_lanes::<V>(self.cpu.simd(), batch.drones, batch.config.integrator),
                rayon::current_num_threads(),
                V::NOTE
            )
        };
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
                        let note = format!("gpu backend on {}{}", gpu.adapter_name(), V::NOTE);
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

/// `field` for a shared value, `field[k]` for one of several.
fn indexed(field: &str, k: usize, len: usize) -> String {
    if len == 1 {
        field.to_string()
    } else {
        format!("{field}[{k}]")
    }
}
