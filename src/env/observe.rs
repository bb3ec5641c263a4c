//! The observation layout (version [`OBS_LAYOUT_VERSION`](super::config::OBS_LAYOUT_VERSION)),
//! one drone's observation row, its reward terms and its termination checks — all read
//! from the host copy of the state, the way `docs/env.md` writes them.

use super::config::{AttitudeObs, EnvConfig, ObsConfig, RewardConfig};
use super::episode::streams;
use crate::rng;

/// Why an episode ended (`reason` in [`StepResult`](super::StepResult)).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
#[repr(u8)]
pub enum EndReason {
    /// Still running.
    None = 0,
    /// Went below the ground (terminated).
    Crashed = 1,
    /// The physics diverged: a non-finite state or command, or beyond the divergence
    /// bounds (terminated).
    Diverged = 2,
    /// Left the termination box (terminated).
    OutOfBounds = 3,
    /// Tilted beyond `termination.max_tilt` (terminated).
    Tilted = 4,
    /// A non-finite action (terminated; the drone was held, the others ran).
    InvalidAction = 5,
    /// Reached `max_episode_steps` (truncated).
    TimeLimit = 6,
}

impl EndReason {
    /// Terminated (as opposed to truncated or running).
    pub fn terminated(self) -> bool {
        !matches!(self, EndReason::None | EndReason::TimeLimit)
    }

    /// Name, e.g. for logs.
    pub fn name(self) -> &'static str {
        match self {
            EndReason::None => "none",
            EndReason::Crashed => "crashed",
            EndReason::Diverged => "diverged",
            EndReason::OutOfBounds => "out-of-bounds",
            EndReason::Tilted => "tilted",
            EndReason::InvalidAction => "invalid-action",
            EndReason::TimeLimit => "time-limit",
        }
    }
}

/// Where each group of observation columns sits.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsLayout {
    /// Columns per drone.
    pub dim: usize,
    /// Attitude columns (9 or 4), starting at column 6.
    pub attitude: usize,
    /// First body-rate column.
    pub rates: usize,
    /// First previous-action column, if present.
    pub previous_action: Option<usize>,
    /// Action components per drone.
    pub action_dim: usize,
    /// First rotor-speed column, if present.
    pub rotor_speeds: Option<usize>,
    /// First look-ahead column and the number of targets.
    pub lookahead: (usize, usize),
    /// One name per column.
    pub names: Vec<String>,
}

impl ObsLayout {
    /// The layout of `o` with `action_dim` action components.
    pub fn new(o: &ObsConfig, action_dim: usize) -> Self {
        let mut names: Vec<String> = ["ex", "ey", "ez", "vx", "vy", "vz"].iter().map(|s| s.to_string()).collect();
        let attitude = match o.attitude {
            AttitudeObs::Matrix => {
                names.extend((0..9).map(|k| format!("R{}{}", k / 3, k % 3)));
                9
            }
            AttitudeObs::Quaternion => {
                names.extend(["qx", "qy", "qz", "qw"].iter().map(|s| s.to_string()));
                4
            }
        };
        let rates = names.len();
        names.extend(["wx", "wy", "wz"].iter().map(|s| s.to_string()));
        let previous_action = o.previous_action.then(|| {
            let at = names.len();
            names.extend((0..action_dim).map(|k| format!("a{k}")));
            at
        });
        let rotor_speeds = o.rotor_speeds.then(|| {
            let at = names.len();
            names.extend((0..4).map(|k| format!("n{k}")));
            at
        });
        let look_at = names.len();
        for j in 1..=o.lookahead {
            names.extend(["x", "y", "z"].iter().map(|a| format!("look{j}_{a}")));
        }
        ObsLayout {
            dim: names.len(),
            attitude,
            rates,
            previous_action,
            action_dim,
            rotor_speeds,
            lookahead: (look_at, o.lookahead as usize),
            names,
        }
    }

    /// Lower and upper bound of every column: attitude, previous action and rotor speeds
    /// are bounded (while their noise is off), the rest unbounded.
    pub fn bounds(&self, o: &ObsConfig) -> (Vec<f32>, Vec<f32>) {
        let mut lo = vec![f32::NEG_INFINITY; self.dim];
        let mut hi = vec![f32::INFINITY; self.dim];
        if o.noise.attitude == 0.0 {
            lo[6..6 + self.attitude].fill(-1.0);
            hi[6..6 + self.attitude].fill(1.0);
        }
        if let Some(at) = self.previous_action {
            lo[at..at + self.action_dim].fill(-1.0);
            hi[at..at + self.action_dim].fill(1.0);
        }
        if let Some(at) = self.rotor_speeds {
            lo[at..at + 4].fill(0.0);
            hi[at..at + 4].fill(1.0);
        }
        (lo, hi)
    }
}

