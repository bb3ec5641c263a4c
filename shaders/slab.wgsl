// requires: math.wgsl rng.wgsl trajectory.wgsl step.wgsl
//
// The slab plumbing both entry points share (`main.wgsl`, the quadrotor's, and
// `planar_main.wgsl`, the planar drone's): the uniforms `StepUniforms` and the bindings
// that are the same in both programs (`params`, `state_buf`, `metrics_buf`, `status_buf`,
// `traj_buf`; each entry point declares its own `model_buf`, `gains_buf`, `ref_buf` and,
// the quadrotor's, `lqr_buf`), the drone index of a possibly two-dimensional dispatch,
// the step constants from the uniforms, the trajectory-table accessors and the cursor a
// drone walks its trajectory with, the step's random draws (`draw_noise`, the twin of
// `src/cpu/mod.rs`'s with its `NoiseAxes`), the per-drone and per-step values of the
// loop (`SlabDrone`, `SlabStep`: the CPU loops' times and control phase) and the SoA
// access of the metrics. Bindings: see `shaders/README.md`. Host side: `src/gpu/`
// (`layout::SLAB_BINDINGS`).

/// Invocations per workgroup (Rust: `gpu::WORKGROUP_SIZE`).
const WORKGROUP_SIZE: u32 = 64u;

/// True if the batch flies trajectories (every slab's `traj_len` is then at least 1),
/// false if it flies setpoints. Pipeline-overridable, like `INTEGRATOR` and
/// `CONTROLLER`, and for the same reason: a batch without trajectories has no trajectory
/// code at all. A uniform flag would branch around it on most GPUs, but a driver that
/// runs invocations as the lanes of CPU vector registers (Mesa's llvmpipe) executes
/// both sides of every branch under a lane mask, and the trajectory's per-lane buffer
/// reads then cost the setpoint batch most of a step (Rust:
/// `gpu::layout::TRAJECTORY_OVERRIDE`).
override TRAJECTORY: bool = false;
/// True if the gust process runs (`StepConstants::gust`; Rust:
/// `gpu::layout::GUSTS_OVERRIDE`).
override GUSTS: bool = false;
/// True if random impulses are drawn (`StepConstants::impulses`; Rust:
/// `gpu::layout::IMPULSES_OVERRIDE`).
override IMPULSES: bool = false;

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

/// What one dispatch needs besides the buffers (Rust: `gpu::StepUniforms`, 128 bytes), in
/// both programs. One per sub-batch ("slab"): `drones`, the `*_len` and `id_base` are the
/// slab's.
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
    /// Length of the quadrotor program's `lqr_buf` (1 or `drones`; 1, a zeroed dummy, unless
    /// the controller is LQR). Unused by the planar program (it has no LQR gains; the host
    /// writes 1).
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
/// State, structure of arrays: component `c` of drone `i` at `[c * n + i]` (Rust:
/// `QuadState`, or `PlanarState` in the planar program; the component constants are the
/// entry point's).
@group(0) @binding(4) var<storage, read_write> state_buf: array<f32>;
/// Metrics, structure of arrays like the state (Rust: `Metrics`).
@group(0) @binding(5) var<storage, read_write> metrics_buf: array<f32>;
/// Status codes `STATUS_*`, one per drone (Rust: the batch's status).
@group(0) @binding(6) var<storage, read_write> status_buf: array<u32>;
/// The sub-batch's trajectory tables (Rust: `traj_headers`, `traj_segments` of the batch)
/// in one buffer of `u32` words: `params.traj_len` headers (`TRAJ_HEADER_WORDS` each,
/// `first` counted from the slab's first segment), then from word `params.traj_seg_base`
/// the segments the headers name (`TRAJ_SEGMENT_WORDS` each, `f32` bit patterns). A
/// 1-word dummy when the batch has no trajectory. (One binding rather than two keeps the
/// quadrotor's step within the WebGPU default of 8 storage buffers per stage.) Binding 8
/// in both programs: binding 7 is the quadrotor's `lqr_buf`, and the planar program
/// leaves it empty.
@group(0) @binding(8) var<storage, read> traj_buf: array<u32>;

/// The built-in values that place an invocation in the dispatch (the entry points'
/// argument).
struct SlabInvocation {
    /// The invocation's workgroup.
    @builtin(workgroup_id) wid: vec3<u32>,
    /// Workgroups of the dispatch, per dimension.
    @builtin(num_workgroups) nwg: vec3<u32>,
    /// The invocation's index within its workgroup.
    @builtin(local_invocation_index) lid: u32,
}

/// The index of this invocation's drone in the slab. The dispatch may be two-dimensional
/// (more than 65 535 workgroups): the drone index is
/// `(workgroup_id.y · num_workgroups.x + workgroup_id.x) · WORKGROUP_SIZE + local index`.
fn slab_drone_index(inv: SlabInvocation) -> u32 {
    return (inv.wid.y * inv.nwg.x + inv.wid.x) * WORKGROUP_SIZE + inv.lid;
}

