//! Helpers of the planar-drone model tests: the ideal preset, f64 models, one drone
//! flown with `planar_step`, closed-form reference trajectories.

use quadbatch::batch::{Metrics, SimConfig};
use quadbatch::math::Real;
use quadbatch::model::Integrator;
use quadbatch::planar::{
    flat_to_state, planar_step, PlanarController, PlanarDisturbance, PlanarGains, PlanarModel, PlanarParams,
    PlanarPreset, PlanarReference, PlanarState,
};
use quadbatch::step::{StepConstants, StepNoise};
use quadbatch::Error;
use std::f64::consts::{PI, TAU};

/// The preset with instant rotors and no drag: free fall, spin and hover have closed forms.
pub fn ideal() -> PlanarParams {
    PlanarParams { tau_up: 0.0, tau_down: 0.0, drag: [0.0; 2], ..PlanarPreset::Crazyflie.params() }
}

pub fn model(params: &PlanarParams, dt: f32) -> PlanarModel {
    PlanarModel::new(params, &PlanarDisturbance::default(), dt, "params").unwrap()
}

/// A `PlanarModel<f64>` built from the parameters in f64 (not rounded through f32), for
/// comparisons at f64 precision.
pub fn model64(p: &PlanarParams, dist: &PlanarDisturbance, dt: f64) -> PlanarModel<f64> {
    let lag = |tau: f32| if tau > 0.0 { (-dt / tau as f64).exp() } else { 0.0 };
    PlanarModel {
        mass: p.mass as f64,
        inv_mass: 1.0 / p.mass as f64,
        inertia: p.inertia as f64,
        inv_inertia: 1.0 / p.inertia as f64,
        arm: p.arm as f64,
        inv_two_arm: 0.5 / p.arm as f64,
        drag: p.drag.map(|d| d as f64),
        thrust_min: p.thrust_min as f64,
        thrust_max: p.thrust_max as f64,
        lag_up: lag(p.tau_up),
        lag_down: lag(p.tau_down),
        ext_force: dist.force.map(|f| f as f64),
        ext_torque: dist.torque as f64,
    }
}

pub fn zero_metrics<R: Real>() -> Metrics<R> {
    Metrics::zeros(1).map(|_| R::zero())
}

pub fn wrap(a: f64) -> f64 {
    a - TAU * ((a - PI) / TAU).ceil()
}

pub fn ref64(r: PlanarReference<f32>) -> PlanarReference<f64> {
    let c = |v: [f32; 2]| v.map(|x| x as f64);
    PlanarReference { pos: c(r.pos), vel: c(r.vel), acc: c(r.acc), jerk: c(r.jerk), snap: c(r.snap) }
}

pub fn cast_ref<R: Real>(r: &PlanarReference<f64>) -> PlanarReference<R> {
    let c = |v: [f64; 2]| v.map(R::splat);
    PlanarReference { pos: c(r.pos), vel: c(r.vel), acc: c(r.acc), jerk: c(r.jerk), snap: c(r.snap) }
}

pub fn cast_state<R: Real>(s: &PlanarState<f32>) -> PlanarState<R> {
    s.map(|&x| R::splat(x as f64))
}

/// One drone flown with `planar_step` for `steps` steps; `reference(t)` is sampled at the
/// start of each step, `observe(t_after, state)` sees every new state.
#[allow(clippy::too_many_arguments)]
pub fn fly<R: Real>(
    state: &mut PlanarState<R>,
    metrics: &mut Metrics<R>,
    status: &mut R,
    model: &PlanarModel<R>,
    gains: Option<&PlanarGains<R>>,
    config: &SimConfig,
    steps: u64,
    reference: &Trajectory<'_>,
    observe: &mut dyn FnMut(f64, &PlanarState<R>),
) {
    let k = StepConstants::<R>::new(config);
    let dt = config.dt as f64;
    for i in 0..steps {
        let (t, t_after) = (i as f64 * dt, (i + 1) as f64 * dt);
        let r = cast_ref::<R>(&reference(t));
        let target = reference(t_after).pos.map(R::splat);
        let controller = gains.map_or(PlanarController::Direct, PlanarController::Cascaded);
        let run = i % config.ctrl_decimation as u64 == 0;
        planar_step(
            state,
            metrics,
            status,
            model,
            controller,
            &r,
            target,
            &StepNoise::zero(),
            &k,
            run,
            R::splat(t_after),
        );
        observe(t_after, state);
    }
}

