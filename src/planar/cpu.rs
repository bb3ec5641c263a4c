//! The CPU advance of a planar batch, in the structure of [`crate::cpu`]: rayon over
//! chunks of 256 drones; inside a chunk, 16 drones at a time in [`Lanes`], their
//! per-drone constants gathered once per group, advanced through all requested steps
//! while they sit in registers, then stored back. The chunk function is compiled for
//! AVX-512, AVX2 and the baseline and picked with the quadrotor backend's [`SimdLevel`].
//!
//! Results are bit-identical whatever the thread count and instruction set (no operation
//! is fused, and each drone's arithmetic does not depend on the split), and each lane
//! gets the bits of [`planar_step`] on `f32` for that drone.

use super::sim::{planar_trajectory_reference, PlanarBatch};
use super::{planar_step, PlanarController, PlanarGains, PlanarModel, PlanarReference, PlanarState};
use crate::batch::{ControllerKind, Metrics, SimConfig};
use crate::cpu::{gather_coeffs, SimdLevel, CHUNK};
use crate::math::{LaneIndex, Lanes, Real, LANES};
use crate::step::StepConstants;
use crate::trajectory::{find_segment, held_factor, sample_position, sample_segment, seg_tau, TrajHeader, TrajSegment};
use rayon::prelude::*;

/// Advances every drone of `batch` by `steps` physics steps.
pub(crate) fn advance(simd: SimdLevel, batch: &mut PlanarBatch, steps: u32) {
    let shared = Shared {
        models: &batch.models,
        gains: &batch.gains,
        refs: &batch.refs,
        traj_headers: &batch.traj_headers,
        traj_segments: &batch.traj_segments,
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
    chunks.into_par_iter().for_each(|mut chunk| run_chunk(simd, &mut chunk, &shared));
    batch.step += steps as u64;
}

/// What every chunk reads.
struct Shared<'a> {
    models: &'a [PlanarModel],
    gains: &'a [PlanarGains],
    refs: &'a [PlanarReference],
    traj_headers: &'a [TrajHeader],
    traj_segments: &'a [TrajSegment],
    k: StepConstants<Lanes>,
    first_step: u64,
    steps: u32,
    config: SimConfig,
    dt: f64,
}

/// The drones one rayon task advances.
struct Chunk<'a> {
    start: usize,
    state: PlanarState<&'a mut [f32]>,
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
        let traj = (!sh.traj_headers.is_empty()).then(|| LaneTrajectory::new(sh, start));
        let mut reference = setpoint;
        for s in 0..sh.steps as u64 {
            let step = sh.first_step + s;
            let time_after = Lanes::splat((step + 1) as f64 * sh.dt);
            let run_controller = sh.config.is_control_step(step);
            let target_after = match &traj {
                None => setpoint.pos,
                Some(tr) => {
                    if run_controller {
                        reference = tr.reference((step as f64 * sh.dt) as f32);
                    }
                    tr.position(((step + 1) as f64 * sh.dt) as f32)
                }
            };
            planar_step(
                &mut state,
                &mut metrics,
                &mut status,
                &model,
                controller,
                &reference,
                target_after,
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

/// The trajectories of 16 drones: one shared trajectory (sampled once, in `f32`, and
/// broadcast) or one per drone (segment found per lane, coefficients gathered); x and y
/// axes only are used.
// Built once per 16-lane group and kept on the stack: no reason to box the larger variant.
#[allow(clippy::large_enum_variant)]
enum LaneTrajectory<'a> {
    Shared { segments: &'a [TrajSegment] },
    PerDrone { segments: [&'a [TrajSegment]; LANES] },
}

impl<'a> LaneTrajectory<'a> {
    fn new(sh: &Shared<'a>, start: usize) -> Self {
        let idx = LaneIndex::new(start, sh.traj_headers.len());
        let slice = |h: &TrajHeader| &sh.traj_segments[h.first as usize..(h.first + h.count) as usize];
        if idx.shared {
            LaneTrajectory::Shared { segments: slice(&sh.traj_headers[0]) }
        } else {
            LaneTrajectory::PerDrone { segments: std::array::from_fn(|l| slice(&sh.traj_headers[idx.index[l]])) }
        }
    }

    /// The reference at time `t`.
    #[inline(always)]
    fn reference(&self, t: f32) -> PlanarReference<Lanes> {
        match self {
            LaneTrajectory::Shared { segments } => {
                let seg = &segments[find_segment(segments, t)];
                let s = sample_segment(&seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t));
                let r = planar_trajectory_reference(&s);
                let v = |a: [f32; 2]| a.map(|x| Lanes::splat(x as f64));
                PlanarReference { pos: v(r.pos), vel: v(r.vel), acc: v(r.acc), jerk: v(r.jerk), snap: v(r.snap) }
            }
            LaneTrajectory::PerDrone { segments } => {
                let segs: [&TrajSegment; LANES] = std::array::from_fn(|l| &segments[l][find_segment(segments[l], t)]);
                let coeffs = gather_coeffs(&segs);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                let inv = Lanes::from_fn(|l| segs[l].inv_duration);
                let moving = Lanes::from_fn(|l| held_factor(segs[l], t));
                planar_trajectory_reference(&sample_segment(&coeffs, tau, inv, moving))
            }
        }
    }

    /// The reference position `[x, y]` at time `t`.
    #[inline(always)]
    fn position(&self, t: f32) -> [Lanes; 2] {
        match self {
            LaneTrajectory::Shared { segments } => {
                let seg = &segments[find_segment(segments, t)];
                let p = sample_position(&seg.coeffs, seg_tau(seg, t));
                [Lanes::splat(p[0] as f64), Lanes::splat(p[1] as f64)]
            }
            LaneTrajectory::PerDrone { segments } => {
                let segs: [&TrajSegment; LANES] = std::array::from_fn(|l| &segments[l][find_segment(segments[l], t)]);
                let tau = Lanes::from_fn(|l| seg_tau(segs[l], t));
                let p = sample_position(&gather_coeffs(&segs), tau);
                [p[0], p[1]]
            }
        }
    }
}
