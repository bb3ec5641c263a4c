//! CPU ↔ GPU parity: the same scenario, written once, run on both backends; final states,
//! metrics and statuses agree within named tolerances.
//!
//! Why they differ at all: the GPU compiler may fuse `a * b + c` into one FMA and may
//! round `sqrt` and division differently from the CPU's IEEE operations (the CPU backend
//! never fuses), so the two trajectories separate by a few ulps per step. In a stable
//! closed loop these differences are contracted, not amplified: the controller pulls both
//! copies toward the same setpoint, so final positions agree far better than the
//! transient's size. Measured on lavapipe over 3 000 steps × 4 096 drones: positions
//! ≤ 2e-6 m, velocities ≤ 5e-6 m/s, quaternions ≤ 2e-6, rates ≤ 5e-5 rad/s, rotor speeds
//! ≤ 3e-3 rad/s. The tolerances leave 50–100× for GPUs with coarser `sqrt`/division
//! (Vulkan allows a few ulps), and stay far below what a wrong formula produces (a sign
//! error in one term moves drones by centimetres to metres).

use super::scenario::{compare, Scenario, Tolerance};
use quadbatch::batch::Column;
use quadbatch::{BackendKind, Integrator, Preset, Sim};

/// Final positions (m): the closed loop contracts rounding differences.
pub const POSITION: Tolerance = Tolerance {
    name: "POSITION",
    abs: 1e-4,
    rel: 0.0,
    reason: "rounding (FMA, sqrt/div) differences, contracted by the stable closed loop",
};
/// Final velocities (m/s).
pub const VELOCITY: Tolerance =
    Tolerance { name: "VELOCITY", abs: 2e-4, rel: 0.0, reason: "as POSITION; velocity settles to zero on both" };
/// Final attitude quaternion components.
pub const QUATERNION: Tolerance = Tolerance {
    name: "QUATERNION",
    abs: 1e-4,
    rel: 0.0,
    reason: "as POSITION; the attitude loop is the fastest, best-damped loop",
};
/// Final body rates (rad/s).
pub const OMEGA: Tolerance = Tolerance {
    name: "OMEGA",
    abs: 2e-3,
    rel: 0.0,
    reason: "rates respond to the rotor thrust differences (high gain kp_att / J)",
};
/// Rotor speeds and commands (rad/s, ~1e3 for a Crazyflie).
pub const ROTOR: Tolerance = Tolerance {
    name: "ROTOR",
    abs: 0.1,
    rel: 1e-4,
    reason: "speed = sqrt(thrust / k_f) magnifies thrust differences near hover by the high attitude gains",
};
/// Position-error integral (m·s).
pub const POS_INT: Tolerance =
    Tolerance { name: "POS_INT", abs: 1e-4, rel: 0.0, reason: "integral of a position error that agrees to POSITION" };
/// Flown time (s): the same `+= dt` on both backends, no rounding freedom.
pub const ACTIVE_TIME: Tolerance =
    Tolerance { name: "ACTIVE_TIME", abs: 0.0, rel: 0.0, reason: "identical additions of dt" };
/// Integrated squared error (m²·s).
pub const ERR_SQ_INT: Tolerance = Tolerance {
    name: "ERR_SQ_INT",
    abs: 1e-6,
    rel: 1e-4,
    reason: "sum over the run of squared errors that differ by rounding",
};
/// Largest error (m): reached early (at the start or the setpoint step), before the
/// trajectories have separated.
pub const ERR_MAX: Tolerance = Tolerance {
    name: "ERR_MAX",
    abs: 1e-5,
    rel: 1e-5,
    reason: "reached in the first transient, where the copies are closest",
};
/// Control effort (N²·s).
pub const EFFORT: Tolerance =
    Tolerance { name: "EFFORT", abs: 1e-6, rel: 1e-4, reason: "sum of squared thrusts that differ by rounding" };
/// Saturation time (s): a control period whose command sits on a limit may saturate on
/// one backend and not on the other.
pub const SAT_TIME: Tolerance =
    Tolerance { name: "SAT_TIME", abs: 0.01, rel: 0.0, reason: "a few borderline control periods may flip" };
/// Settle time (s): the step at which the error last crosses the band may move.
pub const SETTLE_TIME: Tolerance =
    Tolerance { name: "SETTLE_TIME", abs: 0.02, rel: 0.0, reason: "the last band crossing may move by a few steps" };

/// The gust force (N, ~1e-2 where gusts are on, else exactly 0): `a g + b n` with the
/// same noise `n` on both backends, so only the multiply-add's rounding (an FMA on the
/// GPU) differs; the decay `a < 1` keeps the difference at a few ulps.
pub const GUST: Tolerance = Tolerance {
    name: "GUST",
    abs: 1e-8,
    rel: 1e-5,
    reason: "integer-identical noise; only the rounding of `a g + b n` differs",
};

