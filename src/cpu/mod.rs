//! The CPU backend: rayon over chunks of drones; inside a chunk, 16 drones at a time in
//! [`Lanes`], advanced through all requested steps while they sit in registers and L1.
//!
//! Results are bit-identical whatever the thread count (each drone's arithmetic does
//! not depend on the split) and whatever instruction set is dispatched to (no operation
//! is fused; see [`SimdLevel`]).

use crate::batch::ControllerKind;
use crate::batch::{Metrics, QuadState};
use crate::control::lqr::LqrGain;
use crate::control::{Gains, Reference};
use crate::math::{LaneIndex, Lanes, Mask16, Real, LANES};
use crate::model::DroneModel;
use crate::rng::{drone_key_lanes, hash_step_lanes, normal_fast_lanes};
use crate::sim::Batch;
use crate::step::{step_drone, streams, trajectory_reference, Controller, StepConstants, StepNoise};
use crate::trajectory::{TrajHeader, TrajSegment};
use chunks::{advance_chunks, GroupKernel};
use trajectory::{LaneSample, LaneTrajectory};

pub(crate) mod chunks;
pub(crate) mod trajectory;

/// Drones per rayon task (a multiple of [`LANES`]).
pub(crate) const CHUNK: usize = 256;

/// Instruction set the CPU backend's inner loops are compiled for, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdLevel {
    /// AVX-512 (F, VL, DQ, BW): one 16-lane group per instruction.
    Avx512,
    /// AVX2 + FMA (FMA is enabled for the target but never used for contraction).
    Avx2,
    /// Whatever the binary was compiled for (SSE2 on a portable x86-64 build).
    Portable,
}

impl SimdLevel {
    /// The best level this processor supports. The environment variable
    /// `QUADBATCH_SIMD=avx512|avx2|portable` lowers it (never raises it).
    pub fn detect() -> SimdLevel {
        let best = Self::best_supported();
        match std::env::var("QUADBATCH_SIMD").ok().as_deref() {
            Some("portable") => SimdLevel::Portable,
            Some("avx2") if best != SimdLevel::Portable => SimdLevel::Avx2,
            _ => best,
        }
    }

    fn best_supported() -> SimdLevel {
        #[cfg(target_arch = "x86_64")]
        {
            if is_x86_feature_detected!("avx512f")
                && is_x86_feature_detected!("avx512vl")
                && is_x86_feature_detected!("avx512dq")
                && is_x86_feature_detected!("avx512bw")
            {
                return SimdLevel::Avx512;
            }
            if is_x86_feature_detected!("avx2") && is_x86_feature_detected!("fma") {
                return SimdLevel::Avx2;
            }
        }
        SimdLevel::Portable
    }

    /// Whether this processor can run code compiled for `self`.
    pub fn is_supported(self) -> bool {
        matches!(
            (self, Self::best_supported()),
            (SimdLevel::Portable, _)
                | (SimdLevel::Avx2, SimdLevel::Avx2 | SimdLevel::Avx512)
                | (SimdLevel::Avx512, SimdLevel::Avx512)
        )
    }

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        match self {
            SimdLevel::Avx512 => "avx512",
            SimdLevel::Avx2 => "avx2",
            SimdLevel::Portable => "portable",
        }
    }
}

/// The rayon backend.
#[derive(Clone, Copy, Debug)]
pub struct CpuBackend {
    simd: SimdLevel,
}

impl Default for CpuBackend {
    fn default() -> Self {
        CpuBackend { simd: SimdLevel::detect() }
    }
}

impl CpuBackend {
    /// A backend using `simd` (falls back to [`SimdLevel::Portable`] if unsupported).
    pub fn with_simd(simd: SimdLevel) -> Self {
        CpuBackend { simd: if simd.is_supported() { simd } else { SimdLevel::Portable } }
    }

    /// The instruction set in use.
    pub fn simd(&self) -> SimdLevel {
        self.simd
    }

    /// Advances every drone of `batch` by `steps` physics steps.
    pub(crate) fn advance(&self, batch: &mut Batch, steps: u32) {
        match batch.config.controller {
            ControllerKind::Cascaded => self.advance_with::<{ ControllerKind::Cascaded as u8 }>(batch, steps),
            ControllerKind::Lqr | ControllerKind::Direct => self.advance_with::<ANY_CONTROLLER>(batch, steps),
        }
    }

    /// [`CpuBackend::advance`] with a chunk runner of its own for controller kind `C`
    /// (`ControllerKind as u8`, or [`ANY_CONTROLLER`]: the batch's kind, read at run
    /// time). Which kinds get their own runner is measured, not reasoned (RK4, 65 536
    /// drones, AVX-512, drone-steps/s): the cascaded controller's own runner is 8.0–8.3e7
    /// against 7.0–7.3e7 in the shared one (the LQR's inlined flatness map next to it
    /// costs it that much), while the LQR (5.0–5.9e7 vs 6.5–6.9e7) and direct control
    /// (0.8e8 vs 1.15e8) are faster in the shared one.
    fn advance_with<const C: u8>(&self, batch: &mut Batch, steps: u32) {
        let kernel = QuadKernel::<C> {
            models: &batch.models,
            gains: &batch.gains,
            lqr: &batch.lqr,
            refs: &batch.refs,
            traj_headers: &batch.traj_headers,
            traj_segments: &batch.traj_segments,
            traj_any_yaw: batch.traj_headers.iter().any(|h| h.has_yaw != 0),
            id_offset: batch.id_offset,
            k: StepConstants::new(&batch.config),
            first_step: batch.step,
            steps,
            config: batch.config,
            dt: batch.config.dt as f64,
        };
        advance_chunks(self.simd, &kernel, &mut batch.state, &mut batch.metrics, &mut batch.status);
        batch.step += steps as u64;
    }
}

