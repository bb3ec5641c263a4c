// requires: math.wgsl rotor.wgsl step.wgsl planar_model.wgsl planar_dynamics.wgsl planar_control.wgsl
//
// Twin of `src/planar/step.rs`: one physics step of one planar drone, in the quadrotor's
// order: reference (given) → controller (on control steps, held in between) →
// allocation → rotor lag → wrench (with random gust and impulses) → integration →
// metrics and status. It reuses the quadrotor step's `StepConstants`, `StepNoise`,
// `Metrics`, `STATUS_*` codes and the pipeline
// constants `INTEGRATOR` and `CONTROLLER` (`step.wgsl`), and `rotor_lag`
// (`rotor.wgsl`). The loop around it is `advance_planar_batch` in `planar_main.wgsl`.

/// The state of one planar drone, in registers (Rust: `PlanarState<f32>`).
struct PlanarState {
    /// Position, world frame (m).
    pos: vec2<f32>,
    /// Velocity, world frame (m/s).
    vel: vec2<f32>,
    /// Attitude θ (rad), in `[−π, π]` after every step.
    theta: f32,
    /// Angular velocity θ̇ (rad/s).
    omega: f32,
    /// Actual rotor thrusts (N), after the first-order lag: `[T1, T2]`.
    thrust: vec2<f32>,
    /// Commanded rotor thrusts (N), held between controller updates.
    thrust_cmd: vec2<f32>,
    /// Integral of the position error (m·s), for the controller's I term.
    pos_int: vec2<f32>,
    /// Random gust force, world frame (N), x and y: the state of the gust process (zero
    /// when gusts are off).
    gust: vec2<f32>,
}

/// The rigid-body part (`PlanarState::body`).
fn planar_state_body(s: PlanarState) -> PlanarBody {
    return PlanarBody(s.pos, s.vel, s.theta, s.omega);
}

/// Replaces the rigid-body part (`PlanarState::set_body`).
fn planar_state_set_body(s: ptr<function, PlanarState>, b: PlanarBody) {
    (*s).pos = b.pos;
    (*s).vel = b.vel;
    (*s).theta = b.theta;
    (*s).omega = b.omega;
}

/// `reference` with the feed-forward terms that `k` switches off set to zero: `acc`
/// times `k.ff_acc`, `jerk` and `snap` times `k.ff_high` (both 0 or 1).
fn apply_planar_feedforward(reference: PlanarReference, k: StepConstants) -> PlanarReference {
    var r = reference;
    for (var a = 0u; a < 2u; a++) {
        r.acc[a] = reference.acc[a] * k.ff_acc;
        r.jerk[a] = reference.jerk[a] * k.ff_high;
        r.snap[a] = reference.snap[a] * k.ff_high;
    }
    return r;
}

