//! [`Sim`]: the library's front door for every vehicle. Build a batch with
//! [`SimBuilder`], advance it with [`Sim::step`], read state, status and metrics.
//!
//! Both are generic over the [`Vehicle`]: the quadrotor's are
//! [`crate::Sim`] / [`crate::SimBuilder`] (`Sim<Quadrotor>`), the planar drone's
//! [`crate::PlanarSim`] / [`crate::PlanarSimBuilder`] (`Sim<Planar>`). The builder, its
//! validation, the choice of backend, stepping, sync, status, metrics and the
//! per-gain-set reduction are this module's, the same for every vehicle; the vehicle
//! modules add their own builder methods (e.g. the quadrotor's LQR gains).

mod builder;
pub(crate) mod edit;
mod vehicle;

pub use builder::SimBuilder;
pub use vehicle::{Backends, Vehicle};

use crate::batch::reduce::GainSetStats;
use crate::batch::{Batch, Metrics, PerDrone, SimConfig, Status};
use crate::cpu::{CpuBackend, LaneCache};
use crate::error::{Error, Result};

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
pub(crate) enum Engine {
    Cpu(CpuBackend),
    #[cfg(feature = "gpu")]
    Gpu(Box<crate::gpu::GpuBackend>),
}

/// A batch of drones of one vehicle and the backend (CPU or GPU) that advances it.
///
/// Both backends run the same step in the same order; the CPU is the reference
/// (bit-identical for any thread count and instruction set) and the GPU agrees within
/// the tolerances its tests name.
#[derive(Debug)]
pub struct Sim<V: Vehicle> {
    batch: Batch<V>,
    engine: Engine,
    note: String,
    /// The constants in lanes for the CPU backend, kept between calls.
    lanes: LaneCache<V>,
}

impl<V: Vehicle> Sim<V> {
    /// Starts building a batch of `drones` drones.
    pub fn builder(drones: usize) -> SimBuilder<V> {
        SimBuilder::new(drones)
    }

    /// Advances every running drone by `steps` physics steps. Host state, metrics and
    /// status are current when it returns. On the CPU: rayon over chunks of 256 drones,
    /// 16 at a time in registers. On the GPU: one invocation per drone, results read back
    /// once.
    pub fn step(&mut self, steps: u32) -> Result<()> {
        self.advance(steps, true)
    }

