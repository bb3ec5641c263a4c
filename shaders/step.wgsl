// requires: math.wgsl quat.wgsl rotor.wgsl model.wgsl dynamics.wgsl flatness.wgsl cascaded.wgsl lqr.wgsl trajectory.wgsl
//
// Twin of `src/step.rs`: one physics step of one drone, in the same order on both
// backends (docs/model.md, "Step pipeline"): reference → controller (every
// `ctrl_decimation` steps) → allocation → rotor lag → wrench (with random gust and
// impulses) → integration → metrics and status.
// The loop around it (sampling the trajectory, drawing the noise) is `advance_batch` in
// `main.wgsl`, the twin of the CPU backend's chunk loop.

/// `Status::Running`: flying normally.
const STATUS_RUNNING: u32 = 0u;
/// `Status::Diverged`: a state or command became non-finite, or exceeded the bounds.
const STATUS_DIVERGED: u32 = 1u;
/// `Status::Crashed`: went below the ground plane.
const STATUS_CRASHED: u32 = 2u;
/// `Status::Done`: finished its episode (set by the host).
const STATUS_DONE: u32 = 3u;

/// The integrator of this pipeline, one of the `INTEGRATOR_*` codes: a pipeline-
/// overridable constant, so that each integrator is its own compiled pipeline and no
/// drone branches on it. (Rust: the `integrator` field of `StepConstants`.)
override INTEGRATOR: u32 = INTEGRATOR_RK4;

/// `ControllerKind::Cascaded`: the cascaded controller of `cascaded.wgsl`.
const CONTROLLER_CASCADED: u32 = 0u;
/// `ControllerKind::Direct`: no controller; rotors hold the commands the host set.
const CONTROLLER_DIRECT: u32 = 1u;
/// `ControllerKind::Lqr`: the LQR controller about hover of `lqr.wgsl`.
const CONTROLLER_LQR: u32 = 2u;
/// `ControllerKind::Rate`: the body-rate loop of `rate_control` in `cascaded.wgsl`
/// (collective thrust and body rates packed in the reference).
const CONTROLLER_RATE: u32 = 3u;

/// The controller of this pipeline, one of the `CONTROLLER_*` codes (a pipeline-
/// overridable constant, like `INTEGRATOR`).
override CONTROLLER: u32 = CONTROLLER_CASCADED;

/// The state of one drone, in registers (Rust: `QuadState<f32>`).
struct QuadState {
    /// Position, world frame (m).
    pos: vec3<f32>,
    /// Velocity, world frame (m/s).
    vel: vec3<f32>,
    /// Attitude body → world, unit quaternion `(x, y, z, w)`.
    quat: vec4<f32>,
    /// Angular velocity, body frame (rad/s).
    omega: vec3<f32>,
    /// Actual rotor speeds (rad/s), after the first-order lag.
    rotor_speed: vec4<f32>,
    /// Commanded rotor speeds (rad/s), held between controller updates.
    rotor_cmd: vec4<f32>,
    /// Integral of the position error (m·s), for the controller's I term.
    pos_int: vec3<f32>,
    /// Gust force, world frame (N): the state of the random gust process (zero when
    /// gusts are off).
    gust: vec3<f32>,
}

/// The metrics of one drone, in registers (Rust: `Metrics<f32>`).
struct Metrics {
    /// Time flown while running (s).
    active_time: f32,
    /// `∫ ‖p − p_d‖² dt` (m²·s).
    err_sq_int: f32,
    /// Largest position error seen (m).
    err_max: f32,
    /// Control effort `∫ Σ_i T_i² dt` over the actual rotor thrusts (N²·s).
    effort: f32,
    /// Time during which a rotor command was clamped at a limit (s).
    sat_time: f32,
    /// End of the last step whose position error exceeded the settle band (s).
    settle_time: f32,
}

/// The batch-wide settings of a step, in the form the step reads them (Rust:
/// `StepConstants<f32>`; its `integrator` is the pipeline constant `INTEGRATOR` here).
struct StepConstants {
    /// Physics time step (s).
    dt: f32,
    /// Control period (s).
    dt_ctrl: f32,
    /// Settle band (m).
    settle_band: f32,
    /// Ground height (m); the most negative `f32` when disabled (the Rust twin uses −∞:
    /// both compare false for every finite height).
    ground_z: f32,
    /// Divergence bound on ‖p‖² (m²).
    max_position_sq: f32,
    /// Divergence bound on |ω| per axis (rad/s).
    max_rate: f32,
    /// 1 if the reference's acceleration is fed forward, else 0.
    ff_acc: f32,
    /// 1 if the reference's jerk, snap and yaw derivatives are fed forward, else 0.
    ff_high: f32,
    /// True if the gust process runs.
    gust: bool,
    /// Gust decay per step `a = e^{−dt/τ}`.
    gust_a: f32,
    /// Gust innovation scale per axis `σ √(1 − a²)` (N).
    gust_b: vec3<f32>,
    /// True if random impulses are drawn.
    impulses: bool,
    /// Probability of an impulse in one step, `rate · dt`.
    impulse_p: f32,
    /// Force of a unit-normal impulse component held over one step, `σ_J / dt` (N).
    impulse_force: f32,
    /// Torque of a unit-normal impulse component held over one step (N·m).
    impulse_torque: f32,
}

