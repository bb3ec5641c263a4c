//! The LQR controller on the GPU: parity with the CPU (the same randomized scenarios as
//! the cascaded parity tests, with per-drone LQR gains designed for each drone's own
//! parameters and one of several Q/R weightings), and status parity for a drone with an
//! absurd gain.

use super::parity::compare_sims;
use super::scenario::{Parts, Scenario};
use crate::common::{wrap, yaw_of};
use quadbatch::control::lqr::{LqrGain, QUAD_INPUTS, QUAD_STATES};
use quadbatch::gpu::GpuContext;
use quadbatch::{BackendKind, ControllerKind, Disturbance, Integrator, PerDrone, Preset, QuadParams, Sim, Status};
use std::sync::Arc;

/// How the Q/R weights of drone `i % 5` differ from Bryson's rule
/// ([`LqrGain::default_weights`]): `(q scale per state group [p, v, θ, ω], r scale)`:
/// the rule itself, dearer inputs (slower), a softer and better damped position loop,
/// cheaper inputs (faster), a stiffer attitude loop. (A position weight ×4 alone is too
/// much for this scenario's starts, up to 1 m, 0.3 rad and 0.5 rad/s off: LQR has no
/// tilt limit, and a few drones in a thousand flip over and fly off, on both backends.)
const WEIGHTINGS: [([f64; 4], f64); 5] = [
    ([1.0, 1.0, 1.0, 1.0], 1.0),
    ([1.0, 1.0, 1.0, 1.0], 4.0),
    ([0.5, 2.0, 1.0, 1.0], 1.0),
    ([1.0, 1.0, 1.0, 1.0], 0.25),
    ([2.0, 1.0, 10.0, 3.0], 2.0),
];

/// The LQR gain of `params` under weighting `w` (an index into [`WEIGHTINGS`]).
fn design(params: &QuadParams, w: usize) -> LqrGain {
    let (q0, r0) = LqrGain::default_weights(params);
    let (qs, rs) = WEIGHTINGS[w];
    let q: [f64; QUAD_STATES] = std::array::from_fn(|j| q0[j] * qs[j / 3]);
    let r: [f64; QUAD_INPUTS] = r0.map(|x| x * rs);
    LqrGain::design(params, &q, &r).unwrap_or_else(|e| panic!("LQR design for weighting {w}: {e}")).0
}

/// Per-drone LQR gains for `params`: drone `i` gets weighting `i % 5`, designed for its
/// own parameters (on every core: a few thousand 12-state Riccati solves).
fn per_drone_gains(params: &[QuadParams]) -> Vec<LqrGain> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let chunk = params.len().div_ceil(threads).max(1);
    std::thread::scope(|s| {
        let handles: Vec<_> = params
            .chunks(chunk)
            .enumerate()
            .map(|(c, ps)| {
                s.spawn(move || ps.iter().enumerate().map(|(k, p)| design(p, (c * chunk + k) % 5)).collect::<Vec<_>>())
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().expect("design thread")).collect()
    })
}

/// The scenario's batch flown by LQR: per-drone gains, no constant disturbance (LQR has
/// no integral action, so a constant force would leave a steady offset; the tracking
/// check below wants the setpoint itself).
fn lqr_parts(scenario: &Scenario) -> (Parts, Vec<LqrGain>) {
    let mut parts = scenario.parts();
    parts.config.controller = ControllerKind::Lqr;
    parts.disturbances = vec![Disturbance::default(); scenario.drones];
    let gains = per_drone_gains(&parts.params);
    (parts, gains)
}

/// LQR flies every drone of the CPU reference to its final setpoint: position within
/// 1 cm and yaw within 0.01 rad, still running.
fn assert_tracks(cpu: &Sim, scenario: &Scenario) {
    let sp = scenario.setpoints(1);
    let (mut worst_pos, mut worst_yaw) = (0.0f32, 0.0f64);
    for (i, sp) in sp.iter().enumerate() {
        assert_eq!(cpu.status(i), Status::Running, "{scenario:?}: drone {i} on the CPU");
        let s = cpu.state().drone(i);
        let err = (0..3).map(|k| (s.pos[k] - sp.position[k]).powi(2)).sum::<f32>().sqrt();
        let yaw = wrap(yaw_of(s.quat) - sp.yaw as f64).abs();
        assert!(err < 0.01, "{scenario:?}: drone {i} (weighting {}) ends {err} m from its setpoint", i % 5);
        assert!(yaw < 0.01, "{scenario:?}: drone {i} (weighting {}) ends {yaw} rad off its yaw", i % 5);
        worst_pos = worst_pos.max(err);
        worst_yaw = worst_yaw.max(yaw);
    }
    // The comparison is between drones that moved: the setpoint step is not trivial.
    let before = scenario.setpoints(0);
    let moved = (0..scenario.drones)
        .map(|i| (0..3).map(|k| (sp[i].position[k] - before[i].position[k]).powi(2)).sum::<f32>().sqrt())
        .fold(0.0f32, f32::max);
    assert!(moved > 0.5, "{scenario:?}: the setpoint step is too small ({moved} m)");
    println!("{scenario:?}: CPU final errors ≤ {worst_pos:.2e} m, yaw ≤ {worst_yaw:.2e} rad");
}

