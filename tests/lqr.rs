//! LQR design: linearization against finite differences, Riccati residual, errors.

use quadbatch::control::lqr::{lqr, planar_linearization, quadrotor_linearization, LqrGain};
use quadbatch::linalg::Matrix;
use quadbatch::math::{Quat, Vec3};
use quadbatch::model::{derivative, DroneModel, RigidBody, Wrench, GRAVITY};
use quadbatch::{Disturbance, Error, Preset};

/// State `[p, v, θ, ω]` (θ a rotation vector) → rigid body.
fn body_of(x: &[f64]) -> RigidBody<f64> {
    let th = Vec3::new(x[6], x[7], x[8]);
    let angle = th.norm();
    let quat = if angle < 1e-300 { Quat::identity() } else { Quat::<f64>::from_axis_angle([th.x, th.y, th.z], angle) };
    RigidBody {
        pos: Vec3::new(x[0], x[1], x[2]),
        vel: Vec3::new(x[3], x[4], x[5]),
        quat,
        omega: Vec3::new(x[9], x[10], x[11]),
    }
}

#[test]
fn quadrotor_linearization_matches_finite_differences() {
    for preset in Preset::ALL {
        let params = preset.params();
        let m32 = DroneModel::new(&params, &Disturbance::default(), 0.002, "p").unwrap();
        // The same model in f64 (the derivative is generic over Real).
        let model = DroneModel::<f64> {
            mass: m32.mass as f64,
            inv_mass: 1.0 / m32.mass as f64,
            inertia: m32.inertia.map(|x| x as f64),
            inv_inertia: m32.inertia.map(|x| 1.0 / x as f64),
            drag: m32.drag.map(|x| x as f64),
            mix: m32.mix.map(|x| x as f64),
            mix_inv: m32.mix_inv.map(|x| x as f64),
            k_f: m32.k_f as f64,
            inv_k_f: m32.inv_k_f as f64,
            thrust_min: 0.0,
            thrust_max: 1.0,
            lag_up: 0.0,
            lag_down: 0.0,
            ext_force: [0.0; 3],
            ext_torque: [0.0; 3],
        };
        let hover = params.mass as f64 * GRAVITY;
        // f(x, u) in the linearization's coordinates: θ̇ = 2 vec(q̇) at q = I (first order).
        let f = |x: &[f64], u: &[f64]| -> Vec<f64> {
            let b = body_of(x);
            let w =
                Wrench { thrust: hover + u[0], torque: Vec3::new(u[1], u[2], u[3]), force: Vec3::new(0.0, 0.0, 0.0) };
            let d = derivative(&b, &w, &model);
            let th = d.quat.vector().scale(2.0);
            vec![
                d.pos.x, d.pos.y, d.pos.z, d.vel.x, d.vel.y, d.vel.z, th.x, th.y, th.z, d.omega.x, d.omega.y, d.omega.z,
            ]
        };
        let (a, b) = quadrotor_linearization(&params);
        let (x0, u0) = (vec![0.0; 12], vec![0.0; 4]);
        let h = 1e-6;
        for j in 0..12 {
            let (mut xp, mut xm) = (x0.clone(), x0.clone());
            xp[j] += h;
            xm[j] -= h;
            let (fp, fm) = (f(&xp, &u0), f(&xm, &u0));
            for i in 0..12 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                assert!(
                    (fd - a[(i, j)]).abs() < 1e-5 * (1.0 + a[(i, j)].abs()),
                    "{preset:?} A[{i}][{j}]: fd {fd} vs {}",
                    a[(i, j)]
                );
            }
        }
        for j in 0..4 {
            let (mut up, mut um) = (u0.clone(), u0.clone());
            up[j] += h;
            um[j] -= h;
            let (fp, fm) = (f(&x0, &up), f(&x0, &um));
            for i in 0..12 {
                let fd = (fp[i] - fm[i]) / (2.0 * h);
                let scale = 1.0 + b[(i, j)].abs();
                assert!((fd - b[(i, j)]).abs() < 1e-5 * scale, "{preset:?} B[{i}][{j}]: fd {fd} vs {}", b[(i, j)]);
            }
        }
    }
}

