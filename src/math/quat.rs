//! [`Quat`]: a quaternion `[x, y, z, w]` (glam's order) over any [`Real`].
//!
//! Attitude is the rotation body → world. With `q = (v, w)` a unit quaternion, the
//! rotation matrix is `R = (w² − v·v) I + 2 v vᵀ + 2 w S(v)`.

use super::{Real, Vec3};

/// A quaternion `x i + y j + z k + w`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Quat<R> {
    /// `i` component.
    pub x: R,
    /// `j` component.
    pub y: R,
    /// `k` component.
    pub z: R,
    /// Real part.
    pub w: R,
}

impl<R: Real> Quat<R> {
    /// A quaternion from its components (not normalized).
    #[inline(always)]
    pub fn new(x: R, y: R, z: R, w: R) -> Self {
        Quat { x, y, z, w }
    }
    /// The identity rotation.
    #[inline(always)]
    pub fn identity() -> Self {
        Quat::new(R::zero(), R::zero(), R::zero(), R::one())
    }
    /// The vector part `(x, y, z)`.
    #[inline(always)]
    pub fn vector(self) -> Vec3<R> {
        Vec3::new(self.x, self.y, self.z)
    }
    /// The conjugate `(−v, w)`: the inverse rotation of a unit quaternion.
    #[inline(always)]
    pub fn conjugate(self) -> Self {
        Quat::new(-self.x, -self.y, -self.z, self.w)
    }
    /// Hamilton product `self ⊗ o` (apply `o` first, then `self`). WGSL twin: `quat_mul`.
    #[allow(clippy::should_implement_trait)] // a named method, like its WGSL twin
    #[inline(always)]
    pub fn mul(self, o: Self) -> Self {
        let (x, y, z, w) = (self.x, self.y, self.z, self.w);
        Quat::new(
            (-z).mul_add(o.y, y.mul_add(o.z, x.mul_add(o.w, w * o.x))),
            z.mul_add(o.x, y.mul_add(o.w, (-x).mul_add(o.z, w * o.y))),
            z.mul_add(o.w, (-y).mul_add(o.x, x.mul_add(o.y, w * o.z))),
            (-z).mul_add(o.z, (-y).mul_add(o.y, (-x).mul_add(o.x, w * o.w))),
        )
    }
    /// Squared norm.
    #[inline(always)]
    pub fn norm_sq(self) -> R {
        self.w.mul_add(self.w, self.z.mul_add(self.z, self.y.mul_add(self.y, self.x * self.x)))
    }
    /// The quaternion scaled to unit norm.
    #[inline(always)]
    pub fn normalize(self) -> Self {
        let inv = R::one() / self.norm_sq().sqrt();
        self.scale(inv)
    }
    /// Every component times `s`.
    #[inline(always)]
    pub fn scale(self, s: R) -> Self {
        Quat::new(self.x * s, self.y * s, self.z * s, self.w * s)
    }
    /// `self · s + o` with [`Real::mul_add`] per component (an integrator's update).
    #[inline(always)]
    pub fn mul_add(self, s: R, o: Self) -> Self {
        Quat::new(self.x.mul_add(s, o.x), self.y.mul_add(s, o.y), self.z.mul_add(s, o.z), self.w.mul_add(s, o.w))
    }
    /// Component-wise sum (for integrators; the result is not a rotation until normalized).
    /// WGSL twin: `quat_add`.
    #[allow(clippy::should_implement_trait)] // a named method, like its WGSL twin
    #[inline(always)]
    pub fn add(self, o: Self) -> Self {
        Quat::new(self.x + o.x, self.y + o.y, self.z + o.z, self.w + o.w)
    }
    /// `R v`: rotates a body-frame vector into the world frame.
    #[inline(always)]
    pub fn rotate(self, v: Vec3<R>) -> Vec3<R> {
        // v' = v + 2 w (u × v) + 2 u × (u × v), with u the vector part.
        let u = self.vector();
        let t = u.cross(v).scale(R::splat(2.0));
        t.mul_add(self.w, v) + u.cross(t)
    }
    /// `Rᵀ v`: rotates a world-frame vector into the body frame.
    #[inline(always)]
    pub fn rotate_inv(self, v: Vec3<R>) -> Vec3<R> {
        self.conjugate().rotate(v)
    }
    /// `R e3`: the body z axis (thrust direction) in the world frame.
    #[inline(always)]
    pub fn body_z(self) -> Vec3<R> {
        let m = self.to_matrix();
        Vec3::new(m[0][2], m[1][2], m[2][2])
    }
    /// The rotation matrix, rows first: `m[r][c] = R_rc`.
    #[inline(always)]
    pub fn to_matrix(self) -> [[R; 3]; 3] {
        let (x, y, z, w) = (self.x, self.y, self.z, self.w);
        let (two, minus_two) = (R::splat(2.0), R::splat(-2.0));
        // 1 − 2 (a² + b²) and 2 (a b ± c d), each product pair with one mul_add.
        [
            [diagonal(minus_two, y, z), two * x.mul_add(y, -(w * z)), two * x.mul_add(z, w * y)],
            [two * x.mul_add(y, w * z), diagonal(minus_two, x, z), two * y.mul_add(z, -(w * x))],
            [two * x.mul_add(z, -(w * y)), two * y.mul_add(z, w * x), diagonal(minus_two, x, y)],
        ]
    }
    /// Time derivative `q̇ = ½ q ⊗ (ω, 0)` for a body-frame angular velocity `ω`
    /// (the quaternion form of `Ṙ = R S(ω)`).
    #[inline(always)]
    pub fn derivative(self, omega: Vec3<R>) -> Self {
        // q ⊗ (ω, 0) written out without the products of the zero component (the same
        // operations on the others, so the same bits as the general product).
        let (x, y, z, w) = (self.x, self.y, self.z, self.w);
        let (ox, oy, oz) = (omega.x, omega.y, omega.z);
        Quat::new(
            (-z).mul_add(oy, y.mul_add(oz, w * ox)),
            z.mul_add(ox, (-x).mul_add(oz, w * oy)),
            (-y).mul_add(ox, x.mul_add(oy, w * oz)),
            (-z).mul_add(oz, (-y).mul_add(oy, -(x * ox))),
        )
        .scale(R::splat(0.5))
    }
    /// Component-wise `if mask { a } else { b }`.
    #[inline(always)]
    pub fn select(mask: R::Mask, a: Self, b: Self) -> Self {
        Quat::new(
            R::select(mask, a.x, b.x),
            R::select(mask, a.y, b.y),
            R::select(mask, a.z, b.z),
            R::select(mask, a.w, b.w),
        )
    }
}

