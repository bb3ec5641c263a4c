//! LQR design (`docs/model.md`, "LQR about hover"): linearization at hover, a
//! continuous-time algebraic Riccati solver, and the closed-loop check that `A − BK` is
//! Hurwitz.
//!
//! The Riccati equation `AᵀP + PA − PBR⁻¹BᵀP + Q = 0` is solved through the matrix sign
//! function of the Hamiltonian `H = [[A, −BR⁻¹Bᵀ], [−Q, −Aᵀ]]` (Roberts 1971; Newton
//! iteration with determinant scaling), whose stable invariant subspace gives `P`, then
//! polished with Newton–Kleinman steps (each a Lyapunov equation solved in Kronecker
//! form; the sizes here are at most 12 states).
#![allow(clippy::needless_range_loop)] // index loops read like the textbook algorithms

use crate::control::{allocate, reference_attitude, ControlOutput, Reference};
use crate::error::{Error, Result};
use crate::linalg::Matrix;
use crate::math::{Quat, Real, Vec3};
use crate::model::{DroneModel, QuadParams, RigidBody, GRAVITY};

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

/// `(A, B)` of the planar drone at hover, states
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
    if let Some(&(re, im)) = eigenvalues.iter().find(|e| e.0 >= 0.0 || e.0.is_nan()) {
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
    let bad = if strict { min <= 1e-14 * scale || min.is_nan() } else { min < -1e-12 * scale || min.is_nan() };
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

crate::math::constant_struct! {
/// `u = −K x` gains of the quadrotor LQR controller for one drone, as the batch stores
/// them: `k[input][state]`, inputs `[T − m g, τx, τy, τz]`, states `[p, v, θ, ω]`.
/// Generic like [`DroneModel`] so the CPU backend can hold one per lane.
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)]
pub struct LqrGain<R = f32> {
    /// Row-major 4 × 12 gain matrix.
    pub k: [[R; QUAD_STATES]; QUAD_INPUTS],
}
}

impl LqrGain<f32> {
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

    /// Bryson's-rule weights for `params`: `q = 1/x_max²` with 0.2 m, 1 m/s, 0.3 rad
    /// (yaw 0.5 rad) and 3 rad/s, `r = 1/u_max²` with half the hover thrust and half the
    /// torque the rotors can add at hover.
    pub fn default_weights(params: &QuadParams) -> ([f64; QUAD_STATES], [f64; QUAD_INPUTS]) {
        let sq = |x: f64| 1.0 / (x * x);
        let hover = params.mass as f64 * GRAVITY;
        let margin = (params.thrust_max as f64 - hover / 4.0).min(hover / 4.0 - params.thrust_min as f64).max(1e-9);
        let arm = params.rotors.iter().map(|r| r.position[0].abs().max(r.position[1].abs()) as f64).fold(0.0, f64::max);
        let q = [
            sq(0.2),
            sq(0.2),
            sq(0.2),
            sq(1.0),
            sq(1.0),
            sq(1.0),
            sq(0.3),
            sq(0.3),
            sq(0.5),
            sq(3.0),
            sq(3.0),
            sq(3.0),
        ];
        let tau_xy = 0.5 * 2.0 * arm * margin;
        let tau_z = 0.5 * 4.0 * params.torque_ratio as f64 * margin;
        (q, [sq(0.5 * hover), sq(tau_xy), sq(tau_xy), sq(tau_z.max(1e-12))])
    }

    /// [`LqrGain::design`] with [`LqrGain::default_weights`].
    pub fn default_for(params: &QuadParams) -> Result<Self> {
        let (q, r) = Self::default_weights(params);
        Self::design(params, &q, &r).map(|(g, _)| g)
    }

    /// Checks that every entry is finite.
    pub fn validate(&self, field: &str) -> Result<()> {
        for (i, row) in self.k.iter().enumerate() {
            for (j, &x) in row.iter().enumerate() {
                crate::error::check_finite(format_args!("{field}.k[{i}][{j}]"), x)?;
            }
        }
        Ok(())
    }
}

