//! The CPU backend gives identical bits whatever the thread count, the lane count, the
//! FMA instruction set it dispatches to (AVX2 or AVX-512), and however the steps are
//! grouped into calls; the baseline level, which rounds products and sums apart, stays
//! within named tolerances of the FMA levels.

use crate::common::planar_batch;
use crate::common::randomized;
use quadbatch::batch::{ControllerKind, PerDrone, RandomDisturbance};
use quadbatch::control::Reference;
use quadbatch::cpu::{CpuBackend, SimdLevel};
use quadbatch::trajectory::Trajectory;
use quadbatch::{Disturbance, Integrator, Preset, QuadParams, Sim, SimConfig};

/// Every bit of state, metrics and status.
fn fingerprint(sim: &Sim) -> Vec<u32> {
    let mut out = Vec::new();
    for (_, v) in sim.state().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    for (_, v) in sim.metrics().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    out.extend_from_slice(sim.status_codes());
    out
}

/// Every instruction set this processor runs.
fn supported_levels() -> Vec<SimdLevel> {
    [SimdLevel::Avx512, SimdLevel::Avx2, SimdLevel::Portable].into_iter().filter(|l| l.is_supported()).collect()
}

/// The supported levels that fuse multiply-adds (AVX2 and AVX-512): bit-identical to
/// each other.
fn fma_levels() -> Vec<SimdLevel> {
    supported_levels().into_iter().filter(|&l| l != SimdLevel::Portable).collect()
}

/// How far a quadrotor batch's state and metrics on the baseline level (a product and a
/// sum where the FMA levels fuse them) may lie from the FMA levels' after a few hundred
/// closed-loop steps, as `|a − b| ≤ UNFUSED_ABS + UNFUSED_REL · max(|a|, |b|)`: the
/// rounding differences (one unit in the last place per operation) that the stable
/// closed loop keeps from growing, with margin. Statuses must be equal.
const UNFUSED_ABS: f32 = 5e-5;
/// See [`UNFUSED_ABS`].
const UNFUSED_REL: f32 = 1e-4;

/// Checks a baseline-level [`fingerprint`] of `drones` drones against an FMA level's
/// within [`UNFUSED_ABS`] and [`UNFUSED_REL`] (statuses, the last `drones` words,
/// exactly), and that the two differ at all (else the baseline would not be unfused).
fn assert_close_to_fused(fused: &[u32], unfused: &[u32], drones: usize, what: &str) {
    assert_eq!(fused.len(), unfused.len(), "{what}");
    let split = fused.len() - drones;
    assert_eq!(&fused[split..], &unfused[split..], "{what}: statuses differ");
    let mut worst = (0.0f32, 0usize);
    for (i, (&a, &b)) in fused[..split].iter().zip(&unfused[..split]).enumerate() {
        let (a, b) = (f32::from_bits(a), f32::from_bits(b));
        let excess = (a - b).abs() / (UNFUSED_ABS + UNFUSED_REL * a.abs().max(b.abs()));
        assert!(excess <= 1.0, "{what}: word {i} is {a} fused, {b} unfused");
        if excess > worst.0 {
            worst = (excess, i);
        }
    }
    eprintln!("{what}: largest unfused difference {:.3} of the tolerance (word {})", worst.0, worst.1);
    assert!(fused != unfused, "{what}: the baseline level computed the FMA levels' bits");
}

/// Gusts and impulses on every axis: noise drawn per drone and step.
fn gusts_and_impulses() -> RandomDisturbance {
    RandomDisturbance {
        seed: 9,
        gust_std: [0.01, 0.01, 0.005],
        gust_tau: 0.3,
        impulse_rate: 5.0,
        impulse_force_std: 1e-3,
        impulse_torque_std: 1e-6,
    }
}

fn run(threads: usize, simd: SimdLevel, integrator: Integrator, calls: &[u32]) -> Vec<u32> {
    let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
    pool.install(|| {
        // 1003 drones: not a multiple of any lane count (32, 16, 8, 4) nor of the 256-drone
        // chunks.
        let mut sim = randomized(Preset::Crazyflie, 1003, 42)
            .config(SimConfig { integrator, ctrl_decimation: 2, ..SimConfig::default() })
            .cpu_backend(CpuBackend::with_simd(simd))
            .build()
            .unwrap();
        for &k in calls {
            sim.step(k).unwrap();
        }
        fingerprint(&sim)
    })
}