/// Runs the LQR version of `scenario` on both backends and checks every final quantity
/// against the cascaded parity tolerances.
fn check_lqr_parity(scenario: &Scenario) {
    let Some(ctx) = super::context() else { return };
    let (parts, gains) = lqr_parts(scenario);
    let builder = parts.builder().lqr_gains(PerDrone::each(gains));
    let cpu = scenario.run(builder.clone(), BackendKind::Cpu, None);
    let gpu = scenario.run(builder, BackendKind::Gpu, Some(&ctx));
    assert_eq!(cpu.steps_taken(), gpu.steps_taken());
    assert_tracks(&cpu, scenario);
    // No integral term: both keep the position-error integral at zero.
    assert!(gpu.state().pos_int.iter().all(|c| c.iter().all(|&x| x == 0.0)), "LQR left a position integral");
    let report = compare_sims(&gpu, &cpu);
    println!("LQR {scenario:?} on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "LQR {scenario:?}: GPU differs from CPU:\n{}", report.failures.join("\n"));
}

/// 4 096 drones, 4 500 steps (3 s before the setpoint step, 6 s after).
fn scenario(preset: Preset, integrator: Integrator, ctrl_decimation: u32) -> Scenario {
    Scenario { preset, integrator, drones: 4096, steps: 4500, ctrl_decimation, seed: 0x1a7 }
}

#[test]
fn lqr_parity_crazyflie_rk4() {
    check_lqr_parity(&scenario(Preset::Crazyflie, Integrator::Rk4, 1));
}

#[test]
fn lqr_parity_hummingbird_rk4() {
    check_lqr_parity(&scenario(Preset::Hummingbird, Integrator::Rk4, 2));
}

#[test]
fn lqr_parity_crazyflie_semi_implicit_euler() {
    check_lqr_parity(&scenario(Preset::Crazyflie, Integrator::SemiImplicitEuler, 1));
}

/// A shared gain (one `LqrGain` for the whole batch, `lqr_len` 1) reads the same as the
/// same gain repeated per drone, bit for bit.
#[test]
fn lqr_shared_gain_equals_the_same_gain_per_drone() {
    let Some(ctx) = super::context() else { return };
    let s = Scenario {
        preset: Preset::Hummingbird,
        integrator: Integrator::Rk4,
        drones: 300,
        steps: 600,
        ctrl_decimation: 1,
        seed: 0x5a,
    };
    let mut parts = s.parts();
    parts.config.controller = ControllerKind::Lqr;
    let gain = design(&Preset::Hummingbird.params(), 1);
    let shared = s.run(parts.clone().builder().lqr_gains(gain), BackendKind::Gpu, Some(&ctx));
    let each = s.run(parts.builder().lqr_gains(vec![gain; s.drones]), BackendKind::Gpu, Some(&ctx));
    assert_eq!(shared.batch().lqr_gains().len(), 1);
    assert_eq!(shared.state(), each.state());
    assert_eq!(shared.metrics(), each.metrics());
    assert_eq!(shared.status_codes(), each.status_codes());
}

/// The GPU has the LQR controller: `Auto` picks it rather than falling back to the CPU.
#[test]
fn lqr_batches_run_on_the_gpu_under_auto() {
    if super::context().is_none() {
        return;
    }
    let config = quadbatch::SimConfig { controller: ControllerKind::Lqr, ..quadbatch::SimConfig::default() };
    let mut sim = Sim::builder(64).config(config).backend(BackendKind::Auto).build().expect("build");
    assert_eq!(sim.backend(), BackendKind::Gpu, "{}", sim.backend_note());
    sim.step(10).expect("step");
}

const STATUS_DRONES: usize = 1024;
const STATUS_STEPS: u32 = 1500;
/// `K[1][9] = −1e30` (roll torque from the roll rate, with the wrong sign): the roll
/// torque sits at the rotor limits in the direction of the roll rate, which runs past
/// the rate bound after some steps; the GPU must stop it at the same step.
const ABSURD_GAIN: usize = 100;
/// `K[2][10] = f32::MAX` with a 2 rad/s pitch rate: the pitch torque overflows to −∞ at
/// the first control step, so the drone is diverged at once and frozen at its initial
/// state.
const OVERFLOWING_GAIN: usize = 600;

fn status_scenario() -> Scenario {
    Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: STATUS_DRONES,
        steps: STATUS_STEPS,
        ctrl_decimation: 1,
        seed: 0x5eed,
    }
}

