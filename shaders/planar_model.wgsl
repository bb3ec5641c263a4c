// requires: (none)
//
// Twin of `src/planar/model.rs`: the per-drone constants of the planar step and the
// actuation matrix, `[T, τ] = B [T1, T2]` with `T = T1 + T2`,
// `τ = d (T2 − T1)` (rotor 1 at `−d`, rotor 2 at `+d` on body x).

/// Number of `f32` in a `PlanarModel` (Rust: `planar::PLANAR_MODEL_FLOATS`).
const PLANAR_MODEL_FLOATS: u32 = 15u;

/// Per-drone constants of the planar step (Rust: `PlanarModel<f32>`, `#[repr(C)]`, 15
/// `f32`s: `array<f32, 2>` members, not `vec2`, keep the Rust layout).
struct PlanarModel {
    /// Mass (kg).
    mass: f32,
    /// `1 / mass` (1/kg).
    inv_mass: f32,
    /// Moment of inertia (kg·m²).
    inertia: f32,
    /// `1 / inertia` (1/(kg·m²)).
    inv_inertia: f32,
    /// Arm length `d` (m).
    arm: f32,
    /// `1 / (2 d)` (1/m), the torque column of `B⁻¹`.
    inv_two_arm: f32,
    /// Linear drag along body x, y (N·s/m).
    drag: array<f32, 2>,
    /// Smallest per-rotor thrust (N).
    thrust_min: f32,
    /// Largest per-rotor thrust (N).
    thrust_max: f32,
    /// `e^{−dt/τ_up}`: thrust lag factor when the thrust rises.
    lag_up: f32,
    /// `e^{−dt/τ_down}`: thrust lag factor when the thrust falls.
    lag_down: f32,
    /// Constant external force, world frame (N).
    ext_force: array<f32, 2>,
    /// Constant external torque (N·m).
    ext_torque: f32,
}

/// `B · [T1, T2]` as `vec2(T, τ)`: `T = T1 + T2` (N), `τ = d (T2 − T1)`
/// (N·m) (`PlanarModel::wrench_from_thrusts`).
fn planar_model_wrench_from_thrusts(model: PlanarModel, t: vec2<f32>) -> vec2<f32> {
    return vec2<f32>(t.x + t.y, model.arm * (t.y - t.x));
}

/// `B⁻¹ · [T, τ]`: rotor thrusts (N) `T1 = T/2 − τ/(2d)`, `T2 = T/2 + τ/(2d)`, before
/// clamping (`PlanarModel::thrusts_from_wrench`).
fn planar_model_thrusts_from_wrench(model: PlanarModel, thrust: f32, torque: f32) -> vec2<f32> {
    let half = thrust * 0.5;
    let diff = torque * model.inv_two_arm;
    return vec2<f32>(half - diff, half + diff);
}
