//! The planar drone (notes §1.2, §3.2): actuation, dynamics and integrators, the
//! flatness map, the flatness-based controller, the step, against closed forms, finite
//! differences and an independent f64 simulation written here.

use quadbatch::batch::{Metrics, SimConfig, Status};
use quadbatch::control::lqr::planar_linearization;
use quadbatch::math::{Lanes, Real, LANES};
use quadbatch::model::{Integrator, GRAVITY};
use quadbatch::planar::{
    actuation_inverse, actuation_matrix, body_axes, flat_to_state, planar_derivative, planar_integrate, planar_step,
    state_to_flat, PlanarBody, PlanarController, PlanarDisturbance, PlanarFlatState, PlanarGains, PlanarModel,
    PlanarParams, PlanarPreset, PlanarReference, PlanarState, PlanarWrench,
};
use quadbatch::rng::uniform_range;
use quadbatch::step::{StepConstants, StepNoise};
use quadbatch::trajectory::{min_snap, Boundary};
use quadbatch::Error;
use std::f64::consts::{PI, TAU};

// ---------------------------------------------------------------------------------------
// Helpers.

/// The preset with instant rotors and no drag: free fall, spin and hover have closed forms.
fn ideal() -> PlanarParams {
    PlanarParams { tau_up: 0.0, tau_down: 0.0, drag: [0.0; 2], ..PlanarPreset::Crazyflie.params() }
}

fn model(params: &PlanarParams, dt: f32) -> PlanarModel {
    PlanarModel::new(params, &PlanarDisturbance::default(), dt, "params").unwrap()
}

