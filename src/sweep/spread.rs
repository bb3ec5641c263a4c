//! The per-drone spread of a sweep (the Monte-Carlo part): drone `key`'s physical
//! parameters, start and constant wind, drawn from the counter-based generator keyed by
//! (spread seed, `key`, 0, stream), for the quadrotor and for the planar drone.
//!
//! `key` is the repetition index `r` (common random numbers) or the drone's global index
//! `j = g · R + r`, so nothing depends on how the sweep is cut into batches or shards.

use super::spec::SweepSpec;
use crate::batch::InitialState;
use crate::model::{Disturbance, QuadParams};
use crate::planar::{PlanarDisturbance, PlanarInitialState, PlanarParams};
use crate::rng::uniform_range;

/// Stream numbers of the per-drone spread. The planar drone uses the same streams for
/// the quantities it shares with the quadrotor (x and y of position, velocity and wind;
/// its θ is drawn on the roll stream).
mod stream {
    pub const MASS: u32 = 0;
    pub const INERTIA: u32 = 1;
    pub const THRUST_COEFF: u32 = 2;
    pub const TAU_UP: u32 = 3;
    pub const TAU_DOWN: u32 = 4;
    pub const ARM: u32 = 5;
    pub const POSITION: u32 = 6; // 6, 7, 8
    pub const VELOCITY: u32 = 9; // 9, 10, 11
    pub const ROLL: u32 = 12;
    pub const PITCH: u32 = 13;
    pub const YAW: u32 = 14;
    pub const WIND: u32 = 15; // 15, 16, 17
}

/// The per-drone spread of one sweep.
pub(super) struct Spread<'a> {
    spec: &'a SweepSpec,
    /// Nominal quadrotor.
    nominal: QuadParams,
    /// Nominal planar drone (the preset's if the sweep is not planar).
    planar: PlanarParams,
    /// Nominal start position (m).
    start: [f32; 3],
    seed: u64,
}

impl<'a> Spread<'a> {
    /// The spread of `spec` around the nominal vehicle and start, drawn with `seed`.
    pub(super) fn new(spec: &'a SweepSpec, planar: PlanarParams, start: [f32; 3], seed: u64) -> Self {
        Spread { spec, nominal: spec.params(), planar, start, seed }
    }

    /// The nominal quadrotor.
    pub(super) fn nominal(&self) -> QuadParams {
        self.nominal
    }

    /// `U(−half, half)` on `stream` for drone `key` (exactly 0 when `half` is 0).
    fn u(&self, key: u32, stream: u32, half: f32) -> f32 {
        if half > 0.0 {
            uniform_range(self.seed, key, 0, stream, -half, half)
        } else {
            0.0
        }
    }

    /// Drone `key`'s quadrotor parameters.
    pub(super) fn params(&self, key: u32) -> QuadParams {
        let r = &self.spec.randomize;
        let mut p = self.nominal;
        p.mass *= 1.0 + self.u(key, stream::MASS, r.mass);
        let si = 1.0 + self.u(key, stream::INERTIA, r.inertia);
        p.inertia = p.inertia.map(|j| j * si);
        p.thrust_coeff *= 1.0 + self.u(key, stream::THRUST_COEFF, r.thrust_coeff);
        p.tau_up *= 1.0 + self.u(key, stream::TAU_UP, r.rotor_tau);
        p.tau_down *= 1.0 + self.u(key, stream::TAU_DOWN, r.rotor_tau);
        let arm = 1.0 + self.u(key, stream::ARM, r.arm_length);
        for rotor in &mut p.rotors {
            rotor.position = rotor.position.map(|x| x * arm);
        }
        p
    }

    /// Drone `key`'s planar parameters: mass, inertia, arm and rotor time constants
    /// spread as the quadrotor's.
    pub(super) fn planar_params(&self, key: u32) -> PlanarParams {
        let r = &self.spec.randomize;
        let mut p = self.planar;
        p.mass *= 1.0 + self.u(key, stream::MASS, r.mass);
        p.inertia *= 1.0 + self.u(key, stream::INERTIA, r.inertia);
        p.tau_up *= 1.0 + self.u(key, stream::TAU_UP, r.rotor_tau);
        p.tau_down *= 1.0 + self.u(key, stream::TAU_DOWN, r.rotor_tau);
        p.arm *= 1.0 + self.u(key, stream::ARM, r.arm_length);
        p
    }

    /// Drone `key`'s quadrotor start: position, velocity, roll, pitch and yaw.
    pub(super) fn initial(&self, key: u32) -> InitialState {
        let r = &self.spec.randomize;
        let u = |s: u32, half: f32| self.u(key, s, half);
        InitialState {
            position: std::array::from_fn(|k| self.start[k] + u(stream::POSITION + k as u32, r.position[k])),
            velocity: std::array::from_fn(|k| u(stream::VELOCITY + k as u32, r.velocity[k])),
            attitude: euler_zyx(u(stream::ROLL, r.tilt), u(stream::PITCH, r.tilt), u(stream::YAW, r.yaw)),
            omega: [0.0; 3],
        }
    }

    /// Drone `key`'s planar start: x and y of position and velocity, θ spread by
    /// `randomize.tilt`.
    pub(super) fn planar_initial(&self, key: u32) -> PlanarInitialState {
        let r = &self.spec.randomize;
        let u = |s: u32, half: f32| self.u(key, s, half);
        PlanarInitialState {
            position: std::array::from_fn(|k| self.start[k] + u(stream::POSITION + k as u32, r.position[k])),
            velocity: std::array::from_fn(|k| u(stream::VELOCITY + k as u32, r.velocity[k])),
            theta: u(stream::ROLL, r.tilt),
            omega: 0.0,
        }
    }

    /// Drone `key`'s constant wind force: `disturbance.wind` plus its spread.
    pub(super) fn wind(&self, key: u32) -> Disturbance {
        Disturbance { force: self.wind_force(key), torque: [0.0; 3] }
    }

    /// Drone `key`'s planar constant wind force (x and y).
    pub(super) fn planar_wind(&self, key: u32) -> PlanarDisturbance {
        let f = self.wind_force(key);
        PlanarDisturbance { force: [f[0], f[1]], torque: 0.0 }
    }

    fn wind_force(&self, key: u32) -> [f32; 3] {
        let (r, d) = (&self.spec.randomize, &self.spec.disturbance);
        std::array::from_fn(|k| d.wind[k] + self.u(key, stream::WIND + k as u32, r.wind[k]))
    }
}

/// The quaternion `[x, y, z, w]` of `R_z(ψ) R_y(θ) R_x(φ)`.
fn euler_zyx(roll: f32, pitch: f32, yaw: f32) -> [f32; 4] {
    let (sx, cx) = (0.5 * roll as f64).sin_cos();
    let (sy, cy) = (0.5 * pitch as f64).sin_cos();
    let (sz, cz) = (0.5 * yaw as f64).sin_cos();
    [
        (sx * cy * cz - cx * sy * sz) as f32,
        (cx * sy * cz + sx * cy * sz) as f32,
        (cx * cy * sz - sx * sy * cz) as f32,
        (cx * cy * cz + sx * sy * sz) as f32,
    ]
}
