//! Analytic checks of the model: hover, free fall, torque-free rotation, mixer.

use quadbatch::control::allocate;
use quadbatch::math::{Quat, Real};
use quadbatch::model::{DroneModel, RotorLayout, GRAVITY};
use quadbatch::rng::uniform_range;
use quadbatch::{ControllerKind, Disturbance, InitialState, Integrator, Preset, QuadParams, Setpoint, Sim, SimConfig};

/// Hover must hold to this over 10 s (m). At the exact hover rotor speed the only drift
/// source is f32 rounding, which the closed loop rejects.
const HOVER_DRIFT_M: f32 = 1e-3;

#[test]
fn hover_equilibrium_holds_for_10_s() {
    for preset in Preset::ALL {
        for integrator in Integrator::ALL {
            let p0 = [0.3, -0.2, 1.5];
            let mut sim = Sim::builder(3)
                .preset(preset)
                .initial(InitialState::at(p0))
                .setpoints(Setpoint::at(p0, 0.0))
                .config(SimConfig { integrator, ..SimConfig::default() })
                .build()
                .unwrap();
            sim.step(5000).unwrap(); // 10 s at 2 ms
            let s = sim.state().drone(0);
            let drift = (0..3).map(|k| (s.pos[k] - p0[k]).powi(2)).sum::<f32>().sqrt();
            assert!(drift < HOVER_DRIFT_M, "{preset:?} {integrator:?}: drifted {drift} m");
            let speed = (0..3).map(|k| s.vel[k].powi(2)).sum::<f32>().sqrt();
            assert!(speed < 1e-3, "{preset:?} {integrator:?}: speed {speed} m/s");
        }
    }
}

/// Parameters with rotors that respond instantly and no drag: free fall and torque-free
/// rotation then have closed forms.
fn ideal(preset: Preset) -> QuadParams {
    QuadParams { tau_up: 0.0, tau_down: 0.0, drag: [0.0; 3], ..preset.params() }
}

fn rotors_off(integrator: Integrator, init: InitialState, params: QuadParams, dt: f32) -> Sim {
    let config =
        SimConfig { dt, integrator, controller: ControllerKind::Direct, max_position: 1e6, ..SimConfig::default() };
    let mut sim = Sim::builder(1).params(params).initial(init).config(config).build().unwrap();
    sim.set_rotor_thrusts(&[0.0; 4]).unwrap();
    sim
}

#[test]
fn free_fall_matches_closed_form_for_every_integrator() {
    let (p0, v0, dt, n) = ([1.0f64, -2.0, 50.0], [0.5f64, 0.25, 3.0], 0.01f32, 200u32);
    for integrator in Integrator::ALL {
        let init =
            InitialState { position: p0.map(|x| x as f32), velocity: v0.map(|x| x as f32), ..Default::default() };
        let mut sim = rotors_off(integrator, init, ideal(Preset::Hummingbird), dt);
        sim.step(n).unwrap();
        let s = sim.state().drone(0);
        let (h, nf) = (dt as f64, n as f64);
        let t = nf * h;
        // RK4 is exact for a quadratic; explicit Euler lags by g dt² n/2, semi-implicit
        // Euler leads by the same amount: p_n = p0 + v0 t − g dt² n(n ∓ 1)/2.
        let fall = match integrator {
            Integrator::Rk4 => 0.5 * GRAVITY * t * t,
            Integrator::Euler => 0.5 * GRAVITY * h * h * nf * (nf - 1.0),
            Integrator::SemiImplicitEuler => 0.5 * GRAVITY * h * h * nf * (nf + 1.0),
        };
        let expect = [p0[0] + v0[0] * t, p0[1] + v0[1] * t, p0[2] + v0[2] * t - fall];
        for k in 0..3 {
            // f32 state: 200 additions of ~1e-1 m to a ~50 m position, ~1e-5 m each.
            let err = (s.pos[k] as f64 - expect[k]).abs();
            assert!(err < 2e-3, "{integrator:?} axis {k}: {} vs {} (err {err})", s.pos[k], expect[k]);
        }
        let vz = v0[2] - GRAVITY * t;
        assert!((s.vel[2] as f64 - vz).abs() < 1e-4, "{integrator:?}: vz {} vs {vz}", s.vel[2]);
        // Rotors off: attitude untouched.
        assert_eq!(s.quat, [0.0, 0.0, 0.0, 1.0]);
    }
}

