//! The GPU backend: the WGSL compute shaders of `shaders/`, run through wgpu.
//!
//! - [`GpuContext`]: adapter, device and queue (created here, or handed in by the
//!   embedding program with [`GpuContext::from_device`]), and the compiled pipelines —
//!   one per vehicle program, integrator and controller kind, chosen with WGSL
//!   pipeline-overridable constants, never per drone.
//! - [`GpuBackend`]: the device-resident copy of a [`Batch`](crate::batch::Batch) of
//!   any vehicle that implements [`GpuVehicle`] (its state components, constant arrays
//!   and WGSL program, [`GpuProgram`]). One invocation per drone loads its state into
//!   registers, runs many steps in a loop and writes back once; the host uploads what it
//!   changed (each constant array and state component by its own version) and reads
//!   state, metrics and status back with one wait per sync.
//! - [`layout`]: the `#[repr(C)]` host ↔ WGSL types and the constants both sides share
//!   (the slab bindings, `StepUniforms`, the quadrotor's state and constant layouts).
//! - [`shader`]: the shared WGSL files every vehicle program starts with, the
//!   `vehicle_program!` macro a vehicle declares its own program with (in its own
//!   module), and the reduction program.
//!
//! Buffer layout (see `shaders/README.md` for the binding table): state and metrics are
//! structure-of-arrays, component `c` of drone `i` at `[c * n + i]` within a sub-batch of
//! `n` drones; per-drone constants are arrays of structs read as `x[i % len]`; the
//! trajectory tables (headers, then the segments the sub-batch's drones fly) share one
//! buffer of `u32` words, so that the step binds 8 storage buffers, the WebGPU default.

mod backend;
mod context;
pub mod layout;
pub mod passes;
pub mod shader;
mod vehicle;

pub use backend::GpuBackend;
pub use context::{GpuContext, MAX_STORAGE_BUFFERS};
pub use layout::{METRIC_COMPONENTS, STATE_COMPONENTS, WORKGROUP_SIZE};
pub(crate) use vehicle::impl_soa_components;
pub use vehicle::{ConstantArray, ConstantSwitches, GpuProgram, GpuVehicle, SoaComponents};
/// The wgpu this crate is built against, for embedding programs that hand in their own
/// device ([`GpuContext::from_device`]) and must use the same version.
pub use wgpu;

use crate::error::Error;

/// Tuning of how a batch is laid out and dispatched on the device.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct GpuOptions {
    /// Upper bound on one storage binding (bytes); the device's
    /// `max_storage_buffer_binding_size` when `None` (or when lower). A batch whose
    /// buffers would exceed it is split into sub-batches.
    pub max_binding_bytes: Option<u64>,
    /// Upper bound on workgroups per dispatch dimension; the device's
    /// `max_compute_workgroups_per_dimension` (65 535 on most) when `None` (or when
    /// lower). A sub-batch that needs more is dispatched as a 2-D grid.
    pub max_workgroups_per_dimension: Option<u32>,
    /// Drone-steps per dispatch (the widest sub-batch's drones × steps): longer runs
    /// are split into several submissions so that no single dispatch runs long enough to
    /// trip a driver's watchdog. At least one step is always dispatched.
    pub max_drone_steps_per_dispatch: u64,
}

impl Default for GpuOptions {
    fn default() -> Self {
        GpuOptions {
            max_binding_bytes: None,
            max_workgroups_per_dimension: None,
            max_drone_steps_per_dispatch: 1 << 29,
        }
    }
}

/// An [`Error::Backend`] of the GPU backend.
pub(crate) fn gpu_error(message: impl Into<String>) -> Error {
    Error::Backend { backend: "gpu".into(), message: message.into() }
}
