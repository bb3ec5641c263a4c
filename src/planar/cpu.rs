//! The planar drone on the CPU backend: its constants in lanes, what the shared step
//! loop (`cpu::kernel`: rayon over chunks of 256 drones, AVX-512 / AVX2 / baseline in
//! groups of 16 / 16 (8 or 4 for a small batch) / 4 lanes, trajectory sampling and noise
//! draws) reads for a group, and the step it runs ([`planar_step`] on the level's
//! register type, its [`Lanes`] reinterpreted). Trajectories are flown by their x and y
//! axes.
//!
//! Results are bit-identical whatever the thread count and instruction set (no operation
//! is fused, and each drone's arithmetic does not depend on the split), and each lane
//! gets the bits of [`planar_step`] on `f32` for that drone.

use super::sim::{planar_trajectory_reference, Planar, PlanarConstants};
use super::{planar_step, PlanarController, PlanarGains, PlanarModel, PlanarReference, PlanarState};
use crate::batch::{Batch, ControllerKind, Metrics, SimConfig};
use crate::cpu::{impl_lane_soa, CpuVehicle, LaneArray, LaneCache, LaneSample, NoiseAxes, SimdLevel, ANY_CONTROLLER};
use crate::math::{recast, recast_mut, LaneReal, Lanes};
use crate::step::{StepConstants, StepNoise};

impl_lane_soa!(PlanarState);

/// A planar batch's constants in lanes.
pub struct PlanarLanes<const W: usize> {
    models: LaneArray<PlanarModel<Lanes<W>>, W>,
    /// Not under the direct controller.
    gains: Option<LaneArray<PlanarGains<Lanes<W>>, W>>,
    refs: LaneArray<PlanarReference<Lanes<W>>, W>,
}

/// What the step reads of a planar lane group's constants.
pub struct PlanarGroup<'a, const W: usize> {
    model: &'a PlanarModel<Lanes<W>>,
    controller: PlanarController<'a, Lanes<W>>,
    setpoint: &'a PlanarReference<Lanes<W>>,
}

/// The gains in lanes; the builder rejects LQR, and only the direct controller reads none.
fn planar_lane_gains<const W: usize>(
    c: &PlanarConstants,
    config: &SimConfig,
    drones: usize,
) -> Option<LaneArray<PlanarGains<Lanes<W>>, W>> {
    (config.controller != ControllerKind::Direct)
        .then(|| LaneArray::build(c.gains.len(), drones, |idx| PlanarGains::gather(&c.gains, idx)))
}

impl CpuVehicle for Planar {
    type LaneConstants<const W: usize> = PlanarLanes<W>;
    type Group<'a, const W: usize> = PlanarGroup<'a, W>;
    type Reference<const W: usize> = PlanarReference<Lanes<W>>;
    /// The reference itself: [`planar_step`] applies the feed-forward switches (ten
    /// products) at each control step.
    type ControlReference<const W: usize> = PlanarReference<Lanes<W>>;
    type Target<const W: usize> = [Lanes<W>; 2];
    const NOISE_AXES: NoiseAxes = NoiseAxes::PLANAR;
    // A smaller state: its RK4 ran no faster in one-register groups (Zen 3).
    const AVX2_RK4_ONE_REGISTER: bool = false;

    fn lane_constants<const W: usize>(c: &PlanarConstants, config: &SimConfig, drones: usize) -> PlanarLanes<W> {
        PlanarLanes {
            models: LaneArray::build(c.models.len(), drones, |idx| PlanarModel::gather(&c.models, idx)),
            gains: planar_lane_gains(c, config, drones),
            refs: LaneArray::build(c.refs.len(), drones, |idx| PlanarReference::gather(&c.refs, idx)),
        }
    }

