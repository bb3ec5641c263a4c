//! Scenarios written once and run on both backends, and the comparison of their results.

use quadbatch::gpu::GpuContext;
use quadbatch::rng::uniform_range;
use quadbatch::{
    BackendKind, Disturbance, Gains, InitialState, Integrator, PerDrone, Preset, QuadParams, Setpoint, Sim, SimBuilder,
    SimConfig,
};
use std::sync::Arc;

/// A randomized closed-loop scenario: per-drone parameters, gains (with an integral
/// term), initial states, setpoints and constant disturbances from the counter-based
/// generator, and a setpoint step half-way.
#[derive(Clone, Copy, Debug)]
pub struct Scenario {
    pub preset: Preset,
    pub integrator: Integrator,
    pub drones: usize,
    pub steps: u32,
    pub ctrl_decimation: u32,
    pub seed: u64,
}

/// Uniform in `[lo, hi)` for drone `i`, stream `stream`.
fn u(seed: u64, i: usize, stream: u32, lo: f32, hi: f32) -> f32 {
    uniform_range(seed, i as u32, 0, stream, lo, hi)
}

/// A small rotation about a random axis, as `[x, y, z, w]`.
fn tilt(seed: u64, i: usize, stream: u32, max_angle: f32) -> [f32; 4] {
    let axis = [u(seed, i, stream, -1.0, 1.0), u(seed, i, stream + 1, -1.0, 1.0), u(seed, i, stream + 2, -1.0, 1.0)];
    let n = (axis.iter().map(|a| a * a).sum::<f32>()).sqrt().max(1e-3);
    let half = 0.5 * u(seed, i, stream + 3, 0.0, max_angle);
    let s = half.sin() / n;
    [axis[0] * s, axis[1] * s, axis[2] * s, half.cos()]
}

impl Scenario {
    /// The setpoints before (`phase = 0`) and after (`phase = 1`) the step.
    pub fn setpoints(&self, phase: u32) -> Vec<Setpoint> {
        let s = 40 + 10 * phase;
        (0..self.drones)
            .map(|i| {
                Setpoint::at(
                    [
                        u(self.seed, i, s, -0.5, 0.5),
                        u(self.seed, i, s + 1, -0.5, 0.5),
                        u(self.seed, i, s + 2, 0.7, 1.3),
                    ],
                    u(self.seed, i, s + 3, -1.0, 1.0),
                )
            })
            .collect()
    }

    /// The builder of this scenario (CPU backend unless changed).
    pub fn builder(&self) -> SimBuilder {
        self.parts().builder()
    }

    /// Everything the scenario's batch is built from, to be modified by a test.
    pub fn parts(&self) -> Parts {
        let (seed, n, preset) = (self.seed, self.drones, self.preset);
        let base = preset.params();
        let params: Vec<QuadParams> = (0..n)
            .map(|i| {
                let mut p = base;
                p.mass *= u(seed, i, 0, 0.85, 1.15);
                // ±5 % keeps the principal moments within the triangle inequality.
                p.inertia = [0, 1, 2].map(|k| p.inertia[k] * u(seed, i, 1 + k as u32, 0.95, 1.05));
                p.drag = [0, 1, 2].map(|k| p.drag[k] * u(seed, i, 4 + k as u32, 0.5, 1.5));
                p.thrust_coeff *= u(seed, i, 7, 0.9, 1.1);
                p.thrust_max *= u(seed, i, 8, 0.95, 1.1);
                p.tau_up *= u(seed, i, 9, 0.8, 1.2);
                p.tau_down *= u(seed, i, 10, 0.8, 1.2);
                p
            })
            .collect();
        let g0 = preset.gains();
        let gains: Vec<Gains> = (0..n)
            .map(|i| {
                let s = |k: u32| u(seed, i, 20 + k, 0.8, 1.2);
                Gains {
                    kp_pos: g0.kp_pos.map(|g| g * s(0)),
                    kd_pos: g0.kd_pos.map(|g| g * s(1)),
                    ki_pos: [1.0, 1.0, 2.0].map(|g| g * s(2)),
                    i_limit: g0.i_limit,
                    kp_att: g0.kp_att.map(|g| g * s(3)),
                    kd_att: g0.kd_att.map(|g| g * s(4)),
                }
            })
            .collect();
        let initial: Vec<InitialState> = (0..n)
            .map(|i| InitialState {
                position: [u(seed, i, 30, -0.5, 0.5), u(seed, i, 31, -0.5, 0.5), u(seed, i, 32, 0.5, 1.5)],
                velocity: [u(seed, i, 33, -0.3, 0.3), u(seed, i, 34, -0.3, 0.3), u(seed, i, 35, -0.3, 0.3)],
                attitude: tilt(seed, i, 36, 0.3),
                omega: [u(seed, i, 60, -0.5, 0.5), u(seed, i, 61, -0.5, 0.5), u(seed, i, 62, -0.5, 0.5)],
            })
            .collect();
        let disturbances: Vec<Disturbance> = (0..n)
            .map(|i| {
                let w = base.mass * 9.81 * 0.02;
                Disturbance { force: [0, 1, 2].map(|k| w * u(seed, i, 70 + k, -1.0, 1.0)), torque: [0.0; 3] }
            })
            .collect();
        let config =
            SimConfig { integrator: self.integrator, ctrl_decimation: self.ctrl_decimation, ..SimConfig::default() };
        Parts { params, gains, initial, setpoints: self.setpoints(0), disturbances, config }
    }

