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
use crate::trajectory::{
    find_segment, held_factor, sample_position, sample_segment, seg_tau, TrajHeader, TrajSample, TrajSegment,
    TRAJ_COEFFS,
};
use rayon::prelude::*;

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
        let shared = Shared {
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
        let mut states = batch.state.map_mut(|v| v.chunks_mut(CHUNK));
        let mut metrics = batch.metrics.map_mut(|v| v.chunks_mut(CHUNK));
        let chunks: Vec<Chunk<'_>> = batch
            .status
            .chunks_mut(CHUNK)
            .enumerate()
            .map(|(c, status)| Chunk {
                start: c * CHUNK,
                state: states.map_mut(|it| it.next().unwrap_or_default()),
                metrics: metrics.map_mut(|it| it.next().unwrap_or_default()),
                status,
            })
            .collect();
        let simd = self.simd;
        chunks.into_par_iter().for_each(|mut chunk| run_chunk(simd, &mut chunk, &shared));
        batch.step += steps as u64;
    }
}

/// What every chunk reads.
struct Shared<'a> {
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

/// The drones one rayon task advances.
struct Chunk<'a> {
    start: usize,
    state: QuadState<&'a mut [f32]>,
    metrics: Metrics<&'a mut [f32]>,
    status: &'a mut [u32],
}

