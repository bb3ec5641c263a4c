//! Helpers and specs shared by the sweep tests (CPU and GPU).

use quadbatch::sweep::{self, output, GainSetResult, RunOptions, SweepOutcome, SweepSpec};
use std::path::{Path, PathBuf};
use std::sync::atomic::AtomicBool;

pub fn spec(text: &str) -> SweepSpec {
    SweepSpec::from_toml(text, Path::new("<test>")).unwrap_or_else(|e| panic!("{e}"))
}

pub fn run_with(spec: &SweepSpec, opts: &RunOptions) -> SweepOutcome {
    sweep::run(spec, opts, &AtomicBool::new(false), |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

pub fn run(spec: &SweepSpec) -> SweepOutcome {
    run_with(spec, &RunOptions::default())
}

pub fn csv(spec: &SweepSpec, rows: &[GainSetResult]) -> String {
    let names: Vec<_> = spec.dimensions().unwrap().iter().map(|d| d.name).collect();
    output::csv_text(&names, rows)
}

pub fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadbatch-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small sweep with every source of randomness on: LHS gain samples, per-drone spread
/// of parameters, start and wind, gusts and impulses.
pub const RANDOMIZED: &str = r#"
seed = 11
[sim]
duration = 1.0
[sweep]
method = "lhs"
samples = 24
repetitions = 5
[sweep.gains.kp_pos]
min = 3.0
max = 12.0
scale = "log"
[sweep.gains.kd_pos]
min = 2.0
max = 7.0
[sweep.gains.kp_att_rp]
min = 150.0
max = 300.0
[randomize]
common = false
mass = 0.1
inertia = 0.1
thrust_coeff = 0.05
rotor_tau = 0.2
arm_length = 0.05
position = [0.4, 0.4, 0.2]
velocity = [0.2, 0.2, 0.2]
tilt = 0.1
yaw = 0.4
wind = [0.004, 0.004, 0.0]
[disturbance]
gust_std = [0.015, 0.015, 0.01]
gust_tau = 0.5
impulse_rate = 2.0
impulse_force_std = 0.002
impulse_torque_std = 1e-6
"#;

/// A figure-8 `[trajectory]` table.
pub const FIG8: &str = "[trajectory]\nkind = \"figure8\"\ncenter = [0.0, 0.0, 1.0]\na = 1.0\nb = 0.5\nperiod = 2.0\n";
/// A valid LQR weight sweep.
pub const LQR: &str = "[sim]\ncontroller = \"lqr\"\n[sweep]\n[sweep.gains.q_pos]\nvalues = [25.0]\n";
/// A valid planar sweep.
pub const PLANAR_BASE: &str = "[vehicle]\nkind = \"planar\"\n[sweep]\n[sweep.gains.kp_pos_y]\nvalues = [6.0]\n[task]\nstart = [0.0, 1.0, 0.0]\ntarget = [0.0, 1.3, 0.0]\nyaw = 0.0\n";

/// Runs `s` at 1 and 2 threads, and at 2 threads in batches of `small_batch` drones:
/// the CSV bytes must be identical.
pub fn assert_deterministic(s: &SweepSpec, small_batch: usize) -> String {
    let at = |threads: usize, max_batch: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| csv(s, &run_with(s, &RunOptions { max_batch, ..RunOptions::default() }).rows))
    };
    let one = at(1, 1 << 20);
    assert_eq!(one, at(2, 1 << 20), "1 vs 2 threads");
    assert_eq!(one, at(2, small_batch), "one batch vs batches of {small_batch} drones");
    one
}

/// The figure-8 of tests/trajectory.rs with one lap (10 s), a position-gain grid.
pub fn figure8_sweep(feedforward: &str) -> SweepSpec {
    spec(&format!(
        r#"
        seed = 6
        [sim]
        duration = 10.5
        feedforward = "{feedforward}"
        [sweep]
        repetitions = 3
        [sweep.gains.kp_pos]
        values = [4.0, 8.0, 16.0]
        [sweep.gains.kd_pos]
        values = [3.0, 5.0, 8.0]
        [task]
        kind = "trajectory"
        [trajectory]
        kind = "figure8"
        center = [0.0, 0.0, 1.0]
        a = 1.0
        b = 0.5
        period = 5.0
        laps = 1
        [randomize]
        position = [0.02, 0.02, 0.02]
        "#
    ))
}

/// A planar sweep with every source of randomness the planar drone has: LHS gain
/// samples, spread of mass, inertia, arm, rotor lags, start and wind.
pub const PLANAR: &str = r#"
seed = 13
[vehicle]
kind = "planar"
[sim]
duration = 2.0
[sweep]
method = "lhs"
samples = 20
repetitions = 5
[sweep.gains.kp_pos]
min = 3.0
max = 12.0
scale = "log"
[sweep.gains.kd_pos_y]
min = 2.0
max = 7.0
[sweep.gains.kd_att]
min = 20.0
max = 35.0
[task]
start = [0.0, 1.0, 0.0]
target = [0.5, 1.3, 0.0]
[randomize]
common = false
mass = 0.1
inertia = 0.1
rotor_tau = 0.2
arm_length = 0.05
position = [0.3, 0.3, 0.0]
velocity = [0.2, 0.2, 0.0]
tilt = 0.1
wind = [0.003, 0.003, 0.0]
"#;

/// An LQR step with only the position weight swept.
pub fn lqr_step(q_pos: &str) -> SweepSpec {
    spec(&format!(
        r#"
        seed = 9
        [sim]
        controller = "lqr"
        duration = 4.0
        [sweep]
        repetitions = 4
        [sweep.gains.q_pos]
        values = {q_pos}
        [task]
        start = [0.0, 0.0, 1.0]
        target = [1.0, 0.0, 1.5]
        [randomize]
        mass = 0.05
        position = [0.1, 0.1, 0.1]
        "#
    ))
}
