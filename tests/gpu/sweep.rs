//! Sweeps on the GPU: CPU ↔ GPU agreement of whole sweeps, and the device reduction
//! (`shaders/reduce.wgsl`) against the host's on the same GPU batch.

use crate::common::sweep::*;
use quadbatch::sweep::{self, Metric, RunOptions, SweepSpec};

/// CPU ↔ GPU: the same sweep (gusts and impulses on) on both backends. Per-gain-set
/// means of per-drone metrics agree within the engine's named parity tolerances
/// (tests/gpu/parity.rs), loosened where a statistic collects several of them.
#[test]
fn cpu_and_gpu_sweeps_agree() {
    let Some(ctx) = crate::gpu::context() else { return };
    let s = spec(
        r#"
        seed = 4
        [sim]
        duration = 2.0
        [sweep]
        repetitions = 8
        [sweep.gains.kp_pos]
        values = [4.0, 7.0, 10.0]
        [sweep.gains.kd_pos]
        values = [3.0, 4.5, 6.0]
        [randomize]
        mass = 0.1
        position = [0.3, 0.3, 0.2]
        tilt = 0.1
        [disturbance]
        gust_std = [0.01, 0.01, 0.005]
        gust_tau = 0.5
        impulse_rate = 1.0
        impulse_force_std = 0.002
    "#,
    );
    assert_cpu_gpu_agree(&s, ctx, 40); // two batches: the GPU sees the drone-id offsets too
}

/// Runs `s` on both backends (the GPU in batches of `max_batch` drones) and checks the
/// per-gain-set means within the tolerances of [`cpu_and_gpu_sweeps_agree`].
fn assert_cpu_gpu_agree(s: &SweepSpec, ctx: std::sync::Arc<quadbatch::gpu::GpuContext>, max_batch: usize) {
    let cpu = run(s);
    let gpu = run_with(
        s,
        &RunOptions {
            backend: Some(quadbatch::BackendKind::Gpu),
            gpu_context: Some(ctx),
            max_batch,
            ..RunOptions::default()
        },
    );
    assert_eq!(gpu.info.backend, "gpu");
    assert_eq!((cpu.info.reduction.as_str(), gpu.info.reduction.as_str()), ("host", "device"));
    // (metric, absolute, relative) tolerance on the per-gain-set mean.
    let tol = [
        (Metric::RmsError, 1e-5, 1e-3),
        (Metric::Ise, 1e-6, 1e-3),
        (Metric::MaxError, 1e-4, 1e-4),
        (Metric::FinalError, 2e-4, 0.0),
        (Metric::SettleTime, 0.05, 0.0),
        (Metric::Effort, 1e-5, 1e-4),
        (Metric::Saturation, 0.02, 0.0),
    ];
    let mut worst = vec![0.0f64; tol.len()];
    for (c, g) in cpu.rows.iter().zip(&gpu.rows) {
        assert_eq!((c.index, &c.gains), (g.index, &g.gains));
        assert_eq!((c.stats.crashed, c.stats.diverged), (g.stats.crashed, g.stats.diverged), "set {}", c.index);
        for (k, &(m, abs, rel)) in tol.iter().enumerate() {
            let (a, b) = (c.stats.metric(m).mean, g.stats.metric(m).mean);
            let d = (a - b).abs();
            worst[k] = worst[k].max(d);
            assert!(d <= abs + rel * a.abs(), "set {} {}: cpu {a}, gpu {b}, diff {d}", c.index, m.name());
        }
        assert!((c.cost - g.cost).abs() <= 1e-5 + 1e-3 * c.cost, "set {}: cost {} vs {}", c.index, c.cost, g.cost);
    }
    println!("cpu vs gpu ({}): worst mean differences {worst:?}", gpu.info.backend_note);
}

/// CPU ↔ GPU for the newer sweep kinds: a figure-8 trajectory with gusts, LQR weights
/// (a `K` per gain set) and the planar drone.
#[test]
fn cpu_and_gpu_agree_on_trajectory_lqr_and_planar_sweeps() {
    let Some(ctx) = crate::gpu::context() else { return };
    let mut traj = figure8_sweep("full");
    traj.sim.duration = 3.0;
    traj.disturbance.gust_std = [0.003, 0.003, 0.002];
    traj.disturbance.gust_tau = 0.5;
    assert_cpu_gpu_agree(&traj, ctx.clone(), 9);
    let mut lqr = lqr_step("[2.0, 8.0, 32.0]");
    lqr.sim.duration = 2.0;
    assert_cpu_gpu_agree(&lqr, ctx.clone(), 8);
    let mut planar = spec(PLANAR);
    planar.sim.duration = 1.0;
    assert_cpu_gpu_agree(&planar, ctx, 25);
}

