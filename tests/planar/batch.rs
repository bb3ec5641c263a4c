//! The planar drone in a batch ([`PlanarSim`]) on the CPU backend: every lane equals a
//! scalar `planar_step` loop bit for bit, thread counts and trajectory sharing do not
//! change a bit, trajectory tracking with and without feed-forward, input validation.

use crate::common::planar_batch::*;
use quadbatch::batch::{ControllerKind, FeedForward, PerDrone, RandomDisturbance, SimConfig, Status};
use quadbatch::planar::{
    PlanarDisturbance, PlanarGains, PlanarInitialState, PlanarParams, PlanarPreset, PlanarReference, PlanarSim,
    PlanarState,
};
use quadbatch::rng::uniform_range;
use quadbatch::trajectory::{find_segment, sample_position, seg_tau, Trajectory};
use quadbatch::Error;

/// 300 drones (not a multiple of 16 or 256) with per-drone parameters and gains (±20 %),
/// half hovering and half stepping 1 m / 0.6 m, control every 2nd step, 5 s in three
/// calls of `step`: every drone equals its scalar loop bit for bit; hover stays put and
/// the steps settle into the 5 cm band within 3 s (the slowest gain draw takes ~2.6 s).
#[test]
fn batch_hover_and_steps_equal_scalar_loops_bit_for_bit() {
    let n = 300;
    let (sp, init) = hover_and_steps(n);
    let cfg = SimConfig { ctrl_decimation: 2, ..SimConfig::default() };
    let mut sim = randomized(n, 11).setpoints(sp.clone()).initial(init).config(cfg).build().unwrap();
    let start: Vec<PlanarState<f32>> = (0..n).map(|i| sim.state().drone(i)).collect();
    for k in [1200, 1, 1299] {
        sim.step(k).unwrap();
    }
    assert_eq!(sim.steps_taken(), 2500);
    assert!((sim.time() - 5.0).abs() < 1e-6); // dt is an f32: 0.002 + 9.5e-11
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |i: usize, s: u32, lo: f32, hi: f32| uniform_range(11, i as u32, 0, s, lo, hi);
    let mut worst_hover = 0.0f64;
    let mut worst_step = 0.0f64;
    let mut worst_settle = 0.0f32;
    for i in 0..n {
        let g = PlanarGains {
            kp_pos: g0.kp_pos.map(|x| x * u(i, 5, 0.8, 1.2)),
            kd_pos: g0.kd_pos.map(|x| x * u(i, 6, 0.8, 1.2)),
            kp_att: g0.kp_att * u(i, 7, 0.8, 1.2),
            ..g0
        };
        let expected = scalar_run(&sim, i, start[i], Some(g), sp[i], None, 2500);
        assert_drone_bits(&sim, i, &expected);
        assert_eq!(sim.status(i), Status::Running);
        let e = distance(sim.state().drone(i).pos, sim.target_position(i));
        if i % 2 == 0 {
            worst_hover = worst_hover.max(sim.metrics().err_max[0][i] as f64);
        } else {
            worst_step = worst_step.max(e);
            worst_settle = worst_settle.max(sim.metrics().settle_time[0][i]);
        }
    }
    println!("hover: max error {worst_hover:.2e} m; steps: final error {worst_step:.2e} m, settle {worst_settle:.3} s");
    assert!(worst_hover < 1e-5, "hover drifted {worst_hover}");
    assert!(worst_step < 0.01, "step final error {worst_step}");
    assert!(worst_settle > 0.5 && worst_settle < 3.0, "settle {worst_settle}");
}