/// One tolerance per compared quantity.
#[derive(Clone, Copy, Debug)]
pub struct Tolerances {
    pub position: Tolerance,
    pub velocity: Tolerance,
    pub quaternion: Tolerance,
    pub omega: Tolerance,
    pub rotor: Tolerance,
    pub pos_int: Tolerance,
    pub gust: Tolerance,
    pub active_time: Tolerance,
    pub err_sq_int: Tolerance,
    pub err_max: Tolerance,
    pub effort: Tolerance,
    pub sat_time: Tolerance,
    pub settle_time: Tolerance,
}

/// The tolerances of the setpoint scenarios above.
pub const PARITY: Tolerances = Tolerances {
    position: POSITION,
    velocity: VELOCITY,
    quaternion: QUATERNION,
    omega: OMEGA,
    rotor: ROTOR,
    pos_int: POS_INT,
    gust: GUST,
    active_time: ACTIVE_TIME,
    err_sq_int: ERR_SQ_INT,
    err_max: ERR_MAX,
    effort: EFFORT,
    sat_time: SAT_TIME,
    settle_time: SETTLE_TIME,
};

/// Runs `scenario` on the CPU and the GPU and checks every final quantity.
pub fn check_parity(scenario: &Scenario) {
    let Some(ctx) = super::context() else { return };
    let builder = scenario.builder();
    let cpu = scenario.run(builder.clone(), BackendKind::Cpu, None);
    let gpu = scenario.run(builder, BackendKind::Gpu, Some(&ctx));
    assert_eq!(cpu.steps_taken(), gpu.steps_taken());
    assert_sane(&cpu, scenario);
    let report = compare_sims(&gpu, &cpu);
    println!("{scenario:?} on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "{scenario:?}: GPU differs from CPU:\n{}", report.failures.join("\n"));
}

/// The scenario is a meaningful test: the reference flies, tracks and does not diverge
/// (so the contraction argument behind the tolerances holds).
fn assert_sane(cpu: &Sim, scenario: &Scenario) {
    let running = cpu.status_codes().iter().filter(|&&s| s == 0).count();
    assert_eq!(running, scenario.drones, "{scenario:?}: every drone should still be running on the CPU");
    let sp = scenario.setpoints(1);
    let mut dist: Vec<f32> = (0..scenario.drones)
        .map(|i| {
            let p = cpu.state().drone(i).pos;
            (0..3).map(|k| (p[k] - sp[i].position[k]).powi(2)).sum::<f32>().sqrt()
        })
        .collect();
    dist.sort_by(f32::total_cmp);
    let (median, last) = (dist[dist.len() / 2], dist[dist.len() - 1]);
    // The 2 % disturbance leaves an offset that the slow integral term is still removing.
    assert!(
        median < 0.1 && last < 0.3,
        "{scenario:?}: drones should end near their setpoint; median {median} m, worst {last} m"
    );
}

/// `gpu` agrees with `cpu` within the [`PARITY`] tolerances (`what` names the case).
fn assert_agrees(gpu: &Sim, cpu: &Sim, what: &str) {
    let report = compare_sims(gpu, cpu);
    println!("{what} on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "{what}: GPU differs from CPU:\n{}", report.failures.join("\n"));
}

/// Failures and the worst differences of one comparison.
pub struct Report {
    pub failures: Vec<String>,
    pub worst: Vec<String>,
}

/// A named group of component arrays of both sims and its tolerance.
type Group<'a> = (&'static str, &'a [Column], &'a [Column], Tolerance);

/// Compares every state component, metric and status of `actual` with `expected`
/// within the [`PARITY`] tolerances.
pub fn compare_sims(actual: &Sim, expected: &Sim) -> Report {
    compare_sims_with(actual, expected, &PARITY)
}

/// Compares every state component, metric and status of `actual` with `expected`.
pub fn compare_sims_with(actual: &Sim, expected: &Sim, t: &Tolerances) -> Report {
    let mut failures = Vec::new();
    let mut worst = Vec::new();
    let (a, e) = (actual.state(), expected.state());
    let groups: [Group<'_>; 8] = [
        ("pos", &a.pos, &e.pos, t.position),
        ("vel", &a.vel, &e.vel, t.velocity),
        ("quat", &a.quat, &e.quat, t.quaternion),
        ("omega", &a.omega, &e.omega, t.omega),
        ("rotor_speed", &a.rotor_speed, &e.rotor_speed, t.rotor),
        ("rotor_cmd", &a.rotor_cmd, &e.rotor_cmd, t.rotor),
        ("pos_int", &a.pos_int, &e.pos_int, t.pos_int),
        ("gust", &a.gust, &e.gust, t.gust),
    ];
    for (name, av, ev, tol) in groups {
        let mut w = 0.0f32;
        for k in 0..av.len() {
            compare(&format!("{name}[{k}]"), &av[k], &ev[k], &tol, &mut failures, &mut w);
        }
        worst.push(format!("{name} {w:.2e}"));
    }
    let (am, em) = (actual.metrics(), expected.metrics());
    let metrics: [(&str, &[f32], &[f32], Tolerance); 6] = [
        ("active_time", &am.active_time[0], &em.active_time[0], t.active_time),
        ("err_sq_int", &am.err_sq_int[0], &em.err_sq_int[0], t.err_sq_int),
        ("err_max", &am.err_max[0], &em.err_max[0], t.err_max),
        ("effort", &am.effort[0], &em.effort[0], t.effort),
        ("sat_time", &am.sat_time[0], &em.sat_time[0], t.sat_time),
        ("settle_time", &am.settle_time[0], &em.settle_time[0], t.settle_time),
    ];
    for (name, av, ev, tol) in metrics {
        let mut w = 0.0f32;
        compare(name, av, ev, &tol, &mut failures, &mut w);
        worst.push(format!("{name} {w:.2e}"));
    }
    for (i, (x, y)) in actual.status_codes().iter().zip(expected.status_codes()).enumerate() {
        if x != y && failures.len() < 40 {
            failures.push(format!("status drone {i}: actual {x}, expected {y}"));
        }
    }
    Report { failures, worst }
}

macro_rules! parity_tests {
    ($($name:ident: $preset:expr, $integrator:expr, $decimation:expr;)*) => {$(
        #[test]
        fn $name() {
            check_parity(&Scenario { preset: $preset, integrator: $integrator, drones: 4096, steps: 3000, ctrl_decimation: $decimation, seed: 0x9a11 });
        }
    )*};
}

parity_tests! {
    crazyflie_euler: Preset::Crazyflie, Integrator::Euler, 1;
    crazyflie_semi_implicit_euler: Preset::Crazyflie, Integrator::SemiImplicitEuler, 1;
    crazyflie_rk4: Preset::Crazyflie, Integrator::Rk4, 1;
    hummingbird_euler: Preset::Hummingbird, Integrator::Euler, 2;
    hummingbird_semi_implicit_euler: Preset::Hummingbird, Integrator::SemiImplicitEuler, 2;
    hummingbird_rk4: Preset::Hummingbird, Integrator::Rk4, 2;
}

/// One drone (a single workgroup, 63 idle invocations), 3 000 steps.
#[test]
fn single_drone() {
    check_parity(&Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: 1,
        steps: 3000,
        ctrl_decimation: 1,
        seed: 7,
    });
}

