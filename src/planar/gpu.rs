//! The planar batch on the GPU backend: how the slab machinery of `src/gpu/` reads a
//! [`PlanarBatch`] ([`DeviceBatch`]): 14 state components (`layout::PLANAR_STATE_INDEX`, the gust last),
//! three constant arrays (models, gains, references) and the planar WGSL program
//! (`shaders/planar_*.wgsl`).

use super::sim::PlanarBatch;
use super::PlanarState;
use crate::batch::{ControllerKind, Metrics, SimConfig};
use crate::error::Result;
use crate::gpu::layout::{PLANAR_STATE_COMPONENTS, PLANAR_STATE_INDEX};
use crate::gpu::{impl_soa_components, ConstantArray, DeviceBatch, SoaComponents, Vehicle};
use crate::trajectory::{TrajHeader, TrajSegment};

impl_soa_components!(PlanarState, PLANAR_STATE_INDEX, PLANAR_STATE_COMPONENTS);

impl DeviceBatch for PlanarBatch {
    type State = PlanarState;
    const VEHICLE: Vehicle = Vehicle::Planar;
    const POSITION: (u32, u32) = (PLANAR_STATE_INDEX.pos[0], 2);
    const ROTORS: u32 = 2;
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
            ConstantArray::of("quadbatch planar models", &self.models),
            ConstantArray::of("quadbatch planar gains", &self.gains),
            ConstantArray::of("quadbatch planar references", &self.refs),
        ]
    }
    fn traj_headers(&self) -> &[TrajHeader] {
        &self.traj_headers
    }
    fn traj_segments(&self) -> &[TrajSegment] {
        &self.traj_segments
    }
    fn results(&self) -> (&PlanarState, &Metrics, &[u32]) {
        (&self.state, &self.metrics, &self.status)
    }
    fn results_mut(&mut self) -> (&mut PlanarState, &mut Metrics, &mut [u32]) {
        (&mut self.state, &mut self.metrics, &mut self.status)
    }
    /// The planar program has the cascaded and the direct controller (the builder
    /// already refuses LQR; this keeps a hand-made batch from reaching the device).
    fn check(&self) -> Result<()> {
        if self.config.controller == ControllerKind::Lqr {
            return Err(crate::gpu::gpu_error("the planar drone has no LQR controller"));
        }
        Ok(())
    }
}

const _: () = assert!(<PlanarState as SoaComponents>::COMPONENTS == PLANAR_STATE_COMPONENTS as usize);
