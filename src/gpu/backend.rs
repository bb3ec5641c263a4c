//! [`GpuBackend`]: the device-resident copy of a batch, split into sub-batches ("slabs")
//! that each fit the device's storage-binding limit, and the dispatches that advance it.
//!
//! The machinery is [`SlabEngine`], written once for every vehicle: it is generic over
//! [`DeviceBatch`] (the quadrotor's `Batch`, the planar drone's batch), which says how
//! many state components a drone has, which per-drone constant arrays it binds and which
//! WGSL program advances it. [`GpuBackend`] is the quadrotor's public face of it.

use super::context::{GpuContext, PipelineKey};
use super::layout::{
    push_traj_header, push_traj_segment, StepUniforms, METRICS_BINDING, METRIC_COMPONENTS, PARAMS_BINDING,
    STATE_BINDING, STATUS_BINDING, TRAJ_BINDING, TRAJ_HEADER_WORDS, TRAJ_SEGMENT_WORDS, WORKGROUP_SIZE,
};
use super::vehicle::{ConstantArray, DeviceBatch, SoaComponents};
use super::{gpu_error, GpuOptions};
use crate::error::Result;
use crate::sim::Batch;
use crate::trajectory::{TrajHeader, TrajSegment};
use std::ops::Range;
use std::sync::Arc;

mod reduce;

/// Device-resident copy of a quadrotor batch and the pipeline that advances it.
///
/// The batch is split into slabs of consecutive drones, each with its own buffers and
/// bind group, so that no binding exceeds the device's `max_storage_buffer_binding_size`;
/// each slab's dispatch is two-dimensional when it needs more workgroups than one
/// dimension allows. Steps are split into dispatches of at most
/// [`GpuOptions::max_drone_steps_per_dispatch`] drone-steps. (The planar drone's batch
/// runs on the same machinery, through [`PlanarSim`](crate::planar::PlanarSim).)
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
    pub fn new(context: Arc<GpuContext>, batch: &Batch) -> Result<Self> {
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
    /// Constants (and, when the host is current, the state) are uploaded first if the
    /// host changed them since the last upload. Without `readback` the host state,
    /// metrics and status are stale until [`GpuBackend::read_back`], but the step counter
    /// advances. On error (validation error, device lost) the host state is left as it
    /// was at the last readback, the step counter is reset to match it, and the next call
    /// uploads the host state again.
    pub fn advance(&mut self, batch: &mut Batch, steps: u32, readback: bool) -> Result<()> {
        self.engine.advance(batch, steps, readback)
    }

    /// Copies device state, metrics and status into `batch` (one submission, one wait for
    /// all slabs). Does nothing if the host is already current.
    pub fn read_back(&mut self, batch: &mut Batch) -> Result<()> {
        self.engine.read_back(batch)
    }

    /// The sweep's reduction per gain set of `reps` drones, on the device (see
    /// [`SlabEngine::reduce_sets`]); `None` when the device cannot do it.
    pub(crate) fn reduce_sets(
        &mut self,
        batch: &mut Batch,
        reps: usize,
        target: [f32; 3],
    ) -> Result<Option<Vec<crate::sweep::GainSetStats>>> {
        self.engine.reduce_sets(batch, reps, target)
    }
}

/// The device copy of any vehicle's batch ([`DeviceBatch`]): slabs, uploads, dispatches
/// and readbacks. [`GpuBackend`]'s docs describe the behaviour; each method takes the
/// host batch it was built for.
pub(crate) struct SlabEngine {
    context: Arc<GpuContext>,
    key: PipelineKey,
    pipeline: wgpu::ComputePipeline,
    layout: wgpu::BindGroupLayout,
    options: GpuOptions,
    drones: usize,
    /// Lengths of the per-drone constant arrays the slabs were built for (in
    /// [`DeviceBatch::constants`] order).
    lens: Vec<usize>,
    /// Shape of the trajectory tables the slabs were built for (see [`traj_shape`]).
    traj_shape: TrajShape,
    slabs: Vec<Slab>,
    /// `host_version` of the batch at the last upload; `None` forces a full upload.
    uploaded_version: Option<u64>,
    /// Device state is ahead of the host (steps ran without readback).
    host_stale: bool,
    /// The step count the host state belongs to.
    host_step: u64,
}

