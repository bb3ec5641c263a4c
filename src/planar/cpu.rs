//! The planar drone on the CPU backend: its constants in lanes, what the shared step
//! loop (`cpu::kernel`: rayon over chunks of 256 drones, AVX-512 / AVX2 / baseline,
//! trajectory sampling and noise draws) reads for a 16-drone group, and the step it runs
//! ([`planar_step`] on [`Lanes`]). Trajectories are flown by their x and y axes.
//!
//! Results are bit-identical whatever the thread count and instruction set (no operation
//! is fused, and each drone's arithmetic does not depend on the split), and each lane
//! gets the bits of [`planar_step`] on `f32` for that drone.

use super::sim::{planar_trajectory_reference, Planar, PlanarConstants};
use super::{planar_step, PlanarController, PlanarGains, PlanarModel, PlanarReference, PlanarState};
use crate::batch::{Batch, ControllerKind, Metrics, SimConfig};
use crate::cpu::{impl_lane_soa, CpuVehicle, LaneArray, LaneCache, LaneSample, NoiseAxes, SimdLevel, ANY_CONTROLLER};
use crate::math::Lanes;
use crate::step::{StepConstants, StepNoise};

impl_lane_soa!(PlanarState);

/// A planar batch's constants in lanes.
pub struct PlanarLanes {
    models: LaneArray<PlanarModel<Lanes>>,
    /// Not under the direct controller.
    gains: Option<LaneArray<PlanarGains<Lanes>>>,
    refs: LaneArray<PlanarReference<Lanes>>,
}

/// What the step reads of a 16-drone planar group's constants.
pub struct PlanarGroup<'a> {
    model: &'a PlanarModel<Lanes>,
    controller: PlanarController<'a, Lanes>,
    setpoint: &'a PlanarReference<Lanes>,
}

/// The gains in lanes; the builder rejects LQR, and only the direct controller reads none.
fn planar_lane_gains(c: &PlanarConstants, config: &SimConfig, drones: usize) -> Option<LaneArray<PlanarGains<Lanes>>> {
    (config.controller != ControllerKind::Direct)
        .then(|| LaneArray::build(c.gains.len(), drones, |idx| PlanarGains::gather(&c.gains, idx)))
}

impl CpuVehicle for Planar {
    type LaneConstants = PlanarLanes;
    type Group<'a> = PlanarGroup<'a>;
    type Reference = PlanarReference<Lanes>;
    type Target = [Lanes; 2];
    const NOISE_AXES: NoiseAxes = NoiseAxes::PLANAR;

    fn lane_constants(c: &PlanarConstants, config: &SimConfig, drones: usize) -> PlanarLanes {
        PlanarLanes {
            models: LaneArray::build(c.models.len(), drones, |idx| PlanarModel::gather(&c.models, idx)),
            gains: planar_lane_gains(c, config, drones),
            refs: LaneArray::build(c.refs.len(), drones, |idx| PlanarReference::gather(&c.refs, idx)),
        }
    }

    /// Only the arrays that changed (models, gains, references: the constants' order), so
    /// that references set every env step do not gather per-drone models again.
    fn update_lane_constants(
        l: &mut PlanarLanes,
        c: &PlanarConstants,
        config: &SimConfig,
        drones: usize,
        changed: &[bool],
    ) {
        let at = |k: usize| changed.get(k).copied().unwrap_or(true);
        if at(0) {
            l.models = LaneArray::build(c.models.len(), drones, |idx| PlanarModel::gather(&c.models, idx));
        }
        if at(1) {
            l.gains = planar_lane_gains(c, config, drones);
        }
        if at(2) {
            l.refs = LaneArray::build(c.refs.len(), drones, |idx| PlanarReference::gather(&c.refs, idx));
        }
    }

    #[inline(always)]
    fn group<'a, const C: u8>(l: &'a PlanarLanes, config: &SimConfig, start: usize) -> PlanarGroup<'a> {
        let kind = if C == ANY_CONTROLLER { config.controller as u8 } else { C };
        let controller = match (&l.gains, kind) {
            (Some(g), k) if k == ControllerKind::Cascaded as u8 => PlanarController::Cascaded(g.at(start)),
            (Some(g), k) if k == ControllerKind::Rate as u8 => PlanarController::Rate(g.at(start)),
            _ => PlanarController::Direct,
        };
        PlanarGroup { model: l.models.at(start), controller, setpoint: l.refs.at(start) }
    }

    #[inline(always)]
    fn setpoint(group: &PlanarGroup<'_>) -> PlanarReference<Lanes> {
        *group.setpoint
    }

    #[inline(always)]
    fn target(reference: &PlanarReference<Lanes>) -> [Lanes; 2] {
        reference.pos
    }

    #[inline(always)]
    fn trajectory_target([x, y, _]: [Lanes; 3]) -> [Lanes; 2] {
        [x, y]
    }

    #[inline(always)]
    fn trajectory_reference(sample: &LaneSample, _: &PlanarReference<Lanes>, _: bool) -> PlanarReference<Lanes> {
        planar_trajectory_reference(&sample.lanes())
    }

    fn advance(simd: SimdLevel, batch: &mut Batch<Self>, cache: &mut LaneCache<Self>, steps: u32) {
        crate::cpu::run(simd, batch, cache, steps)
    }

    #[inline(always)]
    fn step(
        state: &mut PlanarState<Lanes>,
        metrics: &mut Metrics<Lanes>,
        status: &mut Lanes,
        group: &PlanarGroup<'_>,
        reference: &PlanarReference<Lanes>,
        target_after: [Lanes; 2],
        noise: &StepNoise<Lanes>,
        k: &StepConstants<Lanes>,
        run_controller: bool,
        time_after: Lanes,
    ) {
        planar_step(
            state,
            metrics,
            status,
            group.model,
            group.controller,
            reference,
            target_after,
            noise,
            k,
            run_controller,
            time_after,
        );
    }
}
