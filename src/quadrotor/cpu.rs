//! The quadrotor on the CPU backend: its constants in lanes, what the shared step loop
//! (`cpu::kernel`) reads for a lane group, and the step it runs ([`step_drone`] on the
//! level's register type, its [`Lanes`] reinterpreted).

use super::{QuadConstants, Quadrotor};
use crate::batch::{Batch, ControllerKind, Metrics, QuadState, SimConfig};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Reference};
use crate::cpu::{CpuVehicle, LaneArray, LaneCache, LaneSample, NoiseAxes, SimdLevel, ANY_CONTROLLER};
use crate::math::{recast, recast_mut, LaneMask, LaneReal, Lanes, Real};
use crate::model::DroneModel;
use crate::step::{step_drone, trajectory_reference, ControlReference, Controller, StepConstants, StepNoise};

/// A quadrotor batch's constants in groups of `W` lanes.
pub struct QuadLanes<const W: usize> {
    models: LaneArray<DroneModel<Lanes<W>>, W>,
    gains: LaneArray<Gains<Lanes<W>>, W>,
    /// Only under the LQR controller.
    lqr: Option<LaneArray<LqrGain<Lanes<W>>, W>>,
    refs: LaneArray<Reference<Lanes<W>>, W>,
}

/// What the step reads of a lane group's constants.
pub struct QuadGroup<'a, const W: usize> {
    model: &'a DroneModel<Lanes<W>>,
    controller: Controller<'a, Lanes<W>>,
    setpoint: &'a Reference<Lanes<W>>,
}

impl CpuVehicle for Quadrotor {
    type LaneConstants<const W: usize> = QuadLanes<W>;
    type Group<'a, const W: usize> = QuadGroup<'a, W>;
    type Reference<const W: usize> = Reference<Lanes<W>>;
    type ControlReference<const W: usize> = ControlReference<Lanes<W>>;
    type Target<const W: usize> = [Lanes<W>; 3];
    const NOISE_AXES: NoiseAxes = NoiseAxes::QUAD;
    // RK4 keeps about 40 values alive: 1.25–1.3× as fast in one-register groups (Zen 3).
    const AVX2_RK4_ONE_REGISTER: bool = true;

    fn lane_constants<const W: usize>(c: &QuadConstants, config: &SimConfig, drones: usize) -> QuadLanes<W> {
        QuadLanes {
            models: LaneArray::build(c.models.len(), drones, |idx| DroneModel::gather(&c.models, idx)),
            gains: LaneArray::build(c.gains.len(), drones, |idx| Gains::gather(&c.gains, idx)),
            lqr: (config.controller == ControllerKind::Lqr && !c.lqr.is_empty())
                .then(|| LaneArray::build(c.lqr.len(), drones, |idx| LqrGain::gather(&c.lqr, idx))),
            refs: LaneArray::build(c.refs.len(), drones, |idx| Reference::gather(&c.refs, idx)),
        }
    }

    /// Array order: models, gains, references, LQR gains (as in `QuadConstants`' GPU
    /// bindings and `Versions::constants`).
    fn update_lane_constants<const W: usize>(
        l: &mut QuadLanes<W>,
        c: &QuadConstants,
        config: &SimConfig,
        drones: usize,
        changed: &[bool],
    ) {
        let at = |k: usize| changed.get(k).copied().unwrap_or(true);
        if at(0) {
            l.models.rebuild(c.models.len(), drones, |idx| DroneModel::gather(&c.models, idx));
        }
        if at(1) {
            l.gains.rebuild(c.gains.len(), drones, |idx| Gains::gather(&c.gains, idx));
        }
        if at(2) {
            l.refs.rebuild(c.refs.len(), drones, |idx| Reference::gather(&c.refs, idx));
        }
        if at(3) {
            l.lqr = (config.controller == ControllerKind::Lqr && !c.lqr.is_empty())
                .then(|| LaneArray::build(c.lqr.len(), drones, |idx| LqrGain::gather(&c.lqr, idx)));
        }
    }

