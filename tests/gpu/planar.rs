//! The planar drone on the GPU backend: every scenario of the planar CPU tests flies the
//! same on both backends: hover and 1 m steps, a figure-8 with each feed-forward mode,
//! all three integrators, control decimation, per-drone parameters and gains, statuses,
//! direct thrust commands, a forced sub-batch split (bit-identical to the whole batch)
//! and device-only steps.
//!
//! Why the backends differ at all: as for the quadrotor (`gpu::parity`), the GPU compiler
//! may fuse `a * b + c` (the planar sine/cosine/atan2 polynomials are Horner chains of
//! them) and may round `sqrt` and division differently; the CPU never fuses. The closed
//! loop contracts these ulp-level differences. Measured on lavapipe (llvmpipe, LLVM 15):
//! hover and 1 m steps with per-drone parameters, gains and constant disturbances
//! (1 024 drones, 5 s, every integrator, decimation 1–3): positions ≤ 2.7e-6 m,
//! velocities ≤ 6.1e-6 m/s, θ ≤ 5e-6 rad, ω ≤ 6.2e-5 rad/s, thrusts and commands
//! ≤ 2.7e-7 N, position integrals ≤ 4.6e-6 m·s, effort ≤ 1.3e-6 N²·s (of ~0.2);
//! per-drone figure-8s split into sub-batches (2.4 s): positions ≤ 3e-7 m, ω ≤ 2.1e-5
//! rad/s; the shared figure-8 (11 s, every feed-forward mode), the direct thrust commands
//! and the status scenario came out bit-identical. The tolerances leave 30–50× for GPUs
//! with coarser `sqrt`/division (the trajectory scenarios get twice that), and stay far
//! below what a wrong formula gives (a sign error in the feed-forward or the drag moves a
//! drone by centimetres within a second; swapped rotors diverge).

use super::scenario::{compare, Tolerance};
use quadbatch::batch::{ControllerKind, FeedForward, PerDrone, RandomDisturbance, SimConfig, Status};
use quadbatch::gpu::{GpuContext, GpuOptions};
use quadbatch::planar::{
    PlanarDisturbance, PlanarGains, PlanarInitialState, PlanarParams, PlanarPreset, PlanarReference, PlanarSim,
    PlanarSimBuilder,
};
use quadbatch::rng::uniform_range;
use quadbatch::trajectory::Trajectory;
use quadbatch::{BackendKind, Integrator};
use std::sync::Arc;

// ---------------------------------------------------------------------------------------
// Tolerances.

/// Final positions (m).
pub const POSITION: Tolerance = Tolerance {
    name: "PLANAR_POSITION",
    abs: 1e-4,
    rel: 0.0,
    reason: "rounding (FMA in the Horner chains, sqrt/div) differences, contracted by the stable closed loop",
};
/// Final velocities (m/s).
pub const VELOCITY: Tolerance =
    Tolerance { name: "PLANAR_VELOCITY", abs: 2e-4, rel: 0.0, reason: "as PLANAR_POSITION; settles on both" };
/// Final attitude θ (rad).
pub const THETA: Tolerance = Tolerance {
    name: "PLANAR_THETA",
    abs: 2e-4,
    rel: 0.0,
    reason: "as PLANAR_POSITION; θ is the polynomial atan2/sin_cos's, fused differently",
};
/// Final rate ω (rad/s).
pub const OMEGA: Tolerance = Tolerance {
    name: "PLANAR_OMEGA",
    abs: 3e-3,
    rel: 0.0,
    reason: "ω responds to thrust differences through the high attitude gain kp_att / J",
};
/// Rotor thrusts and commands (N, ~0.15 for the planar Crazyflie).
pub const THRUST: Tolerance = Tolerance {
    name: "PLANAR_THRUST",
    abs: 1e-5,
    rel: 1e-4,
    reason: "the command is J·kp_att·e_θ/(2d): θ differences amplified by the attitude gain",
};
/// Gust force state (N, σ ~0.01): the same noise through the same linear recurrence
/// `a g + b ξ`; only a fused multiply-add may round it differently.
pub const GUST: Tolerance = Tolerance {
    name: "PLANAR_GUST",
    abs: 1e-9,
    rel: 1e-5,
    reason: "identical draws; the recurrence may be fused (an ulp per step, decaying)",
};
/// Position-error integral (m·s).
pub const POS_INT: Tolerance =
    Tolerance { name: "PLANAR_POS_INT", abs: 2e-4, rel: 0.0, reason: "integral of errors that agree to POSITION" };
