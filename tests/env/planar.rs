//! The planar drone's env: observation columns against a hand computation from the
//! state, each reward term against its formula, PD policies written here hovering every
//! drone through rotor thrusts and through collective thrust + pitch rate, the pitch-rate
//! loop's command against its formula, reproducibility at 1 and 2 threads and split over
//! two envs, the randomized parameters and reset draws inside their ranges, the
//! terminations, and bad input.

use super::random_action;
use quadbatch::env::{
    planar_hover_collective_action, EndReason, PlanarActionMode, PlanarEnvConfig, PlanarVecEnv, RewardConfig,
    StepResult, Task, VecEnv,
};
use quadbatch::planar::{PlanarInitialState, PlanarReference};
use quadbatch::{ControllerKind, Error, PlanarSim, SimConfig};

const G: f32 = 9.80665;

/// Short episodes with every random draw on.
fn busy() -> PlanarEnvConfig {
    let mut c = PlanarEnvConfig { max_episode_steps: 12, seed: 41, ..PlanarEnvConfig::default() };
    c.randomize.mass = 0.2.into();
    c.randomize.inertia = 0.3.into();
    c.randomize.thrust_coeff = 0.1.into();
    c.randomize.rotor_tau = 0.3.into();
    c.randomize.drag = 0.5.into();
    c.observation.noise.position = 0.01;
    c.observation.noise.attitude = 0.02;
    c.observation.rotor_speeds = true;
    c
}

fn actions(n: usize, s: usize, offset: usize, scale: f32) -> Vec<f32> {
    (0..2 * n).map(|k| scale * random_action(offset + k / 2, s, k % 2)).collect()
}

#[test]
fn planar_observation_columns_match_the_state() {
    for task in [Task::Hover, Task::Track] {
        let mut config = PlanarEnvConfig { task, max_episode_steps: 1000, ..PlanarEnvConfig::default() };
        config.observation.rotor_speeds = true;
        config.observation.lookahead = 2;
        config.observation.lookahead_dt = 0.25;
        let n = 16;
        let mut env = PlanarVecEnv::new(n, config.clone()).expect("env");
        let mut last = Vec::new();
        for s in 0..7 {
            last = actions(n, s, 0, 0.3);
            env.step(&last).expect("step");
        }
        let obs = env.reset(None, Some(&vec![false; n])).expect("obs");
        let (d, names) = (env.obs_dim(), env.observation_names());
        let want_names = ["ex", "ey", "vx", "vy", "sin_theta", "cos_theta", "omega", "a0", "a1", "n0", "n1"];
        assert_eq!(names[..11], want_names);
        assert_eq!(names[11..], ["look1_x", "look1_y", "look2_x", "look2_y"]);
        let s = env.sim().state();
        let m = env.sim().models()[0];
        // The default figure-8 about the reset target (x, y), 20 s of episode: 4 laps.
        let traj = quadbatch::scenario::TrajectorySpec::Figure8 {
            center: [0.0, 1.0, 0.0],
            a: 1.0,
            b: 0.5,
            period: 5.0,
            laps: 4,
        }
        .build()
        .expect("trajectory");
        let t = 7.0 * config.dt * config.decimation as f32;
        for i in 0..n {
            let row = &obs[i * d..(i + 1) * d];
            let target = env.target(i);
            assert_eq!(target[2], 0.0);
            if task == Task::Track {
                let p = traj.sample(t).pos;
                assert!((target[0] - p[0]).abs() < 1e-6 && (target[1] - p[1]).abs() < 1e-6, "track target");
            }
            for k in 0..2 {
                assert_eq!(row[k], s.pos[k][i] - target[k], "e{k}");
                assert_eq!(row[2 + k], s.vel[k][i], "v{k}");
                let clipped = last[2 * i + k].clamp(-1.0, 1.0);
                assert_eq!(row[7 + k], clipped, "previous action {k}");
                let speed = (s.thrust[k][i] as f64 / m.thrust_max as f64).sqrt();
                assert!((row[9 + k] as f64 - speed).abs() < 1e-6, "n{k}: {} vs {speed}", row[9 + k]);
                for j in 0..2 {
                    let want = match task {
                        Task::Track => traj.sample(t + (j + 1) as f32 * 0.25).pos[k],
                        _ => target[k],
                    };
                    let got = row[11 + 2 * j + k];
                    assert!((got - (want - s.pos[k][i])).abs() < 1e-6, "look{}_{k}: {got}", j + 1);
                }
            }
            let theta = s.theta[0][i] as f64;
            assert!(theta.abs() > 1e-4, "drone {i} never pitched: the test case is degenerate");
            assert!((row[4] as f64 - theta.sin()).abs() < 1e-6, "sin θ");
            assert!((row[5] as f64 - theta.cos()).abs() < 1e-6, "cos θ");
            assert_eq!(row[6], s.omega[0][i], "pitch rate");
        }
        let (lo, hi) = env.observation_bounds();
        for (k, v) in obs.iter().enumerate() {
            assert!(*v >= lo[k % d] && *v <= hi[k % d], "column {} = {v} outside its bounds", names[k % d]);
        }
    }
}

