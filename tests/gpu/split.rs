//! Batches split into sub-batches (binding limit), 2-D dispatches (workgroup limit) and
//! several dispatches per call (drone-step budget): the split changes nothing, bit for
//! bit, and a batch beyond lavapipe's 128 MiB binding limit and 65 535 workgroups runs.

use super::parity::{compare_sims, compare_sims_with};
use super::scenario::Scenario;
use super::trajectory::{per_drone, TRAJECTORY};
use quadbatch::batch::RandomDisturbance;
use quadbatch::control::lqr::LqrGain;
use quadbatch::gpu::{GpuBackend, GpuContext, GpuOptions};
use quadbatch::{BackendKind, ControllerKind, Integrator, PerDrone, Preset, Setpoint, Sim, SimConfig};
use std::sync::Arc;

fn scenario(drones: usize, steps: u32, ctrl_decimation: u32) -> Scenario {
    Scenario { preset: Preset::Hummingbird, integrator: Integrator::Rk4, drones, steps, ctrl_decimation, seed: 0x51ab }
}

/// Asserts that `a` and `b` hold bit-identical states, metrics and statuses.
fn assert_bits_equal(a: &Sim, b: &Sim, what: &str) {
    let flat = |s: &Sim| {
        let mut v: Vec<u32> = Vec::new();
        s.state().map(|c| v.extend(c.iter().map(|x| x.to_bits())));
        s.metrics().map(|c| v.extend(c.iter().map(|x| x.to_bits())));
        v.extend_from_slice(s.status_codes());
        v
    };
    let (fa, fb) = (flat(a), flat(b));
    if let Some(k) = fa.iter().zip(&fb).position(|(x, y)| x != y) {
        let n = a.drones();
        panic!("{what}: differs at word {k} (component {}, drone {}): {:#x} vs {:#x}", k / n, k % n, fa[k], fb[k]);
    }
}

fn run_on(ctx: &Arc<GpuContext>, s: &Scenario) -> Sim {
    s.run(s.builder(), BackendKind::Gpu, Some(ctx))
}

#[test]
fn reduced_binding_limit_splits_the_batch_without_changing_a_bit() {
    let Some(ctx) = super::context() else { return };
    let s = scenario(1000, 600, 1);
    // Per-drone models (220 bytes each) are the widest binding: 43 drones per sub-batch.
    let options = GpuOptions { max_binding_bytes: Some(43 * 220 + 100), ..GpuOptions::default() };
    let small = Arc::new(ctx.with_options(options));
    let probe = s.builder().build().expect("build");
    let backend = GpuBackend::new(small.clone(), probe.batch()).expect("gpu backend");
    assert_eq!(backend.slab_count(), 1000usize.div_ceil(43), "sub-batches");
    let split = run_on(&small, &s);
    let whole = run_on(&ctx, &s);
    assert_bits_equal(&split, &whole, "split vs whole batch");
    let cpu = s.run(s.builder(), BackendKind::Cpu, None);
    let report = compare_sims(&split, &cpu);
    assert!(report.failures.is_empty(), "split GPU batch differs from CPU:\n{}", report.failures.join("\n"));
}

