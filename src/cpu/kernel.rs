//! The step loop every vehicle shares on the CPU: per 16-drone group, take the group's
//! per-drone constants, then for every requested step sample the trajectory (on control
//! steps, and its position at the end of the step for the metrics), draw the noise, and
//! run the vehicle's step. [`CpuVehicle`] is what a vehicle supplies.
//!
//! The constants are laid out in lanes once per constants version ([`LaneCache`]: each
//! array one shared 16-lane struct, or one per 16 drones), so that a call — a learning
//! loop's `step(1)` included — reads them in place instead of gathering 16 drones'
//! structs field by field.

use super::chunks::{advance_chunks, GroupKernel, LaneSoa};
use super::trajectory::{LaneSample, LaneTrajectory};
use super::{draw_noise, NoiseAxes, SimdLevel};
use crate::batch::{Batch, BatchVehicle, ControllerKind, Metrics, SimConfig, TrajTables};
use crate::math::{LaneIndex, Lanes, Real, LANES};
use crate::rng::drone_key_lanes;
use crate::step::{StepConstants, StepNoise};
use rayon::prelude::*;

/// The controller-kind parameter of the step loop that reads the batch's kind at run
/// time (any other value is a `ControllerKind as u8` fixed at compile time).
pub const ANY_CONTROLLER: u8 = u8::MAX;

/// A vehicle the CPU backend can advance: its state loads into [`Lanes`] (16 drones at
/// a time), and it says how to gather a group's constants and step it.
///
/// Every method is called inside the chunk loop, which is compiled once per instruction
/// set: implementations must be `#[inline(always)]`.
pub trait CpuVehicle: BatchVehicle<State: LaneSoa> {
    /// The per-drone constants in lanes ([`LaneArray`]s of the constant structs over
    /// [`Lanes`]), for the batch's controller kind.
    type LaneConstants: Send + Sync;
    /// What the step reads of one 16-drone group's constants (references into the
    /// [`CpuVehicle::LaneConstants`]).
    type Group<'a>;
    /// The reference the controller tracks, for 16 drones.
    type Reference: Copy;
    /// The reference position the metrics compare with, for 16 drones.
    type Target: Copy;
    /// The noise components the vehicle draws.
    const NOISE_AXES: NoiseAxes;

    /// Lays out `constants` in lanes for a batch of `drones` drones under
    /// `config.controller` (only the running controller's gains need to be there).
    fn lane_constants(constants: &Self::Constants, config: &SimConfig, drones: usize) -> Self::LaneConstants;
    /// Lays out again only the constant arrays marked in `changed` (indexed like
    /// `Versions::constants`), e.g. the references a learning loop sets every step while
    /// per-drone models stay; the controller kind and the batch size are unchanged. The
    /// default lays out everything.
    fn update_lane_constants(
        lanes: &mut Self::LaneConstants,
        constants: &Self::Constants,
        config: &SimConfig,
        drones: usize,
        changed: &[bool],
    ) {
        let _ = changed;
        *lanes = Self::lane_constants(constants, config, drones);
    }
    /// The constants of the drones `start .. start + 16` (`start` a multiple of 16) for
    /// controller kind `C` (`ControllerKind as u8`, or [`ANY_CONTROLLER`]:
    /// `config.controller`).
    fn group<'a, const C: u8>(lanes: &'a Self::LaneConstants, config: &SimConfig, start: usize) -> Self::Group<'a>;
    /// The group's setpoints.
    fn setpoint(group: &Self::Group<'_>) -> Self::Reference;
    /// The target of a reference (its position).
    fn target(reference: &Self::Reference) -> Self::Target;
    /// The target of a trajectory position (x, y, z).
    fn trajectory_target(position: [Lanes; 3]) -> Self::Target;
    /// The reference of a trajectory sample; `any_yaw` is false when no trajectory of
    /// the batch has a yaw profile.
    fn trajectory_reference(sample: &LaneSample, setpoint: &Self::Reference, any_yaw: bool) -> Self::Reference;
    /// Advances every drone of `batch` by `steps` steps: [`run`]`::<Self>`, written in the
    /// vehicle's impl so that the step loop is compiled once, in this crate, rather than
    /// in every crate that steps a batch.
    fn advance(simd: SimdLevel, batch: &mut Batch<Self>, cache: &mut LaneCache<Self>, steps: u32);
    /// One physics step of the group (see `crate::step::step_drone` for the arguments).
    #[allow(clippy::too_many_arguments)]
    fn step(
        state: &mut <Self::State as LaneSoa>::Group,
        metrics: &mut Metrics<Lanes>,
        status: &mut Lanes,
        group: &Self::Group<'_>,
        reference: &Self::Reference,
        target_after: Self::Target,
        noise: &StepNoise<Lanes>,
        k: &StepConstants<Lanes>,
        run_controller: bool,
        time_after: Lanes,
    );
}

