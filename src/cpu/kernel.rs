//! The step loop every vehicle shares on the CPU: per lane group of `W` drones (the lanes
//! of one register of the dispatched instruction set), take the group's per-drone
//! constants, then for every requested step sample the trajectory (on control steps, and
//! its position at the end of the step for the metrics), draw the noise, and run the
//! vehicle's step. [`CpuVehicle`] is what a vehicle supplies.
//!
//! The constants are laid out in lanes once per constants version ([`LaneCache`]: each
//! array one shared `W`-lane struct, or one per `W` drones), so that a call — a learning
//! loop's `step(1)` included — reads them in place instead of gathering `W` drones'
//! structs field by field.

use super::chunks::{advance_chunks, GroupKernel, LaneSoa};
use super::trajectory::{LaneSample, LaneTrajectory};
use super::{draw_noise, NoiseAxes, SimdLevel};
#[cfg(target_arch = "x86_64")]
use super::{AVX2_LANES, AVX2_SMALL_LANES, AVX512_LANES, AVX512_SMALL_LANES};
use crate::batch::{Batch, BatchVehicle, ControllerKind, Metrics, SimConfig, TrajTables};
#[cfg(target_arch = "x86_64")]
use crate::math::simd;
use crate::math::{LaneIndex, LaneReal, Lanes, Real};
use crate::model::Integrator;
use crate::rng::drone_key_lanes;
use crate::step::{StepConstants, StepNoise};
use rayon::prelude::*;
use std::any::Any;

/// The controller-kind parameter of the step loop that reads the batch's kind at run
/// time (any other value is a `ControllerKind as u8` fixed at compile time).
pub const ANY_CONTROLLER: u8 = u8::MAX;

/// A vehicle the CPU backend can advance: its state loads into [`Lanes`] (`W` drones at
/// a time, `W` the lanes of the dispatched instruction set's registers), and it says how
/// to gather a group's constants and step it.
///
/// Every method is called inside the chunk loop, which is compiled once per instruction
/// set: implementations must be `#[inline(always)]`.
pub trait CpuVehicle: BatchVehicle<State: LaneSoa> {
    /// The per-drone constants in lanes ([`LaneArray`]s of the constant structs over
    /// [`Lanes<W>`]), for the batch's controller kind.
    type LaneConstants<const W: usize>: Send + Sync + 'static;
    /// What the step reads of one group's constants (references into the
    /// [`CpuVehicle::LaneConstants`]).
    type Group<'a, const W: usize>;
    /// The reference the controller tracks, for `W` drones.
    type Reference<const W: usize>: Copy;
    /// What the controller reads of a reference, for `W` drones: the vehicle's work on a
    /// reference that does not change from one step to the next (the feed-forward terms
    /// the batch switches off, the terms a group can skip).
    type ControlReference<const W: usize>: Copy;
    /// The reference position the metrics compare with, for `W` drones.
    type Target<const W: usize>: Copy;
    /// The noise components the vehicle draws.
    const NOISE_AXES: NoiseAxes;
    /// Whether RK4 steps in lane groups of one register per value on the AVX2 path
    /// ([`AVX2_SMALL_LANES`](super::AVX2_SMALL_LANES)) rather than two
    /// ([`AVX2_LANES`](super::AVX2_LANES)): measured per vehicle, true where RK4's stages
    /// keep more values alive than two-register values leave room for.
    const AVX2_RK4_ONE_REGISTER: bool;

