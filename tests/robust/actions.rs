//! Random action arrays (NaN, ±inf, huge, denormal, wrong length) through
//! `Sim::set_rotor_thrusts` and `Sim::set_setpoints`, on the CPU and the GPU: each call
//! is a typed error (and changes nothing) or is taken, and then the drones it touched
//! are flagged or finite while every other drone is bit-identical to a clean run.

use super::{no_panic, seed, Rng};
use quadbatch::{BackendKind, ControllerKind, Error, PerDrone, Setpoint, Sim, SimBuilder, SimConfig, Status};

const N: usize = 24;
const HOVER: f32 = 0.027 * 9.81 / 4.0;

/// A value for an action: often bad.
fn bad(rng: &mut Rng, good: f32) -> f32 {
    *rng.pick(&[
        f32::NAN,
        f32::INFINITY,
        f32::NEG_INFINITY,
        f32::MAX,
        -f32::MAX,
        1e30,
        -1e30,
        1e-45,
        -1e-45,
        f32::MIN_POSITIVE / 8.0,
        0.0,
        -0.0,
        good * 1e6,
        good,
    ])
}

fn builder(controller: ControllerKind) -> SimBuilder {
    let config = SimConfig { controller, ..SimConfig::default() };
    crate::common::randomized(quadbatch::Preset::Crazyflie, N, 11).config(config)
}

/// The bits of drone `i`'s state, metrics and status.
fn bits(sim: &Sim, i: usize) -> Vec<u32> {
    let mut v: Vec<u32> = sim.state().components().iter().map(|(_, c)| c[i].to_bits()).collect();
    v.extend(sim.metrics().components().iter().map(|(_, c)| c[i].to_bits()));
    v.push(sim.status_codes()[i]);
    v
}

/// Drone `i` is flagged, or its state is finite.
fn flagged_or_finite(sim: &Sim, i: usize) -> bool {
    sim.status(i) != Status::Running || sim.state().components().iter().all(|(_, c)| c[i].is_finite())
}

/// Runs `cases` random cases on `backend`; `act(sim, rng, victims, clean)` applies one
/// round of (possibly bad) actions to the dirty sim and returns whether it was taken.
fn drive(
    backend: BackendKind,
    gpu: Option<std::sync::Arc<quadbatch::gpu::GpuContext>>,
    test: &str,
    seed: u64,
    cases: usize,
    controller: ControllerKind,
    mut act: impl FnMut(&mut Sim, &mut Sim, &mut Rng, &[usize]) -> Result<(), Error>,
) -> (usize, usize) {
    let mut rng = Rng::new(seed);
    let (mut taken, mut refused) = (0, 0);
    for case in 0..cases {
        let make = || {
            let mut b = builder(controller).backend(backend);
            if let Some(c) = &gpu {
                b = b.gpu_context(c.clone());
            }
            b.build().expect("build")
        };
        let (mut clean, mut dirty) = (make(), make());
        let victims: Vec<usize> = (0..1 + rng.below(3)).map(|_| rng.below(N)).collect();
        no_panic(
            test,
            seed,
            case,
            || format!("victims {victims:?}"),
            || {
                for _round in 0..3 {
                    match act(&mut clean, &mut dirty, &mut rng, &victims) {
                        Ok(()) => taken += 1,
                        Err(e) => {
                            assert!(matches!(e, Error::InvalidValue { .. } | Error::Length { .. }), "{e:?}");
                            refused += 1;
                        }
                    }
                    clean.step(15).expect("clean step");
                    dirty.step(15).expect("dirty step");
                }
                for i in 0..N {
                    if victims.contains(&i) {
                        assert!(flagged_or_finite(&dirty, i), "{test}: drone {i} runs with a non-finite state");
                    } else {
                        assert_eq!(
                            bits(&dirty, i),
                            bits(&clean, i),
                            "{test}: neighbour {i} changed (victims {victims:?})"
                        );
                    }
                }
            },
        );
    }
    (taken, refused)
}