/// Each term alone (the others weighted 0) against its formula on the planar state.
#[test]
fn each_planar_reward_term_matches_its_formula() {
    let zero = RewardConfig {
        alive: 0.0,
        position: 0.0,
        velocity: 0.0,
        rates: 0.0,
        action: 0.0,
        action_rate: 0.0,
        crash: 0.0,
    };
    type Term = fn(&PlanarVecEnv, usize, &[f32], &[f32]) -> f32;
    let terms: [(&str, RewardConfig, Term); 6] = [
        ("alive", RewardConfig { alive: 0.7, ..zero }, |_, _, _, _| 0.7),
        ("position", RewardConfig { position: 2.0, ..zero }, |env, i, _, _| {
            let (s, t) = (env.sim().state(), env.target(i));
            -2.0 * (0..2).map(|k| (s.pos[k][i] - t[k]).powi(2)).sum::<f32>().sqrt()
        }),
        ("velocity", RewardConfig { velocity: 0.5, ..zero }, |env, i, _, _| {
            let s = env.sim().state();
            -0.5 * (0..2).map(|k| s.vel[k][i].powi(2)).sum::<f32>().sqrt()
        }),
        ("rates", RewardConfig { rates: 0.3, ..zero }, |env, i, _, _| -0.3 * env.sim().state().omega[0][i].abs()),
        ("action", RewardConfig { action: 0.2, ..zero }, |_, _, a, _| -0.2 * (a[0] * a[0] + a[1] * a[1])),
        ("action_rate", RewardConfig { action_rate: 0.4, ..zero }, |_, _, a, b| {
            -0.4 * ((a[0] - b[0]).powi(2) + (a[1] - b[1]).powi(2))
        }),
    ];
    for (name, weights, formula) in terms {
        let n = 8;
        let config = PlanarEnvConfig { reward: weights, max_episode_steps: 1000, ..PlanarEnvConfig::default() };
        let mut env = PlanarVecEnv::new(n, config).expect("env");
        let mut prev = vec![0.0f32; 2 * n];
        for s in 0..6 {
            let act = actions(n, s, 0, 0.4);
            let r = env.step(&act).expect("step");
            for i in 0..n {
                let want = formula(&env, i, &act[2 * i..2 * i + 2], &prev[2 * i..2 * i + 2]);
                let got = r.reward[i];
                assert!(
                    (got - want).abs() < 1e-5 * want.abs().max(1.0),
                    "{name}, step {s}, drone {i}: {got} vs {want}"
                );
            }
            prev = act;
        }
    }
}

/// A PD position loop written here, giving the desired acceleration `f`, its pitch
/// `θ_d = atan2(−f_x, f_y)` and the attitude error `θ − θ_d` from the observation row.
fn pd(row: &[f32]) -> ([f32; 2], f32, f32) {
    let (e, v) = ([row[0], row[1]], [row[2], row[3]]);
    let f = [-4.0 * e[0] - 3.0 * v[0], G - 4.0 * e[1] - 3.0 * v[1]];
    let theta = row[4].atan2(row[5]);
    let theta_d = (-f[0]).atan2(f[1]);
    (f, theta, theta - theta_d)
}

fn worst_error(obs: &[f32], d: usize) -> f32 {
    obs.chunks(d).map(|row| row[0].hypot(row[1])).fold(0.0, f32::max)
}