impl std::fmt::Debug for SlabEngine {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("GpuBackend")
            .field("adapter", &self.context.adapter_name())
            .field("vehicle", &self.key.vehicle)
            .field("drones", &self.drones)
            .field("slabs", &self.slabs.len())
            .field("host_stale", &self.host_stale)
            .finish_non_exhaustive()
    }
}

/// One sub-batch: drones `start .. start + drones`, with its own buffers.
struct Slab {
    start: usize,
    drones: usize,
    /// Lengths of this slab's constant buffers (1 or `drones` each).
    lens: Vec<usize>,
    uniform: wgpu::Buffer,
    /// The per-drone constant arrays, in [`DeviceBatch::constants`] order (a zeroed
    /// 1-element dummy for an empty one).
    constants: Vec<wgpu::Buffer>,
    /// The slab's trajectory headers and segments, as `u32` words (a 1-word dummy
    /// without a trajectory; layout in `shaders/README.md`).
    traj: wgpu::Buffer,
    /// Which headers and segments of the batch `traj` holds.
    traj_slice: TrajSlice,
    state: wgpu::Buffer,
    metrics: wgpu::Buffer,
    status: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// Created on the first readback.
    staging: Option<wgpu::Buffer>,
    /// Workgroups in x and y.
    grid: (u32, u32),
    /// State components per drone.
    state_components: usize,
}

impl Slab {
    fn state_bytes(&self) -> u64 {
        (self.state_components * self.drones * 4) as u64
    }
    fn metrics_bytes(&self) -> u64 {
        (METRIC_COMPONENTS as usize * self.drones * 4) as u64
    }
    fn status_bytes(&self) -> u64 {
        (self.drones * 4) as u64
    }
}

/// Bytes per drone that a readback of `B` copies: state, metrics and status.
fn readback_bytes_per_drone<B: DeviceBatch>() -> u64 {
    4 * (B::State::COMPONENTS + METRIC_COMPONENTS as usize + 1) as u64
}

/// The pipeline key of `batch`.
fn key_of<B: DeviceBatch>(batch: &B) -> PipelineKey {
    PipelineKey { vehicle: B::VEHICLE, integrator: batch.config().integrator, controller: batch.config().controller }
}

/// Lengths of a batch's per-drone constant arrays.
fn constant_lens<B: DeviceBatch>(batch: &B) -> Vec<usize> {
    batch.constants().iter().map(|c| c.len).collect()
}

impl SlabEngine {
    /// Creates buffers and pipelines for `batch` on `context` and uploads the batch.
    pub(crate) fn new<B: DeviceBatch>(context: Arc<GpuContext>, batch: &B) -> Result<Self> {
        batch.check()?;
        let options = context.options();
        let key = key_of(batch);
        let pipeline = context.pipeline(key)?;
        let layout = context.bind_group_layout(B::VEHICLE)?;
        let mut engine = SlabEngine {
            context,
            key,
            pipeline,
            layout,
            options,
            drones: batch.drones(),
            lens: constant_lens(batch),
            traj_shape: traj_shape(batch),
            slabs: Vec::new(),
            uploaded_version: None,
            host_stale: false,
            host_step: batch.step(),
        };
        engine.build_slabs(batch)?;
        engine.upload(batch)?;
        Ok(engine)
    }

    /// Name of the adapter.
    pub(crate) fn adapter_name(&self) -> String {
        self.context.adapter_name()
    }

    /// The context this engine runs on.
    pub(crate) fn context(&self) -> &Arc<GpuContext> {
        &self.context
    }

    /// Number of sub-batches.
    pub(crate) fn slab_count(&self) -> usize {
        self.slabs.len()
    }

    /// The dispatch grid `(x, y)` in workgroups of each sub-batch.
    pub(crate) fn dispatch_grids(&self) -> Vec<(u32, u32)> {
        self.slabs.iter().map(|s| s.grid).collect()
    }

    /// See [`GpuBackend::advance`].
    pub(crate) fn advance<B: DeviceBatch>(&mut self, batch: &mut B, steps: u32, readback: bool) -> Result<()> {
        let result = self.advance_inner(batch, steps, readback);
        if result.is_err() {
            self.uploaded_version = None;
            self.host_stale = false;
            batch.set_step(self.host_step);
        }
        result
    }

