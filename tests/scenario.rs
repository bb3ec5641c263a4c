//! Scenarios in the library: a quadrotor scenario whose LQR weights or trajectory do not
//! solve is an error naming the key, from the builder, the derived quantities and the
//! run alike (never a run with the defaults in their place).

use quadbatch::scenario::{run_scenario, InitialSpec, LqrSpec, Scenario, TrajectorySpec, VehicleKind};
use quadbatch::{ControllerKind, Error};
use std::path::PathBuf;

/// A small LQR hover scenario with the given weights.
fn lqr_scenario(q_diag: Vec<f64>, r_diag: Vec<f64>) -> Scenario {
    let mut s = Scenario { drones: 4, lqr: Some(LqrSpec { q_diag, r_diag }), ..Scenario::default() };
    s.sim.controller = ControllerKind::Lqr;
    s.sim.duration = Some(0.1);
    s
}

/// A small scenario flying `trajectory`, every drone starting on it (no spread).
fn trajectory_scenario(trajectory: TrajectorySpec) -> Scenario {
    Scenario { drones: 4, trajectory: Some(trajectory), initial: InitialSpec::default(), ..Scenario::default() }
}

/// The key an [`Error::InvalidValue`] or [`Error::Length`] names.
fn field(e: Error) -> String {
    match e {
        Error::InvalidValue { field, .. } | Error::Length { field, .. } => field,
        other => panic!("expected an error naming a field, got {other}"),
    }
}

fn run(s: &Scenario) -> quadbatch::Result<quadbatch::scenario::RunSummary> {
    run_scenario(s, PathBuf::from("<test>"), 50, |_, _| {})
}

#[test]
fn invalid_lqr_weights_are_errors_naming_the_weight() {
    let (q, r) = (vec![1.0; 12], vec![1.0; 4]);
    assert!(run(&lqr_scenario(q.clone(), r.clone())).is_ok(), "valid weights fly");
    let mut neg_q = q.clone();
    neg_q[3] = -1.0;
    let mut zero_r = r.clone();
    zero_r[2] = 0.0;
    let mut nan_q = q.clone();
    nan_q[11] = f64::NAN;
    for (s, key) in [
        (lqr_scenario(neg_q, r.clone()), "lqr.q_diag[3]"),
        (lqr_scenario(nan_q, r.clone()), "lqr.q_diag[11]"),
        (lqr_scenario(q.clone(), zero_r), "lqr.r_diag[2]"),
        (lqr_scenario(vec![1.0; 11], r.clone()), "lqr.q_diag"),
        (lqr_scenario(q.clone(), vec![1.0; 5]), "lqr.r_diag"),
    ] {
        assert_eq!(field(s.lqr_gain().expect_err(key)), key);
        assert_eq!(field(s.builder().expect_err(key)), key);
        assert_eq!(field(run(&s).expect_err(key)), key);
        let e = s.validate("bad.toml".as_ref()).expect_err(key).to_string();
        assert!(e.contains("bad.toml") && e.contains(&format!("`{key}`")), "{e}");
    }
}

#[test]
fn invalid_trajectories_are_errors_naming_the_key() {
    let circle = |radius: f64| TrajectorySpec::Circle { center: [0.0, 0.0, 1.0], radius, period: 5.0, laps: 1 };
    let valid = trajectory_scenario(circle(0.5));
    let t = valid.trajectory().unwrap().expect("a trajectory");
    assert_eq!(valid.duration().unwrap(), t.duration() + 1.0);
    assert_eq!(valid.steps().unwrap(), ((t.duration() + 1.0) / valid.sim.dt as f64).round() as u64);
    assert_eq!(valid.initial_states().unwrap()[0].position, t.sample(0.0).pos, "starts on the trajectory");
    assert_eq!(run(&valid).unwrap().steps, valid.steps().unwrap());

    let waypoints =
        TrajectorySpec::Waypoints { points: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]], times: vec![0.0, -1.0] };
    for (spec, key) in [(circle(-1.0), "trajectory.radius"), (waypoints, "trajectory.times[1]")] {
        let s = trajectory_scenario(spec);
        assert_eq!(field(s.trajectory().expect_err(key)), key);
        assert_eq!(field(s.builder().expect_err(key)), key);
        assert_eq!(field(s.duration().expect_err(key)), key);
        assert_eq!(field(s.steps().expect_err(key)), key);
        assert_eq!(field(s.initial_states().expect_err(key)), key);
        assert_eq!(field(run(&s).expect_err(key)), key);
        // The planar drone reads the same table.
        let mut planar = s.clone();
        planar.vehicle.kind = Some(VehicleKind::Planar);
        assert_eq!(field(planar.planar_initial_states().expect_err(key)), key);
        assert_eq!(field(planar.planar_builder().expect_err(key)), key);
        assert_eq!(field(run(&planar).expect_err(key)), key);
    }
    // A given duration and start need no trajectory: they stand even when it is broken
    // (the builder and the run still report it).
    let mut s = trajectory_scenario(circle(-1.0));
    s.sim.duration = Some(2.0);
    s.initial.position = Some([0.0, 0.0, 1.0]);
    assert_eq!(s.duration().unwrap(), 2.0);
    assert_eq!(s.initial_states().unwrap().len(), 4);
    assert_eq!(field(run(&s).expect_err("broken trajectory")), "trajectory.radius");
}
