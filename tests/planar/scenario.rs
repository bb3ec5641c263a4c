//! Planar scenarios through the command line.

use crate::common::quadbatch;

#[test]
fn cli_runs_the_planar_figure8_example() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/examples/planar_figure8.toml");
    let (code, out, err) = quadbatch(&["run", path, "--drones", "64", "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).expect("one JSON object");
    println!("{v}");
    // 2 laps + 5 s of ramps + 1 s hold at 500 Hz.
    assert_eq!(v["steps"], 8000);
    assert_eq!(v["drones"], 64);
    assert_eq!(v["converged"], 64, "{v}");
    assert_eq!(v["diverged"], 0);
    assert!(v["backend"].as_str().unwrap().contains("planar"), "{v}");
    // Full feed-forward with the preset's rotor lag (which the controller does not
    // model): about 1.9 cm over 2 laps (0.2 mm at the end, after the hold).
    let rms = v["rms_position_error_m"].as_f64().unwrap();
    assert!(rms > 1e-3 && rms < 0.03, "rms {rms}");
    let fin = v["final_position_error_percentiles_m"]["max"].as_f64().unwrap();
    assert!(fin < 0.005, "final error {fin}");
}

#[test]
fn planar_scenarios_reject_what_the_planar_drone_does_not_have() {
    let dir = std::env::temp_dir().join(format!("quadbatch-planar-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let head = "drones = 16\n[vehicle]\nkind = \"planar\"\n";
    for (body, key) in [
        ("[gains]\nkp_pos = [1.0, 1.0, 1.0]\n", "gains"),
        ("[sim]\ncontroller = \"lqr\"\n", "sim.controller"),
        ("[initial]\nposition_spread = [0.0, 0.0, 0.1]\n", "initial.position_spread[2]"),
    ] {
        let file = dir.join("bad.toml");
        let text = if body.starts_with("[vehicle") { body.to_string() } else { format!("{head}{body}") };
        std::fs::write(&file, text).unwrap();
        let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
        assert_ne!(code, 0, "{body}");
        assert!(err.contains(&format!("`{key}`")), "{body}: {err}");
    }
    let file = dir.join("bad.toml");
    std::fs::write(&file, "[vehicle]\nkind = \"planar\"\ninertia = [1e-5, 1e-5, 2e-5]\n").unwrap();
    let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("`vehicle.inertia`"), "{err}");
    std::fs::write(&file, "[vehicle]\nkind = \"hexacopter\"\n").unwrap();
    let (code, _, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_ne!(code, 0);
    assert!(err.contains("kind"), "{err}");
    // A planar hover scenario from a setpoint (no trajectory) converges.
    std::fs::write(
        &file,
        "drones = 32\n[vehicle]\nkind = \"planar\"\nmass = 0.032\n[sim]\nduration = 4.0\n\
         [setpoint]\nposition = [0.5, 1.5, 0.0]\n[initial]\nposition = [0.0, 1.0, 0.0]\nposition_spread = [0.2, 0.2, 0.0]\n",
    )
    .unwrap();
    let (code, out, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["converged"], 32, "{v}");
    // A planar scenario with `[disturbance]` is flown now (it was rejected before).
    std::fs::write(
        &file,
        "drones = 32\n[vehicle]\nkind = \"planar\"\n[sim]\nduration = 2.0\n[setpoint]\nposition = [0.0, 1.0, 0.0]\n\
         [initial]\nposition = [0.0, 1.0, 0.0]\n[disturbance]\nseed = 3\ngust_std = [0.003, 0.003, 0.0]\ngust_tau = 0.5\n",
    )
    .unwrap();
    let (code, out, err) = quadbatch(&["run", file.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["diverged"], 0, "{v}");
    std::fs::remove_dir_all(&dir).ok();
}
