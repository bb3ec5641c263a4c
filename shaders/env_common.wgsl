// requires: rng.wgsl
//
// Twin of `src/env/observe.rs` on the device: what every vehicle's env evaluation pass
// shares (the vehicle's file, `env_quad.wgsl` or `env_planar.wgsl`, fills an `EnvView`
// from its state and calls `env_finish`). A program of its own, run after the physics
// steps of an env step in the same submission, over a slab's state, status and model
// buffers. Per drone it reads one input row (`env_in`: control word, target, target
// velocity, look-ahead targets, this and the previous action; written by the host) and
// writes one output row (`env_out`: the observation, the reward, the end reason as
// `u32` bits). Layout: `src/gpu/passes.rs` (`EnvUniforms`, `ENV_BINDINGS`).

const ENV_WORKGROUP_SIZE: u32 = 64u;
/// `passes::ENV_NONE`: a column group that is absent.
const ENV_NONE: u32 = 0xffffffffu;
/// Bit of the control word: the drone is held (its episode ended): only its row.
const ENV_HELD: u32 = 0x100u;
/// First stream of the observation noise (`env::episode::streams::OBS_NOISE`).
const ENV_OBS_NOISE_STREAM: u32 = 64u;
/// The step's status codes (`step.wgsl`).
const ENV_STATUS_DIVERGED: u32 = 1u;
const ENV_STATUS_CRASHED: u32 = 2u;
/// `EndReason` codes.
const ENV_CRASHED: u32 = 1u;
const ENV_DIVERGED: u32 = 2u;
const ENV_OUT_OF_BOUNDS: u32 = 3u;
const ENV_TILTED: u32 = 4u;

struct EnvUniforms {
    drones: u32,
    width: u32,
    id_base: u32,
    model_len: u32,
    model_stride: u32,
    model_thrust_max: u32,
    model_k_f: u32,
    obs_dim: u32,
    action_dim: u32,
    look_count: u32,
    dims: u32,
    attitude_mode: u32,
    prev_col: u32,
    rotor_col: u32,
    look_col: u32,
    env_step: u32,
    seed_lo: u32,
    seed_hi: u32,
    noise_position: f32,
    noise_velocity: f32,
    noise_attitude: f32,
    noise_rates: f32,
    w_alive: f32,
    w_position: f32,
    w_velocity: f32,
    w_rates: f32,
    w_action: f32,
    w_action_rate: f32,
    w_crash: f32,
    cos_max_tilt: f32,
    tilt_on: u32,
    centre_x: f32,
    centre_y: f32,
    centre_z: f32,
    bound_x: f32,
    bound_y: f32,
    bound_z: f32,
    att_col: u32,
    rates_col: u32,
    att_count: u32,
    rates_count: u32,
    rotors: u32,
    in_stride: u32,
    _pad0: u32,
    _pad1: u32,
    _pad2: u32,
    _pad3: u32,
    _pad4: u32,
}

@group(0) @binding(0) var<uniform> env: EnvUniforms;
@group(0) @binding(1) var<storage, read> model_buf: array<f32>;
@group(0) @binding(2) var<storage, read> state_buf: array<f32>;
@group(0) @binding(3) var<storage, read> status_buf: array<u32>;
@group(0) @binding(4) var<storage, read> env_in: array<u32>;
@group(0) @binding(5) var<storage, read_write> env_out: array<u32>;

/// What a drone's row is computed from (`observe::DroneView`): vectors hold the
/// vehicle's axes first and zeros after.
struct EnvView {
    pos: vec3<f32>,
    vel: vec3<f32>,
    attitude: array<f32, 9>,
    rates: vec3<f32>,
    cos_tilt: f32,
    rotor_speeds: vec4<f32>,
}

/// Component `c` of the slab's state of drone `i`.
fn env_state(c: u32, i: u32) -> f32 {
    return state_buf[c * env.drones + i];
}

/// Word `w` of drone `i`'s model.
fn env_model(w: u32, i: u32) -> f32 {
    return model_buf[(i % env.model_len) * env.model_stride + w];
}

/// Input word `k` of drone `i` as an `f32`.
fn env_input(i: u32, k: u32) -> f32 {
    return bitcast<f32>(env_in[i * env.in_stride + k]);
}

/// `rng::normal` (Box–Muller on streams `2·stream`, `2·stream + 1`), in `f32`: the host
/// computes it in `f64`, so the two agree to `f32` rounding of `ln`, `sqrt` and `cos`.
fn env_normal(drone: u32, step: u32, stream: u32) -> f32 {
    let u1 = 1.0 - rng_uniform(env.seed_lo, env.seed_hi, drone, step, stream * 2u);
    let u2 = rng_uniform(env.seed_lo, env.seed_hi, drone, step, stream * 2u + 1u);
    return sqrt(-2.0 * log(u1)) * cos(6.283185307179586 * u2);
}

fn env_norm(v: vec3<f32>) -> f32 {
    return sqrt(v.x * v.x + v.y * v.y + v.z * v.z);
}

