// requires: rng.wgsl env_common.wgsl
//
// The planar drone's env evaluation (`EnvVehicle::view` of `src/env/planar/mod.rs`): its
// view from the state (`planar::layout::PLANAR_STATE_INDEX`) and model, then
// `env_finish`. The host takes `sin θ`, `cos θ` in `f64`; here they are `f32`.

/// State components (`PLANAR_STATE_INDEX`).
const ENV_PLANAR_POS: u32 = 0u;
const ENV_PLANAR_VEL: u32 = 2u;
const ENV_PLANAR_THETA: u32 = 4u;
const ENV_PLANAR_OMEGA: u32 = 5u;
const ENV_PLANAR_THRUST: u32 = 6u;

@compute @workgroup_size(ENV_WORKGROUP_SIZE)
fn env_planar(@builtin(global_invocation_id) gid: vec3<u32>) {
    let i = env_drone(gid);
    if i == ENV_NONE {
        return;
    }
    var d: EnvView;
    for (var k = 0u; k < 2u; k++) {
        d.pos[k] = env_state(ENV_PLANAR_POS + k, i);
        d.vel[k] = env_state(ENV_PLANAR_VEL + k, i);
    }
    let theta = env_state(ENV_PLANAR_THETA, i);
    let s = sin(theta);
    let c = cos(theta);
    d.attitude[0] = clamp(s, -1.0, 1.0);
    d.attitude[1] = clamp(c, -1.0, 1.0);
    d.rates = vec3<f32>(env_state(ENV_PLANAR_OMEGA, i), 0.0, 0.0);
    d.cos_tilt = c;
    let t_max = env_model(env.model_thrust_max, i);
    for (var k = 0u; k < 2u; k++) {
        d.rotor_speeds[k] = sqrt(max(env_state(ENV_PLANAR_THRUST + k, i), 0.0) / t_max);
    }
    env_finish(i, d);
}
