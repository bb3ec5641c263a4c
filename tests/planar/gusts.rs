//! Random gusts and impulses on the planar batch.

use crate::common::planar_batch::*;
use quadbatch::batch::{ControllerKind, RandomDisturbance, SimConfig, Status};
use quadbatch::planar::{PlanarGains, PlanarInitialState, PlanarPreset, PlanarSim, PlanarState};
use quadbatch::rng::{drone_key, normal_fast_keyed, uniform_range};
use quadbatch::step::{streams, StepConstants};

/// Gusts (σ 0.01 N along x, 0.006 N along y, τ 0.3 s) and impulses (5 /s, force and
/// torque): what the tests below fly.
fn gusty_config() -> SimConfig {
    SimConfig {
        disturbance: RandomDisturbance {
            seed: 0x5eed_f0a1,
            gust_std: [0.01, 0.006, 0.0],
            gust_tau: 0.3,
            impulse_rate: 5.0,
            impulse_force_std: 2e-4,
            impulse_torque_std: 2e-7,
        },
        ..SimConfig::default()
    }
}

/// With gusts and impulses every lane still equals a scalar `planar_step` loop fed the
/// noise drawn by hand from the documented streams, bit for bit, and the gust starts from
/// `σ · N(0, 1)` of stream `GUST_INIT` at step 0 (as the quadrotor's).
#[test]
fn gusty_batch_equals_scalar_loops_with_the_documented_noise_bit_for_bit() {
    let n = 37;
    let (sp, init) = hover_and_steps(n);
    let cfg = gusty_config();
    let d = cfg.disturbance;
    let mut sim = randomized(n, 12).setpoints(sp.clone()).initial(init).config(cfg).build().unwrap();
    let start: Vec<PlanarState<f32>> = (0..n).map(|i| sim.state().drone(i)).collect();
    for (i, s) in start.iter().enumerate() {
        let key = drone_key(d.seed, i as u32);
        let expect = [0, 1].map(|a| d.gust_std[a] * normal_fast_keyed(key, 0, streams::GUST_INIT + a as u32));
        assert_eq!(s.gust, expect, "drone {i}: stationary start");
    }
    sim.step(700).unwrap();
    let mut hits = 0;
    for (i, s) in start.iter().enumerate() {
        let expected = scalar_run(&sim, i, *s, Some(randomized_gains(12, i)), sp[i], None, 700);
        assert_drone_bits(&sim, i, &expected);
        hits += (0..700)
            .filter(|&t| scalar_noise(&StepConstants::new(&cfg), drone_key(d.seed, i as u32), t).impulse_on > 0.0)
            .count();
    }
    // 37 drones × 1.4 s × 5 /s ≈ 259 impulses.
    assert!(hits > 150 && hits < 400, "{hits} impulses");
    assert!((0..n).all(|i| sim.status(i) == Status::Running));
}

/// The gains of drone `i` of a `randomized(_, seed)` batch (rebuilt from the same draws).
fn randomized_gains(seed: u64, i: usize) -> PlanarGains {
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |s: u32| uniform_range(seed, i as u32, 0, s, 0.8, 1.2);
    PlanarGains {
        kp_pos: g0.kp_pos.map(|g| g * u(5)),
        kd_pos: g0.kd_pos.map(|g| g * u(6)),
        kp_att: g0.kp_att * u(7),
        ..g0
    }
}

