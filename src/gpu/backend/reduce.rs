//! The sweep's reduction per gain set on the device ([`SlabEngine::reduce_sets`]): one
//! dispatch of `shaders/reduce.wgsl` per slab over the slab's own model, state, metrics
//! and status buffers, and a readback of only the per-set results
//! ([`REDUCE_OUT_WORDS`] words per gain set instead of the per-drone state).

use super::{map_all, SlabEngine};
use crate::batch::reduce::{GainSetStats, Summary};
use crate::batch::Batch;
use crate::error::Result;
use crate::gpu::layout::{ReduceUniforms, REDUCE_MAX_REPS, REDUCE_OUT_WORDS, REDUCE_WORKGROUP_SIZE};
use crate::gpu::{gpu_error, GpuVehicle};

impl SlabEngine {
    /// Reduces the batch per gain set of `reps` consecutive drones on the device, as
    /// `batch::reduce::reduce_host` does on the host (final errors measured from
    /// `target`; the planar drone ignores its z), or `None` when the device cannot: `reps`
    /// is 0 or above [`REDUCE_MAX_REPS`], does not divide the batch, a gain set would
    /// straddle two slabs, or a slab's output would exceed one storage binding.
    ///
    /// Constants or state the host changed are uploaded first; the host copy of the
    /// batch is left as it is (stale, if steps ran on the device since the last sync).
    pub(super) fn reduce_sets<V: GpuVehicle>(
        &mut self,
        batch: &mut Batch<V>,
        reps: usize,
        target: [f32; 3],
    ) -> Result<Option<Vec<GainSetStats>>> {
        if reps == 0 || reps > REDUCE_MAX_REPS as usize || !self.drones.is_multiple_of(reps) {
            return Ok(None);
        }
        // Bring the device copy up to date (this may rebuild the slabs).
        self.advance(batch, 0, false)?;
        let limits = self.context.limits().clone();
        let out_limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        let out_bytes = |drones: usize| (drones / reps * REDUCE_OUT_WORDS as usize * 4) as u64;
        if self.slabs.iter().any(|s| s.start % reps != 0 || s.drones % reps != 0 || out_bytes(s.drones) > out_limit) {
            return Ok(None);
        }
        let program = self.context.reduce_program()?;
        let model_stride = (V::constant_arrays(&batch.constants).first().map_or(4, |c| c.element_bytes) / 4) as u32;
        let (pos_component, dims) = (V::POSITION_COMPONENT, V::DIMS as u32);
        let segment = reps.next_power_of_two() as u32;
        let max_x = limits.max_compute_workgroups_per_dimension.max(1) as usize;
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        let slabs = &self.slabs;
        let staging = context.scoped("reducing the gain sets", || {
            let mut encoder =
                device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("quadbatch reduce") });
            let mut staging = Vec::with_capacity(slabs.len());
            for slab in slabs {
                let sets = slab.drones / reps;
                let bytes = out_bytes(slab.drones);
                let model = slab.constants.first().ok_or_else(|| gpu_error("the batch has no model buffer"))?;
                let u = ReduceUniforms {
                    drones: slab.drones as u32,
                    sets: sets as u32,
                    reps: reps as u32,
                    model_len: slab.lens.first().copied().unwrap_or(1) as u32,
                    model_stride,
                    pos_component,
                    dims,
                    rotors: V::ROTORS as f32,
                    target_x: target[0],
                    target_y: target[1],
                    target_z: target[2],
                    gravity: crate::model::GRAVITY as f32,
                    segment,
                    ..ReduceUniforms::default()
                };
                let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
                    device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size,
                        usage,
                        mapped_at_creation: false,
                    })
                };
                let uniform = buffer(
                    "quadbatch reduce uniforms",
                    std::mem::size_of::<ReduceUniforms>() as u64,
                    wgpu::BufferUsages::UNIFORM | wgpu::BufferUsages::COPY_DST,
                );
                queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&u));
                let out = buffer(
                    "quadbatch reduce output",
                    bytes,
                    wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
                );
                let read = buffer(
                    "quadbatch reduce readback",
                    bytes,
                    wgpu::BufferUsages::MAP_READ | wgpu::BufferUsages::COPY_DST,
                );
                let resources = [&uniform, model, &slab.state, &slab.metrics, &slab.status, &out];
                let entries: Vec<wgpu::BindGroupEntry<'_>> = resources
                    .iter()
                    .enumerate()
                    .map(|(b, buf)| wgpu::BindGroupEntry { binding: b as u32, resource: buf.as_entire_binding() })
                    .collect();
                let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("quadbatch reduce"),
                    layout: &program.layout,
                    entries: &entries,
                });
                let workgroups = sets.div_ceil(REDUCE_WORKGROUP_SIZE as usize / segment as usize);
                let x = workgroups.clamp(1, max_x);
                let y = workgroups.div_ceil(x).max(1);
                {
                    let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                        label: Some("quadbatch reduce"),
                        timestamp_writes: None,
                    });
                    pass.set_pipeline(&program.pipeline);
                    pass.set_bind_group(0, &bind_group, &[]);
                    pass.dispatch_workgroups(x as u32, y as u32, 1);
                }
                encoder.copy_buffer_to_buffer(&out, 0, &read, 0, bytes);
                staging.push((read, sets));
            }
            queue.submit([encoder.finish()]);
            Ok(staging)
        })?;
        let buffers: Vec<&wgpu::Buffer> = staging.iter().map(|(b, _)| b).collect();
        map_all(&context, &buffers, "reading the reduced gain sets back")?;
        self.bytes_read += buffers.iter().map(|b| b.size()).sum::<u64>();
        let mut stats = Vec::with_capacity(self.drones / reps);
        let mut failure = None;
        for (buffer, sets) in &staging {
            match buffer.slice(..).get_mapped_range() {
                Ok(view) => {
                    let words: Vec<f32> = view
                        .chunks_exact(4)
                        .take(sets * REDUCE_OUT_WORDS as usize)
                        .map(|b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]))
                        .collect();
                    stats.extend(words.chunks_exact(REDUCE_OUT_WORDS as usize).map(|w| stats_of(w, reps as u32)));
                }
                Err(e) => failure = failure.or(Some(e.to_string())),
            }
            buffer.unmap();
        }
        match failure {
            Some(why) => Err(gpu_error(format!("reading the reduced gain sets back: {why}"))),
            None => Ok(Some(stats)),
        }
    }
}

/// One gain set's [`GainSetStats`] from its [`REDUCE_OUT_WORDS`] output words; `NaN`
/// summaries when every drone failed, as `Summary::of` on an empty set.
fn stats_of(w: &[f32], reps: u32) -> GainSetStats {
    let (crashed, diverged) = (w[0] as u32, w[1] as u32);
    let survived = reps.saturating_sub(crashed + diverged);
    let metrics = std::array::from_fn(|m| {
        let o = 2 + 4 * m;
        if survived == 0 {
            Summary::of(&mut [])
        } else {
            Summary::from_array([w[o] as f64, w[o + 1] as f64, w[o + 2] as f64, w[o + 3] as f64])
        }
    });
    GainSetStats { drones: reps, crashed, diverged, metrics }
}
