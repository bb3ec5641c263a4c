//! The quadrotor on the GPU backend: its WGSL program (`shaders/main.wgsl` and the files
//! it requires), the bindings and bytes of its four constant arrays, its controller
//! codes and its state's component map ([`STATE_INDEX`]).

use super::{QuadConstants, Quadrotor};
use crate::batch::{ControllerKind, QuadState};
use crate::gpu::layout::{self, CONSTANT_BINDINGS, ENTRY_POINT, STATE_COMPONENTS, STATE_INDEX};
use crate::gpu::{impl_soa_components, ConstantArray, GpuProgram, GpuVehicle};

impl_soa_components!(QuadState, STATE_INDEX, STATE_COMPONENTS);

impl GpuVehicle for Quadrotor {
    const PROGRAM: GpuProgram = GpuProgram {
        name: "quadrotor",
        source: crate::gpu::shader::PROGRAM,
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
}

const _: () = assert!(<Quadrotor as crate::batch::BatchVehicle>::STATE_COMPONENTS == STATE_COMPONENTS as usize);
