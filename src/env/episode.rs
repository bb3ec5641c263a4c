//! The start of an episode: target, initial state and (with domain randomization) the
//! drone's parameters, each drawn from the counter-based generator keyed by
//! `(seed, drone id, episode, stream)` ([`Draws`]; every vehicle draws on the same
//! streams). Nothing depends on the order drones are reset in, the thread count, the
//! batch split or the backend.

use super::config::Task;
use super::distribution::ScaleDistribution;
use crate::rng;
use crate::sim::Vehicle;

/// The random streams of an episode start (the episode number is the generator's step
/// counter). Each stream is one uniform draw; the planar drone draws its one attitude
/// angle and rate on the first attitude and rate streams, its two drag factors on the
/// first two drag streams.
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
    /// Normal draws of a parameter factor on stream `s` use
    /// [`rng::normal`](crate::rng::normal) on stream `s + NORMAL_OFFSET`.
    pub const NORMAL_OFFSET: u32 = crate::env::distribution::NORMAL_STREAM_OFFSET;
    /// First stream of the observation noise (one per observation column); its step
    /// counter is the env step, not the episode.
    pub const OBS_NOISE: u32 = 64;
}

/// What one episode of one drone starts from.
#[derive(Clone, Copy, Debug)]
pub struct EpisodeStart<V: Vehicle> {
    /// Target position (hover, waypoint; the track task's is its trajectory) (m; the
    /// planar drone's `[x, y, 0]`).
    pub target: [f32; 3],
    /// Initial state.
    pub initial: V::Initial,
    /// Randomized parameters, if randomization is on.
    pub params: Option<V::Params>,
}

/// The draws of one episode start: drone `id`'s episode `episode` under `seed`.
#[derive(Clone, Copy, Debug)]
pub struct Draws {
    /// Seed of the streams.
    pub seed: u64,
    /// Random-stream id of the drone.
    pub id: u32,
    /// The episode number (the generator's step counter).
    pub episode: u32,
}

impl Draws {
    /// A uniform draw in `[-1, 1)` on `stream`.
    pub fn signed(&self, stream: u32) -> f32 {
        2.0 * rng::uniform(self.seed, self.id, self.episode, stream) - 1.0
    }

    /// `centre + half ∘ u`, `u` uniform in `[-1, 1)` per axis, on streams
    /// `stream, stream + 1, …`.
    pub fn around<const D: usize>(&self, centre: [f32; D], half: [f32; D], stream: u32) -> [f32; D] {
        std::array::from_fn(|k| centre[k] + half[k] * self.signed(stream + k as u32))
    }

    /// The factor of `dist` on `stream` ([`ScaleDistribution::factor`]).
    pub fn factor(&self, dist: &ScaleDistribution, stream: u32) -> f32 {
        dist.factor(self.seed, self.id, self.episode, stream)
    }

    /// The target and start position of the episode: hover starts `position` about a
    /// target drawn in `centre ± range`; a waypoint's start is a second point of that
    /// box; the track starts `position` about the trajectory's start `track_start`.
    pub fn target_and_start<const D: usize>(
        &self,
        task: Task,
        centre: [f32; D],
        range: [f32; D],
        position: [f32; D],
        track_start: [f32; D],
    ) -> ([f32; D], [f32; D]) {
        let box_point = self.around(centre, range, streams::TARGET);
        match task {
            Task::Hover => (box_point, self.around(box_point, position, streams::POSITION)),
            Task::Waypoint => (box_point, self.around(centre, range, streams::POSITION)),
            Task::Track => (track_start, self.around(track_start, position, streams::POSITION)),
        }
    }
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