/// One per-drone constant array in lanes: the shared value broadcast to 16 lanes, or one
/// 16-lane struct per 16 drones (lanes past the end repeating the last drone).
#[derive(Clone, Debug)]
pub enum LaneArray<T> {
    /// Every drone reads this one.
    Shared(T),
    /// Group `g` (drones `16 g .. 16 g + 16`) reads element `g`; never empty.
    PerGroup(Vec<T>),
}

impl<T: Send> LaneArray<T> {
    /// The array of `len` values (1 = shared, else one per drone) of a batch of `drones`
    /// drones, `gather(idx)` giving the 16-lane struct of the drones `idx` names.
    pub fn build(len: usize, drones: usize, gather: impl Fn(&LaneIndex) -> T + Sync) -> Self {
        let groups = drones.div_ceil(LANES);
        if len <= 1 || groups == 0 {
            LaneArray::Shared(gather(&LaneIndex::new(0, len)))
        } else {
            LaneArray::PerGroup((0..groups).into_par_iter().map(|g| gather(&LaneIndex::new(g * LANES, len))).collect())
        }
    }

    /// The struct of the group that starts at drone `start`.
    #[inline(always)]
    pub fn at(&self, start: usize) -> &T {
        match self {
            LaneArray::Shared(t) => t,
            LaneArray::PerGroup(v) => &v[(start / LANES).min(v.len().saturating_sub(1))],
        }
    }
}

/// A batch's constants in lanes, rebuilt when the host changes a constant array (its
/// version moves) or the controller kind.
pub struct LaneCache<V: CpuVehicle> {
    key: Option<(Vec<u64>, ControllerKind, usize)>,
    lanes: Option<V::LaneConstants>,
}

impl<V: CpuVehicle> Default for LaneCache<V> {
    fn default() -> Self {
        LaneCache { key: None, lanes: None }
    }
}

impl<V: CpuVehicle> std::fmt::Debug for LaneCache<V> {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaneCache").field("versions", &self.key).finish_non_exhaustive()
    }
}

impl<V: CpuVehicle> LaneCache<V> {
    /// The lanes of `batch`'s constants: laid out again when the controller kind or the
    /// batch size changed, only the changed arrays when just some versions moved.
    fn lanes(&mut self, batch: &Batch<V>) -> &V::LaneConstants {
        let key = (batch.versions.constants.clone(), batch.config.controller, batch.drones);
        match (&self.key, &mut self.lanes) {
            (Some(old), Some(lanes)) if old.1 == key.1 && old.2 == key.2 => {
                if old.0 != key.0 {
                    let changed: Vec<bool> = old.0.iter().zip(&key.0).map(|(a, b)| a != b).collect();
                    V::update_lane_constants(lanes, &batch.constants, &batch.config, batch.drones, &changed);
                }
            }
            _ => self.lanes = Some(V::lane_constants(&batch.constants, &batch.config, batch.drones)),
        }
        self.key = Some(key);
        self.lanes.as_ref().expect("laid out above")
    }
}