#[test]
fn torque_free_spin_conserves_energy_and_momentum() {
    let mut params = ideal(Preset::Hummingbird);
    params.inertia = [0.007, 0.0095, 0.012]; // asymmetric
    let j = params.inertia.map(|x| x as f64);
    let w0 = [4.0f32, 0.3, 1.5]; // mostly about x, the minor axis: a stable precession
    let init = InitialState { position: [0.0, 0.0, 100.0], omega: w0, ..Default::default() };
    let mut sim = rotors_off(Integrator::Rk4, init, params, 0.001);
    let energy = |w: [f32; 3]| 0.5 * (0..3).map(|k| j[k] * (w[k] as f64).powi(2)).sum::<f64>();
    // |L| in the world frame equals |J ω| in the body frame; check the world vector too.
    let momentum_world = |q: [f32; 4], w: [f32; 3]| {
        let q = Quat::new(q[0] as f64, q[1] as f64, q[2] as f64, q[3] as f64);
        q.rotate(quadbatch::math::Vec3::new(j[0] * w[0] as f64, j[1] * w[1] as f64, j[2] * w[2] as f64))
    };
    let (e0, l0) = (energy(w0), momentum_world([0.0, 0.0, 0.0, 1.0], w0));
    let mut max_orth_err = 0.0f64;
    for _ in 0..100 {
        sim.step(100).unwrap(); // 10 s in all
        let s = sim.state().drone(0);
        let q = Quat::new(s.quat[0] as f64, s.quat[1] as f64, s.quat[2] as f64, s.quat[3] as f64);
        let r = q.to_matrix();
        for a in 0..3 {
            for b in 0..3 {
                let rtr: f64 = (0..3).map(|k| r[k][a] * r[k][b]).sum();
                max_orth_err = max_orth_err.max((rtr - if a == b { 1.0 } else { 0.0 }).abs());
            }
        }
        let det = r[0][0] * (r[1][1] * r[2][2] - r[1][2] * r[2][1]) - r[0][1] * (r[1][0] * r[2][2] - r[1][2] * r[2][0])
            + r[0][2] * (r[1][0] * r[2][1] - r[1][1] * r[2][0]);
        assert!((det - 1.0).abs() < 1e-5, "det R = {det}");
    }
    assert!(max_orth_err < 1e-5, "R^T R deviates from I by {max_orth_err}");
    let s = sim.state().drone(0);
    let (e1, l1) = (energy(s.omega), momentum_world(s.quat, s.omega));
    // RK4 truncation at dt = 1 ms is ~1e-12 per step; the bound covers f32 rounding of
    // 10 000 steps.
    assert!(((e1 - e0) / e0).abs() < 1e-4, "energy drift {}", (e1 - e0) / e0);
    assert!(((l1.norm() - l0.norm()) / l0.norm()).abs() < 1e-4, "|L| drift");
    // The world-frame angular momentum vector itself is conserved (a stronger check: it
    // needs the attitude integration to be right, not just omega).
    assert!((l1 - l0).norm() / l0.norm() < 1e-3, "L drifted from {l0:?} to {l1:?}");
    // And the motion is not trivial: omega really changed direction in the body.
    assert!((s.omega[1] - w0[1]).abs() > 0.1, "omega barely moved: {:?}", s.omega);
}

#[test]
fn mixer_round_trip_and_clamping() {
    for (preset, layout) in [(Preset::Crazyflie, RotorLayout::X), (Preset::Hummingbird, RotorLayout::Plus)] {
        let params = preset.params();
        let m = DroneModel::new(&params, &Disturbance::default(), 0.002, "params").unwrap();
        let mixer = params.mixer().unwrap();
        for i in 0..200u32 {
            // A wrench inside the limits: that of random admissible rotor thrusts.
            let t: [f64; 4] =
                std::array::from_fn(|r| uniform_range(1, i, 0, r as u32, params.thrust_min, params.thrust_max) as f64);
            let w = mixer.wrench(t);
            let back = mixer.wrench(mixer.allocate(w));
            for k in 0..4 {
                assert!((back[k] - w[k]).abs() < 1e-12 * (1.0 + w[k].abs()), "{layout:?}: B(B^-1 w) != w");
            }
            // The f32 step path allocates the same thrusts, unclamped, unsaturated.
            let (thr, sat, fin) =
                allocate(w[0] as f32, quadbatch::math::Vec3::new(w[1] as f32, w[2] as f32, w[3] as f32), &m);
            assert!(!sat && fin);
            for r in 0..4 {
                assert!(
                    (thr[r] as f64 - t[r]).abs() < 1e-4 * params.thrust_max as f64,
                    "{layout:?} rotor {r}: {} vs {}",
                    thr[r],
                    t[r]
                );
            }
        }
        // Beyond the limits every rotor clamps and saturation is flagged.
        let (thr, sat, fin) = allocate(10.0 * 4.0 * params.thrust_max, quadbatch::math::Vec3::zero(), &m);
        assert!(sat && fin && thr.iter().all(|&t| t == params.thrust_max), "{thr:?}");
        let (thr, sat, _) = allocate(-1.0, quadbatch::math::Vec3::zero(), &m);
        assert!(sat && thr.iter().all(|&t| t == params.thrust_min));
        // A pure yaw torque beyond what the rotors can give saturates two of them at
        // zero and the other two at the top.
        let (thr, sat, _) = allocate(2.0 * params.thrust_max, quadbatch::math::Vec3::new(0.0, 0.0, 1e3), &m);
        assert!(sat);
        assert_eq!(thr.iter().filter(|&&t| t == params.thrust_max).count(), 2, "{thr:?}");
        assert_eq!(thr.iter().filter(|&&t| t == params.thrust_min).count(), 2, "{thr:?}");
        // NaN is reported, not passed on.
        let (thr, _, fin) = allocate(f32::NAN, quadbatch::math::Vec3::zero(), &m);
        assert!(!fin && thr.iter().all(|t| t.is_finite()));
    }
    // The scalar and lane versions of a primitive agree (they are the same generic code).
    assert_eq!(<f32 as Real>::splat(0.5).sqrt(), 0.5f32.sqrt());
}

