// requires: math.wgsl dynamics.wgsl planar_angle.wgsl planar_model.wgsl planar_dynamics.wgsl planar_flatness.wgsl
//
// Twin of `src/planar/control.rs`: the flatness-based cascaded controller of the planar
// drone (derivation in the Rust module docs and docs/model.md, "Planar drone"):
//
//   f_d = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_r,   T = m f_d · y_b,
//   e_θ = atan2(f_d × y_b, f_d · y_b),   τ = J (−K_P,τ e_θ − K_D,τ (ω − ω_r) + α_r),
//   [T1, T2] = clamp(B⁻¹ [T, τ], T_min, T_max).

/// Gains of the planar cascaded controller (Rust: `PlanarGains<f32>`, `#[repr(C)]`, 10
/// `f32`s). Position arrays are `[x, y]`, world frame.
struct PlanarGains {
    /// Position proportional gain `K_p` (1/s²).
    kp_pos: array<f32, 2>,
    /// Velocity gain `K_d` (1/s).
    kd_pos: array<f32, 2>,
    /// Position integral gain `K_i` (1/s³).
    ki_pos: array<f32, 2>,
    /// Anti-windup limit on each component of the position-error integral (m·s).
    i_limit: array<f32, 2>,
    /// Attitude proportional gain `K_P,τ` (1/s²).
    kp_att: f32,
    /// Body-rate gain `K_D,τ` (1/s).
    kd_att: f32,
}

/// What the planar controller tracks at one instant (Rust: `PlanarReference<f32>`,
/// `#[repr(C)]`, 10 `f32`s), world frame.
struct PlanarReference {
    /// Position (m).
    pos: array<f32, 2>,
    /// Velocity (m/s).
    vel: array<f32, 2>,
    /// Acceleration (m/s²), fed forward in the position loop.
    acc: array<f32, 2>,
    /// Jerk (m/s³), fed forward through `ω_r`.
    jerk: array<f32, 2>,
    /// Snap (m/s⁴), fed forward through `α_r`.
    snap: array<f32, 2>,
}

/// Result of one planar controller update (Rust: `PlanarControlOutput<f32>`).
struct PlanarControlOutput {
    /// Commanded rotor thrusts after clamping to `[thrust_min, thrust_max]` (N).
    thrusts: vec2<f32>,
    /// True if at least one rotor command was clamped.
    saturated: bool,
    /// False if the controller produced a non-finite command.
    finite: bool,
    /// Updated position-error integral (m·s).
    pos_int: vec2<f32>,
}

/// The position loop's result (Rust: the tuple `(f_d, int)`).
struct PlanarPositionOutput {
    /// Desired acceleration `f_d` (m/s²).
    f_d: vec2<f32>,
    /// The updated, clamped error integral (m·s).
    pos_int: vec2<f32>,
}

/// The allocation's result (Rust: the tuple `(thrusts, saturated, finite)`).
struct PlanarAllocation {
    /// Clamped rotor thrusts (N).
    thrusts: vec2<f32>,
    /// True if either was clamped.
    saturated: bool,
    /// True if both were finite before clamping.
    finite: bool,
}

/// Position loop: the desired acceleration
/// `f_d = −g⃗ − K_p e_p − K_d e_v − K_i ∫e_p + a_r` (m/s²) and the updated, clamped
/// error integral (m·s).
fn planar_position_control(
    body: PlanarBody,
    reference: PlanarReference,
    gains: PlanarGains,
    pos_int: vec2<f32>,
    dt_ctrl: f32,
) -> PlanarPositionOutput {
    let e_p = vec2<f32>(body.pos.x - reference.pos[0], body.pos.y - reference.pos[1]);
    let e_v = vec2<f32>(body.vel.x - reference.vel[0], body.vel.y - reference.vel[1]);
    let integral = vec2<f32>(
        real_clamp(pos_int.x + e_p.x * dt_ctrl, -gains.i_limit[0], gains.i_limit[0]),
        real_clamp(pos_int.y + e_p.y * dt_ctrl, -gains.i_limit[1], gains.i_limit[1]),
    );
    let f_d = vec2<f32>(
        -gains.kp_pos[0] * e_p.x - gains.kd_pos[0] * e_v.x - gains.ki_pos[0] * integral.x + reference.acc[0],
        GRAVITY - gains.kp_pos[1] * e_p.y - gains.kd_pos[1] * e_v.y - gains.ki_pos[1] * integral.y + reference.acc[1],
    );
    return PlanarPositionOutput(f_d, integral);
}

