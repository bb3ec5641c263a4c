//! One polynomial segment and the 9-coefficient rest-to-rest polynomial.

use crate::error::{Error, Result};
use crate::linalg::Matrix;

/// `p(t) = Σ_k c_k (t / T)^k` on `t ∈ [0, T]`: coefficients in normalized time, which keeps
/// the solves well conditioned whatever the duration.
#[derive(Clone, Debug, PartialEq)]
pub struct Polynomial {
    /// Coefficients `c_0, c_1, …` of the normalized time `τ = t / T`.
    pub coeffs: Vec<f64>,
    /// Duration `T` (s).
    pub duration: f64,
}

impl Polynomial {
    /// The `d`-th time derivative at `t` (clamped to `[0, T]`).
    pub fn eval(&self, t: f64, d: usize) -> f64 {
        let tau = (t / self.duration).clamp(0.0, 1.0);
        let mut sum = 0.0;
        for (k, &c) in self.coeffs.iter().enumerate().skip(d) {
            sum += c * falling(k, d) * tau.powi((k - d) as i32);
        }
        sum / self.duration.powi(d as i32)
    }

    /// The coefficients `a_k` of `p(t) = Σ a_k t^k` in physical time.
    pub fn physical_coeffs(&self) -> Vec<f64> {
        self.coeffs.iter().enumerate().map(|(k, c)| c / self.duration.powi(k as i32)).collect()
    }
}

/// `k (k−1) … (k−d+1)`.
pub(crate) fn falling(k: usize, d: usize) -> f64 {
    (0..d).map(|i| (k - i) as f64).product()
}

/// The rest-to-rest polynomial of degree 8 from `a` to `b` in time `duration`:
/// `p(0) = a`, `p(T) = b`, velocity, acceleration and jerk zero at both ends, and
/// snap zero at `T` — nine conditions, nine coefficients.
///
/// Each row is `p⁽ᵈ⁾(t) = Σ_{k≥d} k!/(k−d)! a_k t^{k−d}` at `t = 0` or `T`, built from the
/// derivative formula itself (the snap row at `T` is `1680 T⁴ a_8 + … + 24 a_4`; the
/// second condition at `T` is on `p''`, not a repeat of `p'`). The solution is
/// `a + (b − a) I_τ(4, 5)` with `I` the regularized incomplete beta function: `p'` ∝ `τ³ (1 − τ)⁴`.
pub fn octic_rest_to_rest(a: f64, b: f64, duration: f64) -> Result<Polynomial> {
    if !(a.is_finite() && b.is_finite()) {
        return Err(Error::invalid("waypoints", format!("[{a}, {b}]"), "finite positions"));
    }
    if !(duration.is_finite() && duration > 0.0) {
        return Err(Error::invalid("duration", duration, "a finite time > 0 s"));
    }
    // Rows: derivative d at τ = 0 (d = 0..3) and at τ = 1 (d = 0..4), normalized time.
    let mut m = Matrix::zeros(9, 9);
    let mut rhs = Matrix::zeros(9, 1);
    let mut row = 0;
    for (tau, max_d) in [(0.0f64, 3usize), (1.0, 4)] {
        for d in 0..=max_d {
            for k in d..9 {
                m[(row, k)] = falling(k, d) * if k == d { 1.0 } else { tau.powi((k - d) as i32) };
            }
            rhs[(row, 0)] = if d == 0 {
                if tau == 0.0 {
                    a
                } else {
                    b
                }
            } else {
                0.0
            };
            row += 1;
        }
    }
    let c = m.solve(&rhs, "octic constraints")?;
    Ok(Polynomial { coeffs: (0..9).map(|k| c[(k, 0)]).collect(), duration })
}