/// Worst differences of device vs host summaries: per metric, `[mean relative, p50,
/// p90, max]` (relative, 0 where both are 0).
type Worst = [[f64; 4]; quadbatch::sweep::METRICS];

/// Checks the device reduction against the host's: counts exactly, `NaN` summaries
/// where every drone failed, means within 1e-5 relative (+1e-9 absolute), p50 / p90 /
/// max bit-exact for the metrics that are stored per drone as they are (ISE, max error,
/// settle time) and within 1e-6 relative (a few `f32` roundings) for the derived ones
/// (RMS, final error, effort, saturation: divided, squared or square-rooted in `f32` on
/// the device, in `f64` on the host).
fn assert_reductions_agree(device: &[sweep::GainSetStats], host: &[sweep::GainSetStats], worst: &mut Worst) {
    assert_eq!(device.len(), host.len(), "gain sets");
    for (s, (d, h)) in device.iter().zip(host).enumerate() {
        assert_eq!((d.drones, d.crashed, d.diverged), (h.drones, h.crashed, h.diverged), "set {s} counts");
        for (k, m) in Metric::ALL.iter().enumerate() {
            let (ds, hs) = (d.metrics[k].to_array(), h.metrics[k].to_array());
            if h.survived() == 0 {
                assert!(ds.iter().chain(&hs).all(|x| x.is_nan()), "set {s} {}: all failed: {ds:?} {hs:?}", m.name());
                continue;
            }
            let exact = matches!(m, Metric::Ise | Metric::MaxError | Metric::SettleTime);
            for f in 0..4 {
                let (a, b) = (ds[f], hs[f]);
                let d = (a - b).abs();
                let rel = if d == 0.0 { 0.0 } else { d / b.abs().max(f64::MIN_POSITIVE) };
                worst[k][f] = worst[k][f].max(rel);
                let ok = match (f, exact) {
                    (0, _) => d <= 1e-9 + 1e-5 * b.abs(),
                    (_, true) => a.to_bits() == b.to_bits(),
                    (_, false) => d <= 1e-6 * b.abs(),
                };
                assert!(ok, "set {s} {} {}: device {a}, host {b}", m.name(), sweep::Summary::FIELDS[f]);
            }
        }
    }
}

/// `sets` gain sets × `reps` drones of the Crazyflie, each set its own position gain,
/// masses and starts spread per drone; in set 1 the first three drones start below the
/// ground (crash) and the next two spin too fast (diverge); every drone of set 3 fails.
fn failing_batch(sets: usize, reps: usize) -> quadbatch::SimBuilder {
    use quadbatch::{InitialState, PerDrone, Preset, Setpoint, Sim, SimConfig};
    let n = sets * reps;
    let base = Preset::Crazyflie.params();
    let params =
        (0..n).map(|i| quadbatch::QuadParams { mass: base.mass * (1.0 + 0.1 * (i as f32 * 0.7).sin()), ..base });
    let gains = (0..n).map(|i| {
        let mut g = Preset::Crazyflie.gains();
        g.kp_pos = g.kp_pos.map(|k| k * (0.6 + 0.15 * (i / reps) as f32));
        g
    });
    let initial = (0..n).map(|i| {
        let (set, r) = (i / reps, i % reps);
        let f = i as f32;
        let mut s = InitialState::at([0.3 * (f * 1.3).sin(), 0.3 * (f * 2.1).cos(), 1.0 + 0.2 * (f * 0.9).sin()]);
        if (set == 1 && r < 3) || (set == 3 && r % 2 == 0) {
            s.position[2] = -1.0; // below the ground: crashed
        } else if (set == 1 && r < 5) || set == 3 {
            s.omega = [500.0, 0.0, 0.0]; // above max_rate: diverged
        }
        s
    });
    let config = SimConfig { ground_z: Some(-0.5), ..SimConfig::default() };
    Sim::builder(n)
        .params(PerDrone::each(params.collect()))
        .gains(PerDrone::each(gains.collect()))
        .initial(PerDrone::each(initial.collect()))
        .setpoints(Setpoint::at([0.0, 0.0, 1.0], 0.0))
        .config(config)
        .backend(quadbatch::BackendKind::Gpu)
}

