//! Counter-based random numbers keyed by `(seed, drone, step, stream)`.
//!
//! Integer-only (32-bit multiplies, xors and shifts), so a WGSL twin gives the same bits.
//! There is no generator state: the value for a key is a pure function of the key, so
//! results do not depend on the order in which drones are processed.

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

/// A uniformly distributed `u32` for the key `(seed, drone, step, stream)`.
#[inline(always)]
pub fn hash_key(seed: u64, drone: u32, step: u32, stream: u32) -> u32 {
    let mut h = mix32((seed as u32) ^ 0x9e37_79b9);
    h = mix32(h ^ (seed >> 32) as u32);
    h = mix32(h ^ drone);
    h = mix32(h ^ step.wrapping_mul(0x85eb_ca6b));
    mix32(h ^ stream.wrapping_mul(0xc2b2_ae35))
}

/// A uniform sample in `[0, 1)` with 24 random bits.
#[inline(always)]
pub fn uniform(seed: u64, drone: u32, step: u32, stream: u32) -> f32 {
    (hash_key(seed, drone, step, stream) >> 8) as f32 * (1.0 / 16_777_216.0)
}

/// A uniform sample in `[lo, hi)`.
#[inline(always)]
pub fn uniform_range(seed: u64, drone: u32, step: u32, stream: u32, lo: f32, hi: f32) -> f32 {
    lo + (hi - lo) * uniform(seed, drone, step, stream)
}

/// A standard normal sample (Box–Muller on two streams `2·stream` and `2·stream + 1`).
pub fn normal(seed: u64, drone: u32, step: u32, stream: u32) -> f32 {
    let u1 = 1.0 - uniform(seed, drone, step, stream.wrapping_mul(2)) as f64; // (0, 1]
    let u2 = uniform(seed, drone, step, stream.wrapping_mul(2).wrapping_add(1)) as f64;
    ((-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()) as f32
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn uniform_moments_and_independence() {
        let n = 200_000u32;
        let (mut s, mut s2, mut cross) = (0.0f64, 0.0f64, 0.0f64);
        for i in 0..n {
            let a = uniform(7, i, 0, 0) as f64 - 0.5;
            let b = uniform(7, i, 0, 1) as f64 - 0.5; // another stream
            s += a;
            s2 += a * a;
            cross += a * b;
        }
        let n = n as f64;
        assert!((s / n).abs() < 0.005, "mean {}", s / n);
        assert!((s2 / n - 1.0 / 12.0).abs() < 0.002, "variance {}", s2 / n);
        assert!((cross / n / (1.0 / 12.0)).abs() < 0.01, "stream correlation {}", cross / n * 12.0);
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
}
