// requires: math.wgsl rng.wgsl trajectory.wgsl step.wgsl slab.wgsl planar_model.wgsl planar_control.wgsl planar_step.wgsl
//
// The planar program's compute entry point: one invocation per drone; the drone's state
// is loaded into registers, advanced `params.steps` steps in a loop, and written back
// once. Bindings: see `shaders/README.md` (the quadrotor's without `lqr_buf`; the
// uniforms, state, metrics, status and trajectory bindings are `slab.wgsl`'s, shared with
// the quadrotor program). Host side: `src/gpu/` (generic over the vehicle) and
// `src/planar/gpu.rs`. The loop is the twin of the planar CPU backend's chunk loop
// (`run_chunk_generic` in `src/planar/cpu.rs`): the trajectory sampled on control steps
// (and held in between) and at the end of every step for the metrics, its x and y axes
// taken as the planar reference (`planar_trajectory_reference`, `src/planar/sim.rs`), and
// the step's noise drawn (`draw_noise` of `slab.wgsl` with `NOISE_AXES_PLANAR`).

/// Number of `f32` components of `PlanarState` in the state buffer (Rust:
/// `gpu::layout::PLANAR_STATE_COMPONENTS`). The state buffer is structure-of-arrays:
/// component `c` of drone `i` is `state_buf[c * params.drones + i]`, components in this
/// order:
const PLANAR_STATE_COMPONENTS: u32 = 14u;
/// First component of `pos` (2 components).
const PLANAR_STATE_POS: u32 = 0u;
/// First component of `vel` (2).
const PLANAR_STATE_VEL: u32 = 2u;
/// The component `theta` (1).
const PLANAR_STATE_THETA: u32 = 4u;
/// The component `omega` (1).
const PLANAR_STATE_OMEGA: u32 = 5u;
/// First component of `thrust` (2).
const PLANAR_STATE_THRUST: u32 = 6u;
/// First component of `thrust_cmd` (2).
const PLANAR_STATE_THRUST_CMD: u32 = 8u;
/// First component of `pos_int` (2).
const PLANAR_STATE_POS_INT: u32 = 10u;
/// First component of `gust` (2).
const PLANAR_STATE_GUST: u32 = 12u;

/// Per-drone constants, 1 shared or one per drone of the sub-batch (Rust: `PlanarBatch::models`).
@group(0) @binding(1) var<storage, read> model_buf: array<PlanarModel>;
/// Controller gains, 1 or one per drone (Rust: `PlanarBatch::gains`).
@group(0) @binding(2) var<storage, read> gains_buf: array<PlanarGains>;
/// Setpoints, 1 or one per drone (Rust: `PlanarBatch::refs`).
@group(0) @binding(3) var<storage, read> ref_buf: array<PlanarReference>;

/// The planar reference of a trajectory sample: its x and y axes as `(px, py)`, position
/// through snap (z and yaw are dropped) (Rust: `planar_trajectory_reference`).
fn planar_trajectory_reference(s: TrajSample) -> PlanarReference {
    return PlanarReference(
        array<f32, 2>(s.pos.x, s.pos.y),
        array<f32, 2>(s.vel.x, s.vel.y),
        array<f32, 2>(s.acc.x, s.acc.y),
        array<f32, 2>(s.jerk.x, s.jerk.y),
        array<f32, 2>(s.snap.x, s.snap.y),
    );
}

/// Two consecutive components `c`, `c + 1` of drone `i`'s state.
fn load_state_pair(c: u32, i: u32, n: u32) -> vec2<f32> {
    return vec2<f32>(load_state_component(c, i, n), load_state_component(c + 1u, i, n));
}

/// Loads drone `i` of `n` from the SoA state buffer.
fn load_planar_state(i: u32, n: u32) -> PlanarState {
    return PlanarState(
        load_state_pair(PLANAR_STATE_POS, i, n),
        load_state_pair(PLANAR_STATE_VEL, i, n),
        load_state_component(PLANAR_STATE_THETA, i, n),
        load_state_component(PLANAR_STATE_OMEGA, i, n),
        load_state_pair(PLANAR_STATE_THRUST, i, n),
        load_state_pair(PLANAR_STATE_THRUST_CMD, i, n),
        load_state_pair(PLANAR_STATE_POS_INT, i, n),
        load_state_pair(PLANAR_STATE_GUST, i, n),
    );
}

/// Stores drone `i` of `n` into the SoA state buffer.
fn store_planar_state(i: u32, n: u32, s: PlanarState) {
    for (var k = 0u; k < 2u; k++) {
        state_buf[(PLANAR_STATE_POS + k) * n + i] = s.pos[k];
        state_buf[(PLANAR_STATE_VEL + k) * n + i] = s.vel[k];
        state_buf[(PLANAR_STATE_THRUST + k) * n + i] = s.thrust[k];
        state_buf[(PLANAR_STATE_THRUST_CMD + k) * n + i] = s.thrust_cmd[k];
        state_buf[(PLANAR_STATE_POS_INT + k) * n + i] = s.pos_int[k];
        state_buf[(PLANAR_STATE_GUST + k) * n + i] = s.gust[k];
    }
    state_buf[PLANAR_STATE_THETA * n + i] = s.theta;
    state_buf[PLANAR_STATE_OMEGA * n + i] = s.omega;
}

/// Advances every running planar drone of the slab by `params.steps` steps.
@compute @workgroup_size(WORKGROUP_SIZE)
fn advance_planar_batch(inv: SlabInvocation) {
    let i = slab_drone_index(inv);
    if !slab_drone_running(i) {
        return;
    }
    let n = params.drones;
    var state = load_planar_state(i, n);
    var metrics = load_metrics(i, n);
    var status = STATUS_RUNNING;
    let model = model_buf[i % params.model_len];
    let d = slab_drone(i);
    var clock = slab_clock();
    var cursor = traj_cursor_start(i, slab_step(clock, 0u, d.k.dt).time);
    var gains: PlanarGains; // zero; the direct pipeline runs no controller
    if CONTROLLER != CONTROLLER_DIRECT {
        gains = gains_buf[i % params.gains_len];
    }
    let setpoint = ref_buf[i % params.ref_len];
    // The reference the controller tracks: the setpoint, or the trajectory's x and y
    // sampled on control steps (only control steps read it).
    var reference = setpoint;
    for (var s = 0u; s < clock.steps && status == STATUS_RUNNING; s++) {
        // (A frozen drone stops: the remaining steps would change nothing.)
        let st = slab_step(clock, s, d.k.dt);
        slab_clock_advance(&clock);
        let run_controller = CONTROLLER != CONTROLLER_DIRECT && st.control;
        var target_after = vec2<f32>(setpoint.pos[0], setpoint.pos[1]);
        if TRAJECTORY {
            if run_controller {
                reference = planar_trajectory_reference(traj_cursor_sample(&cursor, st.time));
            }
            target_after = traj_cursor_position(&cursor, st.time_after).xy;
        }
        let noise = draw_noise(d.key, st.step_key, d.k, NOISE_AXES_PLANAR);
        planar_step(&state, &metrics, &status, model, gains, reference, target_after, noise, d.k, run_controller, st.time_after);
    }
    store_planar_state(i, n, state);
    store_metrics_and_status(i, n, metrics, status);
}