#[test]
fn planar_linearization_matches_finite_differences() {
    let (m, j) = (0.5, 0.01);
    // The planar dynamics with u = [T − m g, τ].
    let f = |x: &[f64], u: &[f64]| {
        let t = m * GRAVITY + u[0];
        vec![x[2], x[3], -t * x[4].sin() / m, t * x[4].cos() / m - GRAVITY, x[5], u[1] / j]
    };
    let (a, b) = planar_linearization(m, j);
    let h = 1e-6;
    for k in 0..6 {
        let mut xp = vec![0.0; 6];
        let mut xm = vec![0.0; 6];
        xp[k] = h;
        xm[k] = -h;
        let (fp, fm) = (f(&xp, &[0.0, 0.0]), f(&xm, &[0.0, 0.0]));
        for i in 0..6 {
            assert!(((fp[i] - fm[i]) / (2.0 * h) - a[(i, k)]).abs() < 1e-6, "A[{i}][{k}]");
        }
    }
    for k in 0..2 {
        let mut up = [0.0; 2];
        let mut um = [0.0; 2];
        up[k] = h;
        um[k] = -h;
        let (fp, fm) = (f(&[0.0; 6], &up), f(&[0.0; 6], &um));
        for i in 0..6 {
            assert!(((fp[i] - fm[i]) / (2.0 * h) - b[(i, k)]).abs() < 1e-6, "B[{i}][{k}]");
        }
    }
}

/// The Riccati residual relative to the size of its terms: the sign iteration and the
/// Newton polish give ~1e-12 on these well-posed problems; 1e-8 leaves room for badly
/// scaled ones (the Crazyflie's 1/J ≈ 7e4 next to its 1/m ≈ 37).
const RICCATI_RELATIVE_RESIDUAL: f64 = 1e-8;

#[test]
fn riccati_solutions_are_accurate_stabilizing_and_positive_definite() {
    let mut problems: Vec<(String, Matrix, Matrix, Matrix, Matrix)> = Vec::new();
    for preset in Preset::ALL {
        let (a, b) = quadrotor_linearization(&preset.params());
        for (qs, rs) in [(1.0, 1.0), (100.0, 0.01), (0.1, 10.0)] {
            let q = Matrix::diag(&[qs, qs, 10.0 * qs, 1.0, 1.0, 1.0, qs, qs, qs, 0.1, 0.1, 0.1]);
            let r = Matrix::diag(&[rs, 100.0 * rs, 100.0 * rs, 1000.0 * rs]);
            problems.push((format!("{preset:?} q{qs} r{rs}"), a.clone(), b.clone(), q, r));
        }
    }
    let (a, b) = planar_linearization(0.5, 0.01);
    problems.push(("planar".into(), a, b, Matrix::diag(&[1.0, 1.0, 0.1, 0.1, 1.0, 0.1]), Matrix::diag(&[1.0, 10.0])));
    for (name, a, b, q, r) in problems {
        let sol = lqr(&a, &b, &q, &r).unwrap_or_else(|e| panic!("{name}: {e}"));
        // Recompute the residual here rather than trusting the solver's own number.
        let r_inv = r.inverse("R").unwrap();
        let pbrbp = &(&(&(&sol.p * &b) * &r_inv) * &b.t()) * &sol.p;
        let atp = &a.t() * &sol.p;
        let res = &(&(&atp + &atp.t()) - &pbrbp) + &q;
        let rel = res.norm() / (q.norm() + atp.norm() + pbrbp.norm());
        assert!(rel < RICCATI_RELATIVE_RESIDUAL, "{name}: relative residual {rel:e}");
        assert!(sol.p.asymmetry() <= 1e-12 * sol.p.max_abs(), "{name}: P not symmetric");
        let p_ev = sol.p.eigenvalues().unwrap();
        assert!(p_ev.iter().all(|e| e.0 > 0.0), "{name}: P not positive definite: {p_ev:?}");
        let closed = &a - &(&b * &sol.k);
        let ev = closed.eigenvalues().unwrap();
        assert!(ev.iter().all(|e| e.0 < 0.0), "{name}: closed loop not Hurwitz: {ev:?}");
        assert_eq!(ev.len(), a.rows());
        // K = R⁻¹ Bᵀ P.
        assert!((&sol.k - &(&(&r_inv * &b.t()) * &sol.p)).max_abs() <= 1e-9 * sol.k.max_abs());
    }
}

