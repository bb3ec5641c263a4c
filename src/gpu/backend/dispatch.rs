//! Recording the dispatches that advance a batch: the uniforms of each slab, and passes
//! of at most `max_drone_steps_per_dispatch` drone-steps.

use super::SlabEngine;
use crate::batch::Batch;
use crate::error::Result;
use crate::gpu::layout::{SlabCounts, StepUniforms, TRAJ_HEADER_WORDS};
use crate::gpu::vehicle::GpuVehicle;
use crate::step::StepConstants;

/// More work recorded after the last step, into the same submission (the env
/// evaluation): given the slabs and the encoder.
pub(super) type Tail<'a> = dyn Fn(&[super::slabs::Slab], &mut wgpu::CommandEncoder) + 'a;

impl SlabEngine {
    /// Records and submits the dispatches for `steps` steps starting at `batch.step`;
    /// `tail` records more work (the env evaluation) into the last submission, after the
    /// last step (into a submission of its own when `steps` is 0).
    pub(super) fn dispatch<V: GpuVehicle>(
        &mut self,
        batch: &Batch<V>,
        steps: u32,
        tail: Option<&Tail<'_>>,
    ) -> Result<()> {
        let config = &batch.config;
        let widest = self.slabs.iter().map(|s| s.drones).max().unwrap_or(1) as u64;
        let per_dispatch = (self.options.max_drone_steps_per_dispatch / widest).clamp(1, u32::MAX as u64) as u32;
        // The CPU backend's constants, so that both read the same bits.
        let k = StepConstants::<f32>::new(config);
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        context.scoped("advancing the batch", || {
            if steps == 0 {
                if let Some(tail) = tail {
                    let mut encoder =
                        device.create_command_encoder(&wgpu::CommandEncoderDescriptor { label: Some("quadbatch env") });
                    tail(&self.slabs, &mut encoder);
                    queue.submit([encoder.finish()]);
                }
                return Ok(());
            }
            let mut done = 0u32;
            while done < steps {
                let first = batch.step + done as u64;
                let time_step = first + 1;
                // Keep `time_step_lo + s` (s < chunk) from wrapping inside one dispatch.
                let room = (u32::MAX - time_step as u32) as u64 + 1;
                let chunk = (steps - done).min(per_dispatch).min(room.min(u32::MAX as u64) as u32);
                for slab in &self.slabs {
                    let len = |c: usize| slab.lens.get(c).copied().unwrap_or(1) as u32;
                    let counts = SlabCounts {
                        drones: slab.drones as u32,
                        lens: [len(0), len(1), len(2), len(3)],
                        traj_len: slab.traj_slice.headers as u32,
                        traj_seg_base: (slab.traj_slice.headers * TRAJ_HEADER_WORDS) as u32,
                        // The CPU's `id_offset.wrapping_add(global index as u32)`.
                        id_base: batch.id_offset.wrapping_add(slab.start as u32),
                    };
                    let u = StepUniforms::new(&counts, &k, config, first, chunk);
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
                done += chunk;
                if done >= steps {
                    if let Some(tail) = tail {
                        tail(&self.slabs, &mut encoder);
                    }
                }
                queue.submit([encoder.finish()]);
            }
            Ok(())
        })
    }
}
