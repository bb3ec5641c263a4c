//! Monte-Carlo gain sweeps: determinism, sharding, hand-checkable rankings, spec errors,
//! CPU ↔ GPU agreement, and the `sweep` / `merge` commands end to end.

use quadbatch::sweep::{self, merge, output, GainSetResult, Metric, RunOptions, Shard, SweepOutcome, SweepSpec};
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, Ordering};

fn spec(text: &str) -> SweepSpec {
    SweepSpec::from_toml(text, Path::new("<test>")).unwrap_or_else(|e| panic!("{e}"))
}

fn run_with(spec: &SweepSpec, opts: &RunOptions) -> SweepOutcome {
    sweep::run(spec, opts, &AtomicBool::new(false), |_| {}).unwrap_or_else(|e| panic!("{e}"))
}

fn run(spec: &SweepSpec) -> SweepOutcome {
    run_with(spec, &RunOptions::default())
}

fn csv(spec: &SweepSpec, rows: &[GainSetResult]) -> String {
    let names: Vec<_> = spec.dimensions().unwrap().iter().map(|d| d.name).collect();
    output::csv_text(&names, rows)
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadbatch-sweep-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// A small sweep with every source of randomness on: LHS gain samples, per-drone spread
/// of parameters, start and wind, gusts and impulses.
const RANDOMIZED: &str = r#"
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

#[test]
fn identical_csv_at_1_and_2_threads_and_any_batch_size() {
    let s = spec(RANDOMIZED);
    let at = |threads: usize, max_batch: usize| {
        let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
        pool.install(|| {
            let out = run_with(&s, &RunOptions { max_batch, ..RunOptions::default() });
            assert_eq!(out.rows.len(), 24);
            csv(&s, &out.rows)
        })
    };
    let one = at(1, 1 << 20);
    assert_eq!(one, at(2, 1 << 20), "1 vs 2 threads");
    // 7 gain sets per batch (35 drones): a different cut into batches, same noise.
    assert_eq!(one, at(2, 35), "one batch vs batches of 7 gain sets");
    // The spread is real: the 5 drones of a gain set do not fly alike.
    let out = run(&s);
    assert!(out.rows.iter().all(|r| r.stats.metric(Metric::RmsError).max > r.stats.metric(Metric::RmsError).p50));
    // A different seed gives different numbers.
    let mut other = s.clone();
    other.seed = 12;
    assert_ne!(one, csv(&other, &run(&other).rows));
}

#[test]
fn common_random_numbers_give_equal_gain_sets_equal_drones() {
    // Two identical gain sets: with common random numbers (and no in-step noise) they
    // fly the very same drones; drawn independently, they do not.
    let text = r#"
        [sim]
        duration = 1.0
        [sweep]
        repetitions = 6
        [sweep.gains.kp_pos]
        values = [6.0, 6.0]
        [randomize]
        mass = 0.1
        position = [0.3, 0.3, 0.2]
    "#;
    let common = run(&spec(text));
    assert_eq!(common.rows[0].stats, common.rows[1].stats);
    let independent = run(&spec(&text.replace("[randomize]", "[randomize]\ncommon = false")));
    assert_ne!(independent.rows[0].stats, independent.rows[1].stats);
}

#[test]
fn sharded_and_merged_equals_unsharded() {
    let s = spec(RANDOMIZED);
    let dir = temp_dir("shards");
    let whole = run(&s);
    let full = output::write(&dir.join("whole"), &s, "<test>", &whole, Vec::new()).unwrap();
    let mut shard_dirs = Vec::new();
    for i in [2, 0, 1] {
        let out =
            run_with(&s, &RunOptions { shard: Shard::new(i, 3).unwrap(), max_batch: 40, ..RunOptions::default() });
        assert_eq!(out.rows.len(), 8, "24 gain sets in 3 shards");
        let d = dir.join(format!("shard{i}"));
        output::write(&d, &s, "<test>", &out, Vec::new()).unwrap();
        shard_dirs.push(d);
    }
    let merged = merge::merge(&shard_dirs, &dir.join("merged")).unwrap();
    let read = |d: &str, f: &str| std::fs::read(dir.join(d).join(f)).unwrap();
    assert_eq!(read("whole", output::CSV_FILE), read("merged", output::CSV_FILE), "CSV bytes");
    for f in full.files.iter().filter(|f| f.ends_with(".png")) {
        assert_eq!(read("whole", f), read("merged", f), "{f}");
    }
    assert_eq!(full.best, merged.best, "same best gain sets");
    assert_eq!(merged.run.gain_sets_done, 24);
    assert_eq!(merged.run.drones, 24 * 5);
    assert!(!merged.run.partial);
    assert_eq!(merged.merged_from.len(), 3);
    // A shard's own CSV ranks within the shard; the merge ranks over all.
    assert_ne!(read("shard0", output::CSV_FILE), read("whole", output::CSV_FILE));

    // Missing and duplicated shards are errors that say which.
    let e = merge::merge(&shard_dirs[..2], &dir.join("bad")).unwrap_err().to_string();
    assert!(e.contains("missing 1/3"), "{e}");
    let dup = vec![shard_dirs[0].clone(), shard_dirs[0].clone(), shard_dirs[1].clone()];
    let e = merge::merge(&dup, &dir.join("bad")).unwrap_err().to_string();
    assert!(e.contains("shard 2/3 is also in"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn stopping_keeps_the_finished_batches_and_marks_them_partial() {
    let s = spec(RANDOMIZED);
    let stop = AtomicBool::new(false);
    // Batches of 4 gain sets; ask to stop during the second batch.
    let opts = RunOptions { max_batch: 20, steps_per_call: 100, ..RunOptions::default() };
    let out = sweep::run(&s, &opts, &stop, |p| {
        if p.drone_steps_done > 20 * 500 + 1 {
            stop.store(true, Ordering::Relaxed);
        }
    })
    .unwrap();
    assert!(out.info.partial);
    assert_eq!(out.rows.len(), 8, "the batch in flight is finished, no new one is started");
    assert_eq!(out.info.gain_sets_done, 8);
    let whole = run(&s);
    assert_eq!(out.rows[..], whole.rows[..8], "the finished gain sets are exact");
    let dir = temp_dir("partial");
    let summary = output::write(&dir, &s, "<test>", &out, Vec::new()).unwrap();
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join(output::SUMMARY_FILE)).unwrap()).unwrap();
    assert_eq!(json["run"]["partial"], true);
    assert_eq!(summary.best.len(), 8.min(s.output.top as usize));
    let _ = std::fs::remove_dir_all(&dir);
}

/// The altitude loop with rotor lag τ (no drag): `z⁽³⁾τ + z̈ + kd ż + kp z = 0`, whose
/// Routh–Hurwitz condition is `kd > τ kp`. `kd_pos_z = 0` lacks the `s` term and is
/// unstable for every `kp > 0`: its oscillation grows like `e^{τ kp t / 2}` until the
/// drone hits the ground. The other gains here satisfy `kd ≥ 4 > τ kp = 1.8`.
#[test]
fn unstable_altitude_gains_crash_and_rank_last() {
    let s = spec(
        r#"
        seed = 5
        [vehicle]
        drag = [0.0, 0.0, 0.0]
        tau_up = 0.05
        tau_down = 0.05
        [sim]
        duration = 10.0
        [sweep]
        repetitions = 4
        [sweep.gains.kp_pos_z]
        values = [16.0, 25.0, 36.0]
        [sweep.gains.kd_pos_z]
        values = [0.0, 4.0, 8.0, 12.0]
        [task]
        start = [0.0, 0.0, 1.0]
        target = [0.0, 0.0, 1.3]
        [randomize]
        position = [0.1, 0.1, 0.1]
    "#,
    );
    let out = run(&s);
    let ranks = sweep::ranks(&out.rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    for (r, rank) in out.rows.iter().zip(ranks) {
        let (kp, kd) = (r.gains[0], r.gains[1]);
        if kd == 0.0 {
            assert_eq!(r.stats.crashed, 4, "kp {kp}, kd 0 must crash: {:?}", r.stats);
            assert!(r.cost.is_infinite());
            assert!(rank > 9, "kp {kp}, kd 0 ranked {rank} of 12");
        } else {
            assert_eq!(r.stats.failure_rate(), 0.0, "kp {kp}, kd {kd} is stable: {:?}", r.stats);
            assert!(r.cost < 0.2, "kp {kp}, kd {kd}: cost {}", r.cost);
        }
    }
}

/// For `z̈ + kd ż + kp z = 0` from `z(0) = Δ, ż(0) = 0` (ω² = kp, ζ = kd / 2ω), by the
/// Lyapunov equation: `∫z² dt = Δ²(1 + 4ζ²)/(4ζω)` and `∫z̈² dt = Δ² ω³/(4ζ)`. The cost
/// `J = ∫z² + c ∫z̈²` has `dJ/dζ = 0` at `ζ² = (1 + c ω⁴)/4`: with `c = 3/kp²` its
/// optimum is exactly critical damping, `kd = 2√kp`. In the sweep, `∫z² = ise` and
/// `∫z̈² = g² T (effort − 1)` (effort relative to hover over the horizon `T`, thrust
/// `m(g + z̈)`, `∫z̈ dt = 0`), so `cost.ise = 1`, `cost.effort = c g² T` rank by `J`.
/// Rotor lag and drag are off so that the loop is that second-order system.
#[test]
fn best_kd_at_fixed_kp_is_critically_damped() {
    for kp in [9.0f64, 16.0, 25.0] {
        let duration = 8.0;
        let c = 3.0 / (kp * kp);
        let s = spec(&format!(
            r#"
            [vehicle]
            tau_up = 0.0
            tau_down = 0.0
            drag = [0.0, 0.0, 0.0]
            [sim]
            duration = {duration}
            ground = false
            [sweep]
            repetitions = 4
            [sweep.gains.kp_pos_z]
            values = [{kp}]
            [sweep.gains.kd_pos_z]
            min = 2.0
            max = 14.0
            steps = 13
            [task]
            start = [0.0, 0.0, 0.1]
            target = [0.0, 0.0, 0.4]
            [randomize]
            position = [0.0, 0.0, 0.1]
            [cost]
            rms_error = 0.0
            ise = 1.0
            effort = {}
            "#,
            c * 9.81 * 9.81 * duration
        ));
        let out = run(&s);
        let best = out.rows.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)).unwrap();
        let critical = 2.0 * kp.sqrt();
        let kd = best.gains[1] as f64;
        assert!((kd - critical).abs() <= 1.0, "kp {kp}: best kd {kd}, critical {critical} (grid step 1)");
        // And the cost really has a minimum there: clearly worse 3 grid steps away.
        let cost_at = |kd: f64| out.rows.iter().find(|r| r.gains[1] as f64 == kd).unwrap().cost;
        assert!(cost_at(critical - 3.0) > best.cost && cost_at(critical + 3.0) > best.cost);
    }
}

/// A figure-8 `[trajectory]` table.
const FIG8: &str = "[trajectory]\nkind = \"figure8\"\ncenter = [0.0, 0.0, 1.0]\na = 1.0\nb = 0.5\nperiod = 2.0\n";
/// A valid LQR weight sweep.
const LQR: &str = "[sim]\ncontroller = \"lqr\"\n[sweep]\n[sweep.gains.q_pos]\nvalues = [25.0]\n";
/// A valid planar sweep.
const PLANAR_BASE: &str = "[vehicle]\nkind = \"planar\"\n[sweep]\n[sweep.gains.kp_pos_y]\nvalues = [6.0]\n[task]\nstart = [0.0, 1.0, 0.0]\ntarget = [0.0, 1.3, 0.0]\nyaw = 0.0\n";

#[test]
fn spec_errors_name_the_key() {
    let base = "[sweep]\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\nsteps = 3\n";
    let cases: &[(&str, &str)] = &[
        ("[sweep]\nbogus = 1\n[sweep.gains.kp_pos]\nvalues = [1.0]\n", "bogus"),
        ("[sweep]\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\nsteps = 3\ncolour = 1\n", "colour"),
        ("[sweep]\n[sweep.gains.kp_pos_xy]\nmin = 3.0\nmax = 2.0\nsteps = 3\n", "sweep.gains.kp_pos_xy.min"),
        ("[sweep]\n[sweep.gains.kd_pos]\nmin = 1.0\nmax = 2.0\nsteps = 0\n", "sweep.gains.kd_pos.steps"),
        ("[sweep]\nrepetitions = 0\n[sweep.gains.kp_pos]\nvalues = [1.0]\n", "sweep.repetitions"),
        ("[sweep]\nrepetitions = -3\n[sweep.gains.kp_pos]\nvalues = [1.0]\n", "sweep.repetitions"),
        ("[sweep]\n[sweep.gains.kp_pos]\nmin = nan\nmax = 2.0\nsteps = 3\n", "sweep.gains.kp_pos.min"),
        ("[sweep]\n[sweep.gains.kp_pos]\nvalues = [1.0, nan]\n", "sweep.gains.kp_pos.values[1]"),
        ("[sweep]\n[sweep.gains.kp_pos]\nmin = 0.0\nmax = 2.0\nsteps = 3\nscale = \"log\"\n", "sweep.gains.kp_pos.min"),
        ("[sweep]\n[sweep.gains.kp_foo]\nvalues = [1.0]\n", "sweep.gains.kp_foo"),
        (
            "[sweep]\n[sweep.gains.kp_pos]\nvalues = [1.0]\n[sweep.gains.kp_pos_z]\nvalues = [1.0]\n",
            "sweep.gains.kp_pos_z",
        ),
        ("[sweep]\nmethod = \"random\"\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\n", "sweep.samples"),
        ("[sweep]\nmethod = \"lhs\"\nsamples = 0\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\n", "sweep.samples"),
        (
            "[sweep]\nmethod = \"sobol\"\nsamples = 8\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\nsteps = 4\n",
            "sweep.gains.kp_pos.steps",
        ),
        ("[sweep]\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\nsteps = 1000000000\n", "sweep.gains.kp_pos.steps"),
        (
            "[sweep]\nmethod = \"random\"\nsamples = 1000000000\n[sweep.gains.kp_pos]\nmin = 1.0\nmax = 2.0\n",
            "sweep.samples",
        ),
        ("[sweep]\nmethod = \"halton\"\n[sweep.gains.kp_pos]\nvalues = [1.0]\n", "halton"),
        ("[sweep]\n", "gains"),
        (&format!("{base}[task]\nkind = \"trajectory\"\n"), "[trajectory] table"),
        (&format!("{base}{FIG8}[task]\nkind = \"trajectory\"\nstart = [0.0, 0.0, 1.0]\n"), "task.start"),
        (&format!("{base}{FIG8}[task]\nkind = \"trajectory\"\ntarget = [0.0, 0.0, 1.0]\n"), "task.target"),
        (&format!("{base}{FIG8}"), "`trajectory`"),
        (&format!("{base}{}[task]\nkind = \"trajectory\"\n", FIG8.replace("a = 1.0", "a = -1.0")), "trajectory.a"),
        (
            &format!("{base}[task]\nkind = \"trajectory\"\n[trajectory]\nkind = \"waypoints\"\npoints = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]\ntimes = [0.0]\n"),
            "trajectory.times",
        ),
        (
            &format!("{base}[task]\nkind = \"trajectory\"\n[trajectory]\nkind = \"waypoints\"\npoints = [[0.0, 0.0, 1.0], [1.0, 0.0, 1.0]]\ntimes = [0.0, -1.0]\n"),
            "trajectory.times[1]",
        ),
        (&format!("{base}{}[task]\nkind = \"trajectory\"\n", FIG8.replace("1.0]", "0.0]")), "`trajectory`"),
        (&format!("{base}[task]\nkind = \"hover\"\ntarget = [0.0, 0.0, 1.0]\n"), "task.target"),
        (&format!("{base}[sim]\ndt = 0.0\n"), "sim.dt"),
        (&format!("{base}[sim]\nduration = -1.0\n"), "sim.duration"),
        (&format!("{base}[sim]\nctrl_decimation = 0\n"), "sim.ctrl_decimation"),
        (&format!("{base}[sim]\ncontroller = \"lqr\"\n"), "sweep.gains.kp_pos"),
        (&format!("{base}[sim]\ncontroller = \"direct\"\n"), "sim.controller"),
        (&format!("{base}[sim]\nfeedforward = \"some\"\n"), "some"),
        (&format!("{base}[lqr]\nq_diag = []\nr_diag = []\n"), "`lqr`"),
        (&format!("{LQR}[lqr]\nq_diag = [1.0]\nr_diag = [1.0, 1.0, 1.0, 1.0]\n"), "lqr.q_diag"),
        (
            &format!("{LQR}[lqr]\nq_diag = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]\nr_diag = [1.0, 0.0, 1.0, 1.0]\n"),
            "lqr.r_diag[1]",
        ),
        (&LQR.replace("q_pos", "kp_pos"), "sweep.gains.kp_pos"),
        (&LQR.replace("[sweep.gains.q_pos]\nvalues = [25.0]", "[sweep.gains.r_thrust]\nvalues = [0.0]"), "sweep.gains.r_thrust.values[0]"),
        (&LQR.replace("[sweep.gains.q_pos]\nvalues = [25.0]", "[sweep.gains.q_att_rp]\nvalues = [-1.0]"), "sweep.gains.q_att_rp.values[0]"),
        (&PLANAR_BASE.replace("kp_pos_y", "kp_pos_z"), "sweep.gains.kp_pos_z"),
        (&PLANAR_BASE.replace("kp_pos_y", "kp_att_roll"), "sweep.gains.kp_att_roll"),
        (&format!("{PLANAR_BASE}[gains]\nkp_pos = [1.0, 1.0, 1.0]\n"), "`gains`"),
        (&PLANAR_BASE.replace("[vehicle]", "[vehicle]\ninertia = [1e-5, 1e-5, 2e-5]"), "vehicle.inertia"),
        (&PLANAR_BASE.replace("[vehicle]", "[vehicle]\npreset = \"hummingbird\""), "vehicle.preset"),
        (&PLANAR_BASE.replace("[vehicle]", "[vehicle]\nmass = 0.0"), "vehicle.mass"),
        (&PLANAR_BASE.replace("[vehicle]", "[sim]\ncontroller = \"lqr\"\n[vehicle]"), "sim.controller"),
        (&PLANAR_BASE.replace("target = [0.0, 1.3, 0.0]", "target = [0.0, 1.3, 1.0]"), "task.target[2]"),
        (&PLANAR_BASE.replace("start = [0.0, 1.0, 0.0]", "start = [0.0, 0.0, 0.0]"), "task.start[1]"),
        (&PLANAR_BASE.replace("yaw = 0.0", "yaw = 0.3"), "task.yaw"),
        (&format!("{PLANAR_BASE}[randomize]\nthrust_coeff = 0.1\n"), "randomize.thrust_coeff"),
        (&format!("{PLANAR_BASE}[randomize]\nyaw = 0.1\n"), "randomize.yaw"),
        (&format!("{PLANAR_BASE}[randomize]\nposition = [0.1, 0.1, 0.1]\n"), "randomize.position[2]"),
        (&format!("{PLANAR_BASE}[disturbance]\nwind = [0.0, 0.0, 0.01]\n"), "disturbance.wind[2]"),
        (&format!("{base}[randomize]\nmass = 1.5\n"), "randomize.mass"),
        (&format!("{base}[randomize]\nposition = [0.0, -1.0, 0.0]\n"), "randomize.position[1]"),
        (&format!("{base}[randomize]\nposition = [0.0, 0.0, 2.0]\n"), "task.start[2]"),
        (&format!("{base}[disturbance]\ngust_std = [0.01, 0.0, 0.0]\n"), "disturbance.gust_tau"),
        (&format!("{base}[cost]\nrms_error = -1.0\n"), "cost.rms_error"),
        (&format!("{base}[cost]\nstatistic = \"p42\"\n"), "p42"),
        (&format!("{base}[vehicle]\nmass = -1.0\n"), "vehicle.mass"),
        (&format!("{base}[gains]\nkd_att = [1.0, nan, 1.0]\n"), "gains.kd_att[1]"),
        (&format!("{base}[output]\nheatmaps = [[\"kp_pos\", \"kd_pos\"]]\n"), "output.heatmaps[0][1]"),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        match SweepSpec::from_toml(text, Path::new("bad.toml")) {
            Ok(_) => panic!("case {k} accepted:\n{text}"),
            Err(e) => {
                let msg = e.to_string();
                assert!(msg.contains(needle), "case {k}: error does not name `{needle}`: {msg}");
                assert!(msg.contains("bad.toml"), "case {k}: error does not name the file: {msg}");
            }
        }
    }
    // And the bases themselves are fine.
    for text in [
        base.to_string(),
        LQR.to_string(),
        PLANAR_BASE.to_string(),
        format!("{base}{FIG8}[task]\nkind = \"trajectory\"\n"),
    ] {
        spec(&text);
    }
    let e = sweep::run(
        &spec(RANDOMIZED),
        &RunOptions { max_batch: 3, ..RunOptions::default() },
        &AtomicBool::new(false),
        |_| {},
    )
    .unwrap_err()
    .to_string();
    assert!(e.contains("max_batch"), "{e}");
    assert!("3/3".parse::<Shard>().is_err() && "1/0".parse::<Shard>().is_err() && "x".parse::<Shard>().is_err());
}

#[test]
fn builtin_and_example_specs_are_valid() {
    let b = SweepSpec::builtin().unwrap();
    assert_eq!(b.gain_set_count().unwrap(), 32 * 32);
    assert_eq!(b.repetitions().unwrap(), 16);
    assert_eq!(b.steps(), 2500);
    assert!(b.config().disturbance.has_gust());
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    for (file, sets) in [
        ("sweep_grid.toml", 8 * 8),
        ("sweep_random.toml", 256),
        ("sweep_lhs.toml", 128),
        ("sweep_figure8.toml", 12 * 12),
        ("sweep_planar.toml", 16 * 16),
        ("sweep_lqr.toml", 10 * 10),
    ] {
        let s = SweepSpec::load(&dir.join(file)).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.gain_set_count().unwrap(), sets, "{file}");
    }
    // Every method gives gain sets inside the ranges; grids hit the ends exactly.
    for method in ["random", "lhs", "sobol"] {
        let s = spec(&format!(
            "[sweep]\nmethod = \"{method}\"\nsamples = 64\n[sweep.gains.kp_pos]\nmin = 2.0\nmax = 20.0\nscale = \"log\"\n[sweep.gains.kd_att_yaw]\nmin = 1.0\nmax = 3.0\n"
        ));
        let sets = sweep::gain_sets(&s).unwrap();
        assert_eq!(sets.len(), 64);
        for g in 0..64 {
            let r = sets.row(g);
            assert!((2.0..=20.0).contains(&r[0]) && (1.0..=3.0).contains(&r[1]), "{method}: {r:?}");
            let gains = *sets.set(g).cascaded().unwrap();
            assert_eq!(gains.kp_pos, [r[0]; 3]);
            assert_eq!(gains.kd_att[2], r[1]);
        }
        // Log scale: about half the samples below the geometric midpoint √40.
        let below = (0..64).filter(|&g| (sets.row(g)[0] as f64) < 40f64.sqrt()).count();
        assert!((20..=44).contains(&below), "{method}: {below} of 64 below the log midpoint");
    }
    let grid = sweep::gain_sets(&b).unwrap();
    assert_eq!(grid.row(0), &[1.0, 0.5]);
    assert_eq!(grid.row(1)[0], 1.0, "the last gain varies fastest");
    assert_eq!(grid.row(32 * 32 - 1), &[40.0, 20.0]);
}