    /// Lays out `constants` in lanes for a batch of `drones` drones under
    /// `config.controller` (only the running controller's gains need to be there).
    fn lane_constants<const W: usize>(
        constants: &Self::Constants,
        config: &SimConfig,
        drones: usize,
    ) -> Self::LaneConstants<W>;
    /// Lays out again only the constant arrays marked in `changed` (indexed like
    /// `Versions::constants`), e.g. the references a learning loop sets every step while
    /// per-drone models stay; the controller kind and the batch size are unchanged. The
    /// default lays out everything.
    fn update_lane_constants<const W: usize>(
        lanes: &mut Self::LaneConstants<W>,
        constants: &Self::Constants,
        config: &SimConfig,
        drones: usize,
        changed: &[bool],
    ) {
        let _ = changed;
        *lanes = Self::lane_constants(constants, config, drones);
    }
    /// The constants of the drones `start .. start + W` (`start` a multiple of `W`) for
    /// controller kind `C` (`ControllerKind as u8`, or [`ANY_CONTROLLER`]:
    /// `config.controller`).
    fn group<'a, const C: u8, const W: usize>(
        lanes: &'a Self::LaneConstants<W>,
        config: &SimConfig,
        start: usize,
    ) -> Self::Group<'a, W>;
    /// The group's setpoints.
    fn setpoint<const W: usize>(group: &Self::Group<'_, W>) -> Self::Reference<W>;
    /// The target of a reference (its position).
    fn target<const W: usize>(reference: &Self::Reference<W>) -> Self::Target<W>;
    /// The target of a trajectory position (x, y, z).
    fn trajectory_target<const W: usize>(position: [Lanes<W>; 3]) -> Self::Target<W>;
    /// The reference of a trajectory sample; `any_yaw` is false when no trajectory of
    /// the batch has a yaw profile.
    fn trajectory_reference<const W: usize>(
        sample: &LaneSample<W>,
        setpoint: &Self::Reference<W>,
        any_yaw: bool,
    ) -> Self::Reference<W>;
    /// What the group's controller reads of `reference`, built when the reference
    /// changes (once per call for a setpoint, on each control step along a trajectory)
    /// and computed on `R`, as [`CpuVehicle::step`] is.
    fn control_reference<const W: usize, R: LaneReal<W>>(
        group: &Self::Group<'_, W>,
        reference: &Self::Reference<W>,
        k: &StepConstants<Lanes<W>>,
    ) -> Self::ControlReference<W>;
    /// Advances every drone of `batch` by `steps` steps: [`run`]`::<Self>`, written in the
    /// vehicle's impl so that the step loop is compiled once, in this crate, rather than
    /// in every crate that steps a batch.
    fn advance(simd: SimdLevel, batch: &mut Batch<Self>, cache: &mut LaneCache<Self>, steps: u32);
    /// One physics step of the group (see `crate::step::step_drone` for the arguments),
    /// computed on `R`: the [`Lanes`] reinterpreted as the registers of the instruction
    /// set the chunk loop was dispatched to.
    #[allow(clippy::too_many_arguments)]
    fn step<const W: usize, R: LaneReal<W>>(
        state: &mut <Self::State as LaneSoa>::Group<W>,
        metrics: &mut Metrics<Lanes<W>>,
        status: &mut Lanes<W>,
        group: &Self::Group<'_, W>,
        reference: &Self::ControlReference<W>,
        target_after: Self::Target<W>,
        noise: &StepNoise<Lanes<W>>,
        k: &StepConstants<Lanes<W>>,
        run_controller: bool,
        time_after: Lanes<W>,
    );
}

/// One per-drone constant array in lanes: the shared value broadcast to `W` lanes, or
/// one `W`-lane struct per `W` drones (lanes past the end repeating the last drone).
#[derive(Clone, Debug)]
pub enum LaneArray<T, const W: usize> {
    /// Every drone reads this one.
    Shared(T),
    /// Group `g` (drones `W g .. W g + W`) reads element `g`; never empty.
    PerGroup(Vec<T>),
}

impl<T: Send, const W: usize> LaneArray<T, W> {
    /// The array of `len` values (1 = shared, else one per drone) of a batch of `drones`
    /// drones, `gather(idx)` giving the `W`-lane struct of the drones `idx` names.
    pub fn build(len: usize, drones: usize, gather: impl Fn(&LaneIndex<W>) -> T + Sync) -> Self {
        let groups = drones.div_ceil(W);
        if len <= 1 || groups == 0 {
            LaneArray::Shared(gather(&LaneIndex::new(0, len)))
        } else {
            LaneArray::PerGroup((0..groups).into_par_iter().map(|g| gather(&LaneIndex::new(g * W, len))).collect())
        }
    }