#[test]
fn a_pd_policy_through_rotor_thrusts_hovers_every_planar_drone() {
    let n = 64;
    let config = PlanarEnvConfig {
        action: PlanarActionMode::RotorThrusts,
        decimation: 2,
        max_episode_steps: 100_000,
        ..PlanarEnvConfig::default()
    };
    let mut env = PlanarVecEnv::new(n, config).expect("env");
    let p = env.config().nominal_params();
    let mut obs = env.reset(Some(2), None).expect("reset");
    let d = env.obs_dim();
    let start = worst_error(&obs, d);
    for _ in 0..750 {
        let actions: Vec<f32> = obs
            .chunks(d)
            .flat_map(|row| {
                let (f, theta, e_theta) = pd(row);
                let thrust = p.mass * (-f[0] * theta.sin() + f[1] * theta.cos());
                let torque = p.inertia * (-150.0 * e_theta - 20.0 * row[6]);
                [thrust / 2.0 - torque / (2.0 * p.arm), thrust / 2.0 + torque / (2.0 * p.arm)]
                    .map(|t| 2.0 * (t - p.thrust_min) / (p.thrust_max - p.thrust_min) - 1.0)
            })
            .collect();
        let out = env.step(&actions).expect("step");
        assert!(!out.terminated.iter().any(|&t| t), "a drone terminated");
        obs = out.obs;
    }
    let worst = worst_error(&obs, d);
    assert!(start > 0.1, "the drones started on their targets: {start} m");
    assert!(worst < 0.02, "worst position error after 3 s: {worst} m (from {start} m)");
}

#[test]
fn a_pd_policy_through_collective_thrust_and_pitch_rate_hovers_every_planar_drone() {
    let n = 256;
    let config = PlanarEnvConfig { max_episode_steps: 10_000, ..PlanarEnvConfig::default() };
    let limits = config.limits;
    let mut env = PlanarVecEnv::new(n, config).expect("env");
    let m = env.sim().models()[0];
    let c_max = 2.0 * m.thrust_max / m.mass;
    let mut obs = env.reset(Some(1), None).expect("reset");
    let d = env.obs_dim();
    for _ in 0..150 {
        let actions: Vec<f32> = obs
            .chunks(d)
            .flat_map(|row| {
                let (f, theta, e_theta) = pd(row);
                let c = -f[0] * theta.sin() + f[1] * theta.cos();
                [2.0 * c / c_max - 1.0, -8.0 * e_theta / limits.rate]
            })
            .collect();
        let out = env.step(&actions).expect("step");
        assert!(!out.terminated.iter().any(|&t| t), "a drone terminated");
        obs = out.obs;
    }
    let worst = worst_error(&obs, d);
    assert!(worst < 0.02, "worst position error after 3 s: {worst} m");
}

/// The position mode with zero actions holds the target through the planar cascaded
/// controller: every drone converges from its random start.
#[test]
fn the_planar_position_mode_flies_to_the_target() {
    let config =
        PlanarEnvConfig { action: PlanarActionMode::Position, max_episode_steps: 10_000, ..PlanarEnvConfig::default() };
    let mut env = PlanarVecEnv::new(32, config).expect("env");
    let d = env.obs_dim();
    let mut obs = env.reset(Some(5), None).expect("reset");
    let start = worst_error(&obs, d);
    for _ in 0..200 {
        obs = env.step(&[0.0; 64]).expect("step").obs;
    }
    let worst = worst_error(&obs, d);
    assert!(start > 0.1 && worst < 0.01, "from {start} m to {worst} m after 4 s");
}