fn run_chunk(simd: SimdLevel, chunk: &mut Chunk<'_>, shared: &Shared<'_>) {
    match simd {
        // SAFETY: `CpuBackend::with_simd` and `SimdLevel::detect` only hand out levels
        // that `is_x86_feature_detected!` confirmed on this processor.
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx512 => unsafe { run_chunk_avx512(chunk, shared) },
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx2 => unsafe { run_chunk_avx2(chunk, shared) },
        _ => run_chunk_generic(chunk, shared),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
fn run_chunk_avx512(chunk: &mut Chunk<'_>, shared: &Shared<'_>) {
    run_chunk_generic(chunk, shared)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_chunk_avx2(chunk: &mut Chunk<'_>, shared: &Shared<'_>) {
    run_chunk_generic(chunk, shared)
}

/// Loads 16 drones at a time, runs all steps on them, stores them back.
#[inline(always)]
fn run_chunk_generic(chunk: &mut Chunk<'_>, sh: &Shared<'_>) {
    let len = chunk.status.len();
    for off in (0..len).step_by(LANES) {
        let start = chunk.start + off;
        let mut state = chunk.state.map(|s| Lanes::load(&s[off..]));
        let mut metrics = chunk.metrics.map(|s| Lanes::load(&s[off..]));
        let codes = &chunk.status[off..];
        let mut status = Lanes::from_fn(|l| codes.get(l).or(codes.last()).copied().unwrap_or(0) as f32);
        let model = DroneModel::gather(sh.models, &LaneIndex::new(start, sh.models.len()));
        // Only the running controller's gains are gathered.
        let (gains, lqr);
        let controller = match sh.config.controller {
            ControllerKind::Cascaded => {
                gains = Gains::gather(sh.gains, &LaneIndex::new(start, sh.gains.len()));
                Controller::Cascaded(&gains)
            }
            ControllerKind::Lqr => {
                lqr = LqrGain::gather(sh.lqr, &LaneIndex::new(start, sh.lqr.len()));
                Controller::Lqr(&lqr)
            }
            ControllerKind::Direct => Controller::Direct,
        };
        let setpoint = Reference::gather(sh.refs, &LaneIndex::new(start, sh.refs.len()));
        let traj = (!sh.traj_headers.is_empty()).then(|| LaneTrajectory::new(sh, start));
        let keys = (sh.k.gust || sh.k.impulses).then(|| {
            let ids = std::array::from_fn(|l| sh.id_offset.wrapping_add((start + l) as u32));
            drone_key_lanes(sh.config.disturbance.seed, &ids)
        });
        let mut reference = setpoint;
        for s in 0..sh.steps as u64 {
            let step = sh.first_step + s;
            let time_after = Lanes::splat((step + 1) as f64 * sh.dt);
            let run_controller = sh.config.is_control_step(step);
            let target_after = match &traj {
                None => setpoint.pos,
                Some(tr) => {
                    if run_controller {
                        reference = tr.reference((step as f64 * sh.dt) as f32, &setpoint, sh.traj_any_yaw);
                    }
                    tr.position(((step + 1) as f64 * sh.dt) as f32)
                }
            };
            let noise = match &keys {
                None => StepNoise::zero(),
                Some(keys) => draw_noise(keys, step as u32, &sh.k),
            };
            step_drone(
                &mut state,
                &mut metrics,
                &mut status,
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
        chunk.state.zip_with(&state, |dst, v| v.store(&mut dst[off..]));
        chunk.metrics.zip_with(&metrics, |dst, v| v.store(&mut dst[off..]));
        for (dst, code) in chunk.status[off..].iter_mut().zip(status.0) {
            *dst = code as u32;
        }
    }
}

/// The random draws of one step for 16 drones (only the enabled processes are drawn).
#[inline(always)]
fn draw_noise(keys: &[u32; LANES], step: u32, k: &StepConstants<Lanes>) -> StepNoise<Lanes> {
    let mut noise = StepNoise::zero();
    if k.gust {
        noise.gust = std::array::from_fn(|a| normal_fast_lanes(keys, step, streams::GUST + a as u32));
    }
    if k.impulses {
        let h = hash_step_lanes(keys, step, streams::IMPULSE_TRIGGER);
        let u = Lanes::from_fn(|l| (h[l] >> 8) as f32 * (1.0 / 16_777_216.0));
        noise.impulse_on = Lanes::select(u.lt(k.impulse_p), Lanes::one(), Lanes::zero());
        noise.impulse_force = std::array::from_fn(|a| normal_fast_lanes(keys, step, streams::IMPULSE_FORCE + a as u32));
        noise.impulse_torque =
            std::array::from_fn(|a| normal_fast_lanes(keys, step, streams::IMPULSE_TORQUE + a as u32));
    }
    noise
}

/// The trajectories of 16 drones: one shared trajectory (sampled once, in `f32`, and
/// broadcast) or one per drone (segment found per lane, coefficients gathered).
#[allow(clippy::large_enum_variant)] // one per 16-drone group, on the stack
enum LaneTrajectory<'a> {
    Shared { segments: &'a [TrajSegment], has_yaw: bool },
    PerDrone { segments: [&'a [TrajSegment]; LANES], has_yaw: Mask16 },
}

impl<'a> LaneTrajectory<'a> {
    fn new(sh: &Shared<'a>, start: usize) -> Self {
        let idx = LaneIndex::new(start, sh.traj_headers.len());
        let slice = |h: &TrajHeader| &sh.traj_segments[h.first as usize..(h.first + h.count) as usize];
        if idx.shared {
            let h = &sh.traj_headers[0];
            LaneTrajectory::Shared { segments: slice(h), has_yaw: h.has_yaw != 0 }
        } else {
            LaneTrajectory::PerDrone {
                segments: std::array::from_fn(|l| slice(&sh.traj_headers[idx.index[l]])),
                has_yaw: Mask16(std::array::from_fn(|l| sh.traj_headers[idx.index[l]].has_yaw != 0)),
            }
        }
    }

    /// The reference at time `t`.
    #[inline(always)]
    fn reference(&self, t: f32, setpoint: &Reference<Lanes>, any_yaw: bool) -> Reference<Lanes> {
        match self {
            LaneTrajectory::Shared { segments, has_yaw } => {
                let seg = &segments[find_segment(segments, t)];
                let s = sample_segment(&seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t));
                let yaw_cs = has_yaw.then(|| {
                    let (sn, c) = (0.5 * s.yaw).sin_cos();
                    (Lanes::splat(c as f64), Lanes::splat(sn as f64))
                });
                trajectory_reference(&splat_sample(&s), Mask16([*has_yaw; LANES]), setpoint, yaw_cs)
            }
            LaneTrajectory::PerDrone { segments, has_yaw } => {
                let segs: [&TrajSegment; LANES] = std::array::from_fn(|l| &segments[l][find_segment(segments[l], t)]);
                let coeffs = gather_coeffs(&segs);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                let inv = Lanes::from_fn(|l| segs[l].inv_duration);
                let moving = Lanes::from_fn(|l| held_factor(segs[l], t));
                let s = sample_segment(&coeffs, tau, inv, moving);
                let yaw_cs = any_yaw.then(|| {
                    let (sn, c) = (s.yaw * Lanes::splat(0.5)).sin_cos();
                    (c, sn)
                });
                trajectory_reference(&s, *has_yaw, setpoint, yaw_cs)
            }
        }
    }

    /// The reference position at time `t`.
    #[inline(always)]
    fn position(&self, t: f32) -> [Lanes; 3] {
        match self {
            LaneTrajectory::Shared { segments, .. } => {
                let seg = &segments[find_segment(segments, t)];
                sample_position(&seg.coeffs, seg_tau(seg, t)).map(|x| Lanes::splat(x as f64))
            }
            LaneTrajectory::PerDrone { segments, .. } => {
                let segs: [&TrajSegment; LANES] = std::array::from_fn(|l| &segments[l][find_segment(segments[l], t)]);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                sample_position(&gather_coeffs(&segs), tau)
            }
        }
    }
}

pub(crate) fn gather_coeffs(segs: &[&TrajSegment; LANES]) -> [[Lanes; TRAJ_COEFFS]; 4] {
    std::array::from_fn(|a| std::array::from_fn(|k| Lanes::from_fn(|l| segs[l].coeffs[a][k])))
}

fn splat_sample(s: &TrajSample<f32>) -> TrajSample<Lanes> {
    let v = |a: [f32; 3]| a.map(|x| Lanes::splat(x as f64));
    let x = |x: f32| Lanes::splat(x as f64);
    TrajSample {
        pos: v(s.pos),
        vel: v(s.vel),
        acc: v(s.acc),
        jerk: v(s.jerk),
        snap: v(s.snap),
        yaw: x(s.yaw),
        yaw_rate: x(s.yaw_rate),
        yaw_acc: x(s.yaw_acc),
    }
}