    /// [`LaneArray::build`] into `self`, as the host's per-step edits (a learning loop's
    /// references) need it: a per-group array of as many groups is filled in place, in
    /// tasks of 1 024 drones on the calling thread first (a fresh array
    /// of a few hundred KiB a call is a fresh memory mapping, page faults and all, and
    /// a parallel collect puts the caller to sleep until the pool is done).
    pub fn rebuild(&mut self, len: usize, drones: usize, gather: impl Fn(&LaneIndex<W>) -> T + Sync) {
        let groups = drones.div_ceil(W);
        match self {
            LaneArray::PerGroup(v) if len > 1 && v.len() == groups => {
                let per_task = (REBUILD_DRONES / W).max(1);
                let slots = super::chunks::SharedMut::new(v);
                super::pool::caller_first(groups.div_ceil(per_task), drones >= REBUILD_SHARED_DRONES, |t| {
                    let first = t * per_task;
                    // SAFETY: task `t` takes groups `first..first + per_task`, and each
                    // task index is handed out once.
                    let part = unsafe { slots.range(first, per_task) };
                    for (k, slot) in part.iter_mut().enumerate() {
                        *slot = gather(&LaneIndex::new((first + k) * W, len));
                    }
                });
            }
            _ => *self = Self::build(len, drones, gather),
        }
    }

    /// The struct of the group that starts at drone `start`.
    #[inline(always)]
    pub fn at(&self, start: usize) -> &T {
        match self {
            LaneArray::Shared(t) => t,
            LaneArray::PerGroup(v) => &v[(start / W).min(v.len().saturating_sub(1))],
        }
    }
}

/// Drones per task of [`LaneArray::rebuild`].
const REBUILD_DRONES: usize = 1024;
/// From this many drones [`LaneArray::rebuild`] is shared with the pool's other threads.
const REBUILD_SHARED_DRONES: usize = 2048;

/// What a [`LaneCache`]'s lanes were laid out for: the constants' versions, the
/// controller kind, the batch size and the lane count.
type CacheKey = (Vec<u64>, ControllerKind, usize, usize);

/// A batch's constants in lanes, rebuilt when the host changes a constant array (its
/// version moves), the controller kind or the lane count.
pub struct LaneCache<V: CpuVehicle> {
    key: Option<CacheKey>,
    /// A `V::LaneConstants<W>` for the `W` of the key.
    lanes: Option<Box<dyn Any + Send + Sync>>,
    vehicle: std::marker::PhantomData<fn() -> V>,
}

impl<V: CpuVehicle> Default for LaneCache<V> {
    fn default() -> Self {
        LaneCache { key: None, lanes: None, vehicle: std::marker::PhantomData }
    }
}

impl<V: CpuVehicle> std::fmt::Debug for LaneCache<V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaneCache").field("versions", &self.key).finish_non_exhaustive()
    }
}

impl<V: CpuVehicle> LaneCache<V> {
    /// The lanes of `batch`'s constants, taken out of the cache for one call (hand them
    /// back with [`LaneCache::put`]): laid out again when the controller kind, the batch
    /// size or the lane count changed, only the changed arrays when just some versions
    /// moved.
    fn take<const W: usize>(&mut self, batch: &Batch<V>) -> Box<V::LaneConstants<W>> {
        let versions = &batch.versions.constants;
        let (controller, drones) = (batch.config.controller, batch.drones);
        let kept = self.lanes.take().and_then(|b| b.downcast::<V::LaneConstants<W>>().ok());
        // The key is compared in place and copied only when it moved: no allocation in a
        // call that finds the lanes as it left them.
        match (&mut self.key, kept) {
            (Some(key), Some(mut lanes)) if key.1 == controller && key.2 == drones && key.3 == W => {
                if key.0 != *versions {
                    let changed: Vec<bool> = key.0.iter().zip(versions).map(|(a, b)| a != b).collect();
                    V::update_lane_constants(&mut lanes, &batch.constants, &batch.config, drones, &changed);
                    key.0.clone_from(versions);
                }
                lanes
            }
            _ => {
                self.key = Some((versions.clone(), controller, drones, W));
                Box::new(V::lane_constants::<W>(&batch.constants, &batch.config, drones))
            }
        }
    }

