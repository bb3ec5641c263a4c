//! Gain sets from the validated dimensions: grid, uniform random, Latin hypercube, Sobol.
//!
//! Every draw comes from the counter-based generator of [`crate::rng`] keyed by the gain
//! set's index, so a gain set does not depend on which shard or batch computes it.

use super::gains::{GainName, GainSet};
use super::spec::{Dimension, Method, SweepSpec};
use crate::error::{Error, Result};
use crate::rng::{hash_key, uniform};

/// Most gains a Sobol sweep can have (the direction numbers below).
pub const SOBOL_MAX_DIMS: usize = 15;

/// Stream offsets of the host-side draws (the seed is [`derived_seed`] of the spec's).
const STREAM_RANDOM: u32 = 0;
const STREAM_LHS_JITTER: u32 = 1000;

/// A seed for one purpose (`salt`), derived from the spec's seed so that host draws never
/// share keys with the in-step disturbance streams (which use the spec's seed itself).
pub fn derived_seed(seed: u64, salt: u32) -> u64 {
    let lo = hash_key(seed, salt, 0x5eed_0000, 1) as u64;
    let hi = hash_key(seed, salt, 0x5eed_0000, 2) as u64;
    hi << 32 | lo
}

/// Salt of the gain-sampling seed.
pub const SALT_GAINS: u32 = 0x6761_696e;
/// Salt of the per-drone spread seed.
pub const SALT_SPREAD: u32 = 0x7370_7264;

/// Every gain set of a sweep: `values[g * dims + k]` is gain `k` of set `g`.
#[derive(Clone, Debug, PartialEq)]
pub struct GainSets {
    names: Vec<GainName>,
    values: Vec<f32>,
    base: GainSet,
}

impl GainSets {
    /// Gain sets from their swept names (canonical order), their values (row-major, one
    /// row per gain set) and the base parameter set the values are written into. Errors
    /// if a name belongs to another family than `base` or the values are not whole rows.
    pub fn new(names: Vec<GainName>, values: Vec<f32>, base: GainSet) -> Result<GainSets> {
        if let Some(n) = names.iter().find(|n| n.family() != base.family()) {
            return Err(Error::invalid(format!("sweep.gains.{n}"), n, base.family().describe().to_string()));
        }
        if names.is_empty() || !values.len().is_multiple_of(names.len()) {
            return Err(Error::Length {
                field: "gain-set values".into(),
                got: values.len(),
                expected: names.len() * (values.len() / names.len().max(1)),
            });
        }
        Ok(GainSets { names, values, base })
    }

    /// The swept gains, in canonical order (the columns of a row).
    pub fn names(&self) -> &[GainName] {
        &self.names
    }

    /// Every value, row-major, as the gain sets use them.
    pub fn values(&self) -> &[f32] {
        &self.values
    }

    /// The base parameter set the swept values are written into.
    pub fn base(&self) -> &GainSet {
        &self.base
    }

    /// Number of gain sets.
    pub fn len(&self) -> usize {
        if self.names.is_empty() {
            0
        } else {
            self.values.len() / self.names.len()
        }
    }

    /// True if there is none.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The swept values of gain set `g` (empty if there is no such gain set).
    pub fn row(&self, g: usize) -> &[f32] {
        let d = self.names.len();
        self.values.get(g * d..(g + 1) * d).unwrap_or(&[])
    }

    /// The full parameter set of gain set `g`: the base with its row written in.
    pub fn set(&self, g: usize) -> GainSet {
        let mut out = self.base;
        for (name, &v) in self.names.iter().zip(self.row(g)) {
            // Every name has the base's family (checked in `new`), so each one writes.
            name.apply_to(&mut out, v);
        }
        out
    }
}

