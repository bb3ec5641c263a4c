//! Flying trajectories: figure-8 tracking with and without feed-forward, shared vs
//! per-drone trajectories, the hold at the end.

use quadbatch::batch::FeedForward;
use quadbatch::trajectory::Trajectory;
use quadbatch::{InitialState, PerDrone, Preset, Sim, SimConfig, Status};

/// The figure-8 of `examples/figure8.toml`: 1 m × 0.5 m half-widths, 5 s laps, 2 laps
/// (15 s with the ramps).
pub fn figure8() -> Trajectory {
    Trajectory::figure8([0.0, 0.0, 1.0], 1.0, 0.5, 5.0, 2).unwrap()
}

/// RMS and max tracking error (m) and final status of one drone flying `traj` for its
/// duration + 1 s with the cascaded controller.
fn fly(preset: Preset, traj: &Trajectory, ff: FeedForward) -> (f32, f32, Status) {
    fly_with(preset, traj, SimConfig { feedforward: ff, ..Default::default() })
}

/// [`fly`] with any configuration.
fn fly_with(preset: Preset, traj: &Trajectory, config: SimConfig) -> (f32, f32, Status) {
    let start = traj.sample(0.0).pos;
    let mut sim = Sim::builder(1)
        .preset(preset)
        .config(config)
        .initial(InitialState::at(start))
        .trajectories(traj.clone())
        .build()
        .unwrap();
    let steps = ((traj.duration() + 1.0) / config.dt as f64).round() as u32;
    sim.step(steps).unwrap();
    let m = sim.metrics().drone(0);
    (sim.metrics().rms_error(0), m.err_max[0], sim.status(0))
}

#[test]
fn figure8_tracking_improves_with_each_feedforward_term() {
    for preset in Preset::ALL {
        let traj = figure8();
        let [off, acc, full] =
            [FeedForward::Off, FeedForward::Acceleration, FeedForward::Full].map(|ff| fly(preset, &traj, ff));
        println!(
            "{preset:?} figure-8 RMS error: off {:.4} m, acceleration {:.4} m, full {:.4} m",
            off.0, acc.0, full.0
        );
        for r in [off, acc, full] {
            assert_eq!(r.2, Status::Running);
        }
        assert!(full.0 < 0.01, "{preset:?}: RMS with full feed-forward {} m", full.0);
        assert!(full.1 < 0.03, "{preset:?}: max error with full feed-forward {} m", full.1);
        assert!(acc.0 < 0.5 * off.0, "{preset:?}: acceleration feed-forward {} vs off {}", acc.0, off.0);
        assert!(full.0 < 0.5 * acc.0, "{preset:?}: jerk/snap feed-forward {} vs acceleration only {}", full.0, acc.0);
    }
}

/// LQR (designed about hover, default weights) with the flat reference's inputs as
/// feed-forward: the reference attitude and thrust from the acceleration, body rates and
/// angular acceleration from jerk and snap. Each term must pay for itself on the
/// figure-8, as it does for the cascaded controller.
#[test]
fn lqr_figure8_tracking_improves_with_each_feedforward_term() {
    use quadbatch::ControllerKind;
    for preset in Preset::ALL {
        let traj = figure8();
        let [off, acc, full] = [FeedForward::Off, FeedForward::Acceleration, FeedForward::Full].map(|ff| {
            fly_with(
                preset,
                &traj,
                SimConfig { feedforward: ff, controller: ControllerKind::Lqr, ..Default::default() },
            )
        });
        println!(
            "{preset:?} LQR figure-8 RMS error: off {:.4} m, acceleration {:.4} m, full {:.4} m",
            off.0, acc.0, full.0
        );
        for r in [off, acc, full] {
            assert_eq!(r.2, Status::Running);
        }
        assert!(full.0 < 0.01, "{preset:?}: LQR RMS with full feed-forward {} m", full.0);
        assert!(acc.0 < 0.5 * off.0, "{preset:?}: LQR acceleration feed-forward {} vs off {}", acc.0, off.0);
        assert!(full.0 < 0.5 * acc.0, "{preset:?}: LQR jerk/snap feed-forward {} vs acceleration {}", full.0, acc.0);
    }
}

#[test]
fn per_drone_trajectories_equal_a_shared_one_and_hold_at_the_end() {
    let n = 40;
    let traj = Trajectory::octic([0.0, 0.0, 1.0], [1.0, -0.5, 1.5], 2.0).unwrap();
    let other = Trajectory::circle([0.0, 0.0, 1.0], 0.3, 1.5, 1).unwrap(); // 3 s with the ramps
    let build = |t: PerDrone<Trajectory>| {
        let starts: Vec<InitialState> = (0..n).map(|i| InitialState::at([0.3 * (i % 2) as f32, 0.0, 1.0])).collect();
        Sim::builder(n).initial(PerDrone::each(starts)).trajectories(t).build().unwrap()
    };
    let mut shared = build(traj.clone().into());
    // Every other drone flies the circle; the rest the octic, through per-drone tables.
    let mixed: Vec<Trajectory> = (0..n).map(|i| if i % 2 == 0 { traj.clone() } else { other.clone() }).collect();
    let mut each = build(PerDrone::each(mixed));
    shared.step(2000).unwrap(); // 4 s: 2 s past the octic's end
    each.step(2000).unwrap();
    for i in (0..n).step_by(2) {
        assert_eq!(shared.state().drone(i), each.state().drone(i), "drone {i}");
    }
    // Held at the end: the octic's drones sit at its last point.
    let s = shared.state().drone(0);
    let err = ((s.pos[0] - 1.0).powi(2) + (s.pos[1] + 0.5).powi(2) + (s.pos[2] - 1.5).powi(2)).sqrt();
    assert!(err < 0.01, "held position error {err} m");
    // The circle's drones are back at the circle's start, having flown it.
    let c = each.state().drone(1);
    assert!(
        ((c.pos[0] - 0.3).powi(2) + c.pos[1].powi(2) + (c.pos[2] - 1.0).powi(2)).sqrt() < 0.01,
        "circle end {:?}",
        c.pos
    );
    assert!(each.metrics().drone(1).err_max[0] < 0.1);
}
