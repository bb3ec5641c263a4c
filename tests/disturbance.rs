//! Random gusts and impulses: their statistics against the processes' closed forms, and
//! reproducibility (seed, thread count, batch split).

use quadbatch::batch::{ControllerKind, RandomDisturbance};
use quadbatch::model::GRAVITY;
use quadbatch::{InitialState, Preset, Sim, SimConfig};

fn mean_var(x: &[f64]) -> (f64, f64) {
    let n = x.len() as f64;
    let m = x.iter().sum::<f64>() / n;
    (m, x.iter().map(|v| (v - m).powi(2)).sum::<f64>() / (n - 1.0))
}

/// Free-floating drones: direct control with the rotors held at hover, no drag, no lag.
fn floating(n: usize, d: RandomDisturbance, dt: f32) -> Sim {
    let mut p = Preset::Crazyflie.params();
    p.drag = [0.0; 3];
    p.tau_up = 0.0;
    p.tau_down = 0.0;
    let config = SimConfig { dt, controller: ControllerKind::Direct, disturbance: d, ..Default::default() };
    let mut sim = Sim::builder(n).params(p).initial(InitialState::at([0.0, 0.0, 1.0])).config(config).build().unwrap();
    let hover = p.mass * GRAVITY as f32 / 4.0;
    sim.set_rotor_thrusts(&vec![hover; 4 * n]).unwrap();
    sim
}

#[test]
fn gust_force_is_a_stationary_ornstein_uhlenbeck_process() {
    let (n, dt, tau, sigma) = (8192, 0.002f32, 0.1f32, [0.01f32, 0.02, 0.005]);
    let d = RandomDisturbance { seed: 11, gust_std: sigma, gust_tau: tau, ..Default::default() };
    let mut sim = floating(n, d, dt);
    let g0: Vec<Vec<f64>> = (0..3).map(|a| sim.state().gust[a].iter().map(|&x| x as f64).collect()).collect();
    let lag = 50u32; // 0.1 s = one correlation time
    sim.step(lag).unwrap();
    let tol = 5.0 * (2.0 / n as f64).sqrt(); // 5σ of a variance estimate, relative
    for a in 0..3 {
        let g1: Vec<f64> = sim.state().gust[a].iter().map(|&x| x as f64).collect();
        let s2 = (sigma[a] as f64).powi(2);
        for (when, g) in [("start", &g0[a]), ("after 0.1 s", &g1)] {
            let (m, v) = mean_var(g);
            assert!(m.abs() < 5.0 * (s2 / n as f64).sqrt(), "axis {a} {when}: mean {m}");
            assert!((v / s2 - 1.0).abs() < tol, "axis {a} {when}: variance {v} vs σ² {s2}");
        }
        let cov = g0[a].iter().zip(&g1).map(|(x, y)| x * y).sum::<f64>() / n as f64;
        let rho = cov / s2;
        let want = (-(lag as f64) * dt as f64 / tau as f64).exp(); // e^{-1}
        assert!((rho - want).abs() < 5.0 / (n as f64).sqrt(), "axis {a}: autocorrelation {rho} vs {want}");
    }
    // Axes and neighbouring drones are uncorrelated.
    let g: Vec<Vec<f64>> = (0..3).map(|a| sim.state().gust[a].iter().map(|&x| x as f64).collect()).collect();
    let corr = |x: &[f64], y: &[f64]| {
        let (_, vx) = mean_var(x);
        let (_, vy) = mean_var(y);
        x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>() / x.len() as f64 / (vx * vy).sqrt()
    };
    assert!(corr(&g[0], &g[1]).abs() < 5.0 / (n as f64).sqrt());
    assert!(corr(&g[0][1..], &g[0][..n - 1]).abs() < 5.0 / (n as f64).sqrt());
}