    fn advance_inner<B: DeviceBatch>(&mut self, batch: &mut B, steps: u32, readback: bool) -> Result<()> {
        if batch.drones() != self.drones {
            return Err(gpu_error(format!("batch has {} drones, the device copy {}", batch.drones(), self.drones)));
        }
        batch.check()?;
        let key = key_of(batch);
        if key != self.key {
            self.pipeline = self.context.pipeline(key)?;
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
            self.uploaded_version = None;
        }
        if self.uploaded_version != Some(batch.host_version()) {
            self.upload(batch)?;
        }
        if steps > 0 {
            self.dispatch(batch, steps)?;
            batch.set_step(batch.step() + steps as u64);
            self.host_stale = true;
        }
        if readback {
            self.read_back_inner(batch)?;
        }
        Ok(())
    }

    /// See [`GpuBackend::read_back`].
    pub(crate) fn read_back<B: DeviceBatch>(&mut self, batch: &mut B) -> Result<()> {
        let result = self.read_back_inner(batch);
        if result.is_err() {
            self.uploaded_version = None;
            self.host_stale = false;
            batch.set_step(self.host_step);
        }
        result
    }

    /// Splits the batch into slabs and creates their buffers and bind groups.
    fn build_slabs<B: DeviceBatch>(&mut self, batch: &B) -> Result<()> {
        let limits = self.context.limits();
        let binding_limit = self
            .options
            .max_binding_bytes
            .map_or(limits.max_storage_buffer_binding_size, |b| b.min(limits.max_storage_buffer_binding_size));
        let buffer_limit = limits.max_buffer_size;
        let state_components = B::State::COMPONENTS;
        let constants = batch.constants();
        // A shared (or dummy) constant takes one element whatever the slab's size.
        let per_drone = |c: &ConstantArray<'_>| if c.len <= 1 { 0 } else { c.element_bytes as u64 };
        // Per-drone trajectories: a header and (at most) the longest one's segments each.
        let traj_bytes = |segments: u64| 4 * (TRAJ_HEADER_WORDS as u64 + segments * TRAJ_SEGMENT_WORDS as u64);
        let headers = batch.traj_headers();
        let longest = headers.iter().map(|h| h.count as u64).max().unwrap_or(0);
        if headers.len() == 1 && traj_bytes(longest) > binding_limit.min(buffer_limit) {
            return Err(gpu_error(format!(
                "the trajectory needs {} bytes in one binding, the device allows {binding_limit}",
                traj_bytes(longest)
            )));
        }
        let widest = constants
            .iter()
            .map(per_drone)
            .chain([state_components as u64 * 4])
            .chain((headers.len() > 1).then(|| traj_bytes(longest)))
            .max()
            .unwrap_or(1);
        let fit = (binding_limit.min(buffer_limit) / widest).min(buffer_limit / readback_bytes_per_drone::<B>());
        if fit == 0 {
            return Err(gpu_error(format!(
                "one drone needs {widest} bytes per binding, the device allows {binding_limit}"
            )));
        }
        let max_x =
            self.options.max_workgroups_per_dimension.map_or(limits.max_compute_workgroups_per_dimension, |m| {
                m.clamp(1, limits.max_compute_workgroups_per_dimension)
            });
        // A square grid of max_x² workgroups is the most one dispatch covers.
        let grid_fit = (max_x as u64).pow(2) * WORKGROUP_SIZE as u64;
        let per_slab = fit.min(grid_fit).min(self.drones as u64) as usize;
        let device = self.context.device();
        let bindings = B::VEHICLE.bindings().len();
        let slabs = self.context.scoped("creating the batch's buffers", || {
            let mut slabs = Vec::new();
            let mut start = 0;
            while start < self.drones {
                let n = per_slab.min(self.drones - start);
                let workgroups = n.div_ceil(WORKGROUP_SIZE as usize) as u64;
                let x = workgroups.min(max_x as u64);
                let y = workgroups.div_ceil(x);
                let lens: Vec<usize> = self.lens.iter().map(|&len| if len <= 1 { 1 } else { n }).collect();
                let storage = |label: &str, bytes: u64, extra: wgpu::BufferUsages| {
                    device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size: bytes.max(4),
                        usage: wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_DST | extra,
                        mapped_at_creation: false,
                    })
                };
                let uniform = device.create_buffer(&wgpu::BufferDescriptor {
                    label: Some("quadbatch uniforms"),
                    size: std::mem::size_of::<StepUniforms>() as u64,
                    usage: wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                    mapped_at_creation: false,
                });
                let constant_buffers: Vec<wgpu::Buffer> = constants
                    .iter()
                    .zip(&lens)
                    .map(|(c, &len)| storage(c.label, (len * c.element_bytes) as u64, wgpu::BufferUsages::empty()))
                    .collect();
                let src = wgpu::BufferUsages::COPY_SRC;
                let state = storage("quadbatch state", (state_components * n * 4) as u64, src);
                let metrics = storage("quadbatch metrics", (METRIC_COMPONENTS as usize * n * 4) as u64, src);
                let status = storage("quadbatch status", (n * 4) as u64, src);
                let traj_slice = TrajSlice::of(headers, start, n);
                let traj =
                    storage("quadbatch trajectories", 4 * traj_slice.words() as u64, wgpu::BufferUsages::empty());
                // The shared bindings of `slab.wgsl`, then the constant arrays at the
                // vehicle's bindings (see `DeviceBatch`).
                let shared = [
                    (PARAMS_BINDING, &uniform),
                    (STATE_BINDING, &state),
                    (METRICS_BINDING, &metrics),
                    (STATUS_BINDING, &status),
                    (TRAJ_BINDING, &traj),
                ];
                let constant_bindings = B::VEHICLE.constant_bindings().iter().map(|b| b.0);
                debug_assert_eq!(constant_bindings.len(), constant_buffers.len());
                let entries: Vec<wgpu::BindGroupEntry<'_>> = shared
                    .into_iter()
                    .chain(constant_bindings.zip(&constant_buffers))
                    .map(|(binding, buf)| wgpu::BindGroupEntry { binding, resource: buf.as_entire_binding() })
                    .collect();
                debug_assert_eq!(entries.len(), bindings);
                let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("quadbatch slab"),
                    layout: &self.layout,
                    entries: &entries,
                });
                slabs.push(Slab {
                    start,
                    drones: n,
                    lens,
                    uniform,
                    constants: constant_buffers,
                    traj,
                    traj_slice,
                    state,
                    metrics,
                    status,
                    bind_group,
                    staging: None,
                    grid: (x as u32, y as u32),
                    state_components,
                });
                start += n;
            }
            Ok(slabs)
        })?;
        self.slabs = slabs;
        Ok(())
    }

    /// Uploads the per-drone constants, and the state, metrics and status unless the
    /// device is ahead of the host (then the device keeps its own, newer state).
    fn upload<B: DeviceBatch>(&mut self, batch: &B) -> Result<()> {
        let upload_state = !self.host_stale;
        let context = self.context.clone();
        let queue = context.queue();
        let constants = batch.constants();
        let (state, metrics, status) = batch.results();
        context.scoped("uploading the batch", || {
            for slab in &self.slabs {
                for (buffer, values) in slab.constants.iter().zip(&constants) {
                    write_constants(queue, buffer, values, slab);
                }
                // Without a trajectory the 1-word dummy stays zero.
                if slab.traj_slice.headers > 0 {
                    let words = slab.traj_slice.words_of(batch.traj_headers(), batch.traj_segments(), slab.start);
                    queue.write_buffer(&slab.traj, 0, bytemuck::cast_slice(&words));
                }
                if upload_state {
                    write_soa(queue, &slab.state, slab, state)?;
                    write_soa(queue, &slab.metrics, slab, metrics)?;
                    queue.write_buffer(
                        &slab.status,
                        0,
                        bytemuck::cast_slice(&status[slab.start..slab.start + slab.drones]),
                    );
                }
            }
            queue.submit([]);
            Ok(())
        })?;
        if upload_state {
            self.host_step = batch.step();
        }
        self.uploaded_version = Some(batch.host_version());
        Ok(())
    }

    /// Records and submits the dispatches for `steps` steps starting at `batch.step()`.
    fn dispatch<B: DeviceBatch>(&mut self, batch: &B, steps: u32) -> Result<()> {
        let config = batch.config();
        let widest = self.slabs.iter().map(|s| s.drones).max().unwrap_or(1) as u64;
        let per_dispatch = (self.options.max_drone_steps_per_dispatch / widest).clamp(1, u32::MAX as u64) as u32;
        let decimation = config.ctrl_decimation.max(1);
        // The CPU backend's constants, so that both read the same bits.
        let k = crate::step::StepConstants::<f32>::new(config);
        let seed = config.disturbance.seed;
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        context.scoped("advancing the batch", || {
            let mut done = 0u32;
            while done < steps {
                let first = batch.step() + done as u64;
                let time_step = first + 1;
                // Keep `time_step_lo + s` (s < chunk) from wrapping inside one dispatch.
                let room = (u32::MAX - time_step as u32) as u64 + 1;
                let chunk = (steps - done).min(per_dispatch).min(room.min(u32::MAX as u64) as u32);
                for slab in &self.slabs {
                    let len = |c: usize| slab.lens.get(c).copied().unwrap_or(1) as u32;
                    let u = StepUniforms {
                        drones: slab.drones as u32,
                        model_len: len(0),
                        gains_len: len(1),
                        ref_len: len(2),
                        steps: chunk,
                        ctrl_phase: (first % decimation as u64) as u32,
                        ctrl_decimation: decimation,
                        time_step_lo: time_step as u32,
                        time_step_hi: (time_step >> 32) as u32,
                        lqr_len: len(3),
                        traj_len: slab.traj_slice.headers as u32,
                        traj_seg_base: (slab.traj_slice.headers * TRAJ_HEADER_WORDS) as u32,
                        seed_lo: seed as u32,
                        seed_hi: (seed >> 32) as u32,
                        // The CPU's `id_offset.wrapping_add(global index as u32)`.
                        id_base: batch.id_offset().wrapping_add(slab.start as u32),
                        gust_on: k.gust as u32,
                        impulses_on: k.impulses as u32,
                        dt: k.dt,
                        dt_ctrl: k.dt_ctrl,
                        settle_band: k.settle_band,
                        ground_z: k.ground_z.max(f32::MIN),
                        max_position_sq: k.max_position_sq,
                        max_rate: k.max_rate,
                        ff_acc: k.ff_acc,
                        ff_high: k.ff_high,
                        gust_a: k.gust_a,
                        gust_b_x: k.gust_b[0],
                        gust_b_y: k.gust_b[1],
                        gust_b_z: k.gust_b[2],
                        impulse_p: k.impulse_p,
                        impulse_force: k.impulse_force,
                        impulse_torque: k.impulse_torque,
                    };
                    queue.write_buffer(&slab.uniform, 0, bytemuck::bytes_of(&u));
                }
                let mut encoder =
                    device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("quadbatch advance") });
                {
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("quadbatch advance"),
                        timestamp_writes: None,
                    });
                    pass.set_pipeline(&self.pipeline);
                    for slab in &self.slabs {
                        pass.set_bind_group(0, &slab.bind_group, &[]);
                        pass.dispatch_workgroups(slab.grid.0, slab.grid.1, 1);
                    }
                }
                queue.submit([encoder.finish()]);
                done += chunk;
            }
            Ok(())
        })
    }

    fn read_back_inner<B: DeviceBatch>(&mut self, batch: &mut B) -> Result<()> {
        if !self.host_stale {
            return Ok(());
        }
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        let per_drone = readback_bytes_per_drone::<B>();
        context.scoped("reading the batch back", || {
            for slab in &mut self.slabs {
                if slab.staging.is_none() {
                    slab.staging = Some(device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some("quadbatch readback"),
                        size: per_drone * slab.drones as u64,
                        usage: wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    }));
                }
            }
            let mut encoder =
                device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("quadbatch readback") });
            for slab in &self.slabs {
                if let Some(staging) = &slab.staging {
                    let (s, m, st) = (slab.state_bytes(), slab.metrics_bytes(), slab.status_bytes());
                    encoder.copy_buffer_to_buffer(&slab.state, 0, staging, 0, s);
                    encoder.copy_buffer_to_buffer(&slab.metrics, 0, staging, s, m);
                    encoder.copy_buffer_to_buffer(&slab.status, 0, staging, s + m, st);
                }
            }
            queue.submit([encoder.finish()]);
            Ok(())
        })?;

        // Map every slab's staging buffer, then wait once.
        let staged: Vec<&wgpu::Buffer> = self.slabs.iter().filter_map(|s| s.staging.as_ref()).collect();
        map_all(&context, &staged, "reading the batch back")?;

        // Copy into the host only once every slab is mapped: the host state changes all at
        // once or not at all.
        let mut views = Vec::with_capacity(self.slabs.len());
        for slab in &self.slabs {
            let Some(staging) = &slab.staging else { continue };
            match staging.slice(..).get_mapped_range() {
                Ok(view) => views.push(view),
                Err(e) => {
                    drop(views);
                    staged.iter().for_each(|b| b.unmap());
                    return Err(gpu_error(format!("reading the batch back: {e}")));
                }
            }
        }
        let (state, metrics, status) = batch.results_mut();
        for (slab, view) in self.slabs.iter().zip(&views) {
            let bytes: &[u8] = view;
            let (s, m) = (slab.state_bytes() as usize, slab.metrics_bytes() as usize);
            read_soa(&bytes[..s], slab, state);
            read_soa(&bytes[s..s + m], slab, metrics);
            read_u32s(&mut status[slab.start..slab.start + slab.drones], &bytes[s + m..]);
        }
        drop(views);
        staged.iter().for_each(|b| b.unmap());
        self.host_stale = false;
        self.host_step = batch.step();
        Ok(())
    }
}

