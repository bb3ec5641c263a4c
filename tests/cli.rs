//! The command-line tool, run as a user would.

use crate::common::quadbatch;

#[test]
fn run_json_reports_a_converged_default() {
    let (code, out, err) = quadbatch(&["run", "--drones", "256", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    assert_eq!(v["drones"], 256);
    assert_eq!(v["converged"], 256, "{v}");
    assert_eq!(v["diverged"], 0);
    let rms = v["rms_position_error_m"].as_f64().unwrap();
    // Drones start up to ±1 m, ±0.5 m away and settle in ~1.5 s of 5 s: RMS ~0.1–0.5 m.
    assert!(rms > 0.05 && rms < 0.6, "rms {rms}");
    assert!(v["wall_s"].as_f64().unwrap() > 0.0);
}

#[test]
fn run_flies_the_figure8_example_and_reports_its_tracking_error() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/figure8.toml");
    let (code, out, err) = quadbatch(&["run", path, "--drones", "64", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    // 2 laps + 5 s of ramps + 1 s hold at 500 Hz.
    assert_eq!(v["steps"], 8000);
    assert_eq!(v["converged"], 64, "{v}");
    let rms = v["rms_position_error_m"].as_f64().unwrap();
    // Feed-forward tracking under the example's gusts: about 1.4 cm (3 mm without gusts).
    assert!(rms > 0.001 && rms < 0.03, "rms {rms}");
    // Without feed-forward the same file tracks an order of magnitude worse.
    let dir = std::env::temp_dir().join(format!("quadbatch-f8-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let text = std::fs::read_to_string(path).unwrap().replace("feedforward = \"full\"", "feedforward = \"off\"");
    let off = dir.join("figure8_off.toml");
    std::fs::write(&off, text).unwrap();
    let (code, out, err) = quadbatch(&["run", off.to_str().unwrap(), "--drones", "64", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let rms_off = v["rms_position_error_m"].as_f64().unwrap();
    assert!(rms_off > 5.0 * rms, "off {rms_off} vs full {rms}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn bad_trajectory_tables_name_the_key() {
    let dir = std::env::temp_dir().join(format!("quadbatch-badtraj-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    for (body, key) in [
        ("[trajectory]\nkind = \"circle\"\nradius = -1.0\n", "trajectory.radius"),
        ("[trajectory]\nkind = \"figure8\"\nlaps = 0\n", "figure8.laps"),
        (
            "[trajectory]\nkind = \"waypoints\"\npoints = [[0.0,0.0,1.0],[1.0,0.0,1.0]]\ntimes = [0.0, 0.0]\n",
            "trajectory.times[1]",
        ),
        ("[trajectory]\nkind = \"spiral\"\n", "spiral"),
        ("[trajectory]\nkind = \"circle\"\nradious = 1.0\n", "radious"),
    ] {
        let f = dir.join("bad.toml");
        std::fs::write(&f, body).unwrap();
        let (code, _, err) = quadbatch(&["run", f.to_str().unwrap(), "--drones", "4"]);
        assert_ne!(code, 0, "{body}");
        assert!(err.contains(key), "{body}: {err}");
    }
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn run_reads_the_example_scenario() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/step_response.toml");
    let (code, out, err) = quadbatch(&["run", path, "--drones", "512", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["steps"], 3000);
    assert_eq!(v["converged"], 512, "{v}");
    let (code, out, _) = quadbatch(&["run", path, "--drones", "64"]);
    assert_eq!(code, 0);
    assert!(out.contains("converged  64 / 64") && out.contains("RMS position error"), "{out}");
}

#[test]
fn malformed_scenarios_name_the_key() {
    let dir = std::env::temp_dir().join(format!("quadbatch-cli-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let cases = [
        ("drones = 4\n[vehicle]\nmas = 1.0\n", "mas"),
        ("[vehicle]\nmass = -1.0\n", "vehicle.mass"),
        ("[sim]\nintegrator = \"rk5\"\n", "rk5"),
        ("[gains]\nkp_pos = [1.0, 2.0]\n", "kp_pos"),
        ("[sim]\ndt = 0.0\n", "config.dt"),
        ("drones = 0\n", "drones"),
        ("[initial]\nposition_spread = [1.0, -1.0, 0.0]\n", "initial.position_spread[1]"),
        ("this is not toml", "expected"),
    ];
    for (k, (text, needle)) in cases.iter().enumerate() {
        let path = dir.join(format!("bad{k}.toml"));
        std::fs::write(&path, text).unwrap();
        let (code, _, err) = quadbatch(&["run", path.to_str().unwrap()]);
        assert_eq!(code, 2, "case {k}: {err}");
        assert!(err.contains(needle), "case {k}: error does not name `{needle}`:\n{err}");
        assert!(!err.contains("panicked"), "{err}");
    }
    let (code, _, err) = quadbatch(&["run", "/nonexistent/scenario.toml"]);
    assert_eq!(code, 2);
    assert!(err.contains("nonexistent"), "{err}");
}

#[test]
fn bench_json_has_the_documented_fields() {
    let (code, out, err) = quadbatch(&[
        "bench",
        "--backend",
        "cpu",
        "--drones",
        "64,1024",
        "--integrator",
        "rk4,euler",
        "--min-time",
        "0.05",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 4);
    for v in &lines {
        for key in ["backend", "drones", "steps", "integrator", "controller", "drone_steps_per_s"] {
            assert!(!v[key].is_null(), "missing {key} in {v}");
        }
        assert_eq!(v["backend"], "cpu");
        assert!(v["drone_steps_per_s"].as_f64().unwrap() > 0.0);
    }
    assert_eq!(lines[0]["integrator"], "rk4");
    assert_eq!(lines[3]["integrator"], "euler");
    assert_eq!(lines[1]["drones"], 1024);
    // Every record names its machine: the processor model as the OS reports it and the
    // cores the process may use.
    let cores = std::thread::available_parallelism().unwrap().get();
    let model = std::fs::read_to_string("/proc/cpuinfo").ok().and_then(|info| {
        info.lines().find(|l| l.starts_with("model name")).map(|l| l.split_once(':').unwrap().1.trim().to_string())
    });
    for v in &lines {
        assert_eq!(v["cores"], cores, "{v}");
        let reported = v["cpu_model"].as_str().unwrap();
        match &model {
            Some(m) => {
                assert_eq!(reported.split_whitespace().collect::<Vec<_>>(), m.split_whitespace().collect::<Vec<_>>())
            }
            None => assert!(!reported.is_empty()),
        }
    }
}

#[test]
fn bench_runs_each_controller_and_rejects_unknown_ones() {
    let args = ["bench", "--drones", "64", "--integrator", "rk4", "--min-time", "0.02", "--json", "--controller"];
    let (code, out, err) = quadbatch(&[&args[..], &["lqr,direct,cascaded"]].concat());
    assert_eq!(code, 0, "{err}");
    let controllers: Vec<String> = out
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()["controller"].as_str().unwrap().to_string())
        .collect();
    assert_eq!(controllers, ["lqr", "direct", "cascaded"]);
    let (code, _, err) = quadbatch(&[&args[..], &["pid"]].concat());
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("unknown controller `pid`") && err.contains("lqr"), "{err}");
    let (code, out, err) = quadbatch(&[
        "bench",
        "--drones",
        "64",
        "--integrator",
        "euler",
        "--min-time",
        "0.02",
        "--json",
        "--no-controller",
    ]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("\"controller\":\"direct\""), "{out}");
}

#[test]
fn lqr_prints_gain_and_hurwitz_eigenvalues() {
    let (code, out, err) = quadbatch(&[
        "lqr",
        "--vehicle",
        "quadrotor",
        "--preset",
        "crazyflie",
        "--mass",
        "0.027",
        "--inertia",
        "1.4e-5,1.4e-5,2.17e-5",
        "--q-diag",
        "1,1,1,1,1,1,1,1,1,1,1,1",
        "--r-diag",
        "1,1,1,1",
        "--json",
    ]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    let k = v["K"].as_array().unwrap();
    assert_eq!((k.len(), k[0].as_array().unwrap().len()), (4, 12));
    // With Q = I, R = I the altitude gain on z is sqrt(q/r) = 1 (a decoupled double
    // integrator through 1/m: K_z = sqrt(q_z/r) exactly).
    assert!((k[0][2].as_f64().unwrap() - 1.0).abs() < 1e-9, "{}", k[0][2]);
    let ev = v["eigenvalues"].as_array().unwrap();
    assert_eq!(ev.len(), 12);
    assert!(ev.iter().all(|e| e[0].as_f64().unwrap() < 0.0));
    let (code, out, err) = quadbatch(&["lqr", "--vehicle", "planar", "--mass", "0.5", "--inertia", "0.01", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["K"].as_array().unwrap().len(), 2);
    assert_eq!(v["eigenvalues"].as_array().unwrap().len(), 6);
    let (code, _, err) = quadbatch(&["lqr", "--q-diag", "1,1,1", "--json"]);
    assert_eq!(code, 2);
    assert!(err.contains("--q-diag takes 12 values"), "{err}");
    let (code, _, err) = quadbatch(&["lqr", "--r-diag", "1,1,0,1"]);
    assert_eq!(code, 2);
    assert!(err.contains("positive definite"), "{err}");
}

#[test]
fn scenarios_can_pick_the_lqr_controller() {
    let dir = std::env::temp_dir().join(format!("quadbatch-cli-lqr-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join("lqr.toml");
    std::fs::write(
        &path,
        "drones = 32\n[sim]\ncontroller = \"lqr\"\nduration = 6.0\n[initial]\nposition_spread = [0.5, 0.5, 0.5]\n",
    )
    .unwrap();
    let (code, out, err) = quadbatch(&["run", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["converged"], 32, "{v}");
    std::fs::write(&path, "[sim]\ncontroller = \"lqr\"\n[lqr]\nq_diag = [1.0, 1.0]\nr_diag = [1.0, 1.0, 1.0, 1.0]\n")
        .unwrap();
    let (code, _, err) = quadbatch(&["run", path.to_str().unwrap()]);
    assert_eq!(code, 2);
    assert!(err.contains("lqr.q_diag"), "{err}");
}

#[test]
fn bench_env_reports_env_and_physics_rates() {
    let args = [
        "bench",
        "--env",
        "hover",
        "--drones",
        "1,64",
        "--integrator",
        "rk4",
        "--decimation",
        "5",
        "--min-time",
        "0.05",
        "--json",
    ];
    let (code, out, err) = quadbatch(&args);
    assert_eq!(code, 0, "{err}");
    let lines: Vec<serde_json::Value> = out.lines().map(|l| serde_json::from_str(l).unwrap()).collect();
    assert_eq!(lines.len(), 2);
    for v in &lines {
        let n = v["drones"].as_f64().unwrap();
        let env = v["env_steps_per_s"].as_f64().unwrap();
        let physics = v["physics_drone_steps_per_s"].as_f64().unwrap();
        assert!(env > 0.0 && v["batch_drone_steps_per_s"].as_f64().unwrap() > 0.0, "{v}");
        assert!((physics - env * n * 5.0).abs() <= 1e-6 * physics, "{v}");
        assert_eq!(v["action"], "ctbr");
        assert_eq!(v["decimation"], 5);
        assert!(!v["cpu_model"].as_str().unwrap().is_empty() && v["cores"].as_u64().unwrap() >= 1, "{v}");
    }
    let (code, _, err) = quadbatch(&["bench", "--env", "loiter", "--drones", "1"]);
    assert_eq!(code, 2);
    assert!(err.contains("unknown env task `loiter`"), "{err}");
}

/// A reader that stops early (`quadbatch bench --json | head -1`) must end the tool
/// quietly: no panic message from printing to the closed pipe.
#[test]
fn a_closed_stdout_ends_the_tool_without_a_panic() {
    use std::io::{BufRead, BufReader};
    use std::process::{Command, Stdio};
    let mut child = Command::new(env!("CARGO_BIN_EXE_quadbatch"))
        .args(["bench", "--drones", "8,16,32", "--min-time", "0.2", "--json"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("run quadbatch");
    let mut first = String::new();
    BufReader::new(child.stdout.take().expect("piped stdout")).read_line(&mut first).unwrap();
    assert!(first.contains("drone_steps_per_s"), "{first}");
    // The reader is gone; the next rows are printed at least 0.2 s later, into nothing.
    let out = child.wait_with_output().unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(!err.contains("panicked"), "{err}");
}
