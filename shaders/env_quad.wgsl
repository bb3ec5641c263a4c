// requires: rng.wgsl env_common.wgsl
//
// The quadrotor's env evaluation (`EnvVehicle::view` of `src/env/quad/mod.rs`): its view
// from the state (`layout::STATE_INDEX`) and model, then `env_finish`.

/// State components (`layout::STATE_INDEX`).
const ENV_QUAD_POS: u32 = 0u;
const ENV_QUAD_VEL: u32 = 3u;
const ENV_QUAD_QUAT: u32 = 6u;
const ENV_QUAD_OMEGA: u32 = 10u;
const ENV_QUAD_ROTOR_SPEED: u32 = 13u;

@compute @workgroup_size(ENV_WORKGROUP_SIZE)
fn env_quad(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = env_drone(gid);
    if i == ENV_NONE {
        return;
    }
    var d: EnvView;
    for (var k = 0u; k < 3u; k++) {
        d.pos[k] = env_state(ENV_QUAD_POS + k, i);
        d.vel[k] = env_state(ENV_QUAD_VEL + k, i);
        d.rates[k] = env_state(ENV_QUAD_OMEGA + k, i);
    }
    let x = env_state(ENV_QUAD_QUAT, i);
    let y = env_state(ENV_QUAD_QUAT + 1u, i);
    let z = env_state(ENV_QUAD_QUAT + 2u, i);
    let w = env_state(ENV_QUAD_QUAT + 3u, i);
    if env.attitude_mode == 0u {
        // `Quat::to_matrix`, row-major.
        let m = array<f32, 9>(
            1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y),
            2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x),
            2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y),
        );
        for (var k = 0u; k < 9u; k++) {
            d.attitude[k] = clamp(m[k], -1.0, 1.0);
        }
    } else {
        var sign = 1.0;
        if w < 0.0 {
            sign = -1.0;
        }
        let q = vec4<f32>(x, y, z, w);
        for (var k = 0u; k < 4u; k++) {
            d.attitude[k] = clamp(sign * q[k], -1.0, 1.0);
        }
    }
    d.cos_tilt = 1.0 - 2.0 * (x * x + y * y);
    let n_max = sqrt(env_model(env.model_thrust_max, i) / env_model(env.model_k_f, i));
    for (var k = 0u; k < 4u; k++) {
        d.rotor_speeds[k] = env_state(ENV_QUAD_ROTOR_SPEED + k, i) / n_max;
    }
    env_finish(i, d);
}