/// Per-drone LQR gains (192 bytes each) as the only per-drone constant besides the
/// references: they set the sub-batch size, and each sub-batch gets its own drones' gains.
#[test]
fn per_drone_lqr_gains_split_like_the_other_constants() {
    let Some(ctx) = super::context() else { return };
    let s = scenario(1000, 600, 1);
    let base = Preset::Hummingbird.params();
    let gains: Vec<LqrGain> = (0..s.drones)
        .map(|i| {
            let (q, r) = LqrGain::default_weights(&base);
            let scale = 0.5 + (i % 7) as f64 * 0.25;
            LqrGain::design(&base, &q.map(|x| x * scale), &r).expect("design").0
        })
        .collect();
    let (parts, n) = (s.parts(), s.drones);
    // Shared parameters and cascaded gains (one element each): the per-drone LQR gains
    // are the widest binding, 43 drones per sub-batch.
    let builder = Sim::builder(n)
        .preset(Preset::Hummingbird)
        .initial(PerDrone::each(parts.initial))
        .setpoints(PerDrone::each(parts.setpoints))
        .config(SimConfig { controller: ControllerKind::Lqr, ..parts.config })
        .lqr_gains(gains);
    let probe = builder.clone().build().expect("build");
    assert_eq!((probe.batch().models().len(), probe.batch().lqr_gains().len()), (1, n));
    let options = GpuOptions { max_binding_bytes: Some(43 * 192 + 100), ..GpuOptions::default() };
    let small = Arc::new(ctx.with_options(options));
    let backend = GpuBackend::new(small.clone(), probe.batch()).expect("gpu backend");
    assert_eq!(backend.slab_count(), n.div_ceil(43), "sub-batches");
    let split = s.run(builder.clone(), BackendKind::Gpu, Some(&small));
    let whole = s.run(builder.clone(), BackendKind::Gpu, Some(&ctx));
    assert_bits_equal(&split, &whole, "split vs whole LQR batch");
    let cpu = s.run(builder, BackendKind::Cpu, None);
    let report = compare_sims(&split, &cpu);
    assert!(report.failures.is_empty(), "split LQR batch differs from CPU:\n{}", report.failures.join("\n"));
}

/// Per-drone trajectories (up to 32 segments: 5 136 bytes of table per drone, the widest
/// binding) with gusts and impulses: every sub-batch gets its own drones' headers and
/// segments, and draws its drones' noise with their global ids (slab start + index +
/// the batch's id offset). A sub-batch that used its local index would repeat the first
/// sub-batch's noise and differ from the whole batch and from the CPU by the gusts' size.
#[test]
fn per_drone_trajectories_and_gusts_split_without_changing_a_bit() {
    let Some(ctx) = super::context() else { return };
    const N: usize = 1000;
    let disturbance = RandomDisturbance {
        seed: 0xfeed,
        gust_std: [3e-3, 3e-3, 1.5e-3],
        gust_tau: 0.3,
        impulse_rate: 2.0,
        impulse_force_std: 1e-3,
        impulse_torque_std: 1e-6,
    };
    let config = SimConfig { ctrl_decimation: 2, disturbance, ..SimConfig::default() };
    let builder = crate::common::randomized(Preset::Crazyflie, N, 0x5117)
        .trajectories(per_drone(N))
        .config(config)
        .drone_id_offset(77);
    let probe = builder.clone().build().expect("build");
    // A header and 32 segments per drone; the per-drone models (220 bytes) are narrower.
    let per_drone_bytes = 4 * (4 + 40 * 32);
    let options = GpuOptions { max_binding_bytes: Some(43 * per_drone_bytes + 100), ..GpuOptions::default() };
    let small = Arc::new(ctx.with_options(options));
    let backend = GpuBackend::new(small.clone(), probe.batch()).expect("gpu backend");
    assert_eq!(backend.slab_count(), N.div_ceil(43), "sub-batches");
    let steps = 1201; // 2.4 s: mid-flight, through segment changes; odd, so calls end between control steps
    let run = |b: quadbatch::SimBuilder, backend: BackendKind, ctx: Option<&Arc<GpuContext>>| {
        super::trajectory::run(b, backend, ctx, steps)
    };
    let split = run(builder.clone(), BackendKind::Gpu, Some(&small));
    let whole = run(builder.clone(), BackendKind::Gpu, Some(&ctx));
    assert_bits_equal(&split, &whole, "split vs whole batch with trajectories and gusts");
    let cpu = run(builder, BackendKind::Cpu, None);
    let report = compare_sims_with(&split, &cpu, &TRAJECTORY);
    println!("split trajectories + gusts: worst differences {}", report.worst.join(", "));
    assert!(report.failures.is_empty(), "split GPU batch differs from CPU:\n{}", report.failures.join("\n"));
}

