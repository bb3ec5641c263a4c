//! The planar drone on the GPU backend: its WGSL program
//! ([`PLANAR_PROGRAM`](crate::gpu::shader::PLANAR_PROGRAM)), three constant arrays
//! (models, gains, references), the cascaded, rate and direct controllers, and its 14 state
//! components ([`PLANAR_STATE_INDEX`], the gust last).

use super::layout::{PLANAR_CONSTANT_BINDINGS, PLANAR_ENTRY_POINT, PLANAR_STATE_COMPONENTS, PLANAR_STATE_INDEX};
use super::sim::{Planar, PlanarConstants};
use super::PlanarState;
use crate::batch::ControllerKind;
use crate::gpu::{impl_soa_components, ConstantArray, GpuProgram, GpuVehicle, SoaComponents};

impl_soa_components!(PlanarState, PLANAR_STATE_INDEX, PLANAR_STATE_COMPONENTS);

impl GpuVehicle for Planar {
    const PROGRAM: GpuProgram = GpuProgram {
        name: "planar drone",
        source: crate::gpu::shader::PLANAR_PROGRAM,
        entry_point: PLANAR_ENTRY_POINT,
        constant_bindings: &PLANAR_CONSTANT_BINDINGS,
    };
    const POSITION_COMPONENT: u32 = PLANAR_STATE_INDEX.pos[0];

    /// The quadrotor's codes, without LQR.
    fn controller_code(controller: ControllerKind) -> Option<u32> {
        match controller {
            ControllerKind::Lqr => None,
            _ => crate::gpu::layout::controller_code(controller),
        }
    }

    fn constant_arrays(c: &PlanarConstants) -> Vec<ConstantArray<'_>> {
        vec![
            ConstantArray::of("quadbatch planar models", &c.models),
            ConstantArray::of("quadbatch planar gains", &c.gains),
            ConstantArray::of("quadbatch planar references", &c.refs),
        ]
    }
}

const _: () = assert!(<PlanarState as SoaComponents>::COMPONENTS == PLANAR_STATE_COMPONENTS as usize);
