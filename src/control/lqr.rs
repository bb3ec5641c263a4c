//! LQR design (notes §2.4): linearization at hover, a continuous-time algebraic Riccati
//! solver, and the closed-loop check that `A − BK` is Hurwitz (eq. 14).
//!
//! The Riccati equation `AᵀP + PA − PBR⁻¹BᵀP + Q = 0` is solved through the matrix sign
//! function of the Hamiltonian `H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]` (Roberts 1971; Newton
//! iteration with determinant scaling), whose stable invariant subspace gives `P`, then
//! polished with Newton–Kleinman steps (each a Lyapunov equation solved in Kronecker
//! form; the sizes here are at most 12 states).

use crate::error::{Error, Result};
use crate::linalg::Matrix;
use crate::model::{QuadParams, GRAVITY};

/// States of the quadrotor linearization: position (m), velocity (m/s), attitude
/// deviation as a small rotation vector (rad), body rates (rad/s).
pub const QUAD_STATES: usize = 12;
/// Inputs of the quadrotor linearization: collective thrust minus hover thrust (N) and
/// body torques (N·m).
pub const QUAD_INPUTS: usize = 4;

/// `(A, B)` of the quadrotor at hover (yaw 0), states `[p, v, θ, ω]`, inputs
/// `[T − m g, τx, τy, τz]`:
/// `ṗ = v`; `v̇ = g (θ_y, −θ_x, 0) + (0, 0, δT/m) − (c/m) ∘ v` (R S(θ) e3 T₀/m with
/// `T₀ = m g`, and the body drag at `R = I`); `θ̇ = ω`; `ω̇ = J⁻¹ τ` (the gyroscopic
/// term is second order at `ω = 0`). Rotor lag is not part of this model.
pub fn quadrotor_linearization(params: &QuadParams) -> (Matrix, Matrix) {
    let (m, g) = (params.mass as f64, GRAVITY);
    let mut a = Matrix::zeros(QUAD_STATES, QUAD_STATES);
    let mut b = Matrix::zeros(QUAD_STATES, QUAD_INPUTS);
    for k in 0..3 {
        a[(k, 3 + k)] = 1.0;
        a[(3 + k, 3 + k)] = -(params.drag[k] as f64) / m;
        a[(6 + k, 9 + k)] = 1.0;
        b[(9 + k, 1 + k)] = 1.0 / params.inertia[k] as f64;
    }
    a[(3, 7)] = g;
    a[(4, 6)] = -g;
    b[(5, 0)] = 1.0 / m;
    (a, b)
}

/// `(A, B)` of the planar drone (notes eq. 7) at hover, states
/// `[px, py, vx, vy, θ, ω]`, inputs `[T − m g, τ]`: `v̇x = −g θ`, `v̇y = δT/m`, `θ̇ = ω`,
/// `ω̇ = τ/J`.
pub fn planar_linearization(mass: f64, inertia: f64) -> (Matrix, Matrix) {
    let mut a = Matrix::zeros(6, 6);
    let mut b = Matrix::zeros(6, 2);
    a[(0, 2)] = 1.0;
    a[(1, 3)] = 1.0;
    a[(2, 4)] = -GRAVITY;
    a[(4, 5)] = 1.0;
    b[(3, 0)] = 1.0 / mass;
    b[(5, 1)] = 1.0 / inertia;
    (a, b)
}

/// An LQR design: gain, Riccati solution, closed-loop eigenvalues.
#[derive(Clone, Debug)]
pub struct LqrSolution {
    /// `K = R⁻¹BᵀP` for `u = −K x`.
    pub k: Matrix,
    /// The stabilizing solution `P` (symmetric positive semidefinite).
    pub p: Matrix,
    /// Eigenvalues `(re, im)` of `A − BK`, all with negative real part.
    pub eigenvalues: Vec<(f64, f64)>,
    /// `‖AᵀP + PA − PBR⁻¹BᵀP + Q‖_F / (‖Q‖_F + ‖AᵀP‖_F + ‖PBR⁻¹BᵀP‖_F)`.
    pub relative_residual: f64,
}

fn design_error(message: impl Into<String>) -> Error {
    Error::Design { method: "lqr".into(), message: message.into() }
}