    /// Keeps the lanes [`LaneCache::take`] gave for the next call.
    fn put<const W: usize>(&mut self, lanes: Box<V::LaneConstants<W>>) {
        self.lanes = Some(lanes);
    }
}

/// Drones per lane group for a batch of `drones` of vehicle `V` stepped with `integrator`
/// on `simd`: [`SimdLevel::lanes_for`], except RK4 on the AVX2 path for a vehicle with
/// [`CpuVehicle::AVX2_RK4_ONE_REGISTER`], which steps in groups of one register whatever
/// the batch.
pub fn group_lanes<V: CpuVehicle>(simd: SimdLevel, drones: usize, integrator: Integrator) -> usize {
    match simd.lanes_for(drones) {
        #[cfg(target_arch = "x86_64")]
        AVX2_LANES if simd == SimdLevel::Avx2 && V::AVX2_RK4_ONE_REGISTER && integrator == Integrator::Rk4 => {
            AVX2_SMALL_LANES
        }
        lanes => lanes,
    }
}

/// Advances every drone of `batch` by `steps` steps (the body of every vehicle's
/// [`CpuVehicle::advance`]), in lane groups of [`group_lanes`] (4 or 8 for a small batch
/// on AVX2 and AVX-512, 8 for the quadrotor's RK4 on AVX2, 16 for a batch of 9–16 drones
/// on AVX-512). The cascaded controller gets a step loop of its own; the other kinds share
/// one that reads the batch's kind at run time ([`ANY_CONTROLLER`]). Which kinds get their own loop is
/// measured, not reasoned (quadrotor, RK4, 65 536 drones, AVX-512, drone-steps/s): the
/// cascaded controller's own loop is 8.0–8.3e7 against 7.0–7.3e7 in the shared one (the
/// LQR's inlined flatness map next to it costs it that much), while the LQR (5.0–5.9e7
/// vs 6.5–6.9e7) and direct control (0.8e8 vs 1.15e8) are faster in the shared one.
pub fn run<V: CpuVehicle>(simd: SimdLevel, batch: &mut Batch<V>, cache: &mut LaneCache<V>, steps: u32) {
    match (simd, group_lanes::<V>(simd, batch.drones, batch.config.integrator)) {
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx512, AVX512_LANES) => {
            run_lanes::<V, AVX512_LANES, { SimdLevel::Avx512 as u8 }, simd::F32x16x2>(batch, cache, steps)
        }
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx512, AVX512_SMALL_LANES) => {
            run_lanes::<V, AVX512_SMALL_LANES, { SimdLevel::Avx512 as u8 }, simd::F32x16>(batch, cache, steps)
        }
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx2, AVX2_LANES) => {
            run_lanes::<V, AVX2_LANES, { SimdLevel::Avx2 as u8 }, simd::F32x8x2>(batch, cache, steps)
        }
        // A learning loop's handful of drones would fill a wide group mostly with
        // padding: it steps in one 8-lane group of `ymm` registers, or in 4-lane groups
        // of `xmm` registers, with FMA (the same bits: every FMA register type computes
        // the same operations). On AVX-512 these narrow groups run in the AVX-512 chunk
        // loop: its 32 vector registers (16 under AVX2) hold more of a single drone's
        // step, whose time is the latency of its dependency chain, not its lanes' work
        // (N = 1, Zen 5: 10 % more drone-steps/s than in the AVX2 loop).
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx512, AVX2_SMALL_LANES) => {
            run_lanes::<V, AVX2_SMALL_LANES, { SimdLevel::Avx512 as u8 }, simd::F32x8>(batch, cache, steps)
        }
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx2, AVX2_SMALL_LANES) => {
            run_lanes::<V, AVX2_SMALL_LANES, { SimdLevel::Avx2 as u8 }, simd::F32x8>(batch, cache, steps)
        }
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx512, super::PORTABLE_LANES) => {
            run_lanes::<V, { super::PORTABLE_LANES }, { SimdLevel::Avx512 as u8 }, simd::F32x4Fma>(batch, cache, steps)
        }
        #[cfg(target_arch = "x86_64")]
        (SimdLevel::Avx2, super::PORTABLE_LANES) => {
            run_lanes::<V, { super::PORTABLE_LANES }, { SimdLevel::Avx2 as u8 }, simd::F32x4Fma>(batch, cache, steps)
        }
        _ => run_lanes::<V, { super::PORTABLE_LANES }, { SimdLevel::Portable as u8 }, PortableRegisters>(
            batch, cache, steps,
        ),
    }
    batch.step += steps as u64;
}

