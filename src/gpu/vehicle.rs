//! What the slab machinery of the GPU backend needs to know about a vehicle's batch:
//! [`DeviceBatch`], implemented by the quadrotor's [`Batch`] here and by the planar
//! drone's batch in `src/planar/gpu.rs`. The slab split, uploads, dispatches and
//! readbacks of `backend.rs` are written once, generic over it.

use super::layout::{METRIC_INDEX, STATE_INDEX};
use super::{gpu_error, layout};
use crate::batch::{ControllerKind, Metrics, QuadState, SimConfig};
use crate::error::Result;
use crate::sim::Batch;
use crate::trajectory::{TrajHeader, TrajSegment};

/// Which WGSL program (shader module, bind group layout, entry point) runs a batch.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(crate) enum Vehicle {
    /// The quadrotor: [`shader::PROGRAM`](super::shader::PROGRAM), entry point
    /// [`layout::ENTRY_POINT`], bindings [`layout::BINDINGS`].
    Quadrotor,
    /// The planar drone: [`shader::PLANAR_PROGRAM`](super::shader::PLANAR_PROGRAM),
    /// entry point [`layout::PLANAR_ENTRY_POINT`], bindings [`layout::PLANAR_BINDINGS`].
    Planar,
}

impl Vehicle {
    /// Every vehicle, in [`Vehicle::index`] order.
    pub(crate) const ALL: [Vehicle; 2] = [Vehicle::Quadrotor, Vehicle::Planar];

    /// Position in [`Vehicle::ALL`] (the slot of its compiled program in a context).
    pub(crate) fn index(self) -> usize {
        match self {
            Vehicle::Quadrotor => 0,
            Vehicle::Planar => 1,
        }
    }

    /// The whole WGSL program.
    pub(crate) fn source(self) -> &'static str {
        match self {
            Vehicle::Quadrotor => super::shader::PROGRAM,
            Vehicle::Planar => super::shader::PLANAR_PROGRAM,
        }
    }

    /// The compute entry point.
    pub(crate) fn entry_point(self) -> &'static str {
        match self {
            Vehicle::Quadrotor => layout::ENTRY_POINT,
            Vehicle::Planar => layout::PLANAR_ENTRY_POINT,
        }
    }

    /// The bindings of group 0, in binding order.
    pub(crate) fn bindings(self) -> &'static [layout::Binding] {
        match self {
            Vehicle::Quadrotor => &layout::BINDINGS,
            Vehicle::Planar => &layout::PLANAR_BINDINGS,
        }
    }

    /// The bindings of the per-drone constant arrays, in [`DeviceBatch::constants`] order
    /// (the others are [`layout::SLAB_BINDINGS`], the same for every vehicle).
    pub(crate) fn constant_bindings(self) -> &'static [layout::Binding] {
        match self {
            Vehicle::Quadrotor => &layout::CONSTANT_BINDINGS,
            Vehicle::Planar => &layout::PLANAR_CONSTANT_BINDINGS,
        }
    }

    /// The value of the WGSL override `CONTROLLER` for `controller`, or an error naming
    /// the controller this vehicle's program does not have.
    pub(crate) fn controller_code(self, controller: ControllerKind) -> Result<u32> {
        let code = match (self, controller) {
            (Vehicle::Planar, ControllerKind::Lqr) => None,
            _ => layout::controller_code(controller),
        };
        code.ok_or_else(|| {
            gpu_error(format!("the GPU backend has no {controller:?} controller for the {}", self.name()))
        })
    }

    /// In words, for messages.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Vehicle::Quadrotor => "quadrotor",
            Vehicle::Planar => "planar drone",
        }
    }
}

/// One per-drone constant array of a batch, as the bytes the device buffer gets.
pub(crate) struct ConstantArray<'a> {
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
    pub(crate) fn of<T: bytemuck::Pod>(label: &'static str, values: &'a [T]) -> Self {
        ConstantArray {
            label,
            element_bytes: std::mem::size_of::<T>(),
            len: values.len(),
            bytes: bytemuck::cast_slice(values),
        }
    }
}