/// CPU ↔ GPU: the same sweep (gusts and impulses on) on both backends. Per-gain-set
/// means of per-drone metrics agree within the engine's named parity tolerances
/// (tests/gpu/parity.rs), loosened where a statistic collects several of them.
#[cfg(feature = "gpu")]
#[test]
fn cpu_and_gpu_sweeps_agree() {
    let Some(ctx) = crate::gpu::context() else { return };
    let s = spec(
        r#"
        seed = 4
        [sim]
        duration = 2.0
        [sweep]
        repetitions = 8
        [sweep.gains.kp_pos]
        values = [4.0, 7.0, 10.0]
        [sweep.gains.kd_pos]
        values = [3.0, 4.5, 6.0]
        [randomize]
        mass = 0.1
        position = [0.3, 0.3, 0.2]
        tilt = 0.1
        [disturbance]
        gust_std = [0.01, 0.01, 0.005]
        gust_tau = 0.5
        impulse_rate = 1.0
        impulse_force_std = 0.002
    "#,
    );
    assert_cpu_gpu_agree(&s, ctx, 40); // two batches: the GPU sees the drone-id offsets too
}

/// Runs `s` on both backends (the GPU in batches of `max_batch` drones) and checks the
/// per-gain-set means within the tolerances of [`cpu_and_gpu_sweeps_agree`].
#[cfg(feature = "gpu")]
fn assert_cpu_gpu_agree(s: &SweepSpec, ctx: std::sync::Arc<quadbatch::gpu::GpuContext>, max_batch: usize) {
    let cpu = run(s);
    let gpu = run_with(
        s,
        &RunOptions {
            backend: Some(quadbatch::BackendKind::Gpu),
            gpu_context: Some(ctx),
            max_batch,
            ..RunOptions::default()
        },
    );
    assert_eq!(gpu.info.backend, "gpu");
    assert_eq!((cpu.info.reduction.as_str(), gpu.info.reduction.as_str()), ("host", "device"));
    // (metric, absolute, relative) tolerance on the per-gain-set mean.
    let tol = [
        (Metric::RmsError, 1e-5, 1e-3),
        (Metric::Ise, 1e-6, 1e-3),
        (Metric::MaxError, 1e-4, 1e-4),
        (Metric::FinalError, 2e-4, 0.0),
        (Metric::SettleTime, 0.05, 0.0),
        (Metric::Effort, 1e-5, 1e-4),
        (Metric::Saturation, 0.02, 0.0),
    ];
    let mut worst = vec![0.0f64; tol.len()];
    for (c, g) in cpu.rows.iter().zip(&gpu.rows) {
        assert_eq!((c.index, &c.gains), (g.index, &g.gains));
        assert_eq!((c.stats.crashed, c.stats.diverged), (g.stats.crashed, g.stats.diverged), "set {}", c.index);
        for (k, &(m, abs, rel)) in tol.iter().enumerate() {
            let (a, b) = (c.stats.metric(m).mean, g.stats.metric(m).mean);
            let d = (a - b).abs();
            worst[k] = worst[k].max(d);
            assert!(d <= abs + rel * a.abs(), "set {} {}: cpu {a}, gpu {b}, diff {d}", c.index, m.name());
        }
        assert!((c.cost - g.cost).abs() <= 1e-5 + 1e-3 * c.cost, "set {}: cost {} vs {}", c.index, c.cost, g.cost);
    }
    println!("cpu vs gpu ({}): worst mean differences {worst:?}", gpu.info.backend_note);
}

