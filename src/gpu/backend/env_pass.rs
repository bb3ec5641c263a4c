//! The env evaluation on the device ([`SlabEngine::advance_and_evaluate`]): after the
//! physics steps of an env step, in the same submission, one dispatch per slab of the
//! vehicle's env program (`shaders/env_*.wgsl`) writes every drone's observation row,
//! reward and end reason, and only those rows are read back — not the state.

use super::slabs::Slab;
use super::{map_all, SlabEngine};
use crate::batch::Batch;
use crate::error::Result;
use crate::gpu::context::ReduceProgram;
use crate::gpu::gpu_error;
use crate::gpu::passes::{self, EnvPass, EnvUniforms, ENV_BINDINGS, ENV_UNIFORMS_BYTES, ENV_WORKGROUP_SIZE};
use crate::gpu::vehicle::GpuVehicle;

/// One slab's env evaluation buffers and bind group (rebuilt when the row sizes change;
/// dropped with the slab when the slabs are rebuilt).
pub(super) struct EnvBuffers {
    uniform: wgpu::Buffer,
    input: wgpu::Buffer,
    output: wgpu::Buffer,
    staging: wgpu::Buffer,
    bind_group: wgpu::BindGroup,
    /// `(input words, output words)` per drone the buffers were sized for.
    shape: (usize, usize),
    grid: (u32, u32),
}

impl SlabEngine {
    /// True when the env evaluation's rows (`in_words` input, `out_words` output words
    /// per drone) fit every slab's storage binding.
    pub(super) fn env_fits(&self, in_words: usize, out_words: usize) -> bool {
        let limits = self.context.limits();
        let limit = limits.max_storage_buffer_binding_size.min(limits.max_buffer_size);
        self.slabs.iter().all(|s| (s.drones * in_words.max(out_words) * 4) as u64 <= limit)
    }

    /// Uploads what the host changed, advances `batch` by `steps` and evaluates `pass`
    /// on the device in the same submission, then reads back only the output rows
    /// (`obs_dim + 2` words per drone, drone-major). The host state stays stale (as after
    /// a step without readback). Errors as [`SlabEngine::advance`].
    pub(super) fn advance_and_evaluate<V: GpuVehicle>(
        &mut self,
        batch: &mut Batch<V>,
        steps: u32,
        pass: &EnvPass<'_>,
    ) -> Result<Vec<u32>> {
        let result = self.evaluate_inner(batch, steps, pass);
        if result.is_err() {
            self.uploaded = None;
            self.host_stale = false;
            batch.step = self.host_step;
        }
        result
    }