/// The controller-kind parameter of a [`QuadKernel`] that reads the batch's kind at run
/// time.
const ANY_CONTROLLER: u8 = u8::MAX;

/// The quadrotor's step loop for 16 drones under controller kind `C`
/// (`ControllerKind as u8`), and what it reads.
struct QuadKernel<'a, const C: u8> {
    models: &'a [DroneModel],
    gains: &'a [Gains],
    lqr: &'a [LqrGain],
    refs: &'a [Reference],
    traj_headers: &'a [TrajHeader],
    traj_segments: &'a [TrajSegment],
    traj_any_yaw: bool,
    id_offset: u32,
    k: StepConstants<Lanes>,
    first_step: u64,
    steps: u32,
    config: crate::batch::SimConfig,
    dt: f64,
}

impl<const C: u8> GroupKernel for QuadKernel<'_, C> {
    type State = QuadState;

    /// Gathers the group's per-drone constants once, then runs every step.
    #[inline(always)]
    fn run_group(&self, start: usize, state: &mut QuadState<Lanes>, metrics: &mut Metrics<Lanes>, status: &mut Lanes) {
        let sh = self;
        let model = DroneModel::gather(sh.models, &LaneIndex::new(start, sh.models.len()));
        // Only the running controller's gains are gathered.
        let (gains, lqr);
        let kind = if C == ANY_CONTROLLER { sh.config.controller as u8 } else { C };
        let controller = match kind {
            c if c == ControllerKind::Cascaded as u8 => {
                gains = Gains::gather(sh.gains, &LaneIndex::new(start, sh.gains.len()));
                Controller::Cascaded(&gains)
            }
            c if c == ControllerKind::Lqr as u8 => {
                lqr = LqrGain::gather(sh.lqr, &LaneIndex::new(start, sh.lqr.len()));
                Controller::Lqr(&lqr)
            }
            _ => Controller::Direct,
        };
        let setpoint = Reference::gather(sh.refs, &LaneIndex::new(start, sh.refs.len()));
        let mut traj =
            (!sh.traj_headers.is_empty()).then(|| LaneTrajectory::new(sh.traj_headers, sh.traj_segments, start));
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
                        let sample = tr.sample((step as f64 * sh.dt) as f32);
                        reference = quad_reference(&sample, &setpoint, sh.traj_any_yaw);
                    }
                    tr.position(((step + 1) as f64 * sh.dt) as f32)
                }
            };
            let noise = match &keys {
                None => StepNoise::zero(),
                Some(keys) => draw_noise(keys, step as u32, &sh.k, NoiseAxes::QUAD),
            };
            step_drone(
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

/// The quadrotor reference of a trajectory sample: the trajectory's yaw where it has
/// one (the half-angle cosine and sine of a shared sample taken in `f32`), the
/// setpoint's elsewhere; `any_yaw` is false when no trajectory of the batch has yaw.
#[inline(always)]
fn quad_reference(sample: &LaneSample, setpoint: &Reference<Lanes>, any_yaw: bool) -> Reference<Lanes> {
    match sample {
        LaneSample::Shared(s, has_yaw) => {
            let yaw_cs = has_yaw.then(|| {
                let (sn, c) = (0.5 * s.yaw).sin_cos();
                (Lanes::splat(c as f64), Lanes::splat(sn as f64))
            });
            trajectory_reference(&sample.lanes(), Mask16([*has_yaw; LANES]), setpoint, yaw_cs)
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

/// How many components of each noise vector a vehicle draws: the quadrotor all three,
/// the planar drone gust and force x, y and the first torque component (its one axis).
/// The components not drawn are zero.
#[derive(Clone, Copy, Debug)]
pub(crate) struct NoiseAxes {
    /// Gust innovations drawn (streams `GUST`, `GUST + 1`, …).
    pub(crate) gust: usize,
    /// Force-impulse components drawn.
    pub(crate) force: usize,
    /// Torque-impulse components drawn.
    pub(crate) torque: usize,
}

impl NoiseAxes {
    /// The quadrotor's: every axis.
    pub(crate) const QUAD: NoiseAxes = NoiseAxes { gust: 3, force: 3, torque: 3 };
    /// The planar drone's: x and y of the gust and the force, the first torque component.
    pub(crate) const PLANAR: NoiseAxes = NoiseAxes { gust: 2, force: 2, torque: 1 };
}

/// The random draws of one step for 16 drones (only the enabled processes, and only the
/// components of `axes`, are drawn; each drawn component is exactly what the quadrotor
/// draws for it).
#[inline(always)]
pub(crate) fn draw_noise(
    keys: &[u32; LANES],
    step: u32,
    k: &StepConstants<Lanes>,
    axes: NoiseAxes,
) -> StepNoise<Lanes> {
    let mut noise = StepNoise::zero();
    let normal = |n: usize, base: u32| -> [Lanes; 3] {
        std::array::from_fn(|a| if a < n { normal_fast_lanes(keys, step, base + a as u32) } else { Lanes::zero() })
    };
    if k.gust {
        noise.gust = normal(axes.gust, streams::GUST);
    }
    if k.impulses {
        let h = hash_step_lanes(keys, step, streams::IMPULSE_TRIGGER);
        let u = Lanes::from_fn(|l| (h[l] >> 8) as f32 * (1.0 / 16_777_216.0));
        noise.impulse_on = Lanes::select(u.lt(k.impulse_p), Lanes::one(), Lanes::zero());
        noise.impulse_force = normal(axes.force, streams::IMPULSE_FORCE);
        noise.impulse_torque = normal(axes.torque, streams::IMPULSE_TORQUE);
    }
    noise
}
