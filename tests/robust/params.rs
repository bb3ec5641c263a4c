//! Random per-drone parameters at the edges of validity (tiny and huge mass and inertia,
//! zero and inverted thrust limits, extreme rotor time constants, huge drag), for the
//! quadrotor and the planar drone: the build is a typed error naming the field, or the
//! batch runs, every drone flagged or finite, and the run's summary has no NaN.

use super::{no_panic, seed, Rng};
use quadbatch::planar::{PlanarParams, PlanarPreset};
use quadbatch::scenario::RunSummary;
use quadbatch::{Error, PerDrone, PlanarSim, Preset, QuadParams, Sim, Status};
use std::path::PathBuf;

const N: usize = 16;

/// A scale for a parameter: mostly near 1, often at an extreme.
fn edge(rng: &mut Rng, value: f32) -> f32 {
    match rng.below(12) {
        0 => 0.0,
        1 => -value,
        2 => value * 1e-30,
        3 => value * 1e30,
        4 => f32::MIN_POSITIVE / 4.0,
        5 => f32::MAX,
        6 => value * 1e-6,
        7 => value * 1e6,
        8 => f32::NAN,
        _ => value * (0.5 + rng.unit() as f32),
    }
}

fn quad_params(rng: &mut Rng) -> QuadParams {
    let mut p = Preset::Crazyflie.params();
    for _ in 0..1 + rng.below(3) {
        match rng.below(7) {
            0 => p.mass = edge(rng, p.mass),
            1 => p.inertia[rng.below(3)] = edge(rng, p.inertia[0]),
            2 => p.thrust_min = edge(rng, p.thrust_max * 0.5),
            3 => p.thrust_max = edge(rng, p.thrust_max),
            4 => p.tau_up = edge(rng, p.tau_up.max(0.01)),
            5 => p.tau_down = edge(rng, p.tau_down.max(0.01)),
            _ => p.drag[rng.below(3)] = edge(rng, 0.01),
        }
    }
    p
}

fn planar_params(rng: &mut Rng) -> PlanarParams {
    let mut p = PlanarPreset::Crazyflie.params();
    for _ in 0..1 + rng.below(3) {
        match rng.below(7) {
            0 => p.mass = edge(rng, p.mass),
            1 => p.inertia = edge(rng, p.inertia),
            2 => p.thrust_min = edge(rng, p.thrust_max * 0.5),
            3 => p.thrust_max = edge(rng, p.thrust_max),
            4 => p.tau_up = edge(rng, p.tau_up.max(0.01)),
            5 => p.tau_down = edge(rng, p.tau_down.max(0.01)),
            _ => p.arm = edge(rng, p.arm),
        }
    }
    p
}

/// The summary's statistics are numbers (over the drones that ran to the end).
fn check_summary(s: &RunSummary) {
    let p = [&s.rms_position_error_percentiles_m, &s.final_position_error_percentiles_m, &s.settle_time_percentiles_s];
    for x in p.iter().flat_map(|p| [p.p50, p.p90, p.p99, p.max]).chain([s.rms_position_error_m]) {
        assert!(x.is_finite(), "a non-finite statistic: {s:?}");
    }
    assert_eq!(s.drones, N);
}

fn typed(e: &Error) {
    assert!(
        matches!(e, Error::InvalidValue { .. } | Error::SingularMixer { .. } | Error::Design { .. }),
        "not a typed parameter error: {e:?}"
    );
    assert!(e.to_string().contains("params"), "the error names the field: {e}");
}

#[test]
fn edge_parameters_are_refused_or_flagged_never_nan() {
    let seed = seed(0x5eed_0004);
    let mut rng = Rng::new(seed);
    let t0 = std::time::Instant::now();
    let (mut refused, mut ran, mut flagged) = (0, 0, 0);
    let mut quad_ran = 0;
    for case in 0..300 {
        let planar = case % 3 == 2;
        // A few drones get edge parameters; the rest are nominal.
        let edged: Vec<usize> = (0..1 + rng.below(4)).map(|_| rng.below(N)).collect();
        if planar {
            let params: Vec<PlanarParams> = (0..N)
                .map(|i| if edged.contains(&i) { planar_params(&mut rng) } else { PlanarPreset::Crazyflie.params() })
                .collect();
            let describe = || format!("planar params {params:?}");
            no_panic("edge params", seed, case, describe, || {
                match PlanarSim::builder(N).params(PerDrone::each(params.clone())).build() {
                    Err(e) => {
                        typed(&e);
                        refused += 1;
                    }
                    Ok(mut sim) => {
                        sim.step(200).expect("step");
                        ran += 1;
                        for i in 0..N {
                            let finite = sim.state().components().iter().all(|(_, c)| c[i].is_finite());
                            assert!(sim.status(i) != Status::Running || finite, "drone {i} runs non-finite");
                            flagged += (sim.status(i) != Status::Running) as usize;
                        }
                        check_summary(&RunSummary::new(PathBuf::from("edge"), &sim, 1.0));
                    }
                }
            });
        } else {
            let params: Vec<QuadParams> = (0..N)
                .map(|i| if edged.contains(&i) { quad_params(&mut rng) } else { Preset::Crazyflie.params() })
                .collect();
            let describe = || format!("quadrotor params {params:?}");
            no_panic("edge params", seed, case, describe, || {
                match Sim::builder(N).params(PerDrone::each(params.clone())).build() {
                    Err(e) => {
                        typed(&e);
                        refused += 1;
                    }
                    Ok(mut sim) => {
                        sim.step(200).expect("step");
                        ran += 1;
                        quad_ran += 1;
                        for i in 0..N {
                            let finite = sim.state().components().iter().all(|(_, c)| c[i].is_finite());
                            assert!(sim.status(i) != Status::Running || finite, "drone {i} runs non-finite");
                            flagged += (sim.status(i) != Status::Running) as usize;
                        }
                        check_summary(&RunSummary::new(PathBuf::from("edge"), &sim, 1.0));
                    }
                }
            });
        }
    }
    println!(
        "edge params: {refused} refused, {ran} ran ({quad_ran} quadrotor; {flagged} drones flagged) in {:.2} s (seed {seed})",
        t0.elapsed().as_secs_f64()
    );
    assert!(refused > 30 && ran > 30, "both outcomes exercised: {refused} refused, {ran} ran");
}