/// Flown time (s): the same `+= dt` on both backends.
pub const ACTIVE_TIME: Tolerance =
    Tolerance { name: "PLANAR_ACTIVE_TIME", abs: 0.0, rel: 0.0, reason: "identical additions of dt" };
/// Integrated squared error (m²·s).
pub const ERR_SQ_INT: Tolerance = Tolerance {
    name: "PLANAR_ERR_SQ_INT",
    abs: 1e-7,
    rel: 1e-3,
    reason: "sum over the run of squared errors that differ by rounding",
};
/// Largest error (m): reached in the first transient, where the copies are closest.
pub const ERR_MAX: Tolerance =
    Tolerance { name: "PLANAR_ERR_MAX", abs: 1e-5, rel: 1e-5, reason: "reached early, before the copies separate" };
/// Control effort (N²·s).
pub const EFFORT: Tolerance =
    Tolerance { name: "PLANAR_EFFORT", abs: 1e-7, rel: 2e-4, reason: "sum of squared thrusts that differ by rounding" };
/// Saturation time (s): a control period whose command sits on a limit may flip.
pub const SAT_TIME: Tolerance =
    Tolerance { name: "PLANAR_SAT_TIME", abs: 0.01, rel: 0.0, reason: "a few borderline control periods may flip" };
/// Settle time (s): the last band crossing may move by a few steps.
pub const SETTLE_TIME: Tolerance =
    Tolerance { name: "PLANAR_SETTLE_TIME", abs: 0.02, rel: 0.0, reason: "the last band crossing may move" };

/// The tolerance of a state component, by its name in `PlanarState::components`.
fn state_tolerance(name: &str) -> Tolerance {
    match name.split('[').next().unwrap_or(name) {
        "pos" => POSITION,
        "vel" => VELOCITY,
        "theta" => THETA,
        "omega" => OMEGA,
        "thrust" | "thrust_cmd" => THRUST,
        "pos_int" => POS_INT,
        "gust" => GUST,
        other => panic!("no tolerance for state component `{other}`"),
    }
}

/// The tolerance of a metric, by its name in `Metrics::components`.
fn metric_tolerance(name: &str) -> Tolerance {
    match name.split('[').next().unwrap_or(name) {
        "active_time" => ACTIVE_TIME,
        "err_sq_int" => ERR_SQ_INT,
        "err_max" => ERR_MAX,
        "effort" => EFFORT,
        "sat_time" => SAT_TIME,
        "settle_time" => SETTLE_TIME,
        other => panic!("no tolerance for metric `{other}`"),
    }
}

// ---------------------------------------------------------------------------------------
// Helpers.

/// Failures and the worst differences of one comparison.
struct Report {
    failures: Vec<String>,
    worst: Vec<String>,
}

/// Compares every state component, metric and status of `gpu` with `cpu`; `scale`
/// multiplies every tolerance (1 for setpoints).
fn compare_planar(gpu: &PlanarSim, cpu: &PlanarSim, scale: f32) -> Report {
    let mut failures = Vec::new();
    let mut worst = Vec::new();
    let scaled = |t: Tolerance| Tolerance { abs: t.abs * scale, rel: t.rel * scale, ..t };
    for ((name, a), (_, e)) in gpu.state().components().into_iter().zip(cpu.state().components()) {
        let mut w = 0.0f32;
        compare(&name, a, e, &scaled(state_tolerance(&name)), &mut failures, &mut w);
        worst.push(format!("{name} {w:.1e}"));
    }
    for ((name, a), (_, e)) in gpu.metrics().components().into_iter().zip(cpu.metrics().components()) {
        let mut w = 0.0f32;
        compare(&name, a, e, &scaled(metric_tolerance(&name)), &mut failures, &mut w);
        worst.push(format!("{name} {w:.1e}"));
    }
    for (i, (x, y)) in gpu.status_codes().iter().zip(cpu.status_codes()).enumerate() {
        if x != y && failures.len() < 40 {
            failures.push(format!("status drone {i}: gpu {x}, cpu {y}"));
        }
    }
    Report { failures, worst }
}