/// Attitude error `e_θ = θ − θ_d` wrapped into `[−π, π]` (rad), with `θ_d` the attitude
/// whose body y points along `f_d`: `atan2(f_d × y_b, f_d · y_b)`. Zero for `f_d = 0`.
fn planar_attitude_error(f_d: vec2<f32>, y_b: vec2<f32>) -> f32 {
    let cross = f_d.x * y_b.y - f_d.y * y_b.x;
    let dot = f_d.x * y_b.x + f_d.y * y_b.y;
    return angle_atan2(cross, dot);
}

/// Attitude loop with flatness feed-forward: `τ = J (−K_P,τ e_θ − K_D,τ (ω − ω_r) + α_r)`
/// (N·m).
fn planar_attitude_control(e_theta: f32, omega: f32, ff: PlanarFeedforward, gains: PlanarGains, model: PlanarModel) -> f32 {
    return model.inertia * (ff.alpha - gains.kp_att * e_theta - gains.kd_att * (omega - ff.omega));
}

/// Allocation: rotor thrusts `B⁻¹ [T, τ]`, clamped to the per-rotor limits.
fn planar_allocate(wrench: PlanarWrench, model: PlanarModel) -> PlanarAllocation {
    let raw = planar_model_thrusts_from_wrench(model, wrench.thrust, wrench.torque);
    let saturated = (raw.x < model.thrust_min)
        | (raw.x > model.thrust_max)
        | (raw.y < model.thrust_min)
        | (raw.y > model.thrust_max);
    let finite = real_is_finite(raw.x) & real_is_finite(raw.y);
    return PlanarAllocation(
        vec2<f32>(real_clamp(raw.x, model.thrust_min, model.thrust_max), real_clamp(raw.y, model.thrust_min, model.thrust_max)),
        saturated,
        finite,
    );
}

/// The whole planar controller: position loop, thrust projection
/// `T = m f_d · y_b`, attitude error, attitude loop with flatness feed-forward from the
/// reference, allocation with clamping.
fn planar_control(
    body: PlanarBody,
    reference: PlanarReference,
    gains: PlanarGains,
    model: PlanarModel,
    pos_int: vec2<f32>,
    dt_ctrl: f32,
) -> PlanarControlOutput {
    let position = planar_position_control(body, reference, gains, pos_int, dt_ctrl);
    let f_d = position.f_d;
    let sc = sin_cos(body.theta);
    let y_b = vec2<f32>(-sc.x, sc.y);
    let thrust = model.mass * (f_d.x * y_b.x + f_d.y * y_b.y);
    let e_theta = planar_attitude_error(f_d, y_b);
    let ff = planar_flat_feedforward(reference.acc, reference.jerk, reference.snap);
    let torque = planar_attitude_control(e_theta, body.omega, ff, gains, model);
    let a = planar_allocate(PlanarWrench(thrust, torque), model);
    return PlanarControlOutput(a.thrusts, a.saturated, a.finite, position.pos_int);
}

/// Pitch-rate loop (`ControllerKind::Rate`; Rust: `planar_rate_control`): the command
/// packed in the reference, `vel[0]` = pitch-rate command `ω_d` (rad/s), `acc[1]` =
/// mass-normalized collective thrust `c` (m/s²). `α = K_D,τ (ω_d − ω)`, `τ = J α`,
/// `T = m c`, then allocation with clamping; the position-error integral is kept.
fn planar_rate_control(body: PlanarBody, command: PlanarReference, gains: PlanarGains, model: PlanarModel, pos_int: vec2<f32>) -> PlanarControlOutput {
    let alpha = gains.kd_att * (command.vel[0] - body.omega);
    let a = planar_allocate(PlanarWrench(model.mass * command.acc[1], model.inertia * alpha), model);
    return PlanarControlOutput(a.thrusts, a.saturated, a.finite, pos_int);
}
