//! The vehicle-independent half of the CPU backend: split the SoA arrays into chunks of
//! [`CHUNK`] drones, one rayon task per chunk; inside a chunk, load 16 drones at a time
//! into [`Lanes`], hand them to the vehicle's [`GroupKernel`] (which runs every requested
//! step on them while they sit in registers and L1) and store them back. The chunk loop
//! is compiled three times (AVX-512, AVX2, baseline) and picked by [`SimdLevel`].
//!
//! The kernel (the step loop of [`super::kernel`], generic over the vehicle) knows
//! nothing about chunks, threads or instruction sets.

use super::{SimdLevel, CHUNK};
use crate::batch::{Metrics, QuadState};
use crate::math::{Lanes, LANES};
use rayon::prelude::*;

/// A host SoA array set (`Vec<f32>` per component) that the chunk runner can split into
/// per-task slices and load/store 16 drones at a time.
pub trait LaneSoa: Send {
    /// The same components over one chunk's `&mut [f32]` slices.
    type Slice<'a>: Send
    where
        Self: 'a;
    /// The same components over [`Lanes`]: 16 drones in registers.
    type Group;
    /// Splits every component into `count` consecutive slices of `size` drones (the last
    /// may be shorter).
    fn split(&mut self, size: usize, count: usize) -> Vec<Self::Slice<'_>>;
    /// Loads the 16 drones at `off` of a slice (a short tail repeats its last drone).
    fn load(slice: &Self::Slice<'_>, off: usize) -> Self::Group;
    /// Asks the processor to bring the 16 drones at `off` of a slice into cache (a hint:
    /// no effect on results; nothing happens past the end).
    fn prefetch(slice: &Self::Slice<'_>, off: usize);
    /// Stores the 16 drones at `off` of a slice (a short tail stores only its own).
    fn store(slice: &mut Self::Slice<'_>, off: usize, group: &Self::Group);
}

/// Implements [`LaneSoa`] for SoA structs generic over their component storage (with
/// `map`, `map_mut` and `zip_with`, as `batch::state` generates them).
macro_rules! impl_lane_soa {
    ($($ty:ident),*) => {$(
        impl $crate::cpu::LaneSoa for $ty<Vec<f32>> {
            type Slice<'a> = $ty<&'a mut [f32]>;
            type Group = $ty<$crate::math::Lanes>;

            fn split(&mut self, size: usize, count: usize) -> Vec<$ty<&mut [f32]>> {
                let mut parts = self.map_mut(|v| v.chunks_mut(size));
                (0..count).map(|_| parts.map_mut(|it| it.next().unwrap_or_default())).collect()
            }

            #[inline(always)]
            fn load(slice: &$ty<&mut [f32]>, off: usize) -> $ty<$crate::math::Lanes> {
                let mut group = $ty::splat(<$crate::math::Lanes as $crate::math::Real>::zero());
                group.zip_with(slice, |dst, src| *dst = $crate::math::Lanes::load(&src[off..]));
                group
            }

            #[inline(always)]
            fn prefetch(slice: &$ty<&mut [f32]>, off: usize) {
                slice.for_each(|s| $crate::cpu::chunks::prefetch(s, off));
            }

            #[inline(always)]
            fn store(slice: &mut $ty<&mut [f32]>, off: usize, group: &$ty<$crate::math::Lanes>) {
                slice.zip_with(group, |dst, v| v.store(&mut dst[off..]));
            }
        }
    )*};
}

impl_lane_soa!(QuadState, Metrics);
pub(crate) use impl_lane_soa;

/// Hints the processor to fetch the cache line holding `values[off]` (16 drones of one
/// component when `off` is a multiple of 16 and the array 64-byte aligned; otherwise at
/// most two lines are involved, and the next group's load brings the rest). A learning
/// loop's `step(1)` reads each group's 34 component lines once per call, one line from
/// each of 34 arrays: more streams than the hardware prefetcher follows.
#[inline(always)]
pub(crate) fn prefetch<T>(values: &[T], off: usize) {
    if let Some(v) = values.get(off) {
        #[cfg(target_arch = "x86_64")]
        // SAFETY: a prefetch is a hint that never faults and reads no value; the address
        // is that of an element of `values`. SSE is part of the x86-64 baseline.
        unsafe {
            use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
            _mm_prefetch::<_MM_HINT_T0>((v as *const T).cast::<i8>());
        }
        #[cfg(not(target_arch = "x86_64"))]
        let _ = v;
    }
}

/// One vehicle's step loop for 16 drones: what the chunk runner calls per group.
///
/// Implementations must be `#[inline(always)]` so that the whole step is compiled inside
/// each instruction-set variant of the chunk loop.
pub(crate) trait GroupKernel: Sync {
    /// The vehicle's host state.
    type State: LaneSoa;
    /// Advances the 16 drones whose first global index is `start` through every
    /// requested step. Lanes past the end of the batch repeat the last drone and are
    /// discarded on store.
    fn run_group(
        &self,
        start: usize,
        state: &mut <Self::State as LaneSoa>::Group,
        metrics: &mut Metrics<Lanes>,
        status: &mut Lanes,
    );
}

/// The drones one rayon task advances.
struct Chunk<'a, S: LaneSoa + 'a> {
    start: usize,
    state: S::Slice<'a>,
    metrics: Metrics<&'a mut [f32]>,
    status: &'a mut [u32],
}

/// Runs `kernel` over every drone: chunks of [`CHUNK`] drones in parallel, 16 at a time
/// inside a chunk, with the chunk loop compiled for `simd`.
pub(crate) fn advance_chunks<K: GroupKernel>(
    simd: SimdLevel,
    kernel: &K,
    state: &mut K::State,
    metrics: &mut Metrics,
    status: &mut [u32],
) {
    let count = status.len().div_ceil(CHUNK);
    let states = state.split(CHUNK, count);
    let metrics = metrics.split(CHUNK, count);
    let mut chunks: Vec<Chunk<'_, K::State>> = status
        .chunks_mut(CHUNK)
        .zip(states)
        .zip(metrics)
        .enumerate()
        .map(|(c, ((status, state), metrics))| Chunk { start: c * CHUNK, state, metrics, status })
        .collect();
    if let [chunk] = chunks.as_mut_slice() {
        // One chunk (a batch of at most `CHUNK` drones): run it on the calling thread.
        // Handing it to the pool would cost a cross-thread wake-up per call, which is
        // most of a small batch's time in a learning loop's `step(1)`.
        run_chunk(simd, chunk, kernel);
        return;
    }
    chunks.into_par_iter().for_each(|mut chunk| run_chunk(simd, &mut chunk, kernel));
}

fn run_chunk<K: GroupKernel>(simd: SimdLevel, chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    match simd {
        // SAFETY: `CpuBackend::with_simd` and `SimdLevel::detect` only hand out levels
        // that `is_x86_feature_detected!` confirmed on this processor.
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx512 => unsafe { run_chunk_avx512(chunk, kernel) },
        #[cfg(target_arch = "x86_64")]
        SimdLevel::Avx2 => unsafe { run_chunk_avx2(chunk, kernel) },
        _ => run_chunk_generic(chunk, kernel),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw")]
fn run_chunk_avx512<K: GroupKernel>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    run_chunk_generic(chunk, kernel)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_chunk_avx2<K: GroupKernel>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    run_chunk_generic(chunk, kernel)
}

/// Loads 16 drones at a time, runs all steps on them, stores them back.
#[inline(always)]
fn run_chunk_generic<K: GroupKernel>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    let len = chunk.status.len();
    for off in (0..len).step_by(LANES) {
        // The next group's state, metrics and status, fetched while this one steps.
        let next = off + LANES;
        if next < len {
            K::State::prefetch(&chunk.state, next);
            <Metrics as LaneSoa>::prefetch(&chunk.metrics, next);
            prefetch(chunk.status, next);
        }
        let mut state = K::State::load(&chunk.state, off);
        let mut metrics = <Metrics as LaneSoa>::load(&chunk.metrics, off);
        let codes = &chunk.status[off..];
        let mut status = Lanes::from_fn(|l| codes.get(l).or(codes.last()).copied().unwrap_or(0) as f32);
        kernel.run_group(chunk.start + off, &mut state, &mut metrics, &mut status);
        K::State::store(&mut chunk.state, off, &state);
        <Metrics as LaneSoa>::store(&mut chunk.metrics, off, &metrics);
        for (dst, code) in chunk.status[off..].iter_mut().zip(status.0) {
            *dst = code as u32;
        }
    }
}