/// Builds `builder` on `backend` and runs `steps` steps in two uneven calls (so that a
/// call ends between control steps when the decimation is above 1).
fn run(builder: PlanarSimBuilder, backend: BackendKind, ctx: Option<&Arc<GpuContext>>, steps: u32) -> PlanarSim {
    let mut b = builder.backend(backend);
    if let Some(c) = ctx {
        b = b.gpu_context(c.clone());
    }
    let mut sim = b.build().unwrap_or_else(|e| panic!("building {backend:?}: {e}"));
    assert_eq!(sim.backend(), backend, "{}", sim.backend_note());
    let first = steps / 3 + 1;
    sim.step(first).expect("step");
    sim.step(steps - first).expect("step");
    sim
}

/// Runs `builder` on both backends and asserts parity within the tolerances × `scale`.
fn check_parity(what: &str, builder: PlanarSimBuilder, steps: u32, scale: f32) -> Option<(PlanarSim, PlanarSim)> {
    let ctx = super::context()?;
    let cpu = run(builder.clone(), BackendKind::Cpu, None, steps);
    let gpu = run(builder, BackendKind::Gpu, Some(&ctx), steps);
    assert_eq!(cpu.steps_taken(), gpu.steps_taken());
    let report = compare_planar(&gpu, &cpu, scale);
    println!("planar {what} on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "planar {what}: GPU differs from CPU:\n{}", report.failures.join("\n"));
    Some((cpu, gpu))
}

/// `n` drones with per-drone parameters (mass, inertia, arm, lag, drag ±15–20 %), gains
/// (±20 %, an integral term on half of them) and constant disturbances; the first
/// `presets` drones get the preset's parameters and gains and no disturbance.
fn mixed(n: usize, seed: u64, presets: usize) -> PlanarSimBuilder {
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
            drag: base.drag.map(|d| d * u(i, 8, 0.8, 1.2)),
            ..base
        })
        .enumerate()
        .map(|(i, p)| if i < presets { base } else { p })
        .collect();
    let gains: Vec<PlanarGains> = (0..n)
        .map(|i| PlanarGains {
            kp_pos: g0.kp_pos.map(|g| g * u(i, 5, 0.8, 1.2)),
            kd_pos: g0.kd_pos.map(|g| g * u(i, 6, 0.8, 1.2)),
            ki_pos: if i % 2 == 0 { [1.0, 1.5] } else { [0.0; 2] },
            i_limit: [0.2; 2],
            kp_att: g0.kp_att * u(i, 7, 0.8, 1.2),
            kd_att: g0.kd_att * u(i, 9, 0.8, 1.2),
        })
        .enumerate()
        .map(|(i, g)| if i < presets { g0 } else { g })
        .collect();
    let dist: Vec<PlanarDisturbance> = (0..n)
        .map(|i| PlanarDisturbance {
            force: [u(i, 10, -0.02, 0.02) * base.mass * 9.81, u(i, 11, -0.02, 0.02) * base.mass * 9.81],
            torque: u(i, 12, -1e-6, 1e-6),
        })
        .enumerate()
        .map(|(i, d)| if i < presets { PlanarDisturbance::default() } else { d })
        .collect();
    PlanarSim::builder(n).params(params).gains(gains).disturbances(dist)
}

/// Hover and 1 m steps: drone `i` hovers at its setpoint (`i % 4` = 0, 2), starts 1 m to
/// the side (1) or 0.6 m below (3), some tilted and turning.
fn hover_and_steps(builder: PlanarSimBuilder, n: usize) -> PlanarSimBuilder {
    let sp: Vec<PlanarReference> = (0..n).map(|i| PlanarReference::at([0.1 * (i % 7) as f32, 1.0])).collect();
    let init: Vec<PlanarInitialState> = (0..n)
        .map(|i| {
            let p = sp[i].pos;
            let (d, theta, omega) = match i % 4 {
                1 => ([1.0, 0.0], 0.0, 0.0),
                3 => ([0.0, -0.6], 0.3, -2.0),
                _ => ([0.0, 0.0], 0.0, 0.0),
            };
            PlanarInitialState { position: [p[0] + d[0], p[1] + d[1]], velocity: [0.0; 2], theta, omega }
        })
        .collect();
    builder.setpoints(PerDrone::each(sp)).initial(PerDrone::each(init))
}

