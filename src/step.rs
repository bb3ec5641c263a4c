//! One physics step of one drone (or one [`Lanes`](crate::math::Lanes) of 16), in the
//! order DESIGN.md fixes for both backends:
//! reference → controller (every `ctrl_decimation` steps) → allocation → rotor lag →
//! wrench → integration → metrics and status. Pure math; the CPU backend loops it, the
//! WGSL twin is `step_drone` in `shaders/`.

use crate::batch::{Metrics, QuadState, SimConfig, Status};
use crate::control::lqr::{lqr_control, LqrGain};
use crate::control::{cascaded_control, Gains, Reference};
use crate::math::{Real, Vec3};
use crate::model::{integrate, rotor_lag, speed_from_thrust, thrust_from_speed, DroneModel, Integrator, Wrench};

/// The batch-wide settings of a step, in the form the step reads them.
#[derive(Clone, Copy, Debug)]
pub struct StepConstants<R> {
    /// Physics time step (s).
    pub dt: R,
    /// Control period (s).
    pub dt_ctrl: R,
    /// Integrator.
    pub integrator: Integrator,
    /// Settle band (m).
    pub settle_band: R,
    /// Ground height (m); −∞ when disabled.
    pub ground_z: R,
    /// Divergence bound on ‖p‖² (m²).
    pub max_position_sq: R,
    /// Divergence bound on |ω| per axis (rad/s).
    pub max_rate: R,
}

impl<R: Real> StepConstants<R> {
    /// The constants of `config`.
    pub fn new(config: &SimConfig) -> Self {
        StepConstants {
            dt: R::splat(config.dt as f64),
            dt_ctrl: R::splat(config.dt_ctrl() as f64),
            integrator: config.integrator,
            settle_band: R::splat(config.settle_band as f64),
            ground_z: R::splat(config.ground_z.map_or(f64::NEG_INFINITY, |z| z as f64)),
            max_position_sq: R::splat(config.max_position as f64 * config.max_position as f64),
            max_rate: R::splat(config.max_rate as f64),
        }
    }
}

/// The controller of a batch with the gains it reads for this drone (or lane group).
#[derive(Clone, Copy, Debug)]
pub enum Controller<'a, R> {
    /// Cascaded position/attitude control.
    Cascaded(&'a Gains<R>),
    /// LQR about hover.
    Lqr(&'a LqrGain<R>),
    /// Rotor commands held as set by the host.
    Direct,
}

/// Advances one drone (or one lane group) by one step.
///
/// `status` holds the [`Status`] code as a real number (0 = running). A drone that is not
/// running is left untouched. `run_controller` is true on control steps; `time_after`
/// is the simulated time at the end of this step (s).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn step_drone<R: Real>(
    state: &mut QuadState<R>,
    metrics: &mut Metrics<R>,
    status: &mut R,
    model: &DroneModel<R>,
    controller: Controller<'_, R>,
    reference: &Reference<R>,
    k: &StepConstants<R>,
    run_controller: bool,
    time_after: R,
) {
    let running = status.lt(R::splat(0.5));
    let body = state.body();
    let mut next = *state;
    let mut m = *metrics;
    let mut command_finite = R::mask_splat(true);

    // 1–3. Reference (a setpoint here), controller and allocation, on control steps.
    let output = match controller {
        _ if !run_controller => None,
        Controller::Cascaded(gains) => {
            Some(cascaded_control(&body, reference, gains, model, Vec3::from_array(state.pos_int), k.dt_ctrl))
        }
        Controller::Lqr(gain) => Some(lqr_control(&body, reference, gain, model)),
        Controller::Direct => None,
    };
    if let Some(out) = output {
        crate::unroll!(4, |i| next.rotor_cmd[i] = speed_from_thrust(model.inv_k_f, out.thrusts[i]));
        next.pos_int = out.pos_int.to_array();
        m.sat_time[0] += R::select(out.saturated, k.dt_ctrl, R::zero());
        command_finite = out.finite;
    }

    // 4. Rotor lag toward the commanded speeds, then 5. the wrench of the actual thrusts.
    let mut thrusts = [R::zero(); 4];
    crate::unroll!(4, |i| {
        next.rotor_speed[i] = rotor_lag(state.rotor_speed[i], next.rotor_cmd[i], model.lag_up, model.lag_down);
        thrusts[i] = thrust_from_speed(model.k_f, next.rotor_speed[i]);
    });
    let (thrust, torque) = model.wrench_from_thrusts(thrusts);
    let wrench = Wrench { thrust, torque: Vec3::from_array(torque) };

    // 6. Integration (drag and the constant disturbance are inside the derivative).
    let new_body = integrate(&body, &wrench, model, k.dt, k.integrator);
    next.set_body(&new_body);

    // 7. Metrics and status.
    let err = (new_body.pos - Vec3::from_array(reference.pos)).norm();
    m.active_time[0] += k.dt;
    m.err_sq_int[0] += err * err * k.dt;
    m.err_max[0] = m.err_max[0].max(err);
    let t_sq = thrusts[0] * thrusts[0] + thrusts[1] * thrusts[1] + thrusts[2] * thrusts[2] + thrusts[3] * thrusts[3];
    m.effort[0] += t_sq * k.dt;
    m.settle_time[0] = R::select(err.gt(k.settle_band), time_after, m.settle_time[0]);

    let w = new_body.omega;
    let q = new_body.quat;
    let finite = command_finite
        & new_body.pos.norm_sq().is_finite()
        & new_body.vel.norm_sq().is_finite()
        & (q.norm_sq() + w.norm_sq()).is_finite();
    let in_bounds = new_body.pos.norm_sq().lt(k.max_position_sq)
        & w.x.abs().lt(k.max_rate)
        & w.y.abs().lt(k.max_rate)
        & w.z.abs().lt(k.max_rate);
    let diverged = !(finite & in_bounds);
    let crashed = new_body.pos.z.lt(k.ground_z) & !diverged;
    let new_status = R::select(
        diverged,
        R::splat(Status::Diverged as u32 as f64),
        R::select(crashed, R::splat(Status::Crashed as u32 as f64), *status),
    );

    // A drone that fails this step keeps its last good state; a frozen one keeps all.
    let keep_new_state = running & !diverged;
    state.select_from(keep_new_state, &next);
    metrics.select_from(keep_new_state, &m);
    *status = R::select(running, new_status, *status);
}