/// The shape of a batch's trajectory tables: (headers, segments).
type TrajShape = (usize, usize);

/// The [`TrajShape`] of `batch` (a change rebuilds the slabs: buffer sizes depend on it).
fn traj_shape<B: DeviceBatch>(batch: &B) -> TrajShape {
    (batch.traj_headers().len(), batch.traj_segments().len())
}

/// Which part of the batch's trajectory tables one slab's trajectory buffer holds:
/// `headers` headers (0 without a trajectory, 1 if shared, else one per drone of the
/// slab, drone `i` reading the batch's header `(start + i) % len`), then the batch's
/// segments `segments`, with each header's `first` rebased to count from there.
#[derive(Clone, Debug, PartialEq, Eq)]
struct TrajSlice {
    headers: usize,
    segments: Range<usize>,
}

impl TrajSlice {
    /// The slice for the slab of drones `start .. start + n`: the span from the lowest
    /// to the highest segment its drones fly. Both builders lay per-drone trajectories
    /// out in drone order, so that span is exactly the slab's own segments (the slab
    /// size in `build_slabs` assumes it).
    fn of(h: &[TrajHeader], start: usize, n: usize) -> TrajSlice {
        let span = |x: &TrajHeader| x.first as usize..(x.first + x.count) as usize;
        match h.len() {
            0 => TrajSlice { headers: 0, segments: 0..0 },
            1 => TrajSlice { headers: 1, segments: span(&h[0]) },
            len => {
                let (lo, hi) = (0..n)
                    .map(|i| span(&h[(start + i) % len]))
                    .fold((usize::MAX, 0), |(lo, hi), r| (lo.min(r.start), hi.max(r.end)));
                TrajSlice { headers: n, segments: lo.min(hi)..hi }
            }
        }
    }

