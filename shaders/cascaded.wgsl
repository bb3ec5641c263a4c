// requires: math.wgsl quat.wgsl model.wgsl dynamics.wgsl flatness.wgsl
//
// Twin of `src/control/cascaded.rs`: the cascaded position → attitude controller
// (Lee, Leok & McClamroch 2010; formulas in the Rust module and docs/model.md), with the
// flatness feed-forward of `flatness.wgsl` (which in turn uses `desired_attitude`).

/// True if some drone's reference (setpoint or trajectory) has a velocity: only then
/// does the cascaded or LQR controller have code for the drag feed-forward. A
/// pipeline-overridable constant, like `INTEGRATOR`: a driver that runs invocations as
/// the lanes of CPU vector registers (Mesa's llvmpipe) executes both sides of every
/// branch under a lane mask, so a term that is zero for every drone would still cost
/// every control step (Rust: `gpu::layout::FF_DRAG_OVERRIDE`, from a scan of the
/// references; the CPU twin skips the term per lane group, `FeedForwardTerms`).
override FF_DRAG: bool = true;
/// True if some drone's reference has a jerk, snap, yaw rate or yaw acceleration: only
/// then does the cascaded controller run the flatness map's rates
/// (`attitude_reference`, `attitude_control`), else it holds the attitude of the thrust
/// direction with zero rates (`attitude_hold`), as for a setpoint (Rust:
/// `gpu::layout::FF_RATES_OVERRIDE`).
override FF_RATES: bool = true;

/// Gains of the cascaded controller. Per-axis arrays are `[x, y, z]` in the world frame
/// for position and `[roll, pitch, yaw]` (body axes) for attitude. Same layout as Rust's
/// `#[repr(C)] Gains<f32>`: 18 `f32`s.
struct Gains {
    /// Position proportional gain (1/s²).
    kp_pos: array<f32, 3>,
    /// Velocity (position derivative) gain (1/s).
    kd_pos: array<f32, 3>,
    /// Position integral gain (1/s³); 0 disables the integral term.
    ki_pos: array<f32, 3>,
    /// Anti-windup limit on the position error integral (m·s).
    i_limit: array<f32, 3>,
    /// Attitude proportional gain (1/s²): `α = −kp_att ∘ e_R − kd_att ∘ ω`.
    kp_att: array<f32, 3>,
    /// Body-rate gain (1/s).
    kd_att: array<f32, 3>,
}

/// What the controller tracks at one instant. Same layout as Rust's
/// `#[repr(C)] Reference<f32>`: 19 `f32`s.
struct Reference {
    /// Desired position, world frame (m).
    pos: array<f32, 3>,
    /// Desired velocity, world frame (m/s).
    vel: array<f32, 3>,
    /// Feed-forward acceleration, world frame (m/s²).
    acc: array<f32, 3>,
    /// `cos(ψ_d / 2)`.
    yaw_cos_half: f32,
    /// `sin(ψ_d / 2)`.
    yaw_sin_half: f32,
    /// Feed-forward jerk, world frame (m/s³): body-rate feed-forward.
    jerk: array<f32, 3>,
    /// Feed-forward snap, world frame (m/s⁴): angular-acceleration feed-forward.
    snap: array<f32, 3>,
    /// Feed-forward yaw rate (rad/s).
    yaw_rate: f32,
    /// Feed-forward yaw acceleration (rad/s²).
    yaw_acc: f32,
}

/// Result of the position loop: the Rust twin returns the tuple `(f_d, pos_int)`.
struct PositionOutput {
    /// Desired acceleration `f_d` (m/s²).
    f_d: vec3<f32>,
    /// Updated, clamped position-error integral (m·s).
    pos_int: vec3<f32>,
}

/// Result of the allocation: the Rust twin returns `(thrusts, saturated, finite)`.
struct Allocation {
    /// Rotor thrusts after clamping (N).
    thrusts: vec4<f32>,
    /// True if at least one rotor command was clamped.
    saturated: bool,
    /// True if every rotor command was finite before clamping.
    finite: bool,
}

/// Result of one controller update (`ControlOutput`).
struct ControlOutput {
    /// Commanded rotor thrusts after clamping to `[thrust_min, thrust_max]` (N).
    thrusts: vec4<f32>,
    /// True if at least one rotor command was clamped.
    saturated: bool,
    /// False if the controller produced a non-finite command (a diverging drone).
    finite: bool,
    /// Updated position-error integral (m·s).
    pos_int: vec3<f32>,
}

/// Position loop: the desired acceleration
/// `f_d = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_d` (m/s²) and the updated, clamped
/// error integral.
fn position_control(body: RigidBody, reference: Reference, gains: Gains, pos_int: vec3<f32>, dt_ctrl: f32) -> PositionOutput {
    let e_p = body.pos - vec3_from_array(reference.pos);
    let e_v = body.vel - vec3_from_array(reference.vel);
    let new_int = vec3_clamp_abs(pos_int + e_p * dt_ctrl, vec3_from_array(gains.i_limit));
    let f_d = vec3<f32>(0.0, 0.0, GRAVITY) - e_p * vec3_from_array(gains.kp_pos) - e_v * vec3_from_array(gains.kd_pos)
        - new_int * vec3_from_array(gains.ki_pos)
        + vec3_from_array(reference.acc);
    return PositionOutput(f_d, new_int);
}

