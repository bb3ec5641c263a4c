//! The planar drone on the GPU backend: its WGSL program (the shared files of
//! [`SLAB_SOURCES`](crate::gpu::shader::SLAB_SOURCES), then `shaders/planar_*.wgsl`:
//! [`PLANAR_SOURCES`]), three constant arrays
//! (models, gains, references), the cascaded, rate and direct controllers, and its 14 state
//! components ([`PLANAR_STATE_INDEX`], the gust last).

use super::layout::{PLANAR_CONSTANT_BINDINGS, PLANAR_ENTRY_POINT, PLANAR_STATE_COMPONENTS, PLANAR_STATE_INDEX};
use super::sim::{Planar, PlanarConstants};
use super::PlanarState;
use crate::batch::ControllerKind;
use crate::gpu::{impl_soa_components, ConstantArray, ConstantSwitches, GpuProgram, GpuVehicle, SoaComponents};

impl_soa_components!(PlanarState, PLANAR_STATE_INDEX, PLANAR_STATE_COMPONENTS);

crate::gpu::shader::vehicle_program!(
    /// Every file of the planar program, `(file name in shaders/, source)`, in the order
    /// they are concatenated: the shared files (for `StepConstants`, `Metrics`, the
    /// status, integrator and controller codes, `rotor_lag`, the generator, the
    /// trajectory sampling and the slab plumbing), then the planar twins.
    PLANAR_SOURCES,
    /// The whole planar WGSL program: [`PLANAR_SOURCES`] concatenated.
    PLANAR_PROGRAM:
    "planar_angle.wgsl",
    "planar_model.wgsl",
    "planar_dynamics.wgsl",
    "planar_flatness.wgsl",
    "planar_control.wgsl",
    "planar_step.wgsl",
    "planar_main.wgsl"
);

impl GpuVehicle for Planar {
    const PROGRAM: GpuProgram = GpuProgram {
        name: "planar drone",
        source: PLANAR_PROGRAM,
        sources: PLANAR_SOURCES,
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

    /// The planar program has none of the switched terms (its derivative computes both
    /// drag terms, its controller every feed-forward term).
    fn constant_switches(_: &PlanarConstants) -> ConstantSwitches {
        ConstantSwitches::default()
    }
}

const _: () = assert!(<PlanarState as SoaComponents>::COMPONENTS == PLANAR_STATE_COMPONENTS as usize);
