//! One physics step of one drone (or one [`Lanes`](crate::math::Lanes) of 16), in the
//! order both backends run:
//! reference → controller (every `ctrl_decimation` steps) → allocation → rotor lag →
//! wrench (with random gust and impulses) → integration → metrics and status. Pure
//! math; the CPU backend loops it (sampling the trajectory and drawing the noise), the
//! WGSL twin is `step_drone` in `shaders/`.

use crate::batch::{FeedForward, Metrics, QuadState, SimConfig, Status};
use crate::control::lqr::{lqr_control, LqrGain};
use crate::control::{cascaded_control, rate_control, FeedForwardTerms, Gains, Reference};
use crate::math::{array_fn, Real, Vec3};
use crate::model::{integrate, rotor_lag, speed_from_thrust, thrust_from_speed, DroneModel, Integrator, Wrench};
use crate::trajectory::TrajSample;

/// The batch-wide settings of a step, in the form the step reads them.
#[derive(Clone, Copy, Debug)]
#[repr(C)] // one layout over `Lanes` and over the CPU backend's register types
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
    /// 1 if the reference's acceleration is fed forward, else 0.
    pub ff_acc: R,
    /// 1 if the reference's jerk, snap and yaw derivatives are fed forward, else 0.
    pub ff_high: R,
    /// True if the gust process runs.
    pub gust: bool,
    /// Gust decay per step `a = e^{−dt/τ}`.
    pub gust_a: R,
    /// Gust innovation scale per axis `σ √(1 − a²)` (N).
    pub gust_b: [R; 3],
    /// True if random impulses are drawn.
    pub impulses: bool,
    /// Probability of an impulse in one step, `rate · dt`.
    pub impulse_p: R,
    /// Force of a unit-normal impulse component held over one step, `σ_J / dt` (N).
    pub impulse_force: R,
    /// Torque of a unit-normal impulse component held over one step (N·m).
    pub impulse_torque: R,
}

impl<R: Real> StepConstants<R> {
    /// The constants of `config`.
    pub fn new(config: &SimConfig) -> Self {
        let d = config.disturbance;
        let dt = config.dt as f64;
        let a = if d.has_gust() { (-dt / d.gust_tau as f64).exp() } else { 0.0 };
        StepConstants {
            dt: R::splat(config.dt as f64),
            dt_ctrl: R::splat(config.dt_ctrl() as f64),
            integrator: config.integrator,
            settle_band: R::splat(config.settle_band as f64),
            ground_z: R::splat(config.ground_z.map_or(f64::NEG_INFINITY, |z| z as f64)),
            max_position_sq: R::splat(config.max_position as f64 * config.max_position as f64),
            max_rate: R::splat(config.max_rate as f64),
            ff_acc: R::splat(if config.feedforward == FeedForward::Off { 0.0 } else { 1.0 }),
            ff_high: R::splat(if config.feedforward == FeedForward::Full { 1.0 } else { 0.0 }),
            gust: d.has_gust(),
            gust_a: R::splat(a),
            gust_b: d.gust_std.map(|s| R::splat(s as f64 * (1.0 - a * a).sqrt())),
            impulses: d.has_impulses(),
            impulse_p: R::splat(d.impulse_rate as f64 * dt),
            impulse_force: R::splat(d.impulse_force_std as f64 / dt),
            impulse_torque: R::splat(d.impulse_torque_std as f64 / dt),
        }
    }
}

pub use crate::rng::streams;

/// The standard-normal (and uniform) draws one step of one drone uses, drawn by the
/// backend from [`crate::rng`] with the streams named in [`streams`].
#[derive(Clone, Copy, Debug, PartialEq)]
#[repr(C)] // one layout over `Lanes` and over the CPU backend's register types
pub struct StepNoise<R> {
    /// Gust innovations per world axis (standard normal).
    pub gust: [R; 3],
    /// 1 if an impulse hits in this step, else 0.
    pub impulse_on: R,
    /// Force-impulse components, world frame (standard normal).
    pub impulse_force: [R; 3],
    /// Torque-impulse components, body frame (standard normal).
    pub impulse_torque: [R; 3],
}

impl<R: Real> StepNoise<R> {
    /// No noise (what a batch without random disturbances passes).
    #[inline(always)]
    pub fn zero() -> Self {
        StepNoise {
            gust: [R::zero(); 3],
            impulse_on: R::zero(),
            impulse_force: [R::zero(); 3],
            impulse_torque: [R::zero(); 3],
        }
    }
}