    /// Only the arrays that changed (models, gains, references: the constants' order), so
    /// that references set every env step do not gather per-drone models again.
    fn update_lane_constants<const W: usize>(
        l: &mut PlanarLanes<W>,
        c: &PlanarConstants,
        config: &SimConfig,
        drones: usize,
        changed: &[bool],
    ) {
        let at = |k: usize| changed.get(k).copied().unwrap_or(true);
        if at(0) {
            l.models.rebuild(c.models.len(), drones, |idx| PlanarModel::gather(&c.models, idx));
        }
        if at(1) {
            l.gains = planar_lane_gains(c, config, drones);
        }
        if at(2) {
            l.refs.rebuild(c.refs.len(), drones, |idx| PlanarReference::gather(&c.refs, idx));
        }
    }

    #[inline(always)]
    fn group<'a, const C: u8, const W: usize>(
        l: &'a PlanarLanes<W>,
        config: &SimConfig,
        start: usize,
    ) -> PlanarGroup<'a, W> {
        let kind = if C == ANY_CONTROLLER { config.controller as u8 } else { C };
        let controller = match (&l.gains, kind) {
            (Some(g), k) if k == ControllerKind::Cascaded as u8 => PlanarController::Cascaded(g.at(start)),
            (Some(g), k) if k == ControllerKind::Rate as u8 => PlanarController::Rate(g.at(start)),
            _ => PlanarController::Direct,
        };
        PlanarGroup { model: l.models.at(start), controller, setpoint: l.refs.at(start) }
    }

    #[inline(always)]
    fn setpoint<const W: usize>(group: &PlanarGroup<'_, W>) -> PlanarReference<Lanes<W>> {
        *group.setpoint
    }

    #[inline(always)]
    fn target<const W: usize>(reference: &PlanarReference<Lanes<W>>) -> [Lanes<W>; 2] {
        reference.pos
    }

    #[inline(always)]
    fn trajectory_target<const W: usize>([x, y, _]: [Lanes<W>; 3]) -> [Lanes<W>; 2] {
        [x, y]
    }

    #[inline(always)]
    fn trajectory_reference<const W: usize>(
        sample: &LaneSample<W>,
        _: &PlanarReference<Lanes<W>>,
        _: bool,
    ) -> PlanarReference<Lanes<W>> {
        planar_trajectory_reference(&sample.lanes())
    }

    #[inline(always)]
    fn control_reference<const W: usize, R: LaneReal<W>>(
        _: &PlanarGroup<'_, W>,
        reference: &PlanarReference<Lanes<W>>,
        _: &StepConstants<Lanes<W>>,
    ) -> PlanarReference<Lanes<W>> {
        *reference
    }

    fn advance(simd: SimdLevel, batch: &mut Batch<Self>, cache: &mut LaneCache<Self>, steps: u32) {
        crate::cpu::run(simd, batch, cache, steps)
    }

    #[inline(always)]
    fn step<const W: usize, R: LaneReal<W>>(
        state: &mut PlanarState<Lanes<W>>,
        metrics: &mut Metrics<Lanes<W>>,
        status: &mut Lanes<W>,
        group: &PlanarGroup<'_, W>,
        reference: &PlanarReference<Lanes<W>>,
        target_after: [Lanes<W>; 2],
        noise: &StepNoise<Lanes<W>>,
        k: &StepConstants<Lanes<W>>,
        run_controller: bool,
        time_after: Lanes<W>,
    ) {
        // SAFETY: every argument is a `Lanes<W>`, an array of them or a `#[repr(C)]`
        // struct of such fields (`PlanarState`, `Metrics`, `PlanarModel`, `PlanarGains`,
        // `PlanarReference`, `StepNoise`, `StepConstants`), and the step loop is handed an
        // `R` only in the chunk loop compiled for (and dispatched to) its instruction set.
        unsafe {
            let controller = match group.controller {
                PlanarController::Cascaded(g) => PlanarController::Cascaded(recast(g)),
                PlanarController::Rate(g) => PlanarController::Rate(recast(g)),
                PlanarController::Direct => PlanarController::Direct,
            };
            planar_step::<R>(
                recast_mut(state),
                recast_mut(metrics),
                recast_mut(status),
                recast(group.model),
                controller,
                recast(reference),
                *recast(&target_after),
                recast(noise),
                recast(k),
                run_controller,
                *recast(&time_after),
            );
        }
    }
}
