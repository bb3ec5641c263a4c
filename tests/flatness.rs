//! The 3-D flatness map against finite differences and an independent integration.

use quadbatch::control::flatness::{flat_to_state, state_to_flat_acc_jerk, FlatOutput};
use quadbatch::model::GRAVITY;

const MASS: f64 = 0.5;
const J: [f64; 3] = [2.3e-3, 2.5e-3, 4.0e-3];

/// A smooth flat trajectory with closed-form derivatives: sums of sines per axis, yaw too.
fn flat(t: f64) -> FlatOutput {
    // (amplitude, angular frequency, phase) per axis.
    let terms =
        [[(0.8, 1.3, 0.2), (0.2, 3.1, 1.0)], [(0.6, 1.7, -0.4), (0.15, 2.3, 0.3)], [(0.3, 0.9, 0.5), (0.1, 2.9, -1.2)]];
    let mut d = [[0.0; 3]; 5];
    for (axis, ts) in terms.iter().enumerate() {
        for &(a, w, ph) in ts {
            let (s, c) = (w * t + ph).sin_cos();
            d[0][axis] += a * s;
            d[1][axis] += a * w * c;
            d[2][axis] -= a * w * w * s;
            d[3][axis] -= a * w * w * w * c;
            d[4][axis] += a * w * w * w * w * s;
        }
    }
    let (ya, yw) = (0.7, 1.1);
    FlatOutput {
        pos: d[0],
        vel: d[1],
        acc: d[2],
        jerk: d[3],
        snap: d[4],
        yaw: ya * (yw * t).sin(),
        yaw_rate: ya * yw * (yw * t).cos(),
        yaw_acc: -ya * yw * yw * (yw * t).sin(),
    }
}

fn quat_mul(a: [f64; 4], b: [f64; 4]) -> [f64; 4] {
    let [ax, ay, az, aw] = a;
    let [bx, by, bz, bw] = b;
    [
        aw * bx + ax * bw + ay * bz - az * by,
        aw * by - ax * bz + ay * bw + az * bx,
        aw * bz + ax * by - ay * bx + az * bw,
        aw * bw - ax * bx - ay * by - az * bz,
    ]
}

fn conj(q: [f64; 4]) -> [f64; 4] {
    [-q[0], -q[1], -q[2], q[3]]
}

/// Rotation matrix (body → world) of `[x, y, z, w]`.
fn matrix(q: [f64; 4]) -> [[f64; 3]; 3] {
    let [x, y, z, w] = q;
    [
        [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - w * z), 2.0 * (x * z + w * y)],
        [2.0 * (x * y + w * z), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - w * x)],
        [2.0 * (x * z - w * y), 2.0 * (y * z + w * x), 1.0 - 2.0 * (x * x + y * y)],
    ]
}

#[test]
fn body_rates_and_angular_acceleration_match_finite_differences() {
    let h = 1e-4;
    let mut worst = [0.0f64; 3];
    for i in 0..200 {
        let t = 0.05 * i as f64;
        let s = |t: f64| flat_to_state(&flat(t), MASS, J);
        let (sm, s0, sp) = (s(t - h), s(t), s(t + h));
        // Body rates from the attitude: ω = 2 vec(q* ⊗ q̇).
        let qdot: [f64; 4] = std::array::from_fn(|k| (sp.quat[k] - sm.quat[k]) / (2.0 * h));
        let w = quat_mul(conj(s0.quat), qdot);
        for k in 0..3 {
            worst[0] = worst[0].max((2.0 * w[k] - s0.omega[k]).abs());
            worst[1] = worst[1].max(((sp.omega[k] - sm.omega[k]) / (2.0 * h) - s0.omega_dot[k]).abs());
        }
        // Thrust along body z makes exactly the flat acceleration and jerk.
        let t_rate = (sp.thrust - sm.thrust) / (2.0 * h);
        let [a, j] = state_to_flat_acc_jerk(s0.quat, s0.omega, s0.thrust, t_rate, MASS);
        let f = flat(t);
        for k in 0..3 {
            worst[2] = worst[2].max((a[k] - f.acc[k]).abs()).max((j[k] - f.jerk[k]).abs());
        }
        // Body z along a + g e3, heading along ψ (x_b's projection).
        let r = matrix(s0.quat);
        let n = (f.acc[0].powi(2) + f.acc[1].powi(2) + (f.acc[2] + GRAVITY).powi(2)).sqrt();
        assert!((r[0][2] - f.acc[0] / n).abs() < 1e-12 && (r[2][2] - (f.acc[2] + GRAVITY) / n).abs() < 1e-12);
        assert!((s0.thrust - MASS * n).abs() < 1e-12);
    }
    assert!(worst[0] < 1e-6, "body rates vs FD of the attitude: {}", worst[0]);
    assert!(worst[1] < 1e-5, "angular acceleration vs FD of the rates: {}", worst[1]);
    assert!(worst[2] < 1e-6, "acceleration/jerk from the state: {}", worst[2]);
}