/// Gust statistics across 8192 free-floating drones (direct control holding hover
/// thrust; the gust process does not depend on the motion): the stationary start and the
/// state after 1 and after 250 steps have mean 0 and variance σ² per axis, and the
/// regression of `g(t)` on `g(0)` is the exact decay `e^{−t/τ}`; all within 5 standard
/// errors (variance: `√(2/N)` relative; regression slope: `√(1 − ρ²)/√N`).
/// Impulses alone: about `rate · dt` of the drones are hit in one step, and a hit
/// drone's `ω` (semi-implicit Euler: `τ dt / J`, `τ = σ_J / dt · ξ`) has σ `σ_J / J`.
#[test]
fn gust_state_has_the_stationary_variance_and_the_exact_autocorrelation() {
    let n = 8192;
    let mut cfg = gusty_config();
    cfg.controller = ControllerKind::Direct;
    cfg.max_position = 1e6;
    cfg.disturbance.impulse_rate = 0.0;
    let d = cfg.disturbance;
    let mut sim = PlanarSim::builder(n).config(cfg).build().unwrap();
    let a = (-(cfg.dt as f64) / d.gust_tau as f64).exp();
    let nf = n as f64;
    let g0: [Vec<f64>; 2] = [0, 1].map(|k| sim.state().gust[k].iter().map(|&g| g as f64).collect());
    let check = |g: &[f64], k: usize, steps: u32, what: &str| {
        let sigma = d.gust_std[k] as f64;
        let mean = g.iter().sum::<f64>() / nf;
        let var = g.iter().map(|x| x * x).sum::<f64>() / nf;
        assert!(mean.abs() < 5.0 * sigma / nf.sqrt(), "{what} axis {k}: mean {mean}");
        assert!(
            (var / (sigma * sigma) - 1.0).abs() < 5.0 * (2.0 / nf).sqrt(),
            "{what} axis {k}: var {var} vs {}",
            sigma * sigma
        );
        let rho = a.powi(steps as i32);
        let slope = g.iter().zip(&g0[k]).map(|(x, y)| x * y).sum::<f64>() / g0[k].iter().map(|y| y * y).sum::<f64>();
        let tol = 5.0 * (1.0 - rho * rho).sqrt() / nf.sqrt();
        assert!((slope - rho).abs() <= tol.max(1e-6), "{what} axis {k}: slope {slope} vs e^(-t/τ) = {rho} (± {tol})");
        println!(
            "{what} axis {k}: σ² {:.4e} (expected {:.4e}), slope {slope:.6} (expected {rho:.6} ± {tol:.1e})",
            var,
            sigma * sigma
        );
    };
    for k in 0..2 {
        check(&g0[k], k, 0, "start");
    }
    sim.step(1).unwrap();
    for k in 0..2 {
        let g: Vec<f64> = sim.state().gust[k].iter().map(|&g| g as f64).collect();
        check(&g, k, 1, "1 step");
    }
    sim.step(249).unwrap();
    for k in 0..2 {
        let g: Vec<f64> = sim.state().gust[k].iter().map(|&g| g as f64).collect();
        check(&g, k, 250, "250 steps");
    }
    assert!((0..n).all(|i| sim.status(i) == Status::Running));
    // The gust moved them: the mean square x velocity is that of an integrated OU force.
    let vx2 = sim.state().vel[0].iter().map(|&v| (v as f64).powi(2)).sum::<f64>() / nf;
    assert!(vx2 > 0.0);

    // Impulses alone, torque only: one step.
    let mut cfg = gusty_config();
    cfg.controller = ControllerKind::Direct;
    cfg.disturbance = RandomDisturbance {
        gust_std: [0.0; 3],
        impulse_rate: 50.0,
        impulse_force_std: 0.0,
        impulse_torque_std: 2e-7,
        ..cfg.disturbance
    };
    let mut sim = PlanarSim::builder(n).config(cfg).build().unwrap();
    sim.step(1).unwrap();
    let p = cfg.disturbance.impulse_rate as f64 * cfg.dt as f64;
    let omegas: Vec<f64> = sim.state().omega[0].iter().filter(|&&w| w != 0.0).map(|&w| w as f64).collect();
    let frac = omegas.len() as f64 / nf;
    assert!((frac - p).abs() < 5.0 * (p * (1.0 - p) / nf).sqrt(), "hit fraction {frac} vs {p}");
    let sigma = cfg.disturbance.impulse_torque_std as f64 / PlanarPreset::Crazyflie.params().inertia as f64;
    let var = omegas.iter().map(|w| w * w).sum::<f64>() / omegas.len() as f64;
    assert!(
        (var / (sigma * sigma) - 1.0).abs() < 5.0 * (2.0 / omegas.len() as f64).sqrt(),
        "ω var {var} vs {}",
        sigma * sigma
    );
    println!("impulses: hit fraction {frac:.4} (expected {p}), ω σ {:.4e} (expected {sigma:.4e})", var.sqrt());
    // No force impulse: a drone not hit did not move sideways.
    let st = sim.state();
    assert!((0..n).filter(|&i| st.omega[0][i] == 0.0).all(|i| st.vel[0][i] == 0.0));
}

