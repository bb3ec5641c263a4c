//! Observation columns against a hand computation from the state, and each reward term
//! against its written formula.

use super::random_action;
use quadbatch::env::{AttitudeObs, EndReason, EnvConfig, RewardConfig, ScaleDistribution, Task, VecEnv};

/// `R` of a unit quaternion `[x, y, z, w]`, row-major, written out here.
fn matrix(q: [f64; 4]) -> [f64; 9] {
    let [x, y, z, w] = q;
    [
        1.0 - 2.0 * (y * y + z * z),
        2.0 * (x * y - w * z),
        2.0 * (x * z + w * y),
        2.0 * (x * y + w * z),
        1.0 - 2.0 * (x * x + z * z),
        2.0 * (y * z - w * x),
        2.0 * (x * z - w * y),
        2.0 * (y * z + w * x),
        1.0 - 2.0 * (x * x + y * y),
    ]
}

fn step_randomly(env: &mut VecEnv, steps: usize) -> Vec<f32> {
    let (n, a) = (env.num_envs(), env.action_dim());
    let mut last = Vec::new();
    for s in 0..steps {
        let act: Vec<f32> = (0..n * a).map(|k| random_action(k / a, s, k % a) * 0.3).collect();
        env.step(&act).expect("step");
        last = act;
    }
    last
}

/// The rows of a step (the evaluation pass, which reads the views in blocks of 16 drones:
/// 37 drones are two whole blocks and a short one) and of a reset call (a row per drone),
/// each with its own thrust coefficient, against the state.
#[test]
fn observation_columns_match_the_state() {
    for (attitude, task, from_step) in [
        (AttitudeObs::Matrix, Task::Hover, true),
        (AttitudeObs::Matrix, Task::Track, false),
        (AttitudeObs::Quaternion, Task::Hover, false),
        (AttitudeObs::Quaternion, Task::Track, true),
    ] {
        {
            let mut config = EnvConfig { task, max_episode_steps: 1000, ..EnvConfig::default() };
            config.observation.attitude = attitude;
            config.observation.rotor_speeds = true;
            config.observation.lookahead = 2;
            config.observation.lookahead_dt = 0.25;
            config.randomize.thrust_coeff = ScaleDistribution::Uniform([0.8, 1.2]);
            let n = 37;
            let mut env = VecEnv::new(n, config.clone()).expect("env");
            let d0 = env.obs_dim();
            let (last, obs) = if from_step {
                step_randomly(&mut env, 6);
                let act: Vec<f32> = (0..n * 4).map(|k| random_action(k / 4, 6, k % 4) * 0.3).collect();
                let out = env.step(&act).expect("step");
                assert!(out.reason.iter().all(|&r| r == EndReason::None as u8), "a drone ended");
                let rows = out.obs.clone();
                // The same state's rows, a drone at a time: the same bits.
                let one_by_one = env.reset(None, Some(&vec![false; n])).expect("obs");
                for (k, (a, b)) in rows.iter().zip(&one_by_one).enumerate() {
                    assert_eq!(a.to_bits(), b.to_bits(), "drone {} column {}: {a} vs {b}", k / d0, k % d0);
                }
                (act, rows)
            } else {
                let last = step_randomly(&mut env, 7);
                (last, env.reset(None, Some(&vec![false; n])).expect("obs"))
            };
            let d = env.obs_dim();
            let names = env.observation_names();
            assert_eq!(names.len(), d);
            let s = env.sim().state();
            let models = env.sim().batch().models();
            assert_eq!(models.len(), n, "one model per drone");
            let t = 7.0 * config.dt * config.decimation as f32;
            // The default figure-8 about the reset target (1000 steps of 20 ms: 20 s, four
            // 5 s laps), sampled at the episode time plus j look-ahead steps.
            let traj = quadbatch::scenario::TrajectorySpec::Figure8 {
                center: config.reset.target.map(|x| x as f64),
                a: 1.0,
                b: 0.5,
                period: 5.0,
                laps: 4,
            }
            .build()
            .expect("trajectory");
            for i in 0..n {
                let row = &obs[i * d..(i + 1) * d];
                let col = |name: &str| row[names.iter().position(|c| c == name).expect(name)];
                let target = env.target(i);
                let q = [0, 1, 2, 3].map(|k| s.quat[k][i] as f64);
                for (k, axis) in ["x", "y", "z"].iter().enumerate() {
                    assert_eq!(col(&format!("e{axis}")), s.pos[k][i] - target[k]);
                    assert_eq!(col(&format!("v{axis}")), s.vel[k][i]);
                    assert_eq!(col(&format!("w{axis}")), s.omega[k][i]);
                    for j in 1..=2 {
                        let want = match task {
                            Task::Track => traj.sample(t + j as f32 * 0.25).pos[k],
                            _ => target[k],
                        };
                        let got = col(&format!("look{j}_{axis}"));
                        assert!((got - (want - s.pos[k][i])).abs() < 1e-6, "look{j}_{axis}: {got}");
                    }
                }
                match attitude {
                    AttitudeObs::Matrix => {
                        let m = matrix(q);
                        for k in 0..9 {
                            let got = col(&format!("R{}{}", k / 3, k % 3)) as f64;
                            assert!((got - m[k]).abs() < 1e-6, "R[{k}]: {got} vs {}", m[k]);
                        }
                    }
                    AttitudeObs::Quaternion => {
                        let sign = if q[3] < 0.0 { -1.0 } else { 1.0 };
                        for (k, name) in ["qx", "qy", "qz", "qw"].iter().enumerate() {
                            assert!((col(name) as f64 - sign * q[k]).abs() < 1e-7, "{name}");
                        }
                        assert!(col("qw") >= 0.0);
                    }
                }
                for k in 0..4 {
                    let clipped = last[i * 4 + k].clamp(-1.0, 1.0);
                    assert_eq!(col(&format!("a{k}")), clipped, "previous action {k}");
                    let model = &models[i];
                    let n_max = (model.thrust_max / model.k_f).sqrt();
                    assert!((col(&format!("n{k}")) - s.rotor_speed[k][i] / n_max).abs() < 1e-6);
                }
            }
            let (lo, hi) = env.observation_bounds();
            for (k, v) in obs.iter().enumerate() {
                assert!(*v >= lo[k % d] && *v <= hi[k % d], "column {} = {v} outside its bounds", names[k % d]);
            }
        }
    }
}

