//! Planar rigid-body dynamics (`docs/model.md`, "Planar drone") and the three integrators.

use super::angle::{sin_cos, wrap_angle};
use super::PlanarModel;
use crate::math::Real;
use crate::model::{Integrator, GRAVITY};

/// The rigid-body part of a planar drone's state, `[px, py, vx, vy, θ, ω]`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarBody<R> {
    /// Position, world frame (m).
    pub pos: [R; 2],
    /// Velocity, world frame (m/s).
    pub vel: [R; 2],
    /// Attitude (rad): body x = `[cos θ, sin θ]`, counter-clockwise positive; kept in
    /// `[−π, π]` by [`planar_integrate`].
    pub theta: R,
    /// Angular velocity `θ̇` (rad/s).
    pub omega: R,
}

/// Time derivative of a [`PlanarBody`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarDerivative<R> {
    /// `ṗ = v` (m/s).
    pub pos: [R; 2],
    /// `v̇` (m/s²).
    pub vel: [R; 2],
    /// `θ̇ = ω` (rad/s).
    pub theta: R,
    /// `ω̇` (rad/s²).
    pub omega: R,
}

/// Collective thrust and torque, held constant over one step (the input `u = [T; τ]`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PlanarWrench<R> {
    /// Collective thrust `T = T1 + T2` along body +y (N).
    pub thrust: R,
    /// Torque `τ` about the plane normal, counter-clockwise positive (N·m).
    pub torque: R,
}

/// Body axes of attitude `θ`: `(x_b, y_b)` with
/// `x_b = [cos θ, sin θ]`, `y_b = [−sin θ, cos θ]`.
#[inline(always)]
pub fn body_axes<R: Real>(theta: R) -> ([R; 2], [R; 2]) {
    let (s, c) = sin_cos(theta);
    ([c, s], [-s, c])
}

/// The planar rigid-body equations with linear body drag and a constant disturbance:
/// `ṗ = v`, `m v̇ = m g⃗ + T y_b + f_drag + f_ext` with `g⃗ = [0, −g]` and
/// `f_drag = −c_x (x_b·v) x_b − c_y (y_b·v) y_b`, `θ̇ = ω`, `J ω̇ = τ + τ_ext`.
#[inline(always)]
pub fn planar_derivative<R: Real>(
    body: &PlanarBody<R>,
    wrench: &PlanarWrench<R>,
    model: &PlanarModel<R>,
) -> PlanarDerivative<R> {
    let (x_b, y_b) = body_axes(body.theta);
    let [vx, vy] = body.vel;
    let drag_x = -model.drag[0] * (x_b[0] * vx + x_b[1] * vy);
    let drag_y = -model.drag[1] * (y_b[0] * vx + y_b[1] * vy);
    let fy = wrench.thrust + drag_y;
    let force =
        [fy * y_b[0] + drag_x * x_b[0] + model.ext_force[0], fy * y_b[1] + drag_x * x_b[1] + model.ext_force[1]];
    PlanarDerivative {
        pos: body.vel,
        vel: [force[0] * model.inv_mass, force[1] * model.inv_mass - R::splat(GRAVITY)],
        theta: body.omega,
        omega: (wrench.torque + model.ext_torque) * model.inv_inertia,
    }
}

/// `body + h · d`.
#[inline(always)]
fn advance<R: Real>(body: &PlanarBody<R>, d: &PlanarDerivative<R>, h: R) -> PlanarBody<R> {
    PlanarBody {
        pos: [body.pos[0] + d.pos[0] * h, body.pos[1] + d.pos[1] * h],
        vel: [body.vel[0] + d.vel[0] * h, body.vel[1] + d.vel[1] * h],
        theta: body.theta + d.theta * h,
        omega: body.omega + d.omega * h,
    }
}

/// `(a + 2b + 2c + d) · dt/6`, the RK4 combination.
#[inline(always)]
fn rk4_sum<R: Real>(sixth: R, a: R, b: R, c: R, d: R) -> R {
    let two = R::splat(2.0);
    (a + b * two + c * two + d) * sixth
}

/// Advances the planar body by `dt` (s) under a wrench held constant over the step, then
/// wraps `θ` into `[−π, π]` (the planar twin of the quadrotor's renormalization; the
/// wrapping is exact while `|θ|` stays below 16π, see [`wrap_angle`]).
///
/// Explicit Euler takes every component from the derivative at the start; semi-implicit
/// Euler updates `v`, `ω` first and then `p`, `θ` from the new velocities; RK4 is the
/// classical fourth-order Runge–Kutta.
#[inline(always)]
pub fn planar_integrate<R: Real>(
    body: &PlanarBody<R>,
    wrench: &PlanarWrench<R>,
    model: &PlanarModel<R>,
    dt: R,
    integrator: Integrator,
) -> PlanarBody<R> {
    let mut next = match integrator {
        Integrator::Euler => advance(body, &planar_derivative(body, wrench, model), dt),
        Integrator::SemiImplicitEuler => {
            let d = planar_derivative(body, wrench, model);
            let vel = [body.vel[0] + d.vel[0] * dt, body.vel[1] + d.vel[1] * dt];
            let omega = body.omega + d.omega * dt;
            PlanarBody {
                pos: [body.pos[0] + vel[0] * dt, body.pos[1] + vel[1] * dt],
                vel,
                theta: body.theta + omega * dt,
                omega,
            }
        }
        Integrator::Rk4 => {
            let half = dt * R::splat(0.5);
            let k1 = planar_derivative(body, wrench, model);
            let k2 = planar_derivative(&advance(body, &k1, half), wrench, model);
            let k3 = planar_derivative(&advance(body, &k2, half), wrench, model);
            let k4 = planar_derivative(&advance(body, &k3, dt), wrench, model);
            let s = dt * R::splat(1.0 / 6.0);
            PlanarBody {
                pos: [
                    body.pos[0] + rk4_sum(s, k1.pos[0], k2.pos[0], k3.pos[0], k4.pos[0]),
                    body.pos[1] + rk4_sum(s, k1.pos[1], k2.pos[1], k3.pos[1], k4.pos[1]),
                ],
                vel: [
                    body.vel[0] + rk4_sum(s, k1.vel[0], k2.vel[0], k3.vel[0], k4.vel[0]),
                    body.vel[1] + rk4_sum(s, k1.vel[1], k2.vel[1], k3.vel[1], k4.vel[1]),
                ],
                theta: body.theta + rk4_sum(s, k1.theta, k2.theta, k3.theta, k4.theta),
                omega: body.omega + rk4_sum(s, k1.omega, k2.omega, k3.omega, k4.omega),
            }
        }
    };
    next.theta = wrap_angle(next.theta);
    next
}
