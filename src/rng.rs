//! Counter-based random numbers keyed by `(seed, drone, step, stream)`.
//!
//! Integer-only (32-bit multiplies, xors and shifts), so a WGSL twin gives the same bits
//! (`shaders/rng.wgsl`: the same functions with the same names, except `uniform` →
//! `rng_uniform`, because `uniform` is a WGSL keyword, and the `u64` seed passed as two
//! `u32` halves; tested bit for bit by the integration test `gpu::rng`).
//! There is no generator state: the value for a key is a pure function of the key, so
//! results do not depend on the order in which drones are processed.
//!
//! The key is hashed in five [`mix32`] rounds: seed low half, seed high half, drone,
//! step, stream. [`drone_key`] is the first three (computed once per drone) and
//! [`hash_step`] the last two (per step and stream), so a step's hot loop pays two rounds
//! per sample: `hash_step(drone_key(seed, d), s, k) == hash_key(seed, d, s, k)`.
//!
//! Samples: [`uniform`] (24 bits, exact in `f32`), [`uniform_range`], [`normal`]
//! (Box–Muller in `f64`: host only, no WGSL twin) and [`normal_fast`] (Irwin–Hall of four
//! 16-bit uniforms, one rounded `f32` multiply: the same bits on the GPU; what the step
//! uses for gusts). The `*_lanes` forms do the same for a lane group of drones at once, written
//! as fixed-size element-wise loops so that LLVM vectorizes them.

use crate::math::Lanes;

/// The "lowbias32" integer finalizer (C. Wellons, 2018): a bijection on `u32` with good
/// avalanche behaviour.
#[inline(always)]
pub fn mix32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// Xored into the seed's low half before the first round, so that seed 0 does not start
/// from `mix32(0) = 0` (the golden-ratio constant `⌊2³²/φ⌋`). WGSL: `RNG_SEED_OFFSET`.
pub const RNG_SEED_OFFSET: u32 = 0x9e37_79b9;
/// Odd multiplier spreading the step counter before its round (from murmur3's
/// finalizer). WGSL: `RNG_STEP_MUL`.
pub const RNG_STEP_MUL: u32 = 0x85eb_ca6b;
/// Odd multiplier spreading the stream index before its round (from murmur3's
/// finalizer). WGSL: `RNG_STREAM_MUL`.
pub const RNG_STREAM_MUL: u32 = 0xc2b2_ae35;

/// The per-drone part of [`hash_key`]: its first three rounds (seed low half, seed high
/// half, drone). Compute it once per drone and pass it to [`hash_step`] every step.
#[inline(always)]
pub fn drone_key(seed: u64, drone: u32) -> u32 {
    let h = mix32((seed as u32) ^ RNG_SEED_OFFSET);
    let h = mix32(h ^ (seed >> 32) as u32);
    mix32(h ^ drone)
}

/// The per-step part of [`hash_key`]: its last two rounds (step, stream), applied to a
/// [`drone_key`]. `hash_step(drone_key(seed, d), s, k) == hash_key(seed, d, s, k)`.
#[inline(always)]
pub fn hash_step(drone_key: u32, step: u32, stream: u32) -> u32 {
    let h = mix32(drone_key ^ step.wrapping_mul(RNG_STEP_MUL));
    mix32(h ^ stream.wrapping_mul(RNG_STREAM_MUL))
}

/// A uniformly distributed `u32` for the key `(seed, drone, step, stream)`: five
/// [`mix32`] rounds, [`drone_key`] then [`hash_step`].
#[inline(always)]
pub fn hash_key(seed: u64, drone: u32, step: u32, stream: u32) -> u32 {
    hash_step(drone_key(seed, drone), step, stream)
}