/// Rigid-body derivative with rotation matrices (independent of the library):
/// `ṗ = v`, `v̇ = T/m R e3 − g e3`, `Ṙ = R S(ω)`, `J ω̇ = (J ω) × ω + τ`.
fn rhs(x: &[f64; 18], thrust: f64, tau: [f64; 3]) -> [f64; 18] {
    let r = |i: usize, j: usize| x[6 + 3 * i + j];
    let w = [x[15], x[16], x[17]];
    let mut d = [0.0; 18];
    for k in 0..3 {
        d[k] = x[3 + k];
        d[3 + k] = thrust / MASS * r(k, 2) - if k == 2 { GRAVITY } else { 0.0 };
    }
    // (R S(ω))_ij = Σ_k R_ik S_kj, S = [[0,−wz,wy],[wz,0,−wx],[−wy,wx,0]].
    let s = [[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]];
    for i in 0..3 {
        for j in 0..3 {
            d[6 + 3 * i + j] = (0..3).map(|k| r(i, k) * s[k][j]).sum();
        }
    }
    let jw = [J[0] * w[0], J[1] * w[1], J[2] * w[2]];
    let c = [jw[1] * w[2] - jw[2] * w[1], jw[2] * w[0] - jw[0] * w[2], jw[0] * w[1] - jw[1] * w[0]];
    for k in 0..3 {
        d[15 + k] = (c[k] + tau[k]) / J[k];
    }
    d
}

#[test]
fn integrating_the_flat_inputs_reproduces_the_flat_trajectory() {
    let s0 = flat_to_state(&flat(0.0), MASS, J);
    let r0 = matrix(s0.quat);
    let mut x = [0.0; 18];
    x[..3].copy_from_slice(&s0.pos);
    x[3..6].copy_from_slice(&s0.vel);
    for i in 0..3 {
        for j in 0..3 {
            x[6 + 3 * i + j] = r0[i][j];
        }
    }
    x[15..].copy_from_slice(&s0.omega);
    let inputs = |t: f64| {
        let s = flat_to_state(&flat(t), MASS, J);
        (s.thrust, s.torque)
    };
    let h = 1e-3;
    let (mut worst_p, mut worst_r) = (0.0f64, 0.0f64);
    for n in 0..3000 {
        let t = n as f64 * h;
        let add = |x: &[f64; 18], d: &[f64; 18], s: f64| std::array::from_fn::<f64, 18, _>(|k| x[k] + s * d[k]);
        let (u0, uh, u1) = (inputs(t), inputs(t + 0.5 * h), inputs(t + h));
        let k1 = rhs(&x, u0.0, u0.1);
        let k2 = rhs(&add(&x, &k1, 0.5 * h), uh.0, uh.1);
        let k3 = rhs(&add(&x, &k2, 0.5 * h), uh.0, uh.1);
        let k4 = rhs(&add(&x, &k3, h), u1.0, u1.1);
        x = std::array::from_fn(|k| x[k] + h / 6.0 * (k1[k] + 2.0 * k2[k] + 2.0 * k3[k] + k4[k]));
        let f = flat(t + h);
        let want = matrix(flat_to_state(&f, MASS, J).quat);
        for k in 0..3 {
            worst_p = worst_p.max((x[k] - f.pos[k]).abs());
            for j in 0..3 {
                worst_r = worst_r.max((x[6 + 3 * k + j] - want[k][j]).abs());
            }
        }
    }
    // Open loop for 3 s: any wrong sign in ω, ω̇ or τ grows into a large error.
    assert!(worst_p < 1e-6, "position drift {worst_p} m");
    assert!(worst_r < 1e-6, "attitude drift {worst_r}");
}
