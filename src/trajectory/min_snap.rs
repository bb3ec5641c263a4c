//! Minimum-snap piecewise polynomials through 3-D waypoints with given segment times.
//!
//! Each axis is solved independently: segments are degree-7 polynomials (normalized
//! time), the cost is `Σ_i ∫ (d⁴p/dt⁴)² dt`, and the constraints are the waypoint
//! positions, the boundary velocity/acceleration/jerk, and continuity of velocity,
//! acceleration and jerk at interior waypoints (what keeps thrust and body rates
//! continuous). The equality-constrained quadratic program is solved through its KKT
//! system; the optimum comes out continuous up to the 6th derivative, as the
//! Euler–Lagrange equations of the snap cost require.

use super::polynomial::{falling, Polynomial};
use crate::error::{Error, Result};
use crate::linalg::Matrix;

/// Coefficients per segment (degree 7).
const COEFFS: usize = 8;

/// Conditions at the first or last waypoint.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Boundary {
    /// Velocity, acceleration and jerk zero.
    Rest,
    /// Given velocity (m/s) and acceleration (m/s²), jerk zero.
    Given {
        /// Velocity, world frame (m/s).
        velocity: [f64; 3],
        /// Acceleration, world frame (m/s²).
        acceleration: [f64; 3],
    },
}

impl Boundary {
    fn derivatives(&self, axis: usize) -> [f64; 3] {
        match self {
            Boundary::Rest => [0.0; 3],
            Boundary::Given { velocity, acceleration } => [velocity[axis], acceleration[axis], 0.0],
        }
    }
}

/// A minimum-snap trajectory: one polynomial per axis per segment.
#[derive(Clone, Debug, PartialEq)]
pub struct MinSnapTrajectory {
    /// `segments[i][axis]`.
    pub segments: Vec<[Polynomial; 3]>,
}

impl MinSnapTrajectory {
    /// Total duration (s).
    pub fn duration(&self) -> f64 {
        self.segments.iter().map(|s| s[0].duration).sum()
    }

    /// The `d`-th derivative at time `t` (held at the ends outside `[0, duration]`:
    /// position stays at the last waypoint, higher derivatives are those of the end).
    pub fn eval(&self, t: f64, d: usize) -> [f64; 3] {
        let mut t0 = 0.0;
        for (i, seg) in self.segments.iter().enumerate() {
            let dur = seg[0].duration;
            if t < t0 + dur || i + 1 == self.segments.len() {
                let local = (t - t0).clamp(0.0, dur);
                return std::array::from_fn(|k| seg[k].eval(local, d));
            }
            t0 += dur;
        }
        [0.0; 3]
    }

    /// `Σ_axes Σ_i ∫ (d⁴p/dt⁴)² dt`.
    pub fn snap_cost(&self) -> f64 {
        self.segments.iter().flat_map(|s| s.iter()).map(segment_snap_cost).sum()
    }
}

/// `∫₀^T (d⁴p/dt⁴)² dt` of one segment.
fn segment_snap_cost(p: &Polynomial) -> f64 {
    let h = snap_hessian();
    let mut sum = 0.0;
    for j in 0..COEFFS {
        for k in 0..COEFFS {
            sum += p.coeffs[j] * h[(j, k)] * p.coeffs[k];
        }
    }
    sum / p.duration.powi(7)
}

/// `H_jk = ∫₀¹ (d⁴τ^j/dτ⁴)(d⁴τ^k/dτ⁴) dτ`.
fn snap_hessian() -> Matrix {
    let mut h = Matrix::zeros(COEFFS, COEFFS);
    for j in 4..COEFFS {
        for k in 4..COEFFS {
            h[(j, k)] = falling(j, 4) * falling(k, 4) / (j + k - 7) as f64;
        }
    }
    h
}

