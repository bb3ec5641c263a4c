//! Robustness: randomized bad input (mutated scenario and sweep files, action arrays,
//! per-drone parameters at the edges of validity), faults (a sweep killed and resumed, a
//! GPU lost mid-sweep) and what the command line says about them. Every randomized test
//! is seeded (`QUADBATCH_ROBUST_SEED` overrides the seed) and prints its seed and the
//! failing input when a case panics.

mod actions;
mod cli;
mod faults;
mod mutate;
mod params;
mod resume;

use std::panic::{catch_unwind, AssertUnwindSafe};

/// SplitMix64: a small, fast, seedable generator for test inputs.
pub struct Rng(u64);

impl Rng {
    /// A generator for `seed`.
    pub fn new(seed: u64) -> Rng {
        Rng(seed)
    }

    /// The next 64 random bits.
    pub fn next_u64(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
        z ^ (z >> 31)
    }

    /// Uniform in `[0, n)` (`n > 0`).
    pub fn below(&mut self, n: usize) -> usize {
        (self.next_u64() % n as u64) as usize
    }

    /// Uniform in `[0, 1)`.
    pub fn unit(&mut self) -> f64 {
        (self.next_u64() >> 11) as f64 / (1u64 << 53) as f64
    }

    /// True with probability `p`.
    pub fn chance(&mut self, p: f64) -> bool {
        self.unit() < p
    }

    /// One of `items`.
    pub fn pick<'a, T>(&mut self, items: &'a [T]) -> &'a T {
        &items[self.below(items.len())]
    }
}

/// The seed of a randomized test: `QUADBATCH_ROBUST_SEED` if set, else `default`.
pub fn seed(default: u64) -> u64 {
    std::env::var("QUADBATCH_ROBUST_SEED").ok().and_then(|s| s.parse().ok()).unwrap_or(default)
}

/// Runs `f`; a panic becomes a test failure naming the test's seed, the case and its
/// input (`describe`).
pub fn no_panic<T>(test: &str, seed: u64, case: usize, describe: impl FnOnce() -> String, f: impl FnOnce() -> T) -> T {
    match catch_unwind(AssertUnwindSafe(f)) {
        Ok(v) => v,
        Err(payload) => {
            let msg = payload
                .downcast_ref::<String>()
                .cloned()
                .or_else(|| payload.downcast_ref::<&str>().map(|s| s.to_string()))
                .unwrap_or_default();
            panic!(
                "{test}: case {case} panicked ({msg}); rerun with QUADBATCH_ROBUST_SEED={seed}\n--- input ---\n{}",
                describe()
            )
        }
    }
}
