//! The planar drone in a batch ([`PlanarSim`]) on the CPU backend: every lane equals a
//! scalar `planar_step` loop bit for bit, thread counts and trajectory sharing do not
//! change a bit, trajectory tracking with and without feed-forward, input validation,
//! and the planar scenario through the command line.

use quadbatch::batch::{ControllerKind, FeedForward, Metrics, PerDrone, RandomDisturbance, SimConfig, Status};
use quadbatch::planar::{
    planar_step, planar_trajectory_reference, PlanarController, PlanarDisturbance, PlanarGains, PlanarInitialState,
    PlanarParams, PlanarPreset, PlanarReference, PlanarSim, PlanarSimBuilder, PlanarState,
};
use quadbatch::rng::{drone_key, hash_step, normal_fast_keyed, uniform_range};
use quadbatch::step::{streams, StepConstants, StepNoise};
use quadbatch::trajectory::{find_segment, sample_position, seg_tau, Trajectory};
use quadbatch::Error;

// ---------------------------------------------------------------------------------------
// Helpers.

/// `n` drones with per-drone parameters (mass, inertia, arm, lag ±15–20 %) and gains
/// (±20 %), drawn from seed `seed`.
fn randomized(n: usize, seed: u64) -> PlanarSimBuilder {
    let base = PlanarPreset::Crazyflie.params();
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |i: usize, s: u32, lo: f32, hi: f32| uniform_range(seed, i as u32, 0, s, lo, hi);
    let params: Vec<PlanarParams> = (0..n)
        .map(|i| PlanarParams {
            mass: base.mass * u(i, 0, 0.85, 1.15),
            inertia: base.inertia * u(i, 1, 0.85, 1.15),
            arm: base.arm * u(i, 2, 0.9, 1.1),
            tau_up: base.tau_up * u(i, 3, 0.8, 1.2),
            tau_down: base.tau_down * u(i, 4, 0.8, 1.2),
            ..base
        })
        .collect();
    let gains: Vec<PlanarGains> = (0..n)
        .map(|i| PlanarGains {
            kp_pos: g0.kp_pos.map(|g| g * u(i, 5, 0.8, 1.2)),
            kd_pos: g0.kd_pos.map(|g| g * u(i, 6, 0.8, 1.2)),
            kp_att: g0.kp_att * u(i, 7, 0.8, 1.2),
            ..g0
        })
        .collect();
    PlanarSim::builder(n).params(params).gains(gains)
}

/// Drone `i` of a hover/step batch: even drones hover at their setpoint, odd drones start
/// 1 m (mixed directions) away from it.
fn hover_and_steps(n: usize) -> (Vec<PlanarReference>, Vec<PlanarInitialState>) {
    let sp: Vec<PlanarReference> = (0..n).map(|i| PlanarReference::at([0.1 * (i % 7) as f32, 1.0])).collect();
    let init = (0..n)
        .map(|i| {
            let p = sp[i].pos;
            let d = match i % 4 {
                1 => [1.0, 0.0],
                3 => [0.0, -0.6],
                _ => [0.0, 0.0],
            };
            PlanarInitialState::at([p[0] + d[0], p[1] + d[1]])
        })
        .collect();
    (sp, init)
}

/// The noise of one step of one planar drone, drawn as DESIGN.md's streams say (scalar
/// `f32`, independently of the CPU backend's 16-lane draw): gust and force x, y, the
/// first torque component.
fn scalar_noise(k: &StepConstants<f32>, key: u32, step: u32) -> StepNoise<f32> {
    let mut noise = StepNoise::zero();
    if k.gust {
        noise.gust =
            [normal_fast_keyed(key, step, streams::GUST), normal_fast_keyed(key, step, streams::GUST + 1), 0.0];
    }
    if k.impulses {
        let u = (hash_step(key, step, streams::IMPULSE_TRIGGER) >> 8) as f32 * (1.0 / 16_777_216.0);
        noise.impulse_on = if u < k.impulse_p { 1.0 } else { 0.0 };
        noise.impulse_force = [
            normal_fast_keyed(key, step, streams::IMPULSE_FORCE),
            normal_fast_keyed(key, step, streams::IMPULSE_FORCE + 1),
            0.0,
        ];
        noise.impulse_torque = [normal_fast_keyed(key, step, streams::IMPULSE_TORQUE), 0.0, 0.0];
    }
    noise
}