/// No controller: rotor commands set by the host (a policy's actions) are uploaded and
/// held; the open-loop flight agrees on both backends.
#[test]
fn direct_rotor_commands() {
    let Some(ctx) = super::context() else { return };
    let n = 512;
    let hover = Preset::Crazyflie.params().hover_thrust_per_rotor();
    let actions = |round: u32| -> Vec<f32> {
        (0..4 * n)
            .map(|k| hover * quadbatch::rng::uniform_range(11, (k / 4) as u32, round, (k % 4) as u32, 0.99, 1.01))
            .collect()
    };
    let config =
        quadbatch::SimConfig { controller: quadbatch::ControllerKind::Direct, ..quadbatch::SimConfig::default() };
    let run = |backend: BackendKind| {
        let mut b = Sim::builder(n).config(config).backend(backend);
        if backend == BackendKind::Gpu {
            b = b.gpu_context(ctx.clone());
        }
        let mut sim = b.build().expect("build");
        for round in 0..3 {
            sim.set_rotor_thrusts(&actions(round)).expect("actions");
            sim.step(200).expect("step");
        }
        sim
    };
    let (cpu, gpu) = (run(BackendKind::Cpu), run(BackendKind::Gpu));
    // The commands are the host's, bit for bit, on both.
    assert_eq!(gpu.state().rotor_cmd, cpu.state().rotor_cmd);
    let report = compare_sims(&gpu, &cpu);
    println!("direct on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));
    // Open loop, the uneven thrusts move every drone away from where it started.
    assert!((0..n).all(|i| cpu.state().omega.iter().any(|w| w[i].abs() > 1e-3)), "the actions did nothing");
}

/// The GPU's derivative has its drag term along body y only in pipelines built for a
/// batch where some drone has `c_x ≠ c_y` (the `ANISOTROPIC_DRAG` pipeline constant, from
/// a scan of the models whenever they change). A symmetric batch, then one drone given a
/// strongly asymmetric drag mid-flight, then the symmetric drag back: the GPU agrees with
/// the CPU after each phase, and in the asymmetric phase that drone flies measurably
/// differently from its symmetric twin (so the term ran).
#[test]
fn drag_asymmetry_set_and_cleared_mid_flight() {
    let Some(ctx) = super::context() else { return };
    let scenario = Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: 64,
        steps: 0,
        ctrl_decimation: 1,
        seed: 5,
    };
    let mut parts = scenario.parts();
    for p in &mut parts.params {
        p.drag[1] = p.drag[0];
    }
    let (params, disturbances) = (parts.params.clone(), parts.disturbances.clone());
    let builder = parts.builder();
    let mut cpu = builder.clone().backend(BackendKind::Cpu).build().expect("cpu");
    let mut twin = builder.clone().backend(BackendKind::Cpu).build().expect("cpu twin");
    let mut gpu = builder.backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("gpu");
    let drone = 5;
    let mut asymmetric = params[drone];
    asymmetric.drag[1] = 20.0 * asymmetric.drag[0];
    for (phase, p) in [("symmetric", None), ("asymmetric", Some(asymmetric)), ("symmetric again", Some(params[drone]))]
    {
        if let Some(p) = p {
            cpu.set_drone_params(drone, &p, &disturbances[drone]).expect("cpu params");
            gpu.set_drone_params(drone, &p, &disturbances[drone]).expect("gpu params");
        }
        for sim in [&mut cpu, &mut twin, &mut gpu] {
            sim.step(200).expect("step");
        }
        assert_agrees(&gpu, &cpu, phase);
        if phase == "asymmetric" {
            let (a, b) = (gpu.state().drone(drone), twin.state().drone(drone));
            let moved = (0..3).map(|k| (a.vel[k] - b.vel[k]).abs()).fold(0.0, f32::max);
            assert!(moved > 1e-3, "the asymmetric drag changed drone {drone}'s velocity by only {moved} m/s");
        }
    }
}