#[test]
fn identical_bits_at_1_and_2_threads() {
    // One call of 300 steps (the pool's threads split it) and calls of 50 (short enough
    // that the calling thread starts on them and a pool thread joins it).
    for integrator in Integrator::ALL {
        for calls in [&[300][..], &[50; 6]] {
            let one = run(1, SimdLevel::detect(), integrator, calls);
            let two = run(2, SimdLevel::detect(), integrator, calls);
            assert!(one == two, "{integrator:?}, calls {calls:?}: 1 and 2 threads differ");
        }
    }
}

#[test]
fn identical_bits_on_every_fma_instruction_set_and_close_on_the_baseline() {
    let levels = fma_levels();
    eprintln!("comparing instruction sets: {levels:?} and the baseline");
    let unfused = run(2, SimdLevel::Portable, Integrator::Rk4, &[300]);
    let Some(&first) = levels.first() else {
        eprintln!("skipped the FMA comparison: this processor has no AVX2 and FMA");
        return;
    };
    let reference = run(2, first, Integrator::Rk4, &[300]);
    for &level in &levels[1..] {
        assert!(run(2, level, Integrator::Rk4, &[300]) == reference, "{level:?} differs from {first:?}");
    }
    assert_close_to_fused(&reference, &unfused, 1003, "baseline against FMA, RK4");
}

/// The instruction sets step different lane counts (32, 16 or 4 drones per group), so
/// everything laid out or drawn per group must give each drone the same bits: per-drone
/// trajectories (segment cursors per lane), gusts and impulses (keys per lane), per-drone
/// LQR gains and the planar drone's step, with a short tail group on every lane count.
#[test]
fn identical_bits_on_every_instruction_set_with_trajectories_noise_and_both_vehicles() {
    let levels = supported_levels();
    let n = 1003;
    let disturbance = gusts_and_impulses();
    let figure8 = |i: usize, z: f64| {
        Trajectory::figure8([0.1 * (i % 5) as f64, 0.0, z], 1.0, 0.5, 3.0 + 0.25 * (i % 7) as f64, 1).unwrap()
    };
    let calls = [1u32, 149, 150];
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let quad = |simd: SimdLevel, controller: ControllerKind, integrator: Integrator| {
        pool.install(|| {
            let config = SimConfig { integrator, controller, disturbance, ctrl_decimation: 2, ..SimConfig::default() };
            let mut sim = randomized(Preset::Crazyflie, n, 7)
                .config(config)
                .trajectories(PerDrone::each((0..n).map(|i| figure8(i, 1.0)).collect()))
                .cpu_backend(CpuBackend::with_simd(simd))
                .build()
                .unwrap();
            for k in calls {
                sim.step(k).unwrap();
            }
            fingerprint(&sim)
        })
    };
    let planar = |simd: SimdLevel| {
        pool.install(|| {
            let config = SimConfig { integrator: Integrator::Rk4, disturbance, ..SimConfig::default() };
            let mut sim = planar_batch::randomized(n, 3)
                .config(config)
                .trajectories(PerDrone::each((0..n).map(|i| figure8(i, 0.0)).collect()))
                .cpu_backend(CpuBackend::with_simd(simd))
                .build()
                .unwrap();
            for k in calls {
                sim.step(k).unwrap();
            }
            planar_batch::all_bits(&sim)
        })
    };
    eprintln!("comparing instruction sets: {levels:?}");
    for (controller, integrator) in
        [(ControllerKind::Cascaded, Integrator::Rk4), (ControllerKind::Lqr, Integrator::Euler)]
    {
        let unfused = quad(SimdLevel::Portable, controller, integrator);
        let fused: Vec<_> =
            fma_levels().into_iter().map(|level| (level, quad(level, controller, integrator))).collect();
        for (level, bits) in &fused {
            assert!(*bits == fused[0].1, "{controller:?}, {integrator:?}: {level:?} differs from {:?}", fused[0].0);
        }
        if let Some((_, bits)) = fused.first() {
            assert_close_to_fused(bits, &unfused, n, &format!("{controller:?}, {integrator:?}: baseline against FMA"));
        }
    }
    // The planar step has no fused operations: every level computes the same bits.
    let reference = planar(SimdLevel::Portable);
    for &level in &levels {
        assert!(planar(level) == reference, "planar: {level:?} differs from the portable build");
    }
}

