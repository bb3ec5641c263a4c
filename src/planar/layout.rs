//! Host ↔ WGSL layouts of the planar drone's program (`shaders/planar_*.wgsl`, entry
//! point in `planar_main.wgsl`). It shares `StepUniforms`, the status, integrator and
//! controller codes, the metric and trajectory-table layouts of
//! [`crate::gpu::layout`]; what differs is here. The GPU tests check both sides agree
//! (naga).

use crate::gpu::layout::{merge_bindings, Binding, CONSTANT_BINDINGS, SLAB_BINDINGS};

/// Name of the planar program's compute entry point.
pub const PLANAR_ENTRY_POINT: &str = "advance_planar_batch";

/// The planar program's per-drone constant arrays (declared in `planar_main.wgsl`), in
/// the order of `GpuVehicle::constant_arrays`: the quadrotor's without `lqr_buf` (models,
/// gains, references; the same bindings and names, the planar element types).
pub const PLANAR_CONSTANT_BINDINGS: [Binding; 3] = [CONSTANT_BINDINGS[0], CONSTANT_BINDINGS[1], CONSTANT_BINDINGS[2]];

/// The bindings of the planar program's group 0, in binding order (see
/// `shaders/README.md`): [`SLAB_BINDINGS`] and [`PLANAR_CONSTANT_BINDINGS`], the
/// quadrotor's without `lqr_buf`, so binding 7 stays empty. Seven storage buffers.
pub const PLANAR_BINDINGS: [Binding; 8] = merge_bindings(&SLAB_BINDINGS, &PLANAR_CONSTANT_BINDINGS);

/// `f32` components of the planar state buffer per drone (WGSL: `PLANAR_STATE_COMPONENTS`).
pub const PLANAR_STATE_COMPONENTS: u32 = super::PLANAR_STATE_FLOATS as u32;

/// Where each [`PlanarState`](super::PlanarState) component lives in the planar
/// state buffer (drone `i` of a slab of `n` at `state[c * n + i]`), in the struct's field
/// order (WGSL: `PLANAR_STATE_POS`, …).
pub const PLANAR_STATE_INDEX: super::PlanarState<u32> = super::PlanarState {
    pos: [0, 1],
    vel: [2, 3],
    theta: [4],
    omega: [5],
    thrust: [6, 7],
    thrust_cmd: [8, 9],
    pos_int: [10, 11],
    gust: [12, 13],
};
const _: () = assert!(PLANAR_STATE_INDEX.gust[1] + 1 == PLANAR_STATE_COMPONENTS);

/// The WGSL constant naming the first component of each planar state field, with that
/// field's first index in [`PLANAR_STATE_INDEX`].
pub const PLANAR_STATE_FIELD_CONSTANTS: [(&str, u32); 8] = [
    ("PLANAR_STATE_POS", PLANAR_STATE_INDEX.pos[0]),
    ("PLANAR_STATE_VEL", PLANAR_STATE_INDEX.vel[0]),
    ("PLANAR_STATE_THETA", PLANAR_STATE_INDEX.theta[0]),
    ("PLANAR_STATE_OMEGA", PLANAR_STATE_INDEX.omega[0]),
    ("PLANAR_STATE_THRUST", PLANAR_STATE_INDEX.thrust[0]),
    ("PLANAR_STATE_THRUST_CMD", PLANAR_STATE_INDEX.thrust_cmd[0]),
    ("PLANAR_STATE_POS_INT", PLANAR_STATE_INDEX.pos_int[0]),
    ("PLANAR_STATE_GUST", PLANAR_STATE_INDEX.gust[0]),
];

// The device reduction reads the mass as word 0 of each model element.
const _: () = assert!(std::mem::offset_of!(super::PlanarModel<f32>, mass) == 0);
const _: () = assert!(
    std::mem::align_of::<super::PlanarModel<f32>>() == 4
        && std::mem::align_of::<super::PlanarGains<f32>>() == 4
        && std::mem::align_of::<super::PlanarReference<f32>>() == 4
);

// SAFETY: `PlanarModel<f32>`, `PlanarGains<f32>` and `PlanarReference<f32>` are
// `#[repr(C)]` structs of `f32`s and `[f32; 2]` arrays only (sizes asserted in their
// modules: no padding; alignment 4 asserted above), so every bit pattern is valid and
// there are no uninitialized bytes.
unsafe impl bytemuck::Zeroable for super::PlanarModel<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for super::PlanarModel<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Zeroable for super::PlanarGains<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for super::PlanarGains<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Zeroable for super::PlanarReference<f32> {}
// SAFETY: see above.
unsafe impl bytemuck::Pod for super::PlanarReference<f32> {}
