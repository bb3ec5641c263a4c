//! The vehicle-independent half of the CPU backend: split the SoA arrays into chunks of
//! [`chunk_len`](super::chunk_len) drones, which the calling thread and the pool's other
//! threads take one after the other (all on the calling thread for a small call, split in
//! halves by the pool for a long one); inside a chunk, load a group of `W` drones at a time into
//! [`Lanes`], hand them to the vehicle's [`GroupKernel`] (which runs every requested step
//! on them while they sit in registers and L1) and store them back. The
//! chunk loop is compiled once per instruction set and lane count it is dispatched with:
//! AVX-512 32 (16 for a batch of 9–16 drones), AVX2 16 (8 for the quadrotor's RK4; 8 or 4
//! for a small batch, on AVX-512 machines too), the baseline (SSE2) 4
//! ([`group_lanes`](super::group_lanes)).
//!
//! The kernel (the step loop of [`super::kernel`], generic over the vehicle) knows
//! nothing about chunks, threads or instruction sets.

#[cfg(target_arch = "x86_64")]
use super::SimdLevel;
use super::{chunk_len, CALLER_FIRST_DRONE_STEPS, INLINE_DRONE_STEPS};
use crate::batch::{Metrics, QuadState};
use crate::math::{Lanes, LANES};
use rayon::prelude::*;

