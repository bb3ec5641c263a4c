//! How a batch is laid out on the device: slabs of consecutive drones, each with its own
//! buffers and bind group, none over the device's binding limit, each dispatched as a
//! 1-D or 2-D grid; and which part of the trajectory tables each slab holds.

use super::{readback_bytes_per_drone, SlabEngine};
use crate::batch::Batch;
use crate::error::Result;
use crate::gpu::gpu_error;
use crate::gpu::layout::{
    push_traj_header, push_traj_segment, StepUniforms, METRICS_BINDING, METRIC_COMPONENTS, PARAMS_BINDING,
    STATE_BINDING, STATUS_BINDING, TRAJ_BINDING, TRAJ_HEADER_WORDS, TRAJ_SEGMENT_WORDS, WORKGROUP_SIZE,
};
use crate::gpu::vehicle::{ConstantArray, GpuVehicle, SoaComponents};
use crate::trajectory::{TrajHeader, TrajSegment};
use std::ops::Range;

/// The shape of a batch's trajectory tables: (headers, segments).
pub(super) type TrajShape = (usize, usize);

/// One sub-batch: drones `start .. start + drones`, with its own buffers.
pub(super) struct Slab {
    pub(super) start: usize,
    pub(super) drones: usize,
    /// Lengths of this slab's constant buffers (1 or `drones` each).
    pub(super) lens: Vec<usize>,
    pub(super) uniform: wgpu::Buffer,
    /// The per-drone constant arrays, in [`GpuVehicle::constant_arrays`] order (a zeroed
    /// 1-element dummy for an empty one).
    pub(super) constants: Vec<wgpu::Buffer>,
    /// The slab's trajectory headers and segments, as `u32` words (a 1-word dummy
    /// without a trajectory; layout in `shaders/README.md`).
    pub(super) traj: wgpu::Buffer,
    /// Which headers and segments of the batch `traj` holds.
    pub(super) traj_slice: TrajSlice,
    pub(super) state: wgpu::Buffer,
    pub(super) metrics: wgpu::Buffer,
    pub(super) status: wgpu::Buffer,
    pub(super) bind_group: wgpu::BindGroup,
    /// Created on the first readback.
    pub(super) staging: Option<wgpu::Buffer>,
    /// The env evaluation's buffers, created on its first use.
    pub(super) env: Option<super::env_pass::EnvBuffers>,
    /// Workgroups in x and y.
    pub(super) grid: (u32, u32),
    /// State components per drone.
    pub(super) state_components: usize,
}

impl Slab {
    pub(super) fn state_bytes(&self) -> u64 {
        (self.state_components * self.drones * 4) as u64
    }
    pub(super) fn metrics_bytes(&self) -> u64 {
        (METRIC_COMPONENTS as usize * self.drones * 4) as u64
    }
    pub(super) fn status_bytes(&self) -> u64 {
        (self.drones * 4) as u64
    }
}

impl SlabEngine {
    /// Splits the batch into slabs and creates their buffers and bind groups.
    pub(super) fn build_slabs<V: GpuVehicle>(&mut self, batch: &Batch<V>) -> Result<()> {
        let limits = self.context.limits();
        let binding_limit = self
            .options
            .max_binding_bytes
            .map_or(limits.max_storage_buffer_binding_size, |b| b.min(limits.max_storage_buffer_binding_size));
        let buffer_limit = limits.max_buffer_size;
        let state_components = V::State::COMPONENTS;
        let constants = V::constant_arrays(&batch.constants);
        // A shared (or dummy) constant takes one element whatever the slab's size.
        let per_drone = |c: &ConstantArray<'_>| if c.len <= 1 { 0 } else { c.element_bytes as u64 };
        // Per-drone trajectories: a header and (at most) the longest one's segments each.
        let traj_bytes = |segments: u64| 4 * (TRAJ_HEADER_WORDS as u64 + segments * TRAJ_SEGMENT_WORDS as u64);
        let headers = &batch.traj.headers;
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
        let fit = (binding_limit.min(buffer_limit) / widest).min(buffer_limit / readback_bytes_per_drone::<V>());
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
        let bindings = V::PROGRAM.bindings().len();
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
                // vehicle's bindings (see `GpuVehicle`).
                let shared = [
                    (PARAMS_BINDING, &uniform),
                    (STATE_BINDING, &state),
                    (METRICS_BINDING, &metrics),
                    (STATUS_BINDING, &status),
                    (TRAJ_BINDING, &traj),
                ];
                let constant_bindings = V::PROGRAM.constant_bindings.iter().map(|b| b.0);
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
                    env: None,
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
}

/// Which part of the batch's trajectory tables one slab's trajectory buffer holds:
/// `headers` headers (0 without a trajectory, 1 if shared, else one per drone of the
/// slab, drone `i` reading the batch's header `(start + i) % len`), then the batch's
/// segments `segments`, with each header's `first` rebased to count from there.
#[derive(Clone, Debug, PartialEq, Eq)]
pub(super) struct TrajSlice {
    pub(super) headers: usize,
    pub(super) segments: Range<usize>,
}

impl TrajSlice {
    /// The slice for the slab of drones `start .. start + n`: the span from the lowest
    /// to the highest segment its drones fly. Both builders lay per-drone trajectories
    /// out in drone order, so that span is exactly the slab's own segments (the slab
    /// size in `build_slabs` assumes it).
    pub(super) fn of(h: &[TrajHeader], start: usize, n: usize) -> TrajSlice {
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
    pub(super) fn words(&self) -> usize {
        (self.headers * TRAJ_HEADER_WORDS + self.segments.len() * TRAJ_SEGMENT_WORDS).max(1)
    }

    /// The buffer's contents for the slab starting at drone `start`.
    pub(super) fn words_of(&self, h: &[TrajHeader], segments: &[TrajSegment], start: usize) -> Vec<u32> {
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