#[test]
fn ill_posed_designs_are_typed_errors() {
    let (a, b) = quadrotor_linearization(&Preset::Crazyflie.params());
    let q = Matrix::diag(&[1.0; 12]);
    let r = Matrix::diag(&[1.0; 4]);
    let msg = |e: Error| match e {
        Error::Design { message, .. } => message,
        other => panic!("expected a design error, got {other}"),
    };
    // Not stabilizable: no input reaches the double integrators.
    assert!(msg(lqr(&a, &Matrix::zeros(12, 4), &q, &r).unwrap_err()).contains("stabilizable"));
    let mut q_neg = q.clone();
    q_neg[(3, 3)] = -1.0;
    assert!(msg(lqr(&a, &b, &q_neg, &r).unwrap_err()).contains("positive semidefinite"));
    let mut q_asym = q.clone();
    q_asym[(0, 1)] = 0.5;
    assert!(msg(lqr(&a, &b, &q_asym, &r).unwrap_err()).contains("symmetric"));
    let mut r_zero = r.clone();
    r_zero[(2, 2)] = 0.0;
    assert!(msg(lqr(&a, &b, &q, &r_zero).unwrap_err()).contains("positive definite"));
    assert!(msg(lqr(&a, &b, &Matrix::diag(&[1.0; 5]), &r).unwrap_err()).contains("shapes"));
    // Undetectable: an unweighted unstable mode gives P that does not stabilize it.
    let a2 = Matrix::from_rows(&[vec![1.0, 0.0], vec![0.0, -1.0]]);
    let b2 = Matrix::from_rows(&[vec![0.0], vec![1.0]]);
    assert!(lqr(&a2, &b2, &Matrix::diag(&[1.0, 1.0]), &Matrix::diag(&[1.0])).is_err());
    match LqrGain::design(&Preset::Crazyflie.params(), &[1.0; 11], &[1.0; 4]).unwrap_err() {
        Error::Length { field, got, expected } => assert_eq!((field.as_str(), got, expected), ("q_diag", 11, 12)),
        e => panic!("{e}"),
    }
}

mod closed_loop {
    use super::*;
    use crate::common::{wrap, yaw_of};
    use quadbatch::{ControllerKind, InitialState, PerDrone, QuadParams, Setpoint, Sim, SimConfig, Status};

    fn lqr_config() -> SimConfig {
        SimConfig { controller: ControllerKind::Lqr, ..SimConfig::default() }
    }

    #[test]
    fn lqr_flies_steps_with_default_weights() {
        for preset in Preset::ALL {
            let targets = vec![
                Setpoint::at([1.0, 0.0, 1.0], 0.0),
                Setpoint::at([0.0, -1.0, 2.0], 0.0),
                Setpoint::at([0.0, 0.0, 1.0], 0.7),
            ];
            let mut sim = Sim::builder(3)
                .preset(preset)
                .initial(InitialState::at([0.0, 0.0, 1.0]))
                .setpoints(PerDrone::each(targets.clone()))
                .config(lqr_config())
                .build()
                .unwrap();
            sim.step(3000).unwrap(); // 6 s
            for (i, sp) in targets.iter().enumerate() {
                let s = sim.state().drone(i);
                let err = (0..3).map(|k| (s.pos[k] - sp.position[k]).powi(2)).sum::<f32>().sqrt();
                assert_eq!(sim.status(i), Status::Running);
                assert!(err < 0.01, "{preset:?} target {i}: final error {err} m");
                assert!(wrap(yaw_of(s.quat) - sp.yaw as f64).abs() < 0.01, "{preset:?} target {i}: yaw");
                assert!(sim.metrics().drone(i).settle_time[0] < 5.0, "{preset:?} target {i}: settle time");
            }
        }
    }