/// A `PlanarModel<f64>` built from the parameters in f64 (not rounded through f32), for
/// comparisons at f64 precision.
fn model64(p: &PlanarParams, dist: &PlanarDisturbance, dt: f64) -> PlanarModel<f64> {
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

fn zero_metrics<R: Real>() -> Metrics<R> {
    Metrics::zeros(1).map(|_| R::zero())
}

fn wrap(a: f64) -> f64 {
    a - TAU * ((a - PI) / TAU).ceil()
}

fn ref64(r: PlanarReference<f32>) -> PlanarReference<f64> {
    let c = |v: [f32; 2]| v.map(|x| x as f64);
    PlanarReference { pos: c(r.pos), vel: c(r.vel), acc: c(r.acc), jerk: c(r.jerk), snap: c(r.snap) }
}

fn cast_ref<R: Real>(r: &PlanarReference<f64>) -> PlanarReference<R> {
    let c = |v: [f64; 2]| v.map(R::splat);
    PlanarReference { pos: c(r.pos), vel: c(r.vel), acc: c(r.acc), jerk: c(r.jerk), snap: c(r.snap) }
}

fn cast_state<R: Real>(s: &PlanarState<f32>) -> PlanarState<R> {
    s.map(|&x| R::splat(x as f64))
}

/// One drone flown with `planar_step` for `steps` steps; `reference(t)` is sampled at the
/// start of each step, `observe(t_after, state)` sees every new state.
#[allow(clippy::too_many_arguments)]
fn fly<R: Real>(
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

fn config(dt: f32, integrator: Integrator) -> SimConfig {
    SimConfig { dt, integrator, ..SimConfig::default() }
}

// A smooth flat trajectory with closed-form derivatives: a sum of sines per axis.
// p_k(t) = Σ A sin(w t + φ) + offset.
const SINES: [[(f64, f64, f64); 2]; 2] = [[(0.8, 1.3, 0.0), (0.3, 2.9, 0.4)], [(0.5, 1.7, 1.0), (0.2, 3.1, -0.6)]];

fn sines(t: f64) -> PlanarReference<f64> {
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
const FIG8: (f64, f64, f64, f64) = (1.0, 0.5, TAU / 5.0, 1.0); // A (m), B (m), w (rad/s), y0 (m)

fn figure8(t: f64) -> PlanarReference<f64> {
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
fn state_on(flat: &PlanarReference<f64>, p: &PlanarParams) -> PlanarState<f32> {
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
type Trajectory<'a> = dyn Fn(f64) -> PlanarReference<f64> + 'a;

fn invalid_field(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } => field,
        other => panic!("expected InvalidValue, got {other}"),
    }
}

// ---------------------------------------------------------------------------------------
// Parameters and actuation.

#[test]
fn validation_names_the_field() {
    let p = PlanarPreset::Crazyflie.params();
    p.validate("p").unwrap();
    PlanarPreset::Crazyflie.gains().validate("g").unwrap();
    let cases: [(PlanarParams, &str); 7] = [
        (PlanarParams { mass: -0.03, ..p }, "p.mass"),
        (PlanarParams { inertia: 0.0, ..p }, "p.inertia"),
        (PlanarParams { arm: f32::NAN, ..p }, "p.arm"),
        (PlanarParams { thrust_max: 0.0, ..p }, "p.thrust_max"),
        (PlanarParams { thrust_min: 0.5, ..p }, "p.thrust_max"),
        (PlanarParams { tau_down: -1.0, ..p }, "p.tau_down"),
        (PlanarParams { drag: [0.0, f32::INFINITY], ..p }, "p.drag[1]"),
    ];
    for (bad, field) in cases {
        assert_eq!(invalid_field(bad.validate("p").unwrap_err()), field);
    }
    let g = PlanarPreset::Crazyflie.gains();
    assert_eq!(invalid_field(PlanarGains { kd_pos: [4.0, f32::NAN], ..g }.validate("g").unwrap_err()), "g.kd_pos[1]");
    assert_eq!(invalid_field(PlanarGains { kp_att: -1.0, ..g }.validate("g").unwrap_err()), "g.kp_att");
    let d = PlanarDisturbance { force: [f32::NAN, 0.0], torque: 0.0 };
    assert_eq!(invalid_field(PlanarModel::new(&p, &d, 0.002, "m").unwrap_err()), "m.disturbance.force[0]");
    assert_eq!(invalid_field(PlanarModel::new(&p, &PlanarDisturbance::default(), 0.0, "m").unwrap_err()), "config.dt");
    assert_eq!(
        invalid_field(PlanarReference { jerk: [0.0, f32::NAN], ..Default::default() }.validate("r").unwrap_err()),
        "r.jerk[1]"
    );
}

#[test]
fn actuation_is_the_cross_product_of_rotor_arms_and_thrusts() {
    let p = PlanarPreset::Crazyflie.params();
    let m = model64(&p, &PlanarDisturbance::default(), 0.002);
    let d = p.arm as f64;
    let (b, bi) = (actuation_matrix(d), actuation_inverse(d));
    for i in 0..2 {
        for j in 0..2 {
            let prod: f64 = (0..2).map(|k| b[i][k] * bi[k][j]).sum();
            assert!((prod - if i == j { 1.0 } else { 0.0 }).abs() < 1e-12, "B B⁻¹ [{i}][{j}] = {prod}");
        }
    }
    for i in 0..50 {
        let u = |s: u32, lo: f32, hi: f32| uniform_range(7, i, 0, s, lo, hi) as f64;
        let (theta, t1, t2) = (u(0, -3.0, 3.0), u(1, 0.0, 0.3), u(2, 0.0, 0.3));
        // Rotor i at s_i d x_b pushes with T_i y_b; torque = z of Σ r_i × F_i.
        let (x_b, y_b) = body_axes(theta);
        let cross = |r: [f64; 2], f: [f64; 2]| r[0] * f[1] - r[1] * f[0];
        let torque = cross(x_b.map(|c| -d * c), y_b.map(|c| t1 * c)) + cross(x_b.map(|c| d * c), y_b.map(|c| t2 * c));
        let w = m.wrench_from_thrusts([t1, t2]);
        assert!((w.thrust - (t1 + t2)).abs() < 1e-15);
        assert!((w.torque - torque).abs() < 1e-15, "τ {} vs r×F {torque}", w.torque);
        assert!((w.torque - (b[1][0] * t1 + b[1][1] * t2)).abs() < 1e-15);
        let back = m.thrusts_from_wrench(&w);
        assert!((back[0] - t1).abs() < 1e-14 && (back[1] - t2).abs() < 1e-14);
    }
    // In flight: rotor 2 stronger → counter-clockwise turn, body y tilts towards −x, so the
    // drone accelerates towards −x.
    let mut s = cast_state::<f64>(&PlanarState::at_rest([0.0, 1.0], 0.0, &ideal()));
    let hover = ideal().hover_thrust_per_rotor() as f64;
    s.thrust_cmd = [0.9 * hover, 1.1 * hover];
    let (mut metrics, mut status) = (zero_metrics::<f64>(), 0.0);
    let m = model64(&ideal(), &PlanarDisturbance::default(), 0.002);
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &m,
        None,
        &config(0.002, Integrator::Rk4),
        100,
        &|_| PlanarReference::default(),
        &mut |_, _| {},
    );
    assert!(
        s.omega[0] > 0.0 && s.theta[0] > 0.0 && s.vel[0] < 0.0,
        "ω {} θ {} vx {}",
        s.omega[0],
        s.theta[0],
        s.vel[0]
    );
}

// ---------------------------------------------------------------------------------------
// Dynamics and integrators: closed forms, finite differences, convergence order.

/// Hover must hold to this over 10 s (m), as for the quadrotor.
const HOVER_DRIFT_M: f64 = 1e-3;

#[test]
fn hover_equilibrium_holds_for_10_s_with_every_integrator() {
    let p = PlanarPreset::Crazyflie.params(); // with rotor lag and drag
    let gains = PlanarPreset::Crazyflie.gains();
    let p0 = [0.3, 1.5];
    for integrator in Integrator::ALL {
        // Closed loop, f32, the full step.
        let mut s = PlanarState::at_rest(p0, 0.0, &p);
        let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
        let r = ref64(PlanarReference::at(p0));
        fly(
            &mut s,
            &mut metrics,
            &mut status,
            &model(&p, 0.002),
            Some(&gains),
            &config(0.002, integrator),
            5000,
            &|_| r,
            &mut |_, _| {},
        );
        let drift = ((s.pos[0] - p0[0]) as f64).hypot((s.pos[1] - p0[1]) as f64);
        let speed = (s.vel[0] as f64).hypot(s.vel[1] as f64);
        assert!(drift < HOVER_DRIFT_M && speed < 1e-3, "{integrator:?}: drifted {drift} m, speed {speed} m/s");
        assert_eq!(status, 0.0);
        // Open loop, f64: T = m g, τ = 0 is an exact equilibrium.
        let m = model64(&p, &PlanarDisturbance::default(), 0.002);
        let mut b = PlanarBody { pos: [0.3, 1.5], vel: [0.0; 2], theta: 0.0, omega: 0.0 };
        let w = PlanarWrench { thrust: p.mass as f64 * GRAVITY, torque: 0.0 };
        for _ in 0..5000 {
            b = planar_integrate(&b, &w, &m, 0.002, integrator);
        }
        let drift = (b.pos[0] - 0.3).hypot(b.pos[1] - 1.5);
        assert!(drift < 1e-9 && b.theta == 0.0 && b.omega == 0.0, "{integrator:?}: open-loop drift {drift} m");
    }
}

#[test]
fn free_fall_matches_closed_form_for_every_integrator() {
    let (p0, v0, theta0, h, n) = ([1.0f64, 50.0], [0.5f64, 3.0], 0.7f64, 0.01f64, 200u32);
    let m = model64(&ideal(), &PlanarDisturbance::default(), h);
    for integrator in Integrator::ALL {
        let t = n as f64 * h;
        // RK4 is exact for a quadratic; explicit Euler lags by g h² n/2, semi-implicit
        // Euler leads by the same: y_n = y0 + v0 t − g h² n (n ∓ 1)/2.
        let fall = match integrator {
            Integrator::Rk4 => 0.5 * GRAVITY * t * t,
            Integrator::Euler => 0.5 * GRAVITY * h * h * n as f64 * (n as f64 - 1.0),
            Integrator::SemiImplicitEuler => 0.5 * GRAVITY * h * h * n as f64 * (n as f64 + 1.0),
        };
        let expect = [p0[0] + v0[0] * t, p0[1] + v0[1] * t - fall];
        // f64 through the integrator.
        let mut b = PlanarBody { pos: p0, vel: v0, theta: theta0, omega: 0.0 };
        for _ in 0..n {
            b = planar_integrate(&b, &PlanarWrench { thrust: 0.0, torque: 0.0 }, &m, h, integrator);
        }
        for k in 0..2 {
            assert!((b.pos[k] - expect[k]).abs() < 1e-9, "{integrator:?} f64 axis {k}: {} vs {}", b.pos[k], expect[k]);
        }
        assert!((b.vel[1] - (v0[1] - GRAVITY * t)).abs() < 1e-10 && b.theta == theta0);
        // f32 through the whole step, rotors off.
        let mut s = PlanarState {
            pos: p0.map(|x| x as f32),
            vel: v0.map(|x| x as f32),
            theta: [theta0 as f32],
            ..Default::default()
        };
        let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
        let cfg = SimConfig { max_position: 1e6, ..config(h as f32, integrator) };
        fly(
            &mut s,
            &mut metrics,
            &mut status,
            &model(&ideal(), h as f32),
            None,
            &cfg,
            n as u64,
            &|_| PlanarReference::default(),
            &mut |_, _| {},
        );
        for k in 0..2 {
            // f32 state: 200 additions of ~0.1 m to a ~50 m position, ~1e-5 m each.
            let err = (s.pos[k] as f64 - expect[k]).abs();
            assert!(err < 2e-3, "{integrator:?} f32 axis {k}: {} vs {} (err {err})", s.pos[k], expect[k]);
        }
    }
}

#[test]
fn torque_free_spin_conserves_omega_and_wraps_theta() {
    let m = model64(&ideal(), &PlanarDisturbance::default(), 0.002);
    let (omega0, theta0, h, n) = (7.0f64, -2.9f64, 0.002f64, 5000u32);
    for integrator in Integrator::ALL {
        // Equal rotor thrusts: τ = 0 while the thrust spins with the body.
        let mut b = PlanarBody { pos: [0.0, 0.0], vel: [0.0; 2], theta: theta0, omega: omega0 };
        let w = PlanarWrench { thrust: 0.2, torque: 0.0 };
        for i in 1..=n {
            b = planar_integrate(&b, &w, &m, h, integrator);
            assert_eq!(b.omega, omega0, "{integrator:?}: ω changed at step {i}");
            assert!((-PI..=PI).contains(&b.theta), "{integrator:?}: θ = {} not wrapped", b.theta);
        }
        let expect = wrap(theta0 + omega0 * n as f64 * h);
        assert!(wrap(b.theta - expect).abs() < 1e-9, "{integrator:?}: θ {} vs {expect}", b.theta);
        // The same spin through the f32 step (direct, equal thrusts).
        let p = ideal();
        let mut s =
            PlanarState { theta: [theta0 as f32], omega: [omega0 as f32], thrust_cmd: [0.1; 2], ..Default::default() };
        let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
        let cfg = SimConfig { max_position: 1e6, ..config(h as f32, integrator) };
        fly(
            &mut s,
            &mut metrics,
            &mut status,
            &model(&p, h as f32),
            None,
            &cfg,
            n as u64,
            &|_| PlanarReference::default(),
            &mut |_, _| {},
        );
        assert_eq!(s.omega[0], omega0 as f32);
        assert!(wrap(s.theta[0] as f64 - expect).abs() < 2e-3, "{integrator:?} f32: θ {} vs {expect}", s.theta[0]);
    }
}

#[test]
fn derivative_matches_an_independent_formula_and_the_hover_linearization() {
    let p = PlanarParams { drag: [0.02, 0.03], ..PlanarPreset::Crazyflie.params() };
    let dist = PlanarDisturbance { force: [0.01, -0.02], torque: 1e-5 };
    let m = model64(&p, &dist, 0.002);
    let (mass, j) = (p.mass as f64, p.inertia as f64);
    // Independent: rotation matrix R(θ) = [x_b y_b], drag in body axes, Newton and Euler.
    for i in 0..20 {
        let u = |s: u32, lo: f32, hi: f32| uniform_range(11, i, 0, s, lo, hi) as f64;
        let b = PlanarBody {
            pos: [u(0, -1.0, 1.0), u(1, -1.0, 1.0)],
            vel: [u(2, -3.0, 3.0), u(3, -3.0, 3.0)],
            theta: u(4, -3.1, 3.1),
            omega: u(5, -5.0, 5.0),
        };
        let w = PlanarWrench { thrust: u(6, 0.0, 0.6), torque: u(7, -0.01, 0.01) };
        let (c, s) = (b.theta.cos(), b.theta.sin());
        let v_body = [c * b.vel[0] + s * b.vel[1], -s * b.vel[0] + c * b.vel[1]]; // Rᵀ v
        let f_body = [-p.drag[0] as f64 * v_body[0], w.thrust - p.drag[1] as f64 * v_body[1]];
        let f = [
            c * f_body[0] - s * f_body[1] + dist.force[0] as f64,
            s * f_body[0] + c * f_body[1] + dist.force[1] as f64,
        ];
        let d = planar_derivative(&b, &w, &m);
        let expect = [f[0] / mass, f[1] / mass - GRAVITY];
        for k in 0..2 {
            assert!((d.vel[k] - expect[k]).abs() < 1e-12, "v̇[{k}] {} vs {}", d.vel[k], expect[k]);
            assert_eq!(d.pos[k], b.vel[k]);
        }
        assert_eq!(d.theta, b.omega);
        assert!((d.omega - (w.torque + dist.torque as f64) / j).abs() < 1e-9);
    }
    // Central finite differences of the derivative at hover (no drag, no disturbance)
    // against control::lqr::planar_linearization (written independently, notes eq. 7).
    let m = model64(&ideal(), &PlanarDisturbance::default(), 0.002);
    let (a, bm) = planar_linearization(mass, j);
    let x0 = [0.2, 1.0, 0.0, 0.0, 0.0, 0.0];
    let u0 = [mass * GRAVITY, 0.0];
    let f = |x: [f64; 6], u: [f64; 2]| {
        let d = planar_derivative(
            &PlanarBody { pos: [x[0], x[1]], vel: [x[2], x[3]], theta: x[4], omega: x[5] },
            &PlanarWrench { thrust: u[0], torque: u[1] },
            &m,
        );
        [d.pos[0], d.pos[1], d.vel[0], d.vel[1], d.theta, d.omega]
    };
    let h = 1e-6;
    for col in 0..8 {
        let (mut xp, mut xm, mut up, mut um) = (x0, x0, u0, u0);
        let step = if col < 6 { h } else { h * [mass, j][col - 6] };
        if col < 6 {
            xp[col] += step;
            xm[col] -= step;
        } else {
            up[col - 6] += step;
            um[col - 6] -= step;
        }
        let (fp, fm) = (f(xp, up), f(xm, um));
        for row in 0..6 {
            let fd = (fp[row] - fm[row]) / (2.0 * step);
            let exact = if col < 6 { a[(row, col)] } else { bm[(row, col - 6)] };
            assert!((fd - exact).abs() < 1e-5 * (1.0 + exact.abs()), "∂f[{row}]/∂[{col}]: FD {fd} vs {exact}");
        }
    }
}

#[test]
fn integrators_converge_at_their_order() {
    // A tilted, spinning drone with drag under a constant wrench, flown 1 s.
    let p = PlanarParams { drag: [0.02, 0.03], ..ideal() };
    let b0 = PlanarBody { pos: [0.0, 1.0], vel: [1.0, -0.5], theta: 0.4, omega: 3.0 };
    let w = PlanarWrench { thrust: 0.35, torque: 2e-4 };
    let run = |integrator: Integrator, n: u32| {
        let h = 1.0 / n as f64;
        let m = model64(&p, &PlanarDisturbance::default(), h);
        let mut b = b0;
        for _ in 0..n {
            b = planar_integrate(&b, &w, &m, h, integrator);
        }
        b
    };
    let exact = run(Integrator::Rk4, 8192);
    let err = |b: PlanarBody<f64>| {
        (b.pos[0] - exact.pos[0]).hypot(b.pos[1] - exact.pos[1]) + wrap(b.theta - exact.theta).abs()
    };
    for (integrator, order) in [(Integrator::Euler, 1.0), (Integrator::SemiImplicitEuler, 1.0), (Integrator::Rk4, 4.0)]
    {
        let (e1, e2) = (err(run(integrator, 64)), err(run(integrator, 128)));
        let measured = (e1 / e2).log2();
        assert!(
            (measured - order).abs() < 0.25,
            "{integrator:?}: errors {e1:e} → {e2:e}, order {measured:.2}, want {order}"
        );
    }
}

// ---------------------------------------------------------------------------------------
// Differential flatness.

#[test]
fn flatness_map_inverts_exactly_and_rejects_free_fall() {
    let p = PlanarPreset::Crazyflie.params();
    let (m, j) = (p.mass as f64, p.inertia as f64);
    for i in 0..200 {
        let flat = sines(0.037 * i as f64);
        let back = state_to_flat(&flat_to_state(&flat, m, j).unwrap(), m, j);
        for (name, a, b) in
            [("acc", flat.acc, back.acc), ("jerk", flat.jerk, back.jerk), ("snap", flat.snap, back.snap)]
        {
            for k in 0..2 {
                assert!((a[k] - b[k]).abs() < 1e-12, "t {} {name}[{k}]: {} vs {}", 0.037 * i as f64, a[k], b[k]);
            }
        }
    }
    let free_fall = PlanarReference { acc: [0.0, -GRAVITY], ..Default::default() };
    assert_eq!(invalid_field(flat_to_state(&free_fall, m, j).unwrap_err()), "flat.acc");
    // Upside-down accelerations are mapped too (θ near ±π), thanks to atan2.
    let down = flat_to_state(&PlanarReference { acc: [0.5, -3.0 * GRAVITY], ..Default::default() }, m, j).unwrap();
    assert!(down.body.theta.abs() > 2.9, "θ {}", down.body.theta);
}

#[test]
fn flatness_rates_match_finite_differences_of_theta_and_thrust() {
    let p = PlanarPreset::Crazyflie.params();
    let (m, j) = (p.mass as f64, p.inertia as f64);
    let at = |t: f64| flat_to_state(&sines(t), m, j).unwrap();
    let h = 1e-4;
    let mut worst: [f64; 4] = [0.0; 4];
    for i in 0..100 {
        let t = 0.05 * i as f64;
        let (a, b, c) = (at(t - h), at(t), at(t + h));
        let dth = wrap(c.body.theta - a.body.theta) / (2.0 * h);
        let ddth = (wrap(c.body.theta - b.body.theta) - wrap(b.body.theta - a.body.theta)) / (h * h);
        let dt_ = (c.thrust - a.thrust) / (2.0 * h);
        let ddt = (c.thrust - 2.0 * b.thrust + a.thrust) / (h * h);
        worst[0] = worst[0].max((dth - b.body.omega).abs() / (1.0 + b.body.omega.abs()));
        worst[1] = worst[1].max((ddth - b.alpha).abs() / (1.0 + b.alpha.abs()));
        worst[2] = worst[2].max((dt_ - b.thrust_rate).abs() / (1.0 + b.thrust_rate.abs()));
        worst[3] = worst[3].max((ddt - b.thrust_accel).abs() / (1.0 + b.thrust_accel.abs()));
        assert!((b.torque - j * b.alpha).abs() < 1e-15);
    }
    // Central differences: O(h²) ≈ 1e-8 truncation, ~1e-8 rounding in the second difference.
    assert!(worst[0] < 1e-7, "ω vs dθ/dt: {}", worst[0]);
    assert!(worst[1] < 1e-5, "α vs d²θ/dt²: {}", worst[1]);
    assert!(worst[2] < 1e-7, "Ṫ vs dT/dt: {}", worst[2]);
    assert!(worst[3] < 1e-5, "T̈ vs d²T/dt²: {}", worst[3]);
}

/// Open-loop flight of the flatness inputs `T(t)`, `τ(t)`: a fine RK4 written here (inputs
/// evaluated at each stage's time, so 4th order), of notes eq. 7 with the test's own
/// trigonometry. `alpha_sign = −1` replaces the derived `α` by eq. 19's sign.
fn fly_flat_inputs(traj: &Trajectory<'_>, duration: f64, alpha_sign: f64) -> (f64, f64) {
    let p = PlanarPreset::Crazyflie.params();
    let (m, j) = (p.mass as f64, p.inertia as f64);
    let inputs = |t: f64| {
        let flat = traj(t);
        let fs = flat_to_state(&flat, m, j).unwrap();
        // α as derived is −(s·x + 2 (j·y) ω)/c; eq. 19's τ_d flips the whole bracket.
        let (x_b, y_b) = ([fs.body.theta.cos(), fs.body.theta.sin()], [-fs.body.theta.sin(), fs.body.theta.cos()]);
        let c = fs.thrust / m;
        let sx = flat.snap[0] * x_b[0] + flat.snap[1] * x_b[1];
        let jy = flat.jerk[0] * y_b[0] + flat.jerk[1] * y_b[1];
        let alpha = if alpha_sign > 0.0 { fs.alpha } else { (sx + 2.0 * jy * fs.body.omega) / c };
        (fs.thrust, j * alpha)
    };
    let f = |t: f64, x: [f64; 6]| {
        let (thrust, torque) = inputs(t);
        [x[2], x[3], -thrust * x[4].sin() / m, thrust * x[4].cos() / m - GRAVITY, x[5], torque / j]
    };
    let s0 = flat_to_state(&traj(0.0), m, j).unwrap();
    let mut x = [s0.body.pos[0], s0.body.pos[1], s0.body.vel[0], s0.body.vel[1], s0.body.theta, s0.body.omega];
    let h = 1e-3;
    let n = (duration / h).round() as usize;
    let (mut pos_err, mut att_err) = (0.0f64, 0.0f64);
    for i in 0..n {
        let t = i as f64 * h;
        let add = |x: [f64; 6], k: [f64; 6], s: f64| std::array::from_fn::<f64, 6, _>(|q| x[q] + s * k[q]);
        let k1 = f(t, x);
        let k2 = f(t + 0.5 * h, add(x, k1, 0.5 * h));
        let k3 = f(t + 0.5 * h, add(x, k2, 0.5 * h));
        let k4 = f(t + h, add(x, k3, h));
        x = std::array::from_fn(|q| x[q] + h / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]));
        let s = flat_to_state(&traj(t + h), m, j).unwrap();
        pos_err = pos_err.max((x[0] - s.body.pos[0]).hypot(x[1] - s.body.pos[1]));
        att_err = att_err.max(wrap(x[4] - s.body.theta).abs() + (x[5] - s.body.omega).abs());
    }
    (pos_err, att_err)
}

