// requires: math.wgsl rng.wgsl trajectory.wgsl step.wgsl planar_model.wgsl planar_control.wgsl planar_step.wgsl
//
// The planar program's compute entry point: one invocation per drone; the drone's state
// is loaded into registers, advanced `params.steps` steps in a loop, and written back
// once. Bindings: see `shaders/README.md` (the quadrotor's without `lqr_buf`). Host side:
// `src/gpu/` (generic over the vehicle) and `src/planar/gpu.rs`. The loop is the twin of
// the planar CPU backend's chunk loop (`run_chunk_generic` in `src/planar/cpu.rs`): the
// trajectory sampled on control steps (and held in between) and at the end of every step
// for the metrics, its x and y axes taken as the planar reference
// (`planar_trajectory_reference`, `src/planar/sim.rs`), and the step's noise drawn
// (`draw_planar_noise`).

/// Invocations per workgroup (Rust: `gpu::WORKGROUP_SIZE`).
const WORKGROUP_SIZE: u32 = 64u;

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

/// Number of `f32` components of `Metrics` in the metrics buffer (Rust:
/// `gpu::METRIC_COMPONENTS`); component `c` of drone `i` is `metrics_buf[c * n + i]`.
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

/// What one dispatch needs besides the buffers (Rust: `gpu::StepUniforms`, 128 bytes, the
/// same struct as the quadrotor program's; `main.wgsl` is not part of this program, so it
/// is declared here too, and `gpu::planar` checks both declarations against Rust). One per
/// sub-batch ("slab"): `drones`, the `*_len` and `id_base` are the slab's.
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
    /// Unused by the planar program (it has no LQR gains; the host writes 1).
    lqr_len: u32,
    /// Trajectory headers at the start of `traj_buf`: 0 = no trajectory (the drones fly
    /// their setpoints), 1 = shared, else `drones`; drone `i` reads header `i % traj_len`.
    traj_len: u32,
    /// Word offset in `traj_buf` of the slab's first segment (`traj_len · TRAJ_HEADER_WORDS`).
    traj_seg_base: u32,
    /// Low 32 bits of the disturbance seed (`RandomDisturbance::seed`).
    seed_lo: u32,
    /// High 32 bits of the disturbance seed.
    seed_hi: u32,
    /// Random-stream id of the slab's drone 0: the batch's drone-id offset plus the
    /// slab's first global drone index (wrapping), so that drone `i` draws as
    /// `id_offset + slab start + i`, whatever the split.
    id_base: u32,
    /// 1 if the gust process runs, else 0.
    gust_on: u32,
    /// 1 if random impulses are drawn, else 0.
    impulses_on: u32,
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
    /// 1 if the reference's acceleration is fed forward (and the drag compensation), else 0.
    ff_acc: f32,
    /// 1 if the reference's jerk, snap and yaw derivatives are fed forward, else 0.
    ff_high: f32,
    /// Gust decay per step `e^{−dt/τ}`.
    gust_a: f32,
    /// Gust innovation scale, world x (N).
    gust_b_x: f32,
    /// Gust innovation scale, world y (N).
    gust_b_y: f32,
    /// Gust innovation scale, world z (N).
    gust_b_z: f32,
    /// Probability of an impulse in one step.
    impulse_p: f32,
    /// Force per unit-normal impulse component, held over one step (N).
    impulse_force: f32,
    /// Torque per unit-normal impulse component, held over one step (N·m).
    impulse_torque: f32,
}

/// This dispatch's counts and batch-wide settings (Rust: `StepUniforms`).
@group(0) @binding(0) var<uniform> params: StepUniforms;
/// Per-drone constants, 1 shared or one per drone of the sub-batch (Rust: `PlanarBatch::models`).
@group(0) @binding(1) var<storage, read> model_buf: array<PlanarModel>;
/// Controller gains, 1 or one per drone (Rust: `PlanarBatch::gains`).
@group(0) @binding(2) var<storage, read> gains_buf: array<PlanarGains>;
/// Setpoints, 1 or one per drone (Rust: `PlanarBatch::refs`).
@group(0) @binding(3) var<storage, read> ref_buf: array<PlanarReference>;
/// State, structure of arrays: component `c` of drone `i` at `[c * n + i]` (Rust: `PlanarState`).
@group(0) @binding(4) var<storage, read_write> state_buf: array<f32>;
/// Metrics, structure of arrays like the state (Rust: `Metrics`).
@group(0) @binding(5) var<storage, read_write> metrics_buf: array<f32>;
/// Status codes `STATUS_*`, one per drone.
@group(0) @binding(6) var<storage, read_write> status_buf: array<u32>;
/// The sub-batch's trajectory tables in one buffer of `u32` words, laid out as the
/// quadrotor program's `traj_buf` (`params.traj_len` headers, then from word
/// `params.traj_seg_base` the segments); a 1-word dummy without a trajectory.
@group(0) @binding(7) var<storage, read> traj_buf: array<u32>;