/// Trajectories, shared and per drone (different centres), with control every 3rd step
/// and steps split across calls: each drone equals its scalar loop bit for bit.
#[test]
fn batch_trajectories_equal_scalar_loops_bit_for_bit() {
    let n = 40;
    let cfg = SimConfig { ctrl_decimation: 3, ..SimConfig::default() };
    let shared = figure8();
    let each: Vec<Trajectory> = (0..n)
        .map(|i| Trajectory::figure8([0.05 * i as f64, 1.0 + 0.01 * i as f64, 0.0], 1.0, 0.5, 5.0, 1).unwrap())
        .collect();
    for per_drone in [false, true] {
        let builder = PlanarSim::builder(n).config(cfg);
        let builder = if per_drone { builder.trajectories(each.clone()) } else { builder.trajectories(shared.clone()) };
        let init: Vec<PlanarInitialState> = (0..n)
            .map(|i| {
                let t = if per_drone { &each[i] } else { &shared };
                let p = t.sample(0.0).pos;
                PlanarInitialState::at([p[0] + 0.01 * (i % 3) as f32, p[1]])
            })
            .collect();
        let mut sim = builder.initial(init).build().unwrap();
        let start: Vec<PlanarState<f32>> = (0..n).map(|i| sim.state().drone(i)).collect();
        for k in [500, 250, 251] {
            sim.step(k).unwrap();
        }
        for i in 0..n {
            let t = if per_drone { &each[i] } else { &shared };
            let g = PlanarPreset::Crazyflie.gains();
            let expected = scalar_run(&sim, i, start[i], Some(g), PlanarReference::at([0.0, 1.0]), Some(t), 1001);
            assert_drone_bits(&sim, i, &expected);
        }
    }
}

/// 1000 drones (4 chunks, a short tail) with per-drone parameters, setpoints and
/// trajectories: 1 and 2 threads give the same bits.
#[test]
fn one_and_two_threads_give_the_same_bits() {
    let run = |threads: usize| {
        rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap().install(|| {
            let n = 1000;
            // 16 distinct trajectories (each a min-snap solve), given per drone.
            let distinct: Vec<Trajectory> = (0..16)
                .map(|i| Trajectory::figure8([0.0, 1.0 + 0.01 * i as f64, 0.0], 1.0, 0.5, 5.0, 1).unwrap())
                .collect();
            let trajs: Vec<Trajectory> = (0..n).map(|i| distinct[(i * 7) % 16].clone()).collect();
            let init: Vec<PlanarInitialState> =
                (0..n).map(|i| PlanarInitialState::at([uniform_range(5, i as u32, 0, 0, -0.5, 0.5), 1.0])).collect();
            let mut sim = randomized(n, 4).trajectories(trajs).initial(init).build().unwrap();
            sim.step(600).unwrap();
            sim.step(400).unwrap();
            all_bits(&sim)
        })
    };
    assert_eq!(run(1), run(2));
}

/// The same trajectory given once (sampled once per 16 drones) or once per drone
/// (gathered per lane) gives the same bits.
#[test]
fn shared_and_per_drone_trajectories_give_the_same_bits() {
    let n = 100;
    let t = figure8();
    let p = t.sample(0.0).pos;
    let run = |traj: PerDrone<Trajectory>| {
        let mut sim =
            randomized(n, 8).trajectories(traj).initial(PlanarInitialState::at([p[0], p[1]])).build().unwrap();
        sim.step(3000).unwrap();
        all_bits(&sim)
    };
    assert_eq!(run(PerDrone::shared(t.clone())), run(PerDrone::each(vec![t.clone(); n])));
}

/// RMS error in the plane, mean and max over a batch of 256 drones with parameters
/// `params`, of the built-in figure-8 (1 m × 0.5 m, 5 s lap, plus 5 s of ramps and 1 s
/// of hold) flown from its start.
fn figure8_batch_rms(params: PlanarParams, feedforward: FeedForward) -> (f64, f64) {
    let t = figure8();
    let p = t.sample(0.0).pos;
    let cfg = SimConfig { feedforward, ..SimConfig::default() };
    let steps = ((t.duration() + 1.0) / cfg.dt as f64).round() as u32;
    let mut sim = PlanarSim::builder(256)
        .params(params)
        .trajectories(t)
        .initial(PlanarInitialState::at([p[0], p[1]]))
        .config(cfg)
        .build()
        .unwrap();
    sim.step(steps).unwrap();
    let rms: Vec<f64> = (0..256).map(|i| sim.metrics().rms_error(i) as f64).collect();
    assert!((0..256).all(|i| sim.status(i) == Status::Running));
    let mean = rms.iter().sum::<f64>() / 256.0;
    let max = rms.iter().cloned().fold(0.0, f64::max);
    (mean, max)
}

