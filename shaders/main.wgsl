// requires: math.wgsl quat.wgsl rotor.wgsl model.wgsl dynamics.wgsl cascaded.wgsl lqr.wgsl step.wgsl
//
// The compute entry point: one invocation per drone; the drone's state is loaded into
// registers, advanced `params.steps` steps in a loop, and written back once. Bindings:
// see `shaders/README.md`. Host side: `src/gpu/`.

/// Invocations per workgroup (Rust: `gpu::WORKGROUP_SIZE`).
const WORKGROUP_SIZE: u32 = 64u;

/// Number of `f32` components of `QuadState` in the state buffer (Rust:
/// `gpu::STATE_COMPONENTS`). The state buffer is structure-of-arrays: component `c` of
/// drone `i` is `state_buf[c * params.drones + i]`, components in this order:
const STATE_COMPONENTS: u32 = 24u;
/// First component of `pos` (3 components).
const STATE_POS: u32 = 0u;
/// First component of `vel` (3).
const STATE_VEL: u32 = 3u;
/// First component of `quat` (4, `x y z w`).
const STATE_QUAT: u32 = 6u;
/// First component of `omega` (3).
const STATE_OMEGA: u32 = 10u;
/// First component of `rotor_speed` (4).
const STATE_ROTOR_SPEED: u32 = 13u;
/// First component of `rotor_cmd` (4).
const STATE_ROTOR_CMD: u32 = 17u;
/// First component of `pos_int` (3).
const STATE_POS_INT: u32 = 21u;

/// Number of `f32` components of `Metrics` in the metrics buffer (Rust:
/// `gpu::METRIC_COMPONENTS`); component `c` of drone `i` is `metrics_buf[c * params.drones + i]`.
const METRIC_COMPONENTS: u32 = 6u;
/// Component index of `active_time`.
const METRIC_ACTIVE_TIME: u32 = 0u;
/// Component index of `err_sq_int`.
const METRIC_ERR_SQ_INT: u32 = 1u;
/// Component index of `err_max`.
const METRIC_ERR_MAX: u32 = 2u;
/// Component index of `effort`.
const METRIC_EFFORT: u32 = 3u;
/// Component index of `sat_time`.
const METRIC_SAT_TIME: u32 = 4u;
/// Component index of `settle_time`.
const METRIC_SETTLE_TIME: u32 = 5u;

/// What one dispatch needs besides the buffers (Rust: `gpu::StepUniforms`, 64 bytes).
/// One per sub-batch ("slab"): `drones` and the `*_len` are the slab's.
struct StepUniforms {
    /// Drones in this slab.
    drones: u32,
    /// Length of `model_buf` (1 = shared, else `drones`): drone `i` reads `model_buf[i % model_len]`.
    model_len: u32,
    /// Length of `gains_buf` (1 or `drones`).
    gains_len: u32,
    /// Length of `ref_buf` (1 or `drones`).
    ref_len: u32,
    /// Physics steps this dispatch advances.
    steps: u32,
    /// `first_step % ctrl_decimation`: the controller runs on steps `s` with
    /// `(ctrl_phase + s) % ctrl_decimation == 0`.
    ctrl_phase: u32,
    /// The controller runs every `ctrl_decimation` steps.
    ctrl_decimation: u32,
    /// Low 32 bits of `first_step + 1`, where `first_step` is the global step counter
    /// before this dispatch: step `s` of the dispatch ends at time `(first_step + 1 + s) · dt`.
    time_step_lo: u32,
    /// High 32 bits of `first_step + 1`.
    time_step_hi: u32,
    /// Length of `lqr_buf` (1 or `drones`; 1, a zeroed dummy, unless the controller is LQR).
    lqr_len: u32,
    /// Physics time step (s).
    dt: f32,
    /// Control period (s).
    dt_ctrl: f32,
    /// Settle band (m).
    settle_band: f32,
    /// Ground height (m); the most negative `f32` when disabled.
    ground_z: f32,
    /// Divergence bound on ‖p‖² (m²).
    max_position_sq: f32,
    /// Divergence bound on |ω| per axis (rad/s).
    max_rate: f32,
}