/// The reference a trajectory sample gives: position through snap, and yaw with its
/// rate and acceleration where the trajectory prescribes yaw (`has_yaw`), else the
/// setpoint's yaw (`fallback`) held with zero rates.
#[inline(always)]
pub fn trajectory_reference<R: Real>(
    s: &TrajSample<R>,
    has_yaw: R::Mask,
    fallback: &Reference<R>,
    yaw_cs: Option<(R, R)>,
) -> Reference<R> {
    let (yc, ys) = match yaw_cs {
        Some((c, sn)) => (R::select(has_yaw, c, fallback.yaw_cos_half), R::select(has_yaw, sn, fallback.yaw_sin_half)),
        None => (fallback.yaw_cos_half, fallback.yaw_sin_half),
    };
    Reference {
        pos: s.pos,
        vel: s.vel,
        acc: s.acc,
        yaw_cos_half: yc,
        yaw_sin_half: ys,
        jerk: s.jerk,
        snap: s.snap,
        yaw_rate: R::select(has_yaw, s.yaw_rate, R::zero()),
        yaw_acc: R::select(has_yaw, s.yaw_acc, R::zero()),
    }
}

/// `reference` with the feed-forward terms that `k` switches off set to zero.
#[inline(always)]
pub fn apply_feedforward<R: Real>(reference: &Reference<R>, k: &StepConstants<R>) -> Reference<R> {
    Reference {
        acc: array_fn(R::zero(), |a| reference.acc[a] * k.ff_acc),
        jerk: array_fn(R::zero(), |a| reference.jerk[a] * k.ff_high),
        snap: array_fn(R::zero(), |a| reference.snap[a] * k.ff_high),
        yaw_rate: reference.yaw_rate * k.ff_high,
        yaw_acc: reference.yaw_acc * k.ff_high,
        ..*reference
    }
}

