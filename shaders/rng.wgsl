// requires: (none)
//
// Twin of `src/rng.rs`: the counter-based generator keyed by (seed, drone, step, stream),
// integer-only, so every hash is the same `u32` on the CPU and the GPU and every sample
// below except `rng_uniform_range` the same `f32` bits (tested by `tests/gpu/rng.rs`).
// WGSL has no `u64`: the seed is passed as its two halves, `seed_lo = seed as u32` and
// `seed_hi = (seed >> 32) as u32`. `uniform` is a WGSL keyword, so Rust's `uniform` and
// `uniform_range` are `rng_uniform` and `rng_uniform_range` here. Rust's `normal`
// (Box–Muller in f64) has no twin: the GPU uses `normal_fast`.

/// Xored into the seed's low half before the first round (`rng::RNG_SEED_OFFSET`).
const RNG_SEED_OFFSET: u32 = 0x9e3779b9u;
/// Multiplier of the step counter (`rng::RNG_STEP_MUL`).
const RNG_STEP_MUL: u32 = 0x85ebca6bu;
/// Multiplier of the stream index (`rng::RNG_STREAM_MUL`).
const RNG_STREAM_MUL: u32 = 0xc2b2ae35u;
/// `√3 / 65536` in f32, bits `0x37ddb3d7` (`rng::NORMAL_FAST_SCALE`).
const NORMAL_FAST_SCALE: f32 = 0x1.bb67aep-16f;
/// `2 · 65536 − 2`, centres the sum of four 16-bit halves (`rng::NORMAL_FAST_CENTRE`).
const NORMAL_FAST_CENTRE: i32 = 131070i;

/// The "lowbias32" integer finalizer (C. Wellons, 2018): a bijection on `u32` with good
/// avalanche behaviour. (WGSL's `u32` multiply wraps, like Rust's `wrapping_mul`.)
fn mix32(x_in: u32) -> u32 {
    var x = x_in;
    x ^= x >> 16u;
    x *= 0x7feb352du;
    x ^= x >> 15u;
    x *= 0x846ca68bu;
    x ^= x >> 16u;
    return x;
}

/// The per-drone part of `hash_key`: its first three rounds (seed low half, seed high
/// half, drone). Compute it once per drone and pass it to `hash_step` every step.
fn drone_key(seed_lo: u32, seed_hi: u32, drone: u32) -> u32 {
    let h = mix32(seed_lo ^ RNG_SEED_OFFSET);
    let h2 = mix32(h ^ seed_hi);
    return mix32(h2 ^ drone);
}

/// The per-step part of `hash_key`: its last two rounds (step, stream), applied to a
/// `drone_key`. `hash_step(drone_key(lo, hi, d), s, k) == hash_key(lo, hi, d, s, k)`.
fn hash_step(key: u32, step: u32, stream: u32) -> u32 {
    let h = mix32(key ^ (step * RNG_STEP_MUL));
    return mix32(h ^ (stream * RNG_STREAM_MUL));
}

/// A uniformly distributed `u32` for the key `(seed, drone, step, stream)`, the seed given
/// as its halves `seed_lo`, `seed_hi`: five `mix32` rounds, `drone_key` then `hash_step`.
fn hash_key(seed_lo: u32, seed_hi: u32, drone: u32, step: u32, stream: u32) -> u32 {
    return hash_step(drone_key(seed_lo, seed_hi, drone), step, stream);
}

/// A uniform sample in `[0, 1)` with 24 random bits (the top 24 of `hash_key`; exact in
/// f32) (Rust `rng::uniform`).
fn rng_uniform(seed_lo: u32, seed_hi: u32, drone: u32, step: u32, stream: u32) -> f32 {
    return f32(hash_key(seed_lo, seed_hi, drone, step, stream) >> 8u) * (1.0 / 16777216.0);
}

/// A uniform sample in `[lo, hi)`: `lo + (hi − lo) · u` (Rust `rng::uniform_range`).
/// Floating point: equal to the CPU's to rounding (the compiler may fuse the multiply-add).
fn rng_uniform_range(seed_lo: u32, seed_hi: u32, drone: u32, step: u32, stream: u32, lo: f32, hi: f32) -> f32 {
    return lo + (hi - lo) * rng_uniform(seed_lo, seed_hi, drone, step, stream);
}

/// `normal_fast` from the two 32-bit hashes of its streams `2·stream`, `2·stream + 1`: the
/// four 16-bit halves summed (below 2^18), centred, times `√3 / 65536`.
fn normal_fast_from_hashes(h1: u32, h2: u32) -> f32 {
    let sum = (h1 & 0xffffu) + (h1 >> 16u) + (h2 & 0xffffu) + (h2 >> 16u);
    return f32(i32(sum) - NORMAL_FAST_CENTRE) * NORMAL_FAST_SCALE;
}

/// A cheap, approximately standard normal sample, the same bits as the CPU's: Irwin–Hall
/// with four uniforms. The hashes of streams `2·stream` and `2·stream + 1` are split into
/// four 16-bit halves `h_k`, `u_k = (h_k + ½) / 65536`, `n = (u₁ + u₂ + u₃ + u₄ − 2) · √3`:
/// mean 0, variance 1, support ±2√3 (tails truncated at 3.46σ). It is an exact integer
/// times one constant (one correctly rounded multiply, nothing to fuse), branch-free and
/// without transcendentals, which is why the step's gusts use it (see `rng::normal_fast`).
fn normal_fast(seed_lo: u32, seed_hi: u32, drone: u32, step: u32, stream: u32) -> f32 {
    return normal_fast_keyed(drone_key(seed_lo, seed_hi, drone), step, stream);
}

/// `normal_fast` from a precomputed `drone_key`:
/// `normal_fast_keyed(drone_key(lo, hi, d), s, k) == normal_fast(lo, hi, d, s, k)`.
fn normal_fast_keyed(key: u32, step: u32, stream: u32) -> f32 {
    let k2 = stream * 2u;
    return normal_fast_from_hashes(hash_step(key, step, k2), hash_step(key, step, k2 + 1u));
}