/// This dispatch's counts and batch-wide settings (Rust: `StepUniforms`).
@group(0) @binding(0) var<uniform> params: StepUniforms;
/// Per-drone constants, 1 shared or one per drone of the sub-batch (Rust: `Batch::models`).
@group(0) @binding(1) var<storage, read> model_buf: array<DroneModel>;
/// Controller gains, 1 or one per drone (Rust: `Batch::gains`).
@group(0) @binding(2) var<storage, read> gains_buf: array<Gains>;
/// Setpoints, 1 or one per drone (Rust: `Batch::references`).
@group(0) @binding(3) var<storage, read> ref_buf: array<Reference>;
/// State, structure of arrays: component `c` of drone `i` at `[c * n + i]` (Rust: `QuadState`).
@group(0) @binding(4) var<storage, read_write> state_buf: array<f32>;
/// Metrics, structure of arrays like the state (Rust: `Metrics`).
@group(0) @binding(5) var<storage, read_write> metrics_buf: array<f32>;
/// Status codes `STATUS_*`, one per drone (Rust: `Batch` status).
@group(0) @binding(6) var<storage, read_write> status_buf: array<u32>;
/// LQR gains, 1 or one per drone (Rust: `Batch::lqr_gains`); a 1-element dummy unless
/// the controller is LQR.
@group(0) @binding(7) var<storage, read> lqr_buf: array<LqrGain>;

/// Component `c` of drone `i`'s state, `n` drones in the slab.
fn load_state_component(c: u32, i: u32, n: u32) -> f32 {
    return state_buf[c * n + i];
}

/// Loads drone `i` of `n` from the SoA state buffer.
fn load_state(i: u32, n: u32) -> QuadState {
    var s: QuadState;
    s.pos = vec3<f32>(load_state_component(STATE_POS, i, n), load_state_component(STATE_POS + 1u, i, n), load_state_component(STATE_POS + 2u, i, n));
    s.vel = vec3<f32>(load_state_component(STATE_VEL, i, n), load_state_component(STATE_VEL + 1u, i, n), load_state_component(STATE_VEL + 2u, i, n));
    s.quat = vec4<f32>(
        load_state_component(STATE_QUAT, i, n),
        load_state_component(STATE_QUAT + 1u, i, n),
        load_state_component(STATE_QUAT + 2u, i, n),
        load_state_component(STATE_QUAT + 3u, i, n),
    );
    s.omega = vec3<f32>(load_state_component(STATE_OMEGA, i, n), load_state_component(STATE_OMEGA + 1u, i, n), load_state_component(STATE_OMEGA + 2u, i, n));
    s.rotor_speed = vec4<f32>(
        load_state_component(STATE_ROTOR_SPEED, i, n),
        load_state_component(STATE_ROTOR_SPEED + 1u, i, n),
        load_state_component(STATE_ROTOR_SPEED + 2u, i, n),
        load_state_component(STATE_ROTOR_SPEED + 3u, i, n),
    );
    s.rotor_cmd = vec4<f32>(
        load_state_component(STATE_ROTOR_CMD, i, n),
        load_state_component(STATE_ROTOR_CMD + 1u, i, n),
        load_state_component(STATE_ROTOR_CMD + 2u, i, n),
        load_state_component(STATE_ROTOR_CMD + 3u, i, n),
    );
    s.pos_int = vec3<f32>(load_state_component(STATE_POS_INT, i, n), load_state_component(STATE_POS_INT + 1u, i, n), load_state_component(STATE_POS_INT + 2u, i, n));
    return s;
}