/// A uniform sample in `[0, 1)` with 24 random bits (the top 24 of [`hash_key`]; exact in
/// `f32`).
#[inline(always)]
pub fn uniform(seed: u64, drone: u32, step: u32, stream: u32) -> f32 {
    (hash_key(seed, drone, step, stream) >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform sample in `[lo, hi)`: `lo + (hi − lo) · u`. (Floating point: the WGSL twin
/// agrees to rounding, not necessarily bit for bit, since a GPU compiler may fuse the
/// multiply-add.)
#[inline(always)]
pub fn uniform_range(seed: u64, drone: u32, step: u32, stream: u32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uniform(seed, drone, step, stream)
}

/// A standard normal sample (Box–Muller on two streams `2·stream` and `2·stream + 1`).
/// Computed in `f64` with `ln` and `cos`, for host-side use only; the step and the GPU
/// use [`normal_fast`].
pub fn normal(seed: u64, drone: u32, step: u32, stream: u32) -> f32 {
    let u1 = 1.0 - uniform(seed, drone, step, stream.wrapping_mul(2)) as f64; // (0, 1]
    let u2 = uniform(seed, drone, step, stream.wrapping_mul(2).wrapping_add(1)) as f64;
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

/// `√3 / 65536` in `f32`: the scale of [`normal_fast`]'s centred integer sum. Equal to
/// `(√3 as f32) / 65536` (dividing by a power of two is exact); bits `0x37ddb3d7`, WGSL
/// `NORMAL_FAST_SCALE = 0x1.bb67aep-16f`.
pub const NORMAL_FAST_SCALE: f32 = 1.732_050_8 / 65_536.0;

/// `2 · 65536 − 2`: subtracting it from the sum of the four 16-bit halves centres it
/// (`Σ (h_k + ½) / 65536 − 2 = (Σ h_k − 131070) / 65536`). WGSL: `NORMAL_FAST_CENTRE`.
pub const NORMAL_FAST_CENTRE: i32 = 131_070;

/// [`normal_fast`] from the two 32-bit hashes of its streams `2·stream`, `2·stream + 1`.
#[inline(always)]
fn normal_fast_from_hashes(h1: u32, h2: u32) -> f32 {
    let sum = (h1 & 0xffff) + (h1 >> 16) + (h2 & 0xffff) + (h2 >> 16); // < 2^18
    (sum as i32 - NORMAL_FAST_CENTRE) as f32 * NORMAL_FAST_SCALE
}

/// A cheap, approximately standard normal sample that the GPU reproduces bit for bit:
/// Irwin–Hall with four uniforms. The 32-bit hashes of streams `2·stream` and
/// `2·stream + 1` are split into four 16-bit halves `h_k`, `u_k = (h_k + ½) / 65536`, and
/// `n = (u₁ + u₂ + u₃ + u₄ − 2) · √3`: mean 0, variance 1 (to 2·10⁻¹⁰), kurtosis 2.7.
///
/// The support is `±2√3 ≈ ±3.46`: the tails are truncated at 3.46σ (and thinner than a
/// Gaussian's before that). That is the price of what the step needs for its gusts: the
/// value is an exact integer (`Σ h_k − 131070`, below 2²⁴) times one constant, a single
/// correctly rounded `f32` multiply, so the CPU lanes and the GPU give the same bits;
/// there is no branch, `ln` or `cos` (Box–Muller's, which GPUs approximate differently),
/// and it vectorizes over 16 lanes. A gust is the sum of many such samples filtered over
/// its correlation time, so its distribution is close to normal anyway.
#[inline(always)]
pub fn normal_fast(seed: u64, drone: u32, step: u32, stream: u32) -> f32 {
    normal_fast_keyed(drone_key(seed, drone), step, stream)
}

/// [`normal_fast`] from a precomputed [`drone_key`]:
/// `normal_fast_keyed(drone_key(seed, d), s, k) == normal_fast(seed, d, s, k)`.
#[inline(always)]
pub fn normal_fast_keyed(drone_key: u32, step: u32, stream: u32) -> f32 {
    let stream = stream.wrapping_mul(2);
    normal_fast_from_hashes(hash_step(drone_key, step, stream), hash_step(drone_key, step, stream.wrapping_add(1)))
}

/// [`drone_key`] of `W` drones at once.
#[inline(always)]
pub fn drone_key_lanes<const W: usize>(seed: u64, drones: &[u32; W]) -> [u32; W] {
    let mut out = [0u32; W];
    for l in 0..W {
        out[l] = drone_key(seed, drones[l]);
    }
    out
}

/// [`hash_step`] of `W` drone keys at once (same step and stream), written as
/// element-wise fixed-size loops so that LLVM keeps it in vector registers.
#[inline(always)]
pub fn hash_step_lanes<const W: usize>(drone_keys: &[u32; W], step: u32, stream: u32) -> [u32; W] {
    let (s, k) = (step.wrapping_mul(RNG_STEP_MUL), stream.wrapping_mul(RNG_STREAM_MUL));
    let mut h = [0u32; W];
    for l in 0..W {
        h[l] = mix32(drone_keys[l] ^ s);
    }
    for x in &mut h {
        *x = mix32(*x ^ k);
    }
    h
}

/// [`normal_fast_keyed`] of `W` drone keys at once (same step and stream).
#[inline(always)]
pub fn normal_fast_lanes<const W: usize>(drone_keys: &[u32; W], step: u32, stream: u32) -> Lanes<W> {
    let stream = stream.wrapping_mul(2);
    let h1 = hash_step_lanes(drone_keys, step, stream);
    let h2 = hash_step_lanes(drone_keys, step, stream.wrapping_add(1));
    let mut out = [0.0f32; W];
    for l in 0..W {
        out[l] = normal_fast_from_hashes(h1[l], h2[l]);
    }
    Lanes(out)
}

/// The random streams of the step. A `normal` stream `k` is
/// [`normal_fast_keyed`]`(key, step, k)` (hash streams `2k`, `2k + 1`); a `hash` stream
/// is [`hash_step`]`(key, step, k)`. The key is [`drone_key`]`(seed, id_offset + drone)`.
pub mod streams {
    /// Normal streams of the gust innovations, x, y, z.
    pub const GUST: u32 = 0;
    /// Normal streams of the force-impulse components, x, y, z.
    pub const IMPULSE_FORCE: u32 = 3;
    /// Normal streams of the torque-impulse components, x, y, z.
    pub const IMPULSE_TORQUE: u32 = 6;
    /// Hash stream whose top 24 bits, as a uniform in [0, 1), decide whether an impulse
    /// hits (`u < rate · dt`).
    pub const IMPULSE_TRIGGER: u32 = 64;
    /// Normal streams of the gust's stationary initial draw, x, y, z, drawn on the host
    /// at step 0 (a stream of its own, so that no step of a run repeats it).
    pub const GUST_INIT: u32 = 9;
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)]
mod tests {
    use super::*;
    use crate::math::LANES;

    /// Seeds the tests draw from: small, with only the high half set, and all ones.
    const SEEDS: [u64; 4] = [7, 1 << 32 | 3, 0xdead_beef_0000_0001, u64::MAX];

    /// Sample size of the statistical tests. With `n` samples the mean of a variable of
    /// standard deviation σ has standard error σ/√n; every tolerance below is 5 standard
    /// errors of its estimator (the seeds are fixed, so the tests are deterministic; 5σ
    /// just says the bound is not tuned to these seeds).
    const N: u32 = 200_000;

    /// The normalized correlation `E[ab] / (σ_a σ_b)` of centred samples, its tolerance
    /// 5/√n (for independent samples, `ab` has variance `σ_a² σ_b²`).
    fn assert_uncorrelated(what: &str, pairs: impl Iterator<Item = (f64, f64)>, var: f64) {
        let (mut cross, mut n) = (0.0f64, 0.0f64);
        for (a, b) in pairs {
            cross += a * b;
            n += 1.0;
        }
        let rho = cross / n / var;
        let tol = 5.0 / n.sqrt();
        assert!(rho.abs() < tol, "{what}: correlation {rho} (tolerance {tol})");
    }

    #[test]
    fn uniform_moments_and_independence() {
        // Centred uniform a = u − ½: variance 1/12, Var(a²) = 1/80 − 1/144 = 1/180.
        let var = 1.0 / 12.0;
        for seed in SEEDS {
            let (mut s, mut s2) = (0.0f64, 0.0f64);
            for i in 0..N {
                let a = uniform(seed, i, 0, 0) as f64 - 0.5;
                s += a;
                s2 += a * a;
            }
            let n = N as f64;
            let (mean_tol, var_tol) = (5.0 * (var / n).sqrt(), 5.0 * (1.0 / 180.0 / n).sqrt());
            assert!((s / n).abs() < mean_tol, "seed {seed:#x}: mean {} (tolerance {mean_tol})", s / n);
            assert!((s2 / n - var).abs() < var_tol, "seed {seed:#x}: variance {} (tolerance {var_tol})", s2 / n);
            let u = |d: u32, t: u32, k: u32| uniform(seed, d, t, k) as f64 - 0.5;
            assert_uncorrelated("streams 0, 1", (0..N).map(|i| (u(i, 0, 0), u(i, 0, 1))), var);
            assert_uncorrelated("neighbouring drones", (0..N).map(|i| (u(i, 5, 2), u(i + 1, 5, 2))), var);
            assert_uncorrelated("neighbouring steps", (0..N).map(|i| (u(3, i, 2), u(3, i + 1, 2))), var);
            assert_uncorrelated("neighbouring streams", (0..N).map(|i| (u(11, 9, i), u(11, 9, i + 1))), var);
        }
    }

    #[test]
    fn keys_are_distinct_and_reproducible() {
        assert_eq!(hash_key(1, 2, 3, 4), hash_key(1, 2, 3, 4));
        assert_ne!(hash_key(1, 2, 3, 4), hash_key(1, 3, 3, 4));
        assert_ne!(hash_key(1, 2, 3, 4), hash_key(2, 2, 3, 4));
        assert_ne!(hash_key(1, 2, 3, 4), hash_key(1 << 32 | 1, 2, 3, 4));
        let z: f64 = (0..100_000).map(|i| normal(3, i, 0, 0) as f64).map(|x| x * x).sum::<f64>() / 1e5;
        assert!((z - 1.0).abs() < 0.02, "normal variance {z}");
    }

    /// The hash as it was first written (five rounds inline): the split into
    /// `drone_key` + `hash_step` must not change a single output.
    fn hash_key_reference(seed: u64, drone: u32, step: u32, stream: u32) -> u32 {
        let mut h = mix32((seed as u32) ^ 0x9e37_79b9);
        h = mix32(h ^ (seed >> 32) as u32);
        h = mix32(h ^ drone);
        h = mix32(h ^ step.wrapping_mul(0x85eb_ca6b));
        mix32(h ^ stream.wrapping_mul(0xc2b2_ae35))
    }

    /// Keys covering small values, values near `u32::MAX` and high seed bits.
    fn edge_keys() -> impl Iterator<Item = (u64, u32, u32, u32)> {
        let seeds = [0u64, 1, 0xffff_ffff, 1 << 32, 0x8000_0000_0000_0000, u64::MAX];
        let small = [0u32, 1, 2, 0x7fff_ffff, 0x8000_0000, u32::MAX - 1, u32::MAX];
        seeds.into_iter().flat_map(move |seed| {
            small
                .into_iter()
                .flat_map(move |d| small.into_iter().flat_map(move |s| small.into_iter().map(move |k| (seed, d, s, k))))
        })
    }

    #[test]
    fn split_hash_equals_hash_key() {
        for (seed, d, s, k) in edge_keys() {
            let key = drone_key(seed, d);
            let h = hash_key(seed, d, s, k);
            assert_eq!(h, hash_key_reference(seed, d, s, k), "({seed:#x}, {d}, {s}, {k})");
            assert_eq!(hash_step(key, s, k), h, "({seed:#x}, {d}, {s}, {k})");
            assert_eq!(normal_fast_keyed(key, s, k).to_bits(), normal_fast(seed, d, s, k).to_bits());
        }
    }

    #[test]
    fn lanes_equal_scalar() {
        for seed in SEEDS {
            for base in [0u32, 16, u32::MAX - 15] {
                let drones: [u32; LANES] = std::array::from_fn(|l| base.wrapping_add(l as u32));
                let keys = drone_key_lanes(seed, &drones);
                for (step, stream) in [(0u32, 0u32), (1, 1), (12_345, 3), (u32::MAX, u32::MAX)] {
                    let h = hash_step_lanes(&keys, step, stream);
                    let n = normal_fast_lanes(&keys, step, stream);
                    for l in 0..LANES {
                        assert_eq!(keys[l], drone_key(seed, drones[l]));
                        assert_eq!(h[l], hash_key(seed, drones[l], step, stream));
                        assert_eq!(n.0[l].to_bits(), normal_fast(seed, drones[l], step, stream).to_bits());
                    }
                }
            }
        }
    }

    /// The integer form is the documented formula `(u₁ + u₂ + u₃ + u₄ − 2) · √3` evaluated
    /// in `f32`, bit for bit (every step before the last multiply is exact in `f32`).
    #[test]
    fn normal_fast_is_the_irwin_hall_formula() {
        let mut extremes = (f32::MAX, f32::MIN);
        for (seed, d, s, k) in edge_keys().chain((0..N).map(|i| (SEEDS[1], i, 7, 1))) {
            let k2 = k.wrapping_mul(2);
            let (h1, h2) = (hash_key(seed, d, s, k2), hash_key(seed, d, s, k2.wrapping_add(1)));
            let u = |h: u32| (h as f32 + 0.5) / 65_536.0;
            let formula = (u(h1 & 0xffff) + u(h1 >> 16) + u(h2 & 0xffff) + u(h2 >> 16) - 2.0) * 3.0f32.sqrt();
            let x = normal_fast(seed, d, s, k);
            assert_eq!(x.to_bits(), formula.to_bits(), "({seed:#x}, {d}, {s}, {k}): {x} vs {formula}");
            extremes = (extremes.0.min(x), extremes.1.max(x));
        }
        let bound = 2.0 * 3.0f32.sqrt();
        assert!(extremes.0 >= -bound && extremes.1 <= bound, "support {extremes:?}");
        // The extreme sums map to ±(131070 · √3 / 65536), just inside ±2√3.
        assert_eq!(normal_fast_from_hashes(0, 0), -131_070.0 * NORMAL_FAST_SCALE);
        assert_eq!(normal_fast_from_hashes(u32::MAX, u32::MAX), 131_070.0 * NORMAL_FAST_SCALE);
        assert_eq!(normal_fast_from_hashes(0x7fff_8000, 0x8000_7fff), 0.0);
        assert_eq!(NORMAL_FAST_SCALE, 3.0f32.sqrt() / 65_536.0);
        assert_eq!(NORMAL_FAST_SCALE.to_bits(), 0x37dd_b3d7);
    }

    #[test]
    fn normal_fast_moments_and_independence() {
        // Irwin–Hall(4) standardized: cumulants κ₂ = 1, κ₄ = −0.3, κ₆ = 3/7, κ₈ = −1.35,
        // so E[x²] = 1, E[x⁴] = κ₄ + 3 = 2.7, E[x⁸] = κ₈ + 28κ₆ + 35κ₄² + 210κ₄ + 105 =
        // 55.8: Var(x²) = 1.7 and Var(x⁴) = 55.8 − 2.7² = 48.51 (the 16-bit grid changes
        // these by ~10⁻¹⁰).
        for seed in SEEDS {
            let (mut s1, mut s2, mut s4) = (0.0f64, 0.0f64, 0.0f64);
            for i in 0..N {
                let x = normal_fast(seed, i, 0, 0) as f64;
                s1 += x;
                s2 += x * x;
                s4 += x * x * x * x;
            }
            let n = N as f64;
            let (m1, m2, m4) = (s1 / n, s2 / n, s4 / n);
            let (t1, t2, t4) = (5.0 / n.sqrt(), 5.0 * (1.7 / n).sqrt(), 5.0 * (48.51 / n).sqrt());
            assert!(m1.abs() < t1, "seed {seed:#x}: mean {m1} (tolerance {t1})");
            assert!((m2 - 1.0).abs() < t2, "seed {seed:#x}: variance {m2} (tolerance {t2})");
            assert!((m4 - 2.7).abs() < t4, "seed {seed:#x}: fourth moment {m4} (tolerance {t4})");
            let g = |d: u32, t: u32, k: u32| normal_fast(seed, d, t, k) as f64;
            assert_uncorrelated("streams 0, 1", (0..N).map(|i| (g(i, 0, 0), g(i, 0, 1))), 1.0);
            assert_uncorrelated("neighbouring drones", (0..N).map(|i| (g(i, 5, 2), g(i + 1, 5, 2))), 1.0);
            assert_uncorrelated("neighbouring steps", (0..N).map(|i| (g(3, i, 2), g(3, i + 1, 2))), 1.0);
            assert_uncorrelated("neighbouring streams", (0..N).map(|i| (g(11, 9, i), g(11, 9, i + 1))), 1.0);
            // Squares too: independence, not only zero correlation, of the magnitudes.
            let sq = |d: u32, t: u32| g(d, t, 4) * g(d, t, 4) - 1.0;
            assert_uncorrelated("squares of neighbouring steps", (0..N).map(|i| (sq(1, i), sq(1, i + 1))), 1.7);
        }
    }
}