/// All gain sets of `spec` (validated beforehand).
pub fn gain_sets(spec: &SweepSpec) -> Result<GainSets> {
    let dims = spec.dimensions()?;
    let n = spec.gain_set_count()? as usize;
    let seed = derived_seed(spec.seed, SALT_GAINS);
    let values = match spec.sweep.method {
        Method::Grid => grid(&dims),
        Method::Random => {
            let mut v = Vec::with_capacity(n * dims.len());
            for g in 0..n {
                for (k, d) in dims.iter().enumerate() {
                    v.push(d.at(uniform(seed, g as u32, 0, STREAM_RANDOM + k as u32) as f64));
                }
            }
            v
        }
        Method::Lhs => latin_hypercube(&dims, n, seed),
        Method::Sobol => {
            let mut v = Vec::with_capacity(n * dims.len());
            for g in 0..n {
                for (k, d) in dims.iter().enumerate() {
                    v.push(d.at(sobol(g as u32, k)));
                }
            }
            v
        }
    };
    GainSets::new(dims.iter().map(|d| d.name).collect(), values, spec.base_set()?)
}

/// Every combination, the last dimension fastest.
fn grid(dims: &[Dimension]) -> Vec<f32> {
    // A dimension without values (not a validated grid) gives no combinations; the
    // product is then 0 and `%` below never sees an empty list.
    let n: usize = dims.iter().map(|d| d.values.len()).product();
    let mut out = Vec::with_capacity(n * dims.len());
    for g in 0..n {
        let mut rest = g;
        let mut row = vec![0.0; dims.len()];
        for (k, d) in dims.iter().enumerate().rev() {
            row[k] = d.values[rest % d.values.len()];
            rest /= d.values.len();
        }
        out.extend_from_slice(&row);
    }
    out
}

/// A uniform integer in `[0, n)` from a 32-bit hash (Lemire's multiply-shift).
fn below(h: u32, n: u32) -> u32 {
    ((h as u64 * n as u64) >> 32) as u32
}

/// Latin hypercube: per dimension a random permutation of the `n` strata (Fisher–Yates
/// driven by the counter-based generator) and a uniform jitter inside each stratum.
fn latin_hypercube(dims: &[Dimension], n: usize, seed: u64) -> Vec<f32> {
    let mut out = vec![0.0; n * dims.len()];
    for (k, d) in dims.iter().enumerate() {
        let mut perm: Vec<u32> = (0..n as u32).collect();
        for j in (1..n).rev() {
            let i = below(hash_key(seed, k as u32, j as u32, 0x1a5), j as u32 + 1) as usize;
            perm.swap(i, j);
        }
        for g in 0..n {
            let jitter = uniform(seed, g as u32, 0, STREAM_LHS_JITTER + k as u32) as f64;
            out[g * dims.len() + k] = d.at((perm[g] as f64 + jitter) / n as f64);
        }
    }
    out
}

/// Initial direction numbers `(s, a, m_1..m_s)` of dimensions 2–15 from Joe & Kuo's
/// `new-joe-kuo-6.21201` table (S. Joe, F. Y. Kuo, "Constructing Sobol sequences with
/// better two-dimensional projections", SIAM J. Sci. Comput. 30, 2008). Dimension 1 is
/// the van der Corput sequence.
const JOE_KUO: [(u32, u32, &[u32]); SOBOL_MAX_DIMS - 1] = [
    (1, 0, &[1]),
    (2, 1, &[1, 3]),
    (3, 1, &[1, 3, 1]),
    (3, 2, &[1, 1, 1]),
    (4, 1, &[1, 1, 3, 3]),
    (4, 4, &[1, 3, 5, 13]),
    (5, 2, &[1, 1, 5, 5, 17]),
    (5, 4, &[1, 1, 5, 5, 5]),
    (5, 7, &[1, 1, 7, 11, 19]),
    (5, 11, &[1, 1, 5, 1, 1]),
    (5, 13, &[1, 1, 1, 3, 11]),
    (5, 14, &[1, 3, 5, 5, 31]),
    (6, 1, &[1, 3, 3, 9, 7, 49]),
    (6, 13, &[1, 1, 1, 15, 21, 21]),
];

