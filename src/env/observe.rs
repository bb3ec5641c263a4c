//! What every vehicle's observation row is made of and how it is written
//! ([`ObsLayout`], [`DroneView`], [`write_row`]), the reward terms and the termination
//! checks — all read from the host copy of the state, the way `docs/env.md` writes them.
//! The vehicle says which columns it has (its [`ObsSpec`]) and fills a [`DroneView`].

use super::config::{Common, ObsNoise, RewardConfig};
use super::episode::streams;
use crate::rng;
use std::ops::Range;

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

/// The columns a vehicle's observation has, from which [`ObsLayout::new`] lays them out:
/// position error and velocity per axis, the attitude columns, the rates, then the
/// optional groups.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsSpec {
    /// The position axes (`["x", "y", "z"]`, or `["x", "y"]` in the plane).
    pub axes: &'static [&'static str],
    /// Names of the attitude columns.
    pub attitude: Vec<String>,
    /// Names of the rate columns.
    pub rates: &'static [&'static str],
    /// Action components (the previous action's columns), if it is observed.
    pub previous_action: Option<usize>,
    /// Rotors (the rotor speeds' columns), if they are observed.
    pub rotor_speeds: Option<usize>,
    /// Look-ahead targets.
    pub lookahead: u32,
}

/// Where each group of observation columns sits.
#[derive(Clone, Debug, PartialEq)]
pub struct ObsLayout {
    /// Columns per drone.
    pub dim: usize,
    /// Position axes: the position error is columns `0..dims`, the velocity
    /// `dims..2 dims`.
    pub dims: usize,
    /// The attitude columns.
    pub attitude: Range<usize>,
    /// The rate columns.
    pub rates: Range<usize>,
    /// The previous action's columns, if present.
    pub previous_action: Option<Range<usize>>,
    /// The rotor speeds' columns, if present.
    pub rotor_speeds: Option<Range<usize>>,
    /// First look-ahead column and the number of targets (`dims` columns each).
    pub lookahead: (usize, usize),
    /// One name per column.
    pub names: Vec<String>,
}

impl ObsLayout {
    /// The layout of `spec`.
    pub fn new(spec: &ObsSpec) -> Self {
        let mut names: Vec<String> = Vec::new();
        let group = |names: &mut Vec<String>, new: &mut dyn Iterator<Item = String>| -> Range<usize> {
            let at = names.len();
            names.extend(new);
            at..names.len()
        };
        group(&mut names, &mut spec.axes.iter().map(|a| format!("e{a}")));
        group(&mut names, &mut spec.axes.iter().map(|a| format!("v{a}")));
        let attitude = group(&mut names, &mut spec.attitude.iter().cloned());
        let rates = group(&mut names, &mut spec.rates.iter().map(|s| s.to_string()));
        let previous_action = spec.previous_action.map(|a| group(&mut names, &mut (0..a).map(|k| format!("a{k}"))));
        let rotor_speeds = spec.rotor_speeds.map(|r| group(&mut names, &mut (0..r).map(|k| format!("n{k}"))));
        let look_at = names.len();
        for j in 1..=spec.lookahead {
            names.extend(spec.axes.iter().map(|a| format!("look{j}_{a}")));
        }
        ObsLayout {
            dim: names.len(),
            dims: spec.axes.len(),
            attitude,
            rates,
            previous_action,
            rotor_speeds,
            lookahead: (look_at, spec.lookahead as usize),
            names,
        }
    }

    /// Lower and upper bound of every column: attitude (while its noise is off),
    /// previous action and rotor speeds are bounded, the rest unbounded.
    pub fn bounds(&self, noise: &ObsNoise) -> (Vec<f32>, Vec<f32>) {
        let mut lo = vec![f32::NEG_INFINITY; self.dim];
        let mut hi = vec![f32::INFINITY; self.dim];
        let mut bound = |r: &Range<usize>, a: f32, b: f32| {
            lo[r.clone()].fill(a);
            hi[r.clone()].fill(b);
        };
        if noise.attitude == 0.0 {
            bound(&self.attitude, -1.0, 1.0);
        }
        if let Some(r) = &self.previous_action {
            bound(r, -1.0, 1.0);
        }
        if let Some(r) = &self.rotor_speeds {
            bound(r, 0.0, 1.0);
        }
        (lo, hi)
    }
}