    /// For a 2 cm / 0.02 rad step the nonlinear closed loop stays within 3 % of the step
    /// size of the linear response `exp((A − BK) t) x0`: the neglected terms are second
    /// order in the deviation (≈ 2 % here) plus f32 rounding.
    const LINEAR_RESPONSE_FRACTION: f64 = 0.03;

    #[test]
    fn small_steps_follow_the_linear_closed_loop_response() {
        for preset in Preset::ALL {
            // No rotor lag: it is not part of the linear model.
            let params = QuadParams { tau_up: 0.0, tau_down: 0.0, ..preset.params() };
            let gain = LqrGain::default_for(&params).unwrap();
            let (a, b) = quadrotor_linearization(&params);
            let k =
                Matrix::from_rows(&gain.k.iter().map(|r| r.iter().map(|&x| x as f64).collect()).collect::<Vec<_>>());
            let acl = &a - &(&b * &k);
            let step = 0.02;
            let yaw = 0.02f32;
            let mut sim = Sim::builder(1)
                .params(params)
                .lqr_gains(gain)
                .initial(InitialState::at([0.0, 0.0, 1.0]))
                .setpoints(Setpoint::at([step as f32, -step as f32, 1.0 + step as f32], yaw))
                .config(lqr_config())
                .build()
                .unwrap();
            // Linear state of the error: x0 = [−step, +step, −step, 0, 0, 0, 0, 0, −yaw, 0, 0, 0]
            // (in the yaw frame of the setpoint: rotate the position error by −yaw).
            let (c, s) = ((yaw as f64).cos(), (yaw as f64).sin());
            let e = [-step, step, -step];
            let mut x = vec![
                c * e[0] + s * e[1],
                -s * e[0] + c * e[1],
                e[2],
                0.0,
                0.0,
                0.0,
                0.0,
                0.0,
                -(yaw as f64),
                0.0,
                0.0,
                0.0,
            ];
            let f = |x: &Vec<f64>| -> Vec<f64> { (0..12).map(|i| (0..12).map(|j| acl[(i, j)] * x[j]).sum()).collect() };
            let h = 1e-4;
            let mut worst = 0.0f64;
            for t in 0..1500 {
                for _ in 0..20 {
                    let k1 = f(&x);
                    let k2 = f(&x.iter().zip(&k1).map(|(a, b)| a + 0.5 * h * b).collect());
                    let k3 = f(&x.iter().zip(&k2).map(|(a, b)| a + 0.5 * h * b).collect());
                    let k4 = f(&x.iter().zip(&k3).map(|(a, b)| a + h * b).collect());
                    for i in 0..12 {
                        x[i] += h / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i]);
                    }
                }
                sim.step(1).unwrap();
                let d = sim.state().drone(0);
                // Back to world-frame position: p = p_d + R_z(yaw) e'.
                let p_lin = [step + c * x[0] - s * x[1], -step + s * x[0] + c * x[1], 1.0 + step + x[2]];
                let dp = (0..3).map(|k| (d.pos[k] as f64 - p_lin[k]).powi(2)).sum::<f64>().sqrt();
                worst = worst.max(dp);
                assert!(
                    dp < LINEAR_RESPONSE_FRACTION * step,
                    "{preset:?} t = {:.3}: {:?} vs linear {p_lin:?}",
                    (t + 1) as f64 * 0.002,
                    d.pos
                );
            }
            // The response is not trivial: the linear model moved most of the way.
            assert!(
                x[..3].iter().map(|v| v.abs()).fold(0.0, f64::max) < 0.2 * step,
                "{preset:?}: linear response did not settle"
            );
            eprintln!("{preset:?}: worst deviation from the linear response {worst:.2e} m for a {step} m step");
        }
    }
}
