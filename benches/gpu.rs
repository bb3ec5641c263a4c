//! Criterion benchmarks of the GPU backend: one `step` call = K physics steps in
//! dispatches of one invocation per drone, with the readback of state, metrics and status
//! (`with_readback`) or without (`device_only`: the host waits for the device, reads
//! nothing). Controller every step, RK4 and Euler, every drone flying a 1 m step.
//!
//! `cargo bench --bench gpu` (throughput in drone-steps per second). Without a GPU
//! adapter (or lavapipe) it prints why and measures nothing.

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use quadbatch::gpu::GpuContext;
use quadbatch::{BackendKind, InitialState, Integrator, Setpoint, Sim, SimConfig};
use std::sync::Arc;

fn sim(ctx: &Arc<GpuContext>, n: usize, integrator: Integrator) -> Sim {
    Sim::builder(n)
        .initial(InitialState::at([0.0, 0.0, 0.0]))
        .setpoints(Setpoint::at([1.0, 0.0, 1.0], 0.5))
        .config(SimConfig { integrator, ..SimConfig::default() })
        .backend(BackendKind::Gpu)
        .gpu_context(ctx.clone())
        .build()
        .expect("valid batch")
}

fn gpu(c: &mut Criterion) {
    let ctx = match GpuContext::new() {
        Ok(ctx) => Arc::new(ctx),
        Err(e) => {
            println!("skipping the GPU benches: {e}");
            return;
        }
    };
    println!("GPU benches on {}", ctx.adapter_name());
    let mut group = c.benchmark_group("gpu_step");
    group.sample_size(10);
    for integrator in [Integrator::Rk4, Integrator::Euler] {
        for (n, k) in [(1024usize, 1000u32), (65_536, 100)] {
            let mut s = sim(&ctx, n, integrator);
            group.throughput(Throughput::Elements(n as u64 * k as u64));
            let id = format!("{}/K={k}", integrator.name());
            group.bench_with_input(BenchmarkId::new(format!("{id}/with_readback"), n), &k, |b, &k| {
                b.iter(|| s.step(k).expect("step"))
            });
            group.bench_with_input(BenchmarkId::new(format!("{id}/device_only"), n), &k, |b, &k| {
                b.iter(|| {
                    s.step_on_device(k).expect("step");
                    ctx.wait().expect("wait");
                })
            });
        }
    }
    group.finish();
}

criterion_group!(benches, gpu);
criterion_main!(benches);