/// Header `h` of the slab's trajectory table (as in `main.wgsl`; these accessors read the
/// bound `traj_buf`, which a WGSL function cannot take as an argument).
fn traj_header(h: u32) -> TrajHeader {
    let b = h * TRAJ_HEADER_WORDS;
    return TrajHeader(traj_buf[b], traj_buf[b + 1u], traj_buf[b + 2u], traj_buf[b + 3u]);
}

/// Word `w` of segment `seg` of the slab's segment table, as the `f32` it holds.
fn traj_segment_word(seg: u32, w: u32) -> f32 {
    return bitcast<f32>(traj_buf[params.traj_seg_base + seg * TRAJ_SEGMENT_WORDS + w]);
}

/// Segment `seg` of the slab's segment table.
fn traj_segment(seg: u32) -> TrajSegment {
    var s: TrajSegment;
    s.t_start = traj_segment_word(seg, 0u);
    s.t_end = traj_segment_word(seg, 1u);
    s.inv_duration = traj_segment_word(seg, 2u);
    s.pad = 0.0;
    for (var a = 0u; a < 4u; a++) {
        for (var k = 0u; k < TRAJ_COEFFS; k++) {
            s.coeffs[a][k] = traj_segment_word(seg, 4u + a * TRAJ_COEFFS + k);
        }
    }
    return s;
}

/// `trajectory::find_segment` over the segments of `header`: the index (within the
/// trajectory) of the segment that time `t` falls in, the last one after the end, by
/// linear scan — started at `start` instead of 0. Times only grow along a drone's steps,
/// and every segment before the one found for an earlier time ends at or before it, so
/// scanning on from the previous answer gives exactly the Rust function's result.
fn find_segment(header: TrajHeader, start: u32, t: f32) -> u32 {
    var i = start;
    while i + 1u < header.count && t >= traj_segment_word(header.first + i, 1u) {
        i += 1u;
    }
    return i;
}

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

/// The random draws of one step of one planar drone (only the enabled processes, and of
/// them only the planar components: gust and force x, y, the first torque component; the
/// others are zero), twin of `draw_noise` in `src/cpu/mod.rs` with `NoiseAxes::PLANAR`
/// (each component drawn as the quadrotor's `draw_noise` in `main.wgsl` draws it): `key`
/// is the drone's `drone_key`, `step` the global step counter's low 32 bits.
fn draw_planar_noise(key: u32, step: u32, k: StepConstants) -> StepNoise {
    var noise = step_noise_zero();
    if k.gust {
        noise.gust = vec3<f32>(
            normal_fast_keyed(key, step, STREAM_GUST),
            normal_fast_keyed(key, step, STREAM_GUST + 1u),
            0.0,
        );
    }
    if k.impulses {
        let h = hash_step(key, step, STREAM_IMPULSE_TRIGGER);
        let u = f32(h >> 8u) * (1.0 / 16777216.0);
        noise.impulse_on = select(0.0, 1.0, u < k.impulse_p);
        noise.impulse_force = vec3<f32>(
            normal_fast_keyed(key, step, STREAM_IMPULSE_FORCE),
            normal_fast_keyed(key, step, STREAM_IMPULSE_FORCE + 1u),
            0.0,
        );
        noise.impulse_torque = vec3<f32>(normal_fast_keyed(key, step, STREAM_IMPULSE_TORQUE), 0.0, 0.0);
    }
    return noise;
}

