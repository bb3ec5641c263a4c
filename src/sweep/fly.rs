//! One batch of a sweep: whole gain sets × repetitions built as a quadrotor
//! [`SimBuilder`](crate::SimBuilder) (cascaded gains or LQR gains designed per gain set)
//! or a [`PlanarSimBuilder`](crate::PlanarSimBuilder), then flown for the horizon and
//! reduced per gain set by one generic [`Plan::fly_batch`].

use super::gains::{GainName, GainSet};
use super::sample::GainSets;
use super::spec::SweepSpec;
use super::spread::Spread;
use super::stats::GainSetStats;
use super::validate::spec_key;
use crate::batch::{PerDrone, SimConfig};
use crate::control::lqr::LqrGain;
use crate::control::Setpoint;
use crate::error::{Error, Result};
use crate::planar::PlanarReference;
use crate::scenario::VehicleKind;
use crate::sim::{BackendKind, SimBuilder, Vehicle};
use crate::trajectory::Trajectory;
use rayon::prelude::*;
use std::time::Instant;

/// The engine every batch is built on: one GPU context for the whole run.
pub(super) struct Engine {
    backend: BackendKind,
    /// Why the backend is not the one asked for (empty if it is).
    pub(super) fallback_note: String,
    #[cfg(feature = "gpu")]
    context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
}

impl Engine {
    /// The engine for `backend`: for `gpu` and `auto` one GPU context (from `context`, or
    /// created here) that every batch reuses; `auto` without a usable GPU falls back to
    /// the CPU and says why.
    #[cfg_attr(not(feature = "gpu"), allow(unused_variables))]
    pub(super) fn new(
        backend: BackendKind,
        #[cfg(feature = "gpu")] context: Option<std::sync::Arc<crate::gpu::GpuContext>>,
    ) -> Result<Engine> {
        #[cfg(feature = "gpu")]
        if backend != BackendKind::Cpu {
            let made = match context {
                Some(c) => Ok(c),
                None => crate::gpu::GpuContext::new().map(std::sync::Arc::new),
            };
            return match made {
                Ok(c) => Ok(Engine { backend, fallback_note: String::new(), context: Some(c) }),
                Err(e) if backend == BackendKind::Auto => Ok(Engine {
                    backend: BackendKind::Cpu,
                    fallback_note: format!("auto: no usable GPU: {e}"),
                    context: None,
                }),
                Err(e) => Err(e),
            };
        }
        Ok(Engine {
            backend,
            fallback_note: String::new(),
            #[cfg(feature = "gpu")]
            context: None,
        })
    }

    /// The backend asked for, after any fallback.
    pub(super) fn backend(&self) -> BackendKind {
        self.backend
    }

    /// `builder` on this engine's backend (and GPU context).
    fn configure<V: Vehicle>(&self, builder: SimBuilder<V>) -> SimBuilder<V> {
        let builder = builder.backend(self.backend);
        #[cfg(feature = "gpu")]
        if let Some(c) = &self.context {
            return builder.gpu_context(c.clone());
        }
        builder
    }
}

/// What every batch of one sweep shares.
pub(super) struct Plan<'a> {
    /// The spec.
    pub(super) spec: &'a SweepSpec,
    /// Every gain set.
    pub(super) sets: &'a GainSets,
    /// The per-drone spread.
    pub(super) spread: Spread<'a>,
    /// Batch settings.
    pub(super) config: SimConfig,
    /// The trajectory of a trajectory task.
    pub(super) trajectory: Option<Trajectory>,
    /// The setpoint of a step or hover task (m).
    pub(super) setpoint: [f32; 3],
    /// Drones per gain set.
    pub(super) reps: u64,
    /// Physics steps per drone.
    pub(super) steps: u64,
    /// Physics steps per call into the engine.
    pub(super) steps_per_call: u32,
}

/// A flown batch.
pub(super) struct Flown {
    /// One result per gain set, in order.
    pub(super) stats: Vec<GainSetStats>,
    /// Wall-clock time of the stepping (s).
    pub(super) stepping_s: f64,
    /// The backend that ran it (`cpu` or `gpu`) and its description.
    pub(super) backend: (String, String),
    /// Where its gain sets were reduced.
    pub(super) reduction: Reduction,
}