fn figure8() -> Trajectory {
    Trajectory::figure8([0.0, 1.0, 0.0], 1.0, 0.5, 5.0, 1).expect("figure-8")
}

/// Bits of the whole state, metrics and status.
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

fn assert_bits_equal(a: &PlanarSim, b: &PlanarSim, what: &str) {
    let (fa, fb) = (all_bits(a), all_bits(b));
    if let Some(k) = fa.iter().zip(&fb).position(|(x, y)| x != y) {
        let n = a.drones();
        panic!("{what}: differs at word {k} (component {}, drone {}): {:#x} vs {:#x}", k / n, k % n, fa[k], fb[k]);
    }
}

// ---------------------------------------------------------------------------------------
// Parity.

const DRONES: usize = 1024;
/// 5 s at the default 2 ms step.
const STEPS: u32 = 2500;

/// Hover and 1 m steps with mixed per-drone parameters, gains and disturbances, for every
/// integrator; decimation 1, 2 and 3 (a call ends between control steps).
#[test]
fn hover_and_steps_agree_for_every_integrator_and_decimation() {
    for (integrator, decimation) in
        [(Integrator::Euler, 1), (Integrator::SemiImplicitEuler, 2), (Integrator::Rk4, 1), (Integrator::Rk4, 3)]
    {
        let config = SimConfig { integrator, ctrl_decimation: decimation, ..SimConfig::default() };
        let builder = hover_and_steps(mixed(DRONES, 0x91a7, 0), DRONES).config(config);
        let what = format!("hover and steps, {integrator:?}, decimation {decimation}");
        let Some((cpu, gpu)) = check_parity(&what, builder, STEPS, 1.0) else { return };
        // The scenario is a real one: every drone ends near its setpoint on both.
        for i in 0..DRONES {
            assert_eq!(cpu.status(i), Status::Running, "{what}: drone {i}");
            let (p, sp) = (gpu.state().drone(i).pos, cpu.target_position(i));
            let d = ((p[0] - sp[0]).powi(2) + (p[1] - sp[1]).powi(2)).sqrt();
            // A 2 % weight disturbance against kp_pos ≈ 6/s² leaves up to ~4 cm without
            // the integral term.
            assert!(d < 0.1, "{what}: drone {i} ends {d} m from its setpoint");
        }
        if decimation > 1 {
            assert!(cpu.metrics().sat_time[0].iter().all(|&t| t >= 0.0));
        }
    }
}

/// The figure-8 with each feed-forward mode: the states agree, and the GPU's mean RMS
/// tracking error over the first 128 drones (the preset, flown exactly as the CPU test
/// `tests/planar/batch.rs` flies it) is within that test's bounds (full and
/// acceleration-only below 2 cm, off more than 5× full) and within 1 % of the CPU's. The
/// other 128 drones have per-drone parameters and gains.
#[test]
fn figure8_agrees_and_tracks_within_the_cpu_bounds_for_every_feedforward() {
    let t = figure8();
    let p = t.sample(0.0).pos;
    let n = 256;
    let mut rms = Vec::new();
    for feedforward in [FeedForward::Full, FeedForward::Acceleration, FeedForward::Off] {
        let config = SimConfig { feedforward, ..SimConfig::default() };
        let steps = ((t.duration() + 1.0) / config.dt as f64).round() as u32;
        let builder = mixed(n, 0xf18, n / 2)
            .disturbances(PlanarDisturbance::default())
            .trajectories(t.clone())
            .initial(PlanarInitialState::at([p[0], p[1]]))
            .config(config);
        // The trajectory's transients leave the copies a little further apart than a
        // setpoint's: twice the setpoint tolerances.
        let what = format!("figure-8, feed-forward {feedforward:?}");
        let Some((cpu, gpu)) = check_parity(&what, builder, steps, 2.0) else { return };
        let presets = n / 2;
        let mean = |s: &PlanarSim| (0..presets).map(|i| s.metrics().rms_error(i) as f64).sum::<f64>() / presets as f64;
        let (g, c) = (mean(&gpu), mean(&cpu));
        println!("planar figure-8 RMS, {feedforward:?}: gpu {g:.4e} m, cpu {c:.4e} m");
        assert!((g - c).abs() <= 0.01 * c, "{feedforward:?}: GPU RMS {g} vs CPU {c}");
        assert!((0..n).all(|i| gpu.status(i) == Status::Running));
        rms.push(g);
    }
    let (full, acc, off) = (rms[0], rms[1], rms[2]);
    assert!(full < 0.02 && acc < 0.02, "GPU figure-8: full {full}, acceleration {acc}");
    assert!(off > 5.0 * full, "GPU figure-8: off {off} vs full {full}");
}

