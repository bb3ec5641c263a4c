//! CPU ↔ GPU parity of batches that fly trajectories: a figure-8 shared by a few thousand
//! randomized drones, and per-drone trajectories (figure-8s, circles, octics, some with
//! a yaw profile), with decimated control, with the full flatness feed-forward and with
//! none.
//!
//! Why they differ more than the setpoint scenarios of `gpu::parity`: the reference
//! moves, so the rounding differences (FMA in Horner's rule and in the controller,
//! `sqrt`/division, the driver's `sin`/`cos` of the yaw) are not pulled toward one fixed
//! point but carried along the path; the closed loop still keeps them bounded. Measured
//! on lavapipe (2 048 drones, 5 250 steps: the whole 10 s figure-8 and 0.5 s of its
//! hold, control every 2nd step), worst over the four runs: positions 1.7e-5 m,
//! velocities 2.8e-5 m/s, quaternions 3.7e-6, rates 7.7e-5 rad/s, rotor speeds 3.1e-3
//! rad/s, position integrals 6.4e-5 m·s, ∫‖e‖² 1.2e-6 m²·s, max error 1.5e-7 m, effort
//! 3.8e-6 N²·s, saturation time 0 s, settle time 0.002 s (one step). The tolerances
//! below leave 30–100× for drivers with coarser `sqrt`/division/`sin`, and stay far
//! below what a wrong formula (a sign in the feed-forward, a wrong segment or time)
//! produces: centimetres to metres, and diverging drones.

use super::parity::{compare_sims_with, Tolerances, PARITY};
use super::scenario::Tolerance;
use crate::common::randomized;
use quadbatch::batch::FeedForward;
use quadbatch::gpu::GpuContext;
use quadbatch::trajectory::{octic_rest_to_rest, Polynomial, Trajectory};
use quadbatch::{BackendKind, ControllerKind, InitialState, PerDrone, Preset, Sim, SimBuilder, SimConfig, Status};
use std::f64::consts::TAU;
use std::sync::Arc;

/// Drones per test.
const DRONES: usize = 2048;
/// The figure-8 (10 s with its ramps) and 0.5 s of its hold.
const STEPS: u32 = 5250;
/// The controller runs every 2nd step.
const DECIMATION: u32 = 2;

/// Tolerances of the trajectory scenarios: the setpoint ones where they hold, wider
/// where a moving reference carries the rounding differences along.
pub const TRAJECTORY: Tolerances = Tolerances {
    position: Tolerance {
        name: "TRAJ_POSITION",
        abs: 5e-4,
        rel: 0.0,
        reason: "rounding differences carried along the path, bounded by the closed loop",
    },
    velocity: Tolerance { name: "TRAJ_VELOCITY", abs: 1e-3, rel: 0.0, reason: "as TRAJ_POSITION" },
    quaternion: Tolerance { name: "TRAJ_QUATERNION", abs: 2e-4, rel: 0.0, reason: "as TRAJ_POSITION" },
    omega: Tolerance {
        name: "TRAJ_OMEGA",
        abs: 5e-3,
        rel: 0.0,
        reason: "rates follow the rotor differences through the high attitude gains, and the rate feed-forward",
    },
    rotor: Tolerance {
        name: "TRAJ_ROTOR",
        abs: 0.2,
        rel: 1e-4,
        reason: "speed = sqrt(thrust / k_f), thrust from the attitude loop with jerk/snap feed-forward",
    },
    pos_int: Tolerance {
        name: "TRAJ_POS_INT",
        abs: 2e-3,
        rel: 0.0,
        reason: "integral of position errors that differ as TRAJ_POSITION, over the whole flight",
    },
    gust: PARITY.gust,
    active_time: PARITY.active_time,
    err_sq_int: Tolerance {
        name: "TRAJ_ERR_SQ_INT",
        abs: 1e-5,
        rel: 1e-4,
        reason: "sum over the run of squared errors that differ by rounding",
    },
    err_max: Tolerance { name: "TRAJ_ERR_MAX", abs: 1e-4, rel: 1e-5, reason: "reached in the first transient" },
    effort: Tolerance {
        name: "TRAJ_EFFORT",
        abs: 1e-5,
        rel: 1e-4,
        reason: "sum of squared thrusts that differ by rounding, over a manoeuvring flight",
    },
    sat_time: Tolerance {
        name: "TRAJ_SAT_TIME",
        abs: 0.02,
        rel: 0.0,
        reason: "a few borderline control periods may flip",
    },
    settle_time: Tolerance {
        name: "TRAJ_SETTLE_TIME",
        abs: 0.05,
        rel: 0.0,
        reason: "the last band crossing may move by a few steps",
    },
};

