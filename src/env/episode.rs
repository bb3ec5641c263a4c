//! The start of an episode: target, initial state and (with domain randomization) the
//! drone's parameters, each drawn uniformly from the counter-based generator keyed by
//! `(seed, drone id, episode, stream)`. Nothing depends on the order drones are reset
//! in, the thread count, the batch split or the backend.

use super::config::{EnvConfig, Randomization, Task};
use crate::batch::InitialState;
use crate::model::QuadParams;
use crate::rng;

/// The random streams of an episode start (the episode number is the generator's step
/// counter). Each stream is one uniform draw.
pub mod streams {
    /// Target position, 3 axes.
    pub const TARGET: u32 = 0;
    /// Start position, 3 axes.
    pub const POSITION: u32 = 3;
    /// Start velocity, 3 axes.
    pub const VELOCITY: u32 = 6;
    /// Start roll, pitch, yaw.
    pub const ATTITUDE: u32 = 9;
    /// Start body rates, 3 axes.
    pub const RATES: u32 = 12;
    /// Mass factor.
    pub const MASS: u32 = 15;
    /// Inertia factors, 3 axes.
    pub const INERTIA: u32 = 16;
    /// Thrust-coefficient factor.
    pub const THRUST_COEFF: u32 = 19;
    /// Torque-ratio factor.
    pub const TORQUE_RATIO: u32 = 20;
    /// Rotor time-constant factor.
    pub const ROTOR_TAU: u32 = 21;
    /// Drag factors, 3 axes.
    pub const DRAG: u32 = 22;
    /// First stream of the observation noise (one per observation column); its step
    /// counter is the env step, not the episode.
    pub const OBS_NOISE: u32 = 64;
}

/// What one episode of one drone starts from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct EpisodeStart {
    /// Target position (hover, waypoint; the track task's is its trajectory) (m).
    pub target: [f32; 3],
    /// Initial state.
    pub initial: InitialState,
    /// Randomized parameters, if randomization is on.
    pub params: Option<QuadParams>,
}

/// A uniform draw in `[-1, 1)` for drone `id`, episode `episode`, stream `stream`.
fn signed(seed: u64, id: u32, episode: u32, stream: u32) -> f32 {
    2.0 * rng::uniform(seed, id, episode, stream) - 1.0
}

/// The start of episode `episode` of drone `id`; `track_start` is the track task's
/// trajectory position at time 0.
pub fn draw(
    config: &EnvConfig,
    nominal: &QuadParams,
    track_start: [f32; 3],
    seed: u64,
    id: u32,
    episode: u32,
) -> EpisodeStart {
    let u = |stream: u32| signed(seed, id, episode, stream);
    let r = &config.reset;
    let around = |centre: [f32; 3], half: [f32; 3], stream: u32| -> [f32; 3] {
        std::array::from_fn(|k| centre[k] + half[k] * u(stream + k as u32))
    };
    let box_point = around(r.target, r.target_range, streams::TARGET);
    let (target, position) = match config.task {
        Task::Hover => (box_point, around(box_point, r.position, streams::POSITION)),
        // The start is a second point of the same box.
        Task::Waypoint => (box_point, around(r.target, r.target_range, streams::POSITION)),
        Task::Track => (track_start, around(track_start, r.position, streams::POSITION)),
    };
    let velocity = around([0.0; 3], r.velocity, streams::VELOCITY);
    let [roll, pitch, yaw] = around([0.0; 3], r.attitude, streams::ATTITUDE);
    let omega = around([0.0; 3], r.rates, streams::RATES);
    let initial = InitialState { position, velocity, attitude: quat_from_euler(roll, pitch, yaw), omega };
    let params = config.randomize.any().then(|| randomize(nominal, &config.randomize, &u));
    EpisodeStart { target, initial, params }
}

/// `nominal` with every randomized parameter scaled by `1 + half · u`.
fn randomize(nominal: &QuadParams, d: &Randomization, u: &impl Fn(u32) -> f32) -> QuadParams {
    let f = |half: f32, stream: u32| 1.0 + half * u(stream);
    let mut p = *nominal;
    p.mass *= f(d.mass, streams::MASS);
    for k in 0..3 {
        p.inertia[k] *= f(d.inertia, streams::INERTIA + k as u32);
        p.drag[k] *= f(d.drag, streams::DRAG + k as u32);
    }
    // T = k_f n²: the thrust limits are the rotor's, so they scale with k_f too.
    let kf = f(d.thrust_coeff, streams::THRUST_COEFF);
    p.thrust_coeff *= kf;
    p.thrust_min *= kf;
    p.thrust_max *= kf;
    p.torque_ratio *= f(d.torque_ratio, streams::TORQUE_RATIO);
    let tau = f(d.rotor_tau, streams::ROTOR_TAU);
    p.tau_up *= tau;
    p.tau_down *= tau;
    p
}

/// The unit quaternion `[x, y, z, w]` of Z-Y-X Euler angles: `R = R_z(yaw) R_y(pitch)
/// R_x(roll)`.
pub fn quat_from_euler(roll: f32, pitch: f32, yaw: f32) -> [f32; 4] {
    let (sr, cr) = (0.5 * roll as f64).sin_cos();
    let (sp, cp) = (0.5 * pitch as f64).sin_cos();
    let (sy, cy) = (0.5 * yaw as f64).sin_cos();
    [
        (sr * cp * cy - cr * sp * sy) as f32,
        (cr * sp * cy + sr * cp * sy) as f32,
        (cr * cp * sy - sr * sp * cy) as f32,
        (cr * cp * cy + sr * sp * sy) as f32,
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::math::Quat;

    /// Against the product of the three elementary rotations, as matrices.
    #[test]
    fn euler_quaternion_is_rz_ry_rx() {
        for &(r, p, y) in &[(0.3f32, -0.2f32, 1.1f32), (-1.0, 0.7, -2.5), (0.0, 0.0, 0.4)] {
            let q = quat_from_euler(r, p, y);
            let m = Quat::<f64>::new(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64).to_matrix();
            let (r, p, y) = (r as f64, p as f64, y as f64);
            let rx = [[1.0, 0.0, 0.0], [0.0, r.cos(), -r.sin()], [0.0, r.sin(), r.cos()]];
            let ry = [[p.cos(), 0.0, p.sin()], [0.0, 1.0, 0.0], [-p.sin(), 0.0, p.cos()]];
            let rz = [[y.cos(), -y.sin(), 0.0], [y.sin(), y.cos(), 0.0], [0.0, 0.0, 1.0]];
            let mul = |a: [[f64; 3]; 3], b: [[f64; 3]; 3]| -> [[f64; 3]; 3] {
                std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
            };
            let want = mul(rz, mul(ry, rx));
            for i in 0..3 {
                for j in 0..3 {
                    assert!((m[i][j] - want[i][j]).abs() < 1e-6, "{i}{j}: {} vs {}", m[i][j], want[i][j]);
                }
            }
        }
    }
}