/// A batch's size picks its lane groups (on AVX2 and AVX-512 machines a batch of at most
/// 4 drones steps in 4-lane groups, one of 5–8 in an 8-lane group, a larger one in
/// 16-lane groups, and on AVX-512 one of 9–16 in a 16-lane group, a larger one in 32-lane
/// groups), never a drone's bits: the first drones of batches of 1, 5, 8, 9 and 40, under
/// gusts and impulses, fly exactly as in a 40-drone batch, on every instruction set, and
/// the FMA levels' 40-drone batches agree bit for bit.
#[test]
fn a_drone_flies_the_same_in_a_tiny_batch_and_a_large_one() {
    let levels = supported_levels();
    let disturbance = gusts_and_impulses();
    // Both integrators: on AVX2 a 40-drone batch steps with Euler in 16-lane groups and
    // with RK4 in 8-lane ones, the tiny batches in 4- and 8-lane groups.
    let first = |integrator: Integrator, n: usize, k: usize, simd: SimdLevel| -> Vec<u32> {
        let config = SimConfig { integrator, disturbance, ctrl_decimation: 2, ..SimConfig::default() };
        let mut sim = randomized(Preset::Crazyflie, n, 5)
            .config(config)
            .cpu_backend(CpuBackend::with_simd(simd))
            .build()
            .unwrap();
        sim.step(1).unwrap();
        sim.step(150).unwrap();
        let mut out = Vec::new();
        for (_, v) in sim.state().components() {
            out.extend(v[..k].iter().map(|x| x.to_bits()));
        }
        for (_, v) in sim.metrics().components() {
            out.extend(v[..k].iter().map(|x| x.to_bits()));
        }
        out.extend_from_slice(&sim.status_codes()[..k]);
        out
    };
    for integrator in [Integrator::Euler, Integrator::Rk4] {
        for n in [1, 5, 8, 9] {
            let k = n.min(8);
            for &level in &levels {
                assert!(
                    first(integrator, n, k, level) == first(integrator, 40, k, level),
                    "{integrator:?}, {level:?}, {n} drones: the first {k} differ from a 40-drone batch"
                );
            }
        }
        let fused: Vec<_> = fma_levels().into_iter().map(|level| first(integrator, 40, 8, level)).collect();
        assert!(fused.windows(2).all(|w| w[0] == w[1]), "{integrator:?}: the FMA levels differ on a 40-drone batch");
    }
}

/// The cascaded controller skips the feed-forward terms that are zero for a whole lane
/// group (drag without reference velocity; the flatness map's rates without jerk, snap
/// and yaw derivatives). That must not change any drone's bits: a drone with a static
/// reference flies the same in a group where a neighbour's reference moves (the whole
/// formula runs) as in a group where none does, and a drone with a moving reference flies
/// the same whether its neighbours' references move or not, on every instruction set.
#[test]
fn feed_forward_a_group_skips_does_not_change_a_drones_bits() {
    // Two 32-lane groups and part of a third on AVX-512. Drone 5 gets a reference velocity
    // only, 20 jerk, snap and yaw derivatives only (the second register of a 32-lane
    // group), 45 both.
    let n = 70;
    let moving = |i: usize, r: &mut Reference| {
        if i == 5 || i == 45 {
            r.vel = [0.3, -0.2, 0.1];
        }
        if i == 20 || i == 45 {
            r.jerk = [0.5, 0.2, -0.1];
            r.snap = [-1.0, 0.4, 0.3];
            r.yaw_rate = 0.2;
            r.yaw_acc = -0.1;
        }
    };
    let run = |simd: SimdLevel, move_these: &dyn Fn(usize) -> bool| -> Vec<Vec<u32>> {
        let mut sim = neighbours_batch(simd, n);
        let mut refs: Vec<Reference> = sim.batch().references().to_vec();
        for (i, r) in refs.iter_mut().enumerate() {
            if move_these(i) {
                moving(i, r);
            }
        }
        sim.set_references(&refs).unwrap();
        sim.step(120).unwrap();
        drone_bits(&sim)
    };
    assert_independent_of_neighbours(&[5, 20, 45], "a moving reference", run);
}

