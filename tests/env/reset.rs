//! Resets: a masked reset touches only the masked drones; a seed reproduces every
//! episode at 1 and 2 threads and split over two envs; the reset distribution and the
//! domain randomization stay inside their ranges and cover them.

use super::{busy_config, random_action, rollout};
use quadbatch::env::{ScaleDistribution, StepResult, Task, VecEnv};

fn actions(n: usize, a: usize, s: usize, offset: usize) -> Vec<f32> {
    (0..n * a).map(|k| random_action(offset + k / a, s, k % a)).collect()
}

#[test]
fn a_masked_reset_touches_only_the_masked_drones() {
    let n = 40;
    let mut a = VecEnv::new(n, busy_config()).expect("env");
    let mut b = VecEnv::new(n, busy_config()).expect("env");
    let d = a.obs_dim();
    let dim = a.action_dim();
    for s in 0..5 {
        let act = actions(n, dim, s, 0);
        assert_eq!(a.step(&act).expect("a"), b.step(&act).expect("b"));
    }
    let mask: Vec<bool> = (0..n).map(|i| i % 3 == 1).collect();
    let obs = a.reset(None, Some(&mask)).expect("masked reset");
    let current = b.reset(None, Some(&vec![false; n])).expect("no reset");
    for i in 0..n {
        let (ra, rb) = (&obs[i * d..(i + 1) * d], &current[i * d..(i + 1) * d]);
        if mask[i] {
            assert_ne!(ra, rb, "drone {i} was masked but not reset");
            assert_eq!(a.episode_steps(i), 0);
        } else {
            assert_eq!(ra, rb, "drone {i} was not masked but changed");
        }
    }
    for s in 5..30 {
        let act = actions(n, dim, s, 0);
        let (ra, rb) = (a.step(&act).expect("a"), b.step(&act).expect("b"));
        for i in (0..n).filter(|i| !mask[*i]) {
            assert_eq!(ra.obs[i * d..(i + 1) * d], rb.obs[i * d..(i + 1) * d], "step {s}, drone {i}");
            assert_eq!(ra.reward[i].to_bits(), rb.reward[i].to_bits(), "step {s}, drone {i}");
            assert_eq!((ra.terminated[i], ra.truncated[i]), (rb.terminated[i], rb.truncated[i]));
        }
    }
}

fn run(n: usize, offset: u32, steps: usize) -> Vec<StepResult> {
    let mut config = busy_config();
    config.drone_id_offset = offset;
    let mut env = VecEnv::new(n, config).expect("env");
    let a = env.action_dim();
    rollout(&mut env, steps, |s, _| actions(n, a, s, offset as usize))
}

/// 3 000 drones (above the size where the host work runs on several threads), episodes
/// of 12 steps, every random draw on: bit-identical at 1 and 2 threads.
#[test]
fn a_seed_reproduces_every_episode_at_any_thread_count() {
    let pool = |threads: usize| rayon::ThreadPoolBuilder::new().num_threads(threads).build().expect("pool");
    let one = pool(1).install(|| run(3000, 0, 30));
    let two = pool(2).install(|| run(3000, 0, 30));
    assert!(one.iter().any(|r| r.truncated.iter().any(|&t| t)), "no episode ended");
    assert!(one == two, "1 and 2 threads differ");
}

