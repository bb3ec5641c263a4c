// requires: math.wgsl quat.wgsl model.wgsl
//
// Twin of `src/model/dynamics.rs`: rigid-body dynamics of the quadrotor (Newton–Euler on a
// unit quaternion, docs/model.md) and the three integrators.

/// Standard gravity (m/s²); the world's gravity vector is `[0, 0, −GRAVITY]` (z up).
const GRAVITY: f32 = 9.81;

/// `Integrator::Euler` (the value of the pipeline constant `INTEGRATOR`).
const INTEGRATOR_EULER: u32 = 0u;
/// `Integrator::SemiImplicitEuler`.
const INTEGRATOR_SEMI_IMPLICIT_EULER: u32 = 1u;
/// `Integrator::Rk4`.
const INTEGRATOR_RK4: u32 = 2u;

/// The rigid-body part of a drone's state.
struct RigidBody {
    /// Position, world frame (m).
    pos: vec3<f32>,
    /// Velocity, world frame (m/s).
    vel: vec3<f32>,
    /// Attitude, body → world, unit quaternion `(x, y, z, w)`.
    quat: vec4<f32>,
    /// Angular velocity, body frame (rad/s).
    omega: vec3<f32>,
}

/// True if some drone of the batch has a different drag coefficient along its body x
/// and y axes (`c_x ≠ c_y`): only then does `total_derivative` have code for the drag
/// term along body y. A pipeline-overridable constant, like `INTEGRATOR`: a driver that
/// runs invocations as the lanes of CPU vector registers (Mesa's llvmpipe) executes
/// both sides of every branch under a lane mask, and the term costs an RK4 step of the
/// usual symmetric drones about a sixth of its time there (Rust:
/// `gpu::layout::ANISOTROPIC_DRAG_OVERRIDE`, scanned from the models).
override ANISOTROPIC_DRAG: bool = true;

/// Time derivative of a `RigidBody`.
struct BodyDerivative {
    /// `ṗ = v` (m/s).
    pos: vec3<f32>,
    /// `v̇` (m/s²).
    vel: vec3<f32>,
    /// `q̇` (1/s).
    quat: vec4<f32>,
    /// `ω̇` (rad/s²).
    omega: vec3<f32>,
}

/// The wrench the rotors apply, held constant over one step.
struct Wrench {
    /// Collective thrust along body +z (N).
    thrust: f32,
    /// Torque, body frame (N·m), including random torque impulses.
    torque: vec3<f32>,
    /// Extra force, world frame (N): the random gust and force impulses of this step
    /// (the constant disturbance is in the model).
    force: vec3<f32>,
}

/// The wrench with what stays constant over a step added in: the model's external force
/// and torque, and gravity as the force `m g` (Rust: `Wrench::with_external`).
fn wrench_with_external(w: Wrench, model: DroneModel) -> Wrench {
    let weight = vec3<f32>(0.0, 0.0, model.mass * -GRAVITY);
    return Wrench(w.thrust, w.torque + vec3_from_array(model.ext_torque), w.force + vec3_from_array(model.ext_force) + weight);
}

/// The Newton–Euler right-hand side with linear body drag and disturbances:
/// `ṗ = v`, `m v̇ = m g + R e3 T + R(−c ∘ Rᵀv) + f_ext + f_random`, `q̇ = ½ q ⊗ ω`,
/// `J ω̇ = (J ω) × ω + τ + τ_ext`, of a wrench that already holds the external force and
/// torque and the weight (`wrench_with_external`). The drag `R (c ∘ Rᵀ v)` is computed as
/// `c_x v + (c_z − c_x)(b₃·v) b₃ + (c_y − c_x)(b₂·v) b₂` (`bᵢ` the columns of `R`, which
/// sum `bᵢ bᵢᵀ` to the identity), the `b₂` term only where `c_x ≠ c_y` (Rust:
/// `total_derivative`, which the public `derivative` calls with `Wrench::with_external`).
fn total_derivative(body: RigidBody, total: Wrench, model: DroneModel) -> BodyDerivative {
    let m = quat_to_matrix(body.quat);
    let v = body.vel;
    let cx = model.drag[0];
    let cy = model.drag[1];
    let cz = model.drag[2];
    var drag = v * cx + m[2] * ((cz - cx) * vec3_dot(m[2], v));
    if ANISOTROPIC_DRAG && cy != cx {
        drag = drag + m[1] * ((cy - cx) * vec3_dot(m[1], v));
    }
    let force = m[2] * total.thrust - drag + total.force;
    let j_omega = body.omega * vec3_from_array(model.inertia);
    let torque = vec3_cross(j_omega, body.omega) + total.torque;
    return BodyDerivative(body.vel, force * model.inv_mass, quat_derivative(body.quat, body.omega), torque * vec3_from_array(model.inv_inertia));
}

/// `body + h · d`, component by component (the Euler update inside every integrator).
fn advance(body: RigidBody, d: BodyDerivative, h: f32) -> RigidBody {
    return RigidBody(body.pos + d.pos * h, body.vel + d.vel * h, quat_add(body.quat, quat_scale(d.quat, h)), body.omega + d.omega * h);
}

/// `sum + weight · k`, component by component: one term of the RK4 combination
/// `k₁ + 2k₂ + 2k₃ + k₄`, summed as the stages come (Rust: the private `weigh`).
fn weigh(sum: BodyDerivative, k: BodyDerivative, weight: f32) -> BodyDerivative {
    return BodyDerivative(sum.pos + k.pos * weight, sum.vel + k.vel * weight, quat_add(sum.quat, quat_scale(k.quat, weight)), sum.omega + k.omega * weight);
}

/// Advances the rigid body by `dt` (s) under a wrench held constant over the step, then
/// renormalizes the quaternion. `integrator` is one of the `INTEGRATOR_*` codes; the
/// step passes the pipeline constant `INTEGRATOR`, so the branch is resolved when the
/// pipeline is compiled, never per drone.
fn integrate(body: RigidBody, wrench: Wrench, model: DroneModel, dt: f32, integrator: u32) -> RigidBody {
    var next: RigidBody;
    let w = wrench_with_external(wrench, model);
    if integrator == INTEGRATOR_EULER {
        next = advance(body, total_derivative(body, w, model), dt);
    } else if integrator == INTEGRATOR_SEMI_IMPLICIT_EULER {
        let d = total_derivative(body, w, model);
        let vel = body.vel + d.vel * dt;
        let omega = body.omega + d.omega * dt;
        next = RigidBody(body.pos + vel * dt, vel, quat_add(body.quat, quat_scale(quat_derivative(body.quat, omega), dt)), omega);
    } else {
        let half = dt * 0.5;
        let k1 = total_derivative(body, w, model);
        let k2 = total_derivative(advance(body, k1, half), w, model);
        var sum = weigh(k1, k2, 2.0);
        let k3 = total_derivative(advance(body, k2, half), w, model);
        sum = weigh(sum, k3, 2.0);
        let k4 = total_derivative(advance(body, k3, dt), w, model);
        sum = weigh(sum, k4, 1.0);
        next = advance(body, sum, dt * (1.0 / 6.0));
    }
    next.quat = quat_normalize(next.quat);
    return next;
}