/// A host batch the GPU backend can hold a device copy of.
///
/// Conventions the backend relies on: [`DeviceBatch::constants`] lists the models, gains
/// and references first (their lengths go to `StepUniforms::model_len`, `gains_len`,
/// `ref_len`), then any further arrays (the quadrotor's LQR gains: `lqr_len`), one per
/// entry of the vehicle's [`Vehicle::constant_bindings`], which names their bindings; the
/// uniforms, state, metrics, status and trajectory table are bound at the
/// [`layout::SLAB_BINDINGS`] of every vehicle.
pub(crate) trait DeviceBatch {
    /// The structure-of-arrays state.
    type State: SoaComponents;
    /// The program that advances it.
    const VEHICLE: Vehicle;
    /// State component of the first position coordinate, and the number of coordinates
    /// (what the device reduction reads for the final error).
    const POSITION: (u32, u32);
    /// Rotors: `Σ T_i²` at hover is `(m g)² / ROTORS` (the device reduction's effort).
    const ROTORS: u32;
    /// Number of drones.
    fn drones(&self) -> usize;
    /// The settings.
    fn config(&self) -> &SimConfig;
    /// Physics steps taken (the global step counter).
    fn step(&self) -> u64;
    /// Sets the step counter.
    fn set_step(&mut self, step: u64);
    /// Incremented whenever the host changes constants or state.
    fn host_version(&self) -> u64;
    /// Random-stream id of drone 0.
    fn id_offset(&self) -> u32;
    /// The per-drone constant arrays (see the trait docs for their order).
    fn constants(&self) -> Vec<ConstantArray<'_>>;
    /// One trajectory header per trajectory (empty: setpoints).
    fn traj_headers(&self) -> &[TrajHeader];
    /// Every trajectory's segments, back to back, in drone order.
    fn traj_segments(&self) -> &[TrajSegment];
    /// State, metrics and status codes.
    fn results(&self) -> (&Self::State, &Metrics, &[u32]);
    /// State, metrics and status codes, mutably.
    fn results_mut(&mut self) -> (&mut Self::State, &mut Metrics, &mut [u32]);
    /// Refuses a batch the program cannot run.
    fn check(&self) -> Result<()>;
}

impl DeviceBatch for Batch {
    type State = QuadState;
    const VEHICLE: Vehicle = Vehicle::Quadrotor;
    const POSITION: (u32, u32) = (STATE_INDEX.pos[0], 3);
    const ROTORS: u32 = 4;
    fn drones(&self) -> usize {
        self.drones
    }
    fn config(&self) -> &SimConfig {
        &self.config
    }
    fn step(&self) -> u64 {
        self.step
    }
    fn set_step(&mut self, step: u64) {
        self.step = step;
    }
    fn host_version(&self) -> u64 {
        self.host_version
    }
    fn id_offset(&self) -> u32 {
        self.id_offset
    }
    fn constants(&self) -> Vec<ConstantArray<'_>> {
        vec![
            ConstantArray::of("quadbatch models", &self.models),
            ConstantArray::of("quadbatch gains", &self.gains),
            ConstantArray::of("quadbatch references", &self.refs),
            // Empty unless the controller is LQR: the dummy stays zero.
            ConstantArray::of("quadbatch lqr gains", &self.lqr),
        ]
    }
    fn traj_headers(&self) -> &[TrajHeader] {
        &self.traj_headers
    }
    fn traj_segments(&self) -> &[TrajSegment] {
        &self.traj_segments
    }
    fn results(&self) -> (&QuadState, &Metrics, &[u32]) {
        (&self.state, &self.metrics, &self.status)
    }
    fn results_mut(&mut self) -> (&mut QuadState, &mut Metrics, &mut [u32]) {
        (&mut self.state, &mut self.metrics, &mut self.status)
    }
    /// Refuses a batch whose controller has no gains to read (the shader would read the
    /// zeroed dummy instead).
    fn check(&self) -> Result<()> {
        if self.config.controller == ControllerKind::Lqr && self.lqr.is_empty() {
            return Err(gpu_error("the LQR controller needs LQR gains, the batch has none"));
        }
        Ok(())
    }
}

/// A host structure-of-arrays struct, component by component with its index in the
/// device buffer (`[component * n + i]`).
pub(crate) trait SoaComponents {
    /// Components per drone.
    const COMPONENTS: usize;
    /// Calls `f(index, values)` for every component.
    fn each(&self, f: impl FnMut(usize, &[f32]));
    /// Calls `f(index, values)` for every component, mutably.
    fn each_mut(&mut self, f: impl FnMut(usize, &mut [f32]));
}

/// The SoA structs expose their components the same way (`components`, `zip_with`),
/// with their component index map (`layout::STATE_INDEX`, …).
macro_rules! impl_soa_components {
    ($ty:ident, $index:expr, $count:expr) => {
        impl SoaComponents for $ty {
            const COMPONENTS: usize = $count as usize;
            fn each(&self, mut f: impl FnMut(usize, &[f32])) {
                for ((_, values), (_, &c)) in self.components().into_iter().zip($index.components()) {
                    f(c as usize, values);
                }
            }
            fn each_mut(&mut self, mut f: impl FnMut(usize, &mut [f32])) {
                self.zip_with(&$index, |values, &c| f(c as usize, values));
            }
        }
    };
}

impl_soa_components!(QuadState, STATE_INDEX, layout::STATE_COMPONENTS);
impl_soa_components!(Metrics, METRIC_INDEX, layout::METRIC_COMPONENTS);
pub(crate) use impl_soa_components;