/// The constraints `A c = b` of one axis: unknowns are the normalized coefficients of all
/// segments, `c[8 i + k]`.
fn constraints(points: &[f64], durations: &[f64], start: [f64; 3], end: [f64; 3]) -> (Matrix, Matrix) {
    let m = durations.len();
    let rows = 2 * m + 6 + 3 * (m - 1);
    let mut a = Matrix::zeros(rows, COEFFS * m);
    let mut b = Matrix::zeros(rows, 1);
    // d-th time derivative of segment i at τ ∈ {0, 1}, scaled by 1/T_i^d.
    let deriv = |a: &mut Matrix, row: usize, i: usize, tau: f64, d: usize, sign: f64| {
        for k in d..COEFFS {
            let pow = if k == d { 1.0 } else { tau.powi((k - d) as i32) };
            a[(row, COEFFS * i + k)] += sign * falling(k, d) * pow / durations[i].powi(d as i32);
        }
    };
    let mut row = 0;
    for i in 0..m {
        deriv(&mut a, row, i, 0.0, 0, 1.0);
        b[(row, 0)] = points[i];
        deriv(&mut a, row + 1, i, 1.0, 0, 1.0);
        b[(row + 1, 0)] = points[i + 1];
        row += 2;
    }
    for d in 1..=3 {
        deriv(&mut a, row, 0, 0.0, d, 1.0);
        b[(row, 0)] = start[d - 1];
        deriv(&mut a, row + 1, m - 1, 1.0, d, 1.0);
        b[(row + 1, 0)] = end[d - 1];
        row += 2;
    }
    for i in 0..m - 1 {
        for d in 1..=3 {
            deriv(&mut a, row, i, 1.0, d, 1.0);
            deriv(&mut a, row, i + 1, 0.0, d, -1.0);
            row += 1;
        }
    }
    (a, b)
}

/// The block-diagonal cost matrix `Q` (cost = cᵀ Q c) of one axis.
fn cost_matrix(durations: &[f64]) -> Matrix {
    let h = snap_hessian();
    let mut q = Matrix::zeros(COEFFS * durations.len(), COEFFS * durations.len());
    for (i, &t) in durations.iter().enumerate() {
        q.set_block(COEFFS * i, COEFFS * i, &h.scale(1.0 / t.powi(7)));
    }
    q
}

fn solve_axis(points: &[f64], durations: &[f64], start: [f64; 3], end: [f64; 3]) -> Result<Vec<f64>> {
    let (mut a, mut b) = constraints(points, durations, start, end);
    // Equilibrate: the minimizer does not change when the cost is scaled or a constraint
    // row is scaled, but short segments make `Q ∝ 1/T⁷` dwarf the constraints and the
    // elimination would see false singularity.
    let mut q = cost_matrix(durations);
    q = q.scale(1.0 / q.max_abs().max(f64::MIN_POSITIVE));
    for row in 0..a.rows() {
        let m = (0..a.cols()).map(|c| a[(row, c)].abs()).fold(0.0, f64::max);
        if m > 0.0 {
            for c in 0..a.cols() {
                a[(row, c)] /= m;
            }
            b[(row, 0)] /= m;
        }
    }
    let (n, r) = (a.cols(), a.rows());
    let mut kkt = Matrix::zeros(n + r, n + r);
    kkt.set_block(0, 0, &q.scale(2.0));
    kkt.set_block(0, n, &a.t());
    kkt.set_block(n, 0, &a);
    let mut rhs = Matrix::zeros(n + r, 1);
    rhs.set_block(n, 0, &b);
    let x = kkt.solve(&rhs, "minimum-snap KKT system").map_err(|_| {
        Error::invalid("min_snap", "a singular system", "a well-posed request (distinct times, enough waypoints)")
    })?;
    Ok((0..n).map(|k| x[(k, 0)]).collect())
}

/// Most waypoints of one minimum-snap spline: its dense system has about 12 unknowns and
/// constraints per segment and axis, so this bounds it to ~100 MB and a few seconds.
pub const MAX_WAYPOINTS: usize = 16 * (super::sampled::MAX_LAPS as usize + 1) + 1;