/// A host SoA array set (a [`Column`](crate::batch::Column) per component) whose drones
/// the chunk runner hands to its tasks a chunk at a time, and loads and stores a lane
/// group of drones at a time.
pub trait LaneSoa: Send {
    /// The same components over one chunk's `&mut [f32]` slices.
    type Slice<'a>: Send
    where
        Self: 'a;
    /// The same components as `SharedMut` views: what the tasks of one call cut their
    /// chunks from.
    type Shared<'a>: Sync
    where
        Self: 'a;
    /// The same components over [`Lanes`]: `W` drones in registers.
    type Group<const W: usize>;
    /// Every component as a view that the tasks of one call share.
    fn share(&mut self) -> Self::Shared<'_>;
    /// The drones `start..start + len` of every component (clamped to each component's
    /// length).
    ///
    /// # Safety
    /// While the returned slices live, no other slice taken from the same `shared` may
    /// overlap `start..start + len`.
    unsafe fn chunk<'a>(shared: &Self::Shared<'a>, start: usize, len: usize) -> Self::Slice<'a>
    where
        Self: 'a;
    /// The drones every component of a slice holds (the shortest component's length).
    fn len(slice: &Self::Slice<'_>) -> usize;
    /// Loads the `W` drones at `off` of a slice: when `whole`, straight from the arrays;
    /// else from a short tail, whose last drone fills the lanes past the end
    /// (`tail_lanes`).
    ///
    /// One function for both, not a call of a tail function for the whole group: the
    /// loop's group would then be either function's result, a copy of the whole group on
    /// every call (7 % of a lockstep call of 8 drones, Zen 5).
    ///
    /// # Safety
    /// When `whole`, `off + W` is at most [`LaneSoa::len`] of the slice.
    unsafe fn load<const W: usize>(slice: &Self::Slice<'_>, off: usize, whole: bool) -> Self::Group<W>;
    /// Asks the processor to bring the drones from `off` of a slice into cache (a hint:
    /// no effect on results, whatever `off` is).
    fn prefetch(slice: &Self::Slice<'_>, off: usize);
    /// Stores the `W` drones at `off` of a slice.
    ///
    /// # Safety
    /// `off + W` is at most [`LaneSoa::len`] of the slice.
    unsafe fn store<const W: usize>(slice: &mut Self::Slice<'_>, off: usize, group: &Self::Group<W>);
    /// Stores the lanes of the drones from `off` to the end of a slice, fewer than `W`:
    /// in line for narrow groups (at most `INLINE_TAIL_LANES` lanes, a tiny batch's
    /// every group), else out of line with the group by value, a copy: handing the chunk
    /// loop's own group to an out-of-line function by reference lets its address escape,
    /// and LLVM then keeps every whole group of the loop in memory too (13 % slower at
    /// 65 536 drones in 32-lane AVX-512 groups on a Zen 5).
    fn store_tail<const W: usize>(slice: &mut Self::Slice<'_>, off: usize, group: &Self::Group<W>);
}

/// A mutable slice that the tasks of one call share, each taking its own disjoint range
/// ([`SharedMut::range`]). Cutting chunks from it costs nothing per call, where a
/// `Vec` of per-chunk slice sets (hundreds of bytes per chunk) was allocated, filled and
/// freed on every `step`: at 65 536 drones a 140 KiB allocation that the C allocator
/// served with a fresh memory mapping, page faults and all, each call.
pub struct SharedMut<'a, T> {
    ptr: *mut T,
    len: usize,
    _borrow: std::marker::PhantomData<&'a mut [T]>,
}

// SAFETY: a `SharedMut` is an exclusive borrow of `[T]` whose parts are handed to other
// threads only through `range`, whose contract keeps them disjoint: as `&mut [T]` split
// with `chunks_mut`, which is `Send` when `T` is.
unsafe impl<T: Send> Sync for SharedMut<'_, T> {}
// SAFETY: as above.
unsafe impl<T: Send> Send for SharedMut<'_, T> {}

impl<'a, T> SharedMut<'a, T> {
    /// Shares `values` for the lifetime of the borrow.
    pub fn new(values: &'a mut [T]) -> Self {
        SharedMut { ptr: values.as_mut_ptr(), len: values.len(), _borrow: std::marker::PhantomData }
    }

    /// The elements `start..start + len`, clamped to the slice.
    ///
    /// # Safety
    /// While the returned slice lives, no other slice taken from `self` may overlap it.
    pub unsafe fn range(&self, start: usize, len: usize) -> &'a mut [T] {
        let end = start.saturating_add(len).min(self.len);
        let start = start.min(end);
        // SAFETY: `start..end` lies inside the borrowed slice, and the caller keeps the
        // ranges it takes disjoint while they live.
        unsafe { std::slice::from_raw_parts_mut(self.ptr.add(start), end - start) }
    }
}

/// Implements [`LaneSoa`] for SoA structs generic over their component storage (with
/// `map`, `map_mut` and `zip_with`, as `batch::state` generates them).
macro_rules! impl_lane_soa {
    ($($ty:ident),*) => {$(
        impl $crate::cpu::LaneSoa for $ty<$crate::batch::Column> {
            type Slice<'a> = $ty<&'a mut [f32]>;
            type Group<const W: usize> = $ty<$crate::math::Lanes<W>>;

            type Shared<'a> = $ty<$crate::cpu::chunks::SharedMut<'a, f32>>;

            fn share(&mut self) -> $ty<$crate::cpu::chunks::SharedMut<'_, f32>> {
                self.map_mut(|v| $crate::cpu::chunks::SharedMut::new(v))
            }

            unsafe fn chunk<'a>(
                shared: &$ty<$crate::cpu::chunks::SharedMut<'a, f32>>,
                start: usize,
                len: usize,
            ) -> $ty<&'a mut [f32]>
            where
                Self: 'a,
            {
                // SAFETY: the caller keeps the ranges it takes disjoint.
                shared.map(|v| unsafe { v.range(start, len) })
            }

            #[inline(always)]
            fn len(slice: &$ty<&mut [f32]>) -> usize {
                let mut len = usize::MAX;
                slice.for_each(|s| len = len.min(s.len()));
                len
            }

            #[inline(always)]
            unsafe fn load<const W: usize>(
                slice: &$ty<&mut [f32]>,
                off: usize,
                whole: bool,
            ) -> $ty<$crate::math::Lanes<W>> {
                let mut group = $ty::splat(<$crate::math::Lanes<W> as $crate::math::Real>::zero());
                group.zip_with(slice, |dst, src| match whole {
                    // SAFETY: the caller guarantees `off + W <= src.len()` when `whole`.
                    // Read straight into the group's lanes: no temporary, and no bounds
                    // check or length reload per component (an eighth of a learning
                    // loop's `step(1)` in `perf` with them).
                    true => dst.0 = unsafe { src.as_ptr().add(off).cast::<[f32; W]>().read_unaligned() },
                    false => *dst = $crate::cpu::chunks::tail_lanes(src.get(off..).unwrap_or(&[])),
                });
                group
            }

            #[inline(always)]
            fn prefetch(slice: &$ty<&mut [f32]>, off: usize) {
                slice.for_each(|s| $crate::cpu::chunks::prefetch(s, off));
            }

            #[inline(always)]
            unsafe fn store<const W: usize>(
                slice: &mut $ty<&mut [f32]>,
                off: usize,
                group: &$ty<$crate::math::Lanes<W>>,
            ) {
                slice.zip_with(group, |dst, v| {
                    // SAFETY: the caller guarantees `off + W <= dst.len()`.
                    unsafe { dst.as_mut_ptr().add(off).cast::<[f32; W]>().write_unaligned(v.0) }
                });
            }

            #[inline(always)]
            fn store_tail<const W: usize>(slice: &mut $ty<&mut [f32]>, off: usize, group: &$ty<$crate::math::Lanes<W>>) {
                if const { W <= $crate::cpu::chunks::INLINE_TAIL_LANES } {
                    slice.store_short(off, group);
                } else {
                    slice.store_wide_tail(off, *group);
                }
            }
        }

        impl $ty<&mut [f32]> {
            /// Each component's lanes from `off` to the end of the slice.
            #[inline(always)]
            fn store_short<const W: usize>(&mut self, off: usize, group: &$ty<$crate::math::Lanes<W>>) {
                self.zip_with(group, |dst, v| v.store_short(dst.get_mut(off..).unwrap_or(&mut [])));
            }

            /// [`Self::store_short`] out of line, the group by value (`LaneSoa::store_tail`).
            #[cold]
            #[inline(never)]
            fn store_wide_tail<const W: usize>(&mut self, off: usize, group: $ty<$crate::math::Lanes<W>>) {
                self.store_short(off, &group);
            }
        }
    )*};
}

