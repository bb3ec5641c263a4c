//! The sparse row upload ([`SlabEngine::upload_rows`]): the drones the host reset or
//! held one at a time since the last upload ([`RowEdits`](crate::batch::RowEdits)) are
//! packed per slab as `(index, edit, row)` entries into one small buffer and written by
//! one dispatch of `shaders/scatter.wgsl`, instead of a readback of the whole batch and
//! an upload of it.

use super::SlabEngine;
use crate::batch::{Batch, RowEdit};
use crate::error::Result;
use crate::gpu::layout::METRIC_COMPONENTS;
use crate::gpu::passes::{
    self, ScatterUniforms, SCATTER_BINDINGS, SCATTER_EDIT_HOLD, SCATTER_EDIT_ROW, SCATTER_ENTRY_POINT,
    SCATTER_HEADER_WORDS, SCATTER_PROGRAM, SCATTER_UNIFORMS_BYTES, SCATTER_WORKGROUP_SIZE,
};
use crate::gpu::vehicle::{GpuVehicle, SoaComponents};

impl SlabEngine {
    /// Uploads the rows of `batch.rows` (whole rows from the host copy, read now; holds
    /// applied by the device to its own status) and forgets them. One submission for
    /// every slab; nothing when no row waits.
    pub(super) fn upload_rows<V: GpuVehicle>(&mut self, batch: &mut Batch<V>) -> Result<()> {
        if batch.rows.is_empty() {
            return Ok(());
        }
        let program = self.context.aux_program(
            "quadbatch scatter",
            SCATTER_PROGRAM,
            SCATTER_ENTRY_POINT,
            &SCATTER_BINDINGS,
            SCATTER_UNIFORMS_BYTES,
        )?;
        let (s, m) = (V::State::COMPONENTS, METRIC_COMPONENTS as usize);
        let stride = SCATTER_HEADER_WORDS + s + m + 1;
        let max_x = self.context.limits().max_compute_workgroups_per_dimension;
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        let edits: Vec<(usize, RowEdit)> = batch.rows.iter().collect();
        context.scoped("uploading the reset rows", || {
            let mut encoder =
                device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("quadbatch scatter") });
            for slab in &self.slabs {
                let mine: Vec<(usize, RowEdit)> =
                    edits.iter().copied().filter(|&(i, _)| i >= slab.start && i < slab.start + slab.drones).collect();
                if mine.is_empty() {
                    continue;
                }
                let mut words = vec![0u32; mine.len() * stride];
                for (e, &(i, edit)) in mine.iter().enumerate() {
                    let base = e * stride;
                    words[base] = (i - slab.start) as u32;
                    words[base + 1] = if edit == RowEdit::Hold { SCATTER_EDIT_HOLD } else { SCATTER_EDIT_ROW };
                    words[base + SCATTER_HEADER_WORDS + s + m] = batch.status[i];
                }
                let rows = || mine.iter().enumerate().filter(|(_, (_, edit))| *edit == RowEdit::Row);
                batch.state.each(|_, c, values| {
                    for (e, &(i, _)) in rows() {
                        words[e * stride + SCATTER_HEADER_WORDS + c] = values[i].to_bits();
                    }
                });
                batch.metrics.each(|_, c, values| {
                    for (e, &(i, _)) in rows() {
                        words[e * stride + SCATTER_HEADER_WORDS + s + c] = values[i].to_bits();
                    }
                });
                let buffer = |label: &str, size: u64, usage: wgpu::BufferUsages| {
                    device.create_buffer(&wgpu::BufferDescriptor {
                        label: Some(label),
                        size,
                        usage: usage | wgpu::BufferUsages::COPY_DST,
                        mapped_at_creation: false,
                    })
                };
                let entries = buffer("quadbatch rows", (words.len() * 4) as u64, wgpu::BufferUsages::STORAGE);
                queue.write_buffer(&entries, 0, bytemuck::cast_slice(&words));
                let (x, y) = passes::grid(mine.len().div_ceil(SCATTER_WORKGROUP_SIZE as usize), max_x);
                let u = ScatterUniforms {
                    entries: mine.len() as u32,
                    drones: slab.drones as u32,
                    state_components: s as u32,
                    metric_components: m as u32,
                    width: x,
                    ..ScatterUniforms::default()
                };
                let uniform =
                    buffer("quadbatch rows uniforms", SCATTER_UNIFORMS_BYTES as u64, wgpu::BufferUsages::UNIFORM);
                queue.write_buffer(&uniform, 0, bytemuck::bytes_of(&u));
                let resources = [&uniform, &entries, &slab.state, &slab.metrics, &slab.status];
                let bind: Vec<wgpu::BindGroupEntry<'_>> = resources
                    .iter()
                    .enumerate()
                    .map(|(b, buf)| wgpu::BindGroupEntry { binding: b as u32, resource: buf.as_entire_binding() })
                    .collect();
                let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
                    label: Some("quadbatch scatter"),
                    layout: &program.layout,
                    entries: &bind,
                });
                let mut pass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("quadbatch scatter"),
                    timestamp_writes: None,
                });
                pass.set_pipeline(&program.pipeline);
                pass.set_bind_group(0, &bind_group, &[]);
                pass.dispatch_workgroups(x, y, 1);
            }
            queue.submit([encoder.finish()]);
            Ok(())
        })?;
        batch.rows.clear();
        Ok(())
    }
}