/// CPU ↔ GPU for the newer sweep kinds: a figure-8 trajectory with gusts, LQR weights
/// (a `K` per gain set) and the planar drone.
#[cfg(feature = "gpu")]
#[test]
fn cpu_and_gpu_agree_on_trajectory_lqr_and_planar_sweeps() {
    let Some(ctx) = crate::gpu::context() else { return };
    let mut traj = figure8_sweep("full");
    traj.sim.duration = 3.0;
    traj.disturbance.gust_std = [0.003, 0.003, 0.002];
    traj.disturbance.gust_tau = 0.5;
    assert_cpu_gpu_agree(&traj, ctx.clone(), 9);
    let mut lqr = lqr_step("[2.0, 8.0, 32.0]");
    lqr.sim.duration = 2.0;
    assert_cpu_gpu_agree(&lqr, ctx.clone(), 8);
    let mut planar = spec(PLANAR);
    planar.sim.duration = 1.0;
    assert_cpu_gpu_agree(&planar, ctx, 25);
}

fn quadbatch(args: &[&str]) -> (i32, String, String) {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_quadbatch")).args(args).output().expect("run quadbatch");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn sweep_and_merge_commands_end_to_end() {
    let dir = temp_dir("cli");
    let spec_path = dir.join("tiny.toml");
    std::fs::write(
        &spec_path,
        "seed = 3\n[sim]\nduration = 0.5\n[sweep]\nrepetitions = 3\n[sweep.gains.kp_pos]\nmin = 2.0\nmax = 12.0\nsteps = 5\n[sweep.gains.kd_pos]\nvalues = [2.0, 4.0, 6.0]\n[randomize]\nposition = [0.2, 0.2, 0.1]\n[output]\ntop = 4\n",
    )
    .unwrap();
    let p = |d: &Path| d.to_str().unwrap().to_string();
    let (spec_s, whole) = (p(&spec_path), p(&dir.join("whole")));
    let (code, out, err) = quadbatch(&["sweep", &spec_s, "--out", &whole]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("rank") && out.contains("kp_pos") && out.contains("drone-steps/s"), "{out}");
    let table_rows = out.lines().filter(|l| l.starts_with(|c: char| c.is_ascii_digit()) && l.contains(" %")).count();
    assert_eq!(table_rows, 4, "top 4 rows:\n{out}");

    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("whole/summary.json")).unwrap()).unwrap();
    assert_eq!(summary["run"]["partial"], false);
    assert_eq!(summary["run"]["gain_sets_done"], 15);
    assert_eq!(summary["run"]["drone_steps"], 15 * 3 * 250);
    assert_eq!(summary["seed"], 3);
    assert_eq!(summary["spec"]["sweep"]["repetitions"], 3);
    assert_eq!(summary["best"].as_array().unwrap().len(), 4);
    assert_eq!(summary["best"][0]["rank"], 1);
    assert!(summary["run"]["drone_steps_per_s"].as_f64().unwrap() > 0.0);
    assert_eq!(summary["quadbatch_version"], env!("CARGO_PKG_VERSION"));

    let csv = std::fs::read_to_string(dir.join("whole/gain_sets.csv")).unwrap();
    let lines: Vec<&str> = csv.lines().collect();
    assert_eq!(lines.len(), 16);
    assert!(lines[0].starts_with("index,kp_pos,kd_pos,drones,crashed,diverged,failure_rate,rms_error_mean"));
    let mut ranks: Vec<u32> = lines[1..].iter().map(|l| l.rsplit(',').next().unwrap().parse().unwrap()).collect();
    ranks.sort();
    assert_eq!(ranks, (1..=15).collect::<Vec<_>>());

    let png = std::fs::File::open(dir.join("whole/heatmap_kp_pos_kd_pos.png")).unwrap();
    let mut reader = png::Decoder::new(std::io::BufReader::new(png)).read_info().unwrap();
    let mut buf = vec![0; reader.output_buffer_size().unwrap()];
    let info = reader.next_frame(&mut buf).unwrap();
    assert!(info.width > 200 && info.height > 200, "{}×{}", info.width, info.height);
    let colours: std::collections::BTreeSet<&[u8]> = buf[..info.buffer_size()].chunks(3).collect();
    assert!(colours.len() > 10, "a heat map has many colours, got {}", colours.len());

    // Two shards and a merge give the same CSV bytes.
    let (s0, s1, merged) = (p(&dir.join("s0")), p(&dir.join("s1")), p(&dir.join("merged")));
    for (shard, d) in [("0/2", &s0), ("1/2", &s1)] {
        let (code, _, err) = quadbatch(&["sweep", &spec_s, "--out", d, "--shard", shard, "--max-batch", "6"]);
        assert_eq!(code, 0, "{err}");
    }
    let (code, out, err) = quadbatch(&["merge", &s0, &s1, "--out", &merged]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("rank"), "{out}");
    assert_eq!(std::fs::read_to_string(dir.join("merged/gain_sets.csv")).unwrap(), csv);

    // A bad spec is an error naming the key, not a panic; the built-in spec prints.
    std::fs::write(dir.join("bad.toml"), "[sweep]\nrepetitions = 0\n[sweep.gains.kp_pos]\nvalues = [1.0]\n").unwrap();
    let (code, _, err) = quadbatch(&["sweep", &p(&dir.join("bad.toml")), "--out", &p(&dir.join("never"))]);
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("sweep.repetitions") && !err.contains("panicked"), "{err}");
    let (code, _, err) = quadbatch(&["sweep", &spec_s, "--shard", "2/2"]);
    assert_eq!(code, 2, "{err}");
    let (code, out, _) = quadbatch(&["sweep", "--print-spec"]);
    assert_eq!(code, 0);
    assert_eq!(SweepSpec::from_toml(&out, Path::new("printed")).unwrap(), SweepSpec::builtin().unwrap());
    let _ = std::fs::remove_dir_all(&dir);
}