impl_lane_soa!(QuadState, Metrics);
pub(crate) use impl_lane_soa;

/// Hints the processor to fetch the cache line holding `values[off]` (16 drones of one
/// component). A learning loop's `step(1)` reads each group's component lines once per
/// call, one line (two for a 32-lane group) from each of the 34 arrays of state, metrics
/// and status. Measured in lockstep at 65 536 drones (RK4): on a Zen 3 EPYC 1.70–1.75e7
/// drone-steps/s with the hint against 1.51e7 without; on a Zen 5 EPYC, whose hardware
/// prefetcher follows the 34 streams, within the noise.
#[inline(always)]
pub(crate) fn prefetch<T>(values: &[T], off: usize) {
    // No bounds check (the chunk loop asks only for drones it holds): an address past
    // the end is computed without `add`'s promise, and a prefetch never faults.
    let line = values.as_ptr().wrapping_add(off);
    #[cfg(target_arch = "x86_64")]
    // SAFETY: a prefetch is a hint that never faults and reads no value. SSE is part of
    // the x86-64 baseline.
    unsafe {
        use std::arch::x86_64::{_mm_prefetch, _MM_HINT_T0};
        _mm_prefetch::<_MM_HINT_T0>(line.cast::<i8>());
    }
    #[cfg(not(target_arch = "x86_64"))]
    let _ = line;
}

/// One vehicle's step loop for a group of `W` drones: what the chunk runner calls per
/// group.
///
/// Implementations must be `#[inline(always)]` so that the whole step is compiled inside
/// each instruction-set variant of the chunk loop.
pub(crate) trait GroupKernel<const W: usize>: Sync {
    /// The vehicle's host state.
    type State: LaneSoa;
    /// The steps each group runs in this call (what decides whether the call is worth
    /// sharing with the thread pool).
    fn steps(&self) -> u32;
    /// Advances the `W` drones whose first global index is `start` through every
    /// requested step. Lanes past the end of the batch repeat the last drone and are
    /// discarded on store.
    fn run_group(
        &self,
        start: usize,
        state: &mut <Self::State as LaneSoa>::Group<W>,
        metrics: &mut Metrics<Lanes<W>>,
        status: &mut Lanes<W>,
    );
}