/// The reference figure-8: 1 m × 0.5 m half-widths at 1 m height, 5 s laps, 1 lap
/// (10 s with the ramps), 32 min-snap segments.
pub fn figure8() -> Trajectory {
    Trajectory::figure8([0.0, 0.0, 1.0], 1.0, 0.5, 5.0, 1).expect("figure-8")
}

/// `traj` with a yaw profile: per segment the rest-to-rest octic between the yaw
/// waypoints `ψ_i = amplitude · sin(2π i / segments)` (nonzero yaw rate and yaw
/// acceleration inside every segment).
pub fn with_yaw(traj: Trajectory, amplitude: f64) -> Trajectory {
    let n = traj.segments().len();
    let psi = |i: usize| amplitude * (TAU * i as f64 / n as f64).sin();
    let yaw: Vec<Polynomial> = traj
        .segments()
        .iter()
        .enumerate()
        .map(|(i, s)| octic_rest_to_rest(psi(i), psi(i + 1), 1.0 / s.inv_duration as f64).expect("yaw"))
        .collect();
    traj.with_yaw(&yaw).expect("with_yaw")
}

/// Six trajectories for drone `i % 6`: the figure-8, a circle (8 s), a rest-to-rest octic
/// (3 s, one segment), each without and with a yaw profile.
pub fn mix() -> Vec<Trajectory> {
    let circle = Trajectory::circle([0.2, -0.1, 1.2], 0.8, 4.0, 1).expect("circle");
    let octic = Trajectory::octic([0.0, 0.0, 1.0], [1.0, -0.5, 1.5], 3.0).expect("octic");
    let octic_yaw = octic.clone().with_yaw(&[octic_rest_to_rest(0.0, 1.2, 3.0).expect("yaw")]).expect("octic with yaw");
    vec![figure8(), with_yaw(figure8(), 0.8), circle.clone(), with_yaw(circle, 1.5), octic, octic_yaw]
}

/// Per-drone trajectories for `n` drones, drone `i` flying `mix()[i % 6]`.
pub fn per_drone(n: usize) -> PerDrone<Trajectory> {
    let m = mix();
    PerDrone::each((0..n).map(|i| m[i % m.len()].clone()).collect::<Vec<_>>())
}

/// `DRONES` randomized Crazyflies (parameters, gains, start positions, setpoint yaws)
/// flying `trajectories` with feed-forward `ff` and `controller` (LQR: each drone's
/// default design for its own parameters).
fn builder(trajectories: PerDrone<Trajectory>, ff: FeedForward, controller: ControllerKind) -> SimBuilder {
    randomized(Preset::Crazyflie, DRONES, 0x7a9).trajectories(trajectories).config(SimConfig {
        ctrl_decimation: DECIMATION,
        feedforward: ff,
        controller,
        ..SimConfig::default()
    })
}

/// Runs `builder` on `backend` for `steps` in three uneven calls (odd lengths: with
/// decimation 2 a call starts between control steps).
pub fn run(builder: SimBuilder, backend: BackendKind, ctx: Option<&Arc<GpuContext>>, steps: u32) -> Sim {
    let mut b = builder.backend(backend);
    if let Some(c) = ctx {
        b = b.gpu_context(c.clone());
    }
    let mut sim = b.build().unwrap_or_else(|e| panic!("building {backend:?}: {e}"));
    assert_eq!(sim.backend(), backend, "{}", sim.backend_note());
    let first = (steps / 7) | 1;
    let second = (steps / 3) | 1;
    sim.step(first).expect("step");
    sim.step(second).expect("step");
    sim.step(steps - first - second).expect("step");
    sim
}

