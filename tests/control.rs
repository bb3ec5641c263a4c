//! Closed-loop behaviour of the cascaded controller, and an independent f64 check.

use crate::common::{wrap, yaw_of};
use quadbatch::model::GRAVITY;
use quadbatch::{
    Disturbance, Gains, InitialState, Integrator, PerDrone, Preset, QuadParams, Setpoint, Sim, SimConfig, Status,
};

#[test]
fn one_metre_steps_and_yaw_step_settle_for_both_presets() {
    for preset in Preset::ALL {
        let start = [0.0, 0.0, 1.0];
        let targets = [
            Setpoint::at([1.0, 0.0, 1.0], 0.0),
            Setpoint::at([0.0, 1.0, 1.0], 0.0),
            Setpoint::at([0.0, 0.0, 2.0], 0.0),
            Setpoint::at([0.0, 0.0, 0.0], 0.0),
            Setpoint::at(start, 1.0),
            Setpoint::at(start, -2.5),
        ];
        let mut sim = Sim::builder(targets.len())
            .preset(preset)
            .initial(InitialState::at(start))
            .setpoints(PerDrone::each(targets.to_vec()))
            .build()
            .unwrap();
        sim.step(2500).unwrap(); // 5 s
        for (i, sp) in targets.iter().enumerate() {
            let s = sim.state().drone(i);
            let m = sim.metrics().drone(i);
            let err = (0..3).map(|k| (s.pos[k] - sp.position[k]).powi(2)).sum::<f32>().sqrt();
            let yaw_err = wrap(yaw_of(s.quat) - sp.yaw as f64).abs();
            assert_eq!(sim.status(i), Status::Running);
            assert!(err < 0.01, "{preset:?} target {i}: final error {err} m");
            assert!(yaw_err < 0.01, "{preset:?} target {i}: final yaw error {yaw_err} rad");
            // Settles within the 5 cm band in under 3 s, with little overshoot.
            assert!(m.settle_time[0] < 3.0, "{preset:?} target {i}: settle time {} s", m.settle_time[0]);
            let initial_err = (0..3).map(|k| (start[k] - sp.position[k]).powi(2)).sum::<f32>().sqrt();
            assert!(m.err_max[0] <= initial_err + 0.05, "{preset:?} target {i}: overshoot to {} m", m.err_max[0]);
            // "Without saturating for long": under 0.25 s of clamped commands.
            assert!(m.sat_time[0] < 0.25, "{preset:?} target {i}: saturated for {} s", m.sat_time[0]);
        }
    }
}

#[test]
fn integral_term_removes_steady_state_error_under_a_constant_force() {
    let preset = Preset::Crazyflie;
    let push = Disturbance { force: [0.02, -0.01, -0.03], torque: [0.0; 3] }; // ~10 % of weight
    let p = InitialState::at([0.0, 0.0, 1.0]);
    let mut with_i = preset.gains();
    with_i.ki_pos = [4.0, 4.0, 6.0];
    let mut sim = Sim::builder(2)
        .initial(p)
        .disturbances(push)
        .gains(PerDrone::each(vec![preset.gains(), with_i]))
        .build()
        .unwrap();
    sim.step(5000).unwrap(); // 10 s
    let err = |i: usize| {
        let s = sim.state().drone(i);
        ((s.pos[0]).powi(2) + (s.pos[1]).powi(2) + (s.pos[2] - 1.0).powi(2)).sqrt()
    };
    // PD alone: the offset is f/(m kp) per axis, about 0.1 m here.
    let f = push.force;
    let g = preset.gains();
    let m = preset.params().mass;
    let pd_offset =
        ((f[0] / m / g.kp_pos[0]).powi(2) + (f[1] / m / g.kp_pos[1]).powi(2) + (f[2] / m / g.kp_pos[2]).powi(2)).sqrt();
    assert!((err(0) - pd_offset).abs() < 0.1 * pd_offset, "PD offset {} vs predicted {pd_offset}", err(0));
    assert!(err(1) < 0.01 * pd_offset, "PID leaves {} m", err(1));
}