/// A batch split in two by `drone_id_offset` (at a drone that is not a multiple of 16)
/// gives each drone the bits it gets in one batch: gust start, noise and all.
#[test]
fn split_by_drone_id_offset_equals_one_batch_bit_for_bit() {
    let n = 100;
    let cut = 37;
    let (sp, init) = hover_and_steps(n);
    let cfg = gusty_config();
    let build = |range: std::ops::Range<usize>| {
        PlanarSim::builder(range.len())
            .setpoints(sp[range.clone()].to_vec())
            .initial(init[range.clone()].to_vec())
            .config(cfg)
            .drone_id_offset(range.start as u32)
            .build()
            .unwrap()
    };
    let mut whole = build(0..n);
    let mut parts = [build(0..cut), build(cut..n)];
    whole.step(800).unwrap();
    for p in &mut parts {
        p.step(500).unwrap();
        p.step(300).unwrap();
    }
    for i in 0..n {
        let (p, j) = if i < cut { (&parts[0], i) } else { (&parts[1], i - cut) };
        let bits = |x: &PlanarState<f32>| x.components().into_iter().map(|(n, v)| (n, v.to_bits())).collect::<Vec<_>>();
        assert_eq!(bits(&p.state().drone(j)), bits(&whole.state().drone(i)), "drone {i}");
        assert_eq!(p.metrics().drone(j), whole.metrics().drone(i), "drone {i}");
        assert_eq!(p.status_codes()[j], whole.status_codes()[i]);
    }
    // Without the offset the second part would draw other noise.
    let mut shifted = PlanarSim::builder(n - cut)
        .setpoints(sp[cut..].to_vec())
        .initial(init[cut..].to_vec())
        .config(cfg)
        .build()
        .unwrap();
    shifted.step(800).unwrap();
    assert_ne!(shifted.state().drone(0), whole.state().drone(cut));
}

/// Gusts and impulses do not make the CPU result depend on the thread count.
#[test]
fn gusty_one_and_two_threads_give_the_same_bits() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let n = 1000;
            let init: Vec<PlanarInitialState> =
                (0..n).map(|i| PlanarInitialState::at([uniform_range(6, i as u32, 0, 0, -0.5, 0.5), 1.0])).collect();
            let mut sim =
                randomized(n, 5).trajectories(figure8()).initial(init).config(gusty_config()).build().unwrap();
            sim.step(700).unwrap();
            sim.step(300).unwrap();
            all_bits(&sim)
        })
    };
    assert_eq!(run(1), run(2));
}

/// The figure-8 (preset, full feed-forward) under light gusts (σ 3 mN per axis ≈ 1 % of
/// the weight, τ 0.5 s) and rare small impulses still tracks: RMS a few cm at most, every
/// drone running (measured: calm 1.5 cm, light gusts 2.2 cm mean, 3.1 cm worst).
#[test]
fn figure8_under_light_gusts_still_tracks() {
    let t = figure8();
    let p = t.sample(0.0).pos;
    let cfg = SimConfig {
        disturbance: RandomDisturbance {
            seed: 8,
            gust_std: [0.003, 0.003, 0.0],
            gust_tau: 0.5,
            impulse_rate: 0.5,
            impulse_force_std: 1e-4,
            impulse_torque_std: 1e-7,
        },
        ..SimConfig::default()
    };
    let steps = ((t.duration() + 1.0) / cfg.dt as f64).round() as u32;
    let n = 256;
    let fly = |cfg: SimConfig| {
        let mut sim = PlanarSim::builder(n)
            .trajectories(t.clone())
            .initial(PlanarInitialState::at([p[0], p[1]]))
            .config(cfg)
            .build()
            .unwrap();
        sim.step(steps).unwrap();
        assert!((0..n).all(|i| sim.status(i) == Status::Running));
        let rms: Vec<f64> = (0..n).map(|i| sim.metrics().rms_error(i) as f64).collect();
        (rms.iter().sum::<f64>() / n as f64, rms.iter().cloned().fold(0.0, f64::max))
    };
    let (calm, _) = fly(SimConfig::default());
    let (mean, max) = fly(cfg);
    println!("figure-8 RMS: calm {calm:.3e} m, light gusts mean {mean:.3e} m, max {max:.3e} m");
    assert!(mean > calm, "gusts should cost something: {mean} vs {calm}");
    assert!(mean < 0.04 && max < 0.08, "gusty figure-8: mean {mean}, max {max}");
}