/// The controller of a batch with the gains it reads for this drone (or lane group).
#[derive(Clone, Copy, Debug)]
pub enum Controller<'a, R> {
    /// Cascaded position/attitude control.
    Cascaded(&'a Gains<R>),
    /// LQR about hover, with the flat reference's inputs as feed-forward.
    Lqr(&'a LqrGain<R>),
    /// Rotor commands held as set by the host.
    Direct,
    /// Body-rate loop tracking the collective thrust and body rates packed in the
    /// reference ([`rate_control`]).
    Rate(&'a Gains<R>),
}

/// What the controller of a drone (or lane group) reads of the reference it tracks: the
/// reference with the feed-forward terms the batch switches off set to zero
/// ([`apply_feedforward`]) for the cascaded and LQR controllers, as given for the rate
/// controller (whose command it packs), and the cascaded controller's terms that the
/// group needs. Built when the reference changes (once per call for a setpoint, on each
/// control step along a trajectory), not at every step.
#[derive(Clone, Copy, Debug)]
pub struct ControlReference<R: Real> {
    /// The reference as the controller reads it.
    pub reference: Reference<R>,
    /// The terms of [`cascaded_control`] some drone of the group needs.
    pub terms: FeedForwardTerms,
}

impl<R: Real> ControlReference<R> {
    /// What `controller` reads of `reference` under the batch settings `k`.
    #[inline(always)]
    pub fn new(reference: &Reference<R>, controller: &Controller<'_, R>, k: &StepConstants<R>) -> Self {
        let reference = match controller {
            Controller::Cascaded(_) | Controller::Lqr(_) => apply_feedforward(reference, k),
            Controller::Rate(_) | Controller::Direct => *reference,
        };
        ControlReference { terms: FeedForwardTerms::of(&reference), reference }
    }
}

/// Advances one drone (or one lane group) by one step.
///
/// `status` holds the [`Status`] code as a real number (0 = running). A drone that is not
/// running is left untouched. `reference` is what the controller tracks at the start of
/// the step, as it reads it ([`ControlReference`]: `terms` are its
/// [`FeedForwardTerms::of`]), `target_after` the reference position at its end (for the metrics);
/// `run_controller` is true on control steps; `time_after` is the simulated time at the
/// end of this step (s).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
pub fn step_drone<R: Real>(
    state: &mut QuadState<R>,
    metrics: &mut Metrics<R>,
    status: &mut R,
    model: &DroneModel<R>,
    controller: Controller<'_, R>,
    reference: &Reference<R>,
    terms: FeedForwardTerms,
    target_after: [R; 3],
    noise: &StepNoise<R>,
    k: &StepConstants<R>,
    run_controller: bool,
    time_after: R,
) {
    let body = state.body();
    let mut next = *state;
    let mut m = *metrics;
    let mut command_finite = R::mask_splat(true);

    // 1–3. Reference (setpoint or trajectory sample, as the controller reads it:
    // `ControlReference`), controller and allocation, on control steps.
    let output = match controller {
        _ if !run_controller => None,
        Controller::Cascaded(gains) => {
            let pos_int = Vec3::from_array(state.pos_int);
            Some(cascaded_control(&body, reference, terms, gains, model, pos_int, k.dt_ctrl, k.ff_acc))
        }
        Controller::Lqr(gain) => Some(lqr_control(&body, reference, gain, model, k.ff_acc)),
        Controller::Rate(gains) => Some(rate_control(&body, reference, gains, model, Vec3::from_array(state.pos_int))),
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
    let mut wrench =
        Wrench { thrust, torque: Vec3::from_array(torque), force: Vec3::new(R::zero(), R::zero(), R::zero()) };
    // Random disturbances: the gust force held over the step (then advanced by its exact
    // discretization), and an impulse spread over this one step.
    if k.gust {
        wrench.force = Vec3::from_array(state.gust);
        crate::unroll!(3, |i| next.gust[i] = k.gust_a * state.gust[i] + k.gust_b[i] * noise.gust[i]);
    }
    if k.impulses {
        let f = noise.impulse_on * k.impulse_force;
        let t = noise.impulse_on * k.impulse_torque;
        let (force, torque) =
            (Vec3::from_array(noise.impulse_force).scale(f), Vec3::from_array(noise.impulse_torque).scale(t));
        wrench = Wrench { thrust: wrench.thrust, torque: wrench.torque + torque, force: wrench.force + force };
    }

    // 6. Integration (drag and the constant disturbance are inside the derivative).
    let new_body = integrate(&body, &wrench, model, k.dt, k.integrator);
    next.set_body(&new_body);

    // 7. Metrics and status.
    let err = (new_body.pos - Vec3::from_array(target_after)).norm();
    let t_sq = thrusts[0] * thrusts[0] + thrusts[1] * thrusts[1] + thrusts[2] * thrusts[2] + thrusts[3] * thrusts[3];
    let w = new_body.omega;
    let q = new_body.quat;
    // The bounds below hold only for finite positions and body rates (the bounds are
    // finite, and a comparison with NaN is false), so the finite checks cover the rest.
    let finite = command_finite & new_body.vel.norm_sq().is_finite() & q.norm_sq().is_finite();
    let in_bounds = new_body.pos.norm_sq().lt(k.max_position_sq)
        & w.x.abs().lt(k.max_rate)
        & w.y.abs().lt(k.max_rate)
        & w.z.abs().lt(k.max_rate);
    let end = StepEnd { err, err_sq: err * err, effort: t_sq, finite, in_bounds, height: new_body.pos.z };
    let keep_new_state = finish_step(metrics, m, status, &end, k, time_after);
    state.select_from(keep_new_state, &next);
}

/// What the end of a step reads from a vehicle's new state: the position error against
/// the reference at the end of the step, its square, `Σ T_i²` of the actual thrusts,
/// whether the state and command are finite and within the divergence bounds, and the
/// height compared with the ground.
#[derive(Clone, Copy, Debug)]
pub struct StepEnd<R: Real> {
    /// Position error ‖p − p_ref‖ (m).
    pub err: R,
    /// Its square (m²), as the vehicle computed it.
    pub err_sq: R,
    /// `Σ T_i²` of the actual rotor thrusts (N²).
    pub effort: R,
    /// State and command finite.
    pub finite: R::Mask,
    /// ‖p‖² and the body rates within [`StepConstants`]' bounds.
    pub in_bounds: R::Mask,
    /// Height along the world's vertical axis (m), compared with `ground_z`.
    pub height: R,
}

/// The end of every vehicle's step: accumulates the metrics of a running drone into `m`
/// (time, `∫‖e‖²dt`, max error, effort, settle time), sets the status (diverged: not
/// finite or out of bounds; crashed: below the ground), keeps `m` in `metrics` and the
/// new status where the drone was running and did not diverge, and returns that mask: the
/// drones whose new state the caller keeps (a drone that fails keeps its last good state;
/// a frozen one keeps all).
#[inline(always)]
pub fn finish_step<R: Real>(
    metrics: &mut Metrics<R>,
    mut m: Metrics<R>,
    status: &mut R,
    end: &StepEnd<R>,
    k: &StepConstants<R>,
    time_after: R,
) -> R::Mask {
    let running = status.lt(R::splat(0.5));
    m.active_time[0] += k.dt;
    m.err_sq_int[0] += end.err_sq * k.dt;
    m.err_max[0] = m.err_max[0].max(end.err);
    m.effort[0] += end.effort * k.dt;
    m.settle_time[0] = R::select(end.err.gt(k.settle_band), time_after, m.settle_time[0]);

    let diverged = !(end.finite & end.in_bounds);
    let crashed = end.height.lt(k.ground_z) & !diverged;
    let new_status = R::select(
        diverged,
        R::splat(Status::Diverged as u32 as f64),
        R::select(crashed, R::splat(Status::Crashed as u32 as f64), *status),
    );
    let keep_new_state = running & !diverged;
    metrics.select_from(keep_new_state, &m);
    *status = R::select(running, new_status, *status);
    keep_new_state
}
