//! The CPU backend: rayon over chunks of drones; inside a chunk, a lane group of drones
//! at a time in [`Lanes`](crate::math::Lanes) (32 on AVX-512, 16 on AVX2 (8 for the
//! quadrotor's RK4), 4 on the baseline; fewer for small batches), advanced through all
//! requested steps while they sit in registers and L1. The step runs on the instruction set's register types
//! (`math::simd`: two `zmm`, two `ymm`, one `xmm` per value), one vector instruction per
//! operation.
//!
//! Results are bit-identical whatever the thread count (each drone's arithmetic does
//! not depend on the split), whatever lane count is dispatched to (no operation mixes
//! lanes), and between the AVX2 and AVX-512 levels, whose every batch size runs fused
//! multiply-adds ([`Real::mul_add`](crate::math::Real::mul_add)). The baseline level
//! (x86-64 without AVX2 + FMA, other architectures, `QUADBATCH_SIMD=portable`) rounds
//! products and sums apart: its results agree with the FMA levels' to rounding, not bit
//! for bit (see [`SimdLevel`]).
//!
//! The backend is vehicle-independent: a vehicle implements [`CpuVehicle`] (gather a
//! lane group's constants, turn a trajectory sample into its reference, run one step
//! on [`Lanes`](crate::math::Lanes)); the `kernel` module runs the step loop (trajectory
//! sampling, noise draws, control decimation) and `chunks` the threads and instruction
//! sets.

use crate::batch::Batch;

pub(crate) mod chunks;
pub(crate) mod kernel;
mod noise;
pub(crate) mod pool;
pub(crate) mod trajectory;

pub(crate) use chunks::impl_lane_soa;
pub use chunks::LaneSoa;
pub use kernel::{group_lanes, run, CpuVehicle, LaneArray, LaneCache, ANY_CONTROLLER};
pub(crate) use noise::draw_noise;
pub use noise::NoiseAxes;
pub use trajectory::LaneSample;

/// The fewest drones per chunk (a multiple of every lane count): what a chunk holds
/// in a small batch.
pub(crate) const CHUNK: usize = 256;

/// The most drones per chunk.
pub(crate) const MAX_CHUNK: usize = 2048;

/// Drones per chunk for a batch of `drones`: about eight chunks per thread of the
/// pool (so that a core slowed down by other work is balanced by the others), a multiple
/// of [`CHUNK`] from [`CHUNK`] to [`MAX_CHUNK`]. Fewer, longer tasks cost the pool less per
/// call: 65 536 drones in a learning loop's `step(1)` on a 2-vCPU Zen 5 EPYC (cascaded,
/// RK4, AVX-512) ran 1.21e8 drone-steps/s in 64 tasks of 1 024 and 1.20e8 in 16 of
/// 4 096 against 1.14e8 in 256 tasks of 256 (medians of six interleaved runs). Any size
/// gives the same bits: lane groups start at multiples of their width in the whole batch.
pub(crate) fn chunk_len(drones: usize) -> usize {
    let per_task = drones.div_ceil(8 * rayon::current_num_threads().max(1));
    per_task.next_multiple_of(CHUNK).clamp(CHUNK, MAX_CHUNK)
}

/// A call of at most this many drone-steps (drones × steps) runs on the calling thread
/// alone: sharing it with the thread pool costs a wake-up of a worker, which on
/// a 2-vCPU Zen 5 EPYC virtual machine is about 35 µs a call, longer than stepping
/// 1 024 drones once on one core. Measured there in a learning loop's `step(1)`, when the
/// pool took the whole call and the caller slept until it was done
/// (cascaded, drone-steps/s, Euler / RK4): 512 drones 1.5–2.8e7 / 1.5–2.0e7 in the pool
/// against 5.9–6.2e7 / 5.1–5.4e7 on the calling thread; 2 048 drones about even; from
/// 4 096 on the pool's two cores win.
pub(crate) const INLINE_DRONE_STEPS: usize = 1024;

/// A call of at most this many drone-steps that the pool shares starts on the calling
/// thread, which takes chunks from a shared counter with the pool's other threads as they
/// wake; a longer call is split by the pool's threads while the caller waits. Measured on
/// a 2-vCPU Zen 5 EPYC (cascaded, RK4, AVX-512, interleaved medians of 8–10 rounds): the
/// caller's start made a learning loop's `step(1)` of 4 096–16 384 drones 8–15 % faster
/// (one wake-up fewer on each call's critical path) and 32 768–65 536 drones about even,
/// while 65 536 drones at 10 and 100 steps per call ran 2 % slower than in the pool's
/// halves, whose threads each walk one contiguous run of chunks.
pub(crate) const CALLER_FIRST_DRONE_STEPS: usize = 65_536;