/// True for a non-finite `f32` (by its bits, which no fast-math pass folds away).
fn env_non_finite(x: f32) -> bool {
    return (bitcast<u32>(x) & 0x7f800000u) == 0x7f800000u;
}

/// Writes drone `i`'s observation row, reward and end reason from its view `d`
/// (`observe::write_row`, `observe::reward`, the termination checks of `Env::evaluate`).
fn env_finish(i: u32, d: EnvView) {
    let dims = env.dims;
    let a_dim = env.action_dim;
    let out_stride = env.obs_dim + 2u;
    let o = i * out_stride;
    let ctrl = env_in[i * env.in_stride];
    var goal = vec3<f32>(0.0);
    var goal_vel = vec3<f32>(0.0);
    for (var k = 0u; k < dims; k++) {
        goal[k] = env_input(i, 1u + k);
        goal_vel[k] = env_input(i, 1u + dims + k);
    }
    let look_at = 1u + 2u * dims;
    let act_at = look_at + env.look_count * dims;
    let prev_at = act_at + a_dim;
    var row: array<f32, 64>;
    for (var k = 0u; k < dims; k++) {
        row[k] = d.pos[k] - goal[k];
        row[dims + k] = d.vel[k];
    }
    for (var k = 0u; k < env.att_count; k++) {
        row[env.att_col + k] = d.attitude[k];
    }
    for (var k = 0u; k < env.rates_count; k++) {
        row[env.rates_col + k] = d.rates[k];
    }
    if env.prev_col != ENV_NONE {
        for (var k = 0u; k < a_dim; k++) {
            row[env.prev_col + k] = env_input(i, act_at + k);
        }
    }
    if env.rotor_col != ENV_NONE {
        for (var k = 0u; k < env.rotors; k++) {
            row[env.rotor_col + k] = clamp(d.rotor_speeds[k], 0.0, 1.0);
        }
    }
    for (var j = 0u; j < env.look_count; j++) {
        for (var k = 0u; k < dims; k++) {
            row[env.look_col + dims * j + k] = env_input(i, look_at + dims * j + k) - d.pos[k];
        }
    }
    let id = env.id_base + i;
    let sigmas = vec4<f32>(env.noise_position, env.noise_velocity, env.noise_attitude, env.noise_rates);
    let starts = vec4<u32>(0u, dims, env.att_col, env.rates_col);
    let counts = vec4<u32>(dims, dims, env.att_count, env.rates_count);
    for (var g = 0u; g < 4u; g++) {
        if sigmas[g] > 0.0 {
            for (var c = starts[g]; c < starts[g] + counts[g]; c++) {
                row[c] += sigmas[g] * env_normal(id, env.env_step, ENV_OBS_NOISE_STREAM + c);
            }
        }
    }
    for (var c = 0u; c < env.obs_dim; c++) {
        env_out[o + c] = bitcast<u32>(row[c]);
    }
    if (ctrl & ENV_HELD) != 0u {
        env_out[o + env.obs_dim] = bitcast<u32>(0.0);
        env_out[o + env.obs_dim + 1u] = 0u;
        return;
    }
    var reason = ctrl & 0xffu;
    if reason == 0u {
        let status = status_buf[i];
        if status == ENV_STATUS_CRASHED {
            reason = ENV_CRASHED;
        } else if status == ENV_STATUS_DIVERGED {
            reason = ENV_DIVERGED;
        } else {
            let centre = vec3<f32>(env.centre_x, env.centre_y, env.centre_z);
            let bound = vec3<f32>(env.bound_x, env.bound_y, env.bound_z);
            for (var k = 0u; k < dims; k++) {
                if abs(d.pos[k] - centre[k]) > bound[k] {
                    reason = ENV_OUT_OF_BOUNDS;
                }
            }
            if reason == 0u && env.tilt_on != 0u && d.cos_tilt < env.cos_max_tilt {
                reason = ENV_TILTED;
            }
        }
    }
    var a_sq = 0.0;
    var da_sq = 0.0;
    for (var k = 0u; k < a_dim; k++) {
        let a = env_input(i, act_at + k);
        let b = env_input(i, prev_at + k);
        a_sq += a * a;
        da_sq += (a - b) * (a - b);
    }
    var crash = 0.0;
    if reason != 0u {
        crash = env.w_crash;
    }
    let r = env.w_alive - env.w_position * env_norm(d.pos - goal) - env.w_velocity * env_norm(d.vel - goal_vel)
        - env.w_rates * env_norm(d.rates) - env.w_action * a_sq - env.w_action_rate * da_sq - crash;
    var reward = r;
    if env_non_finite(r) {
        reward = -env.w_crash;
    }
    env_out[o + env.obs_dim] = bitcast<u32>(reward);
    env_out[o + env.obs_dim + 1u] = reason;
}

/// The drone of this invocation, or `ENV_NONE` past the slab's end.
fn env_drone(gid: vec3<u32>) -> u32 {
    let i = gid.x + gid.y * env.width * ENV_WORKGROUP_SIZE;
    if i >= env.drones {
        return ENV_NONE;
    }
    return i;
}
