//! The host side of the self-contained WGSL passes that run beside the step on a
//! slab's buffers: the sparse row upload (`shaders/scatter.wgsl`) and the env
//! evaluation (`shaders/env_*.wgsl`): their sources, entry points, bindings and
//! uniforms.

use super::layout::{Binding, BindingKind};

/// The row scatter program (one file, compiled on its own).
pub const SCATTER_PROGRAM: &str = include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/shaders/scatter.wgsl"));
/// Its entry point.
pub const SCATTER_ENTRY_POINT: &str = "scatter_rows";
/// Invocations per workgroup of the scatter (WGSL: `SCATTER_WORKGROUP_SIZE`).
pub const SCATTER_WORKGROUP_SIZE: u32 = 64;
/// Words before an entry's payload (WGSL: `SCATTER_HEADER_WORDS`): drone index, edit.
pub const SCATTER_HEADER_WORDS: usize = 2;
/// The edit code of a whole row.
pub const SCATTER_EDIT_ROW: u32 = 0;
/// The edit code of a hold (WGSL: `SCATTER_EDIT_HOLD`).
pub const SCATTER_EDIT_HOLD: u32 = 1;

/// The scatter's bindings: uniforms, the entries, then the slab's state, metrics and
/// status buffers (written).
pub const SCATTER_BINDINGS: [Binding; 5] = [
    (0, "params", BindingKind::Uniform),
    (1, "rows_buf", BindingKind::StorageRead),
    (2, "state_buf", BindingKind::StorageReadWrite),
    (3, "metrics_buf", BindingKind::StorageReadWrite),
    (4, "status_buf", BindingKind::StorageReadWrite),
];

/// The uniform of one scatter dispatch (WGSL: `ScatterUniforms`).
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
pub struct ScatterUniforms {
    /// Entries in the rows buffer.
    pub entries: u32,
    /// Drones of the slab (the stride of its SoA buffers).
    pub drones: u32,
    /// State components per drone.
    pub state_components: u32,
    /// Metric components per drone.
    pub metric_components: u32,
    /// Workgroups in x of the dispatch grid.
    pub width: u32,
    /// Padding.
    pub _pad0: u32,
    /// Padding.
    pub _pad1: u32,
    /// Padding.
    pub _pad2: u32,
}

/// Bytes of [`ScatterUniforms`].
pub const SCATTER_UNIFORMS_BYTES: usize = 32;
const _: () = assert!(std::mem::size_of::<ScatterUniforms>() == SCATTER_UNIFORMS_BYTES);

/// A 1-D or 2-D grid of `workgroups` workgroups, at most `max_x` wide: `(x, y)`.
pub(crate) fn grid(workgroups: usize, max_x: u32) -> (u32, u32) {
    let x = workgroups.clamp(1, max_x.max(1) as usize);
    (x as u32, workgroups.div_ceil(x).max(1) as u32)
}