/// True if `i` is a drone of the slab and still running: a frozen drone has nothing to
/// advance and nothing to write.
fn slab_drone_running(i: u32) -> bool {
    return i < params.drones && status_buf[i] == STATUS_RUNNING;
}

/// The step constants of this dispatch, from `params` (Rust: the `StepConstants<f32>`
/// whose bits the host wrote into `StepUniforms`) and, for the two switches, the
/// pipeline constants `GUSTS` and `IMPULSES`.
fn step_constants() -> StepConstants {
    return StepConstants(
        params.dt,
        params.dt_ctrl,
        params.settle_band,
        params.ground_z,
        params.max_position_sq,
        params.max_rate,
        params.ff_acc,
        params.ff_high,
        GUSTS,
        params.gust_a,
        vec3<f32>(params.gust_b_x, params.gust_b_y, params.gust_b_z),
        IMPULSES,
        params.impulse_p,
        params.impulse_force,
        params.impulse_torque,
    );
}

/// Header `h` of the slab's trajectory table (these accessors read the bound `traj_buf`,
/// which a WGSL function cannot take as an argument).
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

/// Where a drone is in its trajectory: its header, the index (within the trajectory) of
/// the segment its last sample fell in, and that segment, loaded once and reloaded only
/// when the time passes its end.
struct TrajCursor {
    /// The drone's trajectory header.
    header: TrajHeader,
    /// Index of `seg` within the trajectory.
    index: u32,
    /// The segment last sampled.
    seg: TrajSegment,
}

/// The cursor of drone `i` of the slab at the segment that time `t` (the start of the
/// dispatch's first step) falls in; a one-segment zero header (never read) when the batch
/// flies setpoints (`TRAJECTORY` false).
fn traj_cursor_start(i: u32, t: f32) -> TrajCursor {
    var c: TrajCursor;
    c.header = TrajHeader(0u, 1u, 0u, 0u);
    c.index = 0u;
    if TRAJECTORY {
        c.header = traj_header(i % params.traj_len);
        c.index = find_segment(c.header, 0u, t);
        c.seg = traj_segment(c.header.first + c.index);
    }
    return c;
}

/// Moves `cursor` on to the segment that time `t` falls in (`find_segment` from the
/// cursor's segment), loading that segment if it is another.
fn traj_cursor_seek(cursor: ptr<function, TrajCursor>, t: f32) {
    let j = find_segment((*cursor).header, (*cursor).index, t);
    if j != (*cursor).index {
        (*cursor).index = j;
        (*cursor).seg = traj_segment((*cursor).header.first + j);
    }
}

/// The trajectory sample at time `t` (the reference of a control step) on the segment
/// the cursor is at, which must be `t`'s. The loops call it at the start of a step, where
/// the previous step's end (`traj_cursor_position`) or `traj_cursor_start` left the
/// cursor: the same time, to the bit, as long as the step count is below 2^24 (see
/// `slab_step`), hence the same segment, and no second seek per step. (A seek that finds
/// nothing new still costs a whole segment read on a driver that runs its branches under
/// lane masks, such as llvmpipe.)
fn traj_cursor_sample(cursor: ptr<function, TrajCursor>, t: f32) -> TrajSample {
    let seg = (*cursor).seg;
    return sample_segment(seg.coeffs, seg_tau(seg, t), seg.inv_duration, held_factor(seg, t));
}

/// The trajectory's position at time `t` (the metrics' target), moving `cursor` on to
/// `t`'s segment.
fn traj_cursor_position(cursor: ptr<function, TrajCursor>, t: f32) -> vec3<f32> {
    traj_cursor_seek(cursor, t);
    return sample_position((*cursor).seg.coeffs, seg_tau((*cursor).seg, t));
}

/// Which noise components a vehicle draws (Rust: `cpu::NoiseAxes`): the first `gust`
/// gust innovations, `force` force-impulse and `torque` torque-impulse components; the
/// others are zero.
struct NoiseAxes {
    /// Gust innovations drawn (streams `STREAM_GUST`, `STREAM_GUST + 1`, …).
    gust: u32,
    /// Force-impulse components drawn.
    force: u32,
    /// Torque-impulse components drawn.
    torque: u32,
}

/// The quadrotor's: every axis (`NoiseAxes::QUAD`).
const NOISE_AXES_QUAD = NoiseAxes(3u, 3u, 3u);
/// The planar drone's: x and y of the gust and the force, the first torque component
/// (`NoiseAxes::PLANAR`).
const NOISE_AXES_PLANAR = NoiseAxes(2u, 2u, 1u);

/// The first `n` of the normals of streams `base`, `base + 1`, `base + 2`; the others zero.
fn normal_axes(key: u32, step: u32, n: u32, base: u32) -> vec3<f32> {
    var v = vec3<f32>(0.0);
    for (var a = 0u; a < n; a++) {
        v[a] = normal_fast_keyed(key, step, base + a);
    }
    return v;
}