    /// Words of the buffer (at least 1: a dummy without a trajectory).
    fn words(&self) -> usize {
        (self.headers * TRAJ_HEADER_WORDS + self.segments.len() * TRAJ_SEGMENT_WORDS).max(1)
    }

    /// The buffer's contents for the slab starting at drone `start`.
    fn words_of(&self, h: &[TrajHeader], segments: &[TrajSegment], start: usize) -> Vec<u32> {
        let mut words = Vec::with_capacity(self.words());
        let base = self.segments.start as u32;
        for i in 0..self.headers {
            let header = &h[(start + i) % h.len()];
            push_traj_header(&mut words, header, header.first - base);
        }
        for segment in &segments[self.segments.clone()] {
            push_traj_segment(&mut words, segment);
        }
        words
    }
}

/// Writes a slab's share of a per-drone constant array: the one shared value, or the
/// slab's values (`values[(start + i) % len]` for `i` in the slab). An empty array
/// writes nothing (its 1-element dummy stays zero).
fn write_constants(queue: &wgpu::Queue, buffer: &wgpu::Buffer, values: &ConstantArray<'_>, slab: &Slab) {
    let (len, start, n, size) = (values.len, slab.start, slab.drones, values.element_bytes);
    if len == 1 {
        queue.write_buffer(buffer, 0, values.bytes);
    } else if start + n <= len {
        queue.write_buffer(buffer, 0, &values.bytes[start * size..(start + n) * size]);
    } else if len > 0 {
        let wrapped: Vec<u8> = (0..n)
            .flat_map(|i| {
                let j = (start + i) % len;
                values.bytes[j * size..(j + 1) * size].iter().copied()
            })
            .collect();
        queue.write_buffer(buffer, 0, &wrapped);
    }
}