/// What one drone's row is computed from (host state at the end of the step). Vectors
/// hold the vehicle's axes first and zeros after (the planar drone: `x, y`, and its
/// pitch rate as the one rate).
#[derive(Clone, Copy, Debug)]
pub struct DroneView<'a> {
    /// Position (m).
    pub pos: [f32; 3],
    /// Velocity (m/s).
    pub vel: [f32; 3],
    /// The attitude columns (the layout's count of them), each in `[−1, 1]`.
    pub attitude: [f32; 9],
    /// Body rates (rad/s).
    pub rates: [f32; 3],
    /// Cosine of the tilt of the thrust axis from the vertical.
    pub cos_tilt: f32,
    /// Rotor speeds over their maximum.
    pub rotor_speeds: [f32; 4],
    /// The action applied in the last step (zero after a reset).
    pub previous_action: &'a [f32],
}

/// Drones per block of [`ViewColumns`]: the evaluation pass reads the views of this many
/// consecutive drones at once, so that a vehicle can compute them a component at a time
/// over the block (in vector registers) instead of a drone at a time.
pub const VIEW_LANES: usize = 16;

/// The views ([`DroneView`]) of up to [`VIEW_LANES`] consecutive drones, in columns:
/// lane `j` of every component is drone `start + j` of the block.
#[derive(Clone, Copy, Debug, Default)]
pub struct ViewColumns {
    /// Position (m), per axis.
    pub pos: [[f32; VIEW_LANES]; 3],
    /// Velocity (m/s), per axis.
    pub vel: [[f32; VIEW_LANES]; 3],
    /// The attitude columns.
    pub attitude: [[f32; VIEW_LANES]; 9],
    /// Body rates (rad/s).
    pub rates: [[f32; VIEW_LANES]; 3],
    /// Cosine of the tilt of the thrust axis from the vertical.
    pub cos_tilt: [f32; VIEW_LANES],
    /// Rotor speeds over their maximum.
    pub rotor_speeds: [[f32; VIEW_LANES]; 4],
}

impl ViewColumns {
    /// Stores `view` in lane `j`.
    pub fn set(&mut self, j: usize, view: &DroneView<'_>) {
        let lanes = |dst: &mut [[f32; VIEW_LANES]], src: &[f32]| {
            for (d, &v) in dst.iter_mut().zip(src) {
                d[j] = v;
            }
        };
        lanes(&mut self.pos, &view.pos);
        lanes(&mut self.vel, &view.vel);
        lanes(&mut self.attitude, &view.attitude);
        lanes(&mut self.rates, &view.rates);
        lanes(&mut self.rotor_speeds, &view.rotor_speeds);
        self.cos_tilt[j] = view.cos_tilt;
    }

    /// The view in lane `j`, with `previous_action` the action of its drone's last step.
    #[inline]
    pub fn get<'a>(&self, j: usize, previous_action: &'a [f32]) -> DroneView<'a> {
        DroneView {
            pos: std::array::from_fn(|k| self.pos[k][j]),
            vel: std::array::from_fn(|k| self.vel[k][j]),
            attitude: std::array::from_fn(|k| self.attitude[k][j]),
            rates: std::array::from_fn(|k| self.rates[k][j]),
            cos_tilt: self.cos_tilt[j],
            rotor_speeds: std::array::from_fn(|k| self.rotor_speeds[k][j]),
            previous_action,
        }
    }
}

/// `‖v‖` of every lane of the three components `v` (the same operations as a drone's
/// `sqrt(v₀² + v₁² + v₂²)`, a lane at a time in vector registers).
pub fn lane_norms(v: &[[f32; VIEW_LANES]; 3]) -> [f32; VIEW_LANES] {
    let mut out = [0.0; VIEW_LANES];
    for (j, o) in out.iter_mut().enumerate() {
        *o = (v[0][j] * v[0][j] + v[1][j] * v[1][j] + v[2][j] * v[2][j]).sqrt();
    }
    out
}