/// The drones of one chunk: what one thread advances at a time.
struct Chunk<'a, S: LaneSoa + 'a> {
    start: usize,
    state: S::Slice<'a>,
    metrics: Metrics<&'a mut [f32]>,
    status: &'a mut [u32],
}

/// Runs `kernel` over every drone: chunks of [`chunk_len`] drones in
/// parallel (on the calling thread alone when the call is at most [`INLINE_DRONE_STEPS`],
/// starting on it up to [`CALLER_FIRST_DRONE_STEPS`]), `W` at
/// a time inside a chunk, with the chunk loop compiled for instruction set `S` (a
/// [`SimdLevel`] as `u8`, which `cpu::kernel::run` hands out only when the processor
/// supports it).
pub(crate) fn advance_chunks<K: GroupKernel<W>, const W: usize, const S: u8>(
    kernel: &K,
    state: &mut K::State,
    metrics: &mut Metrics,
    status: &mut [u32],
) {
    let drones = status.len();
    let len = chunk_len(drones);
    let count = drones.div_ceil(len);
    let (state, metrics, status) = (state.share(), metrics.share(), SharedMut::new(status));
    let task = |c: usize| {
        let start = c * len;
        // SAFETY: chunk `c` is drones `c * len..(c + 1) * len` of every array, and
        // each chunk index is handed to one task once: the ranges alive at once are
        // disjoint.
        let mut chunk = unsafe {
            Chunk::<K::State> {
                start,
                state: K::State::chunk(&state, start, len),
                metrics: <Metrics as LaneSoa>::chunk(&metrics, start, len),
                status: status.range(start, len),
            }
        };
        run_chunk::<K, W, S>(&mut chunk, kernel);
    };
    let drone_steps = drones.saturating_mul(kernel.steps() as usize);
    if count > 1 && drone_steps > CALLER_FIRST_DRONE_STEPS {
        // A long call: the pool's threads split it in halves and the caller waits.
        (0..count).into_par_iter().for_each(task);
        return;
    }
    // The calling thread works through the chunks from the start of the call, and the
    // pool's other threads join it as they wake, each taking the next chunk not yet
    // taken. (Handing the whole call to the pool put the caller to sleep until the pool
    // was done: two wake-ups a call, one of them on the critical path at its end.) One
    // chunk, or too little work to be worth a wake-up, stays on the calling thread alone:
    // that wake-up is most of a small batch's time in a learning loop's `step(1)`.
    super::pool::caller_first(count, drone_steps > INLINE_DRONE_STEPS, task);
}

/// The chunk loop of `W` lanes, compiled for instruction set `S`: the `const` conditions
/// are decided when the loop is instantiated, so each (lane count, instruction set) pair
/// that `cpu::kernel::run` dispatches to generates one variant.
fn run_chunk<K: GroupKernel<W>, const W: usize, const S: u8>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    #[cfg(target_arch = "x86_64")]
    {
        if const { S == SimdLevel::Avx512 as u8 } {
            // SAFETY: `cpu::kernel::run` dispatches to `SimdLevel::Avx512` only when
            // `CpuBackend::with_simd` or `SimdLevel::detect` handed it out, and they only
            // hand out levels that `is_x86_feature_detected!` confirmed on this processor.
            return unsafe { run_chunk_avx512::<K, W>(chunk, kernel) };
        }
        if const { S == SimdLevel::Avx2 as u8 } {
            // SAFETY: as above, for `SimdLevel::Avx2`.
            return unsafe { run_chunk_avx2::<K, W>(chunk, kernel) };
        }
    }
    run_chunk_generic::<K, W>(chunk, kernel)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,avx2,fma")]
fn run_chunk_avx512<K: GroupKernel<W>, const W: usize>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    run_chunk_generic::<K, W>(chunk, kernel)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
fn run_chunk_avx2<K: GroupKernel<W>, const W: usize>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    run_chunk_generic::<K, W>(chunk, kernel)
}