/// The register type of the baseline level's 4 lanes: SSE2 on x86-64, the lane loops
/// elsewhere.
#[cfg(target_arch = "x86_64")]
type PortableRegisters = simd::F32x4;
#[cfg(not(target_arch = "x86_64"))]
type PortableRegisters = Lanes<{ super::PORTABLE_LANES }>;

/// [`run`] with groups of `W` lanes on instruction set `S` (a [`SimdLevel`] as `u8`),
/// stepped on its register type `R`. A register type may only be used with the level
/// whose instruction set it needs: `R`'s values exist only inside the chunk loop
/// compiled for `S`, which runs only where `S` was detected.
fn run_lanes<V: CpuVehicle, const W: usize, const S: u8, R: LaneReal<W>>(
    batch: &mut Batch<V>,
    cache: &mut LaneCache<V>,
    steps: u32,
) {
    let lanes = cache.take::<W>(batch);
    match batch.config.controller {
        ControllerKind::Cascaded => {
            advance_with::<V, { ControllerKind::Cascaded as u8 }, W, S, R>(batch, &lanes, steps)
        }
        ControllerKind::Lqr | ControllerKind::Direct | ControllerKind::Rate => {
            advance_with::<V, ANY_CONTROLLER, W, S, R>(batch, &lanes, steps)
        }
    }
    cache.put(lanes);
}

/// [`run`] with the step loop for controller kind `C`, `W` lanes, instruction set `S`,
/// register type `R`.
fn advance_with<V: CpuVehicle, const C: u8, const W: usize, const S: u8, R: LaneReal<W>>(
    batch: &mut Batch<V>,
    lanes: &V::LaneConstants<W>,
    steps: u32,
) {
    let kernel = StepLoop::<V, C, W, R> {
        lanes,
        traj: &batch.traj,
        traj_any_yaw: batch.traj.headers.iter().any(|h| h.has_yaw != 0),
        id_offset: batch.id_offset,
        k: StepConstants::new(&batch.config),
        first_step: batch.step,
        steps,
        config: batch.config,
        dt: batch.config.dt as f64,
        calm: StepNoise::zero(),
        registers: std::marker::PhantomData,
    };
    advance_chunks::<_, W, S>(&kernel, &mut batch.state, &mut batch.metrics, &mut batch.status);
}

/// What the step loop of one call reads.
struct StepLoop<'a, V: CpuVehicle, const C: u8, const W: usize, R> {
    lanes: &'a V::LaneConstants<W>,
    traj: &'a TrajTables,
    traj_any_yaw: bool,
    id_offset: u32,
    k: StepConstants<Lanes<W>>,
    first_step: u64,
    steps: u32,
    config: SimConfig,
    dt: f64,
    /// The noise of a batch without random disturbances, made once per call (not per
    /// lane group).
    calm: StepNoise<Lanes<W>>,
    /// The register type the step runs on.
    registers: std::marker::PhantomData<fn() -> R>,
}