/// Writes drone `id`'s observation row for env step `env_step`: `target` is the task's
/// target now, `look` the look-ahead targets.
#[allow(clippy::too_many_arguments)]
pub fn write_row(
    row: &mut [f32],
    layout: &ObsLayout,
    noise: &ObsNoise,
    d: &DroneView<'_>,
    target: [f32; 3],
    look: impl Iterator<Item = [f32; 3]>,
    seed: u64,
    id: u32,
    env_step: u32,
) {
    let dims = layout.dims;
    for k in 0..dims {
        row[k] = d.pos[k] - target[k];
        row[dims + k] = d.vel[k];
    }
    for (k, c) in layout.attitude.clone().enumerate() {
        row[c] = d.attitude[k];
    }
    for (k, c) in layout.rates.clone().enumerate() {
        row[c] = d.rates[k];
    }
    if let Some(r) = &layout.previous_action {
        row[r.clone()].copy_from_slice(d.previous_action);
    }
    if let Some(r) = &layout.rotor_speeds {
        for (k, c) in r.clone().enumerate() {
            row[c] = d.rotor_speeds[k].clamp(0.0, 1.0);
        }
    }
    let (at, count) = layout.lookahead;
    for (j, p) in look.take(count).enumerate() {
        for k in 0..dims {
            row[at + dims * j + k] = p[k] - d.pos[k];
        }
    }
    if noise.position > 0.0 || noise.velocity > 0.0 || noise.attitude > 0.0 || noise.rates > 0.0 {
        let groups = [
            (0..dims, noise.position),
            (dims..2 * dims, noise.velocity),
            (layout.attitude.clone(), noise.attitude),
            (layout.rates.clone(), noise.rates),
        ];
        for (columns, sigma) in groups {
            if sigma > 0.0 {
                for c in columns {
                    row[c] += sigma * rng::normal(seed, id, env_step, streams::OBS_NOISE + c as u32);
                }
            }
        }
    }
}

/// The built-in shaped reward of one transition (see [`RewardConfig`]), from the norms
/// of the position error, the velocity error and the body rates (`‖e‖`, `‖v_err‖`,
/// `‖ω‖`, each `sqrt(v₀² + v₁² + v₂²)`, e.g. from [`lane_norms`]); `a` and `a_prev` are
/// this and the previous action.
#[inline]
pub fn reward(w: &RewardConfig, norms: [f32; 3], a: &[f32], a_prev: &[f32], terminated: bool) -> f32 {
    let a_sq: f32 = a.iter().map(|x| x * x).sum();
    let da_sq: f32 = a.iter().zip(a_prev).map(|(x, y)| (x - y) * (x - y)).sum();
    w.alive
        - w.position * norms[0]
        - w.velocity * norms[1]
        - w.rates * norms[2]
        - w.action * a_sq
        - w.action_rate * da_sq
        - if terminated { w.crash } else { 0.0 }
}

/// The cosine of the tilt limit that [`check_limits`] compares with: `cos(max_tilt)`, or
/// −∞ when the limit is off (`max_tilt` of π or more), which no tilt is below.
pub fn cos_max_tilt(c: &Common) -> f32 {
    match c.max_tilt < std::f32::consts::PI {
        true => c.max_tilt.cos(),
        false => f32::NEG_INFINITY,
    }
}

/// The termination checks on the host state: out of the box about `reset.target` on any
/// of the vehicle's axes, or tilted beyond the limit (`cos_max_tilt` from
/// [`cos_max_tilt`], computed once per step).
pub fn check_limits(c: &Common, cos_max_tilt: f32, pos: [f32; 3], cos_tilt: f32) -> EndReason {
    if (0..c.dims).any(|k| (pos[k] - c.target[k]).abs() > c.bounds[k]) {
        return EndReason::OutOfBounds;
    }
    if cos_tilt < cos_max_tilt {
        return EndReason::Tilted;
    }
    EndReason::None
}
