//! Rigid-body dynamics of the quadrotor (Newton–Euler on a unit quaternion; Mahony, Kumar
//! & Corke 2012) and the integrators. Equations: `docs/model.md`, "Rigid body".

use super::DroneModel;
use crate::math::{Quat, Real, Vec3};
use serde::{Deserialize, Serialize};

/// Standard gravity (m/s²); the world's gravity vector is `[0, 0, −GRAVITY]` (z up).
pub const GRAVITY: f64 = 9.81;

/// The rigid-body part of a drone's state.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidBody<R> {
    /// Position, world frame (m).
    pub pos: Vec3<R>,
    /// Velocity, world frame (m/s).
    pub vel: Vec3<R>,
    /// Attitude, body → world, unit quaternion `[x, y, z, w]`.
    pub quat: Quat<R>,
    /// Angular velocity, body frame (rad/s).
    pub omega: Vec3<R>,
}

/// Time derivative of a [`RigidBody`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyDerivative<R> {
    /// `ṗ = v` (m/s).
    pub pos: Vec3<R>,
    /// `v̇` (m/s²).
    pub vel: Vec3<R>,
    /// `q̇` (1/s).
    pub quat: Quat<R>,
    /// `ω̇` (rad/s²).
    pub omega: Vec3<R>,
}

/// The wrench the rotors apply, held constant over one step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Wrench<R> {
    /// Collective thrust along body +z (N).
    pub thrust: R,
    /// Torque, body frame (N·m), including random torque impulses.
    pub torque: Vec3<R>,
    /// Extra force, world frame (N): the random gust and force impulses of this step
    /// (the constant disturbance is in the model).
    pub force: Vec3<R>,
}

/// Numerical integrator of the rigid-body dynamics.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Integrator {
    /// Explicit (forward) Euler: every state component from the derivative at the start.
    Euler,
    /// Semi-implicit (symplectic) Euler: velocities first, then positions and attitude
    /// from the new velocities.
    SemiImplicitEuler,
    /// Classical fourth-order Runge–Kutta.
    Rk4,
}

impl Integrator {
    /// All integrators.
    pub const ALL: [Integrator; 3] = [Integrator::Euler, Integrator::SemiImplicitEuler, Integrator::Rk4];

    /// Name as used in config files and on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Integrator::Euler => "euler",
            Integrator::SemiImplicitEuler => "semi-implicit-euler",
            Integrator::Rk4 => "rk4",
        }
    }

    /// Parses [`Integrator::name`].
    pub fn from_name(s: &str) -> Option<Self> {
        Integrator::ALL.into_iter().find(|i| i.name() == s)
    }
}

/// The Newton–Euler right-hand side with linear body drag and disturbances:
/// `ṗ = v`, `m v̇ = m g + R e3 T + R(−c ∘ Rᵀv) + f_ext + f_random`, `q̇ = ½ q ⊗ ω`,
/// `J ω̇ = (J ω) × ω + τ + τ_ext`.
#[inline(always)]
pub fn derivative<R: Real>(body: &RigidBody<R>, wrench: &Wrench<R>, model: &DroneModel<R>) -> BodyDerivative<R> {
    let q = body.quat;
    // Thrust and drag are both body-frame forces: one rotation `R (T e3 − c ∘ Rᵀv)`.
    let drag_body = -q.rotate_inv(body.vel).mul_elem(Vec3::from_array(model.drag));
    let body_force = Vec3::new(drag_body.x, drag_body.y, drag_body.z + wrench.thrust);
    let force = q.rotate(body_force) + Vec3::from_array(model.ext_force) + wrench.force;
    let accel = force.scale(model.inv_mass) + Vec3::new(R::zero(), R::zero(), R::splat(-GRAVITY));
    let j = Vec3::from_array(model.inertia);
    let j_omega = body.omega.mul_elem(j);
    let torque = j_omega.cross(body.omega) + wrench.torque + Vec3::from_array(model.ext_torque);
    BodyDerivative {
        pos: body.vel,
        vel: accel,
        quat: q.derivative(body.omega),
        omega: torque.mul_elem(Vec3::from_array(model.inv_inertia)),
    }
}

#[inline(always)]
fn advance<R: Real>(body: &RigidBody<R>, d: &BodyDerivative<R>, h: R) -> RigidBody<R> {
    RigidBody {
        pos: body.pos + d.pos.scale(h),
        vel: body.vel + d.vel.scale(h),
        quat: body.quat.add(d.quat.scale(h)),
        omega: body.omega + d.omega.scale(h),
    }
}

/// Advances the rigid body by `dt` (s) under a wrench held constant over the step, then
/// renormalizes the quaternion.
#[inline(always)]
pub fn integrate<R: Real>(
    body: &RigidBody<R>,
    wrench: &Wrench<R>,
    model: &DroneModel<R>,
    dt: R,
    integrator: Integrator,
) -> RigidBody<R> {
    let mut next = match integrator {
        Integrator::Euler => advance(body, &derivative(body, wrench, model), dt),
        Integrator::SemiImplicitEuler => {
            let d = derivative(body, wrench, model);
            let vel = body.vel + d.vel.scale(dt);
            let omega = body.omega + d.omega.scale(dt);
            RigidBody {
                pos: body.pos + vel.scale(dt),
                vel,
                quat: body.quat.add(body.quat.derivative(omega).scale(dt)),
                omega,
            }
        }
        Integrator::Rk4 => {
            // The weighted sum `k1 + 2 k2 + 2 k3 + k4` is accumulated as each stage is
            // computed (the same additions in the same order as writing it out at the
            // end), so only one stage is alive at a time: four stages of 13 components
            // each do not fit in the vector registers.
            let half = dt * R::splat(0.5);
            let two = R::splat(2.0);
            let k1 = derivative(body, wrench, model);
            let mut sum = k1;
            let k2 = derivative(&advance(body, &k1, half), wrench, model);
            accumulate(&mut sum, &k2, Some(two));
            let k3 = derivative(&advance(body, &k2, half), wrench, model);
            accumulate(&mut sum, &k3, Some(two));
            let k4 = derivative(&advance(body, &k3, dt), wrench, model);
            accumulate(&mut sum, &k4, None);
            advance(body, &sum, dt * R::splat(1.0 / 6.0))
        }
    };
    next.quat = next.quat.normalize();
    next
}

/// `sum += k · w` (`w = None`: `sum += k`), component by component: one term of the RK4
/// combination `(k1 + 2 k2 + 2 k3 + k4) · dt/6`.
#[inline(always)]
fn accumulate<R: Real>(sum: &mut BodyDerivative<R>, k: &BodyDerivative<R>, w: Option<R>) {
    let weigh = |v: Vec3<R>| match w {
        Some(w) => v.scale(w),
        None => v,
    };
    sum.pos = sum.pos + weigh(k.pos);
    sum.vel = sum.vel + weigh(k.vel);
    sum.omega = sum.omega + weigh(k.omega);
    sum.quat = sum.quat.add(match w {
        Some(w) => k.quat.scale(w),
        None => k.quat,
    });
}
