// requires: (none)
//
// Twin of `src/model/derived.rs`: the per-drone constants of the step.

/// Number of `f32` in a `DroneModel` (Rust: `model::DRONE_MODEL_FLOATS`).
const DRONE_MODEL_FLOATS: u32 = 55u;

/// Per-drone constants of the step, derived from the physical parameters on the host.
/// Same layout as Rust's `#[repr(C)] DroneModel<f32>`: 55 `f32`s, no padding (arrays of
/// `f32`, never `vec3`, so that no 16-byte alignment creeps in).
struct DroneModel {
    /// Mass (kg).
    mass: f32,
    /// `1 / mass` (1/kg).
    inv_mass: f32,
    /// Principal inertia (kg·m²), body axes.
    inertia: array<f32, 3>,
    /// `1 / inertia` (1/(kg·m²)).
    inv_inertia: array<f32, 3>,
    /// Linear body drag coefficients (N·s/m).
    drag: array<f32, 3>,
    /// Actuation matrix `B`, row-major (`[T, τx, τy, τz] = B · thrusts`).
    mix: array<f32, 16>,
    /// `B⁻¹`, row-major.
    mix_inv: array<f32, 16>,
    /// Thrust coefficient `k_f` (N·s²/rad²).
    k_f: f32,
    /// `1 / k_f`.
    inv_k_f: f32,
    /// Per-rotor thrust limits (N).
    thrust_min: f32,
    /// Per-rotor thrust limits (N).
    thrust_max: f32,
    /// `e^{−dt/τ_up}`: rotor lag factor when spinning up.
    lag_up: f32,
    /// `e^{−dt/τ_down}`: rotor lag factor when spinning down.
    lag_down: f32,
    /// Constant external force, world frame (N).
    ext_force: array<f32, 3>,
    /// Constant external torque, body frame (N·m).
    ext_torque: array<f32, 3>,
}

/// `B · thrusts`: collective thrust (N) and body torque (N·m) of four rotor thrusts,
/// returned as `(T, τx, τy, τz)` (`DroneModel::wrench_from_thrusts`).
fn wrench_from_thrusts(model: DroneModel, t: vec4<f32>) -> vec4<f32> {
    let b = model.mix;
    return vec4<f32>(
        b[0] * t.x + b[1] * t.y + b[2] * t.z + b[3] * t.w,
        b[4] * t.x + b[5] * t.y + b[6] * t.z + b[7] * t.w,
        b[8] * t.x + b[9] * t.y + b[10] * t.z + b[11] * t.w,
        b[12] * t.x + b[13] * t.y + b[14] * t.z + b[15] * t.w,
    );
}

/// `B⁻¹ · [T, τ]`: rotor thrusts (N) for a wrench, before clamping
/// (`DroneModel::thrusts_from_wrench`).
fn thrusts_from_wrench(model: DroneModel, thrust: f32, torque: vec3<f32>) -> vec4<f32> {
    let b = model.mix_inv;
    let tx = torque.x;
    let ty = torque.y;
    let tz = torque.z;
    return vec4<f32>(
        b[0] * thrust + b[1] * tx + b[2] * ty + b[3] * tz,
        b[4] * thrust + b[5] * tx + b[6] * ty + b[7] * tz,
        b[8] * thrust + b[9] * tx + b[10] * ty + b[11] * tz,
        b[12] * thrust + b[13] * tx + b[14] * ty + b[15] * tz,
    );
}