/// Solves the LQR problem for `ẋ = Ax + Bu` with cost `∫ xᵀQx + uᵀRu dt`.
///
/// Errors: shapes that do not match; `Q` not symmetric positive semidefinite or `R` not
/// symmetric positive definite; `(A, B)` not stabilizable (or `(A, Q)` not detectable),
/// seen as a Hamiltonian with eigenvalues on the imaginary axis, a singular subspace, or
/// a gain that leaves `A − BK` not Hurwitz; no convergence.
pub fn lqr(a: &Matrix, b: &Matrix, q: &Matrix, r: &Matrix) -> Result<LqrSolution> {
    let (n, m) = (a.rows(), b.cols());
    if a.cols() != n || b.rows() != n || q.rows() != n || q.cols() != n || r.rows() != m || r.cols() != m {
        return Err(design_error(format!(
            "shapes do not match: A {}×{}, B {}×{}, Q {}×{}, R {}×{} (need A n×n, B n×m, Q n×n, R m×m)",
            a.rows(),
            a.cols(),
            b.rows(),
            b.cols(),
            q.rows(),
            q.cols(),
            r.rows(),
            r.cols()
        )));
    }
    if !(a.is_finite() && b.is_finite() && q.is_finite() && r.is_finite()) {
        return Err(design_error("A, B, Q and R must be finite"));
    }
    check_symmetric_definite(q, "Q", false)?;
    check_symmetric_definite(r, "R", true)?;
    let r_inv = r.inverse("R")?;
    let s = &(b * &r_inv) * &b.t(); // B R⁻¹ Bᵀ

    // Hamiltonian and its sign.
    let mut h = Matrix::zeros(2 * n, 2 * n);
    h.set_block(0, 0, a);
    h.set_block(0, n, &s.scale(-1.0));
    h.set_block(n, 0, &q.scale(-1.0));
    h.set_block(n, n, &a.t().scale(-1.0));
    let w = matrix_sign(&h).map_err(|_| design_error("the Hamiltonian has eigenvalues on the imaginary axis: (A, B) is not stabilizable or (A, Q) not detectable"))?;
    // [W12; W22 + I] P = −[W11 + I; W21], solved in least squares.
    let i = Matrix::identity(n);
    let mut lhs = Matrix::zeros(2 * n, n);
    lhs.set_block(0, 0, &w.block(0, n, n, n));
    lhs.set_block(n, 0, &(&w.block(n, n, n, n) + &i));
    let mut rhs = Matrix::zeros(2 * n, n);
    rhs.set_block(0, 0, &(&w.block(0, 0, n, n) + &i).scale(-1.0));
    rhs.set_block(n, 0, &w.block(n, 0, n, n).scale(-1.0));
    let normal = &lhs.t() * &lhs;
    let mut p = normal
        .solve(&(&lhs.t() * &rhs), "stable subspace")
        .map_err(|_| design_error("the stable invariant subspace is singular: (A, B) is not stabilizable"))?;
    p = symmetrize(&p);

    // Newton–Kleinman polish: P ← solution of (A − SP)ᵀX + X(A − SP) + Q + PSP = 0.
    for _ in 0..3 {
        let ac = a - &(&s * &p);
        let rhs = &q.scale(-1.0) - &(&(&p * &s) * &p);
        match lyapunov(&ac, &rhs) {
            Ok(next) if next.is_finite() => p = symmetrize(&next),
            _ => break,
        }
    }
    if !p.is_finite() {
        return Err(design_error("no convergence: the Riccati solution is not finite"));
    }
    let k = &(&r_inv * &b.t()) * &p;
    let closed = a - &(b * &k);
    let eigenvalues = closed.eigenvalues()?;
    if let Some(&(re, im)) = eigenvalues.iter().find(|e| !(e.0 < 0.0)) {
        return Err(design_error(format!(
            "A − BK is not Hurwitz (eigenvalue {re:.3e} {im:+.3e}i): (A, B) is not stabilizable or (A, Q) not detectable"
        )));
    }
    let atp = &a.t() * &p;
    let psp = &(&p * &s) * &p;
    let residual = &(&(&atp + &atp.t()) - &psp) + q;
    let relative_residual = residual.norm() / (q.norm() + atp.norm() + psp.norm()).max(f64::MIN_POSITIVE);
    Ok(LqrSolution { k, p, eigenvalues, relative_residual })
}

fn symmetrize(p: &Matrix) -> Matrix {
    (p + &p.t()).scale(0.5)
}

fn check_symmetric_definite(m: &Matrix, name: &str, strict: bool) -> Result<()> {
    let scale = m.max_abs().max(f64::MIN_POSITIVE);
    if m.asymmetry() > 1e-12 * scale {
        return Err(design_error(format!("{name} must be symmetric (asymmetry {:.3e})", m.asymmetry())));
    }
    let ev = m.eigenvalues()?;
    let min = ev.iter().map(|e| e.0).fold(f64::INFINITY, f64::min);
    let bad = if strict { !(min > 1e-14 * scale) } else { min < -1e-12 * scale };
    if bad {
        let kind = if strict { "positive definite" } else { "positive semidefinite" };
        return Err(design_error(format!("{name} must be {kind} (smallest eigenvalue {min:.3e})")));
    }
    Ok(())
}

