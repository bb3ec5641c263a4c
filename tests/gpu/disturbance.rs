//! Random gusts and impulses on the GPU: with the same seed the GPU draws the CPU's
//! noise (integer-identical hashes, so the runs differ by floating-point rounding only),
//! every drone draws its own, and a batch split by drone-id offsets draws what the whole
//! batch draws, bit for bit.
//!
//! Measured on lavapipe (4 096 randomized drones, 3 000 steps, gusts σ = 1 % of the
//! weight with τ = 0.3 s, 2 impulses/s, a drone-id offset): the differences are those of
//! the undisturbed parity scenarios (positions ≤ 4.2e-7 m, rotor speeds ≤ 6.1e-4 rad/s)
//! and the gust states agree bit for bit, so the [`PARITY`](super::parity::PARITY)
//! tolerances hold unchanged; a GPU that drew other noise would be off by the gusts' own
//! size, ~3e-3 N, and by centimetres in position.

use super::parity::{compare_sims, compare_sims_with, PARITY};
use super::scenario::Scenario;
use quadbatch::batch::RandomDisturbance;
use quadbatch::{BackendKind, InitialState, Integrator, Preset, Sim, SimConfig};

/// Gusts of 1 % (x, y) and 0.5 % (z) of a Crazyflie's weight with τ = 0.3 s, and on
/// average two impulses a second, each changing the velocity by ~3 cm/s and the body
/// rates by ~0.07 rad/s.
fn disturbance(seed: u64) -> RandomDisturbance {
    RandomDisturbance {
        seed,
        gust_std: [3e-3, 3e-3, 1.5e-3],
        gust_tau: 0.3,
        impulse_rate: 2.0,
        impulse_force_std: 1e-3,
        impulse_torque_std: 1e-6,
    }
}

fn scenario() -> Scenario {
    Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::Rk4,
        drones: 4096,
        steps: 3000,
        ctrl_decimation: 1,
        seed: 0xd157,
    }
}

#[test]
fn gusts_and_impulses_match_the_cpu_with_the_same_seed() {
    let Some(ctx) = super::context() else { return };
    let s = scenario();
    let mut parts = s.parts();
    parts.config.disturbance = disturbance(0x1234_5678_9abc_def0);
    // A nonzero drone-id offset, as a shard of a larger job would have.
    let builder = parts.builder().drone_id_offset(1_000_003);
    let cpu = s.run(builder.clone(), BackendKind::Cpu, None);
    let gpu = s.run(builder, BackendKind::Gpu, Some(&ctx));
    assert!(cpu.status_codes().iter().all(|&c| c == 0), "every drone should still fly on the CPU");
    let report = compare_sims_with(&gpu, &cpu, &PARITY);
    println!("gusts + impulses on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));

    // The noise did something, and something different for every drone: the gust states
    // are all distinct, and the drones end away from where the undisturbed ones end.
    let mut gust: Vec<u32> = gpu.state().gust[0].iter().map(|g| g.to_bits()).collect();
    assert!(gust.iter().all(|&g| f32::from_bits(g) != 0.0), "a gust state is zero");
    gust.sort_unstable();
    gust.dedup();
    assert_eq!(gust.len(), s.drones, "two drones drew the same gusts");
    let calm = s.run(s.builder(), BackendKind::Gpu, Some(&ctx));
    let moved = (0..s.drones)
        .filter(|&i| {
            let (a, b) = (gpu.state().drone(i).pos, calm.state().drone(i).pos);
            (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt() > 1e-3
        })
        .count();
    assert!(moved > s.drones * 9 / 10, "only {moved} of {} drones were moved by the noise", s.drones);
    // (Impulses the GPU ignored or drew differently would move a drone by centimetres
    // from the CPU's: the parity comparison above would fail.)
}

/// Each process alone: the gust switch and the impulse switch are separate pipeline
/// constants, so a batch with only one of them runs a pipeline of its own. Each matches
/// the CPU, and the other process leaves no trace (no gust state without gusts).
#[test]
fn gusts_alone_and_impulses_alone_match_the_cpu() {
    let Some(ctx) = super::context() else { return };
    let s = Scenario { drones: 1024, steps: 1500, ..scenario() };
    let full = disturbance(0x5eed);
    let alone = [
        ("gusts alone", RandomDisturbance { impulse_rate: 0.0, ..full }),
        ("impulses alone", RandomDisturbance { gust_std: [0.0; 3], ..full }),
    ];
    let calm = s.run(s.builder(), BackendKind::Gpu, Some(&ctx));
    for (what, d) in alone {
        let mut parts = s.parts();
        parts.config.disturbance = d;
        let builder = parts.builder();
        let cpu = s.run(builder.clone(), BackendKind::Cpu, None);
        let gpu = s.run(builder, BackendKind::Gpu, Some(&ctx));
        let report = compare_sims_with(&gpu, &cpu, &PARITY);
        println!("{what} on {}: worst differences {}", gpu.backend_note(), report.worst.join(", "));
        assert!(report.failures.is_empty(), "{what}: GPU differs from CPU:\n{}", report.failures.join("\n"));
        let gusty = gpu.state().gust[0].iter().filter(|g| **g != 0.0).count();
        assert_eq!(gusty > 0, d.has_gust(), "{what}: {gusty} drones with a gust state");
        let moved = (0..s.drones)
            .filter(|&i| {
                let (a, b) = (gpu.state().drone(i).pos, calm.state().drone(i).pos);
                (0..3).map(|k| (a[k] - b[k]).powi(2)).sum::<f32>().sqrt() > 1e-4
            })
            .count();
        assert!(moved > s.drones / 2, "{what}: only {moved} of {} drones were moved by the noise", s.drones);
    }
}

/// Identical drones (shared parameters, one start position per drone), `n` of them with
/// drone-id offset `offset`, the first being drone `first` of the whole batch.
fn gusty(n: usize, offset: u32, first: usize, seed: u64) -> quadbatch::SimBuilder {
    let starts: Vec<InitialState> =
        (first..first + n).map(|i| InitialState::at([0.01 * (i % 7) as f32, 0.0, 1.0])).collect();
    Sim::builder(n)
        .config(SimConfig { disturbance: disturbance(seed), ..SimConfig::default() })
        .initial(starts)
        .drone_id_offset(offset)
}

#[test]
fn a_batch_split_by_id_offsets_draws_the_whole_batchs_noise() {
    let Some(ctx) = super::context() else { return };
    let run = |b: quadbatch::SimBuilder| {
        let mut sim = b.backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("build");
        sim.step(500).expect("step");
        sim
    };
    let whole = run(gusty(300, 0, 0, 42));
    let a = run(gusty(137, 0, 0, 42));
    let b = run(gusty(163, 137, 137, 42));
    for i in 0..300 {
        let (part, j) = if i < 137 { (&a, i) } else { (&b, i - 137) };
        assert_eq!(whole.state().drone(i), part.state().drone(j), "drone {i}");
        assert_eq!(whole.metrics().drone(i), part.metrics().drone(j), "drone {i}");
    }
    // And it is the CPU's noise.
    let mut cpu = gusty(300, 0, 0, 42).build().expect("build");
    cpu.step(500).expect("step");
    let report = compare_sims(&whole, &cpu);
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));
    // Another seed, other noise.
    let other = run(gusty(300, 0, 0, 43));
    assert_ne!(other.state().gust[0], whole.state().gust[0]);
}