    /// Like [`Sim::step`], but on the GPU backend leaves the results on the device (no
    /// readback); host state, metrics and status are stale until [`Sim::sync`]. On the
    /// CPU backend this is the same as `step`.
    pub fn step_on_device(&mut self, steps: u32) -> Result<()> {
        self.advance(steps, false)
    }

    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    fn advance(&mut self, steps: u32, readback: bool) -> Result<()> {
        match &mut self.engine {
            Engine::Cpu(cpu) => {
                cpu.advance(&mut self.batch, &mut self.lanes, steps);
                Ok(())
            }
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.advance(&mut self.batch, steps, readback),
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
    /// p90 and max of every [`Metric`](crate::batch::reduce::Metric) over the drones that
    /// did not fail; final errors measured from drone 0's target position), reading back
    /// only the per-set results, not the per-drone state. Computed in `f32`: it agrees
    /// with [`Sim::reduce_gain_sets_on_host`] within `f32` rounding.
    ///
    /// `Ok(None)` on the CPU backend, or when the device cannot: `reps` is 0, above
    /// `gpu::layout::REDUCE_MAX_REPS` (256) or does not divide the batch, or a gain set
    /// would straddle two sub-batches. The host copy of the batch is not synced.
    pub fn reduce_gain_sets_on_device(&mut self, reps: usize) -> Result<Option<Vec<GainSetStats>>> {
        match &mut self.engine {
            Engine::Cpu(_) => {
                let _ = reps;
                Ok(None)
            }
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => {
                let target = self.batch.target_position(0);
                gpu.reduce_sets(&mut self.batch, reps, target)
            }
        }
    }

    /// The statistics of [`Sim::reduce_gain_sets_on_device`], computed on the host in
    /// `f64` after a [`Sim::sync`] (in parallel over gain sets). `Σ T_i²` at hover is
    /// `(m g)² / rotors` with each drone's mass.
    pub fn reduce_gain_sets_on_host(&mut self, reps: usize) -> Result<Vec<GainSetStats>> {
        self.sync()?;
        Ok(self.batch.reduce_gain_sets(reps))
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
        self.batch.time()
    }

    /// The settings.
    pub fn config(&self) -> &SimConfig {
        &self.batch.config
    }

    /// The state of every drone (structure of arrays).
    pub fn state(&self) -> &V::State {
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

    /// Replaces the setpoints (shared or per drone); ignored while flying trajectories.
    /// On the GPU backend only the references are uploaded again.
    pub fn set_setpoints(&mut self, setpoints: impl Into<PerDrone<V::Setpoint>>) -> Result<()> {
        let sp = setpoints.into();
        sp.check_len("setpoints", self.batch.drones)?;
        V::replace_setpoints(&mut self.batch.constants, &sp)?;
        self.batch.touch_constants(V::REFERENCE_ARRAY);
        Ok(())
    }

    /// Sets every rotor's commanded thrust (N), e.g. a policy's actions, as
    /// `thrusts[rotors * drone + rotor]` (4 rotors for the quadrotor, 2 for the planar
    /// drone); values are clamped to the rotor's thrust limits and held until changed.
    /// With [`ControllerKind::Cascaded`](crate::batch::ControllerKind) the next control
    /// step overwrites them. On the GPU backend only the rotor-command components of the
    /// state are uploaded again.
    pub fn set_rotor_thrusts(&mut self, thrusts: &[f32]) -> Result<()> {
        let n = self.batch.drones;
        let expected = V::ROTORS * n;
        if thrusts.len() != expected {
            return Err(Error::Length { field: "rotor thrusts".into(), got: thrusts.len(), expected });
        }
        if let Some(k) = thrusts.iter().position(|t| !t.is_finite()) {
            return Err(Error::invalid(format!("rotor thrusts[{k}]"), thrusts[k], "a finite thrust (N)"));
        }
        // Every drone's commands are replaced, so the host's components are current even
        // while the rest of the host state is stale: no readback.
        V::write_rotor_commands(&self.batch.constants, &mut self.batch.state, thrusts);
        self.batch.touch_state(V::ROTOR_COMMAND_COMPONENTS);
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

    /// Which backend was picked and why, in words (e.g. the reason `auto` fell back to
    /// the CPU); names the vehicle unless it is the quadrotor.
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

    /// Number of sub-batches the GPU backend splits the batch into (1 unless a buffer
    /// would exceed the device's storage-binding limit); `None` on the CPU backend.
    pub fn gpu_slab_count(&self) -> Option<usize> {
        match &self.engine {
            Engine::Cpu(_) => None,
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => Some(gpu.slab_count()),
        }
    }

    /// Bytes read back from the device so far (state syncs, device reductions, env
    /// evaluations); `None` on the CPU backend. A learning loop can check what one env
    /// step costs in transfers with it.
    pub fn gpu_bytes_read_back(&self) -> Option<u64> {
        match &self.engine {
            Engine::Cpu(_) => None,
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => Some(gpu.bytes_read_back()),
        }
    }

    /// Advances by `steps` and evaluates the env `pass` on the device (GPU backend only;
    /// `None` on the CPU): the output rows, the host state left stale.
    #[cfg(feature = "gpu")]
    pub(crate) fn advance_and_evaluate(
        &mut self,
        steps: u32,
        pass: &crate::gpu::passes::EnvPass<'_>,
    ) -> Result<Option<Vec<u32>>> {
        match &mut self.engine {
            Engine::Cpu(_) => Ok(None),
            Engine::Gpu(gpu) => gpu.advance_and_evaluate(&mut self.batch, steps, pass).map(Some),
        }
    }

    /// True when the env evaluation's rows fit the GPU backend's bindings (false on the
    /// CPU backend).
    #[cfg(feature = "gpu")]
    pub(crate) fn env_fits(&self, in_words: usize, out_words: usize) -> bool {
        match &self.engine {
            Engine::Cpu(_) => false,
            Engine::Gpu(gpu) => gpu.env_fits(in_words, out_words),
        }
    }

    /// True on the GPU backend.
    pub(crate) fn on_device(&self) -> bool {
        !matches!(self.engine, Engine::Cpu(_))
    }

    /// True when the host copy of state, metrics and status is current (always on the
    /// CPU backend; on the GPU after a sync, until the next step).
    pub(crate) fn host_current(&self) -> bool {
        match &self.engine {
            Engine::Cpu(_) => true,
            #[cfg(feature = "gpu")]
            Engine::Gpu(gpu) => gpu.host_current(),
        }
    }

    /// The batch itself (per-drone constants, state, metrics, status).
    pub fn batch(&self) -> &Batch<V> {
        &self.batch
    }

    /// The batch, for a vehicle's own editing methods: constants may be changed (with
    /// their `touch_*`); state, metrics and status only after a [`Sim::sync`].
    pub(crate) fn batch_mut(&mut self) -> &mut Batch<V> {
        &mut self.batch
    }

    /// Where drone `i` should be now (m; `z = 0` in the plane): its trajectory's position
    /// at the current time, or its setpoint's position.
    pub(crate) fn target(&self, i: usize) -> [f32; 3] {
        self.batch.target_position(i)
    }
}
