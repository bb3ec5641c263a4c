//! The sparse row upload: resetting or holding drones on the GPU backend reads nothing
//! back and uploads only their rows. A reset between device steps gives what the CPU
//! gives (within the parity tolerances), leaves every other drone bit-identical to a run
//! without it, and a hold on the device freezes the drone as the CPU's does.

use super::context;
use super::parity::compare_sims;
use super::scenario::Scenario;
use quadbatch::{BackendKind, InitialState, Integrator, Preset, Status};

const DRONES: usize = 256;

fn builder(backend: BackendKind) -> quadbatch::SimBuilder {
    let s = Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: DRONES,
        steps: 0,
        ctrl_decimation: 1,
        seed: 0x7a11,
    };
    s.parts().builder().backend(backend)
}

/// The starts the tests reset drones to.
fn start(i: usize) -> InitialState {
    InitialState {
        position: [0.1 * (i % 5) as f32, -0.2, 1.5],
        velocity: [0.3, 0.0, -0.1],
        attitude: [0.0, 0.0, 0.1, 0.995],
        omega: [0.5, -0.5, 0.2],
    }
}

/// Drones 3, 64 (twice, with a hold between: the second reset wins) and 200 reset after
/// 40 device steps, then 40 more; drone 100 held after 20 more. Against the CPU doing the
/// same, and with no byte read back by the resets and holds.
#[test]
fn a_sparse_reset_and_hold_on_the_device_match_the_cpu() {
    let Some(ctx) = context() else { return };
    let mut cpu = builder(BackendKind::Cpu).build().expect("cpu");
    let mut gpu = builder(BackendKind::Gpu).gpu_context(ctx).build().expect("gpu");
    for sim in [&mut cpu, &mut gpu] {
        sim.step_on_device(40).expect("steps");
    }
    let read = gpu.gpu_bytes_read_back().expect("gpu backend");
    for sim in [&mut cpu, &mut gpu] {
        sim.reset_drone(3, &start(3)).expect("reset");
        sim.reset_drone(64, &start(0)).expect("reset");
        sim.hold_drone(64).expect("hold");
        sim.reset_drone(64, &start(64)).expect("reset");
        sim.reset_drone(200, &start(200)).expect("reset");
        sim.step_on_device(20).expect("steps");
        sim.hold_drone(100).expect("hold");
        sim.step_on_device(20).expect("steps");
    }
    assert_eq!(gpu.gpu_bytes_read_back(), Some(read), "a reset or hold read the batch back");
    gpu.sync().expect("sync");
    assert_eq!(gpu.status(100), Status::Done);
    assert_eq!(gpu.status(64), Status::Running, "the reset after the hold wins");
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "{:#?}", report.failures);
}

/// A reset of drone 7 on the device leaves every other drone's state, metrics and status
/// bit for bit what a run without the reset gives.
#[test]
fn a_masked_reset_on_the_device_leaves_the_others_bit_identical() {
    let Some(ctx) = context() else { return };
    let mut with = builder(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("gpu");
    let mut without = builder(BackendKind::Gpu).gpu_context(ctx).build().expect("gpu");
    for (k, sim) in [&mut with, &mut without].into_iter().enumerate() {
        sim.step_on_device(30).expect("steps");
        if k == 0 {
            sim.reset_drone(7, &start(7)).expect("reset");
        }
        sim.step_on_device(30).expect("steps");
        sim.sync().expect("sync");
    }
    let (a, b) = (with.state(), without.state());
    let mut moved = false;
    for (x, y) in a
        .pos
        .iter()
        .chain(&a.vel)
        .chain(&a.quat)
        .chain(&a.omega)
        .zip(b.pos.iter().chain(&b.vel).chain(&b.quat).chain(&b.omega))
    {
        for i in 0..DRONES {
            if i == 7 {
                moved |= x[i] != y[i];
                continue;
            }
            assert_eq!(x[i].to_bits(), y[i].to_bits(), "drone {i}");
        }
    }
    assert!(moved, "the reset did not reach the device");
    for (x, y) in with.metrics().err_sq_int[0]
        .iter()
        .zip(&without.metrics().err_sq_int[0])
        .enumerate()
        .filter(|(i, _)| *i != 7)
        .map(|(_, p)| p)
    {
        assert_eq!(x.to_bits(), y.to_bits());
    }
    let (sa, sb) = (with.status_codes(), without.status_codes());
    assert!((0..DRONES).filter(|&i| i != 7).all(|i| sa[i] == sb[i]));
}
