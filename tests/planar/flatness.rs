//! Differential flatness of the planar drone: the flatness map, its rates, and its
//! inputs flown open loop.

use crate::common::planar::*;
use quadbatch::model::{Integrator, GRAVITY};
use quadbatch::planar::{
    flat_to_state, planar_integrate, state_to_flat, PlanarDisturbance, PlanarFlatState, PlanarPreset, PlanarReference,
    PlanarWrench,
};
use quadbatch::trajectory::{min_snap, Boundary};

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
/// evaluated at each stage's time, so 4th order), of the rigid-body equations
/// `m v̇ = T y_b − m g ŷ`, `J ω̇ = τ` with the test's own trigonometry. `alpha_sign = −1`
/// flips the sign of the derived `α` (the sign error of `τ_d = +(…)/T`).
fn fly_flat_inputs(traj: &Trajectory<'_>, duration: f64, alpha_sign: f64) -> (f64, f64) {
    let p = PlanarPreset::Crazyflie.params();
    let (m, j) = (p.mass as f64, p.inertia as f64);
    let inputs = |t: f64| {
        let flat = traj(t);
        let fs = flat_to_state(&flat, m, j).unwrap();
        // α as derived is −(s·x + 2 (j·y) ω)/c; `τ_d = +(…)/T` flips the whole bracket.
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
        // With the flipped sign of the torque feed-forward the drone leaves the trajectory.
        let (wrong, _) = fly_flat_inputs(traj, duration, -1.0);
        println!("  with the flipped sign: {wrong:.2e} m");
        assert!(wrong > 1e-2, "{name}: the flipped sign should not fly the trajectory (error {wrong} m)");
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
