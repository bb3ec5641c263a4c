//! The per-drone passes of an env step on the host: apply the actions (clip, map to a
//! command written in place into the batch), and evaluate the drones that ran
//! (observation row, reward, end reason). Each drone's work reads only its own rows, so a
//! pass runs in tasks of [`TASK_DRONES`] drones on the calling thread first, with the
//! pool's other threads joining for a large batch; the results do not depend on the
//! thread count or the order.

use super::core::{target_at, Env};
use super::observe::{self, EndReason, ViewColumns, VIEW_LANES};
use super::vehicle::{EnvVehicle, MAX_ACTION_DIM};
use crate::batch::{of_drone, Status};
use crate::cpu::chunks::SharedMut;
use crate::cpu::pool::caller_first;
use crate::error::Result;

/// Drones per task of a pass.
const TASK_DRONES: usize = 256;

/// From this many drones a pass is shared with the pool's other threads.
const PARALLEL_DRONES: usize = 2048;

/// Runs `work(start..end)` over `0..n` in tasks of [`TASK_DRONES`] drones.
fn for_each_task(n: usize, work: impl Fn(std::ops::Range<usize>) + Sync) {
    caller_first(n.div_ceil(TASK_DRONES), n >= PARALLEL_DRONES, |c| {
        let start = c * TASK_DRONES;
        work(start..(start + TASK_DRONES).min(n));
    });
}

impl<V: EnvVehicle> Env<V> {
    /// Clips and maps the actions of the drones that run, holds the others, and writes
    /// the commands (or the rotor thrusts) into the batch.
    pub(super) fn apply_actions(&mut self, actions: &[f32]) -> Result<()> {
        let (n, a) = (self.num_envs(), self.action_dim());
        let direct = V::rotor_actions(&self.config);
        // Rotor thrusts per drone in the scratch: none when a controller runs.
        let r = if direct { V::ROTORS } else { 0 };
        let (commands, models): (&mut [V::Command], &[V::Model]) = match direct {
            true => (&mut [], V::models(&self.sim.batch().constants)),
            false => V::commands_in_place(&mut self.sim),
        };
        let (config, common, trajectory) = (&self.config, &self.common, &self.trajectory);
        let (targets, ep_steps, ended, previous) = (&self.targets, &self.ep_steps, &self.ended, &self.previous);
        let applied = SharedMut::new(&mut self.actions);
        let thrusts = SharedMut::new(&mut self.thrusts);
        let outcomes = SharedMut::new(&mut self.outcomes);
        let commands = SharedMut::new(commands);
        for_each_task(n, |range| {
            let len = range.len();
            // SAFETY: each task takes the rows of its own drones `range` of every array,
            // and `for_each_task` hands each range to one task once.
            let (applied, thrusts, outcomes, commands) = unsafe {
                (
                    applied.range(range.start * a, len * a),
                    thrusts.range(range.start * r, len * r),
                    outcomes.range(range.start, len),
                    commands.range(range.start, len),
                )
            };
            for (j, i) in range.enumerate() {
                let row = &actions[i * a..(i + 1) * a];
                let model = of_drone(models, i);
                let applied = &mut applied[j * a..(j + 1) * a];
                let thrusts = &mut thrusts[j * r..(j + 1) * r];
                outcomes[j] = (0.0, EndReason::None);
                if ended[i] {
                    // Held: its previous action stays what it was.
                    applied.copy_from_slice(&previous[i * a..(i + 1) * a]);
                    thrusts.fill(V::hover_thrust(model));
                    continue;
                }
                if !row.iter().all(|x| x.is_finite()) {
                    outcomes[j].1 = EndReason::InvalidAction;
                    applied.fill(0.0);
                    thrusts.fill(V::hover_thrust(model));
                    continue;
                }
                for (dst, &x) in applied.iter_mut().zip(row) {
                    *dst = x.clamp(-1.0, 1.0);
                }
                // The mapping below reads the clipped action from a local, clipped again:
                // read back from `applied`, elements stored one at a time were loaded in
                // pairs, which the store buffer cannot forward (and a copy of the local
                // into `applied` is a call to `memmove`).
                let clipped: [f32; MAX_ACTION_DIM] =
                    std::array::from_fn(|k| row.get(k).map_or(0.0, |x| x.clamp(-1.0, 1.0)));
                let clipped = &clipped[..a];
                if direct {
                    for (t, &x) in thrusts.iter_mut().zip(clipped) {
                        *t = V::rotor_thrust(x, model);
                    }
                } else {
                    let target = target_at(common, trajectory, targets, i, ep_steps[i]).0;
                    commands[j] = V::command(config, clipped, model, target);
                }
            }
        });
        for i in 0..n {
            if self.outcomes[i].1 == EndReason::InvalidAction {
                self.sim.hold_drone(i)?;
            }
        }
        if direct {
            self.sim.set_rotor_thrusts(&self.thrusts)?;
        }
        Ok(())
    }