/// Loads `W` drones at a time, runs all steps on them, stores them back.
#[inline(always)]
fn run_chunk_generic<K: GroupKernel<W>, const W: usize>(chunk: &mut Chunk<'_, K::State>, kernel: &K) {
    // The drones every array of the chunk holds (all of them: the arrays of a batch have
    // one length), which is what makes a whole group's unchecked loads and stores sound.
    let len = chunk.status.len().min(K::State::len(&chunk.state)).min(<Metrics as LaneSoa>::len(&chunk.metrics));
    for off in (0..len).step_by(W) {
        // The next group's state, metrics and status, fetched while this one steps (one
        // hint per 16-drone line: two per component for a 32-lane group).
        let next = off + W;
        if next < len && next.is_multiple_of(LANES) {
            for line in (next..next + W).step_by(LANES) {
                K::State::prefetch(&chunk.state, line);
                <Metrics as LaneSoa>::prefetch(&chunk.metrics, line);
                prefetch(chunk.status, line);
            }
        }
        // A whole group moves straight between the arrays and its lanes; the short tail
        // of a chunk (its last group) goes through the out-of-line tail functions.
        let whole = off + W <= len;
        // SAFETY: `whole` only when `off + W <= len`, the drones every array holds.
        let (mut state, mut metrics) = unsafe {
            (K::State::load::<W>(&chunk.state, off, whole), <Metrics as LaneSoa>::load::<W>(&chunk.metrics, off, whole))
        };
        let mut status = load_status::<W>(&chunk.status[off..]);
        kernel.run_group(chunk.start + off, &mut state, &mut metrics, &mut status);
        match whole {
            // SAFETY: as for the loads.
            true => unsafe {
                K::State::store::<W>(&mut chunk.state, off, &state);
                <Metrics as LaneSoa>::store::<W>(&mut chunk.metrics, off, &metrics);
            },
            false => {
                K::State::store_tail::<W>(&mut chunk.state, off, &state);
                <Metrics as LaneSoa>::store_tail::<W>(&mut chunk.metrics, off, &metrics);
            }
        }
        store_status(&status, &mut chunk.status[off..]);
    }
}

/// Groups of at most this many lanes load and store a short tail in line (one load or
/// conditional store per lane and component); wider ones through out-of-line functions.
/// A tiny batch is all tail: a call per component (a `memcpy` each way, before) was a
/// third of its lockstep `step(1)`, and a call per group copies the group.
pub(crate) const INLINE_TAIL_LANES: usize = 8;

/// The lanes of a short tail `src` (fewer than `W` values, the last one repeated): in
/// line up to [`INLINE_TAIL_LANES`] lanes, else through the out-of-line [`Lanes::load`].
#[inline(always)]
pub(crate) fn tail_lanes<const W: usize>(src: &[f32]) -> Lanes<W> {
    if const { W <= INLINE_TAIL_LANES } {
        Lanes::load_short(src)
    } else {
        Lanes::load(src)
    }
}

/// The status codes of the `W` drones at the start of `codes` as lanes (a short tail
/// repeats its last drone). A whole group converts in vector instructions; the lane loop
/// with a per-lane fallback it replaces was scalar, a tenth of a learning loop's
/// `step(1)`.
#[inline(always)]
fn load_status<const W: usize>(codes: &[u32]) -> Lanes<W> {
    match codes.first_chunk::<W>() {
        Some(codes) => {
            let mut out = [0.0; W];
            for (o, &c) in out.iter_mut().zip(codes) {
                *o = c as f32;
            }
            Lanes(out)
        }
        None => load_status_tail(codes),
    }
}

#[cold]
#[inline(never)]
fn load_status_tail<const W: usize>(codes: &[u32]) -> Lanes<W> {
    let last = codes.last().copied().unwrap_or(0);
    Lanes::from_fn(|l| codes.get(l).copied().unwrap_or(last) as f32)
}

/// Stores the status lanes into `codes` (only as many as `codes` holds).
#[inline(always)]
fn store_status<const W: usize>(status: &Lanes<W>, codes: &mut [u32]) {
    match codes.first_chunk_mut::<W>() {
        Some(codes) => {
            for (c, &s) in codes.iter_mut().zip(&status.0) {
                *c = status_code(s);
            }
        }
        None => store_status_tail(&status.0, codes),
    }
}

