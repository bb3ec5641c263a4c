//! The planar model: parameters and actuation, dynamics and integrators against closed
//! forms, finite differences and their convergence order.

use crate::common::planar::*;
use quadbatch::batch::SimConfig;
use quadbatch::control::lqr::planar_linearization;
use quadbatch::model::{Integrator, GRAVITY};
use quadbatch::planar::{
    actuation_inverse, actuation_matrix, body_axes, planar_derivative, planar_integrate, PlanarBody, PlanarDisturbance,
    PlanarGains, PlanarModel, PlanarParams, PlanarPreset, PlanarReference, PlanarState, PlanarWrench,
};
use quadbatch::rng::uniform_range;
use std::f64::consts::PI;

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
    // against control::lqr::planar_linearization (written independently from the same equations).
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
