//! The planar closed loop: steps, the integral term, figure-8 tracking with and without
//! flatness feed-forward, and the whole step against an independent f64 simulation.

use crate::common::planar::*;
use quadbatch::batch::SimConfig;
use quadbatch::model::{Integrator, GRAVITY};
use quadbatch::planar::{
    PlanarDisturbance, PlanarGains, PlanarModel, PlanarParams, PlanarPreset, PlanarReference, PlanarState,
};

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
    // Instant rotors, no drag: the controller's model is exact, and the flatness feed-forward
    // leaves only the zero-order hold and f32 rounding.
    let (full, acc_only, none) = figure8_cases(&ideal());
    println!("figure-8 RMS, ideal rotors: full feed-forward {full:.5} m, acceleration only {acc_only:.5} m, none {none:.4} m");
    assert!(full < 0.1 * acc_only && full < 2e-3, "flatness feed-forward: {full} m vs {acc_only} m without");
    assert!(acc_only < 0.5 * none, "acceleration feed-forward: {acc_only} m vs {none} m without");
    // With the preset's 20/40 ms rotor lag (not in the controller's model) the lag dominates what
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

/// The library's planar step written again in f64 with std trigonometry and angle
/// wrapping: the cascaded flatness controller (torque feed-forward with the derived sign)
/// every `dec` steps → B⁻¹ and clamp → exact thrust lag → RK4 of the rigid-body
/// equations `m v̇ = T y_b − m g ŷ`, `J ω̇ = τ` with drag, wrench held. Returns `[px, py, vx, vy, θ, ω]` after each step.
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