#[test]
fn workgroup_limit_gives_a_2d_dispatch_without_changing_a_bit() {
    let Some(ctx) = super::context() else { return };
    let s = scenario(1000, 600, 1);
    // 1000 drones = 16 workgroups of 64; at most 5 per dimension: a 5 × 4 grid with 4
    // idle workgroups.
    let grid =
        Arc::new(ctx.with_options(GpuOptions { max_workgroups_per_dimension: Some(5), ..GpuOptions::default() }));
    let probe = s.builder().build().expect("build");
    let backend = GpuBackend::new(grid.clone(), probe.batch()).expect("gpu backend");
    assert_eq!(backend.dispatch_grids(), vec![(5, 4)]);
    assert_bits_equal(&run_on(&grid, &s), &run_on(&ctx, &s), "2-D vs 1-D dispatch");
    // At most 3 per dimension: 3² = 9 workgroups per dispatch, so two sub-batches.
    let tiny =
        Arc::new(ctx.with_options(GpuOptions { max_workgroups_per_dimension: Some(3), ..GpuOptions::default() }));
    let backend = GpuBackend::new(tiny.clone(), probe.batch()).expect("gpu backend");
    assert_eq!(backend.dispatch_grids(), vec![(3, 3), (3, 3)]);
    assert_bits_equal(&run_on(&tiny, &s), &run_on(&ctx, &s), "two 2-D dispatches vs one 1-D dispatch");
}

#[test]
fn steps_split_into_dispatches_and_device_only_steps_change_nothing() {
    let Some(ctx) = super::context() else { return };
    // Decimation 3 and 7-step dispatches: control steps fall at every phase of a dispatch.
    let s = scenario(300, 900, 3);
    let chunked =
        Arc::new(ctx.with_options(GpuOptions { max_drone_steps_per_dispatch: 7 * 300, ..GpuOptions::default() }));
    let whole = run_on(&ctx, &s);
    assert_bits_equal(&run_on(&chunked, &s), &whole, "7-step dispatches vs one dispatch per call");

    // The same steps without readback in between (one sync at the end).
    let mut sim = s.builder().backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("build");
    let third = s.steps / 3;
    for chunk in [1, 10, third - 11] {
        sim.step_on_device(chunk).expect("step");
    }
    sim.set_setpoints(PerDrone::each(s.setpoints(1))).expect("setpoints");
    sim.step_on_device(s.steps - third).expect("step");
    assert_eq!(sim.steps_taken(), s.steps as u64);
    sim.sync().expect("sync");
    assert_bits_equal(&sim, &whole, "device-only steps vs steps with readback");
}

/// 4.2 M drones: 454 MB of state (above lavapipe's 128 MiB storage-binding limit) and
/// 65 625 workgroups (above the 65 535 of one dispatch dimension). A few steps on both
/// backends, compared within the parity tolerances.
#[test]
fn batch_beyond_the_binding_and_workgroup_limits() {
    let Some(ctx) = super::context() else { return };
    const N: usize = 4_200_000;
    let state_bytes = N as u64 * quadbatch::gpu::STATE_COMPONENTS as u64 * 4;
    let limit = ctx.limits().max_storage_buffer_binding_size;
    assert!(N.div_ceil(quadbatch::gpu::WORKGROUP_SIZE as usize) > 65_535);
    println!("{N} drones: {state_bytes} bytes of state, binding limit {limit} bytes ({})", ctx.adapter_name());
    // Per-drone setpoints on a ring, shared parameters and gains.
    let setpoints: Vec<Setpoint> = (0..N)
        .map(|i| {
            let a = i as f32 * 1.0e-4;
            Setpoint::at([0.5 * a.cos(), 0.5 * a.sin(), 1.0], 0.0)
        })
        .collect();
    let builder =
        Sim::builder(N).preset(Preset::Crazyflie).setpoints(PerDrone::each(setpoints)).config(SimConfig::default());
    let mut gpu = builder.clone().backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("gpu build");
    gpu.step(20).expect("gpu step");
    let mut cpu = builder.build().expect("cpu build");
    cpu.step(20).expect("cpu step");
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "GPU differs from CPU:\n{}", report.failures.join("\n"));
    // The drones moved: a wrong or missing sub-batch would show as a stale state.
    let moved = (0..N).step_by(9973).all(|i| gpu.state().pos[0][i] != 0.0 || gpu.state().pos[1][i] != 0.0);
    assert!(moved, "some drones never moved");
}
