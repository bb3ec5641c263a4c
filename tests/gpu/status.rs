//! Status parity: drones driven to divergence or into the ground are flagged identically
//! on both backends, frozen at their last good state, and do not affect their
//! neighbours.

use super::parity::compare_sims;
use super::scenario::{Parts, Scenario};
use quadbatch::gpu::GpuContext;
use quadbatch::{BackendKind, Integrator, Preset, Sim, Status};
use std::sync::Arc;

const DRONES: usize = 1024;
const STEPS: u32 = 1500;
/// An absurd body-rate gain: `kd_att · ω` overflows to ∞ at the first control step.
const ABSURD_RATE_GAIN: usize = 100;
/// A 1 MN upward force: out of the 1 km bound within a few steps.
const HUGE_FORCE: usize = 200;
/// A 1 N·m torque on a 30 g drone: past the 200 rad/s rate bound in a few steps.
const HUGE_TORQUE: usize = 300;
/// A setpoint 5 m below the ground plane at z = 0.
const UNDERGROUND: usize = 400;
/// `kp_att = 1e30` on every axis (flagged however it ends, identically on both backends).
const ABSURD_ATTITUDE_GAIN: usize = 500;

fn scenario() -> Scenario {
    Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: DRONES,
        steps: STEPS,
        ctrl_decimation: 1,
        seed: 0x5eed,
    }
}

/// The scenario with the troublemakers put in.
fn troubled() -> Parts {
    let mut p = scenario().parts();
    p.config.ground_z = Some(0.0);
    p.gains[ABSURD_RATE_GAIN].kd_att = [f32::MAX; 3];
    p.initial[ABSURD_RATE_GAIN].omega = [2.0, -2.0, 2.0];
    p.disturbances[HUGE_FORCE].force = [0.0, 0.0, 1.0e6];
    p.disturbances[HUGE_TORQUE].torque = [1.0, 0.0, 0.0];
    p.setpoints[UNDERGROUND].position = [0.0, 0.0, -5.0];
    p.gains[ABSURD_ATTITUDE_GAIN].kp_att = [1.0e30; 3];
    p
}

/// The same scenario without them (same ground plane).
fn clean() -> Parts {
    let mut p = scenario().parts();
    p.config.ground_z = Some(0.0);
    p
}

fn run(parts: Parts, backend: BackendKind, ctx: Option<&Arc<GpuContext>>) -> Sim {
    let mut b = parts.builder().backend(backend);
    if let Some(c) = ctx {
        b = b.gpu_context(c.clone());
    }
    let mut sim = b.build().expect("build");
    sim.step(STEPS / 2).expect("step");
    sim.step(STEPS - STEPS / 2).expect("step");
    sim
}

/// Every state component and metric of drone `i` is bit-identical in `a` and `b` (and
/// its status, if `with_status`).
fn assert_drone_bits_equal(a: &Sim, b: &Sim, i: usize, what: &str, with_status: bool) {
    let (sa, sb) = (a.state().drone(i), b.state().drone(i));
    let bits = |s: &quadbatch::QuadState<f32>| {
        let mut v = Vec::new();
        s.map(|x| v.push(x.to_bits()));
        v
    };
    assert_eq!(bits(&sa), bits(&sb), "{what}: drone {i} state differs: {sa:?} vs {sb:?}");
    let (ma, mb) = (a.metrics().drone(i), b.metrics().drone(i));
    let mbits = |m: &quadbatch::Metrics<f32>| {
        let mut v = Vec::new();
        m.map(|x| v.push(x.to_bits()));
        v
    };
    assert_eq!(mbits(&ma), mbits(&mb), "{what}: drone {i} metrics differ: {ma:?} vs {mb:?}");
    if with_status {
        assert_eq!(a.status_codes()[i], b.status_codes()[i], "{what}: drone {i} status differs");
    }
}

#[test]
fn divergence_and_crash_are_flagged_identically_and_isolated() {
    let Some(ctx) = super::context() else { return };
    let cpu = run(troubled(), BackendKind::Cpu, None);
    let gpu = run(troubled(), BackendKind::Gpu, Some(&ctx));

    // The reference flags what it should.
    for (i, want) in [
        (ABSURD_RATE_GAIN, Status::Diverged),
        (HUGE_FORCE, Status::Diverged),
        (HUGE_TORQUE, Status::Diverged),
        (UNDERGROUND, Status::Crashed),
    ] {
        assert_eq!(cpu.status(i), want, "CPU: drone {i}");
    }
    println!(
        "kp_att = 1e30 ends {:?} on the CPU and {:?} on the GPU",
        cpu.status(ABSURD_ATTITUDE_GAIN),
        gpu.status(ABSURD_ATTITUDE_GAIN)
    );
    let flagged = cpu.status_codes().iter().filter(|&&s| s != 0).count();
    assert!((4..=5).contains(&flagged), "only the troublemakers may be flagged, {flagged} are");

    // Identical statuses everywhere, and the troublemakers stopped at the same step
    // (active_time counts the steps a drone ran: the same additions on both backends).
    assert_eq!(gpu.status_codes(), cpu.status_codes(), "statuses differ between backends");
    for i in [ABSURD_RATE_GAIN, HUGE_FORCE, HUGE_TORQUE, UNDERGROUND, ABSURD_ATTITUDE_GAIN] {
        let (a, e) = (gpu.metrics().active_time[0][i], cpu.metrics().active_time[0][i]);
        assert_eq!(a.to_bits(), e.to_bits(), "drone {i} stopped after {a} s on the GPU, {e} s on the CPU");
        let s = gpu.state().drone(i);
        let mut finite = true;
        s.map(|x| finite &= x.is_finite());
        assert!(finite, "drone {i} was not frozen at a finite state on the GPU: {s:?}");
    }

    // Diverged at its first step: frozen at the initial state, metrics untouched.
    let fresh = troubled().builder().build().expect("build");
    for sim in [&cpu, &gpu] {
        assert_drone_bits_equal(sim, &fresh, ABSURD_RATE_GAIN, "frozen at the start", false);
    }

    // Everything agrees within the parity tolerances, troublemakers included.
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));

    // Neighbours: bit-for-bit what they are in a batch without the troublemakers, on
    // each backend.
    let cpu_clean = run(clean(), BackendKind::Cpu, None);
    let gpu_clean = run(clean(), BackendKind::Gpu, Some(&ctx));
    let bad = [ABSURD_RATE_GAIN, HUGE_FORCE, HUGE_TORQUE, UNDERGROUND, ABSURD_ATTITUDE_GAIN];
    for i in (0..DRONES).filter(|i| !bad.contains(i)) {
        assert_drone_bits_equal(&cpu, &cpu_clean, i, "CPU neighbour", true);
        assert_drone_bits_equal(&gpu, &gpu_clean, i, "GPU neighbour", true);
    }
}
