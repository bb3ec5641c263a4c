// requires: dynamics.wgsl
//
// Twin of the in-step part of `src/planar/flatness.rs`: the planar flatness map
// from a reference's acceleration, jerk and snap to the attitude, body rate and
// angular acceleration that fly it (derivation in the Rust module docs; the host-only
// `f64` maps stay on the host).

/// Smallest `‖a − g⃗‖` (m/s²) for which the flatness map is evaluated (Rust:
/// `planar::MIN_THRUST_ACC`).
const MIN_THRUST_ACC: f32 = 1e-3;

/// The attitude, body rate and angular acceleration that fly a flat-output sample
/// exactly, for the controller's feed-forward (Rust: `PlanarFeedforward<f32>`).
struct PlanarFeedforward {
    /// `sin θ` of the flat attitude.
    sin: f32,
    /// `cos θ` of the flat attitude.
    cos: f32,
    /// Mass-normalized thrust `c = ‖a − g⃗‖` (m/s²).
    thrust_acc: f32,
    /// `ċ = j·y_b` (m/s³).
    thrust_acc_rate: f32,
    /// `c̈ = s·y_b + c ω²` (m/s⁴).
    thrust_acc_accel: f32,
    /// `ω = −(j·x_b) / c` (rad/s).
    omega: f32,
    /// `α = −(s·x_b + 2 (j·y_b) ω) / c` (rad/s²).
    alpha: f32,
}

/// The planar flatness map at one sample of acceleration (m/s²), jerk (m/s³)
/// and snap (m/s⁴), world frame; branch-free, no trigonometry. Where
/// `‖a − g⃗‖ < MIN_THRUST_ACC` the attitude is upright and `ω = α = 0`; with `j = s = 0`,
/// `ω = α = 0` exactly.
fn planar_flat_feedforward(acc: array<f32, 2>, jerk: array<f32, 2>, snap: array<f32, 2>) -> PlanarFeedforward {
    let f = vec2<f32>(acc[0], acc[1] + GRAVITY);
    let c = sqrt(f.x * f.x + f.y * f.y);
    let valid = c > MIN_THRUST_ACC;
    let inv_c = 1.0 / select(1.0, c, valid);
    // y_b = f / c = [−sin θ, cos θ]; x_b = [cos θ, sin θ].
    let sin = select(0.0, -f.x * inv_c, valid);
    let cos = select(1.0, f.y * inv_c, valid);
    let j_x = jerk[0] * cos + jerk[1] * sin;
    let j_y = -jerk[0] * sin + jerk[1] * cos;
    let s_x = snap[0] * cos + snap[1] * sin;
    let s_y = -snap[0] * sin + snap[1] * cos;
    let omega = select(0.0, -j_x * inv_c, valid);
    let alpha = select(0.0, -(s_x + 2.0 * j_y * omega) * inv_c, valid);
    return PlanarFeedforward(sin, cos, c, j_y, s_y + c * omega * omega, omega, alpha);
}