/// The LQR state error `[e_p, e_v, θ, ω]`: position and velocity errors in the
/// reference's yaw frame (rotated by `R_z(ψ_d)ᵀ`); `θ = 2 sign(w) v` of
/// `q_e = q_d* ⊗ q = (v, w)`, the attitude error from the reference attitude `q_d` (the
/// rotation vector to first order; bounded for large errors); and the rate error
/// `ω − R_eᵀ ω_d` with `ω_d` in the reference body frame. About hover, `q_d` is the yaw
/// rotation and `ω_d = 0`.
#[inline(always)]
pub fn lqr_state_error<R: Real>(
    body: &RigidBody<R>,
    reference: &Reference<R>,
    quat_d: Quat<R>,
    omega_d: Vec3<R>,
) -> [R; QUAD_STATES] {
    let q_yaw = Quat::new(R::zero(), R::zero(), reference.yaw_sin_half, reference.yaw_cos_half);
    let e_p = q_yaw.rotate_inv(body.pos - Vec3::from_array(reference.pos));
    let e_v = q_yaw.rotate_inv(body.vel - Vec3::from_array(reference.vel));
    let q_e = quat_d.conjugate().mul(body.quat);
    let two = R::select(q_e.w.lt(R::zero()), R::splat(-2.0), R::splat(2.0));
    let w = body.omega - q_e.rotate_inv(omega_d);
    [e_p.x, e_p.y, e_p.z, e_v.x, e_v.y, e_v.z, q_e.x * two, q_e.y * two, q_e.z * two, w.x, w.y, w.z]
}

/// `u_i = −Σ_j K_ij x_j` for one input row, written out for the vectorizer.
#[inline(always)]
fn lqr_row<R: Real>(k: &[R; QUAD_STATES], x: &[R; QUAD_STATES]) -> R {
    -(k[0] * x[0]
        + k[1] * x[1]
        + k[2] * x[2]
        + k[3] * x[3]
        + k[4] * x[4]
        + k[5] * x[5]
        + k[6] * x[6]
        + k[7] * x[7]
        + k[8] * x[8]
        + k[9] * x[9]
        + k[10] * x[10]
        + k[11] * x[11])
}

/// The LQR controller about a flat reference: `u = −K x` on [`lqr_state_error`] plus
/// the reference's own inputs.
///
/// The reference's specific force `f = g e3 + a_d` (+ `ff_drag` × the drag its velocity
/// meets, `R (c ∘ Rᵀ v_d) / m` at the current attitude, as in the cascaded controller)
/// gives, through the flatness map [`attitude_reference`](crate::control::attitude_reference) (with `ḟ = j_d`, `f̈ = s_d`),
/// the reference attitude `q_d`, body rates `ω_d` and angular acceleration `ω̇_d`. Then
/// thrust `T = m ‖f‖ + u₀` and torque
/// `τ = u₁..₃ + J (R_eᵀ ω̇_d − ω × R_eᵀ ω_d) + ω × J ω` (the rotational feed-forward
/// of the attitude loop, and the gyroscopic term the hover linearization leaves out),
/// then the usual allocation with clamping. About hover (`a_d = j_d = s_d = 0`, as the
/// feed-forward mode `off` makes them) this is `T = m g + u₀`, `τ = u₁..₃ + ω × J ω`:
/// the hover LQR.
#[inline(always)]
pub fn lqr_control<R: Real>(
    body: &RigidBody<R>,
    reference: &Reference<R>,
    gain: &LqrGain<R>,
    model: &DroneModel<R>,
    ff_drag: R,
) -> ControlOutput<R> {
    let q = body.quat;
    let drag = q.rotate(q.rotate_inv(Vec3::from_array(reference.vel)).mul_elem(Vec3::from_array(model.drag)));
    let f = Vec3::new(R::zero(), R::zero(), R::splat(GRAVITY))
        + Vec3::from_array(reference.acc)
        + drag.scale(model.inv_mass * ff_drag);
    let att = reference_attitude(f, reference);
    let x = lqr_state_error(body, reference, att.quat, att.omega);
    let thrust = model.mass * f.norm() + lqr_row(&gain.k[0], &x);
    let q_e = att.quat.conjugate().mul(q);
    let omega_r = q_e.rotate_inv(att.omega);
    let j = Vec3::from_array(model.inertia);
    let w = body.omega;
    let torque_ff = (q_e.rotate_inv(att.omega_dot) - w.cross(omega_r)).mul_elem(j) + w.cross(w.mul_elem(j));
    let torque = Vec3::new(lqr_row(&gain.k[1], &x), lqr_row(&gain.k[2], &x), lqr_row(&gain.k[3], &x)) + torque_ff;
    let (thrusts, saturated, finite) = allocate(thrust, torque, model);
    ControlOutput { thrusts, saturated, finite, pos_int: Vec3::zero() }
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