/// Open loop amplifies any input error (a double integrator twice over), so this bound is
/// loose compared with the ~1e-10 m the RK4 gives, and tight compared with a sign error.
const FLAT_ROUND_TRIP_M: f64 = 1e-6;

#[test]
fn flatness_inputs_fly_the_flat_trajectory_open_loop() {
    // A sum of sines, and a minimum-snap spline through four waypoints (continuous to the
    // 6th derivative, so T and τ are continuous).
    let spline = min_snap(
        &[[0.0, 1.0, 0.0], [1.0, 1.5, 0.0], [0.5, 0.5, 0.0], [-0.5, 1.0, 0.0]],
        &[1.5, 1.5, 2.0],
        Boundary::Rest,
        Boundary::Rest,
    )
    .unwrap();
    let from_spline = move |t: f64| {
        let d: [[f64; 3]; 5] = std::array::from_fn(|k| spline.eval(t, k));
        let xy = |k: usize| [d[k][0], d[k][1]];
        PlanarReference { pos: xy(0), vel: xy(1), acc: xy(2), jerk: xy(3), snap: xy(4) }
    };
    let cases: [(&str, &Trajectory<'_>, f64); 2] = [("sines", &sines, 4.0), ("min-snap", &from_spline, 5.0)];
    for (name, traj, duration) in cases {
        let (pos_err, att_err) = fly_flat_inputs(traj, duration, 1.0);
        println!("flatness round trip ({name}): max position error {pos_err:.2e} m, attitude+rate error {att_err:.2e}");
        assert!(pos_err < FLAT_ROUND_TRIP_M && att_err < 1e-6, "{name}: position {pos_err} m, attitude {att_err}");
        // With eq. 19's sign of the torque feed-forward the drone leaves the trajectory.
        let (wrong, _) = fly_flat_inputs(traj, duration, -1.0);
        println!("  with eq. 19's sign: {wrong:.2e} m");
        assert!(wrong > 1e-2, "{name}: eq. 19's sign should not fly the trajectory (error {wrong} m)");
    }
}

#[test]
fn flatness_inputs_fly_the_library_dynamics() {
    // The same open-loop check through the library's RK4 (`planar_integrate`, wrench held
    // over each step at its mid-step value: 2nd order in the input hold).
    let p = PlanarPreset::Crazyflie.params();
    let (m, j) = (p.mass as f64, p.inertia as f64);
    let model = model64(&ideal(), &PlanarDisturbance::default(), 1e-3);
    let s0 = flat_to_state(&sines(0.0), m, j).unwrap();
    let mut b = s0.body;
    let h = 1e-3;
    let mut worst = 0.0f64;
    for i in 0..4000 {
        let mid: PlanarFlatState = flat_to_state(&sines((i as f64 + 0.5) * h), m, j).unwrap();
        b = planar_integrate(&b, &PlanarWrench { thrust: mid.thrust, torque: mid.torque }, &model, h, Integrator::Rk4);
        let s = flat_to_state(&sines((i + 1) as f64 * h), m, j).unwrap();
        worst = worst.max((b.pos[0] - s.body.pos[0]).hypot(b.pos[1] - s.body.pos[1]));
    }
    println!("flatness through planar_integrate: max position error {worst:.2e} m over 4 s");
    assert!(worst < 1e-4, "{worst} m");
}

// ---------------------------------------------------------------------------------------
// Closed loop.

#[test]
fn one_metre_steps_settle_within_3_s() {
    let p = PlanarPreset::Crazyflie.params();
    let gains = PlanarPreset::Crazyflie.gains();
    let start = [0.0f32, 1.0];
    let diag = std::f32::consts::FRAC_1_SQRT_2;
    for target in [[1.0f32, 1.0], [-1.0, 1.0], [0.0, 2.0], [0.0, 0.0], [diag, 1.0 + diag]] {
        let mut s = PlanarState::at_rest(start, 0.0, &p);
        let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
        let r = ref64(PlanarReference::at(target));
        fly(
            &mut s,
            &mut metrics,
            &mut status,
            &model(&p, 0.002),
            Some(&gains),
            &config(0.002, Integrator::Rk4),
            2500,
            &|_| r,
            &mut |_, _| {},
        );
        let err = ((s.pos[0] - target[0]) as f64).hypot((s.pos[1] - target[1]) as f64);
        println!(
            "step to {target:?}: settle {:.3} s, max error {:.3} m, saturated {:.3} s, final error {err:.1e} m",
            metrics.settle_time[0], metrics.err_max[0], metrics.sat_time[0]
        );
        assert_eq!(status, 0.0);
        assert!(err < 0.01, "{target:?}: final error {err} m");
        // Settles within the 5 cm band in under 3 s, with little overshoot.
        assert!(metrics.settle_time[0] < 3.0, "{target:?}: settle time {} s", metrics.settle_time[0]);
        assert!(metrics.settle_time[0] > 0.5, "{target:?}: a 1 m step cannot settle in {} s", metrics.settle_time[0]);
        assert!(metrics.err_max[0] <= 1.05, "{target:?}: overshoot to {} m", metrics.err_max[0]);
        assert!(metrics.sat_time[0] < 0.25, "{target:?}: saturated for {} s", metrics.sat_time[0]);
    }
}

#[test]
fn integral_term_removes_the_offset_of_a_constant_force() {
    let p = PlanarPreset::Crazyflie.params();
    let push = PlanarDisturbance { force: [0.02, -0.015], torque: 0.0 }; // ~7 % and 5 % of weight
    let m = PlanarModel::new(&p, &push, 0.002, "p").unwrap();
    let pd = PlanarPreset::Crazyflie.gains();
    let pid = PlanarGains { ki_pos: [4.0, 4.0], ..pd };
    let p0 = [0.0f32, 1.0];
    let mut errs = [0.0f64; 2];
    for (i, g) in [pd, pid].iter().enumerate() {
        let mut s = PlanarState::at_rest(p0, 0.0, &p);
        let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
        let r = ref64(PlanarReference::at(p0));
        fly(
            &mut s,
            &mut metrics,
            &mut status,
            &m,
            Some(g),
            &config(0.002, Integrator::Rk4),
            5000,
            &|_| r,
            &mut |_, _| {},
        );
        errs[i] = ((s.pos[0] - p0[0]) as f64).hypot((s.pos[1] - p0[1]) as f64);
    }
    // PD alone: the offset is f/(m k_p) per axis (small-angle, drag-free at rest).
    let off = (push.force[0] as f64 / p.mass as f64 / 6.0).hypot(push.force[1] as f64 / p.mass as f64 / 6.0);
    assert!((errs[0] - off).abs() < 0.05 * off, "PD offset {} vs predicted {off}", errs[0]);
    assert!(errs[1] < 0.01 * off, "PID leaves {} m", errs[1]);
}

/// RMS position error (m) of the figure-8 over laps 2–3 (t ≥ 5 s of 15 s), flown in f32.
fn figure8_rms(p: &PlanarParams, reference: &Trajectory<'_>) -> f64 {
    let p = *p;
    let gains = PlanarPreset::Crazyflie.gains();
    let mut s = state_on(&figure8(0.0), &p);
    let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
    let (mut sum, mut n) = (0.0f64, 0usize);
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &model(&p, 0.002),
        Some(&gains),
        &config(0.002, Integrator::Rk4),
        7500,
        reference,
        &mut |t, s| {
            if t >= 5.0 {
                let r = figure8(t);
                sum += (s.pos[0] as f64 - r.pos[0]).powi(2) + (s.pos[1] as f64 - r.pos[1]).powi(2);
                n += 1;
            }
        },
    );
    assert_eq!(status, 0.0);
    (sum / n as f64).sqrt()
}

#[test]
fn figure8_tracking_improves_with_flatness_feedforward() {
    // Instant rotors, no drag: eq. 19's model is exact, and the flatness feed-forward
    // leaves only the zero-order hold and f32 rounding.
    let (full, acc_only, none) = figure8_cases(&ideal());
    println!("figure-8 RMS, ideal rotors: full feed-forward {full:.5} m, acceleration only {acc_only:.5} m, none {none:.4} m");
    assert!(full < 0.1 * acc_only && full < 2e-3, "flatness feed-forward: {full} m vs {acc_only} m without");
    assert!(acc_only < 0.5 * none, "acceleration feed-forward: {acc_only} m vs {none} m without");
    // With the preset's 20/40 ms rotor lag (not modeled by eq. 19) the lag dominates what
    // is left, but the feed-forward still helps.
    let lag = PlanarParams { drag: [0.0; 2], ..PlanarPreset::Crazyflie.params() };
    let (full, acc_only, none) = figure8_cases(&lag);
    println!(
        "figure-8 RMS, rotor lag: full feed-forward {full:.4} m, acceleration only {acc_only:.4} m, none {none:.4} m"
    );
    assert!(full < 0.75 * acc_only, "flatness feed-forward with lag: {full} m vs {acc_only} m without");
    // The full preset, drag included, for the record: drag is an unmodeled force whose
    // error happens to partly cancel the attitude lag of the acceleration-only controller.
    let (full, acc_only, none) = figure8_cases(&PlanarPreset::Crazyflie.params());
    println!(
        "figure-8 RMS, preset (lag + drag): full {full:.4} m, acceleration only {acc_only:.4} m, none {none:.4} m"
    );
    assert!(full < 0.05 && acc_only < 0.05);
}

/// Figure-8 RMS with full, acceleration-only and no feed-forward.
fn figure8_cases(p: &PlanarParams) -> (f64, f64, f64) {
    (
        figure8_rms(p, &figure8),
        figure8_rms(p, &|t| figure8(t).without_flatness_feedforward()),
        figure8_rms(p, &|t| PlanarReference { acc: [0.0; 2], ..figure8(t).without_flatness_feedforward() }),
    )
}

// ---------------------------------------------------------------------------------------
// An independent f64 simulation of the whole step.

/// The step of DESIGN.md written again in f64 with std trigonometry and angle wrapping:
/// controller (eq. 19 as derived) every `dec` steps → B⁻¹ and clamp → exact thrust lag →
/// RK4 of eq. 7 with drag, wrench held. Returns `[px, py, vx, vy, θ, ω]` after each step.
fn independent(
    p: &PlanarParams,
    g: &PlanarGains,
    init: &PlanarState<f32>,
    dt: f64,
    dec: usize,
    steps: usize,
) -> Vec<[f64; 6]> {
    let (m, jz, d) = (p.mass as f64, p.inertia as f64, p.arm as f64);
    let (tmin, tmax) = (p.thrust_min as f64, p.thrust_max as f64);
    let g64 = |x: f32| x as f64;
    let mut x = [init.pos[0], init.pos[1], init.vel[0], init.vel[1], init.theta[0], init.omega[0]].map(g64);
    let mut thrust = init.thrust.map(g64);
    let mut cmd = init.thrust_cmd.map(g64);
    let mut int = [0.0f64; 2];
    let mut out = Vec::with_capacity(steps);
    for i in 0..steps {
        if i % dec == 0 {
            let r = figure8(i as f64 * dt);
            let dtc = dt * dec as f64;
            let mut fd = [0.0; 2];
            for k in 0..2 {
                let e = x[k] - r.pos[k];
                int[k] = (int[k] + e * dtc).clamp(-g64(g.i_limit[k]), g64(g.i_limit[k]));
                fd[k] = -g64(g.kp_pos[k]) * e - g64(g.kd_pos[k]) * (x[2 + k] - r.vel[k]) - g64(g.ki_pos[k]) * int[k]
                    + r.acc[k];
            }
            fd[1] += GRAVITY;
            let th_d = (-fd[0]).atan2(fd[1]);
            let e_th = wrap(x[4] - th_d);
            let t_cmd = m * (-fd[0] * x[4].sin() + fd[1] * x[4].cos());
            let fr = [r.acc[0], r.acc[1] + GRAVITY];
            let c = fr[0].hypot(fr[1]);
            let th_r = (-fr[0]).atan2(fr[1]);
            let (xr, yr) = ([th_r.cos(), th_r.sin()], [-th_r.sin(), th_r.cos()]);
            let w_r = -(r.jerk[0] * xr[0] + r.jerk[1] * xr[1]) / c;
            let a_r =
                -(r.snap[0] * xr[0] + r.snap[1] * xr[1] + 2.0 * (r.jerk[0] * yr[0] + r.jerk[1] * yr[1]) * w_r) / c;
            let tau = jz * (a_r - g64(g.kp_att) * e_th - g64(g.kd_att) * (x[5] - w_r));
            cmd = [((t_cmd - tau / d) / 2.0).clamp(tmin, tmax), ((t_cmd + tau / d) / 2.0).clamp(tmin, tmax)];
        }
        for k in 0..2 {
            let tc = if cmd[k] > thrust[k] { g64(p.tau_up) } else { g64(p.tau_down) };
            thrust[k] = cmd[k] + (thrust[k] - cmd[k]) * (-dt / tc).exp();
        }
        let (tt, tau) = (thrust[0] + thrust[1], d * (thrust[1] - thrust[0]));
        let f = |x: [f64; 6]| {
            let (s, c) = x[4].sin_cos();
            let vb = [c * x[2] + s * x[3], -s * x[2] + c * x[3]];
            let fb = [-g64(p.drag[0]) * vb[0], tt - g64(p.drag[1]) * vb[1]];
            [x[2], x[3], (c * fb[0] - s * fb[1]) / m, (s * fb[0] + c * fb[1]) / m - GRAVITY, x[5], tau / jz]
        };
        let add = |x: [f64; 6], k: [f64; 6], s: f64| std::array::from_fn::<f64, 6, _>(|q| x[q] + s * k[q]);
        let k1 = f(x);
        let k2 = f(add(x, k1, 0.5 * dt));
        let k3 = f(add(x, k2, 0.5 * dt));
        let k4 = f(add(x, k3, dt));
        x = std::array::from_fn(|q| x[q] + dt / 6.0 * (k1[q] + 2.0 * k2[q] + 2.0 * k3[q] + k4[q]));
        out.push(x);
    }
    out
}

#[test]
fn step_matches_an_independent_f64_simulation() {
    // Figure-8 with rotor lag and drag, controller every 2nd step, 6 s.
    let p = PlanarPreset::Crazyflie.params();
    let g = PlanarGains { ki_pos: [1.0, 1.0], i_limit: [0.05, 0.05], ..PlanarPreset::Crazyflie.gains() };
    let init = state_on(&figure8(0.0), &p);
    // dt as the step sees it: the f32 config value, widened.
    let (dt, dec, steps) = (0.002f32 as f64, 2usize, 3000usize);
    let reference = independent(&p, &g, &init, dt, dec, steps);
    let cfg = SimConfig { ctrl_decimation: dec as u32, ..config(dt as f32, Integrator::Rk4) };
    let compare = |name: &str, traj: &[[f64; 6]], tol_pos: f64, tol_att: f64| {
        let (mut ep, mut ea) = (0.0f64, 0.0f64);
        for (a, b) in traj.iter().zip(&reference) {
            ep = ep.max((a[0] - b[0]).hypot(a[1] - b[1]));
            ea = ea.max(wrap(a[4] - b[4]).abs());
        }
        println!("{name} vs independent f64: max position difference {ep:.2e} m, attitude {ea:.2e} rad");
        assert!(ep < tol_pos && ea < tol_att, "{name}: position {ep} m, attitude {ea} rad");
    };
    // f64 step with an f64 model: only rounding differs.
    let mut s = cast_state::<f64>(&init);
    let (mut metrics, mut status) = (zero_metrics::<f64>(), 0.0);
    let mut traj = Vec::new();
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &model64(&p, &PlanarDisturbance::default(), dt),
        Some(&g.cast()),
        &cfg,
        steps as u64,
        &figure8,
        &mut |_, s| traj.push([s.pos[0], s.pos[1], s.vel[0], s.vel[1], s.theta[0], s.omega[0]]),
    );
    compare("f64 step", &traj, 1e-9, 1e-8);
    // f32 step: f32 rounding of state and parameters.
    let mut s = init;
    let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
    let mut traj = Vec::new();
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &model(&p, dt as f32),
        Some(&g),
        &cfg,
        steps as u64,
        &figure8,
        &mut |_, s| traj.push([s.pos[0], s.pos[1], s.vel[0], s.vel[1], s.theta[0], s.omega[0]].map(|x| x as f64)),
    );
    compare("f32 step", &traj, 1e-4, 1e-4);
}

