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
    total_derivative(body, &wrench.with_external(model), model)
}

impl<R: Real> Wrench<R> {
    /// The wrench with what stays constant over a step added in: the model's external
    /// force and torque, and gravity as the force `m g`. The integrators add it once per
    /// step, not once per stage.
    #[inline(always)]
    pub fn with_external(&self, model: &DroneModel<R>) -> Wrench<R> {
        let weight = Vec3::new(R::zero(), R::zero(), model.mass * R::splat(-GRAVITY));
        Wrench {
            thrust: self.thrust,
            torque: self.torque + Vec3::from_array(model.ext_torque),
            force: self.force + Vec3::from_array(model.ext_force) + weight,
        }
    }
}

/// [`derivative`] of a wrench that already holds the external force and torque and the
/// weight ([`Wrench::with_external`]).
///
/// The drag `R (c ∘ Rᵀ v) = Σᵢ cᵢ (bᵢ·v) bᵢ`, with `bᵢ` the columns of `R`, is computed
/// through `Σᵢ bᵢ bᵢᵀ = I` as `c_x v + (c_z − c_x)(b₃·v) b₃ + (c_y − c_x)(b₂·v) b₂`: the
/// thrust direction `b₃` serves both, and the `b₂` term, zero for the usual drag with
/// `c_x = c_y`, is computed only in lane groups where some drone has `c_x ≠ c_y` (and
/// taken only for those drones, so a drone's bits do not depend on its neighbours).
#[inline(always)]
fn total_derivative<R: Real>(body: &RigidBody<R>, total: &Wrench<R>, model: &DroneModel<R>) -> BodyDerivative<R> {
    let m = body.quat.to_matrix();
    let v = body.vel;
    let [cx, cy, cz] = model.drag;
    let b3 = Vec3::new(m[0][2], m[1][2], m[2][2]);
    let mut drag = b3.mul_add((cz - cx) * b3.dot(v), v.scale(cx));
    let anisotropic = cy.lt(cx) | cy.gt(cx);
    if R::any(anisotropic) {
        let b2 = Vec3::new(m[0][1], m[1][1], m[2][1]);
        drag = Vec3::select(anisotropic, b2.mul_add((cy - cx) * b2.dot(v), drag), drag);
    }
    let force = b3.mul_add(total.thrust, -drag) + total.force;
    let j_omega = body.omega.mul_elem(Vec3::from_array(model.inertia));
    let torque = j_omega.cross(body.omega) + total.torque;
    BodyDerivative {
        pos: body.vel,
        vel: force.scale(model.inv_mass),
        quat: body.quat.derivative(body.omega),
        omega: torque.mul_elem(Vec3::from_array(model.inv_inertia)),
    }
}

#[inline(always)]
fn advance<R: Real>(body: &RigidBody<R>, d: &BodyDerivative<R>, h: R) -> RigidBody<R> {
    RigidBody {
        pos: d.pos.mul_add(h, body.pos),
        vel: d.vel.mul_add(h, body.vel),
        quat: d.quat.mul_add(h, body.quat),
        omega: d.omega.mul_add(h, body.omega),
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
    let w = wrench.with_external(model);
    let mut next = match integrator {
        Integrator::Euler => advance(body, &total_derivative(body, &w, model), dt),
        Integrator::SemiImplicitEuler => {
            let d = total_derivative(body, &w, model);
            let vel = d.vel.mul_add(dt, body.vel);
            let omega = d.omega.mul_add(dt, body.omega);
            RigidBody {
                pos: vel.mul_add(dt, body.pos),
                vel,
                quat: body.quat.derivative(omega).mul_add(dt, body.quat),
                omega,
            }
        }
        Integrator::Rk4 => {
            // `k₁ + 2k₂ + 2k₃ + k₄` summed as the stages come, so that each stage's
            // derivative dies with it instead of staying live to the end of the step (the
            // same operations in the same order as summing at the end).
            let (half, two) = (dt * R::splat(0.5), R::splat(2.0));
            let k1 = total_derivative(body, &w, model);
            let k2 = total_derivative(&advance(body, &k1, half), &w, model);
            let sum = weigh(&k1, &k2, two);
            let k3 = total_derivative(&advance(body, &k2, half), &w, model);
            let sum = weigh(&sum, &k3, two);
            let k4 = total_derivative(&advance(body, &k3, dt), &w, model);
            let sum = weigh(&sum, &k4, R::one());
            advance(body, &sum, dt * R::splat(1.0 / 6.0))
        }
    };
    next.quat = next.quat.normalize();
    next
}

/// `sum + weight · k`, component by component: one term of the RK4 combination
/// `k₁ + 2k₂ + 2k₃ + k₄` (the last with weight 1, a plain sum).
#[inline(always)]
fn weigh<R: Real>(sum: &BodyDerivative<R>, k: &BodyDerivative<R>, weight: R) -> BodyDerivative<R> {
    BodyDerivative {
        pos: k.pos.mul_add(weight, sum.pos),
        vel: k.vel.mul_add(weight, sum.vel),
        quat: k.quat.mul_add(weight, sum.quat),
        omega: k.omega.mul_add(weight, sum.omega),
    }
}