/// The attitude mode holds the commanded pitch `θ_d = a_1 · limits.tilt` (the thrust
/// tilts toward −x for θ > 0, so the drone accelerates that way); the velocity mode
/// settles at `v_d = a ∘ limits.velocity` less what the drag takes.
#[test]
fn the_planar_attitude_and_velocity_modes_track_their_commands() {
    let config =
        PlanarEnvConfig { action: PlanarActionMode::Attitude, max_episode_steps: 10_000, ..PlanarEnvConfig::default() };
    let tilt = config.limits.tilt;
    let mut env = PlanarVecEnv::new(8, config).expect("env");
    let a0 = planar_hover_collective_action(&env.sim().models()[0]);
    for _ in 0..25 {
        env.step(&[a0, 0.5].repeat(8)).expect("step");
    }
    let s = env.sim().state();
    for i in 0..8 {
        let theta = s.theta[0][i];
        assert!((theta - 0.5 * tilt).abs() < 0.02, "drone {i}: θ = {theta}, commanded {}", 0.5 * tilt);
        assert!(s.vel[0][i] < -0.5, "drone {i}: tilted by +{theta} rad but v_x = {}", s.vel[0][i]);
    }

    let config =
        PlanarEnvConfig { action: PlanarActionMode::Velocity, max_episode_steps: 10_000, ..PlanarEnvConfig::default() };
    let (v, kd) = (config.limits.velocity, config.nominal_gains().kd_pos);
    let p = config.nominal_params();
    let mut env = PlanarVecEnv::new(8, config).expect("env");
    for _ in 0..100 {
        env.step(&[0.25, -0.1].repeat(8)).expect("step");
    }
    // A proportional velocity loop against linear drag settles where
    // k_d (v_d − v) = (c / m) v: v = k_d v_d / (k_d + c / m) (the body axes are the
    // world's to within the ~0.01 rad the drag needs).
    let want: [f32; 2] = std::array::from_fn(|k| {
        let v_d = [0.25, -0.1][k] * v[k];
        kd[k] * v_d / (kd[k] + p.drag[k] / p.mass)
    });
    let s = env.sim().state();
    for i in 0..8 {
        let got = [s.vel[0][i], s.vel[1][i]];
        assert!((got[0] - want[0]).abs() < 2e-3 && (got[1] - want[1]).abs() < 2e-3, "drone {i}: {got:?} vs {want:?}");
    }
}

/// After one control step from pitch rate `ω_0`, the rotor commands are
/// `B⁻¹ [m c, J k_d (ω_d − ω_0)]`, computed here in f64.
#[test]
fn the_planar_rate_controller_commands_its_formula() {
    let config = SimConfig { controller: ControllerKind::Rate, ..SimConfig::default() };
    let w0 = 0.4f32;
    let init = PlanarInitialState { omega: w0, ..PlanarInitialState::at([0.0, 1.0]) };
    let mut sim = PlanarSim::builder(1).config(config).initial(init).build().expect("sim");
    let (c, wd) = (11.0f32, -1.5f32);
    sim.set_setpoints(PlanarReference::rate_command([0.0, 1.0], c, wd)).expect("command");
    sim.step(1).expect("step");
    let m = sim.models()[0];
    let kd = sim.batch().gains()[0].kd_att as f64;
    let thrust = m.mass as f64 * c as f64;
    let torque = m.inertia as f64 * kd * (wd as f64 - w0 as f64);
    let arm = m.arm as f64;
    let want = [thrust / 2.0 - torque / (2.0 * arm), thrust / 2.0 + torque / (2.0 * arm)];
    for (k, w) in want.iter().enumerate() {
        assert!(*w > m.thrust_min as f64 && *w < m.thrust_max as f64, "the case saturates");
        let got = sim.state().thrust_cmd[k][0] as f64;
        assert!((got - w).abs() < 1e-5 * w, "rotor {k}: {got} vs {w}");
    }
}

fn run(n: usize, offset: u32, steps: usize) -> Vec<StepResult> {
    let config = PlanarEnvConfig { drone_id_offset: offset, ..busy() };
    let mut env = PlanarVecEnv::new(n, config).expect("env");
    let mut out = vec![];
    for s in 0..steps {
        out.push(env.step(&actions(n, s, offset as usize, 1.0)).expect("step"));
    }
    out
}

/// 3 000 drones (host work on several threads), every random draw on: bit-identical at
/// 1 and 2 threads, and one env of 64 equals two of 32 with offset ids.
#[test]
fn a_seed_reproduces_every_planar_episode_at_any_thread_count_and_split() {
    let pool = |threads: usize| rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    let one = pool(1).install(|| run(3000, 0, 30));
    let two = pool(2).install(|| run(3000, 0, 30));
    assert!(one.iter().any(|r| r.truncated.iter().any(|&t| t)), "no episode ended");
    assert!(one == two, "1 and 2 threads differ");
    let whole = run(64, 0, 30);
    let (first, second) = (run(32, 0, 30), run(32, 32, 30));
    let d = first[0].obs.len() / 32;
    for (s, w) in whole.iter().enumerate() {
        for (part, k) in [(&first[s], 0), (&second[s], 32)] {
            assert_eq!(w.obs[k * d..(k + 32) * d], part.obs[..], "step {s}, part at {k}");
            assert_eq!(w.reward[k..k + 32], part.reward[..], "step {s}");
            assert_eq!(w.terminated[k..k + 32], part.terminated[..], "step {s}");
        }
    }
}

