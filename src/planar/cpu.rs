//! The CPU advance of a planar batch: the planar [`GroupKernel`] (gather a 16-drone
//! group's constants once, run every requested step on it in [`Lanes`]) driven by the
//! quadrotor backend's chunk runner ([`crate::cpu::chunks`]: rayon over chunks of 256
//! drones, AVX-512 / AVX2 / baseline picked by [`SimdLevel`]) and sampling its
//! trajectories with the same [`LaneTrajectory`] (x and y axes).
//!
//! Results are bit-identical whatever the thread count and instruction set (no operation
//! is fused, and each drone's arithmetic does not depend on the split), and each lane
//! gets the bits of [`planar_step`] on `f32` for that drone.

use super::sim::{planar_trajectory_reference, PlanarBatch};
use super::{planar_step, PlanarController, PlanarGains, PlanarModel, PlanarReference, PlanarState};
use crate::batch::{ControllerKind, Metrics, SimConfig};
use crate::cpu::chunks::{advance_chunks, GroupKernel};
use crate::cpu::trajectory::LaneTrajectory;
use crate::cpu::{draw_noise, NoiseAxes, SimdLevel};
use crate::math::{LaneIndex, Lanes, Real};
use crate::rng::drone_key_lanes;
use crate::step::{StepConstants, StepNoise};
use crate::trajectory::{TrajHeader, TrajSegment};

/// Advances every drone of `batch` by `steps` physics steps.
pub(crate) fn advance(simd: SimdLevel, batch: &mut PlanarBatch, steps: u32) {
    let kernel = PlanarKernel {
        models: &batch.models,
        gains: &batch.gains,
        refs: &batch.refs,
        traj_headers: &batch.traj_headers,
        traj_segments: &batch.traj_segments,
        id_offset: batch.id_offset,
        k: StepConstants::new(&batch.config),
        first_step: batch.step,
        steps,
        config: batch.config,
        dt: batch.config.dt as f64,
    };
    advance_chunks(simd, &kernel, &mut batch.state, &mut batch.metrics, &mut batch.status);
    batch.step += steps as u64;
}

/// The planar drone's step loop for 16 drones, and what it reads.
struct PlanarKernel<'a> {
    models: &'a [PlanarModel],
    gains: &'a [PlanarGains],
    refs: &'a [PlanarReference],
    traj_headers: &'a [TrajHeader],
    traj_segments: &'a [TrajSegment],
    id_offset: u32,
    k: StepConstants<Lanes>,
    first_step: u64,
    steps: u32,
    config: SimConfig,
    dt: f64,
}

impl GroupKernel for PlanarKernel<'_> {
    type State = PlanarState;

    /// Gathers the group's per-drone constants once, then runs every step.
    #[inline(always)]
    fn run_group(
        &self,
        start: usize,
        state: &mut PlanarState<Lanes>,
        metrics: &mut Metrics<Lanes>,
        status: &mut Lanes,
    ) {
        let sh = self;
        let model = PlanarModel::gather(sh.models, &LaneIndex::new(start, sh.models.len()));
        // Only the running controller's gains are gathered.
        let gains;
        let controller = match sh.config.controller {
            ControllerKind::Direct => PlanarController::Direct,
            // The builder rejects LQR.
            ControllerKind::Cascaded | ControllerKind::Lqr => {
                gains = PlanarGains::gather(sh.gains, &LaneIndex::new(start, sh.gains.len()));
                PlanarController::Cascaded(&gains)
            }
        };
        let setpoint = PlanarReference::gather(sh.refs, &LaneIndex::new(start, sh.refs.len()));
        let mut traj =
            (!sh.traj_headers.is_empty()).then(|| LaneTrajectory::new(sh.traj_headers, sh.traj_segments, start));
        // The quadrotor's noise keys and draws (`drone_key(seed, id_offset + i)`), the
        // planar axes only.
        let keys = (sh.k.gust || sh.k.impulses).then(|| {
            let ids = std::array::from_fn(|l| sh.id_offset.wrapping_add((start + l) as u32));
            drone_key_lanes(sh.config.disturbance.seed, &ids)
        });
        let mut reference = setpoint;
        for s in 0..sh.steps as u64 {
            let step = sh.first_step + s;
            let time_after = Lanes::splat((step + 1) as f64 * sh.dt);
            let run_controller = sh.config.is_control_step(step);
            let target_after = match &mut traj {
                None => setpoint.pos,
                Some(tr) => {
                    if run_controller {
                        reference = planar_trajectory_reference(&tr.sample((step as f64 * sh.dt) as f32).lanes());
                    }
                    let [x, y, _] = tr.position(((step + 1) as f64 * sh.dt) as f32);
                    [x, y]
                }
            };
            let noise = match &keys {
                None => StepNoise::zero(),
                Some(keys) => draw_noise(keys, step as u32, &sh.k, NoiseAxes::PLANAR),
            };
            planar_step(
                state,
                metrics,
                status,
                &model,
                controller,
                &reference,
                target_after,
                &noise,
                &sh.k,
                run_controller,
                time_after,
            );
        }
    }
}