fn run_status(parts: &Parts, gains: &[LqrGain], backend: BackendKind, ctx: Option<&Arc<GpuContext>>) -> Sim {
    let mut b = parts.clone().builder().lqr_gains(gains.to_vec()).backend(backend);
    if let Some(c) = ctx {
        b = b.gpu_context(c.clone());
    }
    let mut sim = b.build().expect("build");
    sim.step(STATUS_STEPS / 2).expect("step");
    sim.step(STATUS_STEPS - STATUS_STEPS / 2).expect("step");
    sim
}

/// Every state component and metric of drone `i` is bit-identical in `a` and `b`, and
/// its status too if `with_status`.
fn assert_drone_bits_equal(a: &Sim, b: &Sim, i: usize, what: &str, with_status: bool) {
    let bits = |s: &Sim| {
        let mut v = Vec::new();
        s.state().drone(i).map(|x| v.push(x.to_bits()));
        s.metrics().drone(i).map(|x| v.push(x.to_bits()));
        if with_status {
            v.push(s.status_codes()[i]);
        }
        v
    };
    assert_eq!(bits(a), bits(b), "{what}: drone {i} differs: {:?} vs {:?}", a.state().drone(i), b.state().drone(i));
}

#[test]
fn lqr_absurd_gain_is_flagged_identically_and_isolated() {
    let Some(ctx) = super::context() else { return };
    let s = status_scenario();
    let (mut parts, clean) = lqr_parts(&s);
    parts.initial[OVERFLOWING_GAIN].omega = [0.0, 2.0, 0.0];
    let mut troubled = clean.clone();
    troubled[ABSURD_GAIN].k[1][9] = -1.0e30;
    troubled[OVERFLOWING_GAIN].k[2][10] = f32::MAX;

    let cpu = run_status(&parts, &troubled, BackendKind::Cpu, None);
    let gpu = run_status(&parts, &troubled, BackendKind::Gpu, Some(&ctx));
    for (i, what) in [(ABSURD_GAIN, "K[1][9] = -1e30"), (OVERFLOWING_GAIN, "K[2][10] = f32::MAX")] {
        let t = cpu.metrics().active_time[0][i];
        println!("LQR {what}: {:?} after {t} s on the CPU, {:?} on the GPU", cpu.status(i), gpu.status(i));
        assert_eq!(cpu.status(i), Status::Diverged, "CPU: drone {i} ({what})");
    }
    let flagged: Vec<usize> = (0..STATUS_DRONES).filter(|&i| cpu.status_codes()[i] != 0).collect();
    assert_eq!(flagged, vec![ABSURD_GAIN, OVERFLOWING_GAIN], "only the troublemakers may be flagged");
    assert!(cpu.metrics().active_time[0][ABSURD_GAIN] > 0.01, "the rate runaway should take some steps");

    // Identical statuses, stopped after the same number of steps, frozen at a finite state.
    assert_eq!(gpu.status_codes(), cpu.status_codes(), "statuses differ between backends");
    for i in [ABSURD_GAIN, OVERFLOWING_GAIN] {
        let (a, e) = (gpu.metrics().active_time[0][i], cpu.metrics().active_time[0][i]);
        assert_eq!(a.to_bits(), e.to_bits(), "drone {i} stopped after {a} s on the GPU, {e} s on the CPU");
        let mut finite = true;
        gpu.state().drone(i).map(|x| finite &= x.is_finite());
        assert!(finite, "drone {i} was not frozen at a finite state on the GPU: {:?}", gpu.state().drone(i));
    }
    // Diverged at its first step: frozen at the initial state, metrics untouched.
    let fresh = parts.clone().builder().lqr_gains(clean.clone()).build().expect("build");
    for sim in [&cpu, &gpu] {
        assert_drone_bits_equal(sim, &fresh, OVERFLOWING_GAIN, "frozen at the start", false);
        assert_eq!(sim.status(OVERFLOWING_GAIN), Status::Diverged);
    }

    // Everything agrees within the parity tolerances, troublemakers included.
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));

    // Neighbours: bit for bit what they are in a batch without the troublemakers, on
    // each backend.
    let cpu_clean = run_status(&parts, &clean, BackendKind::Cpu, None);
    let gpu_clean = run_status(&parts, &clean, BackendKind::Gpu, Some(&ctx));
    for i in (0..STATUS_DRONES).filter(|i| ![ABSURD_GAIN, OVERFLOWING_GAIN].contains(i)) {
        assert_drone_bits_equal(&cpu, &cpu_clean, i, "CPU neighbour", true);
        assert_drone_bits_equal(&gpu, &gpu_clean, i, "GPU neighbour", true);
    }
}
