//! [`GpuBackend`]: the device-resident copy of a batch, split into sub-batches ("slabs")
//! that each fit the device's storage-binding limit, and the dispatches that advance it.
//!
//! Written once for every vehicle, generic over [`GpuVehicle`] (how many state
//! components a drone has, which per-drone constant arrays it binds, which WGSL program
//! advances it): `slabs.rs` lays the slabs out, `transfer.rs` uploads what the host
//! changed and reads results back, `dispatch.rs` records the steps, `reduce.rs` runs
//! the per-gain-set reduction on the device.

use super::context::{GpuContext, PipelineKey};
use super::layout::METRIC_COMPONENTS;
use super::vehicle::{ConstantSwitches, GpuVehicle, SoaComponents};
use super::{gpu_error, GpuOptions};
use crate::batch::reduce::GainSetStats;
use crate::batch::{Batch, ControllerKind, FeedForward, Versions};
use crate::error::Result;
use slabs::{Slab, TrajShape};
use std::sync::Arc;

mod dispatch;
mod env_pass;
mod reduce;
mod rows;
mod slabs;
mod transfer;

use transfer::map_all;

/// Device-resident copy of a batch of any vehicle ([`GpuVehicle`]) and the pipeline that
/// advances it.
///
/// The batch is split into slabs of consecutive drones, each with its own buffers and
/// bind group, so that no binding exceeds the device's `max_storage_buffer_binding_size`;
/// each slab's dispatch is two-dimensional when it needs more workgroups than one
/// dimension allows. Steps are split into dispatches of at most
/// [`GpuOptions::max_drone_steps_per_dispatch`] drone-steps.
pub struct GpuBackend {
    engine: SlabEngine,
}

impl std::fmt::Debug for GpuBackend {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        self.engine.fmt(f)
    }
}

impl GpuBackend {
    /// Creates buffers and pipelines for `batch` on `context` and uploads the batch, with
    /// the context's [`GpuOptions`].
    pub fn new<V: GpuVehicle>(context: Arc<GpuContext>, batch: &Batch<V>) -> Result<Self> {
        Ok(GpuBackend { engine: SlabEngine::new(context, batch)? })
    }

    /// Name of the adapter.
    pub fn adapter_name(&self) -> String {
        self.engine.adapter_name()
    }

    /// The context this backend runs on.
    pub fn context(&self) -> &Arc<GpuContext> {
        self.engine.context()
    }

    /// Number of sub-batches the batch is split into (1 unless it exceeds the storage
    /// binding limit).
    pub fn slab_count(&self) -> usize {
        self.engine.slab_count()
    }

    /// The dispatch grid `(x, y)` in workgroups of each sub-batch.
    pub fn dispatch_grids(&self) -> Vec<(u32, u32)> {
        self.engine.dispatch_grids()
    }

    /// Advances `batch` by `steps` on the device; reads results back into `batch` if
    /// `readback`.
    ///
    /// What the host changed since the last upload is uploaded first: each per-drone
    /// constant array and state component on its own (see [`Versions`]); the state only
    /// when the host is current. Without `readback` the host state,
    /// metrics and status are stale until [`GpuBackend::read_back`], but the step counter
    /// advances. On error (validation error, device lost) the host state is left as it
    /// was at the last readback, the step counter is reset to match it, and the next call
    /// uploads the host state again.
    pub fn advance<V: GpuVehicle>(&mut self, batch: &mut Batch<V>, steps: u32, readback: bool) -> Result<()> {
        self.engine.advance(batch, steps, readback)
    }

    /// True when the host copy of the state, metrics and status is current (no step ran
    /// on the device since the last readback or full upload). While it is false, the
    /// host rows are stale except those the host wrote itself since (reset drones:
    /// [`Batch::row_edits`]) and whole components it replaced (rotor commands).
    pub fn host_current(&self) -> bool {
        !self.engine.host_stale
    }

    /// Bytes copied from the device to the host so far, by every readback of this
    /// backend (state syncs, reductions, env evaluations).
    pub fn bytes_read_back(&self) -> u64 {
        self.engine.bytes_read
    }

    /// Copies device state, metrics and status into `batch` (one submission, one wait for
    /// all slabs), after uploading what the host changed since the last upload. Does
    /// nothing if the host is already current.
    pub fn read_back<V: GpuVehicle>(&mut self, batch: &mut Batch<V>) -> Result<()> {
        self.engine.read_back(batch)
    }

    /// Advances `batch` by `steps` and runs the env evaluation `pass` after them in the
    /// same submission, reading back only its output rows (observation, reward, end
    /// reason per drone), not the state; see `SlabEngine::advance_and_evaluate`.
    pub(crate) fn advance_and_evaluate<V: GpuVehicle>(
        &mut self,
        batch: &mut Batch<V>,
        steps: u32,
        pass: &super::passes::EnvPass<'_>,
    ) -> Result<Vec<u32>> {
        self.engine.advance_and_evaluate(batch, steps, pass)
    }

