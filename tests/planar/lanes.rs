//! The planar step in 16 SIMD lanes, statuses and metrics.

use crate::common::planar::*;
use quadbatch::batch::{Metrics, SimConfig, Status};
use quadbatch::math::{Lanes, Real, LANES};
use quadbatch::model::Integrator;
use quadbatch::planar::{
    planar_step, PlanarController, PlanarGains, PlanarModel, PlanarParams, PlanarPreset, PlanarReference, PlanarState,
};
use quadbatch::rng::uniform_range;
use quadbatch::step::{StepConstants, StepNoise};

#[test]
fn sixteen_lanes_give_the_bits_of_sixteen_scalar_drones() {
    let base = PlanarPreset::Crazyflie.params();
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |i: usize, s: u32, lo: f32, hi: f32| uniform_range(3, i as u32, 0, s, lo, hi);
    let params: Vec<PlanarParams> = (0..LANES)
        .map(|i| PlanarParams {
            mass: base.mass * u(i, 0, 0.85, 1.15),
            inertia: base.inertia * u(i, 1, 0.85, 1.15),
            tau_up: base.tau_up * u(i, 2, 0.8, 1.2),
            ..base
        })
        .collect();
    let models: Vec<PlanarModel> = params.iter().map(|p| model(p, 0.002)).collect();
    let gains: Vec<PlanarGains> = (0..LANES)
        .map(|i| PlanarGains {
            kp_pos: g0.kp_pos.map(|g| g * u(i, 3, 0.8, 1.2)),
            kp_att: g0.kp_att * u(i, 4, 0.8, 1.2),
            ..g0
        })
        .collect();
    let mut host = PlanarState::zeros(LANES);
    for (i, p) in params.iter().enumerate() {
        host.set_drone(i, &PlanarState::at_rest([u(i, 5, -1.0, 1.0), 1.0 + u(i, 6, -1.0, 1.0)], u(i, 7, -0.5, 0.5), p));
    }
    let refs: Vec<PlanarReference> = (0..LANES)
        .map(|i| PlanarReference {
            pos: [0.0, 1.0],
            acc: [u(i, 8, -1.0, 1.0), 0.0],
            jerk: [0.3, -0.2],
            snap: [0.0, 1.0],
            ..Default::default()
        })
        .collect();
    let cfg = SimConfig { ctrl_decimation: 2, ..config(0.002, Integrator::Rk4) };
    let k_l = StepConstants::<Lanes>::new(&cfg);
    let k_s = StepConstants::<f32>::new(&cfg);
    let idx = quadbatch::math::LaneIndex::new(0, LANES);
    let (model_l, gains_l, ref_l) =
        (PlanarModel::gather(&models, &idx), PlanarGains::gather(&gains, &idx), PlanarReference::gather(&refs, &idx));
    let mut lanes = host.map(|v| Lanes::load(v));
    let mut lane_metrics = zero_metrics::<Lanes>();
    let mut lane_status = Lanes::splat(0.0);
    let mut scalars: Vec<(PlanarState<f32>, Metrics<f32>, f32)> =
        (0..LANES).map(|i| (host.drone(i), zero_metrics(), 0.0)).collect();
    for step in 0..300u32 {
        let run = step % 2 == 0;
        let t = Lanes::splat((step + 1) as f64 * 0.002);
        planar_step(
            &mut lanes,
            &mut lane_metrics,
            &mut lane_status,
            &model_l,
            PlanarController::Cascaded(&gains_l),
            &ref_l,
            ref_l.pos,
            &StepNoise::zero(),
            &k_l,
            run,
            t,
        );
        for (i, (s, m, st)) in scalars.iter_mut().enumerate() {
            planar_step(
                s,
                m,
                st,
                &models[i],
                PlanarController::Cascaded(&gains[i]),
                &refs[i],
                refs[i].pos,
                &StepNoise::zero(),
                &k_s,
                run,
                t.0[i],
            );
        }
    }
    for (i, (s, m, st)) in scalars.iter().enumerate() {
        let lane = lanes.map(|l| l.0[i]);
        assert_eq!(&lane, s, "drone {i}: state");
        assert_eq!(lane_metrics.map(|l| l.0[i]), *m, "drone {i}: metrics");
        assert_eq!(lane_status.0[i], *st);
    }
}