/// A diagonal entry of the rotation matrix, `1 − 2 (a² + b²)` (`minus_two` = −2).
#[inline(always)]
fn diagonal<R: Real>(minus_two: R, a: R, b: R) -> R {
    minus_two.mul_add(a.mul_add(a, b * b), R::one())
}

impl Quat<f64> {
    /// Rotation by `angle` (rad) about the unit `axis`.
    pub fn from_axis_angle(axis: [f64; 3], angle: f64) -> Self {
        let n = (axis[0] * axis[0] + axis[1] * axis[1] + axis[2] * axis[2]).sqrt();
        let (s, c) = (0.5 * angle).sin_cos();
        Quat::new(axis[0] / n * s, axis[1] / n * s, axis[2] / n * s, c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rotate_matches_matrix_and_body_z() {
        let q = Quat::<f64>::from_axis_angle([0.3, -0.5, 0.8], 1.1);
        let m = q.to_matrix();
        let v = Vec3::new(0.2, -1.3, 0.7);
        let r = q.rotate(v);
        let mv = [0, 1, 2].map(|i| m[i][0] * v.x + m[i][1] * v.y + m[i][2] * v.z);
        assert!((r.x - mv[0]).abs() < 1e-12 && (r.y - mv[1]).abs() < 1e-12 && (r.z - mv[2]).abs() < 1e-12);
        let z = q.body_z();
        assert!((z.x - m[0][2]).abs() < 1e-12 && (z.y - m[1][2]).abs() < 1e-12 && (z.z - m[2][2]).abs() < 1e-12);
        let back = q.rotate_inv(r);
        assert!((back - v).norm() < 1e-12);
    }

    #[test]
    fn derivative_is_r_times_skew_omega() {
        // Finite difference of R(q(t)) against R S(omega).
        let q = Quat::<f64>::from_axis_angle([1.0, 2.0, -0.5], 0.7);
        let w = Vec3::new(0.4, -0.9, 1.7);
        let h = 1e-6;
        let q2 = q.add(q.derivative(w).scale(h));
        let (m1, m2) = (q.to_matrix(), q2.to_matrix());
        let s = [[0.0, -w.z, w.y], [w.z, 0.0, -w.x], [-w.y, w.x, 0.0]];
        for r in 0..3 {
            for c in 0..3 {
                let rs: f64 = (0..3).map(|k| m1[r][k] * s[k][c]).sum();
                let fd = (m2[r][c] - m1[r][c]) / h;
                assert!((fd - rs).abs() < 1e-5, "R S(w) [{r}][{c}]: fd {fd} vs {rs}");
            }
        }
    }
}