#[cold]
#[inline(never)]
fn store_status_tail(status: &[f32], codes: &mut [u32]) {
    for (c, &s) in codes.iter_mut().zip(status) {
        *c = status_code(s);
    }
}

/// 2²³: the smallest `f32` whose unit in the last place is 1.
const WHOLE_NUMBER_BIAS: f32 = 8_388_608.0;

/// The status code a status lane holds. Codes are small whole numbers (below 2²³), so
/// adding 2²³ puts the code in the low mantissa bits, exactly: an add and an integer
/// subtract, which vectorize. (`s as u32`, with its saturation for out-of-range values,
/// was compiled to a scalar conversion and two compares per lane: 3 % of a learning
/// loop's `step(1)` at 65 536 drones.)
#[inline(always)]
fn status_code(s: f32) -> u32 {
    (s + WHOLE_NUMBER_BIAS).to_bits().wrapping_sub(WHOLE_NUMBER_BIAS.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Loads every group of a 37-drone state (whole groups and a short tail), checks each
    /// lane, adds 0.5 to it and stores the group back.
    fn round_trip_groups<const W: usize>() {
        let n = 37;
        let mut state = QuadState::zeros(n);
        let mut component = 0;
        state.map_mut(|column| {
            column.iter_mut().enumerate().for_each(|(i, v)| *v = (1000 * component + i) as f32);
            component += 1;
        });
        let original = state.clone();
        let shared = state.share();
        // SAFETY: the only slice taken from `shared`.
        let mut slice = unsafe { <QuadState as LaneSoa>::chunk(&shared, 0, n) };
        assert_eq!(<QuadState as LaneSoa>::len(&slice), n);
        for off in (0..n).step_by(W) {
            let whole = off + W <= n;
            // SAFETY: `whole` only when the group's drones are all in the slice.
            let mut group = unsafe { <QuadState as LaneSoa>::load::<W>(&slice, off, whole) };
            group.zip_with(&slice, |lanes, src| {
                for (l, v) in lanes.0.iter_mut().enumerate() {
                    // Lanes past the end repeat the last drone.
                    assert_eq!(*v, src[(off + l).min(n - 1)], "{W} lanes, drone {off} + {l}");
                    *v += 0.5;
                }
            });
            match whole {
                // SAFETY: as for the load.
                true => unsafe { <QuadState as LaneSoa>::store::<W>(&mut slice, off, &group) },
                false => <QuadState as LaneSoa>::store_tail::<W>(&mut slice, off, &group),
            }
        }
        let mut after = original.clone();
        after.map_mut(|column| column.iter_mut().for_each(|v| *v += 0.5));
        assert_eq!(state, after, "{W} lanes: every drone stored once, nothing past the end");
    }

    /// Tails of 1 drone (4 lanes: a broadcast) and of 5 (8 lanes in line, 16 and 32
    /// through the out-of-line functions).
    #[test]
    fn lane_groups_load_and_store_whole_groups_and_tails() {
        round_trip_groups::<4>();
        round_trip_groups::<8>();
        round_trip_groups::<16>();
        round_trip_groups::<32>();
    }

    #[test]
    fn status_codes_round_trip_through_lanes() {
        // Codes up to 2^20 (every 997th, then the engine's 0-3), in whole groups and a tail.
        for w in [4usize, 32] {
            let codes: Vec<u32> = (0..(1u32 << 20)).step_by(997).chain(0..4).collect();
            let mut back = vec![u32::MAX; codes.len()];
            for off in (0..codes.len()).step_by(w) {
                match w {
                    4 => store_status(&load_status::<4>(&codes[off..]), &mut back[off..]),
                    _ => store_status(&load_status::<32>(&codes[off..]), &mut back[off..]),
                }
            }
            assert_eq!(back, codes, "{w} lanes");
        }
        assert_eq!(status_code(3.0), 3);
        assert_eq!(status_code(0.0), 0);
    }
}
