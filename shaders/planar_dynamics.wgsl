// requires: dynamics.wgsl planar_angle.wgsl planar_model.wgsl
//
// Twin of `src/planar/dynamics.rs`: planar rigid-body dynamics (docs/model.md, "Planar
// drone") and the three integrators (`INTEGRATOR_*` of `dynamics.wgsl`); `GRAVITY` is the
// quadrotor's.

/// The rigid-body part of a planar drone's state, `[px, py, vx, vy, θ, ω]` (Rust:
/// `PlanarBody<f32>`).
struct PlanarBody {
    /// Position, world frame (m).
    pos: vec2<f32>,
    /// Velocity, world frame (m/s).
    vel: vec2<f32>,
    /// Attitude (rad): body x = `[cos θ, sin θ]`, counter-clockwise positive; kept in
    /// `[−π, π]` by `planar_integrate`.
    theta: f32,
    /// Angular velocity `θ̇` (rad/s).
    omega: f32,
}

/// Time derivative of a `PlanarBody` (Rust: `PlanarDerivative<f32>`).
struct PlanarDerivative {
    /// `ṗ = v` (m/s).
    pos: vec2<f32>,
    /// `v̇` (m/s²).
    vel: vec2<f32>,
    /// `θ̇ = ω` (rad/s).
    theta: f32,
    /// `ω̇` (rad/s²).
    omega: f32,
}

/// Collective thrust and torque, held constant over one step (Rust: `PlanarWrench<f32>`).
struct PlanarWrench {
    /// Collective thrust `T = T1 + T2` along body +y (N).
    thrust: f32,
    /// Torque `τ` about the plane normal, counter-clockwise positive (N·m).
    torque: f32,
}

/// Body axes of attitude `θ` (Rust: the tuple `(x_b, y_b)` of `body_axes`).
struct BodyAxes {
    /// `x_b = [cos θ, sin θ]`.
    x: vec2<f32>,
    /// `y_b = [−sin θ, cos θ]`.
    y: vec2<f32>,
}

/// Body axes of attitude `θ`: `x_b = [cos θ, sin θ]`, `y_b = [−sin θ, cos θ]`.
fn body_axes(theta: f32) -> BodyAxes {
    let sc = sin_cos(theta);
    return BodyAxes(vec2<f32>(sc.y, sc.x), vec2<f32>(-sc.x, sc.y));
}

/// The planar rigid-body equations with linear body drag and a constant disturbance:
/// `ṗ = v`, `m v̇ = m g⃗ + T y_b + f_drag + f_ext` with `g⃗ = [0, −g]` and
/// `f_drag = −c_x (x_b·v) x_b − c_y (y_b·v) y_b`, `θ̇ = ω`, `J ω̇ = τ + τ_ext`.
fn planar_derivative(body: PlanarBody, wrench: PlanarWrench, model: PlanarModel) -> PlanarDerivative {
    let axes = body_axes(body.theta);
    let x_b = axes.x;
    let y_b = axes.y;
    let vx = body.vel.x;
    let vy = body.vel.y;
    let drag_x = -model.drag[0] * (x_b.x * vx + x_b.y * vy);
    let drag_y = -model.drag[1] * (y_b.x * vx + y_b.y * vy);
    let fy = wrench.thrust + drag_y;
    let force = vec2<f32>(
        fy * y_b.x + drag_x * x_b.x + model.ext_force[0],
        fy * y_b.y + drag_x * x_b.y + model.ext_force[1],
    );
    return PlanarDerivative(
        body.vel,
        vec2<f32>(force.x * model.inv_mass, force.y * model.inv_mass - GRAVITY),
        body.omega,
        (wrench.torque + model.ext_torque) * model.inv_inertia,
    );
}

/// `body + h · d` (Rust: the private `advance`; renamed, `advance` is the quadrotor's).
fn planar_advance(body: PlanarBody, d: PlanarDerivative, h: f32) -> PlanarBody {
    return PlanarBody(body.pos + d.pos * h, body.vel + d.vel * h, body.theta + d.theta * h, body.omega + d.omega * h);
}

/// `(a + 2b + 2c + d) · dt/6`, the RK4 combination (Rust: the private `rk4_sum`).
fn planar_rk4_sum(sixth: f32, a: f32, b: f32, c: f32, d: f32) -> f32 {
    let two = 2.0;
    return (a + b * two + c * two + d) * sixth;
}

/// Advances the planar body by `dt` (s) under a wrench held constant over the step, then
/// wraps `θ` into `[−π, π]`. `integrator` is one of the `INTEGRATOR_*` codes (the step
/// passes the pipeline constant `INTEGRATOR`). Explicit Euler takes every component from
/// the derivative at the start; semi-implicit Euler updates `v`, `ω` first and then `p`,
/// `θ` from the new velocities; RK4 is the classical fourth-order Runge–Kutta.
fn planar_integrate(body: PlanarBody, wrench: PlanarWrench, model: PlanarModel, dt: f32, integrator: u32) -> PlanarBody {
    var next: PlanarBody;
    if integrator == INTEGRATOR_EULER {
        next = planar_advance(body, planar_derivative(body, wrench, model), dt);
    } else if integrator == INTEGRATOR_SEMI_IMPLICIT_EULER {
        let d = planar_derivative(body, wrench, model);
        let vel = body.vel + d.vel * dt;
        let omega = body.omega + d.omega * dt;
        next = PlanarBody(body.pos + vel * dt, vel, body.theta + omega * dt, omega);
    } else {
        let half = dt * 0.5;
        let k1 = planar_derivative(body, wrench, model);
        let k2 = planar_derivative(planar_advance(body, k1, half), wrench, model);
        let k3 = planar_derivative(planar_advance(body, k2, half), wrench, model);
        let k4 = planar_derivative(planar_advance(body, k3, dt), wrench, model);
        let s = dt * (1.0 / 6.0);
        next = PlanarBody(
            vec2<f32>(
                body.pos.x + planar_rk4_sum(s, k1.pos.x, k2.pos.x, k3.pos.x, k4.pos.x),
                body.pos.y + planar_rk4_sum(s, k1.pos.y, k2.pos.y, k3.pos.y, k4.pos.y),
            ),
            vec2<f32>(
                body.vel.x + planar_rk4_sum(s, k1.vel.x, k2.vel.x, k3.vel.x, k4.vel.x),
                body.vel.y + planar_rk4_sum(s, k1.vel.y, k2.vel.y, k3.vel.y, k4.vel.y),
            ),
            body.theta + planar_rk4_sum(s, k1.theta, k2.theta, k3.theta, k4.theta),
            body.omega + planar_rk4_sum(s, k1.omega, k2.omega, k3.omega, k4.omega),
        );
    }
    next.theta = wrap_angle(next.theta);
    return next;
}