/// Normal streams of the gust innovations, x, y, z (Rust: `step::streams::GUST`). A
/// normal stream `k` is `normal_fast_keyed(key, step, k)` (hash streams `2k`, `2k + 1`);
/// the key is `drone_key(seed_lo, seed_hi, id_offset + drone)`.
const STREAM_GUST: u32 = 0u;
/// Normal streams of the force-impulse components, x, y, z (`streams::IMPULSE_FORCE`).
const STREAM_IMPULSE_FORCE: u32 = 3u;
/// Normal streams of the torque-impulse components, x, y, z (`streams::IMPULSE_TORQUE`).
const STREAM_IMPULSE_TORQUE: u32 = 6u;
/// Hash stream whose top 24 bits, as a uniform in [0, 1), decide whether an impulse hits
/// (`u < rate · dt`) (`streams::IMPULSE_TRIGGER`).
const STREAM_IMPULSE_TRIGGER: u32 = 64u;
/// Normal streams of the gust's stationary initial draw, x, y, z (`streams::GUST_INIT`;
/// drawn on the host at step 0 when the batch is built, never on the device).
const STREAM_GUST_INIT: u32 = 9u;

/// The standard-normal (and uniform) draws one step of one drone uses (Rust:
/// `StepNoise<f32>`), drawn by `draw_noise` in `slab.wgsl`.
struct StepNoise {
    /// Gust innovations per world axis (standard normal).
    gust: vec3<f32>,
    /// 1 if an impulse hits in this step, else 0.
    impulse_on: f32,
    /// Force-impulse components, world frame (standard normal).
    impulse_force: vec3<f32>,
    /// Torque-impulse components, body frame (standard normal).
    impulse_torque: vec3<f32>,
}

/// No noise (what a batch without random disturbances passes) (`StepNoise::zero`).
fn step_noise_zero() -> StepNoise {
    return StepNoise(vec3<f32>(0.0), 0.0, vec3<f32>(0.0), vec3<f32>(0.0));
}

/// The reference a trajectory sample gives: position through snap, and yaw with its
/// rate and acceleration where the trajectory prescribes yaw (`has_yaw`), else the
/// setpoint's yaw (`fallback`) held with zero rates. The Rust twin's optional
/// `yaw_cs = (cos(ψ/2), sin(ψ/2))` of the sample's yaw is always passed here
/// (`yaw_cos_half`, `yaw_sin_half`), and only read where `has_yaw`.
fn trajectory_reference(s: TrajSample, has_yaw: bool, fallback: Reference, yaw_cos_half: f32, yaw_sin_half: f32) -> Reference {
    var r: Reference;
    r.pos = array<f32, 3>(s.pos.x, s.pos.y, s.pos.z);
    r.vel = array<f32, 3>(s.vel.x, s.vel.y, s.vel.z);
    r.acc = array<f32, 3>(s.acc.x, s.acc.y, s.acc.z);
    r.yaw_cos_half = select(fallback.yaw_cos_half, yaw_cos_half, has_yaw);
    r.yaw_sin_half = select(fallback.yaw_sin_half, yaw_sin_half, has_yaw);
    r.jerk = array<f32, 3>(s.jerk.x, s.jerk.y, s.jerk.z);
    r.snap = array<f32, 3>(s.snap.x, s.snap.y, s.snap.z);
    r.yaw_rate = select(0.0, s.yaw_rate, has_yaw);
    r.yaw_acc = select(0.0, s.yaw_acc, has_yaw);
    return r;
}

/// `reference` with the feed-forward terms that `k` switches off set to zero.
fn apply_feedforward(reference: Reference, k: StepConstants) -> Reference {
    var r = reference;
    for (var a = 0u; a < 3u; a++) {
        r.acc[a] = reference.acc[a] * k.ff_acc;
        r.jerk[a] = reference.jerk[a] * k.ff_high;
        r.snap[a] = reference.snap[a] * k.ff_high;
    }
    r.yaw_rate = reference.yaw_rate * k.ff_high;
    r.yaw_acc = reference.yaw_acc * k.ff_high;
    return r;
}

/// The rigid-body part of a drone's state (`QuadState::body`).
fn quad_state_body(s: QuadState) -> RigidBody {
    return RigidBody(s.pos, s.vel, s.quat, s.omega);
}

/// Replaces the rigid-body part (`QuadState::set_body`).
fn quad_state_set_body(s: ptr<function, QuadState>, b: RigidBody) {
    (*s).pos = b.pos;
    (*s).vel = b.vel;
    (*s).quat = b.quat;
    (*s).omega = b.omega;
}