/// Each term alone (the others weighted 0) against its formula on the state.
#[test]
fn each_reward_term_matches_its_formula() {
    let zero = RewardConfig {
        alive: 0.0,
        position: 0.0,
        velocity: 0.0,
        rates: 0.0,
        action: 0.0,
        action_rate: 0.0,
        crash: 0.0,
    };
    let norm = |v: [f32; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    type Term = fn(&VecEnv, usize, &[f32], &[f32]) -> f32;
    let terms: [(&str, RewardConfig, Term); 6] = [
        ("alive", RewardConfig { alive: 0.7, ..zero }, |_, _, _, _| 0.7),
        ("position", RewardConfig { position: 2.0, ..zero }, |env, i, _, _| {
            let s = env.sim().state();
            let t = env.target(i);
            -2.0 * (0..3).map(|k| (s.pos[k][i] - t[k]).powi(2)).sum::<f32>().sqrt()
        }),
        ("velocity", RewardConfig { velocity: 0.5, ..zero }, |env, i, _, _| {
            let s = env.sim().state();
            -0.5 * (0..3).map(|k| s.vel[k][i].powi(2)).sum::<f32>().sqrt()
        }),
        ("rates", RewardConfig { rates: 0.3, ..zero }, |env, i, _, _| {
            let s = env.sim().state();
            -0.3 * (0..3).map(|k| s.omega[k][i].powi(2)).sum::<f32>().sqrt()
        }),
        ("action", RewardConfig { action: 0.2, ..zero }, |_, _, a, _| -0.2 * a.iter().map(|x| x * x).sum::<f32>()),
        ("action_rate", RewardConfig { action_rate: 0.4, ..zero }, |_, _, a, b| {
            -0.4 * a.iter().zip(b).map(|(x, y)| (x - y) * (x - y)).sum::<f32>()
        }),
    ];
    let _ = norm;
    for (name, weights, formula) in terms {
        let n = 8;
        let mut env = VecEnv::new(n, EnvConfig { reward: weights, max_episode_steps: 1000, ..EnvConfig::default() })
            .expect("env");
        let mut prev = vec![0.0f32; 4 * n];
        for s in 0..6 {
            let act: Vec<f32> = (0..4 * n).map(|k| random_action(k / 4, s, k % 4) * 0.4).collect();
            let r = env.step(&act).expect("step");
            for i in 0..n {
                let want = formula(&env, i, &act[4 * i..4 * i + 4], &prev[4 * i..4 * i + 4]);
                assert!(
                    (r.reward[i] - want).abs() < 1e-5 * want.abs().max(1.0),
                    "{name}, step {s}, drone {i}: {} vs {want}",
                    r.reward[i]
                );
            }
            prev = act;
        }
    }
}

/// The box and the tilt limit end episodes with their reasons.
#[test]
fn leaving_the_box_or_tilting_terminates() {
    let mut config = EnvConfig::default();
    config.termination.bounds = [0.05, 0.05, 0.05];
    config.reset.target_range = [0.0; 3];
    config.reset.position = [0.2, 0.0, 0.0];
    let mut env = VecEnv::new(32, config).expect("env");
    let r = env.step(&vec![0.0; 32 * 4]).expect("step");
    let s = env.sim().state();
    for i in 0..32 {
        let outside =
            (s.pos[0][i] - 0.0).abs() > 0.05 || (s.pos[1][i]).abs() > 0.05 || (s.pos[2][i] - 1.0).abs() > 0.05;
        assert_eq!(r.terminated[i], outside, "drone {i}");
        if outside {
            assert_eq!(r.reason[i], EndReason::OutOfBounds as u8);
        }
    }
    assert!(r.terminated.iter().any(|&t| t) && !r.terminated.iter().all(|&t| t), "the test case is degenerate");

    let mut config = EnvConfig::default();
    config.termination.max_tilt = 0.3;
    let mut env = VecEnv::new(4, config).expect("env");
    // Full roll rate: the tilt passes 0.3 rad within a few steps.
    let roll = [0.0f32, 1.0, 0.0, 0.0].repeat(4);
    let reason = (0..30).find_map(|_| {
        let r = env.step(&roll).expect("step");
        r.terminated[0].then_some(r.reason[0])
    });
    assert_eq!(reason, Some(EndReason::Tilted as u8));
}