    /// True when an env evaluation with rows of `in_words` input and `out_words` output
    /// words per drone fits every sub-batch's storage binding.
    pub(crate) fn env_fits(&self, in_words: usize, out_words: usize) -> bool {
        self.engine.env_fits(in_words, out_words)
    }

    /// The sweep's reduction per gain set of `reps` drones, on the device (see
    /// `SlabEngine::reduce_sets`); `None` when the device cannot do it.
    pub(crate) fn reduce_sets<V: GpuVehicle>(
        &mut self,
        batch: &mut Batch<V>,
        reps: usize,
        target: [f32; 3],
    ) -> Result<Option<Vec<GainSetStats>>> {
        self.engine.reduce_sets(batch, reps, target)
    }
}

/// The device copy of any vehicle's batch: slabs, uploads, dispatches and readbacks.
/// [`GpuBackend`]'s docs describe the behaviour; each method takes the host batch it was
/// built for.
struct SlabEngine {
    context: Arc<GpuContext>,
    key: PipelineKey,
    /// The constants' versions at the last scan and the terms they switched on then.
    switches: (Vec<u64>, ConstantSwitches),
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    options: GpuOptions,
    drones: usize,
    /// Lengths of the per-drone constant arrays the slabs were built for (in
    /// [`GpuVehicle::constant_arrays`] order).
    lens: Vec<usize>,
    /// Shape of the trajectory tables the slabs were built for (see [`traj_shape`]).
    traj_shape: TrajShape,
    slabs: Vec<Slab>,
    /// The batch's change counters at the last upload; `None` forces a full upload.
    uploaded: Option<Versions>,
    /// Device state is ahead of the host (steps ran without readback).
    host_stale: bool,
    /// The step count the host state belongs to.
    host_step: u64,
    /// Bytes copied from the device to the host so far (every readback).
    bytes_read: u64,
}

impl std::fmt::Debug for SlabEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuBackend")
            .field("adapter", &self.context.adapter_name())
            .field("vehicle", &self.key.program)
            .field("drones", &self.drones)
            .field("slabs", &self.slabs.len())
            .field("host_stale", &self.host_stale)
            .finish_non_exhaustive()
    }
}

/// Bytes per drone that a readback of a `V` batch copies: state, metrics and status.
fn readback_bytes_per_drone<V: GpuVehicle>() -> u64 {
    4 * (V::State::COMPONENTS + METRIC_COMPONENTS as usize + 1) as u64
}

/// The pipeline key of `batch`: its program, integrator and controller, and the step's
/// switches that are pipeline constants (whether it flies trajectories, gusts, impulses,
/// and the terms its constants switch on, `switches`, which the caller scans once per
/// change of the constants). A trajectory needs both feed-forward terms. They are kept
/// off where no code reads them (the drag feed-forward is the cascaded and LQR
/// controllers', the rates only the cascaded one's) and the rates where the feed-forward
/// mode zeroes them (not `FeedForward::Full`, as the CPU's `FeedForwardTerms` of the
/// fed-forward reference decide), so that references that change under another
/// controller (a rate command) compile no second pipeline.
fn key_of<V: GpuVehicle>(batch: &Batch<V>, switches: ConstantSwitches) -> PipelineKey {
    let c = &batch.config;
    let trajectory = !batch.traj.headers.is_empty();
    let drag_read = matches!(c.controller, ControllerKind::Cascaded | ControllerKind::Lqr);
    let rates_read = c.controller == ControllerKind::Cascaded && c.feedforward == FeedForward::Full;
    PipelineKey {
        program: V::PROGRAM.name,
        integrator: c.integrator,
        controller: c.controller,
        trajectory,
        gusts: c.disturbance.has_gust(),
        impulses: c.disturbance.has_impulses(),
        switches: ConstantSwitches {
            ff_drag: drag_read && (switches.ff_drag || trajectory),
            ff_rates: rates_read && (switches.ff_rates || trajectory),
            ..switches
        },
    }
}

/// The compiled pipeline of `V`'s program for `key`.
fn pipeline_of<V: GpuVehicle>(context: &GpuContext, key: PipelineKey) -> Result<wgpu::ComputePipeline> {
    let code = V::controller_code(key.controller).ok_or_else(|| {
        gpu_error(format!("the GPU backend has no {:?} controller for the {}", key.controller, V::NAME))
    })?;
    context.pipeline(&V::PROGRAM, key, code)
}

/// Refuses a batch the vehicle's program cannot run.
fn check<V: GpuVehicle>(batch: &Batch<V>) -> Result<()> {
    if let Some(why) = V::unsupported(&batch.config, &batch.constants) {
        return Err(gpu_error(why));
    }
    if V::controller_code(batch.config.controller).is_none() {
        return Err(gpu_error(format!(
            "the GPU backend has no {:?} controller for the {}",
            batch.config.controller,
            V::NAME
        )));
    }
    Ok(())
}

