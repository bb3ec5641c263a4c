//! The command-line tool, run as a user would.

use std::process::Command;

fn quadbatch(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadbatch")).args(args).output().expect("run quadbatch");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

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
}
