//! A learning loop on the GPU backend: one step per call, new actions (or setpoints)
//! before each, observations read back after each. Only the changed arrays are uploaded
//! (rotor commands, references); the device copy must still agree with the CPU's.

use super::context;
use super::parity::compare_sims;
use quadbatch::{BackendKind, ControllerKind, PerDrone, PlanarSim, Preset, Setpoint, Sim, SimConfig};

#[test]
fn lockstep_actions_and_setpoints_match_the_cpu() {
    let Some(ctx) = context() else { return };
    let n = 300;
    let hover = Preset::Crazyflie.params().hover_thrust_per_rotor();
    let actions = |round: u32| -> Vec<f32> {
        (0..4 * n)
            .map(|k| hover * quadbatch::rng::uniform_range(5, (k / 4) as u32, round, (k % 4) as u32, 0.98, 1.02))
            .collect()
    };
    let direct = SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() };
    let run = |backend: BackendKind, config: SimConfig| {
        let mut b = Sim::builder(n).config(config).backend(backend);
        if backend == BackendKind::Gpu {
            b = b.gpu_context(ctx.clone());
        }
        b.build().expect("build")
    };
    let (mut cpu, mut gpu) = (run(BackendKind::Cpu, direct), run(BackendKind::Gpu, direct));
    for round in 0..60 {
        for sim in [&mut cpu, &mut gpu] {
            sim.set_rotor_thrusts(&actions(round)).expect("actions");
            if round % 2 == 0 {
                sim.step(1).expect("step");
            } else {
                sim.step_on_device(1).expect("step");
                sim.sync().expect("sync");
            }
        }
        assert_eq!(gpu.state().rotor_cmd, cpu.state().rotor_cmd, "round {round}");
    }
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "direct lockstep: GPU differs from CPU:\n{}", report.failures.join("\n"));
    assert!((0..n).all(|i| cpu.state().omega.iter().any(|w| w[i].abs() > 1e-4)), "the actions did nothing");

    // Setpoints moved between single steps under the cascaded controller.
    let (mut cpu, mut gpu) = (run(BackendKind::Cpu, SimConfig::default()), run(BackendKind::Gpu, SimConfig::default()));
    for round in 0..40 {
        let sp: Vec<Setpoint> =
            (0..n).map(|i| Setpoint::at([0.01 * round as f32, 0.001 * i as f32, 1.0], 0.0)).collect();
        for sim in [&mut cpu, &mut gpu] {
            sim.set_setpoints(PerDrone::each(sp.clone())).expect("setpoints");
            sim.step(1).expect("step");
        }
    }
    let report = compare_sims(&gpu, &cpu);
    assert!(report.failures.is_empty(), "setpoint lockstep: GPU differs from CPU:\n{}", report.failures.join("\n"));
    assert!(cpu.state().pos[0].iter().all(|&x| x > 1e-5), "the setpoints did nothing");
}

#[test]
fn planar_lockstep_actions_match_the_cpu() {
    let Some(ctx) = context() else { return };
    let n = 200;
    let direct = SimConfig { controller: ControllerKind::Direct, ..SimConfig::default() };
    let run = |backend: BackendKind| {
        let mut b = PlanarSim::builder(n).config(direct).backend(backend);
        if backend == BackendKind::Gpu {
            b = b.gpu_context(ctx.clone());
        }
        b.build().expect("build")
    };
    let (mut cpu, mut gpu) = (run(BackendKind::Cpu), run(BackendKind::Gpu));
    let hover = cpu.state().thrust[0][0];
    for round in 0..50 {
        let t: Vec<f32> = (0..2 * n)
            .map(|k| hover * quadbatch::rng::uniform_range(9, (k / 2) as u32, round, (k % 2) as u32, 0.97, 1.03))
            .collect();
        for sim in [&mut cpu, &mut gpu] {
            sim.set_rotor_thrusts(&t).expect("actions");
            sim.step(1).expect("step");
        }
        assert_eq!(gpu.state().thrust_cmd, cpu.state().thrust_cmd, "round {round}");
    }
    let tol = 1e-5;
    for (c, g) in cpu.state().theta[0].iter().zip(&gpu.state().theta[0]) {
        assert!((c - g).abs() < tol, "theta {c} vs {g}");
    }
    assert!(cpu.state().theta[0].iter().any(|t| t.abs() > 1e-4), "the actions did nothing");
}