/// Desired attitude from the desired thrust direction `z_d` (unit) and yaw:
/// `q_d = q_tilt ⊗ q_yaw`, where `q_tilt` is the shortest rotation taking `e3` to `z_d`,
/// `(e3 × z_d, 1 + e3·z_d) / ‖·‖ = (−z_y, z_x, 0, 1 + z_z) / sqrt(2 (1 + z_z))`, and
/// `q_yaw = (0, 0, sin(ψ/2), cos(ψ/2))`. For `z_d = −e3` the tilt is π about body x.
fn desired_attitude(z_d: vec3<f32>, yaw_cos_half: f32, yaw_sin_half: f32) -> vec4<f32> {
    let one_plus = 1.0 + z_d.z;
    let upright = one_plus > 1e-6;
    let safe = select(1.0, one_plus, upright);
    let inv = 1.0 / sqrt(2.0 * safe);
    // The tilt (x, y, 0, w) times the yaw quaternion, without the zero products.
    let tx = select(1.0, -z_d.y * inv, upright);
    let ty = select(0.0, z_d.x * inv, upright);
    let tw = select(0.0, one_plus * inv, upright);
    let c = yaw_cos_half;
    let s = yaw_sin_half;
    return vec4<f32>(tx * c + ty * s, ty * c - tx * s, tw * s, tw * c);
}

/// Attitude error on SO(3), `e_R = ½ vee(R_dᵀ R − Rᵀ R_d)`, computed from quaternions:
/// with `q_e = q_d* ⊗ q = (v, w)`, `e_R = 2 w v` (rad for small errors).
fn attitude_error(quat: vec4<f32>, quat_d: vec4<f32>) -> vec3<f32> {
    let q_e = quat_mul(quat_conjugate(quat_d), quat);
    return quat_vector(q_e) * (2.0 * q_e.w);
}

/// Attitude loop with rate and angular-acceleration feed-forward (Lee et al. 2010):
/// `e_ω = ω − Rᵀ R_d ω_d`, `α = −K_P,τ e_R − K_D,τ e_ω − ω × (Rᵀ R_d ω_d) + Rᵀ R_d ω̇_d`,
/// then `τ = J α − (J ω) × ω` (N·m). `q_e = q_d* ⊗ q` (i.e. `R_dᵀ R`) rotates the desired
/// rates into the body frame. With `ω_d = ω̇_d = 0` this is `α = −K_P,τ e_R − K_D,τ ω`.
fn attitude_control(
    e_r: vec3<f32>,
    q_e: vec4<f32>,
    omega: vec3<f32>,
    omega_d: vec3<f32>,
    omega_dot_d: vec3<f32>,
    gains: Gains,
    model: DroneModel,
) -> vec3<f32> {
    let omega_r = quat_rotate_inv(q_e, omega_d);
    let alpha = -(e_r * vec3_from_array(gains.kp_att))
        - (omega - omega_r) * vec3_from_array(gains.kd_att)
        - vec3_cross(omega, omega_r)
        + quat_rotate_inv(q_e, omega_dot_d);
    return body_torque(alpha, omega, model);
}

/// `f` plus the drag the reference velocity meets, `ff_drag · R (c ∘ Rᵀ v_d) / m` at
/// attitude `q`, where the pipeline has the term (`FF_DRAG`); else `f`.
fn with_drag_feedforward(f: vec3<f32>, q: vec4<f32>, reference: Reference, model: DroneModel, ff_drag: f32) -> vec3<f32> {
    if FF_DRAG {
        let drag = quat_rotate(q, quat_rotate_inv(q, vec3_from_array(reference.vel)) * vec3_from_array(model.drag));
        return f + drag * (model.inv_mass * ff_drag);
    }
    return f;
}

/// The flatness map (`attitude_reference`) of the specific force `f` with the
/// reference's jerk, snap and yaw (`ḟ ≈ j_ref`, `f̈ ≈ s_ref`).
fn reference_attitude(f: vec3<f32>, r: Reference) -> AttitudeReference {
    return attitude_reference(f, vec3_from_array(r.jerk), vec3_from_array(r.snap), r.yaw_cos_half, r.yaw_sin_half, r.yaw_rate, r.yaw_acc);
}

/// `attitude_control` without body-rate and angular-acceleration feed-forward
/// (`ω_d = ω̇_d = 0`): `α = −K_P,τ e_R − K_D,τ ω`, `τ = J α − (J ω) × ω`.
fn attitude_hold(e_r: vec3<f32>, omega: vec3<f32>, gains: Gains, model: DroneModel) -> vec3<f32> {
    let alpha = -(e_r * vec3_from_array(gains.kp_att)) - omega * vec3_from_array(gains.kd_att);
    return body_torque(alpha, omega, model);
}