// ---------------------------------------------------------------------------------------
// Lanes, status, metrics.

#[test]
fn sixteen_lanes_give_the_bits_of_sixteen_scalar_drones() {
    let base = PlanarPreset::Crazyflie.params();
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |i: usize, s: u32, lo: f32, hi: f32| uniform_range(3, i as u32, 0, s, lo, hi);
    let params: Vec<PlanarParams> = (0..LANES)
        .map(|i| PlanarParams {
            mass: base.mass * u(i, 0, 0.85, 1.15),
            inertia: base.inertia * u(i, 1, 0.85, 1.15),
            tau_up: base.tau_up * u(i, 2, 0.8, 1.2),
            ..base
        })
        .collect();
    let models: Vec<PlanarModel> = params.iter().map(|p| model(p, 0.002)).collect();
    let gains: Vec<PlanarGains> = (0..LANES)
        .map(|i| PlanarGains {
            kp_pos: g0.kp_pos.map(|g| g * u(i, 3, 0.8, 1.2)),
            kp_att: g0.kp_att * u(i, 4, 0.8, 1.2),
            ..g0
        })
        .collect();
    let mut host = PlanarState::zeros(LANES);
    for (i, p) in params.iter().enumerate() {
        host.set_drone(i, &PlanarState::at_rest([u(i, 5, -1.0, 1.0), 1.0 + u(i, 6, -1.0, 1.0)], u(i, 7, -0.5, 0.5), p));
    }
    let refs: Vec<PlanarReference> = (0..LANES)
        .map(|i| PlanarReference {
            pos: [0.0, 1.0],
            acc: [u(i, 8, -1.0, 1.0), 0.0],
            jerk: [0.3, -0.2],
            snap: [0.0, 1.0],
            ..Default::default()
        })
        .collect();
    let cfg = SimConfig { ctrl_decimation: 2, ..config(0.002, Integrator::Rk4) };
    let k_l = StepConstants::<Lanes>::new(&cfg);
    let k_s = StepConstants::<f32>::new(&cfg);
    let idx = quadbatch::math::LaneIndex::new(0, LANES);
    let (model_l, gains_l, ref_l) =
        (PlanarModel::gather(&models, &idx), PlanarGains::gather(&gains, &idx), PlanarReference::gather(&refs, &idx));
    let mut lanes = host.map(|v| Lanes::load(v));
    let mut lane_metrics = zero_metrics::<Lanes>();
    let mut lane_status = Lanes::splat(0.0);
    let mut scalars: Vec<(PlanarState<f32>, Metrics<f32>, f32)> =
        (0..LANES).map(|i| (host.drone(i), zero_metrics(), 0.0)).collect();
    for step in 0..300u32 {
        let run = step % 2 == 0;
        let t = Lanes::splat((step + 1) as f64 * 0.002);
        planar_step(
            &mut lanes,
            &mut lane_metrics,
            &mut lane_status,
            &model_l,
            PlanarController::Cascaded(&gains_l),
            &ref_l,
            ref_l.pos,
            &StepNoise::zero(),
            &k_l,
            run,
            t,
        );
        for (i, (s, m, st)) in scalars.iter_mut().enumerate() {
            planar_step(
                s,
                m,
                st,
                &models[i],
                PlanarController::Cascaded(&gains[i]),
                &refs[i],
                refs[i].pos,
                &StepNoise::zero(),
                &k_s,
                run,
                t.0[i],
            );
        }
    }
    for (i, (s, m, st)) in scalars.iter().enumerate() {
        let lane = lanes.map(|l| l.0[i]);
        assert_eq!(&lane, s, "drone {i}: state");
        assert_eq!(lane_metrics.map(|l| l.0[i]), *m, "drone {i}: metrics");
        assert_eq!(lane_status.0[i], *st);
    }
}