/// Rotors off and no body rate: the attitude stays fixed, and in body coordinates
/// `u = Rᵀ v` the linear drag decouples, `u̇_k = (Rᵀ g)_k − (c_k / m) u_k`, an exponential
/// approach to a terminal velocity on each body axis. The batch mixes drones with
/// `c_x ≠ c_y` and with `c_x = c_y` in every lane group (the engine treats the two
/// differently), on every instruction set.
#[test]
fn drag_at_a_fixed_tilt_matches_the_closed_form_on_body_axes() {
    use quadbatch::cpu::{CpuBackend, SimdLevel};
    let n = 40;
    let base = ideal(Preset::Crazyflie);
    let drag =
        |i: usize| if i.is_multiple_of(3) { [0.03, 0.03, 0.012] } else { [0.02 + 0.001 * i as f32, 0.045, 0.008] };
    let params: Vec<QuadParams> = (0..n).map(|i| QuadParams { drag: drag(i), ..base }).collect();
    let init: Vec<InitialState> = (0..n)
        .map(|i| {
            let r = |k: u32, lo: f32, hi: f32| uniform_range(7, i as u32, 0, k, lo, hi);
            let q = Quat::<f64>::from_axis_angle(
                [r(0, -1.0, 1.0) as f64, r(1, -1.0, 1.0) as f64, r(2, 0.1, 1.0) as f64],
                r(3, 0.0, 1.2) as f64,
            );
            InitialState {
                position: [0.0, 0.0, 500.0],
                velocity: [r(4, -5.0, 5.0), r(5, -5.0, 5.0), r(6, -2.0, 2.0)],
                attitude: [q.x as f32, q.y as f32, q.z as f32, q.w as f32],
                omega: [0.0; 3],
            }
        })
        .collect();
    let (dt, steps) = (0.005f32, 200u32);
    let t = dt as f64 * steps as f64;
    let levels = [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable];
    for level in levels.into_iter().filter(|l| l.is_supported()) {
        let config = SimConfig {
            dt,
            integrator: Integrator::Rk4,
            controller: ControllerKind::Direct,
            max_position: 1e6,
            ..SimConfig::default()
        };
        let mut sim = Sim::builder(n)
            .params(params.clone())
            .initial(init.clone())
            .config(config)
            .cpu_backend(CpuBackend::with_simd(level))
            .build()
            .unwrap();
        sim.set_rotor_thrusts(&vec![0.0; 4 * n]).unwrap();
        sim.step(steps).unwrap();
        for i in 0..n {
            let s = sim.state().drone(i);
            let a = init[i].attitude;
            let q = Quat::new(a[0] as f64, a[1] as f64, a[2] as f64, a[3] as f64).normalize();
            let r = q.to_matrix();
            let v0 = init[i].velocity.map(|x| x as f64);
            let m = base.mass as f64;
            let (mut v, mut p) = ([0.0f64; 3], [0.0f64, 0.0, 500.0]);
            for k in 0..3 {
                // Body axis k: u0, gravity's component, rate c_k/m, terminal velocity.
                let u0: f64 = (0..3).map(|j| r[j][k] * v0[j]).sum();
                let g = -GRAVITY * r[2][k];
                let rate = drag(i)[k] as f64 / m;
                let term = g / rate;
                let u = term + (u0 - term) * (-rate * t).exp();
                let travel = term * t + (u0 - term) * (1.0 - (-rate * t).exp()) / rate;
                for j in 0..3 {
                    v[j] += r[j][k] * u;
                    p[j] += r[j][k] * travel;
                }
            }
            for j in 0..3 {
                // RK4 at c dt / m ≤ 0.01 is exact to ~1e-12; the bounds cover f32 rounding.
                let (ev, ep) = ((s.vel[j] as f64 - v[j]).abs(), (s.pos[j] as f64 - p[j]).abs());
                assert!(ev < 2e-4, "{level:?} drone {i} v[{j}]: {} vs {} (err {ev})", s.vel[j], v[j]);
                assert!(ep < 1e-3, "{level:?} drone {i} p[{j}]: {} vs {} (err {ep})", s.pos[j], p[j]);
            }
        }
    }
}