/// Lanes per group on the AVX-512 path: two `zmm` registers per value, two independent
/// dependency chains. On a Zen 5 EPYC, batches of 32 drones and more step 3–10 % faster
/// in these groups than in groups of one register ([`AVX512_SMALL_LANES`]; 65 536
/// drones, cascaded, RK4: 2.45e8 against 2.23e8 drone-steps/s).
pub const AVX512_LANES: usize = 32;
/// Lanes per group on the AVX-512 path for a batch of at most this many drones (and more
/// than [`AVX2_SMALL_LANES`]): one `zmm` register per value. 16 drones step twice as fast
/// in one such group as in a half-empty 32-lane one (Zen 5 EPYC).
pub const AVX512_SMALL_LANES: usize = 16;
/// Lanes per group on the AVX2 path: two `ymm` registers per value, two independent
/// dependency chains. The quadrotor's RK4 steps in groups of one register
/// ([`AVX2_SMALL_LANES`]; [`CpuVehicle::AVX2_RK4_ONE_REGISTER`]) instead: its four stages
/// keep the state, the running sum and a derivative alive at once, which in two
/// registers per value spill to the stack (on a Zen 3 EPYC, 65 536 drones, 100 steps per
/// call, one-register groups ran RK4 1.25–1.3× as fast and Euler 0.94–1.04×).
pub const AVX2_LANES: usize = 16;
/// Lanes per group on the AVX2 path for a batch of at most this many drones, and for the
/// quadrotor's RK4: one `ymm` register per value. One such group costs about 0.7× a
/// 16-lane group (Zen 3 EPYC, 8 drones: 2.3e7 against 1.5e7 drone-steps/s with Euler).
pub const AVX2_SMALL_LANES: usize = 8;
/// The largest batch that steps in [`PORTABLE_LANES`]-lane groups on the AVX2 path (one
/// `xmm` per value: a single drone steps 1.2× faster than in an 8-lane group on a Zen 3
/// EPYC). The bits are the same whatever the lanes.
pub const AVX2_TINY_BATCH: usize = 4;
/// Lanes per group on the baseline path: one 128-bit register (SSE2 on x86-64, NEON on
/// AArch64).
pub const PORTABLE_LANES: usize = 4;

/// Instruction set the CPU backend's inner loops are compiled for, chosen at run time.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SimdLevel {
    /// AVX-512 (F, VL, DQ, BW): groups of 32 lanes, two `zmm` registers per value (16
    /// lanes, one register, for a batch of 9–16 drones).
    Avx512,
    /// AVX2 + FMA, in groups of 16 lanes ([`Real::mul_add`](crate::math::Real::mul_add)
    /// fused, as on AVX-512; nothing else contracted).
    Avx2,
    /// Whatever the binary was compiled for (SSE2 on a portable x86-64 build), in groups
    /// of 4 lanes.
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
            // AVX-512 includes the AVX2 level: its chunk loop also runs the narrow
            // `ymm` and `xmm` groups of small batches, with AVX2's FMA.
            if is_x86_feature_detected!("avx2")
                && is_x86_feature_detected!("fma")
                && is_x86_feature_detected!("avx512f")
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

    /// Drones per lane group on this level for a large batch ([`SimdLevel::lanes_for`]
    /// gives the lanes of a small one). On AVX2 a value of the step takes two registers:
    /// two independent dependency chains, faster than one register per value on large
    /// batches (see [`AVX2_LANES`]).
    pub fn lanes(self) -> usize {
        match self {
            SimdLevel::Avx512 => AVX512_LANES,
            SimdLevel::Avx2 => AVX2_LANES,
            SimdLevel::Portable => PORTABLE_LANES,
        }
    }

    /// Drones per lane group for a batch of `drones` on this level: [`SimdLevel::lanes`],
    /// except for small batches on AVX2 and AVX-512 machines: [`PORTABLE_LANES`] up to
    /// [`AVX2_TINY_BATCH`] drones, [`AVX2_SMALL_LANES`] up to that many (the AVX2 path's
    /// small groups, which an AVX-512 processor runs in its own chunk loop: on a Zen 5, 8 drones stepped
    /// one at a time ran 2.5e7 drone-steps/s with Euler in one 8-lane group against 1.3e7
    /// in a 16-lane one), and on AVX-512 [`AVX512_SMALL_LANES`] up to that many. A
    /// vehicle may step RK4 in narrower groups on AVX2 ([`group_lanes`]).
    pub fn lanes_for(self, drones: usize) -> usize {
        match self {
            SimdLevel::Avx2 | SimdLevel::Avx512 if drones <= AVX2_TINY_BATCH => PORTABLE_LANES,
            SimdLevel::Avx2 | SimdLevel::Avx512 if drones <= AVX2_SMALL_LANES => AVX2_SMALL_LANES,
            SimdLevel::Avx512 if drones <= AVX512_SMALL_LANES => AVX512_SMALL_LANES,
            level => level.lanes(),
        }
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

    /// Advances every drone of `batch` by `steps` physics steps (the vehicle's
    /// [`CpuVehicle::advance`]); `cache` holds the batch's constants in lanes between
    /// calls (laid out again when they change).
    pub fn advance<V: CpuVehicle>(&self, batch: &mut Batch<V>, cache: &mut LaneCache<V>, steps: u32) {
        V::advance(self.simd, batch, cache, steps);
    }
}
