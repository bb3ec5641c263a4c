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

crate::gpu::shader::program!(
    /// The files of the quadrotor's env evaluation program, in concatenation order.
    pub ENV_QUAD_SOURCES,
    /// The quadrotor's env evaluation program (entry point `env_quad`).
    ENV_QUAD_PROGRAM:
    "rng.wgsl",
    "env_common.wgsl",
    "env_quad.wgsl"
);

crate::gpu::shader::program!(
    /// The files of the planar drone's env evaluation program, in concatenation order.
    pub ENV_PLANAR_SOURCES,
    /// The planar drone's env evaluation program (entry point `env_planar`).
    ENV_PLANAR_PROGRAM:
    "rng.wgsl",
    "env_common.wgsl",
    "env_planar.wgsl"
);

/// Invocations per workgroup of the env evaluation (WGSL: `ENV_WORKGROUP_SIZE`).
pub const ENV_WORKGROUP_SIZE: u32 = 64;
/// Most observation columns the env evaluation writes (its row array in WGSL).
pub const ENV_MAX_OBS: usize = 64;
/// An absent column group (WGSL: `ENV_NONE`).
pub const ENV_NONE: u32 = u32::MAX;
/// Bit of an input row's control word: the drone is held, only its observation row is
/// written (WGSL: `ENV_HELD`). The low 8 bits are an end reason the host already knows
/// (an invalid action), 0 if none.
pub const ENV_HELD: u32 = 0x100;

/// The env evaluation's bindings: uniforms, the slab's model array, state and status
/// (read), the per-drone input rows, the per-drone output rows.
pub const ENV_BINDINGS: [Binding; 6] = [
    (0, "env", BindingKind::Uniform),
    (1, "model_buf", BindingKind::StorageRead),
    (2, "state_buf", BindingKind::StorageRead),
    (3, "status_buf", BindingKind::StorageRead),
    (4, "env_in", BindingKind::StorageRead),
    (5, "env_out", BindingKind::StorageReadWrite),
];

/// The uniform of one env evaluation dispatch (WGSL: `EnvUniforms`): the slab's fields
/// (`drones`, `width`, `id_base`, `model_len`) set by the backend, the rest by the env.
/// Column offsets are observation columns; model offsets are `f32` words of one model
/// element.
#[derive(Clone, Copy, Debug, Default, PartialEq, bytemuck::Pod, bytemuck::Zeroable)]
#[repr(C)]
#[allow(missing_docs)]
pub struct EnvUniforms {
    pub drones: u32,
    pub width: u32,
    pub id_base: u32,
    pub model_len: u32,
    pub model_stride: u32,
    pub model_thrust_max: u32,
    pub model_k_f: u32,
    pub obs_dim: u32,
    pub action_dim: u32,
    pub look_count: u32,
    pub dims: u32,
    /// 0: rotation matrix, 1: quaternion.
    pub attitude_mode: u32,
    pub prev_col: u32,
    pub rotor_col: u32,
    pub look_col: u32,
    pub env_step: u32,
    pub seed_lo: u32,
    pub seed_hi: u32,
    pub noise_position: f32,
    pub noise_velocity: f32,
    pub noise_attitude: f32,
    pub noise_rates: f32,
    pub w_alive: f32,
    pub w_position: f32,
    pub w_velocity: f32,
    pub w_rates: f32,
    pub w_action: f32,
    pub w_action_rate: f32,
    pub w_crash: f32,
    pub cos_max_tilt: f32,
    pub tilt_on: u32,
    pub centre_x: f32,
    pub centre_y: f32,
    pub centre_z: f32,
    pub bound_x: f32,
    pub bound_y: f32,
    pub bound_z: f32,
    pub att_col: u32,
    pub rates_col: u32,
    pub att_count: u32,
    pub rates_count: u32,
    pub rotors: u32,
    /// `u32` words per input row.
    pub in_stride: u32,
    pub _pad0: u32,
    pub _pad1: u32,
    pub _pad2: u32,
    pub _pad3: u32,
    pub _pad4: u32,
}

/// Bytes of [`EnvUniforms`].
pub const ENV_UNIFORMS_BYTES: usize = 192;
const _: () = assert!(std::mem::size_of::<EnvUniforms>() == ENV_UNIFORMS_BYTES);

/// One env evaluation: the program, its uniforms (the backend fills the slab's fields),
/// every drone's input row (`in_stride` words each, drone-major) and the output row
/// length (`obs_dim + 2` words: the observation, the reward, the end reason).
#[derive(Clone, Copy, Debug)]
pub struct EnvPass<'a> {
    /// Cache name of the program.
    pub name: &'static str,
    /// Its WGSL source.
    pub source: &'static str,
    /// Its entry point.
    pub entry_point: &'static str,
    /// The per-drone constant array read as `model_buf`.
    pub model_array: usize,
    /// The uniforms.
    pub uniforms: EnvUniforms,
    /// Input rows of every drone of the batch.
    pub inputs: &'a [u32],
}
