//! Closed loops through the API: a PD policy written here outputting collective thrust
//! and body rates, and one outputting rotor thrusts, hover every drone; and the
//! body-rate controller's command against its formula.

use quadbatch::control::Reference;
use quadbatch::env::{ActionMode, EnvConfig, VecEnv};
use quadbatch::{ControllerKind, InitialState, Sim, SimConfig};

const G: f32 = 9.80665;

/// One row's position error, velocity, rotation matrix (row-major) and body rates.
fn parse(row: &[f32]) -> ([f32; 3], [f32; 3], [f32; 9], [f32; 3]) {
    let e = [row[0], row[1], row[2]];
    let v = [row[3], row[4], row[5]];
    let r: [f32; 9] = std::array::from_fn(|k| row[6 + k]);
    let w = [row[15], row[16], row[17]];
    (e, v, r, w)
}

/// The desired acceleration of a PD position loop, and the rotation error to a level
/// heading along world x with body z along it: `e_R = ½ vee(R_dᵀ R − Rᵀ R_d)`.
fn pd(e: [f32; 3], v: [f32; 3], r: &[f32; 9], kp: f32, kd: f32) -> ([f32; 3], [f32; 3]) {
    let acc: [f32; 3] = std::array::from_fn(|k| -kp * e[k] - kd * v[k] + if k == 2 { G } else { 0.0 });
    let n = (acc[0] * acc[0] + acc[1] * acc[1] + acc[2] * acc[2]).sqrt();
    let z = acc.map(|x| x / n);
    let cross =
        |a: [f32; 3], b: [f32; 3]| [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
    let unit = |a: [f32; 3]| {
        let n = (a[0] * a[0] + a[1] * a[1] + a[2] * a[2]).sqrt();
        a.map(|x| x / n)
    };
    let y = unit(cross(z, [1.0, 0.0, 0.0]));
    let x = cross(y, z);
    // R_d columns x, y, z.
    let rd = [x[0], y[0], z[0], x[1], y[1], z[1], x[2], y[2], z[2]];
    let m =
        |i: usize, j: usize| (0..3).map(|k| rd[3 * k + i] * r[3 * k + j] - r[3 * k + i] * rd[3 * k + j]).sum::<f32>();
    (acc, [0.5 * m(2, 1), 0.5 * m(0, 2), 0.5 * m(1, 0)])
}

#[test]
fn a_pd_policy_through_ctbr_hovers_every_drone() {
    let n = 256;
    let config = EnvConfig { max_episode_steps: 10_000, ..EnvConfig::default() };
    let limits = config.limits;
    let mut env = VecEnv::new(n, config).expect("env");
    let model = env.sim().batch().models()[0];
    let c_max = 4.0 * model.thrust_max / model.mass;
    let mut obs = env.reset(Some(1), None).expect("reset");
    let d = env.obs_dim();
    for _ in 0..150 {
        let actions: Vec<f32> = obs
            .chunks(d)
            .flat_map(|row| {
                let (e, v, r, _) = parse(row);
                let (acc, e_r) = pd(e, v, &r, 4.0, 3.0);
                // Collective along the current body z; rates proportional to the rotation error.
                let c = acc[0] * r[2] + acc[1] * r[5] + acc[2] * r[8];
                let rates: [f32; 3] = std::array::from_fn(|k| -8.0 * e_r[k]);
                [
                    2.0 * c / c_max - 1.0,
                    rates[0] / limits.rates[0],
                    rates[1] / limits.rates[1],
                    rates[2] / limits.rates[2],
                ]
            })
            .collect();
        let out = env.step(&actions).expect("step");
        assert!(!out.terminated.iter().any(|&t| t), "a drone terminated");
        obs = out.obs;
    }
    let worst =
        obs.chunks(d).map(|row| (row[0] * row[0] + row[1] * row[1] + row[2] * row[2]).sqrt()).fold(0.0, f32::max);
    assert!(worst < 0.02, "worst position error after 3 s: {worst} m");
}

#[test]
fn a_pd_policy_through_rotor_thrusts_hovers_every_drone() {
    let n = 64;
    // 250 Hz policy: the rotor commands are held between env steps.
    let config = EnvConfig {
        action: ActionMode::RotorThrusts,
        decimation: 2,
        max_episode_steps: 100_000,
        ..EnvConfig::default()
    };
    let mut env = VecEnv::new(n, config).expect("env");
    let model = env.sim().batch().models()[0];
    let mut obs = env.reset(Some(2), None).expect("reset");
    let d = env.obs_dim();
    for _ in 0..750 {
        let actions: Vec<f32> = obs
            .chunks(d)
            .flat_map(|row| {
                let (e, v, r, w) = parse(row);
                let (acc, e_r) = pd(e, v, &r, 4.0, 3.0);
                let thrust = model.mass * (acc[0] * r[2] + acc[1] * r[5] + acc[2] * r[8]);
                let torque: [f32; 3] = std::array::from_fn(|k| model.inertia[k] * (-150.0 * e_r[k] - 20.0 * w[k]));
                model
                    .thrusts_from_wrench(thrust, torque)
                    .map(|t| 2.0 * (t - model.thrust_min) / (model.thrust_max - model.thrust_min) - 1.0)
            })
            .collect();
        let out = env.step(&actions).expect("step");
        assert!(!out.terminated.iter().any(|&t| t), "a drone terminated");
        obs = out.obs;
    }
    let worst =
        obs.chunks(d).map(|row| (row[0] * row[0] + row[1] * row[1] + row[2] * row[2]).sqrt()).fold(0.0, f32::max);
    assert!(worst < 0.02, "worst position error after 3 s: {worst} m");
}

/// After one control step from rates `ω_0`, the rotor commands are the allocation of
/// `T = m c`, `τ = J (k_d ∘ (ω_d − ω_0)) − (J ω_0) × ω_0`, computed here in f64.
#[test]
fn the_rate_controller_commands_its_formula() {
    let config = SimConfig { controller: ControllerKind::Rate, ..SimConfig::default() };
    let w0 = [0.3f32, -0.2, 0.1];
    let mut sim =
        Sim::builder(1).config(config).initial(InitialState::at([0.0, 0.0, 1.0]).with_omega(w0)).build().expect("sim");
    let (c, wd) = (10.5f32, [1.0f32, -0.5, 0.4]);
    sim.set_references(&[Reference::rate_command([0.0, 0.0, 1.0], c, wd)]).expect("command");
    sim.step(1).expect("step");
    let m = sim.batch().models()[0];
    let kd = sim.batch().gains()[0].kd_att;
    let j = m.inertia.map(|x| x as f64);
    let w = w0.map(|x| x as f64);
    let jw = [j[0] * w[0], j[1] * w[1], j[2] * w[2]];
    let gyro = [jw[1] * w[2] - jw[2] * w[1], jw[2] * w[0] - jw[0] * w[2], jw[0] * w[1] - jw[1] * w[0]];
    let tau: [f32; 3] = std::array::from_fn(|k| (j[k] * kd[k] as f64 * (wd[k] as f64 - w[k]) - gyro[k]) as f32);
    let thrusts = m.thrusts_from_wrench(m.mass * c, tau);
    for k in 0..4 {
        assert!(thrusts[k] > m.thrust_min && thrusts[k] < m.thrust_max, "the case saturates");
        let want = (thrusts[k] / m.k_f).sqrt();
        let got = sim.state().rotor_cmd[k][0];
        assert!((got - want).abs() < 1e-4 * want, "rotor {k}: {got} vs {want}");
    }
}

/// 3 000 drones (the actions pass runs on several threads), each with its own action,
/// some out of range, two not finite: every running drone's reference in the batch is
/// its own CTBR command (clipped action, its target), the invalid ones are held with
/// their reference as it was, and the batch's shared reference became one per drone.
#[test]
fn every_drone_gets_its_own_ctbr_command_in_the_batch() {
    let n = 3000;
    let config = EnvConfig::default();
    let limits = config.limits;
    let mut env = VecEnv::new(n, config).expect("env");
    assert_eq!(env.sim().batch().references().len(), 1, "the builder's references are shared");
    let before = env.sim().batch().references()[0];
    let model = env.sim().batch().models()[0];
    let invalid = [7, n - 1];
    let actions: Vec<f32> = (0..n)
        .flat_map(|i| {
            let a = |k: usize| 1.3 * (((i * 7 + k * 13) % 29) as f32 / 14.0 - 1.0);
            if invalid.contains(&i) {
                [f32::NAN, 0.0, 0.0, 0.0]
            } else {
                [a(0), a(1), a(2), a(3)]
            }
        })
        .collect();
    let out = env.step(&actions).expect("step");
    let refs = env.sim().batch().references();
    assert_eq!(refs.len(), n);
    for i in 0..n {
        if invalid.contains(&i) {
            assert_eq!(out.reason[i], quadbatch::env::EndReason::InvalidAction as u8, "drone {i}");
            assert_eq!(refs[i], before, "drone {i}: a held drone's reference changed");
            continue;
        }
        let a: [f32; 4] = std::array::from_fn(|k| actions[4 * i + k].clamp(-1.0, 1.0));
        let collective = 0.5 * (a[0] + 1.0) * 4.0 * model.thrust_max / model.mass;
        let rates = std::array::from_fn(|k| a[k + 1] * limits.rates[k]);
        assert_eq!(refs[i], Reference::rate_command(env.target(i), collective, rates), "drone {i}");
        assert_eq!(out.reason[i], 0, "drone {i}");
    }
}
