//! Errors of the GPU backend: no adapter, a device that cannot run the step, and a
//! device lost in the middle of a run (host state intact); and a device handed in by the
//! embedding program.

use super::scenario::Scenario;
use quadbatch::gpu::{wgpu, GpuContext};
use quadbatch::{BackendKind, Error, Integrator, Preset};
use std::sync::Arc;

fn scenario() -> Scenario {
    Scenario {
        preset: Preset::Crazyflie,
        integrator: Integrator::SemiImplicitEuler,
        drones: 256,
        steps: 300,
        ctrl_decimation: 1,
        seed: 3,
    }
}

/// An adapter and a device of our own (not the shared test context), with `limits`.
fn own_device(
    limits: impl FnOnce(&wgpu::Adapter) -> wgpu::Limits,
) -> Option<(wgpu::Device, wgpu::Queue, wgpu::AdapterInfo)> {
    let instance = wgpu::Instance::new(wgpu::InstanceDescriptor::new_without_display_handle_from_env());
    let adapter = match pollster::block_on(instance.request_adapter(&wgpu::RequestAdapterOptions::default())) {
        Ok(a) => a,
        Err(e) => {
            super::skip_or_fail(&e.to_string());
            return None;
        }
    };
    let desc = wgpu::DeviceDescriptor { required_limits: limits(&adapter), ..Default::default() };
    let (device, queue) = pollster::block_on(adapter.request_device(&desc)).expect("device");
    Some((device, queue, adapter.get_info()))
}

#[test]
fn no_adapter_is_an_error_that_says_so() {
    // Runs without a GPU: no backend means no adapter.
    let err = GpuContext::with_backends(wgpu::Backends::empty()).expect_err("no backends, no adapter");
    match &err {
        Error::Backend { backend, message } => {
            assert_eq!(backend, "gpu");
            assert!(message.contains("no GPU adapter"), "{message}");
        }
        other => panic!("expected a backend error, got {other:?}"),
    }
}

#[test]
fn a_device_too_small_for_the_step_is_refused_by_name() {
    if super::context().is_none() {
        return;
    }
    // WebGL2-class limits: 0 storage buffers per stage (the step needs 8).
    let Some((device, queue, info)) =
        own_device(|a| wgpu::Limits::downlevel_webgl2_defaults().using_resolution(a.limits()))
    else {
        return;
    };
    let err = GpuContext::from_device(device, queue, info).expect_err("too few storage buffers");
    let msg = err.to_string();
    assert!(msg.contains("storage buffers"), "{msg}");
}

#[test]
fn a_handed_in_device_runs_the_batch() {
    let Some(shared) = super::context() else { return };
    let Some((device, queue, info)) = own_device(|a| a.limits()) else { return };
    let ctx = Arc::new(GpuContext::from_device(device, queue, info).expect("context"));
    let s = scenario();
    let mine = s.run(s.builder(), BackendKind::Gpu, Some(&ctx));
    let theirs = s.run(s.builder(), BackendKind::Gpu, Some(&shared));
    // Same driver, same program: the same bits.
    assert_eq!(mine.state(), theirs.state());
    assert_eq!(mine.metrics(), theirs.metrics());
}

/// A device requested with wgpu's default limits (8 storage buffers per stage, the
/// WebGPU default) runs the step, trajectories and random disturbances included.
#[test]
fn a_device_with_default_limits_runs_trajectories_and_gusts() {
    let Some(shared) = super::context() else { return };
    let Some((device, queue, info)) = own_device(|_| wgpu::Limits::default()) else { return };
    let ctx = Arc::new(GpuContext::from_device(device, queue, info).expect("default limits suffice"));
    let config = quadbatch::SimConfig {
        disturbance: quadbatch::RandomDisturbance {
            seed: 9,
            gust_std: [3e-3; 3],
            gust_tau: 0.2,
            impulse_rate: 5.0,
            impulse_force_std: 1e-3,
            impulse_torque_std: 1e-6,
        },
        ..quadbatch::SimConfig::default()
    };
    let builder = crate::common::randomized(Preset::Crazyflie, 256, 4)
        .trajectories(super::trajectory::per_drone(256))
        .config(config);
    let run = |c: &Arc<GpuContext>| {
        let mut sim = builder.clone().backend(BackendKind::Gpu).gpu_context(c.clone()).build().expect("build");
        sim.step(400).expect("step");
        sim
    };
    let (mine, theirs) = (run(&ctx), run(&shared));
    assert_eq!(mine.state(), theirs.state());
    assert_eq!(mine.metrics(), theirs.metrics());
}

#[test]
fn device_lost_mid_run_is_an_error_and_the_host_state_stays() {
    if super::context().is_none() {
        return;
    }
    // A context of its own: destroying the shared device would break the other tests.
    let ctx = Arc::new(GpuContext::new().expect("context"));
    let s = scenario();
    let mut sim = s.builder().backend(BackendKind::Gpu).gpu_context(ctx.clone()).build().expect("build");
    sim.step(50).expect("step");
    sim.step_on_device(25).expect("device-only step");
    let (state, metrics, status) = (sim.state().clone(), sim.metrics().clone(), sim.status_codes().to_vec());

    ctx.device().destroy();
    let err = sim.step(10).expect_err("a destroyed device cannot step");
    println!("error after destroying the device: {err}");
    assert!(matches!(&err, Error::Backend { backend, .. } if backend == "gpu"), "{err:?}");
    // The host keeps its last readback (50 steps), and the step counter matches it.
    assert_eq!(sim.state(), &state);
    assert_eq!(sim.metrics(), &metrics);
    assert_eq!(sim.status_codes(), &status[..]);
    assert_eq!(sim.steps_taken(), 50);
    // Still an error, not a panic, on every later call; the host is current, so a sync
    // has nothing to do and changes nothing.
    assert!(sim.step(1).is_err());
    sim.sync().expect("nothing to read back");
    assert_eq!(sim.state(), &state);
}
