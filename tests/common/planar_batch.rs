//! Helpers of the planar batch tests: randomized batches, scalar `planar_step` loops to
//! compare lanes with, bit dumps.

use quadbatch::batch::Metrics;
use quadbatch::planar::{
    planar_step, planar_trajectory_reference, PlanarController, PlanarGains, PlanarInitialState, PlanarParams,
    PlanarPreset, PlanarReference, PlanarSim, PlanarSimBuilder, PlanarState,
};
use quadbatch::rng::{drone_key, hash_step, normal_fast_keyed, uniform_range};
use quadbatch::step::{streams, StepConstants, StepNoise};
use quadbatch::trajectory::Trajectory;
use quadbatch::Error;

/// `n` drones with per-drone parameters (mass, inertia, arm, lag ±15–20 %) and gains
/// (±20 %), drawn from seed `seed`.
pub fn randomized(n: usize, seed: u64) -> PlanarSimBuilder {
    let base = PlanarPreset::Crazyflie.params();
    let g0 = PlanarPreset::Crazyflie.gains();
    let u = |i: usize, s: u32, lo: f32, hi: f32| uniform_range(seed, i as u32, 0, s, lo, hi);
    let params: Vec<PlanarParams> = (0..n)
        .map(|i| PlanarParams {
            mass: base.mass * u(i, 0, 0.85, 1.15),
            inertia: base.inertia * u(i, 1, 0.85, 1.15),
            arm: base.arm * u(i, 2, 0.9, 1.1),
            tau_up: base.tau_up * u(i, 3, 0.8, 1.2),
            tau_down: base.tau_down * u(i, 4, 0.8, 1.2),
            ..base
        })
        .collect();
    let gains: Vec<PlanarGains> = (0..n)
        .map(|i| PlanarGains {
            kp_pos: g0.kp_pos.map(|g| g * u(i, 5, 0.8, 1.2)),
            kd_pos: g0.kd_pos.map(|g| g * u(i, 6, 0.8, 1.2)),
            kp_att: g0.kp_att * u(i, 7, 0.8, 1.2),
            ..g0
        })
        .collect();
    PlanarSim::builder(n).params(params).gains(gains)
}

/// Drone `i` of a hover/step batch: even drones hover at their setpoint, odd drones start
/// 1 m (mixed directions) away from it.
pub fn hover_and_steps(n: usize) -> (Vec<PlanarReference>, Vec<PlanarInitialState>) {
    let sp: Vec<PlanarReference> = (0..n).map(|i| PlanarReference::at([0.1 * (i % 7) as f32, 1.0])).collect();
    let init = (0..n)
        .map(|i| {
            let p = sp[i].pos;
            let d = match i % 4 {
                1 => [1.0, 0.0],
                3 => [0.0, -0.6],
                _ => [0.0, 0.0],
            };
            PlanarInitialState::at([p[0] + d[0], p[1] + d[1]])
        })
        .collect();
    (sp, init)
}

/// The noise of one step of one planar drone, drawn from the documented streams (scalar
/// `f32`, independently of the CPU backend's 16-lane draw): gust and force x, y, the
/// first torque component.
pub fn scalar_noise(k: &StepConstants<f32>, key: u32, step: u32) -> StepNoise<f32> {
    let mut noise = StepNoise::zero();
    if k.gust {
        noise.gust =
            [normal_fast_keyed(key, step, streams::GUST), normal_fast_keyed(key, step, streams::GUST + 1), 0.0];
    }
    if k.impulses {
        let u = (hash_step(key, step, streams::IMPULSE_TRIGGER) >> 8) as f32 * (1.0 / 16_777_216.0);
        noise.impulse_on = if u < k.impulse_p { 1.0 } else { 0.0 };
        noise.impulse_force = [
            normal_fast_keyed(key, step, streams::IMPULSE_FORCE),
            normal_fast_keyed(key, step, streams::IMPULSE_FORCE + 1),
            0.0,
        ];
        noise.impulse_torque = [normal_fast_keyed(key, step, streams::IMPULSE_TORQUE), 0.0, 0.0];
    }
    noise
}

pub fn zero_metrics() -> Metrics<f32> {
    Metrics::zeros(1).map(|_| 0.0)
}

/// Drone `i` flown alone with scalar `f32` `planar_step` for `steps` steps from `state`,
/// exactly as the batch documents it (trajectory sampled on control steps and held,
/// metrics against the trajectory at the end of each step), with the noise of drone id `i`.
pub fn scalar_run(
    sim: &PlanarSim,
    i: usize,
    mut state: PlanarState<f32>,
    gains: Option<PlanarGains>,
    setpoint: PlanarReference,
    traj: Option<&Trajectory>,
    steps: u64,
) -> (PlanarState<f32>, Metrics<f32>, f32) {
    let cfg = *sim.config();
    let k = StepConstants::<f32>::new(&cfg);
    let model = sim.models()[i % sim.models().len()];
    let mut metrics = zero_metrics();
    let mut status = 0.0f32;
    let dt = cfg.dt as f64;
    let mut reference = setpoint;
    let key = drone_key(cfg.disturbance.seed, i as u32);
    for step in 0..steps {
        let run = cfg.is_control_step(step);
        let target = match traj {
            None => setpoint.pos,
            Some(t) => {
                if run {
                    reference = planar_trajectory_reference(&t.sample((step as f64 * dt) as f32));
                }
                let p = t.sample(((step + 1) as f64 * dt) as f32).pos;
                [p[0], p[1]]
            }
        };
        let controller = gains.as_ref().map_or(PlanarController::Direct, PlanarController::Cascaded);
        let t_after = ((step + 1) as f64 * dt) as f32;
        let noise = scalar_noise(&k, key, step as u32);
        planar_step(
            &mut state,
            &mut metrics,
            &mut status,
            &model,
            controller,
            &reference,
            target,
            &noise,
            &k,
            run,
            t_after,
        );
    }
    (state, metrics, status)
}

pub fn assert_drone_bits(sim: &PlanarSim, i: usize, expected: &(PlanarState<f32>, Metrics<f32>, f32)) {
    let (s, m, st) = expected;
    let state = sim.state().drone(i);
    let bits = |x: &PlanarState<f32>| x.components().into_iter().map(|(n, v)| (n, v.to_bits())).collect::<Vec<_>>();
    assert_eq!(bits(&state), bits(s), "drone {i}: state");
    let mbits = |x: &Metrics<f32>| x.components().into_iter().map(|(n, v)| (n, v.to_bits())).collect::<Vec<_>>();
    assert_eq!(mbits(&sim.metrics().drone(i)), mbits(m), "drone {i}: metrics");
    assert_eq!(sim.status_codes()[i], *st as u32, "drone {i}: status");
}

pub fn distance(a: [f32; 2], b: [f32; 2]) -> f64 {
    ((a[0] as f64 - b[0] as f64).powi(2) + (a[1] as f64 - b[1] as f64).powi(2)).sqrt()
}

pub fn figure8() -> Trajectory {
    Trajectory::figure8([0.0, 1.0, 0.0], 1.0, 0.5, 5.0, 1).unwrap()
}

/// Bits of the whole state and metrics.
pub fn all_bits(sim: &PlanarSim) -> Vec<u32> {
    let mut out: Vec<u32> = Vec::new();
    for (_, v) in sim.state().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    for (_, v) in sim.metrics().components() {
        out.extend(v.iter().map(|x| x.to_bits()));
    }
    out.extend_from_slice(sim.status_codes());
    out
}

pub fn invalid_field(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } => field,
        other => panic!("expected InvalidValue, got {other}"),
    }
}