/// The controller's drag feed-forward and the flatness map's rates exist on the GPU only
/// in pipelines built for a batch where some reference has a velocity (`FF_DRAG`) or a
/// jerk, snap or yaw derivative (`FF_RATES`), from a scan of the references whenever they
/// change. A batch on setpoints (neither), then one drone given a reference velocity
/// (drag only), jerk, snap and yaw derivatives (rates only), both, then setpoints
/// again: the GPU agrees with the CPU after each phase, and the moving reference makes
/// that drone fly differently from its twin.
#[test]
fn feedforward_terms_set_and_cleared_mid_flight() {
    let Some(ctx) = super::context() else { return };
    let scenario = Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Euler,
        drones: 64,
        steps: 0,
        ctrl_decimation: 2,
        seed: 9,
    };
    let setpoints: Vec<quadbatch::control::Reference> = scenario.setpoints(0).iter().map(|s| s.reference()).collect();
    let builder = scenario.builder();
    let mut cpu = builder.clone().backend(BackendKind::Cpu).build().expect("cpu");
    let mut twin = builder.clone().backend(BackendKind::Cpu).build().expect("cpu twin");
    let mut gpu = builder.backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("gpu");
    let drone = 7;
    let with = |f: &dyn Fn(&mut quadbatch::control::Reference)| {
        let mut refs = setpoints.clone();
        f(&mut refs[drone]);
        refs
    };
    // Each term alone (one switch on), then both, then neither.
    let set_velocity = |r: &mut quadbatch::control::Reference| r.vel = [0.4, -0.3, 0.1];
    let set_rates = |r: &mut quadbatch::control::Reference| {
        (r.jerk, r.snap, r.yaw_rate, r.yaw_acc) = ([0.6, 0.3, -0.2], [0.2, -0.4, 0.1], 0.5, 0.2)
    };
    let (velocity, rates) = (with(&set_velocity), with(&set_rates));
    let moving = with(&|r| {
        set_velocity(r);
        set_rates(r);
    });
    let phases = [
        ("setpoints", None),
        ("velocity only", Some(&velocity)),
        ("jerk, snap and yaw derivatives only", Some(&rates)),
        ("moving reference", Some(&moving)),
        ("setpoints again", Some(&setpoints)),
    ];
    for (phase, refs) in phases {
        if let Some(refs) = refs {
            cpu.set_references(refs).expect("cpu references");
            gpu.set_references(refs).expect("gpu references");
        }
        for sim in [&mut cpu, &mut twin, &mut gpu] {
            sim.step(201).expect("step");
        }
        assert_agrees(&gpu, &cpu, phase);
        if phase == "moving reference" {
            let (a, b) = (gpu.state().drone(drone), twin.state().drone(drone));
            let moved = (0..3).map(|k| (a.omega[k] - b.omega[k]).abs()).fold(0.0, f32::max);
            assert!(moved > 1e-2, "the moving reference changed drone {drone}'s body rates by only {moved} rad/s");
        }
    }
}