pub fn config(dt: f32, integrator: Integrator) -> SimConfig {
    SimConfig { dt, integrator, ..SimConfig::default() }
}

// A smooth flat trajectory with closed-form derivatives: a sum of sines per axis.
// p_k(t) = Σ A sin(w t + φ) + offset.
pub const SINES: [[(f64, f64, f64); 2]; 2] = [[(0.8, 1.3, 0.0), (0.3, 2.9, 0.4)], [(0.5, 1.7, 1.0), (0.2, 3.1, -0.6)]];

pub fn sines(t: f64) -> PlanarReference<f64> {
    let mut d = [[0.0f64; 2]; 5];
    for axis in 0..2 {
        for &(a, w, phi) in &SINES[axis] {
            let x = w * t + phi;
            let (s, c) = x.sin_cos();
            d[0][axis] += a * s;
            d[1][axis] += a * w * c;
            d[2][axis] -= a * w * w * s;
            d[3][axis] -= a * w.powi(3) * c;
            d[4][axis] += a * w.powi(4) * s;
        }
    }
    d[0][1] += 1.0;
    PlanarReference { pos: d[0], vel: d[1], acc: d[2], jerk: d[3], snap: d[4] }
}

/// The figure-8 `x = A sin(w t)`, `y = y0 + B sin(2 w t)`.
pub const FIG8: (f64, f64, f64, f64) = (1.0, 0.5, TAU / 5.0, 1.0); // A (m), B (m), w (rad/s), y0 (m)

pub fn figure8(t: f64) -> PlanarReference<f64> {
    let (a, b, w, y0) = FIG8;
    let (sx, cx) = (w * t).sin_cos();
    let (sy, cy) = (2.0 * w * t).sin_cos();
    let w2 = 2.0 * w;
    PlanarReference {
        pos: [a * sx, y0 + b * sy],
        vel: [a * w * cx, b * w2 * cy],
        acc: [-a * w * w * sx, -b * w2 * w2 * sy],
        jerk: [-a * w.powi(3) * cx, -b * w2.powi(3) * cy],
        snap: [a * w.powi(4) * sx, b * w2.powi(4) * sy],
    }
}

/// A drone on the trajectory at `t = 0`: the flat state, both rotors at the thrust the
/// flatness map asks for (split by the torque).
pub fn state_on(flat: &PlanarReference<f64>, p: &PlanarParams) -> PlanarState<f32> {
    let fs = flat_to_state(flat, p.mass as f64, p.inertia as f64).unwrap();
    let d = p.arm as f64;
    let t = [0.5 * (fs.thrust - fs.torque / d), 0.5 * (fs.thrust + fs.torque / d)].map(|x| x as f32);
    PlanarState {
        pos: fs.body.pos.map(|x| x as f32),
        vel: fs.body.vel.map(|x| x as f32),
        theta: [fs.body.theta as f32],
        omega: [fs.body.omega as f32],
        thrust: t,
        thrust_cmd: t,
        pos_int: [0.0; 2],
        gust: [0.0; 2],
    }
}

/// A flat-output trajectory: time (s) → sample.
pub type Trajectory<'a> = dyn Fn(f64) -> PlanarReference<f64> + 'a;

pub fn invalid_field(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } => field,
        other => panic!("expected InvalidValue, got {other}"),
    }
}