/// Advances one planar drone by one step.
///
/// `status` holds the status code (`STATUS_*`); a drone that is not running is left
/// untouched. `reference` is what the controller tracks at the start of the step,
/// `target_after` the reference position at its end (for the metrics);
/// `run_controller` is true on control steps; `time_after` is the simulated time at the
/// end of this step (s). `k.ground_z` is the ground height along world **y**,
/// `k.max_position_sq` bounds `‖p‖²`, `k.max_rate` bounds `|ω|`. The Rust twin's
/// `controller` argument is the pipeline constant `CONTROLLER` here (with the gains
/// passed in; `CONTROLLER_RATE` runs the pitch-rate loop, `CONTROLLER_DIRECT` no
/// controller). The rotor lag acts on each
/// rotor's thrust: `T⁺ = T_c + (T − T_c) e^{−dt/τ}`. Random disturbances as in the
/// Rust twin: the gust (`gust_b.x` along x, `gust_b.y` along y) held over the step and
/// then advanced, and an impulse's force (`noise.impulse_force.xy`) and torque
/// (`noise.impulse_torque.x`), added to the model's constant disturbance for the step.
fn planar_step(
    state: ptr<function, PlanarState>,
    metrics: ptr<function, Metrics>,
    status: ptr<function, u32>,
    model: PlanarModel,
    gains: PlanarGains,
    reference: PlanarReference,
    target_after: vec2<f32>,
    noise: StepNoise,
    k: StepConstants,
    run_controller: bool,
    time_after: f32,
) {
    let running = *status == STATUS_RUNNING;
    let body = planar_state_body(*state);
    var next = *state;
    var m = *metrics;
    var command_finite = true;

    // 1–3. Reference (minus the feed-forward terms that are off), controller and
    // allocation (clamped thrust commands), on control steps.
    if run_controller && CONTROLLER != CONTROLLER_DIRECT {
        var out: PlanarControlOutput;
        if CONTROLLER == CONTROLLER_RATE {
            out = planar_rate_control(body, reference, gains, model, (*state).pos_int);
        } else {
            let r = apply_planar_feedforward(reference, k);
            out = planar_control(body, r, gains, model, (*state).pos_int, k.dt_ctrl);
        }
        next.thrust_cmd = out.thrusts;
        next.pos_int = out.pos_int;
        m.sat_time += select(0.0, k.dt_ctrl, out.saturated);
        command_finite = out.finite;
    }
    command_finite = command_finite & real_is_finite(next.thrust_cmd.x) & real_is_finite(next.thrust_cmd.y);

    // 4. Rotor lag toward the commanded thrusts, then 5. the wrench of the actual
    // thrusts. A command set by the host (direct control) is clamped here too; the
    // controller's already is.
    let cmd0 = real_clamp(next.thrust_cmd.x, model.thrust_min, model.thrust_max);
    let cmd1 = real_clamp(next.thrust_cmd.y, model.thrust_min, model.thrust_max);
    next.thrust = vec2<f32>(
        rotor_lag((*state).thrust.x, cmd0, model.lag_up, model.lag_down),
        rotor_lag((*state).thrust.y, cmd1, model.lag_up, model.lag_down),
    );
    let w = planar_model_wrench_from_thrusts(model, next.thrust);
    let wrench = PlanarWrench(w.x, w.y);
    // Random disturbances: the gust force held over the step (then advanced by its exact
    // discretization), and an impulse spread over this one step, added to the constant
    // disturbance for this step.
    var step_model = model;
    if k.gust {
        step_model.ext_force[0] = model.ext_force[0] + (*state).gust.x;
        step_model.ext_force[1] = model.ext_force[1] + (*state).gust.y;
        next.gust = vec2<f32>(
            k.gust_a * (*state).gust.x + k.gust_b.x * noise.gust.x,
            k.gust_a * (*state).gust.y + k.gust_b.y * noise.gust.y,
        );
    }
    if k.impulses {
        let f = noise.impulse_on * k.impulse_force;
        let t = noise.impulse_on * k.impulse_torque;
        step_model.ext_force[0] = step_model.ext_force[0] + noise.impulse_force.x * f;
        step_model.ext_force[1] = step_model.ext_force[1] + noise.impulse_force.y * f;
        step_model.ext_torque = model.ext_torque + noise.impulse_torque.x * t;
    }

    // 6. Integration (drag and the constant and random disturbances are inside the
    // derivative).
    let new_body = planar_integrate(body, wrench, step_model, k.dt, INTEGRATOR);
    planar_state_set_body(&next, new_body);

    // 7. Metrics and status.
    let ex = new_body.pos.x - target_after.x;
    let ey = new_body.pos.y - target_after.y;
    let err_sq = ex * ex + ey * ey;
    let err = sqrt(err_sq);
    m.active_time += k.dt;
    m.err_sq_int += err_sq * k.dt;
    m.err_max = real_max(m.err_max, err);
    m.effort += (next.thrust.x * next.thrust.x + next.thrust.y * next.thrust.y) * k.dt;
    m.settle_time = select(m.settle_time, time_after, err > k.settle_band);

    let px = new_body.pos.x;
    let py = new_body.pos.y;
    let vx = new_body.vel.x;
    let vy = new_body.vel.y;
    let pos_sq = px * px + py * py;
    let finite = command_finite
        & real_is_finite(pos_sq)
        & real_is_finite(vx * vx + vy * vy)
        & real_is_finite(new_body.theta * new_body.theta + new_body.omega * new_body.omega);
    let in_bounds = (pos_sq < k.max_position_sq) & (abs(new_body.omega) < k.max_rate);
    let diverged = !(finite & in_bounds);
    let crashed = (py < k.ground_z) & !diverged;
    let new_status = select(select(*status, STATUS_CRASHED, crashed), STATUS_DIVERGED, diverged);

    // A drone that fails this step keeps its last good state; a frozen one keeps all.
    if running & !diverged {
        *state = next;
        *metrics = m;
    }
    if running {
        *status = new_status;
    }
}