/// Median RMS tracking error (m) over the batch.
fn median_rms(sim: &Sim) -> f32 {
    let mut rms: Vec<f32> = (0..sim.drones()).map(|i| sim.metrics().rms_error(i)).collect();
    rms.sort_by(f32::total_cmp);
    rms[rms.len() / 2]
}

/// Flies `trajectories` on both backends and checks every final quantity; returns the
/// GPU's median RMS tracking error.
fn check(what: &str, trajectories: PerDrone<Trajectory>, ff: FeedForward) -> Option<f32> {
    check_with(what, trajectories, ff, ControllerKind::Cascaded)
}

/// [`check`] with any controller.
fn check_with(
    what: &str,
    trajectories: PerDrone<Trajectory>,
    ff: FeedForward,
    controller: ControllerKind,
) -> Option<f32> {
    let ctx = super::context()?;
    let mut b = builder(trajectories.clone(), ff, controller);
    if controller == ControllerKind::Lqr {
        // The LQR is a local design (about hover): from the randomized starts, up to 2 m
        // from a circle's start, some drones tumble. Start on the trajectory instead.
        let starts: Vec<InitialState> =
            (0..DRONES).map(|i| InitialState::at(trajectories.get(i).expect("trajectory").sample(0.0).pos)).collect();
        b = b.initial(PerDrone::each(starts));
    }
    let cpu = run(b.clone(), BackendKind::Cpu, None, STEPS);
    let gpu = run(b, BackendKind::Gpu, Some(&ctx), STEPS);
    assert_eq!(cpu.steps_taken(), gpu.steps_taken());
    // A meaningful comparison: on the reference every drone still flies and ends near
    // the point its trajectory is held at (all are past their end).
    for i in 0..DRONES {
        assert_eq!(cpu.status(i), Status::Running, "{what} ({ff:?}): drone {i} on the CPU");
        let end = trajectories.get(i).expect("trajectory").sample(1e3).pos;
        let p = cpu.state().drone(i).pos;
        let d = (0..3).map(|k| (p[k] - end[k]).powi(2)).sum::<f32>().sqrt();
        assert!(d < 0.2, "{what} ({ff:?}): drone {i} ends {d} m from its trajectory's end");
    }
    let report = compare_sims_with(&gpu, &cpu, &TRAJECTORY);
    let rms = median_rms(&gpu);
    println!(
        "{what} ({ff:?}) on {}: median RMS {rms:.4} m; worst differences {}",
        gpu.backend_note(),
        report.worst.join(", ")
    );
    assert!(report.failures.is_empty(), "{what} ({ff:?}): GPU differs from CPU:\n{}", report.failures.join("\n"));
    Some(rms)
}

#[test]
fn shared_figure8_with_and_without_feedforward() {
    let full = check("shared figure-8", figure8().into(), FeedForward::Full);
    let off = check("shared figure-8", figure8().into(), FeedForward::Off);
    if let (Some(full), Some(off)) = (full, off) {
        // The feed-forward runs on the GPU too: it tracks better with it (the RMS includes
        // the transient from the randomized starts, up to 1.7 m off the path).
        assert!(full < 0.95 * off, "median RMS with feed-forward {full} m, without {off} m");
    }
}

#[test]
fn lqr_flies_per_drone_trajectories_with_feedforward_on_both_backends() {
    // The LQR's flatness feed-forward (reference attitude, rates, angular acceleration and
    // thrust from acceleration, jerk and snap) in the WGSL twin.
    for ff in [FeedForward::Off, FeedForward::Full] {
        check_with("per-drone trajectories, LQR", per_drone(DRONES), ff, ControllerKind::Lqr);
    }
}

#[test]
fn per_drone_trajectories_with_yaw_with_and_without_feedforward() {
    for ff in [FeedForward::Full, FeedForward::Off] {
        check("per-drone trajectories", per_drone(DRONES), ff);
    }
}