/// Feed-forward in the batch. With ideal rotors (no lag, no drag: the controller's model
/// is exact) the full flatness feed-forward leaves only the zero-order hold and rounding;
/// with the preset (20/40 ms lag, drag) the unmodeled lag dominates, full feed-forward
/// still beats none by far (tests/planar/control.rs explains why acceleration-only
/// happens to do a little better there).
#[test]
fn figure8_in_the_batch_tracks_much_better_with_full_feedforward() {
    let ideal = PlanarParams { tau_up: 0.0, tau_down: 0.0, drag: [0.0; 2], ..PlanarPreset::Crazyflie.params() };
    let (full, _) = figure8_batch_rms(ideal, FeedForward::Full);
    let (acc, _) = figure8_batch_rms(ideal, FeedForward::Acceleration);
    let (off, _) = figure8_batch_rms(ideal, FeedForward::Off);
    println!("figure-8 RMS, ideal rotors: full {full:.3e} m, acceleration {acc:.3e} m, off {off:.3e} m");
    assert!(full < 2e-3 && full < 0.1 * acc, "ideal: full {full} vs acceleration {acc}");
    assert!(acc < 0.5 * off, "ideal: acceleration {acc} vs off {off}");
    let preset = PlanarPreset::Crazyflie.params();
    let (full, full_max) = figure8_batch_rms(preset, FeedForward::Full);
    let (acc, _) = figure8_batch_rms(preset, FeedForward::Acceleration);
    let (off, _) = figure8_batch_rms(preset, FeedForward::Off);
    println!("figure-8 RMS, preset: full {full:.3e} m (max {full_max:.3e}), acceleration {acc:.3e} m, off {off:.3e} m");
    assert!(full < 0.02 && acc < 0.02, "preset: full {full}, acceleration {acc}");
    assert!(off > 5.0 * full, "preset: off {off} vs full {full}");
}

/// Direct control: hover thrusts keep a drone in place; a thrust difference turns it the
/// documented way (`τ = arm (T2 − T1)` > 0 ⇒ θ grows); the cascaded controller
/// overwrites direct commands.
#[test]
fn direct_rotor_thrusts_hold_hover_and_turn_the_drone() {
    let p = PlanarPreset::Crazyflie.params();
    let hover = p.hover_thrust_per_rotor();
    let cfg = SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() };
    let mut sim =
        PlanarSim::builder(3).params(PlanarParams { tau_up: 0.0, tau_down: 0.0, ..p }).config(cfg).build().unwrap();
    sim.set_rotor_thrusts(&[hover, hover, hover * 0.99, hover * 1.01, 10.0, 10.0]).unwrap();
    sim.step(50).unwrap();
    let s = sim.state();
    assert!(distance(s.drone(0).pos, [0.0, 1.0]) < 1e-3, "{:?}", s.drone(0).pos);
    assert!(s.theta[0][1] > 0.01, "theta {}", s.theta[0][1]);
    // Clamped to thrust_max.
    assert_eq!(s.thrust_cmd[0][2], p.thrust_max);
    let e = sim.set_rotor_thrusts(&[hover; 5]).unwrap_err();
    assert!(matches!(e, Error::Length { got: 5, expected: 6, .. }), "{e}");
    assert_eq!(invalid_field(sim.set_rotor_thrusts(&[f32::NAN; 6]).unwrap_err()), "rotor thrusts[0]");
}

