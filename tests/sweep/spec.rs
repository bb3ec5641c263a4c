//! Sweep specs: errors name the key; the built-in and example specs are valid.

use crate::common::sweep::*;
use quadbatch::sweep::{self, RunOptions, Shard, SweepSpec};
use std::path::Path;
use std::sync::atomic::AtomicBool;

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
