// requires: math.wgsl
//
// Twin of `src/model/rotor.rs`: rotor model (`T = k_f n²`, `τ = k_τ T`) and first-order rotor
// lag. (`lag_factor` runs on the host only: it is precomputed into `DroneModel`.)

/// Thrust (N) of a rotor spinning at `speed` (rad/s): `T = k_f n²`.
fn thrust_from_speed(k_f: f32, speed: f32) -> f32 {
    return k_f * speed * speed;
}

/// Rotor speed (rad/s) that produces `thrust` (N ≥ 0): `n = sqrt(T / k_f)`, given `1/k_f`.
fn speed_from_thrust(inv_k_f: f32, thrust: f32) -> f32 {
    return sqrt(real_max(thrust, 0.0) * inv_k_f);
}

/// One step of the first-order rotor lag `ṅ = (n_cmd − n) / τ`, discretized exactly:
/// `n⁺ = n_cmd + (n − n_cmd) e^{−dt/τ}`. `lag_up = e^{−dt/τ_up}` applies when the rotor
/// spins up (`n_cmd > n`), `lag_down = e^{−dt/τ_down}` when it spins down.
fn rotor_lag(speed: f32, speed_cmd: f32, lag_up: f32, lag_down: f32) -> f32 {
    let factor = select(lag_down, lag_up, speed_cmd > speed);
    return speed_cmd + (speed - speed_cmd) * factor;
}