    #[inline(always)]
    fn group<'a, const C: u8, const W: usize>(
        l: &'a QuadLanes<W>,
        config: &SimConfig,
        start: usize,
    ) -> QuadGroup<'a, W> {
        let kind = if C == ANY_CONTROLLER { config.controller as u8 } else { C };
        let controller = match kind {
            k if k == ControllerKind::Cascaded as u8 => Controller::Cascaded(l.gains.at(start)),
            k if k == ControllerKind::Rate as u8 => Controller::Rate(l.gains.at(start)),
            k if k == ControllerKind::Lqr as u8 => match &l.lqr {
                Some(lqr) => Controller::Lqr(lqr.at(start)),
                None => Controller::Direct,
            },
            _ => Controller::Direct,
        };
        QuadGroup { model: l.models.at(start), controller, setpoint: l.refs.at(start) }
    }

    #[inline(always)]
    fn setpoint<const W: usize>(group: &QuadGroup<'_, W>) -> Reference<Lanes<W>> {
        *group.setpoint
    }

    #[inline(always)]
    fn target<const W: usize>(reference: &Reference<Lanes<W>>) -> [Lanes<W>; 3] {
        reference.pos
    }

    #[inline(always)]
    fn trajectory_target<const W: usize>(position: [Lanes<W>; 3]) -> [Lanes<W>; 3] {
        position
    }

    /// The trajectory's yaw where it has one (the half-angle cosine and sine of a shared
    /// sample taken in `f32`), the setpoint's elsewhere.
    #[inline(always)]
    fn trajectory_reference<const W: usize>(
        sample: &LaneSample<W>,
        setpoint: &Reference<Lanes<W>>,
        any_yaw: bool,
    ) -> Reference<Lanes<W>> {
        match sample {
            LaneSample::Shared(s, has_yaw) => {
                let yaw_cs = has_yaw.then(|| {
                    let (sn, c) = (0.5 * s.yaw).sin_cos();
                    (Lanes::splat(c as f64), Lanes::splat(sn as f64))
                });
                trajectory_reference(&sample.lanes(), LaneMask([*has_yaw; W]), setpoint, yaw_cs)
            }
            LaneSample::PerDrone(s, has_yaw) => {
                let yaw_cs = any_yaw.then(|| {
                    let (sn, c) = (s.yaw * Lanes::splat(0.5)).sin_cos();
                    (c, sn)
                });
                trajectory_reference(s, *has_yaw, setpoint, yaw_cs)
            }
        }
    }

    #[inline(always)]
    fn control_reference<const W: usize, R: LaneReal<W>>(
        group: &QuadGroup<'_, W>,
        reference: &Reference<Lanes<W>>,
        k: &StepConstants<Lanes<W>>,
    ) -> ControlReference<Lanes<W>> {
        // SAFETY: as in `step` (`Reference` and `StepConstants` over `Lanes<W>` read as
        // over `R`, and the result's `Reference<R>` read back as over `Lanes<W>`: the same
        // layout).
        unsafe {
            let c = ControlReference::<R>::new(recast(reference), &on_registers(group.controller), recast(k));
            ControlReference { reference: *recast(&c.reference), terms: c.terms }
        }
    }

    fn advance(simd: SimdLevel, batch: &mut Batch<Self>, cache: &mut LaneCache<Self>, steps: u32) {
        crate::cpu::run(simd, batch, cache, steps)
    }

    #[inline(always)]
    fn step<const W: usize, R: LaneReal<W>>(
        state: &mut QuadState<Lanes<W>>,
        metrics: &mut Metrics<Lanes<W>>,
        status: &mut Lanes<W>,
        group: &QuadGroup<'_, W>,
        reference: &ControlReference<Lanes<W>>,
        target_after: [Lanes<W>; 3],
        noise: &StepNoise<Lanes<W>>,
        k: &StepConstants<Lanes<W>>,
        run_controller: bool,
        time_after: Lanes<W>,
    ) {
        // SAFETY: every recast argument is a `Lanes<W>`, an array of them or a `#[repr(C)]`
        // struct of such fields (`QuadState`, `Metrics`, `DroneModel`, `Gains`, `LqrGain`,
        // `Reference`, `StepNoise`, `StepConstants`), and the step loop is handed an `R`
        // only in the chunk loop compiled for (and dispatched to) its instruction set.
        unsafe {
            let controller = on_registers(group.controller);
            step_drone::<R>(
                recast_mut(state),
                recast_mut(metrics),
                recast_mut(status),
                recast(group.model),
                controller,
                recast(&reference.reference),
                reference.terms,
                *recast(&target_after),
                recast(noise),
                recast(k),
                run_controller,
                *recast(&time_after),
            );
        }
    }
}

/// The controller's gains recast to the register type `R`.
///
/// # Safety
/// As [`recast`]: only inside the chunk loop compiled for `R`'s instruction set.
#[inline(always)]
unsafe fn on_registers<'a, const W: usize, R: LaneReal<W>>(c: Controller<'a, Lanes<W>>) -> Controller<'a, R> {
    // SAFETY: `Gains` and `LqrGain` are `#[repr(C)]` structs of `Lanes<W>` fields.
    unsafe {
        match c {
            Controller::Cascaded(g) => Controller::Cascaded(recast(g)),
            Controller::Lqr(g) => Controller::Lqr(recast(g)),
            Controller::Rate(g) => Controller::Rate(recast(g)),
            Controller::Direct => Controller::Direct,
        }
    }
}
