//! One physics step of one planar drone (or one `Lanes` of 16), in the quadrotor's order:
//! reference (given) → controller (on control steps, held in between) → allocation →
//! rotor lag → wrench (with random gust and impulses) → integration → metrics and
//! status. Pure math, the twin of [`crate::step::step_drone`], reusing its
//! [`StepConstants`], its [`StepNoise`] and the batch's [`Metrics`].

use super::{
    planar_control, planar_integrate, planar_rate_control, PlanarGains, PlanarModel, PlanarReference, PlanarState,
};
use crate::batch::Metrics;
use crate::math::Real;
use crate::model::rotor_lag;
use crate::step::{finish_step, StepConstants, StepEnd, StepNoise};

/// The controller of a planar batch with the gains it reads for this drone (or lanes).
#[derive(Clone, Copy, Debug)]
pub enum PlanarController<'a, R> {
    /// The flatness-based cascaded controller ([`planar_control`]).
    Cascaded(&'a PlanarGains<R>),
    /// The pitch-rate loop ([`planar_rate_control`]) tracking the collective thrust and
    /// pitch rate packed in the reference.
    Rate(&'a PlanarGains<R>),
    /// Rotor thrust commands held as set by the host (`thrust_cmd`).
    Direct,
}

/// `reference` with the feed-forward terms that `k` switches off set to zero: `acc` times
/// `k.ff_acc`, `jerk` and `snap` times `k.ff_high` (both 0 or 1).
#[inline(always)]
pub fn apply_planar_feedforward<R: Real>(reference: &PlanarReference<R>, k: &StepConstants<R>) -> PlanarReference<R> {
    PlanarReference {
        pos: reference.pos,
        vel: reference.vel,
        acc: [reference.acc[0] * k.ff_acc, reference.acc[1] * k.ff_acc],
        jerk: [reference.jerk[0] * k.ff_high, reference.jerk[1] * k.ff_high],
        snap: [reference.snap[0] * k.ff_high, reference.snap[1] * k.ff_high],
    }
}

/// Advances one planar drone (or one lane group) by one step.
///
/// `status` holds the [`Status`](crate::batch::Status) code as a real number (0 = running); a drone that is not
/// running is left untouched. `reference` is what the controller tracks at the start of
/// the step, `target_after` the reference position at its end (for the metrics);
/// `run_controller` is true on control steps; `time_after` is the simulated time at the
/// end of this step (s). From [`StepConstants`], `ground_z` is the ground height along
/// world **y** for the planar drone, `max_position_sq` bounds `‖p‖²`, `max_rate` bounds
/// `|ω|`, and `ff_acc` / `ff_high` switch the acceleration / jerk-and-snap feed-forward
/// (as [`crate::step::apply_feedforward`] does for the quadrotor).
///
/// Random disturbances, as the quadrotor's restricted to the plane: the gust force
/// `state.gust` (world x, y) is held over the step and then advanced by its exact
/// discretization `g⁺ = a g + b_k ξ_k` with `a = k.gust_a`, `b = k.gust_b[0]` for x and
/// `k.gust_b[1]` for y (`gust_std[0]`, `gust_std[1]`; `gust_std[2]` is not used), `ξ` =
/// `noise.gust[0..2]`; an impulse (`noise.impulse_on`) adds the force
/// `k.impulse_force · noise.impulse_force[0..2]` (world x, y) and the torque
/// `k.impulse_torque · noise.impulse_torque[0]` about the plane normal, over this one
/// step. Both act as additions to the model's constant disturbance (`ext_force`,
/// `ext_torque`) for the step; the other noise components are not read.
///
/// Rotor lag: the planar model has no rotor-speed constant, so the exactly discretized
/// first-order lag ([`rotor_lag`]) acts on each rotor's thrust:
/// `T⁺ = T_c + (T − T_c) e^{−dt/τ}`, `τ_up` when `T_c > T`, else `τ_down`.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn planar_step<R: Real>(
    state: &mut PlanarState<R>,
    metrics: &mut Metrics<R>,
    status: &mut R,
    model: &PlanarModel<R>,
    controller: PlanarController<'_, R>,
    reference: &PlanarReference<R>,
    target_after: [R; 2],
    noise: &StepNoise<R>,
    k: &StepConstants<R>,
    run_controller: bool,
    time_after: R,
) {
    let body = state.body();
    let mut next = *state;
    let mut m = *metrics;
    let mut command_finite = R::mask_splat(true);

    // 1–3. Reference (minus the feed-forward terms that are off), controller and
    // allocation (clamped thrust commands), on control steps.
    let out = match (run_controller, controller) {
        (true, PlanarController::Cascaded(gains)) => {
            let r = apply_planar_feedforward(reference, k);
            Some(planar_control(&body, &r, gains, model, state.pos_int, k.dt_ctrl))
        }
        (true, PlanarController::Rate(gains)) => {
            Some(planar_rate_control(&body, reference, gains, model, state.pos_int))
        }
        _ => None,
    };
    if let Some(out) = out {
        next.thrust_cmd = out.thrusts;
        next.pos_int = out.pos_int;
        m.sat_time[0] += R::select(out.saturated, k.dt_ctrl, R::zero());
        command_finite = out.finite;
    }
    command_finite = command_finite & next.thrust_cmd[0].is_finite() & next.thrust_cmd[1].is_finite();

    // 4. Rotor lag toward the commanded thrusts, then 5. the wrench of the actual thrusts.
    // A command set by the host (direct control) is clamped here too; the controller's
    // already is.
    let cmd0 = next.thrust_cmd[0].clamp(model.thrust_min, model.thrust_max);
    let cmd1 = next.thrust_cmd[1].clamp(model.thrust_min, model.thrust_max);
    next.thrust[0] = rotor_lag(state.thrust[0], cmd0, model.lag_up, model.lag_down);
    next.thrust[1] = rotor_lag(state.thrust[1], cmd1, model.lag_up, model.lag_down);
    let wrench = model.wrench_from_thrusts(next.thrust);
    // Random disturbances: the gust force held over the step (then advanced by its exact
    // discretization), and an impulse spread over this one step, added to the constant
    // disturbance for this step.
    let mut step_model = *model;
    if k.gust {
        step_model.ext_force = [model.ext_force[0] + state.gust[0], model.ext_force[1] + state.gust[1]];
        next.gust = [
            k.gust_a * state.gust[0] + k.gust_b[0] * noise.gust[0],
            k.gust_a * state.gust[1] + k.gust_b[1] * noise.gust[1],
        ];
    }
    if k.impulses {
        let f = noise.impulse_on * k.impulse_force;
        let t = noise.impulse_on * k.impulse_torque;
        step_model.ext_force = [
            step_model.ext_force[0] + noise.impulse_force[0] * f,
            step_model.ext_force[1] + noise.impulse_force[1] * f,
        ];
        step_model.ext_torque = model.ext_torque + noise.impulse_torque[0] * t;
    }

    // 6. Integration (drag and the constant and random disturbances are inside the
    // derivative).
    let new_body = planar_integrate(&body, &wrench, &step_model, k.dt, k.integrator);
    next.set_body(&new_body);

    // 7. Metrics and status.
    let ex = new_body.pos[0] - target_after[0];
    let ey = new_body.pos[1] - target_after[1];
    let err_sq = ex * ex + ey * ey;
    let err = err_sq.sqrt();
    let effort = next.thrust[0] * next.thrust[0] + next.thrust[1] * next.thrust[1];
    let [px, py] = new_body.pos;
    let [vx, vy] = new_body.vel;
    let pos_sq = px * px + py * py;
    let finite = command_finite
        & pos_sq.is_finite()
        & (vx * vx + vy * vy).is_finite()
        & (new_body.theta * new_body.theta + new_body.omega * new_body.omega).is_finite();
    let in_bounds = pos_sq.lt(k.max_position_sq) & new_body.omega.abs().lt(k.max_rate);
    let end = StepEnd { err, err_sq, effort, finite, in_bounds, height: py };
    let keep_new_state = finish_step(metrics, m, status, &end, k, time_after);
    state.select_from(keep_new_state, &next);
}