#[test]
fn bad_inputs_are_rejected_naming_the_field() {
    let wrong_len = PlanarSim::builder(10).params(vec![PlanarPreset::Crazyflie.params(); 3]).build().unwrap_err();
    assert!(
        matches!(&wrong_len, Error::PerDroneLength { field, got: 3, drones: 10 } if field == "params"),
        "{wrong_len}"
    );
    let e = PlanarSim::builder(10).trajectories(vec![figure8(); 2]).build().unwrap_err();
    assert!(matches!(&e, Error::PerDroneLength { field, .. } if field == "trajectories"), "{e}");

    let mut params = vec![PlanarPreset::Crazyflie.params(); 4];
    params[1].mass = -0.03;
    assert_eq!(invalid_field(PlanarSim::builder(4).params(params).build().unwrap_err()), "params[1].mass");
    let nan_inertia = PlanarParams { inertia: f32::NAN, ..PlanarPreset::Crazyflie.params() };
    assert_eq!(invalid_field(PlanarSim::builder(4).params(nan_inertia).build().unwrap_err()), "params.inertia");
    let nan_sp = PlanarReference::at([f32::NAN, 1.0]);
    assert_eq!(invalid_field(PlanarSim::builder(4).setpoints(nan_sp).build().unwrap_err()), "setpoints.pos[0]");
    let mut init = vec![PlanarInitialState::at([0.0, 1.0]); 4];
    init[2].theta = f32::INFINITY;
    assert_eq!(invalid_field(PlanarSim::builder(4).initial(init).build().unwrap_err()), "initial[2].theta");
    let bad_gain = PlanarGains { kd_att: -1.0, ..PlanarPreset::Crazyflie.gains() };
    assert_eq!(invalid_field(PlanarSim::builder(4).gains(bad_gain).build().unwrap_err()), "gains.kd_att");
    let bad_dist = PlanarDisturbance { torque: f32::NAN, ..Default::default() };
    assert_eq!(invalid_field(PlanarSim::builder(4).disturbances(bad_dist).build().unwrap_err()), "disturbances.torque");
    assert_eq!(invalid_field(PlanarSim::builder(0).build().unwrap_err()), "drones");

    let lqr = SimConfig { controller: ControllerKind::Lqr, ..SimConfig::default() };
    let e = PlanarSim::builder(4).config(lqr).build().unwrap_err();
    assert!(e.to_string().contains("no LQR"), "{e}");
    assert_eq!(invalid_field(e), "config.controller");
    let gusty = SimConfig {
        disturbance: RandomDisturbance { gust_std: [0.01; 3], gust_tau: 0.5, ..Default::default() },
        ..SimConfig::default()
    };
    // Random disturbances are flown now (they were rejected before); bad ones name the field.
    let mut sim = PlanarSim::builder(4).config(gusty).build().unwrap();
    assert!(sim.state().gust[0].iter().all(|g| *g != 0.0));
    sim.step(10).unwrap();
    let bad_tau = SimConfig { disturbance: RandomDisturbance { gust_tau: -1.0, ..gusty.disturbance }, ..gusty };
    assert!(invalid_field(PlanarSim::builder(4).config(bad_tau).build().unwrap_err()).starts_with("config.disturbance"));
    let bad_dt = SimConfig { dt: 0.0, ..SimConfig::default() };
    assert_eq!(invalid_field(PlanarSim::builder(4).config(bad_dt).build().unwrap_err()), "config.dt");
}

/// A constant force and the ground along world y: a drone pushed down by more than it
/// can lift crashes when it passes below `ground_z` (measured along y) and is frozen.
#[test]
fn ground_is_along_world_y_and_crashed_drones_freeze() {
    let p = PlanarPreset::Crazyflie.params();
    let cfg = SimConfig { ground_z: Some(0.5), ..SimConfig::default() };
    let push = PlanarDisturbance { force: [0.0, -3.0 * p.mass * 9.81], torque: 0.0 };
    let mut sim =
        PlanarSim::builder(2).disturbances(vec![PlanarDisturbance::default(), push]).config(cfg).build().unwrap();
    sim.step(1000).unwrap();
    assert_eq!(sim.status(0), Status::Running);
    assert_eq!(sim.status(1), Status::Crashed);
    let frozen = sim.state().drone(1);
    assert!(frozen.pos[1] < 0.5);
    sim.step(10).unwrap();
    assert_eq!(sim.state().drone(1), frozen);
}

/// `target_position` follows the trajectory's x–y at the current time.
#[test]
fn target_position_samples_the_trajectory_x_y() {
    let t = figure8();
    let mut sim = PlanarSim::builder(1).trajectories(t.clone()).build().unwrap();
    sim.step(1234).unwrap();
    let time = sim.time() as f32;
    let seg = &t.segments()[find_segment(t.segments(), time)];
    let p = sample_position(&seg.coeffs, seg_tau(seg, time));
    assert_eq!(sim.target_position(0), [p[0], p[1]]);
}