#[test]
fn failing_drones_are_flagged_and_frozen() {
    let p = PlanarPreset::Crazyflie.params();
    let m = model(&p, 0.002);
    let good = PlanarPreset::Crazyflie.gains();
    let cfg = SimConfig { ground_z: Some(0.0), max_position: 10.0, ..config(0.002, Integrator::Rk4) };
    let r = ref64(PlanarReference::at([0.0, 1.0]));
    let run = |init: PlanarState<f32>, g: &PlanarGains, steps: u64, status0: Status| {
        let (mut s, mut metrics, mut status) = (init, zero_metrics::<f32>(), status0 as u32 as f32);
        fly(&mut s, &mut metrics, &mut status, &m, Some(g), &cfg, steps, &|_| r, &mut |_, _| {});
        (s, metrics, Status::from_code(status as u32))
    };
    let hover = PlanarState::at_rest([0.0, 1.0], 0.0, &p);
    assert_eq!(run(hover, &good, 200, Status::Running).2, Status::Running);

    // A NaN gain: the first command is not finite, the drone keeps its initial state.
    let (s, metrics, status) = run(hover, &PlanarGains { kp_att: f32::NAN, ..good }, 200, Status::Running);
    assert_eq!(status, Status::Diverged);
    assert_eq!((s, metrics.active_time[0]), (hover, 0.0));

    // Out of bounds (‖p‖ > 10 m): flagged, and left at its last position inside.
    let fast = PlanarState { vel: [30.0, 0.0], ..PlanarState::at_rest([9.9, 0.5], 0.0, &p) };
    let (s, _, status) = run(fast, &good, 200, Status::Running);
    assert_eq!(status, Status::Diverged);
    let r2 = (s.pos[0] as f64).hypot(s.pos[1] as f64);
    assert!(r2 < 10.0 && r2 > 9.9, "last good position {:?}", s.pos);

    // Below the ground (y < 0): crashed, then frozen (further steps change nothing).
    let falling = PlanarState { vel: [0.0, -3.0], ..PlanarState::at_rest([0.0, 0.05], 0.0, &p) };
    let (s, metrics, status) = run(falling, &good, 200, Status::Running);
    assert_eq!(status, Status::Crashed);
    assert!(s.pos[1] < 0.0 && s.components().iter().all(|(_, v)| v.is_finite()));
    let (s2, metrics2, status2) = {
        let (mut s2, mut m2, mut st) = (s, metrics, Status::Crashed as u32 as f32);
        fly(&mut s2, &mut m2, &mut st, &m, Some(&good), &cfg, 50, &|_| r, &mut |_, _| {});
        (s2, m2, Status::from_code(st as u32))
    };
    assert_eq!((s2, metrics2, status2), (s, metrics, Status::Crashed));

    // A drone marked done by the host is never advanced.
    let (s, metrics, status) = run(hover, &good, 10, Status::Done);
    assert_eq!((s, metrics.active_time[0], status), (hover, 0.0, Status::Done));
}

#[test]
fn metrics_accumulate_time_error_and_effort() {
    let p = ideal();
    let m = model(&p, 0.002);
    let hover = p.hover_thrust_per_rotor();
    // Hover 1 m beside the (moving nowhere) target with the controller off: constant error.
    let mut s = PlanarState::at_rest([1.0, 1.0], 0.0, &p);
    let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &m,
        None,
        &config(0.002, Integrator::Rk4),
        500,
        &|_| ref64(PlanarReference::at([0.0, 1.0])),
        &mut |_, _| {},
    );
    assert!((metrics.active_time[0] - 1.0).abs() < 1e-5);
    assert!((metrics.err_sq_int[0] - 1.0).abs() < 1e-4, "∫e² = {}", metrics.err_sq_int[0]);
    assert!((metrics.err_max[0] - 1.0).abs() < 1e-5);
    assert!((metrics.effort[0] - 2.0 * hover * hover).abs() < 1e-4 * hover * hover, "effort {}", metrics.effort[0]);
    assert!(
        (metrics.settle_time[0] - 1.0).abs() < 1e-5,
        "never inside the band: settle = last step {}",
        metrics.settle_time[0]
    );
    assert_eq!(metrics.sat_time[0], 0.0);
}