/// The body torque that gives angular acceleration `α` at body rates `ω`:
/// `τ = J α − (J ω) × ω` (N·m).
fn body_torque(alpha: vec3<f32>, omega: vec3<f32>, model: DroneModel) -> vec3<f32> {
    let j = vec3_from_array(model.inertia);
    return alpha * j - vec3_cross(omega * j, omega);
}

/// Allocation: rotor thrusts `B⁻¹ [T, τ]`, clamped to the per-rotor limits. Returns the
/// clamped thrusts, whether any was clamped, and whether all were finite before clamping.
fn allocate(thrust: f32, torque: vec3<f32>, model: DroneModel) -> Allocation {
    let raw = thrusts_from_wrench(model, thrust, torque);
    let lo = model.thrust_min;
    let hi = model.thrust_max;
    let saturated = any(raw < vec4<f32>(lo)) | any(raw > vec4<f32>(hi));
    let finite = real_is_finite(raw.x) & real_is_finite(raw.y) & real_is_finite(raw.z) & real_is_finite(raw.w);
    let clamped = vec4<f32>(real_clamp(raw.x, lo, hi), real_clamp(raw.y, lo, hi), real_clamp(raw.z, lo, hi), real_clamp(raw.w, lo, hi));
    return Allocation(clamped, saturated, finite);
}

/// The whole cascaded controller: position loop, thrust `T = m f_d · (R e3)`, desired
/// attitude with body-rate and angular-acceleration feed-forward from the reference's
/// jerk and snap (the flatness map of `attitude_reference`, applied to `f_d` with
/// `ḟ ≈ j_ref`, `f̈ ≈ s_ref`), SO(3) error, attitude loop, allocation with clamping.
///
/// `ff_drag` (0 or 1) adds the drag the reference velocity meets to the desired force,
/// `R (c ∘ Rᵀ v_d) / m` at the current attitude: with it, a drone following the
/// reference exactly needs no position error to overcome drag.
///
/// The terms that the pipeline constants `FF_DRAG` and `FF_RATES` leave out (zero for
/// every drone of the batch) are not computed, as the Rust twin skips them per lane
/// group: the drag feed-forward without a reference velocity, and the flatness map's
/// rates (`attitude_hold` instead of `attitude_control`) without jerk, snap and yaw
/// derivatives. The results are those of the whole formula. (Branching around them per
/// drone instead made the step on lavapipe 4 % slower, 65 536 drones, RK4, Zen 5 EPYC:
/// both sides ran under the lane mask.)
fn cascaded_control(
    body: RigidBody,
    reference: Reference,
    gains: Gains,
    model: DroneModel,
    pos_int: vec3<f32>,
    dt_ctrl: f32,
    ff_drag: f32,
) -> ControlOutput {
    let pc = position_control(body, reference, gains, pos_int, dt_ctrl);
    let q = body.quat;
    let f_d = with_drag_feedforward(pc.f_d, q, reference, model, ff_drag);
    let thrust = model.mass * vec3_dot(f_d, quat_body_z(q));
    var torque: vec3<f32>;
    if FF_RATES {
        let att = reference_attitude(f_d, reference);
        let q_e = quat_mul(quat_conjugate(att.quat), q);
        let e_r = quat_vector(q_e) * (2.0 * q_e.w);
        torque = attitude_control(e_r, q_e, body.omega, att.omega, att.omega_dot, gains, model);
    } else {
        let q_d = desired_attitude(thrust_direction(f_d).z, reference.yaw_cos_half, reference.yaw_sin_half);
        torque = attitude_hold(attitude_error(q, q_d), body.omega, gains, model);
    }
    let a = allocate(thrust, torque, model);
    return ControlOutput(a.thrusts, a.saturated, a.finite, pc.pos_int);
}

/// Body-rate loop (`ControllerKind::Rate`; Rust: `rate_control`): the command packed in
/// the reference, `vel` = body-rate command `ω_d` (rad/s), `acc.z` = mass-normalized
/// collective thrust `c` (m/s²). `α = K_D,τ ∘ (ω_d − ω)`, `τ = J α − (J ω) × ω`,
/// `T = m c`, then allocation with clamping; the position-error integral is kept.
fn rate_control(body: RigidBody, command: Reference, gains: Gains, model: DroneModel, pos_int: vec3<f32>) -> ControlOutput {
    let omega = body.omega;
    let alpha = (vec3_from_array(command.vel) - omega) * vec3_from_array(gains.kd_att);
    let torque = body_torque(alpha, omega, model);
    let a = allocate(model.mass * command.acc[2], torque, model);
    return ControlOutput(a.thrusts, a.saturated, a.finite, pos_int);
}