fn zero_metrics() -> Metrics<f32> {
    Metrics::zeros(1).map(|_| 0.0)
}

/// Drone `i` flown alone with scalar `f32` `planar_step` for `steps` steps from `state`,
/// exactly as the batch documents it (trajectory sampled on control steps and held,
/// metrics against the trajectory at the end of each step), with the noise of drone id `i`.
fn scalar_run(
    sim: &PlanarSim,
    i: usize,
    mut state: PlanarState<f32>,
    gains: Option<PlanarGains>,
    setpoint: PlanarReference,
    traj: Option<&Trajectory>,
    steps: u64,
) -> (PlanarState<f32>, Metrics<f32>, f32) {
    let cfg = *sim.config();
    let k = StepConstants::<f32>::new(&cfg);
    let model = sim.models()[i % sim.models().len()];
    let mut metrics = zero_metrics();
    let mut status = 0.0f32;
    let dt = cfg.dt as f64;
    let mut reference = setpoint;
    let key = drone_key(cfg.disturbance.seed, i as u32);
    for step in 0..steps {
        let run = cfg.is_control_step(step);
        let target = match traj {
            None => setpoint.pos,
            Some(t) => {
                if run {
                    reference = planar_trajectory_reference(&t.sample((step as f64 * dt) as f32));
                }
                let p = t.sample(((step + 1) as f64 * dt) as f32).pos;
                [p[0], p[1]]
            }
        };
        let controller = gains.as_ref().map_or(PlanarController::Direct, PlanarController::Cascaded);
        let t_after = ((step + 1) as f64 * dt) as f32;
        let noise = scalar_noise(&k, key, step as u32);
        planar_step(
            &mut state,
            &mut metrics,
            &mut status,
            &model,
            controller,
            &reference,
            target,
            &noise,
            &k,
            run,
            t_after,
        );
    }
    (state, metrics, status)
}

fn assert_drone_bits(sim: &PlanarSim, i: usize, expected: &(PlanarState<f32>, Metrics<f32>, f32)) {
    let (s, m, st) = expected;
    let state = sim.state().drone(i);
    let bits = |x: &PlanarState<f32>| x.components().into_iter().map(|(n, v)| (n, v.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&state), bits(s), "drone {i}: state");
    let mbits = |x: &Metrics<f32>| x.components().into_iter().map(|(n, v)| (n, v.to_bits())).collect::<Vec<_>>();
    assert_eq!(mbits(&sim.metrics().drone(i)), mbits(m), "drone {i}: metrics");
    assert_eq!(sim.status_codes()[i], *st as u32, "drone {i}: status");
}

fn distance(a: [f32; 2], b: [f32; 2]) -> f64 {
    ((a[0] as f64 - b[0] as f64).powi(2) + (a[1] as f64 - b[1] as f64).powi(2)).sqrt()
}

fn figure8() -> Trajectory {
    Trajectory::figure8([0.0, 1.0, 0.0], 1.0, 0.5, 5.0, 1).unwrap()
}

/// Bits of the whole state and metrics.
fn all_bits(sim: &PlanarSim) -> Vec<u32> {
    let mut out: Vec<u32> = Vec::new();
    for (_, v) in sim.state().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    for (_, v) in sim.metrics().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    out.extend_from_slice(sim.status_codes());
    out
}

fn invalid_field(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } => field,
        other => panic!("expected InvalidValue, got {other}"),
    }
}

// ---------------------------------------------------------------------------------------
// The batch equals the scalar step.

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

// ---------------------------------------------------------------------------------------
// Tracking.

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