/// Advances every drone of `batch` by `steps` steps (the body of every vehicle's
/// [`CpuVehicle::advance`]). The cascaded controller gets a step loop of its own; the
/// other kinds share one that reads the batch's kind at run time ([`ANY_CONTROLLER`]).
/// Which kinds get their own loop is measured, not reasoned (quadrotor, RK4, 65 536
/// drones, AVX-512, drone-steps/s): the cascaded controller's own loop is 8.0–8.3e7
/// against 7.0–7.3e7 in the shared one (the LQR's inlined flatness map next to it costs
/// it that much), while the LQR (5.0–5.9e7 vs 6.5–6.9e7) and direct control (0.8e8 vs
/// 1.15e8) are faster in the shared one.
pub fn run<V: CpuVehicle>(simd: SimdLevel, batch: &mut Batch<V>, cache: &mut LaneCache<V>, steps: u32) {
    match batch.config.controller {
        ControllerKind::Cascaded => advance_with::<V, { ControllerKind::Cascaded as u8 }>(simd, batch, cache, steps),
        ControllerKind::Lqr | ControllerKind::Direct | ControllerKind::Rate => {
            advance_with::<V, ANY_CONTROLLER>(simd, batch, cache, steps)
        }
    }
    batch.step += steps as u64;
}

/// [`run`] with the step loop for controller kind `C`.
fn advance_with<V: CpuVehicle, const C: u8>(
    simd: SimdLevel,
    batch: &mut Batch<V>,
    cache: &mut LaneCache<V>,
    steps: u32,
) {
    let lanes = cache.lanes(batch);
    let kernel = StepLoop::<V, C> {
        lanes,
        traj: &batch.traj,
        traj_any_yaw: batch.traj.headers.iter().any(|h| h.has_yaw != 0),
        id_offset: batch.id_offset,
        k: StepConstants::new(&batch.config),
        first_step: batch.step,
        steps,
        config: batch.config,
        dt: batch.config.dt as f64,
    };
    advance_chunks(simd, &kernel, &mut batch.state, &mut batch.metrics, &mut batch.status);
}

/// What the step loop of one call reads.
struct StepLoop<'a, V: CpuVehicle, const C: u8> {
    lanes: &'a V::LaneConstants,
    traj: &'a TrajTables,
    traj_any_yaw: bool,
    id_offset: u32,
    k: StepConstants<Lanes>,
    first_step: u64,
    steps: u32,
    config: SimConfig,
    dt: f64,
}

impl<V: CpuVehicle, const C: u8> GroupKernel for StepLoop<'_, V, C> {
    type State = V::State;

    /// Gathers the group's per-drone constants once, then runs every step.
    #[inline(always)]
    fn run_group(
        &self,
        start: usize,
        state: &mut <V::State as LaneSoa>::Group,
        metrics: &mut Metrics<Lanes>,
        status: &mut Lanes,
    ) {
        let sh = self;
        let group = V::group::<C>(sh.lanes, &sh.config, start);
        let setpoint = V::setpoint(&group);
        let mut traj =
            (!sh.traj.headers.is_empty()).then(|| LaneTrajectory::new(&sh.traj.headers, &sh.traj.segments, start));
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
                None => V::target(&setpoint),
                Some(tr) => {
                    if run_controller {
                        let sample = tr.sample((step as f64 * sh.dt) as f32);
                        reference = V::trajectory_reference(&sample, &setpoint, sh.traj_any_yaw);
                    }
                    V::trajectory_target(tr.position(((step + 1) as f64 * sh.dt) as f32))
                }
            };
            let noise = match &keys {
                None => StepNoise::zero(),
                Some(keys) => draw_noise(keys, step as u32, &sh.k, V::NOISE_AXES),
            };
            V::step(
                state,
                metrics,
                status,
                &group,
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
