//! Helpers shared by the test modules.
#![allow(dead_code)]

pub mod planar;
pub mod planar_batch;
pub mod sweep;

use quadbatch::rng::uniform_range;
use quadbatch::{Gains, InitialState, PerDrone, Preset, QuadParams, Setpoint, SimBuilder};

/// A batch of `n` drones of `preset` with per-drone randomized mass, inertia, thrust
/// coefficient and rotor time constants (±15 %), gains (±20 %), start positions (±1 m)
/// and yaw setpoints (±1 rad), all from the counter-based generator keyed by `seed`.
pub fn randomized(preset: Preset, n: usize, seed: u64) -> SimBuilder {
    let u = |i: usize, stream: u32, lo: f32, hi: f32| uniform_range(seed, i as u32, 0, stream, lo, hi);
    let base = preset.params();
    let params: Vec<QuadParams> = (0..n)
        .map(|i| {
            let mut p = base;
            p.mass *= u(i, 0, 0.85, 1.15);
            let s = u(i, 1, 0.85, 1.15);
            p.inertia = [p.inertia[0] * s, p.inertia[1] * s * u(i, 2, 0.97, 1.03), p.inertia[2] * s];
            p.thrust_coeff *= u(i, 3, 0.9, 1.1);
            p.tau_up *= u(i, 4, 0.85, 1.15);
            p.tau_down *= u(i, 5, 0.85, 1.15);
            p
        })
        .collect();
    let g0 = preset.gains();
    let gains: Vec<Gains> = (0..n)
        .map(|i| {
            let s = |k: u32| u(i, 10 + k, 0.8, 1.2);
            Gains {
                kp_pos: g0.kp_pos.map(|g| g * s(0)),
                kd_pos: g0.kd_pos.map(|g| g * s(1)),
                ki_pos: g0.ki_pos,
                i_limit: g0.i_limit,
                kp_att: g0.kp_att.map(|g| g * s(2)),
                kd_att: g0.kd_att.map(|g| g * s(3)),
            }
        })
        .collect();
    let initial: Vec<InitialState> = (0..n)
        .map(|i| InitialState::at([u(i, 20, -1.0, 1.0), u(i, 21, -1.0, 1.0), 1.0 + u(i, 22, -1.0, 1.0)]))
        .collect();
    let setpoints: Vec<Setpoint> = (0..n).map(|i| Setpoint::at([0.0, 0.0, 1.0], u(i, 23, -1.0, 1.0))).collect();
    SimBuilder::new(n)
        .params(PerDrone::each(params))
        .gains(PerDrone::each(gains))
        .initial(PerDrone::each(initial))
        .setpoints(PerDrone::each(setpoints))
}

/// Yaw (rad) of a quaternion `[x, y, z, w]`.
pub fn yaw_of(q: [f32; 4]) -> f64 {
    let [x, y, z, w] = q.map(|c| c as f64);
    (2.0 * (w * z + x * y)).atan2(1.0 - 2.0 * (y * y + z * z))
}

/// Wraps an angle to (−π, π].
pub fn wrap(a: f64) -> f64 {
    let t = std::f64::consts::TAU;
    let r = a.rem_euclid(t);
    if r > std::f64::consts::PI {
        r - t
    } else {
        r
    }
}

/// Runs the `quadbatch` binary with `args`: exit code, stdout, stderr.
pub fn quadbatch(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadbatch")).args(args).output().expect("run quadbatch");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}
