// requires: math.wgsl
//
// Twin of `src/trajectory/sampled.rs`: piecewise polynomials in x, y, z (and optionally
// yaw), `TRAJ_COEFFS = 9` coefficients per axis in normalized time
// `τ = (t − t_start) / T`, sampled for position, velocity, acceleration, jerk and snap.
// The `d`-th time derivative is `Σ_{k≥d} c_k k!/(k−d)! τ^{k−d} / T^d`, evaluated by
// Horner's rule. After the last segment the trajectory is *held*: the last position and
// yaw, every derivative zero.
//
// The functions here are pure (a segment in, a sample out). Reading the tables — the
// bound buffer `traj_buf`, `find_segment` over one trajectory's segments, loading a
// segment — is in `slab.wgsl`, because a WGSL function cannot take a slice of a storage
// buffer.

/// Coefficients per axis per segment, degree 8 (Rust: `trajectory::TRAJ_COEFFS`).
const TRAJ_COEFFS: u32 = 9u;
/// `u32` words of one `TrajHeader` in `traj_buf` (`size_of::<TrajHeader>() / 4`).
const TRAJ_HEADER_WORDS: u32 = 4u;
/// `u32` words of one `TrajSegment` in `traj_buf` (`size_of::<TrajSegment>() / 4`): the
/// bit patterns of its 40 `f32`s.
const TRAJ_SEGMENT_WORDS: u32 = 40u;

/// One polynomial segment. Same layout as Rust's `#[repr(C)] TrajSegment`: 40 `f32`s
/// (`traj_buf` holds them as `u32` bit patterns; `traj_segment` in `slab.wgsl` loads one).
struct TrajSegment {
    /// Start time of the segment, simulation time (s).
    t_start: f32,
    /// End time of the segment (s).
    t_end: f32,
    /// `1 / T`, the inverse duration (1/s).
    inv_duration: f32,
    /// Padding (0).
    pad: f32,
    /// `coeffs[axis][k]`: axes x, y, z (m) and yaw (rad), normalized time.
    coeffs: array<array<f32, 9>, 4>,
}

/// Where one trajectory's segments sit in the segment table. Same layout as Rust's
/// `#[repr(C)] TrajHeader`: 4 `u32`s. (On the device `first` counts from the first
/// segment of the sub-batch's table, see `shaders/README.md`.)
struct TrajHeader {
    /// Index of the first segment.
    first: u32,
    /// Number of segments (≥ 1).
    count: u32,
    /// 1 if the trajectory prescribes yaw, 0 if the drone keeps its setpoint's yaw.
    has_yaw: u32,
    /// Padding (0).
    pad: u32,
}

/// A sample of the reference at one instant (Rust: `TrajSample<f32>`).
struct TrajSample {
    /// Position, world frame (m).
    pos: vec3<f32>,
    /// Velocity (m/s).
    vel: vec3<f32>,
    /// Acceleration (m/s²).
    acc: vec3<f32>,
    /// Jerk (m/s³).
    jerk: vec3<f32>,
    /// Snap (m/s⁴).
    snap: vec3<f32>,
    /// Yaw (rad).
    yaw: f32,
    /// Yaw rate (rad/s).
    yaw_rate: f32,
    /// Yaw acceleration (rad/s²).
    yaw_acc: f32,
}

/// Normalized time in `seg`, clamped to `[0, 1]`.
fn seg_tau(seg: TrajSegment, t: f32) -> f32 {
    return real_clamp((t - seg.t_start) * seg.inv_duration, 0.0, 1.0);
}

/// 1 while `t` is before the end of `seg`, 0 once it is past (the hold).
fn held_factor(seg: TrajSegment, t: f32) -> f32 {
    return select(0.0, 1.0, t < seg.t_end);
}

/// `Σ_k e_k τ^k` by Horner's rule (the Rust twin's `horner`), over 9 coefficients: the
/// derivatives' shorter coefficient lists are padded with zeros at the top, which
/// changes no bit (`0 · τ + e = e`).
fn horner(e: array<f32, 9>, tau: f32) -> f32 {
    return (((((((e[8] * tau + e[7]) * tau + e[6]) * tau + e[5]) * tau + e[4]) * tau + e[3]) * tau + e[2]) * tau + e[1]) * tau
        + e[0];
}

/// Value and first four time derivatives of `Σ c_k τ^k`, `τ = (t − t_start)/T`:
/// derivative `d` is Horner's rule over `e_k = c_{k+d} · (k+1)(k+2)…(k+d)` (exact
/// integers in `f32`), times `1/T^d`. (Written out on purpose: the same sums as loops
/// over arrays in function memory, passed by pointer, gave wrong values on lavapipe.)
fn poly_derivatives(c: array<f32, 9>, tau: f32, inv_t: f32) -> array<f32, 5> {
    let e1 = array<f32, 9>(c[1] * 1.0, c[2] * 2.0, c[3] * 3.0, c[4] * 4.0, c[5] * 5.0, c[6] * 6.0, c[7] * 7.0, c[8] * 8.0, 0.0);
    let e2 = array<f32, 9>(c[2] * 2.0, c[3] * 6.0, c[4] * 12.0, c[5] * 20.0, c[6] * 30.0, c[7] * 42.0, c[8] * 56.0, 0.0, 0.0);
    let e3 = array<f32, 9>(c[3] * 6.0, c[4] * 24.0, c[5] * 60.0, c[6] * 120.0, c[7] * 210.0, c[8] * 336.0, 0.0, 0.0, 0.0);
    let e4 = array<f32, 9>(c[4] * 24.0, c[5] * 120.0, c[6] * 360.0, c[7] * 840.0, c[8] * 1680.0, 0.0, 0.0, 0.0, 0.0);
    let s2 = inv_t * inv_t;
    return array<f32, 5>(
        horner(c, tau),
        horner(e1, tau) * inv_t,
        horner(e2, tau) * s2,
        horner(e3, tau) * (s2 * inv_t),
        horner(e4, tau) * (s2 * s2),
    );
}

/// Samples one segment at normalized time `tau`; `moving` multiplies every derivative
/// (1 inside the trajectory, 0 in the hold after its end).
fn sample_segment(c: array<array<f32, 9>, 4>, tau: f32, inv_t: f32, moving: f32) -> TrajSample {
    let x = poly_derivatives(c[0], tau, inv_t);
    let y = poly_derivatives(c[1], tau, inv_t);
    let z = poly_derivatives(c[2], tau, inv_t);
    let yaw = poly_derivatives(c[3], tau, inv_t);
    return TrajSample(
        vec3<f32>(x[0], y[0], z[0]),
        vec3<f32>(x[1] * moving, y[1] * moving, z[1] * moving),
        vec3<f32>(x[2] * moving, y[2] * moving, z[2] * moving),
        vec3<f32>(x[3] * moving, y[3] * moving, z[3] * moving),
        vec3<f32>(x[4] * moving, y[4] * moving, z[4] * moving),
        yaw[0],
        yaw[1] * moving,
        yaw[2] * moving,
    );
}

/// Position only (for the metrics at the end of a step).
fn sample_position(c: array<array<f32, 9>, 4>, tau: f32) -> vec3<f32> {
    return vec3<f32>(horner(c[0], tau), horner(c[1], tau), horner(c[2], tau));
}