/// Feed-forward in the batch. With ideal rotors (no lag, no drag: eq. 19's model is
/// exact) the full flatness feed-forward leaves only the zero-order hold and rounding;
/// with the preset (20/40 ms lag, drag) the unmodeled lag dominates, full feed-forward
/// still beats none by far (tests/planar.rs explains why acceleration-only happens to do
/// a little better there).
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

// ---------------------------------------------------------------------------------------
// Validation.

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

// ---------------------------------------------------------------------------------------
// Scenario and command line.

fn quadbatch(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadbatch")).args(args).output().expect("run quadbatch");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn cli_runs_the_planar_figure8_example() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/planar_figure8.toml");
    let (code, out, err) = quadbatch(&["run", path, "--drones", "64", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    println!("{v}");
    // 2 laps + 5 s of ramps + 1 s hold at 500 Hz.
    assert_eq!(v["steps"], 8000);
    assert_eq!(v["drones"], 64);
    assert_eq!(v["converged"], 64, "{v}");
    assert_eq!(v["diverged"], 0);
    assert!(v["backend"].as_str().unwrap().contains("planar"), "{v}");
    // Full feed-forward with the preset's rotor lag (which eq. 19 does not model): about
    // 1.9 cm over 2 laps (0.2 mm at the end, after the hold).
    let rms = v["rms_position_error_m"].as_f64().unwrap();
    assert!(rms > 1e-3 && rms < 0.03, "rms {rms}");
    let fin = v["final_position_error_percentiles_m"]["max"].as_f64().unwrap();
    assert!(fin < 0.005, "final error {fin}");
}

#[test]
fn planar_scenarios_reject_what_the_planar_drone_does_not_have() {
    let dir = std::env::temp_dir().join(format!("quadbatch-planar-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let head = "drones = 16\n[vehicle]\nkind = \"planar\"\n";
    for (body, key) in [
        ("[gains]\nkp_pos = [1.0, 1.0, 1.0]\n", "gains"),
        ("[sim]\ncontroller = \"lqr\"\n", "sim.controller"),
        ("[initial]\nposition_spread = [0.0, 0.0, 0.1]\n", "initial.position_spread[2]"),
    ] {
        let file = dir.join("bad.toml");
        let text = if body.starts_with("[vehicle") { body.to_string() } else { format!("{head}{body}") };
        std::fs::write(&file, text).unwrap();
        let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
        assert_ne!(code, 0, "{body}");
        assert!(err.contains(&format!("`{key}`")), "{body}: {err}");
    }
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[vehicle]\nkind = \"planar\"\ninertia = [1e-5, 1e-5, 2e-5]\n").unwrap();
    let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("`vehicle.inertia`"), "{err}");
    std::fs::write(&file, "[vehicle]\nkind = \"hexacopter\"\n").unwrap();
    let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("kind"), "{err}");
    // A planar hover scenario from a setpoint (no trajectory) converges.
    std::fs::write(
        &file,
        "drones = 32\n[vehicle]\nkind = \"planar\"\nmass = 0.032\n[sim]\nduration = 4.0\n\
         [setpoint]\nposition = [0.5, 1.5, 0.0]\n[initial]\nposition = [0.0, 1.0, 0.0]\nposition_spread = [0.2, 0.2, 0.0]\n",
    )
    .unwrap();
    let (code, out, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["converged"], 32, "{v}");
    // A planar scenario with `[disturbance]` is flown now (it was rejected before).
    std::fs::write(
        &file,
        "drones = 32\n[vehicle]\nkind = \"planar\"\n[sim]\nduration = 2.0\n[setpoint]\nposition = [0.0, 1.0, 0.0]\n\
         [initial]\nposition = [0.0, 1.0, 0.0]\n[disturbance]\nseed = 3\ngust_std = [0.003, 0.003, 0.0]\ngust_tau = 0.5\n",
    )
    .unwrap();
    let (code, out, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["diverged"], 0, "{v}");
    std::fs::remove_dir_all(&dir).ok();
}

// ---------------------------------------------------------------------------------------
// Random gusts and impulses.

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