/// Where a batch's gain sets were reduced: on the device (the GPU backend,
/// `shaders/reduce.wgsl`) or on the host (the CPU backend, or a GPU batch the device
/// reduction cannot take, e.g. more than 256 repetitions).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Reduction {
    /// `shaders/reduce.wgsl`, `f32`.
    Device,
    /// `sweep::stats::reduce_host`, `f64`.
    Host,
}

impl Reduction {
    /// `device` or `host`, as `summary.json` says it.
    pub(super) fn name(self) -> &'static str {
        match self {
            Reduction::Device => "device",
            Reduction::Host => "host",
        }
    }
}

impl Plan<'_> {
    /// The spread key of drone `i` of a batch whose first drone has global index `first`.
    fn key(&self, first: u64, i: usize) -> u32 {
        if self.spec.randomize.common {
            (i as u64 % self.reps) as u32
        } else {
            (first + i as u64) as u32
        }
    }

    /// Flies gain sets `[g0, g1)`; `on_steps(k)` is called with the steps done so far
    /// after every call into the engine.
    pub(super) fn fly(&self, engine: &Engine, g0: u64, g1: u64, on_steps: impl FnMut(u64)) -> Result<Flown> {
        match self.spec.vehicle_kind() {
            VehicleKind::Quadrotor => self.fly_quadrotor(engine, g0, g1, on_steps),
            VehicleKind::Planar => self.fly_planar(engine, g0, g1, on_steps),
        }
    }

    /// Per-drone values `f(key)`, or one shared value when the spread is off.
    fn per_drone<T: Send>(&self, spread: bool, n: usize, first: u64, f: impl Fn(u32) -> T + Sync) -> PerDrone<T> {
        if spread {
            PerDrone::each((0..n).into_par_iter().map(|i| f(self.key(first, i))).collect())
        } else {
            PerDrone::shared(f(0))
        }
    }

    fn steps_loop(&self, mut step: impl FnMut(u32) -> Result<()>, mut on_steps: impl FnMut(u64)) -> Result<f64> {
        let t0 = Instant::now();
        let mut done = 0u64;
        while done < self.steps {
            let k = (self.steps - done).min(self.steps_per_call.max(1) as u64) as u32;
            step(k)?;
            done += k as u64;
            on_steps(done);
        }
        Ok(t0.elapsed().as_secs_f64())
    }

    fn fly_quadrotor(&self, engine: &Engine, g0: u64, g1: u64, on_steps: impl FnMut(u64)) -> Result<Flown> {
        let reps = self.reps as usize;
        let spread = (|k| self.spread.params(k), |k| self.spread.initial(k), |k| self.spread.wind(k));
        let setpoint = Setpoint::at(self.setpoint, self.spec.task.yaw);
        let (mut builder, n) = self.builder::<crate::Quadrotor>(g0, g1, spread, setpoint);
        let sets: Vec<GainSet> = (g0..g1).map(|g| self.sets.set(g as usize)).collect();
        let base_gains = self.spec.base_gains();
        builder = match self.sets.base() {
            GainSet::Lqr(_) => {
                let designs = sets
                    .par_iter()
                    .enumerate()
                    .map(|(s, set)| self.design_lqr(g0 + s as u64, set))
                    .collect::<Result<Vec<LqrGain>>>()?;
                let per_drone: Vec<LqrGain> = (0..n).map(|i| designs[i / reps]).collect();
                builder.gains(base_gains).lqr_gains(PerDrone::each(per_drone))
            }
            _ => {
                let gains = (0..n).map(|i| sets[i / reps].cascaded().copied().unwrap_or(base_gains)).collect();
                builder.gains(PerDrone::each(gains))
            }
        };
        let sim = engine.configure(builder).build()?;
        self.fly_batch(sim, on_steps)
    }

    /// Flies a built batch for the horizon and reduces it per gain set: on the device
    /// when the backend can, else on the host.
    fn fly_batch<V: Vehicle>(&self, mut sim: crate::sim::Sim<V>, on_steps: impl FnMut(u64)) -> Result<Flown> {
        let reps = self.reps as usize;
        let stepping_s = self.steps_loop(|k| sim.step_on_device(k), on_steps)?;
        let (stats, reduction) = match sim.reduce_gain_sets_on_device(reps)? {
            Some(stats) => (stats, Reduction::Device),
            None => (sim.reduce_gain_sets_on_host(reps)?, Reduction::Host),
        };
        let backend = (sim.backend().name().to_string(), sim.backend_note().to_string());
        Ok(Flown { stats, stepping_s, backend, reduction })
    }

    /// The LQR gain of gain set `g`, designed for the nominal vehicle.
    fn design_lqr(&self, g: u64, set: &GainSet) -> Result<LqrGain> {
        let w = set.lqr().copied().ok_or_else(|| Error::invalid("sweep.gains", "not LQR weights", "LQR weights"))?;
        LqrGain::design(&self.spread.nominal(), &w.q, &w.r).map(|(k, _)| k).map_err(|e| Error::Design {
            method: "lqr".into(),
            message: format!(
                "the weights of gain set {g} ({}) give no stabilizing design: {e}; keep the swept \
                 sweep.gains ranges (and [lqr]) away from weights that do not penalize position, e.g. q_pos = 0",
                describe_row(self.sets.names(), self.sets.row(g as usize))
            ),
        })
    }

    fn fly_planar(&self, engine: &Engine, g0: u64, g1: u64, on_steps: impl FnMut(u64)) -> Result<Flown> {
        let reps = self.reps as usize;
        let spread =
            (|k| self.spread.planar_params(k), |k| self.spread.planar_initial(k), |k| self.spread.planar_wind(k));
        let setpoint = PlanarReference::at([self.setpoint[0], self.setpoint[1]]);
        let (builder, n) = self.builder::<crate::planar::Planar>(g0, g1, spread, setpoint);
        let base = self.sets.base().planar().copied().unwrap_or(crate::planar::PlanarPreset::Crazyflie.gains());
        let sets: Vec<_> = (g0..g1).map(|g| self.sets.set(g as usize).planar().copied().unwrap_or(base)).collect();
        let gains = (0..n).map(|i| sets[i / reps]).collect();
        let sim = engine.configure(builder.gains(PerDrone::each(gains))).build().map_err(spec_key)?;
        self.fly_batch(sim, on_steps)
    }

    /// The builder of gain sets `[g0, g1)` (and its drone count): the spread's
    /// parameters, initial states and winds (`spread`, each a function of a drone's
    /// spread key, per drone only where the spec randomizes them), `setpoint`, the
    /// batch settings, the drones' global ids and the task's trajectory. The caller adds
    /// the gains.
    #[allow(clippy::type_complexity)]
    fn builder<V: Vehicle>(
        &self,
        g0: u64,
        g1: u64,
        spread: (
            impl Fn(u32) -> V::Params + Sync,
            impl Fn(u32) -> V::Initial + Sync,
            impl Fn(u32) -> V::Disturbance + Sync,
        ),
        setpoint: V::Setpoint,
    ) -> (SimBuilder<V>, usize) {
        let r = &self.spec.randomize;
        let n = (g1 - g0) as usize * self.reps as usize;
        let first = g0 * self.reps;
        let mut builder = SimBuilder::<V>::new(n)
            .params(self.per_drone(r.spreads_params(), n, first, spread.0))
            .setpoints(setpoint)
            .initial(self.per_drone(r.spreads_initial(), n, first, spread.1))
            .disturbances(self.per_drone(r.spreads_wind(), n, first, spread.2))
            .config(self.config)
            .drone_id_offset(first as u32);
        if let Some(t) = &self.trajectory {
            builder = builder.trajectories(t.clone());
        }
        (builder, n)
    }
}

/// `kp_pos = 4, kd_pos = 2` for an error message.
fn describe_row(names: &[GainName], row: &[f32]) -> String {
    names.iter().zip(row).map(|(n, v)| format!("{n} = {v}")).collect::<Vec<_>>().join(", ")
}