/// What one drone's row is computed from (host state at the end of the step).
#[derive(Clone, Copy, Debug)]
pub struct DroneView<'a> {
    /// Position (m).
    pub pos: [f32; 3],
    /// Velocity (m/s).
    pub vel: [f32; 3],
    /// Quaternion `[x, y, z, w]`.
    pub quat: [f32; 4],
    /// Body rates (rad/s).
    pub omega: [f32; 3],
    /// Rotor speeds over their maximum.
    pub rotor_speeds: [f32; 4],
    /// The action applied in the last step (zero after a reset).
    pub previous_action: &'a [f32],
}

/// Writes drone `id`'s observation row for env step `env_step`: `target` is the task's
/// target now, `look` the look-ahead targets.
#[allow(clippy::too_many_arguments)]
pub fn write_row(
    row: &mut [f32],
    layout: &ObsLayout,
    o: &ObsConfig,
    d: &DroneView<'_>,
    target: [f32; 3],
    look: impl Iterator<Item = [f32; 3]>,
    seed: u64,
    id: u32,
    env_step: u32,
) {
    for k in 0..3 {
        row[k] = d.pos[k] - target[k];
        row[3 + k] = d.vel[k];
        row[layout.rates + k] = d.omega[k];
    }
    let [x, y, z, w] = d.quat;
    match o.attitude {
        AttitudeObs::Matrix => {
            let m = crate::math::Quat::new(x, y, z, w).to_matrix();
            for (k, v) in m.iter().flatten().enumerate() {
                row[6 + k] = v.clamp(-1.0, 1.0);
            }
        }
        AttitudeObs::Quaternion => {
            // q and −q are the same attitude: w ≥ 0 makes the observation unique.
            let s = if w < 0.0 { -1.0 } else { 1.0 };
            for (k, v) in [x, y, z, w].iter().enumerate() {
                row[6 + k] = (s * v).clamp(-1.0, 1.0);
            }
        }
    }
    if let Some(at) = layout.previous_action {
        row[at..at + d.previous_action.len()].copy_from_slice(d.previous_action);
    }
    if let Some(at) = layout.rotor_speeds {
        for k in 0..4 {
            row[at + k] = d.rotor_speeds[k].clamp(0.0, 1.0);
        }
    }
    let (at, count) = layout.lookahead;
    for (j, p) in look.take(count).enumerate() {
        for k in 0..3 {
            row[at + 3 * j + k] = p[k] - d.pos[k];
        }
    }
    let n = &o.noise;
    if n.position > 0.0 || n.velocity > 0.0 || n.attitude > 0.0 || n.rates > 0.0 {
        let groups =
            [(0, 3, n.position), (3, 3, n.velocity), (6, layout.attitude, n.attitude), (layout.rates, 3, n.rates)];
        for (start, len, sigma) in groups {
            if sigma > 0.0 {
                for (c, x) in row.iter_mut().enumerate().skip(start).take(len) {
                    *x += sigma * rng::normal(seed, id, env_step, streams::OBS_NOISE + c as u32);
                }
            }
        }
    }
}

/// The built-in shaped reward of one transition (see [`RewardConfig`]): `e` the
/// position error, `v_err` the velocity error, `omega` the body rates, `a` and `a_prev`
/// this and the previous action.
pub fn reward(
    w: &RewardConfig,
    e: [f32; 3],
    v_err: [f32; 3],
    omega: [f32; 3],
    a: &[f32],
    a_prev: &[f32],
    terminated: bool,
) -> f32 {
    let norm = |v: [f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    let a_sq: f32 = a.iter().map(|x| x * x).sum();
    let da_sq: f32 = a.iter().zip(a_prev).map(|(x, y)| (x - y) * (x - y)).sum();
    w.alive
        - w.position * norm(e)
        - w.velocity * norm(v_err)
        - w.rates * norm(omega)
        - w.action * a_sq
        - w.action_rate * da_sq
        - if terminated { w.crash } else { 0.0 }
}

/// The termination checks on the host state: out of the box about `reset.target`, or
/// tilted beyond the limit (`cos θ = (R e3)_z = 1 − 2 (x² + y²)`).
pub fn check_limits(config: &EnvConfig, pos: [f32; 3], quat: [f32; 4]) -> EndReason {
    let t = &config.termination;
    let c = config.reset.target;
    if (0..3).any(|k| (pos[k] - c[k]).abs() > t.bounds[k]) {
        return EndReason::OutOfBounds;
    }
    let cos_tilt = 1.0 - 2.0 * (quat[0] * quat[0] + quat[1] * quat[1]);
    if t.max_tilt < std::f32::consts::PI && cos_tilt < t.max_tilt.cos() {
        return EndReason::Tilted;
    }
    EndReason::None
}
