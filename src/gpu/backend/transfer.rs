//! Host ↔ device copies: uploads of what the host changed (per-drone constant arrays,
//! trajectory tables, state components, each by its own version), readbacks of state,
//! metrics and status (one submission and one wait for every slab), and the
//! byte-level copies.

use super::slabs::Slab;
use super::{readback_bytes_per_drone, SlabEngine};
use crate::batch::Batch;
use crate::error::Result;
use crate::gpu::context::GpuContext;
use crate::gpu::gpu_error;
use crate::gpu::vehicle::{ConstantArray, GpuVehicle, SoaComponents};

impl SlabEngine {
    /// Uploads what the host changed since the last upload (everything after a rebuild
    /// or an error): each per-drone constant array and the trajectory tables whose
    /// version moved; the whole state, metrics and status if the data as a whole changed
    /// and the device is not ahead of the host (then it keeps its own, newer state);
    /// else the state components that changed (e.g. the rotor commands, which the host
    /// replaces for every drone). Rows edited one at a time go up in `upload_rows`.
    pub(super) fn upload<V: GpuVehicle>(&mut self, batch: &Batch<V>) -> Result<()> {
        let upload_state = !self.host_stale;
        let last = self.uploaded.take();
        let now = &batch.versions;
        let changed = |old: Option<u64>, new: u64| old != Some(new);
        let constants = V::constant_arrays(&batch.constants);
        let constant_changed: Vec<bool> = (0..constants.len())
            .map(|k| changed(last.as_ref().and_then(|l| l.constants.get(k).copied()), now.constants[k]))
            .collect();
        let traj_changed = changed(last.as_ref().map(|l| l.trajectories), now.trajectories);
        let data_changed = changed(last.as_ref().map(|l| l.data), now.data);
        let state_changed: Vec<bool> = (0..now.state.len())
            .map(|k| changed(last.as_ref().and_then(|l| l.state.get(k).copied()), now.state[k]))
            .collect();
        let context = self.context.clone();
        let queue = context.queue();
        context.scoped("uploading the batch", || {
            for slab in &self.slabs {
                for ((buffer, values), _) in
                    slab.constants.iter().zip(&constants).zip(&constant_changed).filter(|(_, &c)| c)
                {
                    write_constants(queue, buffer, values, slab);
                }
                // Without a trajectory the 1-word dummy stays zero.
                if traj_changed && slab.traj_slice.headers > 0 {
                    let words = slab.traj_slice.words_of(&batch.traj.headers, &batch.traj.segments, slab.start);
                    queue.write_buffer(&slab.traj, 0, bytemuck::cast_slice(&words));
                }
                if upload_state && data_changed {
                    write_soa(queue, &slab.state, slab, &batch.state)?;
                    write_soa(queue, &slab.metrics, slab, &batch.metrics)?;
                    queue.write_buffer(
                        &slab.status,
                        0,
                        bytemuck::cast_slice(&batch.status[slab.start..slab.start + slab.drones]),
                    );
                } else {
                    // A component the host changed is one it replaced for every drone
                    // (the rotor commands), so it is current even while the rest of the
                    // host state is stale.
                    write_components(queue, &slab.state, slab, &batch.state, &state_changed);
                }
            }
            queue.submit([]);
            Ok(())
        })?;
        if upload_state {
            self.host_step = batch.step;
        }
        self.uploaded = Some(now.clone());
        Ok(())
    }

    pub(super) fn read_back_inner<V: GpuVehicle>(&mut self, batch: &mut Batch<V>) -> Result<()> {
        if !self.host_stale {
            return Ok(());
        }
        let context = self.context.clone();
        let (device, queue) = (context.device(), context.queue());
        let per_drone = readback_bytes_per_drone::<V>();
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
        let (state, metrics, status) = (&mut batch.state, &mut batch.metrics, &mut batch.status);
        for (slab, view) in self.slabs.iter().zip(&views) {
            let bytes: &[u8] = view;
            let (s, m) = (slab.state_bytes() as usize, slab.metrics_bytes() as usize);
            read_soa(&bytes[..s], slab, state);
            read_soa(&bytes[s..s + m], slab, metrics);
            read_u32s(&mut status[slab.start..slab.start + slab.drones], &bytes[s + m..]);
        }
        drop(views);
        staged.iter().for_each(|b| b.unmap());
        self.bytes_read += self.slabs.iter().map(|s| per_drone * s.drones as u64).sum::<u64>();
        self.host_stale = false;
        self.host_step = batch.step;
        Ok(())
    }
}

/// Writes a slab's share of a per-drone constant array: the one shared value, or the
/// slab's values (`values[(start + i) % len]` for `i` in the slab). An empty array
/// writes nothing (its 1-element dummy stays zero).
pub(super) fn write_constants(queue: &wgpu::Queue, buffer: &wgpu::Buffer, values: &ConstantArray<'_>, slab: &Slab) {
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
    host.each(|_, c, values| {
        view.slice(c * n * 4..(c + 1) * n * 4)
            .copy_from_slice(bytemuck::cast_slice(&values[slab.start..slab.start + n]));
    });
    Ok(())
}

/// Writes a slab's share of the state components `changed` marks (component order) into
/// a device buffer laid out `[index * n + i]`, one write per component.
fn write_components<S: SoaComponents>(
    queue: &wgpu::Queue,
    buffer: &wgpu::Buffer,
    slab: &Slab,
    host: &S,
    changed: &[bool],
) {
    let n = slab.drones;
    host.each(|k, c, values| {
        if changed.get(k).copied().unwrap_or(true) {
            let bytes: &[u8] = bytemuck::cast_slice(&values[slab.start..slab.start + n]);
            queue.write_buffer(buffer, (c * n * 4) as u64, bytes);
        }
    });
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
pub(in crate::gpu) fn map_all(context: &GpuContext, buffers: &[&wgpu::Buffer], what: &str) -> Result<()> {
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