/// Writes a slab's share of SoA host arrays into a device buffer laid out
/// `[component * n + i]`.
fn write_soa<S: SoaComponents>(queue: &wgpu::Queue, buffer: &wgpu::Buffer, slab: &Slab, host: &S) -> Result<()> {
    let n = slab.drones;
    let Some(size) = wgpu::BufferSize::new((S::COMPONENTS * n * 4) as u64) else { return Ok(()) };
    let Some(mut view) = queue.write_buffer_with(buffer, 0, size) else {
        return Err(gpu_error("the queue refused a buffer write"));
    };
    host.each(|c, values| {
        view.slice(c * n * 4..(c + 1) * n * 4)
            .copy_from_slice(bytemuck::cast_slice(&values[slab.start..slab.start + n]));
    });
    Ok(())
}

/// Reads a slab's share of SoA host arrays from `[component * n + i]` bytes.
fn read_soa<S: SoaComponents>(bytes: &[u8], slab: &Slab, host: &mut S) {
    let n = slab.drones;
    host.each_mut(|c, values| read_f32s(&mut values[slab.start..slab.start + n], &bytes[c * n * 4..(c + 1) * n * 4]));
}

/// Copies little-endian `f32`s into `dst`, without assuming `src` is 4-byte aligned.
fn read_f32s(dst: &mut [f32], src: &[u8]) {
    match bytemuck::try_cast_slice::<u8, f32>(&src[..dst.len() * 4]) {
        Ok(s) => dst.copy_from_slice(s),
        Err(_) => {
            dst.iter_mut().zip(src.chunks_exact(4)).for_each(|(d, b)| *d = f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }
    }
}

/// Copies little-endian `u32`s into `dst`, without assuming `src` is 4-byte aligned.
fn read_u32s(dst: &mut [u32], src: &[u8]) {
    match bytemuck::try_cast_slice::<u8, u32>(&src[..dst.len() * 4]) {
        Ok(s) => dst.copy_from_slice(s),
        Err(_) => {
            dst.iter_mut().zip(src.chunks_exact(4)).for_each(|(d, b)| *d = u32::from_le_bytes([b[0], b[1], b[2], b[3]]))
        }
    }
}

/// Maps every buffer of `buffers` for reading and waits once (bounded) for all of them;
/// on failure unmaps those that were mapped and names `what` in the error.
pub(super) fn map_all(context: &GpuContext, buffers: &[&wgpu::Buffer], what: &str) -> Result<()> {
    let device = context.device();
    let (tx, rx) = std::sync::mpsc::channel();
    for (k, buffer) in buffers.iter().enumerate() {
        let tx = tx.clone();
        buffer.slice(..).map_async(wgpu::MapMode::Read, move |r| {
            let _ = tx.send((k, r));
        });
    }
    drop(tx);
    let mut failure =
        device.poll(wgpu::PollType::wait_indefinitely()).err().map(|e| format!("waiting for the device failed: {e}"));
    let mut mapped = vec![false; buffers.len()];
    let mut received = 0;
    // When several threads share the device, another thread's poll may be the one that
    // runs our map callbacks, a moment after our own poll returned: wait for them
    // (bounded) rather than reading the channel once.
    let deadline = std::time::Instant::now() + std::time::Duration::from_secs(60);
    while failure.is_none() && received < buffers.len() {
        match rx.recv_timeout(std::time::Duration::from_millis(50)) {
            Ok((k, Ok(()))) => {
                mapped[k] = true;
                received += 1;
            }
            Ok((_, Err(e))) => failure = Some(format!("mapping the readback buffer failed: {e}")),
            Err(std::sync::mpsc::RecvTimeoutError::Disconnected) => break,
            Err(std::sync::mpsc::RecvTimeoutError::Timeout) => {
                if std::time::Instant::now() > deadline {
                    break;
                }
                if let Err(e) = device.poll(wgpu::PollType::Poll) {
                    failure = Some(format!("waiting for the device failed: {e}"));
                }
            }
        }
    }
    if failure.is_none() && mapped.iter().any(|m| !m) {
        failure = Some("the readback buffer was never mapped".into());
    }
    match failure {
        None => Ok(()),
        Some(why) => {
            for (buffer, _) in buffers.iter().zip(&mapped).filter(|(_, &m)| m) {
                buffer.unmap();
            }
            let lost = context.lost_reason().map(|l| format!(" ({l})")).unwrap_or_default();
            Err(gpu_error(format!("{what}: {why}{lost}")))
        }
    }
}