/// Every randomized planar parameter and reset value inside its range, covering it, its
/// mean within 5 standard errors of the centre (uniform: σ = half / √3).
#[test]
fn planar_randomized_parameters_and_starts_cover_their_ranges() {
    let n = 4000;
    let config = busy();
    let env = PlanarVecEnv::new(n, config.clone()).expect("env");
    let p = config.nominal_params();
    let models = env.sim().models();
    assert_eq!(models.len(), n, "randomized models must be per drone");
    let check = |name: &str, values: Vec<f64>, centre: f64, half: f64| {
        let (lo, hi) = (centre - half, centre + half);
        let min = values.iter().cloned().fold(f64::INFINITY, f64::min);
        let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let tol = 1e-6 * (centre.abs() + half);
        assert!(min >= lo - tol && max <= hi + tol, "{name}: [{min}, {max}] outside [{lo}, {hi}]");
        assert!(min < lo + 0.04 * half && max > hi - 0.04 * half, "{name}: [{min}, {max}] does not cover [{lo}, {hi}]");
        let se = half / 3f64.sqrt() / (values.len() as f64).sqrt();
        assert!((mean - centre).abs() < 5.0 * se, "{name}: mean {mean}, centre {centre}");
    };
    let each = |f: fn(&quadbatch::planar::PlanarModel) -> f32| models.iter().map(|m| f(m) as f64).collect::<Vec<_>>();
    check("mass", each(|m| m.mass), p.mass as f64, 0.2 * p.mass as f64);
    check("inertia", each(|m| m.inertia), p.inertia as f64, 0.3 * p.inertia as f64);
    check("thrust_max", each(|m| m.thrust_max), p.thrust_max as f64, 0.1 * p.thrust_max as f64);
    check("drag[1]", each(|m| m.drag[1]), p.drag[1] as f64, 0.5 * p.drag[1] as f64);
    // Starts: the offset from the target, the velocity, θ and the pitch rate.
    let s = env.sim().state();
    let r = config.reset;
    for k in 0..2 {
        let targets: Vec<f64> = (0..n).map(|i| env.target(i)[k] as f64).collect();
        check("target", targets.clone(), r.target[k] as f64, r.target_range[k] as f64);
        let offsets = (0..n).map(|i| s.pos[k][i] as f64 - targets[i]).collect();
        check("start offset", offsets, 0.0, r.position[k] as f64);
        check("start velocity", s.vel[k].iter().map(|&v| v as f64).collect(), 0.0, r.velocity[k] as f64);
    }
    check("start θ", s.theta[0].iter().map(|&v| v as f64).collect(), 0.0, r.attitude as f64);
    check("start ω", s.omega[0].iter().map(|&v| v as f64).collect(), 0.0, r.rates as f64);
}

