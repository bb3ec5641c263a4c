//! What the GPU backend needs to know about a vehicle ([`GpuVehicle`]): its WGSL
//! program ([`GpuProgram`]: its files and their concatenation, entry point, the bindings
//! of its per-drone constant arrays), the controllers that program has, its constant arrays as bytes, and its
//! state's component map ([`SoaComponents`]). The slab split, uploads, dispatches and
//! readbacks of `backend/` are written once, generic over it.

use super::layout::{self, merge_bindings_vec, Binding, METRIC_INDEX, SLAB_BINDINGS};
use crate::batch::{BatchVehicle, ControllerKind, Metrics};

/// One vehicle's WGSL program.
#[derive(Clone, Copy, Debug)]
pub struct GpuProgram {
    /// In words (the key of its compiled module in a context, and in messages).
    pub name: &'static str,
    /// The whole WGSL source: [`GpuProgram::sources`] concatenated.
    pub source: &'static str,
    /// Its files, `(file name in shaders/, source)`, in the order they are concatenated
    /// (declared with the `shader` module's `vehicle_program!`: the shared
    /// [`SLAB_SOURCES`](super::shader::SLAB_SOURCES), then the vehicle's own).
    pub sources: &'static [(&'static str, &'static str)],
    /// The compute entry point.
    pub entry_point: &'static str,
    /// The bindings of the per-drone constant arrays, in [`GpuVehicle::constant_arrays`]
    /// order (the others are [`SLAB_BINDINGS`], the same for every vehicle).
    pub constant_bindings: &'static [Binding],
}

impl GpuProgram {
    /// The bindings of group 0, in binding order: [`SLAB_BINDINGS`] and the constant
    /// arrays'.
    pub fn bindings(&self) -> Vec<Binding> {
        merge_bindings_vec(&SLAB_BINDINGS, self.constant_bindings)
    }
}

/// A vehicle the GPU backend can hold a device copy of.
///
/// Conventions the backend relies on: [`GpuVehicle::constant_arrays`] lists the models,
/// gains and references first (their lengths go to `StepUniforms::model_len`,
/// `gains_len`, `ref_len`), then any further arrays (the quadrotor's LQR gains:
/// `lqr_len`), one per entry of [`GpuProgram::constant_bindings`]; the model's first
/// `f32` is the mass (the device reduction reads it); the uniforms, state, metrics,
/// status and trajectory table are bound at [`SLAB_BINDINGS`].
pub trait GpuVehicle: BatchVehicle<State: SoaComponents> {
    /// The program that advances the vehicle.
    const PROGRAM: GpuProgram;
    /// State component of the first position coordinate in the device buffer (the
    /// device reduction reads [`BatchVehicle::DIMS`] coordinates from there).
    const POSITION_COMPONENT: u32;
    /// The value of the WGSL override `CONTROLLER` for `controller`; `None` for a
    /// controller the program does not have.
    fn controller_code(controller: ControllerKind) -> Option<u32>;
    /// The per-drone constant arrays, as bytes (see the trait docs for their order).
    fn constant_arrays(constants: &Self::Constants) -> Vec<ConstantArray<'_>>;
    /// The step's optional terms that the per-drone constants switch on (the WGSL
    /// overrides of [`ConstantSwitches`]; scanned again whenever a constant array
    /// changes). A vehicle whose program has no such term leaves it false.
    fn constant_switches(constants: &Self::Constants) -> ConstantSwitches;
}

/// Optional terms of the step that are zero for every drone unless some drone's
/// constants need them, each a pipeline constant of the program (a pipeline without a
/// term has no code for it: see `shaders/README.md`). A batch that flies trajectories
/// gets both feed-forward terms whatever its references hold.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct ConstantSwitches {
    /// Some model's drag differs between its body x and y axes (WGSL `ANISOTROPIC_DRAG`).
    pub anisotropic_drag: bool,
    /// Some reference has a velocity: the controller's drag feed-forward (`FF_DRAG`).
    pub ff_drag: bool,
    /// Some reference has a jerk, snap, yaw rate or yaw acceleration: the flatness map's
    /// rate feed-forward (`FF_RATES`).
    pub ff_rates: bool,
}

/// One per-drone constant array of a batch, as the bytes the device buffer gets.
pub struct ConstantArray<'a> {
    /// Buffer label.
    pub label: &'static str,
    /// Bytes of one element (the Rust `#[repr(C)]` size, the WGSL array stride).
    pub element_bytes: usize,
    /// Elements: 1 (shared), N (one per drone) or 0 (unused: the buffer is a zeroed
    /// 1-element dummy).
    pub len: usize,
    /// The elements' bytes.
    pub bytes: &'a [u8],
}

impl<'a> ConstantArray<'a> {
    /// The array of `values`.
    pub fn of<T: bytemuck::Pod>(label: &'static str, values: &'a [T]) -> Self {
        ConstantArray {
            label,
            element_bytes: std::mem::size_of::<T>(),
            len: values.len(),
            bytes: bytemuck::cast_slice(values),
        }
    }
}

/// A host structure-of-arrays struct, component by component (in the struct's component
/// order, the order [`crate::batch::Versions::state`] counts) with its index in the
/// device buffer (`[index * n + i]`).
pub trait SoaComponents {
    /// Components per drone.
    const COMPONENTS: usize;
    /// Calls `f(k, index, values)` for every component `k`.
    fn each(&self, f: impl FnMut(usize, usize, &[f32]));
    /// Calls `f(index, values)` for every component, mutably.
    fn each_mut(&mut self, f: impl FnMut(usize, &mut [f32]));
}

/// Implements [`SoaComponents`] for a SoA struct (with `components` and `zip_with`, as
/// `batch::state` generates them) from its component index map (e.g.
/// `layout::STATE_INDEX`) and component count.
macro_rules! impl_soa_components {
    ($ty:ident, $index:expr, $count:expr) => {
        impl $crate::gpu::SoaComponents for $ty {
            const COMPONENTS: usize = $count as usize;
            fn each(&self, mut f: impl FnMut(usize, usize, &[f32])) {
                for (k, ((_, values), (_, &c))) in self.components().into_iter().zip($index.components()).enumerate() {
                    f(k, c as usize, values);
                }
            }
            fn each_mut(&mut self, mut f: impl FnMut(usize, &mut [f32])) {
                self.zip_with(&$index, |values, &c| f(c as usize, values));
            }
        }
    };
}

impl_soa_components!(Metrics, METRIC_INDEX, layout::METRIC_COMPONENTS);
pub(crate) use impl_soa_components;