const ABSURD_RATE_GAIN: usize = 100;
const HUGE_FORCE: usize = 200;
const HUGE_TORQUE: usize = 300;
const UNDERGROUND: usize = 400;

/// Drones driven to divergence (an infinite command, a huge force or torque) or into the
/// ground get the same status on both backends, are frozen at their
/// last good state, and leave every other drone as it would have been.
#[test]
fn statuses_agree_and_failures_do_not_spread() {
    let Some(ctx) = super::context() else { return };
    let n = DRONES;
    let p = PlanarPreset::Crazyflie.params();
    let mut gains = vec![PlanarPreset::Crazyflie.gains(); n];
    let mut dist = vec![PlanarDisturbance::default(); n];
    let mut sp = vec![PlanarReference::at([0.0, 1.0]); n];
    let mut init = vec![PlanarInitialState::at([0.0, 1.0]); n];
    for i in 0..n {
        init[i].position = [0.3 * ((i % 5) as f32 - 2.0), 1.0 + 0.1 * (i % 3) as f32];
    }
    gains[ABSURD_RATE_GAIN].kd_att = f32::MAX;
    init[ABSURD_RATE_GAIN].omega = 2.0;
    dist[HUGE_FORCE].force = [0.0, 1e6];
    dist[HUGE_TORQUE].torque = 1.0;
    sp[UNDERGROUND] = PlanarReference::at([0.0, -5.0]);
    let config = SimConfig { ground_z: Some(0.0), ..SimConfig::default() };
    let builder = PlanarSim::builder(n)
        .params(p)
        .gains(PerDrone::each(gains))
        .disturbances(PerDrone::each(dist))
        .setpoints(PerDrone::each(sp))
        .initial(PerDrone::each(init))
        .config(config);
    let cpu = run(builder.clone(), BackendKind::Cpu, None, 1500);
    let gpu = run(builder.clone(), BackendKind::Gpu, Some(&ctx), 1500);
    for (i, want) in [
        (ABSURD_RATE_GAIN, Status::Diverged),
        (HUGE_FORCE, Status::Diverged),
        (HUGE_TORQUE, Status::Diverged),
        (UNDERGROUND, Status::Crashed),
    ] {
        assert_eq!(cpu.status(i), want, "cpu drone {i}");
    }
    let report = compare_planar(&gpu, &cpu, 1.0);
    println!("planar statuses on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "planar statuses: GPU differs from CPU:\n{}", report.failures.join("\n"));
    let failed = (0..n).filter(|&i| cpu.status(i) != Status::Running).count();
    assert_eq!(failed, 4, "only the troublemakers fail");
    // A frozen drone stays frozen: 10 more steps change none of its bits.
    let mut more = gpu;
    let before = more.state().drone(HUGE_FORCE);
    more.step(10).expect("step");
    assert_eq!(more.state().drone(HUGE_FORCE), before);
    // The healthy drones fly exactly as in a batch without the troublemakers.
    let clean_cpu = run(
        PlanarSim::builder(n)
            .params(p)
            .initial(PerDrone::each(
                (0..n)
                    .map(|i| PlanarInitialState::at([0.3 * ((i % 5) as f32 - 2.0), 1.0 + 0.1 * (i % 3) as f32]))
                    .collect(),
            ))
            .config(config),
        BackendKind::Cpu,
        None,
        1500,
    );
    for i in [0, 1, 99, 101, 999] {
        assert_eq!(cpu.state().drone(i), clean_cpu.state().drone(i), "drone {i} was disturbed by its neighbours");
    }
}

/// No controller: rotor thrusts set by the host (a policy's actions) are uploaded, held
/// and clamped the same way; the open-loop flight agrees on both backends.
#[test]
fn direct_thrust_commands_agree() {
    let Some(ctx) = super::context() else { return };
    let n = 256;
    let hover = PlanarPreset::Crazyflie.params().hover_thrust_per_rotor();
    let actions = |round: u32| -> Vec<f32> {
        (0..2 * n).map(|k| hover * uniform_range(17, (k / 2) as u32, round, (k % 2) as u32, 0.98, 1.02)).collect()
    };
    let config = SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() };
    let fly = |backend: BackendKind| {
        let mut b = PlanarSim::builder(n).config(config).backend(backend);
        if backend == BackendKind::Gpu {
            b = b.gpu_context(ctx.clone());
        }
        let mut sim = b.build().expect("build");
        for round in 0..3 {
            sim.set_rotor_thrusts(&actions(round)).expect("actions");
            sim.step(150).expect("step");
        }
        sim
    };
    let (cpu, gpu) = (fly(BackendKind::Cpu), fly(BackendKind::Gpu));
    assert_eq!(gpu.state().thrust_cmd, cpu.state().thrust_cmd, "the host's commands, bit for bit");
    let report = compare_planar(&gpu, &cpu, 1.0);
    println!("planar direct on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "planar direct: GPU differs from CPU:\n{}", report.failures.join("\n"));
    assert!((0..n).all(|i| cpu.state().omega[0][i].abs() > 1e-3), "the actions did nothing");
}

/// A storage-binding limit that fits 43 drones' per-drone trajectories splits the batch
/// into sub-batches: bit-identical to the whole batch (each sub-batch gets its own
/// drones' constants and trajectory segments), and within the tolerances of the CPU.
/// Device-only steps with one sync at the end change nothing either.
#[test]
fn forced_split_and_device_only_steps_change_no_bit() {
    let Some(ctx) = super::context() else { return };
    let n = 1000;
    let t = figure8();
    let trajectories: Vec<Trajectory> = (0..n)
        .map(|i| Trajectory::figure8([0.1 * (i % 3) as f64, 1.0, 0.0], 0.8 + 0.05 * (i % 5) as f64, 0.5, 5.0, 1))
        .collect::<Result<_, _>>()
        .expect("figure-8");
    let segments = trajectories.iter().map(|t| t.segments().len()).max().unwrap_or(0);
    let p = t.sample(0.0).pos;
    // With gusts and impulses: each sub-batch draws as drones `id_offset + slab start + i`.
    let config = SimConfig { ctrl_decimation: 2, disturbance: gusts_and_impulses(), ..SimConfig::default() };
    let builder = mixed(n, 0x5b17, 0)
        .trajectories(PerDrone::each(trajectories))
        .initial(PlanarInitialState::at([p[0], p[1]]))
        .config(config);
    let per_drone_bytes = 4 * (4 + 40 * segments);
    let options = GpuOptions { max_binding_bytes: Some((43 * per_drone_bytes + 100) as u64), ..GpuOptions::default() };
    let small = Arc::new(ctx.with_options(options));
    let steps = 1201; // 2.4 s: through segment changes; odd, so calls end between control steps
    let split = run(builder.clone(), BackendKind::Gpu, Some(&small), steps);
    assert_eq!(split.gpu_slab_count(), Some(n.div_ceil(43)), "sub-batches");
    let whole = run(builder.clone(), BackendKind::Gpu, Some(&ctx), steps);
    assert_eq!(whole.gpu_slab_count(), Some(1));
    assert_bits_equal(&split, &whole, "split vs whole planar batch");
    let cpu = run(builder.clone(), BackendKind::Cpu, None, steps);
    let report = compare_planar(&split, &cpu, 2.0);
    println!("planar split: worst differences {}", report.worst.join(", "));
    assert!(report.failures.is_empty(), "split planar batch differs from CPU:\n{}", report.failures.join("\n"));

    // The same steps without readback in between (one sync at the end).
    let mut sim = builder.backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("build");
    for chunk in [401, 7, steps - 408] {
        sim.step_on_device(chunk).expect("step");
    }
    assert_eq!(sim.steps_taken(), steps as u64);
    sim.sync().expect("sync");
    assert_bits_equal(&sim, &whole, "device-only steps vs steps with readback");
}

/// Gusts (σ 0.01 / 0.006 N, τ 0.3 s) and impulses (5 /s, force and torque).
fn gusts_and_impulses() -> RandomDisturbance {
    RandomDisturbance {
        seed: 0x9a57,
        gust_std: [0.01, 0.006, 0.0],
        gust_tau: 0.3,
        impulse_rate: 5.0,
        impulse_force_std: 2e-4,
        impulse_torque_std: 2e-7,
    }
}

/// Hover and 1 m steps with mixed per-drone parameters under gusts and impulses, with a
/// drone-id offset: the GPU draws the same noise (the gust state agrees to `GUST`, which
/// other draws would miss by ~σ) and the drones fly within the calm scenario's
/// tolerances; with direct control (no closed loop to contract differences) the gust
/// state still agrees, and the batch without the offset draws other gusts.
#[test]
fn gusts_and_impulses_agree_with_the_same_noise() {
    let config = SimConfig { disturbance: gusts_and_impulses(), ..SimConfig::default() };
    let builder = hover_and_steps(mixed(DRONES, 0x6a57, 0), DRONES).config(config).drone_id_offset(1_000_003);
    let Some((cpu, _)) = check_parity("gusts and impulses", builder, STEPS, 1.0) else { return };
    assert!((0..DRONES).all(|i| cpu.status(i) == Status::Running));
    let gusty = (0..DRONES).filter(|&i| cpu.state().gust[0][i].abs() > 1e-3).count();
    assert!(gusty > DRONES / 2, "gusts are on: {gusty}");

    let direct = SimConfig { controller: ControllerKind::Direct, max_position: 1e4, ..config };
    let builder = PlanarSim::builder(256).config(direct).drone_id_offset(77);
    let Some((_, gpu)) = check_parity("gusts and impulses, direct control", builder.clone(), 500, 1.0) else { return };
    let cpu0 = run(builder.drone_id_offset(0), BackendKind::Cpu, None, 500);
    assert_ne!(cpu0.state().gust[0], gpu.state().gust[0], "the offset changes the noise");
}

/// `auto` picks the GPU when one exists and says so; the note names the planar drone.
#[test]
fn auto_backend_runs_the_planar_drone_on_the_gpu() {
    let Some(_ctx) = super::context() else { return };
    let sim = PlanarSim::builder(4).backend(BackendKind::Auto).build().expect("build");
    assert_eq!(sim.backend(), BackendKind::Gpu, "{}", sim.backend_note());
    assert!(sim.backend_note().contains("gpu backend") && sim.backend_note().contains("planar"));
}

/// A planar scenario file with `backend = "gpu"` runs on the GPU backend (it used to be
/// refused) and converges as on the CPU.
#[test]
fn planar_scenario_honours_its_backend() {
    let Some(_ctx) = super::context() else { return };
    let text = "backend = \"gpu\"\ndrones = 32\n[vehicle]\nkind = \"planar\"\n[sim]\nduration = 3.0\n\
                [setpoint]\nposition = [0.5, 1.5, 0.0]\n[initial]\nposition = [0.0, 1.0, 0.0]\n";
    let path = std::path::Path::new("planar-gpu.toml");
    let scenario = quadbatch::scenario::Scenario::from_toml(text, path).expect("scenario");
    let summary = quadbatch::scenario::run_scenario(&scenario, path.into(), 500, |_, _| {}).expect("run");
    assert!(summary.backend.contains("gpu backend") && summary.backend.contains("planar"), "{}", summary.backend);
    assert_eq!(summary.converged, 32, "{}", summary.backend);
}