impl<V: CpuVehicle, const C: u8, const W: usize, R: LaneReal<W>> GroupKernel<W> for StepLoop<'_, V, C, W, R> {
    type State = V::State;

    fn steps(&self) -> u32 {
        self.steps
    }

    /// Gathers the group's per-drone constants once, then runs every step.
    #[inline(always)]
    fn run_group(
        &self,
        start: usize,
        state: &mut <V::State as LaneSoa>::Group<W>,
        metrics: &mut Metrics<Lanes<W>>,
        status: &mut Lanes<W>,
    ) {
        let sh = self;
        let group = V::group::<C, W>(sh.lanes, &sh.config, start);
        let setpoint = V::setpoint(&group);
        let mut traj =
            (!sh.traj.headers.is_empty()).then(|| LaneTrajectory::<W>::new(&sh.traj.headers, &sh.traj.segments, start));
        let keys = (sh.k.gust || sh.k.impulses).then(|| {
            let ids = std::array::from_fn(|l| sh.id_offset.wrapping_add((start + l) as u32));
            drone_key_lanes(sh.config.disturbance.seed, &ids)
        });
        let mut reference = V::control_reference::<W, R>(&group, &setpoint, &sh.k);
        for s in 0..sh.steps as u64 {
            let step = sh.first_step + s;
            let time_after = Lanes::<W>::splat((step + 1) as f64 * sh.dt);
            let run_controller = sh.config.is_control_step(step);
            let target_after = match &mut traj {
                None => V::target(&setpoint),
                Some(tr) => {
                    if run_controller {
                        let sample = tr.sample((step as f64 * sh.dt) as f32);
                        let r = V::trajectory_reference(&sample, &setpoint, sh.traj_any_yaw);
                        reference = V::control_reference::<W, R>(&group, &r, &sh.k);
                    }
                    V::trajectory_target(tr.position(((step + 1) as f64 * sh.dt) as f32))
                }
            };
            let drawn;
            let noise = match &keys {
                None => &sh.calm,
                Some(keys) => {
                    drawn = draw_noise(keys, step as u32, &sh.k, V::NOISE_AXES);
                    &drawn
                }
            };
            V::step::<W, R>(
                state,
                metrics,
                status,
                &group,
                &reference,
                target_after,
                noise,
                &sh.k,
                run_controller,
                time_after,
            );
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The gather of group `g` of `values` (1 shared or one per drone), lane by lane.
    fn expected(values: &[f32], g: usize) -> [f32; 4] {
        std::array::from_fn(|l| values[if values.len() == 1 { 0 } else { (4 * g + l).min(values.len() - 1) }])
    }

    fn gather(v: &[f32]) -> impl Fn(&LaneIndex<4>) -> Lanes<4> + Sync + '_ {
        move |idx| idx.gather(v, |x| *x)
    }

    fn groups(a: &LaneArray<Lanes<4>, 4>, drones: usize) -> Vec<[f32; 4]> {
        (0..drones.div_ceil(4)).map(|g| a.at(4 * g).0).collect()
    }

    /// Laid out again in place (new values, same shape), from shared to per drone and
    /// back, and for another batch size: every group holds what a fresh build holds.
    #[test]
    fn lane_arrays_rebuild_as_fresh_builds() {
        for drones in [3, 9, 4096] {
            let first: Vec<f32> = (0..drones).map(|i| i as f32).collect();
            let second: Vec<f32> = (0..drones).map(|i| 0.5 - i as f32).collect();
            let mut a = LaneArray::<Lanes<4>, 4>::build(drones, drones, gather(&first));
            let before = match &a {
                LaneArray::PerGroup(v) => v.as_ptr(),
                LaneArray::Shared(_) => std::ptr::null(),
            };
            a.rebuild(drones, drones, gather(&second));
            assert!(matches!(&a, LaneArray::PerGroup(v) if v.as_ptr() == before), "{drones}: not in place");
            let want: Vec<[f32; 4]> = (0..drones.div_ceil(4)).map(|g| expected(&second, g)).collect();
            assert_eq!(groups(&a, drones), want, "{drones} drones");
            a.rebuild(1, drones, gather(&[7.0]));
            assert_eq!(groups(&a, drones), vec![[7.0; 4]; drones.div_ceil(4)]);
            a.rebuild(drones, drones, gather(&first));
            let want: Vec<[f32; 4]> = (0..drones.div_ceil(4)).map(|g| expected(&first, g)).collect();
            assert_eq!(groups(&a, drones), want);
            let more: Vec<f32> = (0..drones + 5).map(|i| 2.0 * i as f32).collect();
            a.rebuild(more.len(), more.len(), gather(&more));
            let want: Vec<[f32; 4]> = (0..more.len().div_ceil(4)).map(|g| expected(&more, g)).collect();
            assert_eq!(groups(&a, more.len()), want);
        }
    }
}