#[test]
fn sweep_device_reduction_matches_the_host_with_failures() {
    let Some(ctx) = crate::gpu::context() else { return };
    let mut worst: Worst = Default::default();
    // Segments of 1 to 256 invocations, several workgroups (40 sets of 12 fill 2.5 of
    // them), sets smaller and larger than a power of two.
    for (sets, reps) in [(7, 12), (40, 12), (5, 64), (2, 256), (3, 129), (5, 100), (300, 1), (9, 3)] {
        let mut sim = failing_batch(sets, reps).gpu_context(ctx.clone()).build().unwrap_or_else(|e| panic!("{e}"));
        sim.step_on_device(300).unwrap();
        let device = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
        let host = sim.reduce_gain_sets_on_host(reps).unwrap();
        let want = (reps.min(3) as u32, reps.clamp(3, 5) as u32 - 3);
        assert_eq!((host[1].crashed, host[1].diverged), want, "set 1's failures");
        assert!(sets < 4 || host[3].survived() == 0, "set 3 all failed");
        assert_reductions_agree(&device, &host, &mut worst);
        // The host copy is current now: the device still reduces the same values.
        let again = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
        assert_eq!(format!("{again:?}"), format!("{device:?}"), "NaN != NaN: compared as text");
    }
    println!("device vs host reduction, worst relative [mean, p50, p90, max] per metric: {worst:?}");
}

#[test]
fn sweep_device_reduction_falls_back_or_follows_the_slabs() {
    use quadbatch::gpu::GpuOptions;
    let Some(ctx) = crate::gpu::context() else { return };
    // More drones per gain set than the device sorts: the host's job.
    let mut sim = failing_batch(2, 300).gpu_context(ctx.clone()).build().unwrap();
    sim.step_on_device(20).unwrap();
    assert!(sim.reduce_gain_sets_on_device(300).unwrap().is_none(), "300 > REDUCE_MAX_REPS");
    assert!(sim.reduce_gain_sets_on_device(0).unwrap().is_none());
    assert!(sim.reduce_gain_sets_on_device(7).unwrap().is_none(), "7 does not divide 600");
    assert_eq!(sim.reduce_gain_sets_on_host(300).unwrap().len(), 2);
    // Per-drone models (220 bytes) are the widest binding: 40 drones per sub-batch.
    let small = std::sync::Arc::new(
        ctx.with_options(GpuOptions { max_binding_bytes: Some(40 * 220 + 100), ..GpuOptions::default() }),
    );
    let mut sim = failing_batch(12, 10).gpu_context(small).build().unwrap();
    sim.step_on_device(200).unwrap();
    // Sets of 10 fit the 40-drone slabs; sets of 12 would straddle two.
    let device = sim.reduce_gain_sets_on_device(10).unwrap().expect("sets of 10 align with the slabs");
    assert!(sim.reduce_gain_sets_on_device(12).unwrap().is_none(), "a set of 12 straddles two slabs");
    let host = sim.reduce_gain_sets_on_host(10).unwrap();
    assert_reductions_agree(&device, &host, &mut Default::default());
}

#[test]
fn sweep_device_reduction_of_the_planar_drone_matches_the_host() {
    use quadbatch::planar::{PlanarInitialState, PlanarPreset, PlanarReference, PlanarSim};
    use quadbatch::PerDrone;
    let Some(ctx) = crate::gpu::context() else { return };
    let (sets, reps) = (4, 16);
    let n = sets * reps;
    let base = PlanarPreset::Crazyflie.params();
    let params =
        (0..n).map(|i| quadbatch::planar::PlanarParams { mass: base.mass * (1.0 + 0.1 * (i as f32).cos()), ..base });
    let initial = (0..n).map(|i| {
        let f = i as f32;
        let mut s = PlanarInitialState::at([0.4 * (f * 1.7).sin(), 1.0 + 0.3 * (f * 0.8).cos()]);
        if (i / reps == 1 && i % reps < 4) || i / reps == 2 {
            s.omega = 500.0; // diverged
        }
        s
    });
    let mut sim = PlanarSim::builder(n)
        .params(PerDrone::each(params.collect()))
        .initial(PerDrone::each(initial.collect()))
        .setpoints(PlanarReference::at([0.0, 1.0]))
        .backend(quadbatch::BackendKind::Gpu)
        .gpu_context(ctx)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    sim.step_on_device(300).unwrap();
    let device = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
    let host = sim.reduce_gain_sets_on_host(reps).unwrap();
    assert_eq!((host[1].diverged, host[2].survived()), (4, 0));
    let mut worst: Worst = Default::default();
    assert_reductions_agree(&device, &host, &mut worst);
    println!("planar device vs host reduction, worst relative [mean, p50, p90, max]: {worst:?}");
}