    fn evaluate_inner<V: GpuVehicle>(
        &mut self,
        batch: &mut Batch<V>,
        steps: u32,
        pass: &EnvPass<'_>,
    ) -> Result<Vec<u32>> {
        // Uploads, row edits and any rebuild of the slabs, without stepping.
        self.advance_inner(batch, 0, false)?;
        let u = pass.uniforms;
        let (in_words, out_words) = (u.in_stride as usize, u.obs_dim as usize + 2);
        if pass.inputs.len() != self.drones * in_words {
            return Err(gpu_error(format!(
                "the env evaluation has {} input words, {} expected",
                pass.inputs.len(),
                self.drones * in_words
            )));
        }
        if !self.env_fits(in_words, out_words) {
            return Err(gpu_error("the env evaluation's rows exceed a storage binding"));
        }
        let program =
            self.context.aux_program(pass.name, pass.source, pass.entry_point, &ENV_BINDINGS, ENV_UNIFORMS_BYTES)?;
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        let max_x = context.limits().max_compute_workgroups_per_dimension;
        let id_offset = batch.id_offset;
        context.scoped("evaluating the env step", || {
            for slab in &mut self.slabs {
                let fresh = slab.env.as_ref().is_none_or(|e| e.shape != (in_words, out_words));
                if fresh {
                    slab.env = Some(env_buffers(device, &program, slab, pass.model_array, in_words, out_words, max_x)?);
                }
                let Some(env) = &slab.env else { continue };
                let mut su: EnvUniforms = u;
                su.drones = slab.drones as u32;
                su.width = env.grid.0;
                su.id_base = id_offset.wrapping_add(slab.start as u32);
                su.model_len = slab.lens.get(pass.model_array).copied().unwrap_or(1) as u32;
                queue.write_buffer(&env.uniform, 0, bytemuck::bytes_of(&su));
                let rows = &pass.inputs[slab.start * in_words..(slab.start + slab.drones) * in_words];
                queue.write_buffer(&env.input, 0, bytemuck::cast_slice(rows));
            }
            Ok(())
        })?;
        let pipeline = program.pipeline.clone();
        let tail = move |slabs: &[Slab], encoder: &mut wgpu::CommandEncoder| {
            {
                let mut cpass = encoder.begin_compute_pass(&wgpu::ComputePassDescriptor {
                    label: Some("quadbatch env"),
                    timestamp_writes: None,
                });
                cpass.set_pipeline(&pipeline);
                for env in slabs.iter().filter_map(|s| s.env.as_ref()) {
                    cpass.set_bind_group(0, &env.bind_group, &[]);
                    cpass.dispatch_workgroups(env.grid.0, env.grid.1, 1);
                }
            }
            for env in slabs.iter().filter_map(|s| s.env.as_ref()) {
                encoder.copy_buffer_to_buffer(&env.output, 0, &env.staging, 0, env.output.size());
            }
        };
        self.dispatch(batch, steps, Some(&tail))?;
        if steps > 0 {
            batch.step += steps as u64;
            self.host_stale = true;
        }
        let staged: Vec<&wgpu::Buffer> = self.slabs.iter().filter_map(|s| s.env.as_ref().map(|e| &e.staging)).collect();
        map_all(&context, &staged, "reading the env step back")?;
        let mut out = vec![0u32; self.drones * out_words];
        let mut failure = None;
        for slab in &self.slabs {
            let Some(env) = &slab.env else { continue };
            match env.staging.slice(..).get_mapped_range() {
                Ok(view) => {
                    let dst = &mut out[slab.start * out_words..(slab.start + slab.drones) * out_words];
                    for (d, b) in dst.iter_mut().zip(view.chunks_exact(4)) {
                        *d = u32::from_le_bytes([b[0], b[1], b[2], b[3]]);
                    }
                }
                Err(e) => failure = failure.or(Some(e.to_string())),
            }
        }
        staged.iter().for_each(|b| b.unmap());
        if let Some(why) = failure {
            return Err(gpu_error(format!("reading the env step back: {why}")));
        }
        self.bytes_read += staged.iter().map(|b| b.size()).sum::<u64>();
        Ok(out)
    }
}

/// The env evaluation's buffers and bind group for `slab`.
fn env_buffers(
    device: &wgpu::Device,
    program: &ReduceProgram,
    slab: &Slab,
    model_array: usize,
    in_words: usize,
    out_words: usize,
    max_x: u32,
) -> Result<EnvBuffers> {
    let buffer = |label: &str, size: usize, usage: wgpu::BufferUsages| {
        device.create_buffer(&wgpu::BufferDescriptor {
            label: Some(label),
            size: (size as u64).max(4),
            usage,
            mapped_at_creation: false,
        })
    };
    let copy_dst = wgpu::BufferUsages::COPY_DST;
    let uniform = buffer("quadbatch env uniforms", ENV_UNIFORMS_BYTES, wgpu::BufferUsages::UNIFORM | copy_dst);
    let input = buffer("quadbatch env input", slab.drones * in_words * 4, wgpu::BufferUsages::STORAGE | copy_dst);
    let output = buffer(
        "quadbatch env output",
        slab.drones * out_words * 4,
        wgpu::BufferUsages::STORAGE | wgpu::BufferUsages::COPY_SRC,
    );
    let staging =
        buffer("quadbatch env readback", slab.drones * out_words * 4, wgpu::BufferUsages::MAP_READ | copy_dst);
    let model = slab.constants.get(model_array).ok_or_else(|| gpu_error("the batch has no model buffer"))?;
    let resources = [&uniform, model, &slab.state, &slab.status, &input, &output];
    let entries: Vec<wgpu::BindGroupEntry<'_>> = resources
        .iter()
        .enumerate()
        .map(|(b, buf)| wgpu::BindGroupEntry { binding: b as u32, resource: buf.as_entire_binding() })
        .collect();
    let bind_group = device.create_bind_group(&wgpu::BindGroupDescriptor {
        label: Some("quadbatch env"),
        layout: &program.layout,
        entries: &entries,
    });
    let grid = passes::grid(slab.drones.div_ceil(ENV_WORKGROUP_SIZE as usize), max_x);
    Ok(EnvBuffers { uniform, input, output, staging, bind_group, shape: (in_words, out_words), grid })
}