#[test]
fn controller_runs_at_its_decimated_rate_with_zero_order_hold() {
    let config = SimConfig { ctrl_decimation: 5, ..SimConfig::default() };
    let mut sim = Sim::builder(1).initial(InitialState::at([0.0, 0.0, 0.5])).config(config).build().unwrap();
    let mut changes = Vec::new();
    let mut last = sim.state().drone(0).rotor_cmd;
    for step in 0..40 {
        sim.step(1).unwrap();
        let cmd = sim.state().drone(0).rotor_cmd;
        if cmd != last {
            changes.push(step);
        }
        last = cmd;
    }
    assert_eq!(changes, vec![0, 5, 10, 15, 20, 25, 30, 35]);
    sim.step(2500).unwrap();
    assert!((sim.state().pos[2][0] - 1.0).abs() < 0.01, "100 Hz control did not settle");
}

/// An independent f64 simulation of the same closed loop: rotation matrices instead of
/// quaternions, Rodrigues' formula for the desired attitude, the SO(3) error from its
/// definition, and 20 RK4 sub-steps per control step.
mod reference {
    use super::*;

    pub type M3 = [[f64; 3]; 3];

    pub fn mat_mul(a: &M3, b: &M3) -> M3 {
        std::array::from_fn(|i| std::array::from_fn(|j| (0..3).map(|k| a[i][k] * b[k][j]).sum()))
    }
    pub fn mat_vec(a: &M3, v: [f64; 3]) -> [f64; 3] {
        std::array::from_fn(|i| (0..3).map(|k| a[i][k] * v[k]).sum())
    }
    pub fn transpose(a: &M3) -> M3 {
        std::array::from_fn(|i| std::array::from_fn(|j| a[j][i]))
    }
    fn cross(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    }
    fn skew(w: [f64; 3]) -> M3 {
        [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]]
    }
    /// Rotation by `angle` about unit `axis` (Rodrigues).
    fn rodrigues(axis: [f64; 3], angle: f64) -> M3 {
        let k = skew(axis);
        let k2 = mat_mul(&k, &k);
        let (s, c) = angle.sin_cos();
        std::array::from_fn(|i| {
            std::array::from_fn(|j| if i == j { 1.0 } else { 0.0 } + s * k[i][j] + (1.0 - c) * k2[i][j])
        })
    }
    fn orthonormalize(r: &M3) -> M3 {
        // Gram–Schmidt on the columns.
        let col = |j: usize| [r[0][j], r[1][j], r[2][j]];
        let norm = |v: [f64; 3]| {
            let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
            v.map(|x| x / n)
        };
        let x = norm(col(0));
        let d = x[0] * col(1)[0] + x[1] * col(1)[1] + x[2] * col(1)[2];
        let y = norm([col(1)[0] - d * x[0], col(1)[1] - d * x[1], col(1)[2] - d * x[2]]);
        let z = cross(x, y);
        std::array::from_fn(|i| [x[i], y[i], z[i]])
    }

    #[derive(Clone, Copy)]
    pub struct State {
        pub p: [f64; 3],
        pub v: [f64; 3],
        pub r: M3,
        pub w: [f64; 3],
        pub n: [f64; 4],
    }

    pub struct Plant {
        pub params: QuadParams,
        pub gains: Gains,
        pub b: M3x4,
        pub b_inv: [[f64; 4]; 4],
    }
    pub type M3x4 = [[f64; 4]; 4];

    impl Plant {
        pub fn new(params: QuadParams, gains: Gains) -> Self {
            let mixer = params.mixer().unwrap();
            Plant { params, gains, b: mixer.matrix, b_inv: mixer.inverse }
        }

        /// Commanded rotor speeds.
        pub fn control(&self, s: &State, target: [f64; 3], yaw: f64) -> [f64; 4] {
            let (g, pa) = (&self.gains, &self.params);
            let f = |a: [f32; 3]| a.map(|x| x as f64);
            let (kp, kd, kpa, kda) = (f(g.kp_pos), f(g.kd_pos), f(g.kp_att), f(g.kd_att));
            let fd: [f64; 3] = std::array::from_fn(
                |k| if k == 2 { GRAVITY } else { 0.0 } - kp[k] * (s.p[k] - target[k]) - kd[k] * s.v[k],
            );
            let z = [s.r[0][2], s.r[1][2], s.r[2][2]];
            let thrust = pa.mass as f64 * (fd[0] * z[0] + fd[1] * z[1] + fd[2] * z[2]);
            let nf = (fd[0] * fd[0] + fd[1] * fd[1] + fd[2] * fd[2]).sqrt();
            let zd = fd.map(|x| x / nf);
            let axis = cross([0.0, 0.0, 1.0], zd);
            let sn = (axis[0] * axis[0] + axis[1] * axis[1]).sqrt();
            let tilt = if sn < 1e-12 {
                rodrigues([1.0, 0.0, 0.0], 0.0)
            } else {
                rodrigues(axis.map(|x| x / sn), sn.atan2(zd[2]))
            };
            let rd = mat_mul(&tilt, &rodrigues([0.0, 0.0, 1.0], yaw));
            let m1 = mat_mul(&transpose(&rd), &s.r);
            let m2 = mat_mul(&transpose(&s.r), &rd);
            let e = [0.5 * (m1[2][1] - m2[2][1]), 0.5 * (m1[0][2] - m2[0][2]), 0.5 * (m1[1][0] - m2[1][0])];
            let j = f(pa.inertia);
            let alpha: [f64; 3] = std::array::from_fn(|k| -kpa[k] * e[k] - kda[k] * s.w[k]);
            let jw = [j[0] * s.w[0], j[1] * s.w[1], j[2] * s.w[2]];
            let gyro = cross(jw, s.w);
            let tau: [f64; 3] = std::array::from_fn(|k| j[k] * alpha[k] - gyro[k]);
            let wrench = [thrust, tau[0], tau[1], tau[2]];
            std::array::from_fn(|i| {
                let t: f64 = (0..4).map(|c| self.b_inv[i][c] * wrench[c]).sum();
                (t.clamp(pa.thrust_min as f64, pa.thrust_max as f64) / pa.thrust_coeff as f64).sqrt()
            })
        }

        fn deriv(&self, s: &State, thrust: f64, tau: [f64; 3]) -> ([f64; 3], [f64; 3], M3, [f64; 3]) {
            let pa = &self.params;
            let rt_v = mat_vec(&transpose(&s.r), s.v);
            let drag_b: [f64; 3] = std::array::from_fn(|k| -(pa.drag[k] as f64) * rt_v[k]);
            let drag_w = mat_vec(&s.r, drag_b);
            let m = pa.mass as f64;
            let acc: [f64; 3] =
                std::array::from_fn(|k| (s.r[k][2] * thrust + drag_w[k]) / m - if k == 2 { GRAVITY } else { 0.0 });
            let rdot = mat_mul(&s.r, &skew(s.w));
            let j = pa.inertia.map(|x| x as f64);
            let jw = [j[0] * s.w[0], j[1] * s.w[1], j[2] * s.w[2]];
            let gyro = cross(jw, s.w);
            let wdot: [f64; 3] = std::array::from_fn(|k| (gyro[k] + tau[k]) / j[k]);
            (s.v, acc, rdot, wdot)
        }

        /// One control step of `dt`: lag (exact), then 20 RK4 sub-steps with the wrench held.
        pub fn step(&self, s: &mut State, n_cmd: [f64; 4], dt: f64) {
            let pa = &self.params;
            for i in 0..4 {
                let tau = if n_cmd[i] > s.n[i] { pa.tau_up } else { pa.tau_down } as f64;
                s.n[i] = n_cmd[i] + (s.n[i] - n_cmd[i]) * (-dt / tau).exp();
            }
            let t: [f64; 4] = s.n.map(|n| pa.thrust_coeff as f64 * n * n);
            let w: [f64; 4] = std::array::from_fn(|r| (0..4).map(|c| self.b[r][c] * t[c]).sum());
            let h = dt / 20.0;
            for _ in 0..20 {
                let add = |a: &State, d: &([f64; 3], [f64; 3], M3, [f64; 3]), k: f64| State {
                    p: std::array::from_fn(|i| a.p[i] + k * d.0[i]),
                    v: std::array::from_fn(|i| a.v[i] + k * d.1[i]),
                    r: std::array::from_fn(|i| std::array::from_fn(|j| a.r[i][j] + k * d.2[i][j])),
                    w: std::array::from_fn(|i| a.w[i] + k * d.3[i]),
                    n: a.n,
                };
                let tau = [w[1], w[2], w[3]];
                let k1 = self.deriv(s, w[0], tau);
                let k2 = self.deriv(&add(s, &k1, h / 2.0), w[0], tau);
                let k3 = self.deriv(&add(s, &k2, h / 2.0), w[0], tau);
                let k4 = self.deriv(&add(s, &k3, h), w[0], tau);
                let comb = |a: f64, b: f64, c: f64, d: f64| (a + 2.0 * b + 2.0 * c + d) * h / 6.0;
                for i in 0..3 {
                    s.p[i] += comb(k1.0[i], k2.0[i], k3.0[i], k4.0[i]);
                    s.v[i] += comb(k1.1[i], k2.1[i], k3.1[i], k4.1[i]);
                    s.w[i] += comb(k1.3[i], k2.3[i], k3.3[i], k4.3[i]);
                    for j in 0..3 {
                        s.r[i][j] += comb(k1.2[i][j], k2.2[i][j], k3.2[i][j], k4.2[i][j]);
                    }
                }
                s.r = orthonormalize(&s.r);
            }
        }
    }
}