/// Stores drone `i` of `n` into the SoA state buffer.
fn store_state(i: u32, n: u32, s: QuadState) {
    for (var k = 0u; k < 3u; k++) {
        state_buf[(STATE_POS + k) * n + i] = s.pos[k];
        state_buf[(STATE_VEL + k) * n + i] = s.vel[k];
        state_buf[(STATE_OMEGA + k) * n + i] = s.omega[k];
        state_buf[(STATE_POS_INT + k) * n + i] = s.pos_int[k];
    }
    for (var k = 0u; k < 4u; k++) {
        state_buf[(STATE_QUAT + k) * n + i] = s.quat[k];
        state_buf[(STATE_ROTOR_SPEED + k) * n + i] = s.rotor_speed[k];
        state_buf[(STATE_ROTOR_CMD + k) * n + i] = s.rotor_cmd[k];
    }
}

/// Loads drone `i` of `n` from the SoA metrics buffer.
fn load_metrics(i: u32, n: u32) -> Metrics {
    return Metrics(
        metrics_buf[METRIC_ACTIVE_TIME * n + i],
        metrics_buf[METRIC_ERR_SQ_INT * n + i],
        metrics_buf[METRIC_ERR_MAX * n + i],
        metrics_buf[METRIC_EFFORT * n + i],
        metrics_buf[METRIC_SAT_TIME * n + i],
        metrics_buf[METRIC_SETTLE_TIME * n + i],
    );
}

/// Stores drone `i` of `n` into the SoA metrics buffer.
fn store_metrics(i: u32, n: u32, m: Metrics) {
    metrics_buf[METRIC_ACTIVE_TIME * n + i] = m.active_time;
    metrics_buf[METRIC_ERR_SQ_INT * n + i] = m.err_sq_int;
    metrics_buf[METRIC_ERR_MAX * n + i] = m.err_max;
    metrics_buf[METRIC_EFFORT * n + i] = m.effort;
    metrics_buf[METRIC_SAT_TIME * n + i] = m.sat_time;
    metrics_buf[METRIC_SETTLE_TIME * n + i] = m.settle_time;
}

/// Advances every running drone of the slab by `params.steps` steps. The dispatch may be
/// two-dimensional (more than 65 535 workgroups): the drone index is
/// `(workgroup_id.y · num_workgroups.x + workgroup_id.x) · WORKGROUP_SIZE + local index`.
@compute @workgroup_size(WORKGROUP_SIZE)
fn advance_batch(
    @builtin(workgroup_id) wid: vec3<u32>,
    @builtin(num_workgroups) nwg: vec3<u32>,
    @builtin(local_invocation_index) lid: u32,
) {
    let i = (wid.y * nwg.x + wid.x) * WORKGROUP_SIZE + lid;
    let n = params.drones;
    if i >= n {
        return;
    }
    var status = status_buf[i];
    if status != STATUS_RUNNING {
        return; // frozen: nothing to advance, nothing to write
    }
    var state = load_state(i, n);
    var metrics = load_metrics(i, n);
    let model = model_buf[i % params.model_len];
    let gains = gains_buf[i % params.gains_len];
    var lqr: LqrGain; // zero; only the LQR pipeline reads it
    if CONTROLLER == CONTROLLER_LQR {
        lqr = lqr_buf[i % params.lqr_len];
    }
    let reference = ref_buf[i % params.ref_len];
    let k = StepConstants(params.dt, params.dt_ctrl, params.settle_band, params.ground_z, params.max_position_sq, params.max_rate);
    let steps = params.steps;
    let phase = params.ctrl_phase;
    let decimation = params.ctrl_decimation;
    let time_step_lo = params.time_step_lo;
    // Time at the end of step `first + s` is `(first + s + 1) · dt`, formed like the CPU's
    // `((step + 1) as f64 · dt) as f32`: identical bits while the step count is below 2^24.
    let time_hi = f32(params.time_step_hi) * 4294967296.0;
    for (var s = 0u; s < steps; s++) {
        if status != STATUS_RUNNING {
            break; // frozen for good: the remaining steps would change nothing
        }
        let run_controller = (phase + s) % decimation == 0u;
        let time_after = (time_hi + f32(time_step_lo + s)) * k.dt;
        step_drone(&state, &metrics, &status, model, gains, lqr, reference, k, run_controller, time_after);
    }
    store_state(i, n, state);
    store_metrics(i, n, metrics);
    status_buf[i] = status;
}
