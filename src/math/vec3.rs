//! [`Vec3`]: a 3-vector over any [`Real`].

use super::Real;
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// A 3-vector whose components are [`Real`]s (scalars, or one lane per drone).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Vec3<R> {
    /// First component.
    pub x: R,
    /// Second component.
    pub y: R,
    /// Third component.
    pub z: R,
}

impl<R: Real> Vec3<R> {
    /// A vector from its components.
    #[inline(always)]
    pub fn new(x: R, y: R, z: R) -> Self {
        Vec3 { x, y, z }
    }
    /// The zero vector.
    #[inline(always)]
    pub fn zero() -> Self {
        Vec3::new(R::zero(), R::zero(), R::zero())
    }
    /// A vector from three constants.
    #[inline(always)]
    pub fn splat3(x: f64, y: f64, z: f64) -> Self {
        Vec3::new(R::splat(x), R::splat(y), R::splat(z))
    }
    /// A vector from an array `[x, y, z]`.
    #[inline(always)]
    pub fn from_array(a: [R; 3]) -> Self {
        Vec3::new(a[0], a[1], a[2])
    }
    /// The components as `[x, y, z]`.
    #[inline(always)]
    pub fn to_array(self) -> [R; 3] {
        [self.x, self.y, self.z]
    }
    /// Dot product.
    #[inline(always)]
    pub fn dot(self, o: Self) -> R {
        self.z.mul_add(o.z, self.y.mul_add(o.y, self.x * o.x))
    }
    /// Cross product `self × o`.
    #[inline(always)]
    pub fn cross(self, o: Self) -> Self {
        Vec3::new(
            self.y.mul_add(o.z, -(self.z * o.y)),
            self.z.mul_add(o.x, -(self.x * o.z)),
            self.x.mul_add(o.y, -(self.y * o.x)),
        )
    }
    /// Squared Euclidean norm.
    #[inline(always)]
    pub fn norm_sq(self) -> R {
        self.dot(self)
    }
    /// Euclidean norm.
    #[inline(always)]
    pub fn norm(self) -> R {
        self.norm_sq().sqrt()
    }
    /// Multiplies every component by the scalar `s`.
    #[inline(always)]
    pub fn scale(self, s: R) -> Self {
        Vec3::new(self.x * s, self.y * s, self.z * s)
    }
    /// `self · s + o` with [`Real::mul_add`] per component.
    #[inline(always)]
    pub fn mul_add(self, s: R, o: Self) -> Self {
        Vec3::new(self.x.mul_add(s, o.x), self.y.mul_add(s, o.y), self.z.mul_add(s, o.z))
    }
    /// `self ∘ m + o` (component-wise product, then sum) with [`Real::mul_add`].
    #[inline(always)]
    pub fn mul_elem_add(self, m: Self, o: Self) -> Self {
        Vec3::new(self.x.mul_add(m.x, o.x), self.y.mul_add(m.y, o.y), self.z.mul_add(m.z, o.z))
    }
    /// Component-wise product (a diagonal matrix times a vector).
    #[inline(always)]
    pub fn mul_elem(self, o: Self) -> Self {
        Vec3::new(self.x * o.x, self.y * o.y, self.z * o.z)
    }
    /// Component-wise `if mask { a } else { b }`.
    #[inline(always)]
    pub fn select(mask: R::Mask, a: Self, b: Self) -> Self {
        Vec3::new(R::select(mask, a.x, b.x), R::select(mask, a.y, b.y), R::select(mask, a.z, b.z))
    }
    /// Component-wise clamp of every component to `[-limit, limit]`.
    #[inline(always)]
    pub fn clamp_abs(self, limit: Self) -> Self {
        Vec3::new(self.x.clamp(-limit.x, limit.x), self.y.clamp(-limit.y, limit.y), self.z.clamp(-limit.z, limit.z))
    }
}

impl<R: Real> Add for Vec3<R> {
    type Output = Self;
    #[inline(always)]
    fn add(self, o: Self) -> Self {
        Vec3::new(self.x + o.x, self.y + o.y, self.z + o.z)
    }
}

impl<R: Real> AddAssign for Vec3<R> {
    #[inline(always)]
    fn add_assign(&mut self, o: Self) {
        *self = *self + o;
    }
}

impl<R: Real> Sub for Vec3<R> {
    type Output = Self;
    #[inline(always)]
    fn sub(self, o: Self) -> Self {
        Vec3::new(self.x - o.x, self.y - o.y, self.z - o.z)
    }
}

impl<R: Real> Neg for Vec3<R> {
    type Output = Self;
    #[inline(always)]
    fn neg(self) -> Self {
        Vec3::new(-self.x, -self.y, -self.z)
    }
}

impl<R: Real> Mul<R> for Vec3<R> {
    type Output = Self;
    #[inline(always)]
    fn mul(self, s: R) -> Self {
        self.scale(s)
    }
}