/// Agreement of the f32 batch (RK4, dt = 2 ms) with the f64 fine-step reference: the
/// differences are f32 rounding and RK4 truncation, both far below a millimetre on a
/// contracting closed loop (measured: ~1e-6 m); a wrong sign or frame anywhere gives
/// centimetres at least.
const REFERENCE_POSITION_TOL_M: f64 = 1e-4;
const REFERENCE_ATTITUDE_TOL: f64 = 1e-4;

#[test]
fn closed_loop_agrees_with_an_independent_f64_integration() {
    for preset in Preset::ALL {
        let params = preset.params();
        let gains = preset.gains();
        let (start, target, yaw) = ([0.2f32, -0.1, 1.0], [1.0f32, -0.5, 1.6], 0.8f32);
        let dt = 0.002;
        let mut sim = Sim::builder(1)
            .preset(preset)
            .initial(InitialState { position: start, velocity: [0.3, 0.0, -0.2], ..Default::default() })
            .setpoints(Setpoint::at(target, yaw))
            .config(SimConfig { dt, integrator: Integrator::Rk4, ..SimConfig::default() })
            .build()
            .unwrap();
        let plant = reference::Plant::new(params, gains);
        let hover = ((params.mass as f64 * GRAVITY / 4.0) / params.thrust_coeff as f64).sqrt();
        let mut s = reference::State {
            p: start.map(|x| x as f64),
            v: [0.3, 0.0, -0.2],
            r: [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
            w: [0.0; 3],
            n: [hover; 4],
        };
        let mut worst = (0.0f64, 0.0f64);
        for step in 0..1500 {
            let cmd = plant.control(&s, target.map(|x| x as f64), yaw as f64);
            plant.step(&mut s, cmd, dt as f64);
            sim.step(1).unwrap();
            if step % 25 == 24 {
                let d = sim.state().drone(0);
                let dp = (0..3).map(|k| (d.pos[k] as f64 - s.p[k]).powi(2)).sum::<f64>().sqrt();
                let q =
                    quadbatch::math::Quat::new(d.quat[0] as f64, d.quat[1] as f64, d.quat[2] as f64, d.quat[3] as f64)
                        .to_matrix();
                let dr = (0..3)
                    .flat_map(|i| (0..3).map(move |j| (i, j)))
                    .map(|(i, j)| (q[i][j] - s.r[i][j]).abs())
                    .fold(0.0, f64::max);
                worst = (worst.0.max(dp), worst.1.max(dr));
                assert!(
                    dp < REFERENCE_POSITION_TOL_M,
                    "{preset:?} t = {:.2} s: position differs by {dp} m ({:?} vs {:?})",
                    sim.time(),
                    d.pos,
                    s.p
                );
                assert!(dr < REFERENCE_ATTITUDE_TOL, "{preset:?} t = {:.2} s: attitude differs by {dr}", sim.time());
            }
        }
        // The manoeuvre really happened (the comparison is not between two hovering drones).
        assert!((s.p[0] - 1.0).abs() < 0.02 && (s.p[2] - 1.6).abs() < 0.02, "{preset:?}: reference ended at {:?}", s.p);
        eprintln!(
            "{preset:?}: worst difference to the f64 reference: {:.2e} m, {:.2e} (rotation entries)",
            worst.0, worst.1
        );
    }
}
