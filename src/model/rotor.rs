//! Rotor model (Mahony, Kumar & Corke 2012) and first-order rotor lag.
//!
//! Thrust is `T = k_f n²` with `n` the rotor speed (rad/s) and `k_f` (N·s²/rad²) lumping
//! `k_T ρ D⁴` of the momentum-theory form `T = k_T ρ n² D⁴`; the drag torque is `τ = k_τ T`
//! (`k_τ` the thrust-to-torque ratio, in metres).

use crate::math::Real;

/// Thrust (N) of a rotor spinning at `speed` (rad/s): `T = k_f n²`.
#[inline(always)]
pub fn thrust_from_speed<R: Real>(k_f: R, speed: R) -> R {
    k_f * speed * speed
}

/// Rotor speed (rad/s) that produces `thrust` (N ≥ 0): `n = sqrt(T / k_f)`, given `1/k_f`.
#[inline(always)]
pub fn speed_from_thrust<R: Real>(inv_k_f: R, thrust: R) -> R {
    (thrust.max(R::zero()) * inv_k_f).sqrt()
}

/// One step of the first-order rotor lag `ṅ = (n_cmd − n) / τ`, discretized exactly:
/// `n⁺ = n_cmd + (n − n_cmd) e^{−dt/τ}`. `lag_up = e^{−dt/τ_up}` applies when the rotor
/// spins up (`n_cmd > n`), `lag_down = e^{−dt/τ_down}` when it spins down.
#[inline(always)]
pub fn rotor_lag<R: Real>(speed: R, speed_cmd: R, lag_up: R, lag_down: R) -> R {
    let factor = R::select(speed_cmd.gt(speed), lag_up, lag_down);
    speed_cmd + (speed - speed_cmd) * factor
}

/// The exact-discretization factor `e^{−dt/τ}` of a first-order lag with time constant
/// `tau` (s); `tau = 0` means no lag (factor 0).
pub fn lag_factor(tau: f32, dt: f32) -> f32 {
    if tau <= 0.0 {
        0.0
    } else {
        (-(dt as f64) / tau as f64).exp() as f32
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lag_matches_exponential_solution() {
        // n(t) = n_cmd + (n0 - n_cmd) exp(-t/tau), whatever the step count.
        let (tau, dt, n0, cmd) = (0.02f64, 0.001f64, 100.0f64, 1500.0f64);
        let a = (-dt / tau).exp();
        let mut n = n0;
        for _ in 0..37 {
            n = rotor_lag(n, cmd, a, 0.5);
        }
        let exact = cmd + (n0 - cmd) * (-37.0 * dt / tau).exp();
        assert!((n - exact).abs() < 1e-9 * cmd, "{n} vs {exact}");
        // Spinning down uses the other factor.
        assert_eq!(rotor_lag(10.0, 0.0, 0.9, 0.5), 5.0);
        assert_eq!(lag_factor(0.0, 0.01), 0.0);
    }

    #[test]
    fn speed_and_thrust_are_inverse() {
        let k_f = 2.88e-8f64;
        let n = speed_from_thrust(1.0 / k_f, 0.07);
        assert!((thrust_from_speed(k_f, n) - 0.07).abs() < 1e-12);
        assert_eq!(speed_from_thrust(1.0 / k_f, -1.0), 0.0);
    }
}