#[test]
fn failing_drones_are_flagged_and_frozen() {
    let p = PlanarPreset::Crazyflie.params();
    let m = model(&p, 0.002);
    let good = PlanarPreset::Crazyflie.gains();
    let cfg = SimConfig { ground_z: Some(0.0), max_position: 10.0, ..config(0.002, Integrator::Rk4) };
    let r = ref64(PlanarReference::at([0.0, 1.0]));
    let run = |init: PlanarState<f32>, g: &PlanarGains, steps: u64, status0: Status| {
        let (mut s, mut metrics, mut status) = (init, zero_metrics::<f32>(), status0 as u32 as f32);
        fly(&mut s, &mut metrics, &mut status, &m, Some(g), &cfg, steps, &|_| r, &mut |_, _| {});
        (s, metrics, Status::from_code(status as u32))
    };
    let hover = PlanarState::at_rest([0.0, 1.0], 0.0, &p);
    assert_eq!(run(hover, &good, 200, Status::Running).2, Status::Running);

    // A NaN gain: the first command is not finite, the drone keeps its initial state.
    let (s, metrics, status) = run(hover, &PlanarGains { kp_att: f32::NAN, ..good }, 200, Status::Running);
    assert_eq!(status, Status::Diverged);
    assert_eq!((s, metrics.active_time[0]), (hover, 0.0));

    // Out of bounds (‖p‖ > 10 m): flagged, and left at its last position inside.
    let fast = PlanarState { vel: [30.0, 0.0], ..PlanarState::at_rest([9.9, 0.5], 0.0, &p) };
    let (s, _, status) = run(fast, &good, 200, Status::Running);
    assert_eq!(status, Status::Diverged);
    let r2 = (s.pos[0] as f64).hypot(s.pos[1] as f64);
    assert!(r2 < 10.0 && r2 > 9.9, "last good position {:?}", s.pos);

    // Below the ground (y < 0): crashed, then frozen (further steps change nothing).
    let falling = PlanarState { vel: [0.0, -3.0], ..PlanarState::at_rest([0.0, 0.05], 0.0, &p) };
    let (s, metrics, status) = run(falling, &good, 200, Status::Running);
    assert_eq!(status, Status::Crashed);
    assert!(s.pos[1] < 0.0 && s.components().iter().all(|(_, v)| v.is_finite()));
    let (s2, metrics2, status2) = {
        let (mut s2, mut m2, mut st) = (s, metrics, Status::Crashed as u32 as f32);
        fly(&mut s2, &mut m2, &mut st, &m, Some(&good), &cfg, 50, &|_| r, &mut |_, _| {});
        (s2, m2, Status::from_code(st as u32))
    };
    assert_eq!((s2, metrics2, status2), (s, metrics, Status::Crashed));

    // A drone marked done by the host is never advanced.
    let (s, metrics, status) = run(hover, &good, 10, Status::Done);
    assert_eq!((s, metrics.active_time[0], status), (hover, 0.0, Status::Done));
}

#[test]
fn metrics_accumulate_time_error_and_effort() {
    let p = ideal();
    let m = model(&p, 0.002);
    let hover = p.hover_thrust_per_rotor();
    // Hover 1 m beside the (moving nowhere) target with the controller off: constant error.
    let mut s = PlanarState::at_rest([1.0, 1.0], 0.0, &p);
    let (mut metrics, mut status) = (zero_metrics::<f32>(), 0.0f32);
    fly(
        &mut s,
        &mut metrics,
        &mut status,
        &m,
        None,
        &config(0.002, Integrator::Rk4),
        500,
        &|_| ref64(PlanarReference::at([0.0, 1.0])),
        &mut |_, _| {},
    );
    assert!((metrics.active_time[0] - 1.0).abs() < 1e-5);
    assert!((metrics.err_sq_int[0] - 1.0).abs() < 1e-4, "∫e² = {}", metrics.err_sq_int[0]);
    assert!((metrics.err_max[0] - 1.0).abs() < 1e-5);
    assert!((metrics.effort[0] - 2.0 * hover * hover).abs() < 1e-4 * hover * hover, "effort {}", metrics.effort[0]);
    assert!(
        (metrics.settle_time[0] - 1.0).abs() < 1e-5,
        "never inside the band: settle = last step {}",
        metrics.settle_time[0]
    );
    assert_eq!(metrics.sat_time[0], 0.0);
}
