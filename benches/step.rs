//! Criterion benchmarks of the CPU backend's step: controller every step, rotor lag and
//! metrics on, every drone flying a 1 m step.
//!
//! `cargo bench --bench step` (throughput is reported in drone-steps per second).

use criterion::{criterion_group, criterion_main, BenchmarkId, Criterion, Throughput};
use quadbatch::{InitialState, Integrator, Setpoint, Sim, SimConfig};

fn sim(n: usize, integrator: Integrator) -> Sim {
    Sim::builder(n)
        .initial(InitialState::at([0.0, 0.0, 0.0]))
        .setpoints(Setpoint::at([1.0, 0.0, 1.0], 0.5))
        .config(SimConfig { integrator, ..SimConfig::default() })
        .build()
        .expect("valid batch")
}

fn step(c: &mut Criterion) {
    let mut group = c.benchmark_group("cpu_step");
    group.sample_size(10);
    for integrator in [Integrator::Rk4, Integrator::Euler] {
        for &n in &[1usize, 1024, 65_536, 1_048_576] {
            // Keep each sample near 10–100 ms whatever the batch size.
            let steps: u32 = match n {
                1 => 1000,
                1024 => 200,
                65_536 => 50,
                _ => 10,
            };
            let mut s = sim(n, integrator);
            group.throughput(Throughput::Elements(n as u64 * steps as u64));
            group.bench_with_input(BenchmarkId::new(integrator.name(), n), &steps, |b, &steps| {
                b.iter(|| s.step(steps).expect("step"))
            });
        }
    }
    // Lockstep: one step per call, as a learning loop reading every observation runs.
    let mut s = sim(65_536, Integrator::Rk4);
    group.throughput(Throughput::Elements(65_536));
    group.bench_function("rk4_lockstep/65536", |b| b.iter(|| s.step(1).expect("step")));
    group.finish();
}

criterion_group!(benches, step);
criterion_main!(benches);