/// One env of 64 and two of 32 with the second's drone ids offset by 32 draw the same
/// episodes, noise and physics.
#[test]
fn a_seed_reproduces_every_episode_split_over_two_envs() {
    let whole = run(64, 0, 30);
    let (first, second) = (run(32, 0, 30), run(32, 32, 30));
    let d = first[0].obs.len() / 32;
    for (s, w) in whole.iter().enumerate() {
        for (part, k) in [(&first[s], 0), (&second[s], 32)] {
            assert_eq!(w.obs[k * d..(k + 32) * d], part.obs[..], "step {s}, part at {k}");
            assert_eq!(w.reward[k..k + 32], part.reward[..], "step {s}");
            assert_eq!(w.truncated[k..k + 32], part.truncated[..], "step {s}");
            assert_eq!(w.terminated[k..k + 32], part.terminated[..], "step {s}");
        }
    }
    // The same seed again gives the same first episode.
    let mut env = VecEnv::new(8, busy_config()).expect("env");
    let a = env.reset(Some(11), None).expect("reset");
    env.step(&vec![0.3; 8 * env.action_dim()]).expect("step");
    let b = env.reset(Some(11), None).expect("reset");
    assert_eq!(a, b);
    assert_ne!(a, env.reset(Some(12), None).expect("reset"), "the seed changed nothing");
}

/// Every randomized parameter and reset value inside its range, covering it: the
/// extremes within 2 % of the range's ends and the mean within 5 standard errors of the
/// centre (uniform: σ = half / √3).
#[test]
fn randomized_parameters_and_starts_cover_their_ranges() {
    let n = 4000;
    let mut config = busy_config();
    config.task = Task::Hover;
    let env = VecEnv::new(n, config.clone()).expect("env");
    let nominal = config.nominal_params();
    let models = env.sim().batch().models();
    assert_eq!(models.len(), n, "randomized models must be per drone");
    let check = |name: &str, values: Vec<f64>, centre: f64, half: f64| {
        let (lo, hi) = (centre - half, centre + half);
        let min = values.iter().cloned().fold(f64::INFINITY, f64::min);
        let max = values.iter().cloned().fold(f64::NEG_INFINITY, f64::max);
        let mean = values.iter().sum::<f64>() / values.len() as f64;
        let tol = 1e-6 * centre.abs().max(1.0);
        assert!(min >= lo - tol && max <= hi + tol, "{name}: [{min}, {max}] outside [{lo}, {hi}]");
        assert!(
            min < lo + 0.02 * 2.0 * half && max > hi - 0.02 * 2.0 * half,
            "{name}: [{min}, {max}] does not cover [{lo}, {hi}]"
        );
        let se = half / 3f64.sqrt() / (values.len() as f64).sqrt();
        assert!((mean - centre).abs() < 5.0 * se, "{name}: mean {mean}, centre {centre}");
    };
    let half = |d: ScaleDistribution| match d {
        ScaleDistribution::Fraction(f) => f as f64,
        other => panic!("busy_config randomizes by half-widths, not {other:?}"),
    };
    let r = config.randomize;
    check(
        "mass",
        models.iter().map(|m| m.mass as f64).collect(),
        nominal.mass as f64,
        half(r.mass) * nominal.mass as f64,
    );
    for k in 0..3 {
        let (j, c) = (nominal.inertia[k] as f64, nominal.drag[k] as f64);
        check("inertia", models.iter().map(|m| m.inertia[k] as f64).collect(), j, half(r.inertia) * j);
        check("drag", models.iter().map(|m| m.drag[k] as f64).collect(), c, half(r.drag) * c);
    }
    let kf = nominal.thrust_coeff as f64;
    check("k_f", models.iter().map(|m| m.k_f as f64).collect(), kf, half(r.thrust_coeff) * kf);
    // Targets and starts.
    let s = env.sim().state();
    let rc = config.reset;
    for k in 0..3 {
        let targets: Vec<f64> = (0..n).map(|i| env.target(i)[k] as f64).collect();
        check("target", targets.clone(), rc.target[k] as f64, rc.target_range[k] as f64);
        let offsets: Vec<f64> = (0..n).map(|i| s.pos[k][i] as f64 - targets[i]).collect();
        check("start offset", offsets, 0.0, rc.position[k] as f64);
        check("start velocity", s.vel[k].iter().map(|&v| v as f64).collect(), 0.0, rc.velocity[k] as f64);
        check("start rates", s.omega[k].iter().map(|&v| v as f64).collect(), 0.0, rc.rates[k] as f64);
    }
}
