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
use crate::math::{LaneIndex, Lanes, Real, LANES};
use crate::model::DroneModel;
use crate::sim::Batch;
use crate::step::{step_drone, Controller, StepConstants};
use rayon::prelude::*;

/// Drones per rayon task (a multiple of [`LANES`]).
const CHUNK: usize = 256;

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
        let reference = Reference::gather(sh.refs, &LaneIndex::new(start, sh.refs.len()));
        for s in 0..sh.steps as u64 {
            let step = sh.first_step + s;
            let time_after = Lanes::splat((step + 1) as f64 * sh.dt);
            step_drone(
                &mut state,
                &mut metrics,
                &mut status,
                &model,
                controller,
                &reference,
                &sh.k,
                sh.config.is_control_step(step),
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