/// The 32 direction numbers `V_1..V_32` (left-aligned in a `u32`) of dimension `dim`
/// (0-based).
fn directions(dim: usize) -> [u32; 32] {
    let mut v = [0u32; 32];
    if dim == 0 {
        for (k, x) in v.iter_mut().enumerate() {
            *x = 1 << (31 - k);
        }
        return v;
    }
    let (s, a, m) = JOE_KUO[dim - 1];
    let s = s as usize;
    for k in 0..s.min(32) {
        v[k] = m[k] << (31 - k);
    }
    for k in s..32 {
        let mut x = v[k - s] ^ (v[k - s] >> s);
        for i in 1..s {
            if (a >> (s - 1 - i)) & 1 == 1 {
                x ^= v[k - i];
            }
        }
        v[k] = x;
    }
    v
}

/// Coordinate `dim` of the Sobol point with index `n` (Gray-code order, the order of
/// Antonov–Saleev's recursion), in `[0, 1)`.
pub fn sobol(n: u32, dim: usize) -> f64 {
    let v = directions(dim);
    let gray = n ^ (n >> 1);
    let mut x = 0u32;
    for (k, vk) in v.iter().enumerate() {
        if gray >> k & 1 == 1 {
            x ^= vk;
        }
    }
    x as f64 / 4_294_967_296.0
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sobol_first_points_are_the_known_ones() {
        // The first eight 2-D Sobol points (e.g. Bratley & Fox 1988, scipy unscrambled).
        let want = [
            (0.0, 0.0),
            (0.5, 0.5),
            (0.75, 0.25),
            (0.25, 0.75),
            (0.375, 0.375),
            (0.875, 0.875),
            (0.625, 0.125),
            (0.125, 0.625),
        ];
        for (n, (x, y)) in want.iter().enumerate() {
            assert_eq!((sobol(n as u32, 0), sobol(n as u32, 1)), (*x, *y), "point {n}");
        }
    }

    #[test]
    fn sobol_projections_are_stratified() {
        // Each 1-D projection of the first 2^m points has one point per interval of
        // width 2^-m (a (0, 1)-sequence), for every dimension and m.
        for dim in 0..SOBOL_MAX_DIMS {
            for m in 0..10 {
                let n = 1usize << m;
                let mut seen = vec![false; n];
                for i in 0..n {
                    let cell = (sobol(i as u32, dim) * n as f64) as usize;
                    assert!(!seen[cell], "dim {dim}, m {m}: two points in cell {cell}");
                    seen[cell] = true;
                }
            }
        }
        // And each 2-D projection of 2^m points has 2^m points in every 2^-a × 2^-(m−a)
        // box for dimensions 1 and 2 (t = 0 for that pair).
        for m in 1..9 {
            let n = 1usize << m;
            for a in 0..=m {
                let mut count = vec![0; n];
                for i in 0..n {
                    let cx = (sobol(i as u32, 0) * (1 << a) as f64) as usize;
                    let cy = (sobol(i as u32, 1) * (1 << (m - a)) as f64) as usize;
                    count[cx * (1 << (m - a)) + cy] += 1;
                }
                assert!(count.iter().all(|&c| c == 1), "m {m}, a {a}");
            }
        }
    }

    #[test]
    fn latin_hypercube_has_one_sample_per_stratum() {
        let Some(name) = GainName::parse("kp_pos") else { panic!("kp_pos is a gain") };
        let d = Dimension { name, values: Vec::new(), min: 2.0, max: 6.0, scale: super::super::spec::Scale::Linear };
        let n = 37;
        let v = latin_hypercube(&[d.clone(), d], n, 9);
        for k in 0..2 {
            let mut seen = vec![false; n];
            for g in 0..n {
                let cell = (((v[g * 2 + k] as f64 - 2.0) / 4.0) * n as f64) as usize;
                assert!(!seen[cell.min(n - 1)], "dim {k}: stratum {cell} twice");
                seen[cell.min(n - 1)] = true;
            }
        }
        assert_ne!(v[0], v[1], "dimensions are permuted independently");
    }
}