/// Matrix sign function by the scaled Newton iteration `Z ← (cZ + (cZ)⁻¹)/2`,
/// `c = |det Z|^{−1/n}`.
fn matrix_sign(h: &Matrix) -> Result<Matrix> {
    let n = h.rows();
    let mut z = h.clone();
    for it in 0..100 {
        let inv = z.inverse("Hamiltonian")?;
        let c = if it < 20 {
            // |det Z|^{-1/n} from the LU pivots of Z, computed as the product of |det|s.
            let ld = log_abs_det(&z)?;
            (-ld / n as f64).exp()
        } else {
            1.0
        };
        let next = (&z.scale(c) + &inv.scale(1.0 / c)).scale(0.5);
        let delta = (&next - &z).norm();
        z = next;
        if !z.is_finite() {
            break;
        }
        if delta <= 1e-12 * z.norm() {
            return Ok(z);
        }
    }
    Err(design_error("the matrix sign iteration did not converge"))
}

fn log_abs_det(m: &Matrix) -> Result<f64> {
    let n = m.rows();
    let mut a = m.to_rows();
    let mut ld = 0.0;
    for col in 0..n {
        let piv = (col..n).max_by(|&i, &j| a[i][col].abs().total_cmp(&a[j][col].abs())).unwrap_or(col);
        if a[piv][col] == 0.0 {
            return Err(design_error("singular Hamiltonian"));
        }
        a.swap(piv, col);
        ld += a[col][col].abs().ln();
        for r in col + 1..n {
            let f = a[r][col] / a[col][col];
            for c in col..n {
                a[r][c] -= f * a[col][c];
            }
        }
    }
    Ok(ld)
}

/// Solves `AᵀX + XA = C` for `X` (Kronecker form; n ≤ 12 here).
fn lyapunov(a: &Matrix, c: &Matrix) -> Result<Matrix> {
    let n = a.rows();
    let mut big = Matrix::zeros(n * n, n * n);
    // vec(AᵀX + XA) = (I ⊗ Aᵀ + Aᵀ ⊗ I) vec(X), with column-major vec.
    for i in 0..n {
        for j in 0..n {
            let row = j * n + i; // entry (i, j)
            for k in 0..n {
                big[(row, j * n + k)] += a[(k, i)]; // (AᵀX)_ij = Σ_k A_ki X_kj
                big[(row, k * n + i)] += a[(k, j)]; // (XA)_ij = Σ_k X_ik A_kj
            }
        }
    }
    let mut rhs = Matrix::zeros(n * n, 1);
    for i in 0..n {
        for j in 0..n {
            rhs[(j * n + i, 0)] = c[(i, j)];
        }
    }
    let x = big.solve(&rhs, "Lyapunov equation")?;
    let mut out = Matrix::zeros(n, n);
    for i in 0..n {
        for j in 0..n {
            out[(i, j)] = x[(j * n + i, 0)];
        }
    }
    Ok(out)
}

/// `u = −K x` gains of the quadrotor LQR controller for one drone, as the batch stores
/// them: `k[input][state]`, inputs `[T − m g, τx, τy, τz]`, states `[p, v, θ, ω]`.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct LqrGain {
    /// Row-major 4 × 12 gain matrix.
    pub k: [[f32; QUAD_STATES]; QUAD_INPUTS],
}

impl LqrGain {
    /// The gain of an LQR design for `params` with diagonal weights `q_diag` (12) and
    /// `r_diag` (4).
    pub fn design(params: &QuadParams, q_diag: &[f64], r_diag: &[f64]) -> Result<(Self, LqrSolution)> {
        if q_diag.len() != QUAD_STATES {
            return Err(Error::Length { field: "q_diag".into(), got: q_diag.len(), expected: QUAD_STATES });
        }
        if r_diag.len() != QUAD_INPUTS {
            return Err(Error::Length { field: "r_diag".into(), got: r_diag.len(), expected: QUAD_INPUTS });
        }
        let (a, b) = quadrotor_linearization(params);
        let sol = lqr(&a, &b, &Matrix::diag(q_diag), &Matrix::diag(r_diag))?;
        let k = std::array::from_fn(|i| std::array::from_fn(|j| sol.k[(i, j)] as f32));
        Ok((LqrGain { k }, sol))
    }

    /// Checks that every entry is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        for (i, row) in self.k.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                crate::error::check_finite(&format!("{field}.k[{i}][{j}]"), x)?;
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn double_integrator_matches_closed_form() {
        let a = Matrix::from_rows(&[vec![0.0, 1.0], vec![0.0, 0.0]]);
        let b = Matrix::from_rows(&[vec![0.0], vec![1.0]]);
        for &(q1, q2, r) in &[(1.0, 1.0, 1.0), (10.0, 0.5, 0.1), (0.01, 3.0, 7.0)] {
            let sol = lqr(&a, &b, &Matrix::diag(&[q1, q2]), &Matrix::diag(&[r])).unwrap();
            let k1 = (q1 / r).sqrt();
            let k2 = (q2 / r + 2.0 * k1).sqrt();
            assert!((sol.k[(0, 0)] - k1).abs() < 1e-9 * k1, "{:?} vs {k1}", sol.k);
            assert!((sol.k[(0, 1)] - k2).abs() < 1e-9 * k2, "{:?} vs {k2}", sol.k);
        }
    }
}