/// Runs `s` at 1 and 2 threads, and at 2 threads in batches of `small_batch` drones:
/// the CSV bytes must be identical.
fn assert_deterministic(s: &SweepSpec, small_batch: usize) -> String {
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
fn figure8_sweep(feedforward: &str) -> SweepSpec {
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

/// Without feed-forward, each axis of the PD position loop tracks a sinusoid of
/// amplitude `A` and frequency `ω` with the error `A ω² / |kp − ω² + i kd ω|` (the
/// transfer function `s² / (s² + kd s + kp)` from reference to error); the figure-8 is
/// `x = sin φ`, `y = 0.25 sin 2φ` with `φ̇ = 2π/5 s` at full speed, RMS = amplitude/√2.
/// The one-lap flight is all ramps (speed up, then down, then held), which scales every
/// gain set's error by about the same factor (measured 0.55–0.58). So, with feed-forward
/// off, the sweep must rank the gain sets exactly in the order of this formula, with
/// measured/predicted ratios within 15 % of each other; and the flatness feed-forward
/// must beat "off" by at least the margin tests/trajectory.rs shows for the preset's
/// gains (full < ¼ of off) on every gain set, the best full-feed-forward gain set
/// tracking to under 1 cm RMS (measured 3.2 mm).
#[test]
fn figure8_sweep_ranks_by_tracking_error_and_feedforward_wins() {
    let off = run(&figure8_sweep("off"));
    let full = run(&figure8_sweep("full"));
    let w = std::f64::consts::TAU / 5.0;
    let predicted = |kp: f64, kd: f64| {
        let axis = |a: f64, w: f64| a * w * w / ((kp - w * w).powi(2) + (kd * w).powi(2)).sqrt();
        ((axis(1.0, w).powi(2) + axis(0.25, 2.0 * w).powi(2)) / 2.0).sqrt()
    };
    let mut ratios = Vec::new();
    for (o, f) in off.rows.iter().zip(&full.rows) {
        let (kp, kd) = (o.gains[0] as f64, o.gains[1] as f64);
        let (eo, ef) = (o.stats.metric(Metric::RmsError).mean, f.stats.metric(Metric::RmsError).mean);
        println!("kp {kp} kd {kd}: off {eo:.4} (predicted {:.4} at full speed), full {ef:.4}", predicted(kp, kd));
        assert_eq!(o.stats.failure_rate() + f.stats.failure_rate(), 0.0, "kp {kp} kd {kd}");
        assert!(ef < 0.25 * eo, "kp {kp} kd {kd}: full feed-forward {ef} vs off {eo}");
        ratios.push(eo / predicted(kp, kd));
    }
    let (lo, hi) = ratios.iter().fold((f64::INFINITY, 0.0f64), |(l, h), &r| (l.min(r), h.max(r)));
    assert!(hi < 1.15 * lo && hi < 1.0, "measured / predicted off errors: {ratios:?}");
    let order = |key: &dyn Fn(&GainSetResult) -> f64| {
        let mut idx: Vec<usize> = (0..off.rows.len()).collect();
        idx.sort_by(|&a, &b| key(&off.rows[a]).total_cmp(&key(&off.rows[b])));
        idx
    };
    assert_eq!(
        order(&|r| r.cost),
        order(&|r| predicted(r.gains[0] as f64, r.gains[1] as f64)),
        "feed-forward off: the sweep ranks as linear theory predicts"
    );
    let best = full.rows.iter().min_by(|a, b| a.cost.total_cmp(&b.cost)).unwrap();
    assert!(best.cost < 0.01, "best full feed-forward gain set: {:?} RMS {}", best.gains, best.cost);

    // With gusts and independent drones, the trajectory sweep is deterministic too.
    let mut gusty = figure8_sweep("full");
    gusty.randomize.common = false;
    gusty.disturbance.gust_std = [0.003, 0.003, 0.002];
    gusty.disturbance.gust_tau = 0.5;
    gusty.sim.duration = 3.0;
    assert_deterministic(&gusty, 6);
}

/// A planar sweep with every source of randomness the planar drone has: LHS gain
/// samples, spread of mass, inertia, arm, rotor lags, start and wind.
const PLANAR: &str = r#"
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

#[test]
fn planar_sweep_is_deterministic_and_spread() {
    let s = spec(PLANAR);
    let one = assert_deterministic(&s, 15);
    assert!(one.starts_with("index,kp_pos,kd_pos_y,kd_att,drones"), "{}", &one[..60]);
    let out = run(&s);
    assert_eq!(out.rows.len(), 20);
    assert!(out.info.backend_note.contains("planar"), "{}", out.info.backend_note);
    for r in &out.rows {
        let rms = r.stats.metric(Metric::RmsError);
        assert_eq!(r.stats.failure_rate(), 0.0, "{:?}", r);
        assert!(rms.max > rms.p50, "the 5 drones of a gain set differ: {rms:?}");
        // The 0.58 m step from a start spread by ±0.3 m: the RMS error over 2 s is a
        // sizeable fraction of the step, and the effort is about hover's.
        assert!((0.05..0.6).contains(&rms.mean), "{rms:?}");
        let effort = r.stats.metric(Metric::Effort).mean;
        assert!((0.9..1.5).contains(&effort), "effort relative to hover {effort}");
    }
    let mut other = s.clone();
    other.seed = 14;
    assert_ne!(one, csv(&other, &run(&other).rows));
}

/// The planar altitude loop with rotor lag τ: `τ y⁽³⁾ + ÿ + (kd + c/m) ẏ + kp y = 0`
/// (c/m ≈ 0.2 1/s: the preset's drag along the thrust axis) is stable iff
/// `kd + c/m > τ kp` (Routh–Hurwitz). With τ = 0.05 s and kp ≥ 25, `kd_pos_y = 0`
/// violates it (the oscillation grows like `e^{(τ kp − c/m) t / 2}`, ≥ e^5 in 10 s) and
/// must crash into the ground (y = 0); kd ≥ 4 satisfies it.
#[test]
fn unstable_planar_altitude_gains_crash_and_rank_last() {
    let s = spec(
        r#"
        [vehicle]
        kind = "planar"
        tau_up = 0.05
        tau_down = 0.05
        [sim]
        duration = 10.0
        [sweep]
        repetitions = 4
        [sweep.gains.kp_pos_y]
        values = [25.0, 36.0]
        [sweep.gains.kd_pos_y]
        values = [0.0, 4.0, 8.0]
        [task]
        start = [0.0, 1.0, 0.0]
        target = [0.0, 1.3, 0.0]
        [randomize]
        position = [0.1, 0.1, 0.0]
        "#,
    );
    let out = run(&s);
    let ranks = sweep::ranks(&out.rows.iter().map(|r| r.cost).collect::<Vec<_>>());
    for (r, rank) in out.rows.iter().zip(ranks) {
        let (kp, kd) = (r.gains[0], r.gains[1]);
        println!("kp {kp} kd {kd}: {:?} cost {} rank {rank}", (r.stats.crashed, r.stats.diverged), r.cost);
        if kd == 0.0 {
            assert_eq!(r.stats.crashed, 4, "kp {kp}, kd 0 must crash: {:?}", r.stats);
            assert!(r.cost.is_infinite());
            assert!(rank > 4, "kp {kp}, kd 0 ranked {rank} of 6");
        } else {
            assert_eq!(r.stats.failure_rate(), 0.0, "kp {kp}, kd {kd} is stable: {:?}", r.stats);
            assert!(r.cost < 0.2, "kp {kp}, kd {kd}: cost {}", r.cost);
        }
    }
}

/// An LQR step with only the position weight swept.
fn lqr_step(q_pos: &str) -> SweepSpec {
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

/// For the double integrator `ẍ = u` with `Q = diag(q, q_v)`, `R = r`, LQR gives
/// `k_p = √(q/r)`, `k_d = √(q_v/r + 2 k_p)` (tests in src/control/lqr.rs): raising the
/// position weight raises the loop's natural frequency `k_p^{1/2} ∝ q^{1/4}`. The hover
/// linearization's translational loops are that chain behind the attitude loop, so a
/// larger `q_pos` must lower the RMS error and the settle time of a step.
#[test]
fn lqr_position_weight_speeds_up_the_step() {
    let s = lqr_step("[0.5, 2.0, 8.0, 32.0]");
    let out = run(&s);
    assert_eq!(out.info.backend, "cpu");
    for w in out.rows.windows(2) {
        let (a, b) = (&w[0].stats, &w[1].stats);
        let (ra, rb) = (a.metric(Metric::RmsError).mean, b.metric(Metric::RmsError).mean);
        let (sa, sb) = (a.metric(Metric::SettleTime).mean, b.metric(Metric::SettleTime).mean);
        println!(
            "q_pos {} -> {}: rms {ra:.4} -> {rb:.4}, settle {sa:.3} -> {sb:.3}, failed {} {}, sat {}",
            w[0].gains[0],
            w[1].gains[0],
            a.failure_rate(),
            b.failure_rate(),
            b.metric(Metric::Saturation).mean
        );
        assert_eq!(a.failure_rate() + b.failure_rate(), 0.0);
        assert!(rb < ra, "q_pos {} -> {}: rms {ra} -> {rb}", w[0].gains[0], w[1].gains[0]);
        assert!(sb < sa, "q_pos {} -> {}: settle {sa} -> {sb}", w[0].gains[0], w[1].gains[0]);
    }
    assert_deterministic(&s, 8);

    // q_pos = 0 leaves the positions (integrators) out of the cost: (A, Q) is not
    // detectable and the design fails, with an error naming the gain set and weight.
    let e = sweep::run(&lqr_step("[25.0, 0.0]"), &RunOptions::default(), &AtomicBool::new(false), |_| {})
        .unwrap_err()
        .to_string();
    assert!(e.contains("lqr") && e.contains("gain set 1") && e.contains("q_pos = 0"), "{e}");
}

/// Random gusts on the planar drone: the planar batch supports them, so the sweep flies
/// them.
#[test]
fn planar_gusts_are_flown_or_rejected_by_key() {
    let text = format!("{PLANAR_BASE}[disturbance]\ngust_std = [0.003, 0.003, 0.0]\ngust_tau = 0.5\n");
    let spec = SweepSpec::from_toml(&text, Path::new("gusty.toml")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(run(&spec).rows.len(), 1);
}

// ---------------------------------------------------------------------------------------
// The device reduction (`shaders/reduce.wgsl`) against the host's on the same GPU batch.

/// Worst differences of device vs host summaries: per metric, `[mean relative, p50,
/// p90, max]` (relative, 0 where both are 0).
#[cfg(feature = "gpu")]
type Worst = [[f64; 4]; quadbatch::sweep::METRICS];

/// Checks the device reduction against the host's: counts exactly, `NaN` summaries
/// where every drone failed, means within 1e-5 relative (+1e-9 absolute), p50 / p90 /
/// max bit-exact for the metrics that are stored per drone as they are (ISE, max error,
/// settle time) and within 1e-6 relative (a few `f32` roundings) for the derived ones
/// (RMS, final error, effort, saturation: divided, squared or square-rooted in `f32` on
/// the device, in `f64` on the host).
#[cfg(feature = "gpu")]
fn assert_reductions_agree(device: &[sweep::GainSetStats], host: &[sweep::GainSetStats], worst: &mut Worst) {
    assert_eq!(device.len(), host.len(), "gain sets");
    for (s, (d, h)) in device.iter().zip(host).enumerate() {
        assert_eq!((d.drones, d.crashed, d.diverged), (h.drones, h.crashed, h.diverged), "set {s} counts");
        for (k, m) in Metric::ALL.iter().enumerate() {
            let (ds, hs) = (d.metrics[k].to_array(), h.metrics[k].to_array());
            if h.survived() == 0 {
                assert!(ds.iter().chain(&hs).all(|x| x.is_nan()), "set {s} {}: all failed: {ds:?} {hs:?}", m.name());
                continue;
            }
            let exact = matches!(m, Metric::Ise | Metric::MaxError | Metric::SettleTime);
            for f in 0..4 {
                let (a, b) = (ds[f], hs[f]);
                let d = (a - b).abs();
                let rel = if d == 0.0 { 0.0 } else { d / b.abs().max(f64::MIN_POSITIVE) };
                worst[k][f] = worst[k][f].max(rel);
                let ok = match (f, exact) {
                    (0, _) => d <= 1e-9 + 1e-5 * b.abs(),
                    (_, true) => a.to_bits() == b.to_bits(),
                    (_, false) => d <= 1e-6 * b.abs(),
                };
                assert!(ok, "set {s} {} {}: device {a}, host {b}", m.name(), sweep::Summary::FIELDS[f]);
            }
        }
    }
}

/// `sets` gain sets × `reps` drones of the Crazyflie, each set its own position gain,
/// masses and starts spread per drone; in set 1 the first three drones start below the
/// ground (crash) and the next two spin too fast (diverge); every drone of set 3 fails.
#[cfg(feature = "gpu")]
fn failing_batch(sets: usize, reps: usize) -> quadbatch::SimBuilder {
    use quadbatch::{InitialState, PerDrone, Preset, Setpoint, Sim, SimConfig};
    let n = sets * reps;
    let base = Preset::Crazyflie.params();
    let params =
        (0..n).map(|i| quadbatch::QuadParams { mass: base.mass * (1.0 + 0.1 * (i as f32 * 0.7).sin()), ..base });
    let gains = (0..n).map(|i| {
        let mut g = Preset::Crazyflie.gains();
        g.kp_pos = g.kp_pos.map(|k| k * (0.6 + 0.15 * (i / reps) as f32));
        g
    });
    let initial = (0..n).map(|i| {
        let (set, r) = (i / reps, i % reps);
        let f = i as f32;
        let mut s = InitialState::at([0.3 * (f * 1.3).sin(), 0.3 * (f * 2.1).cos(), 1.0 + 0.2 * (f * 0.9).sin()]);
        if (set == 1 && r < 3) || (set == 3 && r % 2 == 0) {
            s.position[2] = -1.0; // below the ground: crashed
        } else if (set == 1 && r < 5) || set == 3 {
            s.omega = [500.0, 0.0, 0.0]; // above max_rate: diverged
        }
        s
    });
    let config = SimConfig { ground_z: Some(-0.5), ..SimConfig::default() };
    Sim::builder(n)
        .params(PerDrone::each(params.collect()))
        .gains(PerDrone::each(gains.collect()))
        .initial(PerDrone::each(initial.collect()))
        .setpoints(Setpoint::at([0.0, 0.0, 1.0], 0.0))
        .config(config)
        .backend(quadbatch::BackendKind::Gpu)
}

#[cfg(feature = "gpu")]
#[test]
fn sweep_device_reduction_matches_the_host_with_failures() {
    let Some(ctx) = crate::gpu::context() else { return };
    let mut worst: Worst = Default::default();
    // Segments of 1 to 256 invocations, several workgroups (40 sets of 12 fill 2.5 of
    // them), sets smaller and larger than a power of two.
    for (sets, reps) in [(7, 12), (40, 12), (5, 64), (2, 256), (3, 129), (5, 100), (300, 1), (9, 3)] {
        let mut sim = failing_batch(sets, reps).gpu_context(ctx.clone()).build().unwrap_or_else(|e| panic!("{e}"));
        sim.step_on_device(300).unwrap();
        let device = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
        let host = sim.reduce_gain_sets_on_host(reps).unwrap();
        let want = (reps.min(3) as u32, reps.clamp(3, 5) as u32 - 3);
        assert_eq!((host[1].crashed, host[1].diverged), want, "set 1's failures");
        assert!(sets < 4 || host[3].survived() == 0, "set 3 all failed");
        assert_reductions_agree(&device, &host, &mut worst);
        // The host copy is current now: the device still reduces the same values.
        let again = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
        assert_eq!(format!("{again:?}"), format!("{device:?}"), "NaN != NaN: compared as text");
    }
    println!("device vs host reduction, worst relative [mean, p50, p90, max] per metric: {worst:?}");
}

#[cfg(feature = "gpu")]
#[test]
fn sweep_device_reduction_falls_back_or_follows_the_slabs() {
    use quadbatch::gpu::GpuOptions;
    let Some(ctx) = crate::gpu::context() else { return };
    // More drones per gain set than the device sorts: the host's job.
    let mut sim = failing_batch(2, 300).gpu_context(ctx.clone()).build().unwrap();
    sim.step_on_device(20).unwrap();
    assert!(sim.reduce_gain_sets_on_device(300).unwrap().is_none(), "300 > REDUCE_MAX_REPS");
    assert!(sim.reduce_gain_sets_on_device(0).unwrap().is_none());
    assert!(sim.reduce_gain_sets_on_device(7).unwrap().is_none(), "7 does not divide 600");
    assert_eq!(sim.reduce_gain_sets_on_host(300).unwrap().len(), 2);
    // Per-drone models (220 bytes) are the widest binding: 40 drones per sub-batch.
    let small = std::sync::Arc::new(
        ctx.with_options(GpuOptions { max_binding_bytes: Some(40 * 220 + 100), ..GpuOptions::default() }),
    );
    let mut sim = failing_batch(12, 10).gpu_context(small).build().unwrap();
    sim.step_on_device(200).unwrap();
    // Sets of 10 fit the 40-drone slabs; sets of 12 would straddle two.
    let device = sim.reduce_gain_sets_on_device(10).unwrap().expect("sets of 10 align with the slabs");
    assert!(sim.reduce_gain_sets_on_device(12).unwrap().is_none(), "a set of 12 straddles two slabs");
    let host = sim.reduce_gain_sets_on_host(10).unwrap();
    assert_reductions_agree(&device, &host, &mut Default::default());
}

#[cfg(feature = "gpu")]
#[test]
fn sweep_device_reduction_of_the_planar_drone_matches_the_host() {
    use quadbatch::planar::{PlanarInitialState, PlanarPreset, PlanarReference, PlanarSim};
    use quadbatch::PerDrone;
    let Some(ctx) = crate::gpu::context() else { return };
    let (sets, reps) = (4, 16);
    let n = sets * reps;
    let base = PlanarPreset::Crazyflie.params();
    let params =
        (0..n).map(|i| quadbatch::planar::PlanarParams { mass: base.mass * (1.0 + 0.1 * (i as f32).cos()), ..base });
    let initial = (0..n).map(|i| {
        let f = i as f32;
        let mut s = PlanarInitialState::at([0.4 * (f * 1.7).sin(), 1.0 + 0.3 * (f * 0.8).cos()]);
        if (i / reps == 1 && i % reps < 4) || i / reps == 2 {
            s.omega = 500.0; // diverged
        }
        s
    });
    let mut sim = PlanarSim::builder(n)
        .params(PerDrone::each(params.collect()))
        .initial(PerDrone::each(initial.collect()))
        .setpoints(PlanarReference::at([0.0, 1.0]))
        .backend(quadbatch::BackendKind::Gpu)
        .gpu_context(ctx)
        .build()
        .unwrap_or_else(|e| panic!("{e}"));
    sim.step_on_device(300).unwrap();
    let device = sim.reduce_gain_sets_on_device(reps).unwrap().expect("reduced on the device");
    let host = sim.reduce_gain_sets_on_host(reps).unwrap();
    assert_eq!((host[1].diverged, host[2].survived()), (4, 0));
    let mut worst: Worst = Default::default();
    assert_reductions_agree(&device, &host, &mut worst);
    println!("planar device vs host reduction, worst relative [mean, p50, p90, max]: {worst:?}");
}