/// Rotors off crash into the ground (y < 0), a full pitch rate tilts past the limit, a
/// start outside a small box leaves it: each with its reason.
#[test]
fn planar_crash_tilt_and_box_terminate() {
    let off = PlanarEnvConfig { action: PlanarActionMode::RotorThrusts, ..PlanarEnvConfig::default() };
    let mut env = PlanarVecEnv::new(2, off).expect("env");
    let crash = (0..200).find_map(|_| {
        let r = env.step(&[-1.0; 4]).expect("step");
        r.terminated[0].then(|| (r.reason[0], env.sim().state().pos[1][0]))
    });
    let (reason, y) = crash.expect("the drone with its rotors off never crashed");
    assert_eq!(reason, EndReason::Crashed as u8);
    assert!(y < 0.0, "crashed above the ground: y = {y}");

    let mut config = PlanarEnvConfig::default();
    config.termination.max_tilt = 0.3;
    let mut env = PlanarVecEnv::new(4, config).expect("env");
    let reason = (0..30).find_map(|_| {
        let r = env.step(&[0.0, 1.0].repeat(4)).expect("step");
        r.terminated[0].then(|| (r.reason[0], env.sim().state().theta[0][0]))
    });
    let (reason, theta) = reason.expect("never tilted");
    assert_eq!(reason, EndReason::Tilted as u8);
    assert!(theta.abs() > 0.3, "tilted at θ = {theta}");

    let mut config = PlanarEnvConfig::default();
    config.termination.bounds = [0.05, 0.05];
    config.reset.target_range = [0.0; 2];
    config.reset.position = [0.2, 0.0];
    let mut env = PlanarVecEnv::new(32, config).expect("env");
    let r = env.step(&[0.0; 64]).expect("step");
    let s = env.sim().state();
    for i in 0..32 {
        let outside = s.pos[0][i].abs() > 0.05 || (s.pos[1][i] - 1.0).abs() > 0.05;
        assert_eq!(r.terminated[i], outside, "drone {i}");
        assert_eq!(r.reason[i] == EndReason::OutOfBounds as u8, outside, "drone {i}");
    }
    assert!(r.terminated.iter().any(|&t| t) && !r.terminated.iter().all(|&t| t), "the test case is degenerate");
}

#[test]
fn bad_planar_input_gets_a_typed_error_naming_the_field() {
    let mut env = PlanarVecEnv::new(3, PlanarEnvConfig::default()).expect("env");
    match env.step(&[0.0; 5]) {
        Err(Error::Length { field, got: 5, expected: 6 }) => assert!(field.contains("actions"), "{field}"),
        other => panic!("wrong-length actions: {other:?}"),
    }
    let cases: [(&str, &str); 7] = [
        ("action = \"jetpack\"", "action"),
        ("[reset]\nattitude = -0.1", "env.reset.attitude"),
        ("[reset]\nposition = [0.1, -0.2]", "env.reset.position[1]"),
        ("[limits]\nrate = 0.0", "env.limits.rate"),
        ("[termination]\nbounds = [1.0, 0.0]", "env.termination.bounds[1]"),
        ("[randomize]\ntorque_ratio = 0.1", "env.randomize.torque_ratio"),
        ("[observation]\nattitude = \"matrix\"", "attitude"),
    ];
    for (text, field) in cases {
        let e = PlanarEnvConfig::from_toml(text).expect_err(text);
        assert!(e.to_string().contains(field), "{text}: the error does not name {field}: {e}");
    }
    let mut bad = PlanarEnvConfig::default();
    bad.limits.velocity = [2.0, f32::NAN];
    let e = PlanarVecEnv::new(2, bad).expect_err("NaN limit");
    assert!(matches!(e, Error::InvalidValue { ref field, .. } if field == "env.limits.velocity[1]"), "{e}");
    // A NaN action terminates only its drone.
    let mut env = PlanarVecEnv::new(3, PlanarEnvConfig::default()).expect("env");
    let r = env.step(&[0.0, 0.0, f32::NAN, 0.0, 0.1, 0.1]).expect("a NaN action is not an error");
    assert_eq!(r.reason, [0, EndReason::InvalidAction as u8, 0]);
    // A non-finite reference is refused, naming the drone and the component; a finite
    // one replaces the batch's.
    let mut sim = PlanarSim::builder(2).build().expect("sim");
    let mut refs = [PlanarReference::at([0.0, 1.0]), PlanarReference::rate_command([0.5, 1.0], 9.0, 0.3)];
    sim.set_references(&refs).expect("finite references");
    assert_eq!(sim.batch().references(), refs);
    refs[1].vel[1] = f32::NAN;
    let e = sim.set_references(&refs).expect_err("NaN reference");
    assert!(e.to_string().contains("references[1].vel[1]"), "{e}");
    let mut quad = quadbatch::Sim::builder(1).build().expect("sim");
    let mut r = quadbatch::Setpoint::at([0.0, 0.0, 1.0], 0.0).reference();
    r.acc[2] = f32::INFINITY;
    let e = quad.set_references(&[r]).expect_err("infinite reference");
    assert!(e.to_string().contains("references[0].acc[2]"), "{e}");
    // The quadrotor's env keeps its layout: 22 columns by default.
    assert_eq!(VecEnv::new(1, Default::default()).expect("quadrotor env").obs_dim(), 22);
}