/// The random draws of one step of one drone (only the enabled processes, and only the
/// components of `axes`, are drawn; each drawn component is exactly what the quadrotor
/// draws for it), twin of `draw_noise` in `src/cpu/mod.rs`: `key` is the drone's
/// `drone_key`, `step` the global step counter's low 32 bits.
fn draw_noise(key: u32, step: u32, k: StepConstants, axes: NoiseAxes) -> StepNoise {
    var noise = step_noise_zero();
    if k.gust {
        noise.gust = normal_axes(key, step, axes.gust, STREAM_GUST);
    }
    if k.impulses {
        let h = hash_step(key, step, STREAM_IMPULSE_TRIGGER);
        let u = f32(h >> 8u) * (1.0 / 16777216.0);
        noise.impulse_on = select(0.0, 1.0, u < k.impulse_p);
        noise.impulse_force = normal_axes(key, step, axes.force, STREAM_IMPULSE_FORCE);
        noise.impulse_torque = normal_axes(key, step, axes.torque, STREAM_IMPULSE_TORQUE);
    }
    return noise;
}

/// The noise key of drone `i` of the slab: `drone_key` of its global id (batch offset +
/// slab start + index in the slab); 0 (unused) when no random process runs.
fn slab_noise_key(i: u32, k: StepConstants) -> u32 {
    var key = 0u;
    if k.gust || k.impulses {
        key = drone_key(params.seed_lo, params.seed_hi, params.id_base + i);
    }
    return key;
}

/// What the loop of a drone reads through the dispatch besides its own data: the step
/// constants and the drone's noise key (whether it flies a trajectory is the pipeline
/// constant `TRAJECTORY`). (Its
/// trajectory cursor is a variable of its own, `traj_cursor_start`: a pointer argument
/// must be a whole variable.)
struct SlabDrone {
    /// The dispatch's step constants (`step_constants`).
    k: StepConstants,
    /// The drone's noise key (`slab_noise_key`).
    key: u32,
}

/// The loop context of drone `i` of the slab.
fn slab_drone(i: u32) -> SlabDrone {
    let k = step_constants();
    return SlabDrone(k, slab_noise_key(i, k));
}

/// Step `s` of the dispatch: the global step `first + s`, as the CPU loop forms its times.
struct SlabStep {
    /// True if the controller runs on this step (every `ctrl_decimation` steps, from
    /// `ctrl_phase`).
    control: bool,
    /// Time at the start of the step (s), `step · dt`: where a control step samples the
    /// reference.
    time: f32,
    /// Time at the end of the step (s), `(step + 1) · dt`: where the metrics' target is
    /// sampled.
    time_after: f32,
    /// `step as u32` of the global step (wrapping): the noise's step key.
    step_key: u32,
}

/// The dispatch's step counters, read from the uniforms once, before a drone's loop: a
/// driver that runs invocations as vector lanes (Mesa's llvmpipe) reads a uniform inside
/// the loop as a per-lane load every step, and the control test's remainder, once
/// per step, as one integer division per lane (`slab_step` reads these instead, and
/// `slab_clock_advance` counts the control phase on without a division).
struct SlabClock {
    /// Physics steps this dispatch advances (`params.steps`).
    steps: u32,
    /// `(ctrl_phase + s) % ctrl_decimation` of the dispatch's step `s` that `slab_step`
    /// is called for next: the controller runs where it is 0.
    phase: u32,
    /// `params.ctrl_decimation`.
    decimation: u32,
    /// `params.time_step_lo`.
    time_step_lo: u32,
    /// `params.time_step_hi · 2^32`, as `slab_step` adds it.
    time_step_hi: f32,
}

/// The dispatch's counters at its first step.
fn slab_clock() -> SlabClock {
    return SlabClock(
        params.steps,
        params.ctrl_phase % params.ctrl_decimation,
        params.ctrl_decimation,
        params.time_step_lo,
        f32(params.time_step_hi) * 4294967296.0,
    );
}

/// Moves the control phase of `clock` on by one step.
fn slab_clock_advance(clock: ptr<function, SlabClock>) {
    let next = (*clock).phase + 1u;
    (*clock).phase = select(next, 0u, next == (*clock).decimation);
}

/// Step `s` of this dispatch, with the physics time step `dt` (s), its control phase
/// `clock.phase` (the caller advances it after each step). Time at the end of step
/// `first + s` is `(first + s + 1) · dt`, formed like the CPU's `((step + 1) as f64 · dt)
/// as f32`: identical bits while the step count is below 2^24 (and the start of the step,
/// `step · dt`, likewise from `(step + 1) − 1`).
fn slab_step(clock: SlabClock, s: u32, dt: f32) -> SlabStep {
    let steps_after = clock.time_step_hi + f32(clock.time_step_lo + s);
    return SlabStep(
        clock.phase == 0u,
        (steps_after - 1.0) * dt,
        steps_after * dt,
        clock.time_step_lo + s - 1u,
    );
}

/// Component `c` of drone `i`'s state, `n` drones in the slab.
fn load_state_component(c: u32, i: u32, n: u32) -> f32 {
    return state_buf[c * n + i];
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

/// Writes drone `i`'s metrics and status code back at the end of the dispatch.
fn store_metrics_and_status(i: u32, n: u32, m: Metrics, status: u32) {
    store_metrics(i, n, m);
    status_buf[i] = status;
}
