//! The quadrotor on the GPU backend: its WGSL program (the shared files of
//! [`SLAB_SOURCES`](crate::gpu::shader::SLAB_SOURCES), then `shaders/main.wgsl`), the
//! bindings and bytes of its four constant arrays, its controller codes and its state's
//! component map ([`STATE_INDEX`]).

use super::{QuadConstants, Quadrotor};
use crate::batch::{ControllerKind, QuadState};
use crate::gpu::layout::{self, CONSTANT_BINDINGS, ENTRY_POINT, STATE_COMPONENTS, STATE_INDEX};
use crate::gpu::{impl_soa_components, ConstantArray, ConstantSwitches, GpuProgram, GpuVehicle};

impl_soa_components!(QuadState, STATE_INDEX, STATE_COMPONENTS);

crate::gpu::shader::vehicle_program!(
    /// Every file of the quadrotor program, `(file name in shaders/, source)`, in the
    /// order they are concatenated: the shared files, then its entry point.
    QUAD_SOURCES,
    /// The whole quadrotor WGSL program: [`QUAD_SOURCES`] concatenated.
    QUAD_PROGRAM:
    "main.wgsl"
);

impl GpuVehicle for Quadrotor {
    const PROGRAM: GpuProgram = GpuProgram {
        name: "quadrotor",
        source: QUAD_PROGRAM,
        sources: QUAD_SOURCES,
        entry_point: ENTRY_POINT,
        constant_bindings: &CONSTANT_BINDINGS,
    };
    const POSITION_COMPONENT: u32 = STATE_INDEX.pos[0];

    fn controller_code(controller: ControllerKind) -> Option<u32> {
        layout::controller_code(controller)
    }

    fn constant_arrays(c: &QuadConstants) -> Vec<ConstantArray<'_>> {
        vec![
            ConstantArray::of("quadbatch models", &c.models),
            ConstantArray::of("quadbatch gains", &c.gains),
            ConstantArray::of("quadbatch references", &c.refs),
            // Empty unless the controller is LQR: the dummy stays zero.
            ConstantArray::of("quadbatch lqr gains", &c.lqr),
        ]
    }

    /// Some model with `c_x ≠ c_y` (the test the derivative's drag term along body y
    /// makes per drone); some reference with a non-zero velocity, or jerk, snap and yaw
    /// derivatives: over the whole batch and before the feed-forward mode zeroes any
    /// term, so a superset of what the CPU's `FeedForwardTerms` find per lane group (a
    /// term computed where it is zero changes no result).
    fn constant_switches(c: &QuadConstants) -> ConstantSwitches {
        let nonzero = |v: &[f32]| v.iter().any(|&x| x != 0.0);
        ConstantSwitches {
            anisotropic_drag: c.models.iter().any(|m| m.drag[0] != m.drag[1]),
            ff_drag: c.refs.iter().any(|r| nonzero(&r.vel)),
            ff_rates: c.refs.iter().any(|r| nonzero(&r.jerk) || nonzero(&r.snap) || nonzero(&[r.yaw_rate, r.yaw_acc])),
        }
    }
}

const _: () = assert!(<Quadrotor as crate::batch::BatchVehicle>::STATE_COMPONENTS == STATE_COMPONENTS as usize);