    /// Observation rows, rewards and end reasons of the drones that ran; the held ones
    /// are settled in [`Env::finish`](super::core::Env). A task reads its drones' views
    /// in blocks of [`VIEW_LANES`] ([`EnvVehicle::view_columns`]) and takes the norms of
    /// the reward a block at a time.
    pub(super) fn evaluate(&mut self, obs: &mut [f32]) {
        let (n, d, a) = (self.num_envs(), self.obs_dim(), self.action_dim());
        let cos_max_tilt = observe::cos_max_tilt(&self.common);
        let mut outcomes = std::mem::take(&mut self.outcomes);
        let this = &*self;
        let (rows, shared_outcomes) = (SharedMut::new(obs), SharedMut::new(&mut outcomes));
        for_each_task(n, |range| {
            let len = range.len();
            // SAFETY: as in `apply_actions`: each task takes its own drones' rows.
            let (rows, outcomes) =
                unsafe { (rows.range(range.start * d, len * d), shared_outcomes.range(range.start, len)) };
            let mut views = ViewColumns::default();
            // The targets' positions and velocities per axis and lane (each component
            // stored on its own: a target assembled as a tuple on the stack was read back
            // in loads the store buffer could not forward).
            let (mut t_pos, mut t_vel) = ([[0.0; VIEW_LANES]; 3], [[0.0; VIEW_LANES]; 3]);
            // Errors of position and velocity against the targets, per axis and lane.
            let (mut e, mut v_err) = ([[0.0; VIEW_LANES]; 3], [[0.0; VIEW_LANES]; 3]);
            for block in (range.start..range.end).step_by(VIEW_LANES) {
                let lanes = VIEW_LANES.min(range.end - block);
                V::view_columns(&this.config, &this.sim, block, lanes, &mut views);
                for j in 0..lanes {
                    let i = block + j;
                    if !this.ended[i] {
                        let (p, v) = this.target_at(i, this.ep_steps[i] + 1);
                        for k in 0..3 {
                            (t_pos[k][j], t_vel[k][j]) = (p[k], v[k]);
                        }
                    }
                }
                for k in 0..3 {
                    for j in 0..VIEW_LANES {
                        e[k][j] = views.pos[k][j] - t_pos[k][j];
                        v_err[k][j] = views.vel[k][j] - t_vel[k][j];
                    }
                }
                let norms = [observe::lane_norms(&e), observe::lane_norms(&v_err), observe::lane_norms(&views.rates)];
                for j in 0..lanes {
                    let i = block + j;
                    if this.ended[i] {
                        continue;
                    }
                    let target = [t_pos[0][j], t_pos[1][j], t_pos[2][j]];
                    let applied = &this.actions[i * a..(i + 1) * a];
                    let view = views.get(j, applied);
                    let steps = this.ep_steps[i] + 1;
                    let at = i - range.start;
                    let mut reason = outcomes[at].1;
                    if reason == EndReason::None {
                        reason = match this.sim.status(i) {
                            Status::Crashed => EndReason::Crashed,
                            Status::Diverged => EndReason::Diverged,
                            _ => observe::check_limits(&this.common, cos_max_tilt, view.pos, view.cos_tilt),
                        };
                    }
                    if reason == EndReason::None && steps >= this.common.max_episode_steps {
                        reason = EndReason::TimeLimit;
                    }
                    let before = &this.previous[i * a..(i + 1) * a];
                    let w = &this.common.reward;
                    let norms = std::array::from_fn(|k| norms[k][j]);
                    let r = observe::reward(w, norms, applied, before, reason.terminated());
                    outcomes[at] = (if r.is_finite() { r } else { -w.crash }, reason);
                    this.write_view_row(i, steps, &view, target, &mut rows[at * d..(at + 1) * d]);
                }
            }
        });
        self.outcomes = outcomes;
    }
}