    /// Runs the scenario on `backend`: a third of the steps (in two uneven calls, so that a
    /// call boundary falls between control steps), a setpoint step, the rest.
    pub fn run(&self, builder: SimBuilder, backend: BackendKind, context: Option<&Arc<GpuContext>>) -> Sim {
        let mut b = builder.backend(backend);
        if let Some(c) = context {
            b = b.gpu_context(c.clone());
        }
        let mut sim = b.build().unwrap_or_else(|e| panic!("building {backend:?}: {e}"));
        assert_eq!(sim.backend(), backend, "{}", sim.backend_note());
        let half = self.steps / 3;
        let first = half / 3 + 1;
        sim.step(first).expect("step");
        sim.step(half - first).expect("step");
        sim.set_setpoints(PerDrone::each(self.setpoints(1))).expect("setpoints");
        sim.step(self.steps - half).expect("step");
        sim
    }
}

/// The per-drone inputs of a scenario's batch.
#[derive(Clone, Debug)]
pub struct Parts {
    pub params: Vec<QuadParams>,
    pub gains: Vec<Gains>,
    pub initial: Vec<InitialState>,
    pub setpoints: Vec<Setpoint>,
    pub disturbances: Vec<Disturbance>,
    pub config: SimConfig,
}

impl Parts {
    /// The builder of this batch (CPU backend unless changed).
    pub fn builder(self) -> SimBuilder {
        Sim::builder(self.params.len())
            .params(PerDrone::each(self.params))
            .gains(PerDrone::each(self.gains))
            .initial(PerDrone::each(self.initial))
            .setpoints(PerDrone::each(self.setpoints))
            .disturbances(PerDrone::each(self.disturbances))
            .config(self.config)
    }
}

/// A named tolerance on one quantity: `|actual − expected| ≤ abs + rel · |expected|`.
#[derive(Clone, Copy, Debug)]
pub struct Tolerance {
    pub name: &'static str,
    pub abs: f32,
    pub rel: f32,
    /// Why this much difference is expected.
    pub reason: &'static str,
}

impl Tolerance {
    pub fn allows(&self, actual: f32, expected: f32) -> bool {
        (actual - expected).abs() <= self.abs + self.rel * expected.abs()
    }
}

/// Compares `actual` with `expected` element by element; returns the failures as lines
/// naming the quantity, drone, actual, expected and difference (at most `limit` lines).
pub fn compare(
    what: &str,
    actual: &[f32],
    expected: &[f32],
    tol: &Tolerance,
    failures: &mut Vec<String>,
    worst: &mut f32,
) {
    assert_eq!(actual.len(), expected.len(), "{what}: lengths differ");
    for (i, (&a, &e)) in actual.iter().zip(expected).enumerate() {
        let d = (a - e).abs();
        if d.is_finite() && d > *worst {
            *worst = d;
        }
        if !tol.allows(a, e) && a.to_bits() != e.to_bits() {
            if failures.len() < 20 {
                failures.push(format!(
                    "{what} drone {i}: actual {a:e}, expected {e:e}, difference {:e} > {} (tolerance `{}`: {})",
                    a - e,
                    tol.abs + tol.rel * e.abs(),
                    tol.name,
                    tol.reason
                ));
            } else if failures.len() == 20 {
                failures.push("…".into());
            }
        }
    }
}