/// Component `c` of drone `i`'s state, `n` drones in the slab.
fn load_state_component(c: u32, i: u32, n: u32) -> f32 {
    return state_buf[c * n + i];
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

/// Advances every running planar drone of the slab by `params.steps` steps. The dispatch
/// may be two-dimensional (more than 65 535 workgroups): the drone index is
/// `(workgroup_id.y · num_workgroups.x + workgroup_id.x) · WORKGROUP_SIZE + local index`.
@compute @workgroup_size(WORKGROUP_SIZE)
fn advance_planar_batch(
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
    var state = load_planar_state(i, n);
    var metrics = load_metrics(i, n);
    let model = model_buf[i % params.model_len];
    var gains: PlanarGains; // zero; the direct pipeline runs no controller
    if CONTROLLER != CONTROLLER_DIRECT {
        gains = gains_buf[i % params.gains_len];
    }
    let setpoint = ref_buf[i % params.ref_len];
    let k = StepConstants(
        params.dt,
        params.dt_ctrl,
        params.settle_band,
        params.ground_z,
        params.max_position_sq,
        params.max_rate,
        params.ff_acc,
        params.ff_high,
        params.gust_on != 0u,
        params.gust_a,
        vec3<f32>(params.gust_b_x, params.gust_b_y, params.gust_b_z),
        params.impulses_on != 0u,
        params.impulse_p,
        params.impulse_force,
        params.impulse_torque,
    );
    // The drone's trajectory (if the batch flies one) and the segment the last sample
    // fell in, loaded once and reloaded only when the time passes its end.
    let has_traj = params.traj_len != 0u;
    var header = TrajHeader(0u, 1u, 0u, 0u);
    var seg_index = 0u;
    var seg: TrajSegment;
    if has_traj {
        header = traj_header(i % params.traj_len);
        seg = traj_segment(header.first);
    }
    // Noise key: the drone's global id (batch offset + slab start + index in the slab).
    let noisy = k.gust || k.impulses;
    var key = 0u;
    if noisy {
        key = drone_key(params.seed_lo, params.seed_hi, params.id_base + i);
    }
    let steps = params.steps;
    let phase = params.ctrl_phase;
    let decimation = params.ctrl_decimation;
    let time_step_lo = params.time_step_lo;
    // Time at the end of step `first + s` is `(first + s + 1) · dt`, formed like the CPU's
    // `((step + 1) as f64 · dt) as f32`: identical bits while the step count is below 2^24
    // (and the start of the step, `step · dt`, likewise from `(step + 1) − 1`).
    let time_hi = f32(params.time_step_hi) * 4294967296.0;
    // The reference the controller tracks: the setpoint, or the trajectory sampled on
    // control steps (only control steps read it, so nothing needs holding across calls).
    var reference = setpoint;
    for (var s = 0u; s < steps; s++) {
        if status != STATUS_RUNNING {
            break; // frozen for good: the remaining steps would change nothing
        }
        let run_controller = CONTROLLER != CONTROLLER_DIRECT && (phase + s) % decimation == 0u;
        let steps_after = time_hi + f32(time_step_lo + s);
        let time_after = steps_after * k.dt;
        var target_after = vec2<f32>(setpoint.pos[0], setpoint.pos[1]);
        if has_traj {
            if run_controller {
                let t = (steps_after - 1.0) * k.dt;
                let j = find_segment(header, seg_index, t);
                if j != seg_index {
                    seg_index = j;
                    seg = traj_segment(header.first + j);
                }
                let sample = sample_segment(seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t));
                reference = planar_trajectory_reference(sample);
            }
            let j = find_segment(header, seg_index, time_after);
            if j != seg_index {
                seg_index = j;
                seg = traj_segment(header.first + j);
            }
            target_after = sample_position(seg.coeffs, seg_tau(seg, time_after)).xy;
        }
        var noise = step_noise_zero();
        if noisy {
            // `step as u32` of the global step `first + s` (wrapping).
            noise = draw_planar_noise(key, time_step_lo + s - 1u, k);
        }
        planar_step(&state, &metrics, &status, model, gains, reference, target_after, noise, k, run_controller, time_after);
    }
    store_planar_state(i, n, state);
    store_metrics(i, n, metrics);
    status_buf[i] = status;
}
