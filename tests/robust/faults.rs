//! A GPU lost in the middle of a sweep: the completed batches are kept, and the rest of
//! the sweep runs on the CPU (`auto`) or the run stops, partial, with the error (`gpu`).

use quadbatch::gpu::GpuContext;
use quadbatch::sweep::{self, RunOptions, SweepSpec};
use quadbatch::BackendKind;
use std::sync::atomic::AtomicBool;
use std::sync::Arc;

const SPEC: &str = r#"
seed = 3
[sim]
duration = 0.5
[sweep]
repetitions = 4
[sweep.gains.kp_pos_z]
values = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0]
[randomize]
mass = 0.1
"#;

/// Runs the spec on `backend` with a context of its own (destroying the shared device
/// would break the other tests), destroying the device once `lose_after` drones are done.
fn run(backend: BackendKind, lose_after: Option<u64>) -> sweep::SweepOutcome {
    let spec = SweepSpec::from_toml(SPEC, "faults.toml".as_ref()).unwrap();
    let ctx = Arc::new(GpuContext::new().expect("context"));
    let opts = RunOptions {
        backend: Some(backend),
        max_batch: 8,
        gpu_context: Some(ctx.clone()),
        steps_per_call: 50,
        ..RunOptions::default()
    };
    let mut lost = false;
    sweep::run(&spec, &opts, &AtomicBool::new(false), |p| {
        if !lost && lose_after.is_some_and(|n| p.drones_done >= n) {
            ctx.device().destroy();
            lost = true;
        }
    })
    .expect("a lost device is not an error of the run")
}

#[test]
fn a_device_lost_mid_sweep_keeps_the_done_batches() {
    if crate::gpu::context().is_none() {
        return;
    }
    let t0 = std::time::Instant::now();
    let gpu = run(BackendKind::Gpu, None);
    let cpu = run(BackendKind::Cpu, None);
    assert_eq!(gpu.rows.len(), 6);
    assert!(!gpu.info.partial && gpu.info.stopped_by.is_none());

    // --backend gpu: stops after the first batch (2 gain sets), partial, with the error.
    let stopped = run(BackendKind::Gpu, Some(8));
    assert!(stopped.info.partial, "{:?}", stopped.info);
    let why = stopped.info.stopped_by.as_deref().expect("the error is kept");
    assert!(why.contains("GPU fault") && why.contains("[2, 4)"), "{why}");
    assert_eq!(stopped.rows.len(), 2);
    assert_eq!(stopped.info.gain_sets_done, 2);
    assert_eq!(stopped.rows[..], gpu.rows[..2], "the batch done before the fault is kept as it was");

    // --backend auto: the rest runs on the CPU; every row is there, the first batch's
    // from the GPU, the others the CPU's bit for bit.
    let finished = run(BackendKind::Auto, Some(8));
    assert!(!finished.info.partial, "{:?}", finished.info);
    assert_eq!(finished.rows.len(), 6);
    assert_eq!(finished.rows[..2], gpu.rows[..2]);
    assert_eq!(finished.rows[2..], cpu.rows[2..]);
    assert!(
        finished.info.notes.iter().any(|n| n.contains("GPU fault") && n.contains("ran on the CPU")),
        "{:?}",
        finished.info
    );
    assert_eq!(finished.info.backend, "gpu+cpu");
    println!("device loss: {:.2} s", t0.elapsed().as_secs_f64());
}