/// Advances one drone by one step.
///
/// `status` holds the status code (`STATUS_*`). A drone that is not running is left
/// untouched. `reference` is what the controller tracks at the start of the step,
/// `target_after` the reference position at its end (for the metrics);
/// `run_controller` is true on control steps; `time_after` is the simulated time at the
/// end of this step (s). The Rust twin's `controller` argument (the kind
/// with the gains it reads) is the pipeline constant `CONTROLLER` here, with the gains of
/// both kinds passed in: `gains` (cascaded and rate) and `lqr` (LQR); each pipeline reads only its
/// own controller's, and `CONTROLLER_DIRECT` runs none.
fn step_drone(
    state: ptr<function, QuadState>,
    metrics: ptr<function, Metrics>,
    status: ptr<function, u32>,
    model: DroneModel,
    gains: Gains,
    lqr: LqrGain,
    reference: Reference,
    target_after: vec3<f32>,
    noise: StepNoise,
    k: StepConstants,
    run_controller: bool,
    time_after: f32,
) {
    let running = *status == STATUS_RUNNING;
    let body = quad_state_body(*state);
    var next = *state;
    var m = *metrics;
    var command_finite = true;

    // 1–3. Reference (setpoint or trajectory sample, minus the feed-forward terms that
    // are off), controller and allocation, on control steps.
    if run_controller && CONTROLLER != CONTROLLER_DIRECT {
        var out: ControlOutput;
        let r = apply_feedforward(reference, k);
        if CONTROLLER == CONTROLLER_LQR {
            out = lqr_control(body, r, lqr, model, k.ff_acc);
        } else if CONTROLLER == CONTROLLER_RATE {
            out = rate_control(body, reference, gains, model, (*state).pos_int);
        } else {
            out = cascaded_control(body, r, gains, model, (*state).pos_int, k.dt_ctrl, k.ff_acc);
        }
        next.rotor_cmd = vec4<f32>(
            speed_from_thrust(model.inv_k_f, out.thrusts.x),
            speed_from_thrust(model.inv_k_f, out.thrusts.y),
            speed_from_thrust(model.inv_k_f, out.thrusts.z),
            speed_from_thrust(model.inv_k_f, out.thrusts.w),
        );
        next.pos_int = out.pos_int;
        m.sat_time += select(0.0, k.dt_ctrl, out.saturated);
        command_finite = out.finite;
    }

    // 4. Rotor lag toward the commanded speeds, then 5. the wrench of the actual thrusts.
    let speed = (*state).rotor_speed;
    next.rotor_speed = vec4<f32>(
        rotor_lag(speed.x, next.rotor_cmd.x, model.lag_up, model.lag_down),
        rotor_lag(speed.y, next.rotor_cmd.y, model.lag_up, model.lag_down),
        rotor_lag(speed.z, next.rotor_cmd.z, model.lag_up, model.lag_down),
        rotor_lag(speed.w, next.rotor_cmd.w, model.lag_up, model.lag_down),
    );
    let thrusts = vec4<f32>(
        thrust_from_speed(model.k_f, next.rotor_speed.x),
        thrust_from_speed(model.k_f, next.rotor_speed.y),
        thrust_from_speed(model.k_f, next.rotor_speed.z),
        thrust_from_speed(model.k_f, next.rotor_speed.w),
    );
    let w = wrench_from_thrusts(model, thrusts);
    var wrench = Wrench(w.x, w.yzw, vec3<f32>(0.0));
    // Random disturbances: the gust force held over the step (then advanced by its exact
    // discretization), and an impulse spread over this one step.
    if k.gust {
        wrench.force = (*state).gust;
        next.gust = k.gust_a * (*state).gust + k.gust_b * noise.gust;
    }
    if k.impulses {
        let f = noise.impulse_on * k.impulse_force;
        let t = noise.impulse_on * k.impulse_torque;
        wrench.force = wrench.force + noise.impulse_force * f;
        wrench.torque = wrench.torque + noise.impulse_torque * t;
    }

    // 6. Integration (drag and the constant disturbance are inside the derivative).
    let new_body = integrate(body, wrench, model, k.dt, INTEGRATOR);
    quad_state_set_body(&next, new_body);

    // 7. Metrics and status.
    let err = vec3_norm(new_body.pos - target_after);
    m.active_time += k.dt;
    m.err_sq_int += err * err * k.dt;
    m.err_max = real_max(m.err_max, err);
    let t_sq = thrusts.x * thrusts.x + thrusts.y * thrusts.y + thrusts.z * thrusts.z + thrusts.w * thrusts.w;
    m.effort += t_sq * k.dt;
    m.settle_time = select(m.settle_time, time_after, err > k.settle_band);

    let om = new_body.omega;
    let q = new_body.quat;
    let pos_sq = vec3_norm_sq(new_body.pos);
    // The bounds hold only for finite positions and body rates; these cover the rest.
    let finite = command_finite & real_is_finite(vec3_norm_sq(new_body.vel)) & real_is_finite(quat_norm_sq(q));
    let in_bounds = (pos_sq < k.max_position_sq) & (abs(om.x) < k.max_rate) & (abs(om.y) < k.max_rate) & (abs(om.z) < k.max_rate);
    let diverged = !(finite & in_bounds);
    let crashed = (new_body.pos.z < k.ground_z) & !diverged;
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