/// Minimum-snap trajectory through `waypoints` (m, world frame), segment `i` lasting
/// `durations[i]` (s), with the given boundary conditions.
///
/// Errors: fewer than 2 waypoints, a duration count other than `waypoints − 1`, a
/// non-positive or non-finite duration (e.g. repeated times), non-finite positions or
/// boundary values.
pub fn min_snap(
    waypoints: &[[f64; 3]],
    durations: &[f64],
    start: Boundary,
    end: Boundary,
) -> Result<MinSnapTrajectory> {
    if waypoints.len() < 2 {
        return Err(Error::invalid("waypoints", waypoints.len(), "at least 2 waypoints"));
    }
    if waypoints.len() > MAX_WAYPOINTS {
        return Err(Error::invalid(
            "waypoints",
            waypoints.len(),
            format!("at most {MAX_WAYPOINTS} waypoints (the spline is solved as one dense system)"),
        ));
    }
    if durations.len() != waypoints.len() - 1 {
        return Err(Error::Length { field: "durations".into(), got: durations.len(), expected: waypoints.len() - 1 });
    }
    for (i, w) in waypoints.iter().enumerate() {
        if !w.iter().all(|x| x.is_finite()) {
            return Err(Error::invalid(format!("waypoints[{i}]"), format!("{w:?}"), "finite coordinates (m)"));
        }
    }
    for (i, &t) in durations.iter().enumerate() {
        if !(t.is_finite() && t > 0.0) {
            return Err(Error::invalid(
                format!("durations[{i}]"),
                t,
                "a finite segment time > 0 s (times must increase strictly)",
            ));
        }
    }
    for (name, bnd) in [("start", start), ("end", end)] {
        if let Boundary::Given { velocity, acceleration } = bnd {
            if !velocity.iter().chain(&acceleration).all(|x| x.is_finite()) {
                return Err(Error::invalid(name, format!("{bnd:?}"), "finite velocity and acceleration"));
            }
        }
    }
    let mut per_axis = Vec::with_capacity(3);
    for axis in 0..3 {
        let pts: Vec<f64> = waypoints.iter().map(|w| w[axis]).collect();
        per_axis.push(solve_axis(&pts, durations, start.derivatives(axis), end.derivatives(axis))?);
    }
    let segments = durations
        .iter()
        .enumerate()
        .map(|(i, &t)| {
            std::array::from_fn(|axis| Polynomial {
                coeffs: per_axis[axis][COEFFS * i..COEFFS * (i + 1)].to_vec(),
                duration: t,
            })
        })
        .collect();
    Ok(MinSnapTrajectory { segments })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn example() -> (Vec<[f64; 3]>, Vec<f64>) {
        (
            vec![[0.0, 0.0, 1.0], [1.0, 0.5, 1.5], [2.0, -0.5, 1.0], [1.0, -1.0, 2.0], [0.0, 0.0, 1.0]],
            vec![1.0, 1.5, 0.8, 2.0],
        )
    }

    #[test]
    fn continuity_at_interior_waypoints_and_boundaries() {
        let (w, t) = example();
        let traj = min_snap(
            &w,
            &t,
            Boundary::Rest,
            Boundary::Given { velocity: [0.5, 0.0, -0.2], acceleration: [0.0, 0.1, 0.0] },
        )
        .unwrap();
        let mut t0 = 0.0;
        for i in 0..t.len() {
            let seg = &traj.segments[i];
            for axis in 0..3 {
                assert!((seg[axis].eval(0.0, 0) - w[i][axis]).abs() < 1e-9);
                assert!((seg[axis].eval(t[i], 0) - w[i + 1][axis]).abs() < 1e-9);
            }
            if i + 1 < t.len() {
                let next = &traj.segments[i + 1];
                // Required continuity (1–3) and the optimum's own (4–6).
                for d in 1..=6 {
                    for axis in 0..3 {
                        let (a, b) = (seg[axis].eval(t[i], d), next[axis].eval(0.0, d));
                        assert!(
                            (a - b).abs() < 1e-6 * (1.0 + a.abs()),
                            "segment {i} axis {axis} derivative {d}: {a} vs {b}"
                        );
                    }
                }
            }
            t0 += t[i];
        }
        let end_v = traj.eval(t0, 1);
        assert!((end_v[0] - 0.5).abs() < 1e-9 && (end_v[2] + 0.2).abs() < 1e-9);
        assert!(traj.eval(0.0, 1).iter().chain(&traj.eval(0.0, 2)).chain(&traj.eval(0.0, 3)).all(|x| x.abs() < 1e-9));
    }

    #[test]
    fn no_feasible_perturbation_lowers_the_snap_cost() {
        let (w, t) = example();
        let traj = min_snap(&w, &t, Boundary::Rest, Boundary::Rest).unwrap();
        let (a, _) = constraints(&w.iter().map(|p| p[0]).collect::<Vec<_>>(), &t, [0.0; 3], [0.0; 3]);
        let q = cost_matrix(&t);
        let c: Vec<f64> = traj.segments.iter().flat_map(|s| s[0].coeffs.clone()).collect();
        let cost =
            |x: &[f64]| (0..x.len()).map(|i| (0..x.len()).map(|j| x[i] * q[(i, j)] * x[j]).sum::<f64>()).sum::<f64>();
        let c0 = cost(&c);
        // Project pseudo-random directions onto the null space of A: δ = r − Aᵀ(AAᵀ)⁻¹A r.
        let aat_inv = (&a * &a.t()).inverse("AAt").unwrap();
        for trial in 0..20u32 {
            let r = Matrix::from_rows(
                &(0..c.len())
                    .map(|k| vec![crate::rng::uniform(9, trial, 0, k as u32) as f64 - 0.5])
                    .collect::<Vec<_>>(),
            );
            let delta = &r - &(&(&a.t() * &aat_inv) * &(&a * &r));
            assert!((&a * &delta).max_abs() < 1e-9, "not feasible");
            for eps in [1e-3, 1e-1, 1.0] {
                let x: Vec<f64> = (0..c.len()).map(|k| c[k] + eps * delta[(k, 0)]).collect();
                assert!(cost(&x) >= c0 * (1.0 - 1e-12), "trial {trial} eps {eps}: {} < {c0}", cost(&x));
            }
        }
        // The per-axis cost agrees with the trajectory's own.
        let total: f64 = traj.segments.iter().map(|s| segment_snap_cost(&s[0])).sum();
        assert!((total - c0).abs() < 1e-9 * c0);
    }

    #[test]
    fn ill_posed_requests_are_errors() {
        let w = [[0.0; 3], [1.0; 3], [2.0; 3]];
        assert!(min_snap(&w[..1], &[], Boundary::Rest, Boundary::Rest).is_err());
        assert!(min_snap(&w, &[1.0], Boundary::Rest, Boundary::Rest).is_err());
        assert!(min_snap(&w, &[1.0, 0.0], Boundary::Rest, Boundary::Rest).is_err()); // repeated time
        assert!(min_snap(&w, &[1.0, -1.0], Boundary::Rest, Boundary::Rest).is_err());
        assert!(min_snap(&[[0.0; 3], [f64::NAN, 0.0, 0.0]], &[1.0], Boundary::Rest, Boundary::Rest).is_err());
        let e = min_snap(&w, &[1.0, f64::INFINITY], Boundary::Rest, Boundary::Rest).unwrap_err();
        assert!(e.to_string().contains("durations[1]"), "{e}");
    }

    #[test]
    fn octic_meets_its_conditions_and_the_closed_form() {
        use super::super::octic_rest_to_rest;
        let (a, b, dur) = (0.3, 1.7, 2.5);
        let p = octic_rest_to_rest(a, b, dur).unwrap();
        assert!((p.eval(0.0, 0) - a).abs() < 1e-9 && (p.eval(dur, 0) - b).abs() < 1e-9);
        for d in 1..=3 {
            assert!(p.eval(0.0, d).abs() < 1e-9 && p.eval(dur, d).abs() < 1e-9, "derivative {d}");
        }
        assert!(p.eval(dur, 4).abs() < 1e-9, "snap at T");
        // a + (b − a) I_τ(4, 5) = a + (b − a) Σ_{j=4}^{8} C(8, j) τ^j (1 − τ)^{8−j}.
        let binom = |n: u64, k: u64| (1..=k).fold(1.0, |acc, i| acc * (n - k + i) as f64 / i as f64);
        for i in 0..=50 {
            let t = dur * i as f64 / 50.0;
            let tau = t / dur;
            let closed: f64 = (4..=8).map(|j| binom(8, j) * tau.powi(j as i32) * (1.0 - tau).powi(8 - j as i32)).sum();
            assert!((p.eval(t, 0) - (a + (b - a) * closed)).abs() < 1e-12, "t = {t}");
        }
        // Physical-time coefficients satisfy the physical-time constraint system.
        let c = p.physical_coeffs();
        let at = |t: f64| (0..9).map(|k| c[k] * t.powi(k as i32)).sum::<f64>();
        assert!((at(dur) - b).abs() < 1e-9 && (at(0.0) - a).abs() < 1e-12);
        assert!(octic_rest_to_rest(0.0, 1.0, 0.0).is_err());
    }
}
