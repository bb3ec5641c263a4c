// requires: math.wgsl rng.wgsl quat.wgsl rotor.wgsl model.wgsl dynamics.wgsl flatness.wgsl cascaded.wgsl lqr.wgsl trajectory.wgsl step.wgsl slab.wgsl
//
// The compute entry point: one invocation per drone; the drone's state is loaded into
// registers, advanced `params.steps` steps in a loop, and written back once. Bindings:
// see `shaders/README.md` (the uniforms, state, metrics, status and trajectory bindings
// are `slab.wgsl`'s, shared with the planar program). Host side: `src/gpu/`. The loop is
// the twin of the CPU backend's chunk loop (`run_chunk_generic` in `src/cpu/mod.rs`): the
// trajectory sampled on control steps (and held in between) and at the end of every step
// for the metrics, and the step's noise drawn (`draw_noise` of `slab.wgsl`, every axis).

/// Number of `f32` components of `QuadState` in the state buffer (Rust:
/// `gpu::STATE_COMPONENTS`). The state buffer is structure-of-arrays: component `c` of
/// drone `i` is `state_buf[c * params.drones + i]`, components in this order:
const STATE_COMPONENTS: u32 = 27u;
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
/// First component of `gust` (3).
const STATE_GUST: u32 = 24u;

/// Per-drone constants, 1 shared or one per drone of the sub-batch (Rust: `Batch::models`).
@group(0) @binding(1) var<storage, read> model_buf: array<DroneModel>;
/// Controller gains, 1 or one per drone (Rust: `Batch::gains`).
@group(0) @binding(2) var<storage, read> gains_buf: array<Gains>;
/// Setpoints, 1 or one per drone (Rust: `Batch::references`).
@group(0) @binding(3) var<storage, read> ref_buf: array<Reference>;
/// LQR gains, 1 or one per drone (Rust: `Batch::lqr_gains`); a 1-element dummy unless
/// the controller is LQR.
@group(0) @binding(7) var<storage, read> lqr_buf: array<LqrGain>;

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
    s.gust = vec3<f32>(load_state_component(STATE_GUST, i, n), load_state_component(STATE_GUST + 1u, i, n), load_state_component(STATE_GUST + 2u, i, n));
    return s;
}

/// Stores drone `i` of `n` into the SoA state buffer.
fn store_state(i: u32, n: u32, s: QuadState) {
    for (var k = 0u; k < 3u; k++) {
        state_buf[(STATE_POS + k) * n + i] = s.pos[k];
        state_buf[(STATE_VEL + k) * n + i] = s.vel[k];
        state_buf[(STATE_OMEGA + k) * n + i] = s.omega[k];
        state_buf[(STATE_POS_INT + k) * n + i] = s.pos_int[k];
        state_buf[(STATE_GUST + k) * n + i] = s.gust[k];
    }
    for (var k = 0u; k < 4u; k++) {
        state_buf[(STATE_QUAT + k) * n + i] = s.quat[k];
        state_buf[(STATE_ROTOR_SPEED + k) * n + i] = s.rotor_speed[k];
        state_buf[(STATE_ROTOR_CMD + k) * n + i] = s.rotor_cmd[k];
    }
}

/// Advances every running drone of the slab by `params.steps` steps.
@compute @workgroup_size(WORKGROUP_SIZE)
fn advance_batch(inv: SlabInvocation) {
    let i = slab_drone_index(inv);
    if !slab_drone_running(i) {
        return;
    }
    let n = params.drones;
    var state = load_state(i, n);
    var metrics = load_metrics(i, n);
    var status = STATUS_RUNNING;
    let model = model_buf[i % params.model_len];
    let d = slab_drone(i);
    var clock = slab_clock();
    var cursor = traj_cursor_start(i, slab_step(clock, 0u, d.k.dt).time);
    let gains = gains_buf[i % params.gains_len];
    var lqr: LqrGain; // zero; only the LQR pipeline reads it
    if CONTROLLER == CONTROLLER_LQR {
        lqr = lqr_buf[i % params.lqr_len];
    }
    let setpoint = ref_buf[i % params.ref_len];
    // The reference the controller tracks: the setpoint, or the trajectory sampled on
    // control steps (only control steps read it, so nothing needs holding across calls).
    var reference = setpoint;
    for (var s = 0u; s < clock.steps && status == STATUS_RUNNING; s++) {
        // (A frozen drone stops: the remaining steps would change nothing.)
        let st = slab_step(clock, s, d.k.dt);
        slab_clock_advance(&clock);
        var target_after = vec3_from_array(setpoint.pos);
        if TRAJECTORY {
            if st.control {
                let sample = traj_cursor_sample(&cursor, st.time);
                let half_yaw = 0.5 * sample.yaw;
                reference = trajectory_reference(sample, cursor.header.has_yaw != 0u, setpoint, cos(half_yaw), sin(half_yaw));
            }
            target_after = traj_cursor_position(&cursor, st.time_after);
        }
        let noise = draw_noise(d.key, st.step_key, d.k, NOISE_AXES_QUAD);
        step_drone(&state, &metrics, &status, model, gains, lqr, reference, target_after, noise, d.k, st.control, st.time_after);
    }
    store_state(i, n, state);
    store_metrics_and_status(i, n, metrics, status);
}