#[test]
fn step_grouping_does_not_change_results() {
    // 300 steps in one call (chunks stay in cache for all of them) or in many calls. For
    // these 1003 drones a single step runs on the calling thread alone, 2 and 50 steps
    // start on it with a pool thread joining, and 97 or more are split by the pool.
    let one_call = run(2, SimdLevel::detect(), Integrator::Rk4, &[300]);
    let many = run(2, SimdLevel::detect(), Integrator::Rk4, &[1, 2, 97, 100, 50, 50]);
    assert!(one_call == many);
}

#[test]
fn different_seeds_give_different_batches() {
    // Guards the tests above against comparing two trivially equal (e.g. empty) runs.
    let pool = rayon::ThreadPoolBuilder::new().num_threads(2).build().unwrap();
    let (a, b) = pool.install(|| {
        let mut a = randomized(Preset::Crazyflie, 64, 1).build().unwrap();
        let mut b = randomized(Preset::Crazyflie, 64, 2).build().unwrap();
        a.step(10).unwrap();
        b.step(10).unwrap();
        (fingerprint(&a), fingerprint(&b))
    });
    assert_eq!(a.len(), b.len());
    assert!(a.len() > 64 * 30);
    assert_ne!(a, b);
}

/// The derivative adds the drag along the body y axis only in lane groups where some
/// drone's drag has `c_x ≠ c_y`. A drone with `c_x = c_y` must fly the same bits beside
/// such a neighbour as without one, and the neighbour the same as among its like.
#[test]
fn anisotropic_drag_of_a_neighbour_does_not_change_a_drones_bits() {
    let n = 70; // two 32-lane groups and part of a third on AVX-512
    let changed = [5usize, 20, 45];
    let anisotropic = QuadParams { drag: [0.02, 0.05, 0.01], ..Preset::Crazyflie.params() };
    let run = |simd: SimdLevel, change: &dyn Fn(usize) -> bool| -> Vec<Vec<u32>> {
        let mut sim = neighbours_batch(simd, n);
        for i in (0..n).filter(|&i| change(i)) {
            sim.set_drone_params(i, &anisotropic, &Disturbance::default()).unwrap();
        }
        sim.step(150).unwrap();
        drone_bits(&sim)
    };
    assert_independent_of_neighbours(&changed, "anisotropic drag", run);
}

/// The randomized RK4 batch of `n` drones the neighbour-independence tests change.
fn neighbours_batch(simd: SimdLevel, n: usize) -> Sim {
    randomized(Preset::Crazyflie, n, 8)
        .config(SimConfig { integrator: Integrator::Rk4, ..SimConfig::default() })
        .cpu_backend(CpuBackend::with_simd(simd))
        .build()
        .unwrap()
}

/// Every drone's state and metrics bits, one vector per drone.
fn drone_bits(sim: &Sim) -> Vec<Vec<u32>> {
    (0..sim.batch().drones())
        .map(|i| {
            let state = sim.state().components().into_iter().map(|(_, v)| v[i].to_bits());
            state.chain(sim.metrics().components().into_iter().map(|(_, v)| v[i].to_bits())).collect()
        })
        .collect()
}

/// On every instruction set, with `run(level, change)` flying a batch in which the drones
/// `change` selects get `what` ([`drone_bits`] after): a changed drone flies the same
/// beside unchanged neighbours as beside changed ones, and not as an unchanged one; an
/// unchanged drone flies the same whatever its neighbours.
fn assert_independent_of_neighbours(
    changed: &[usize],
    what: &str,
    run: impl Fn(SimdLevel, &dyn Fn(usize) -> bool) -> Vec<Vec<u32>>,
) {
    for level in supported_levels() {
        let none = run(level, &|_| false);
        let some = run(level, &|i| changed.contains(&i));
        let all = run(level, &|_| true);
        for i in 0..none.len() {
            if changed.contains(&i) {
                assert!(some[i] == all[i], "{level:?}: drone {i} with {what} depends on its neighbours");
                assert!(some[i] != none[i], "{level:?}: {what} changed nothing for drone {i}");
            } else {
                assert!(some[i] == none[i], "{level:?}: drone {i} depends on its neighbours' {what}");
            }
        }
    }
}