fn thrusts_case(clean: &mut Sim, dirty: &mut Sim, rng: &mut Rng, victims: &[usize]) -> Result<(), Error> {
    let good: Vec<f32> = (0..4 * N).map(|k| HOVER * (1.0 + 0.01 * (k % 7) as f32)).collect();
    clean.set_rotor_thrusts(&good).expect("clean actions");
    let mut actions = good.clone();
    if rng.chance(0.1) {
        // A wrong length: refused, nothing changes.
        let len = *rng.pick(&[0, 1, 4 * N - 1, 4 * N + 1, 8 * N]);
        let e = dirty.set_rotor_thrusts(&vec![HOVER; len]).unwrap_err();
        assert!(matches!(e, Error::Length { got, .. } if got == len), "{e:?}");
        dirty.set_rotor_thrusts(&good).expect("good actions");
        return Err(e);
    }
    for &v in victims {
        for r in 0..4 {
            if rng.chance(0.6) {
                actions[4 * v + r] = bad(rng, HOVER);
            }
        }
    }
    match dirty.set_rotor_thrusts(&actions) {
        Ok(()) => Ok(()),
        Err(e) => {
            // Refused as a whole: the drones keep flying the clean actions.
            dirty.set_rotor_thrusts(&good).expect("good actions");
            Err(e)
        }
    }
}

fn setpoints_case(clean: &mut Sim, dirty: &mut Sim, rng: &mut Rng, victims: &[usize]) -> Result<(), Error> {
    let good: Vec<Setpoint> = (0..N).map(|i| Setpoint::at([0.1 * (i % 5) as f32, 0.0, 1.0], 0.1)).collect();
    clean.set_setpoints(PerDrone::each(good.clone())).expect("clean setpoints");
    if rng.chance(0.1) {
        let len = *rng.pick(&[2, N - 1, N + 1]);
        let e = dirty.set_setpoints(PerDrone::each(vec![good[0]; len])).unwrap_err();
        assert!(matches!(e, Error::PerDroneLength { .. }), "{e:?}");
        dirty.set_setpoints(PerDrone::each(good)).expect("good setpoints");
        return Err(Error::Length { field: "setpoints".into(), got: len, expected: N });
    }
    let mut sp = good.clone();
    for &v in victims {
        let s = &mut sp[v];
        let k = rng.below(3);
        match rng.below(4) {
            0 => s.position[k] = bad(rng, 1.0),
            1 => s.velocity[k] = bad(rng, 0.0),
            2 => s.acceleration[k] = bad(rng, 0.0),
            _ => s.yaw = bad(rng, 0.1),
        }
    }
    match dirty.set_setpoints(PerDrone::each(sp)) {
        Ok(()) => Ok(()),
        Err(e) => {
            dirty.set_setpoints(PerDrone::each(good)).expect("good setpoints");
            Err(e)
        }
    }
}

#[test]
fn random_actions_on_the_cpu_are_refused_or_contained() {
    let seed = seed(0x5eed_0002);
    let t0 = std::time::Instant::now();
    let (a, b) = drive(BackendKind::Cpu, None, "cpu thrusts", seed, 150, ControllerKind::Direct, thrusts_case);
    let (c, d) = drive(BackendKind::Cpu, None, "cpu setpoints", seed, 150, ControllerKind::Cascaded, setpoints_case);
    println!(
        "cpu actions: thrusts {a} taken / {b} refused, setpoints {c} / {d} in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(a > 50 && b > 50 && c > 50 && d > 50);
}

#[test]
fn random_actions_on_the_gpu_are_refused_or_contained() {
    let Some(ctx) = crate::gpu::context() else { return };
    let seed = seed(0x5eed_0003);
    let t0 = std::time::Instant::now();
    let g = Some(ctx);
    let (a, b) = drive(BackendKind::Gpu, g.clone(), "gpu thrusts", seed, 25, ControllerKind::Direct, thrusts_case);
    let (c, d) = drive(BackendKind::Gpu, g, "gpu setpoints", seed, 25, ControllerKind::Cascaded, setpoints_case);
    println!(
        "gpu actions: thrusts {a} taken / {b} refused, setpoints {c} / {d} in {:.2} s",
        t0.elapsed().as_secs_f64()
    );
    assert!(a > 5 && b > 5 && c > 5 && d > 5);
}