#[test]
fn gusts_and_impulses_spread_velocity_as_the_closed_forms_predict() {
    let (n, dt) = (8192usize, 0.002f32);
    let m = Preset::Crazyflie.params().mass as f64;
    let horizon = 0.5f64;
    let steps = (horizon / dt as f64).round() as u32;

    // Gust only: v(T) = (1/m) ∫ F dt with F a stationary OU process, so
    // Var v = 2 σ² τ² (T/τ − 1 + e^{−T/τ}) / m².
    let (sigma, tau) = (0.004f64, 0.1f64);
    let d = RandomDisturbance { seed: 5, gust_std: [sigma as f32; 3], gust_tau: tau as f32, ..Default::default() };
    let mut sim = floating(n, d, dt);
    sim.step(steps).unwrap();
    let want = 2.0 * sigma * sigma * tau * tau * (horizon / tau - 1.0 + (-horizon / tau).exp()) / (m * m);
    for a in 0..2 {
        let v: Vec<f64> = sim.state().vel[a].iter().map(|&x| x as f64).collect();
        let (_, var) = mean_var(&v);
        assert!((var / want - 1.0).abs() < 0.1, "gust axis {a}: Var v {var} vs {want}");
    }

    // Impulses only: a compound Poisson sum, Var v = rate · T · σ_J² / m².
    let (rate, sj) = (8.0f64, 2e-4f64);
    let d =
        RandomDisturbance { seed: 6, impulse_rate: rate as f32, impulse_force_std: sj as f32, ..Default::default() };
    let mut sim = floating(n, d, dt);
    sim.step(steps).unwrap();
    let want = rate * horizon * sj * sj / (m * m);
    for a in 0..2 {
        let v: Vec<f64> = sim.state().vel[a].iter().map(|&x| x as f64).collect();
        let (_, var) = mean_var(&v);
        assert!((var / want - 1.0).abs() < 0.1, "impulse axis {a}: Var v {var} vs {want}");
        // A drone with no impulse at all stays exactly still sideways: P(none) = e^{−rate·T}.
        let still = v.iter().filter(|x| x.abs() < 1e-9).count() as f64 / n as f64;
        let p0 = (-rate * horizon).exp();
        assert!((still - p0).abs() < 5.0 * (p0 / n as f64).sqrt() + 0.002, "no-impulse fraction {still} vs {p0}");
    }
}

fn gusty(n: usize, offset: u32, first: usize) -> Sim {
    let d = RandomDisturbance {
        seed: 42,
        gust_std: [0.01, 0.01, 0.005],
        gust_tau: 0.3,
        impulse_rate: 2.0,
        impulse_force_std: 1e-3,
        impulse_torque_std: 1e-6,
    };
    let starts: Vec<InitialState> =
        (first..first + n).map(|i| InitialState::at([0.01 * (i % 7) as f32, 0.0, 1.0])).collect();
    Sim::builder(n)
        .config(SimConfig { disturbance: d, ..Default::default() })
        .initial(starts)
        .drone_id_offset(offset)
        .build()
        .unwrap()
}

#[test]
fn a_split_batch_with_id_offsets_draws_the_same_noise_as_one_batch() {
    let mut whole = gusty(100, 0, 0);
    let mut a = gusty(37, 0, 0);
    let mut b = gusty(63, 37, 37);
    for s in [&mut whole, &mut a, &mut b] {
        s.step(500).unwrap();
    }
    for i in 0..100 {
        let (part, j) = if i < 37 { (&a, i) } else { (&b, i - 37) };
        assert_eq!(whole.state().drone(i), part.state().drone(j), "drone {i}");
    }
    // Gusts actually moved the drones, differently.
    let x: Vec<f32> = (0..100).map(|i| whole.state().pos[1][i]).collect();
    assert!(x.iter().any(|&v| v.abs() > 1e-4) && x[3] != x[10]);
}

#[test]
fn disturbed_runs_are_bit_identical_at_one_and_two_threads() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let mut s = gusty(1000, 0, 0);
            s.step(300).unwrap();
            s.state().clone()
        })
    };
    assert_eq!(run(1), run(2));
    // And a different seed gives different noise.
    let mut other = gusty(1000, 0, 0);
    let mut cfg = *other.config();
    cfg.disturbance.seed = 43;
    other = Sim::builder(1000).config(cfg).build().unwrap();
    other.step(300).unwrap();
    assert_ne!(other.state().gust[0], run(1).gust[0]);
}