/// The [`TrajShape`] of `batch` (a change rebuilds the slabs: buffer sizes depend on it).
fn traj_shape<V: GpuVehicle>(batch: &Batch<V>) -> TrajShape {
    (batch.traj.headers.len(), batch.traj.segments.len())
}

/// Lengths of a batch's per-drone constant arrays.
fn constant_lens<V: GpuVehicle>(batch: &Batch<V>) -> Vec<usize> {
    V::constant_arrays(&batch.constants).iter().map(|c| c.len).collect()
}

impl SlabEngine {
    /// Creates buffers and pipelines for `batch` on `context` and uploads the batch.
    fn new<V: GpuVehicle>(context: Arc<GpuContext>, batch: &Batch<V>) -> Result<Self> {
        check::<V>(batch)?;
        let options = context.options();
        let switches = V::constant_switches(&batch.constants);
        let key = key_of(batch, switches);
        let pipeline = pipeline_of::<V>(&context, key)?;
        let layout = context.bind_group_layout(V::PROGRAM)?;
        let mut engine = SlabEngine {
            context,
            key,
            switches: (batch.versions.constants.clone(), switches),
            pipeline,
            layout,
            options,
            drones: batch.drones,
            lens: constant_lens(batch),
            traj_shape: traj_shape(batch),
            slabs: Vec::new(),
            uploaded: None,
            host_stale: false,
            host_step: batch.step,
            bytes_read: 0,
        };
        engine.build_slabs(batch)?;
        engine.upload(batch)?;
        Ok(engine)
    }

    /// Name of the adapter.
    fn adapter_name(&self) -> String {
        self.context.adapter_name()
    }

    /// The context this engine runs on.
    fn context(&self) -> &Arc<GpuContext> {
        &self.context
    }

    /// Number of sub-batches.
    fn slab_count(&self) -> usize {
        self.slabs.len()
    }

    /// The dispatch grid `(x, y)` in workgroups of each sub-batch.
    fn dispatch_grids(&self) -> Vec<(u32, u32)> {
        self.slabs.iter().map(|s| s.grid).collect()
    }

    /// See [`GpuBackend::advance`].
    fn advance<V: GpuVehicle>(&mut self, batch: &mut Batch<V>, steps: u32, readback: bool) -> Result<()> {
        let result = self.advance_inner(batch, steps, readback);
        if result.is_err() {
            self.uploaded = None;
            self.host_stale = false;
            batch.step = self.host_step;
        }
        result
    }

    fn advance_inner<V: GpuVehicle>(&mut self, batch: &mut Batch<V>, steps: u32, readback: bool) -> Result<()> {
        if batch.drones != self.drones {
            return Err(gpu_error(format!("batch has {} drones, the device copy {}", batch.drones, self.drones)));
        }
        check::<V>(batch)?;
        // The constants are scanned for the terms they switch on only when they changed.
        if self.switches.0 != batch.versions.constants {
            self.switches = (batch.versions.constants.clone(), V::constant_switches(&batch.constants));
        }
        let key = key_of(batch, self.switches.1);
        if key.program != self.key.program {
            return Err(gpu_error(format!(
                "the device copy runs the {} program, not the {}",
                self.key.program, key.program
            )));
        }
        if key != self.key {
            self.pipeline = pipeline_of::<V>(&self.context, key)?;
            self.key = key;
        }
        if constant_lens(batch) != self.lens || traj_shape(batch) != self.traj_shape {
            // The shape of the per-drone constants changed: rebuild the slabs. If the
            // device is ahead, bring its state to the host first (constants are never
            // read back, so the host's new constants survive).
            if self.host_stale {
                self.read_back_inner(batch)?;
            }
            self.lens = constant_lens(batch);
            self.traj_shape = traj_shape(batch);
            self.build_slabs(batch)?;
            self.uploaded = None;
        }
        if self.uploaded.as_ref() != Some(&batch.versions) {
            self.upload(batch)?;
        }
        self.upload_rows(batch)?;
        if steps > 0 {
            self.dispatch(batch, steps, None)?;
            batch.step += steps as u64;
            self.host_stale = true;
        }
        if readback {
            self.read_back_inner(batch)?;
        }
        Ok(())
    }

    /// See [`GpuBackend::read_back`]: what the host changed since the last upload goes
    /// to the device first (so that the readback cannot overwrite it), then the device's
    /// state comes back. With the host current there is nothing to read, and what it
    /// changed goes up with the next step.
    fn read_back<V: GpuVehicle>(&mut self, batch: &mut Batch<V>) -> Result<()> {
        if !self.host_stale {
            return Ok(());
        }
        let result = self.advance_inner(batch, 0, true);
        if result.is_err() {
            self.uploaded = None;
            self.host_stale = false;
            batch.step = self.host_step;
        }
        result
    }
}
