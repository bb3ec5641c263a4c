//! What the command line says about bad input and failed drones: each cause once, a
//! memory error instead of an allocation abort, and no statistics that read as perfect
//! tracking when no drone ran to the end.

use std::path::PathBuf;
use std::process::Command;

fn quadbatch(args: &[&str]) -> (i32, String, String) {
    let out = Command::new(env!("CARGO_BIN_EXE_quadbatch")).args(args).output().expect("run quadbatch");
    (
        out.status.code().unwrap_or(-1),
        String::from_utf8_lossy(&out.stdout).into_owned(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadbatch-robust-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

#[test]
fn an_error_prints_each_cause_once() {
    // A folder that cannot be created (`/proc` takes no new entries).
    let (code, _, err) = quadbatch(&["sweep", "--out", "/proc/forbidden"]);
    assert_eq!(code, 2, "{err}");
    // One line: the context, the path once, the cause once (the OS adds its error number).
    assert_eq!(err.trim().lines().count(), 1, "{err}");
    assert!(err.starts_with("error: writing /proc/forbidden: No such file or directory"), "{err}");
    assert_eq!(err.matches("/proc/forbidden").count(), 1, "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    // A scenario file that does not exist: the path once, the cause once.
    let (code, _, err) = quadbatch(&["run", "/nonexistent/scenario.toml"]);
    assert_eq!(code, 2);
    assert_eq!(err.matches("/nonexistent/scenario.toml").count(), 1, "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    assert!(!err.contains("caused by"), "{err}");
}

#[test]
fn a_batch_too_big_for_memory_is_an_error_not_an_abort() {
    let dir = temp("huge");
    let path = dir.join("huge.toml");
    std::fs::write(&path, "drones = 100000000000\n").unwrap();
    let (code, _, err) = quadbatch(&["run", path.to_str().unwrap()]);
    // 2 is the tool's error exit; an allocation abort is 134 with a backtrace.
    assert_eq!(code, 2, "{err}");
    assert!(err.contains("drones = 100000000000") && err.contains("needs") && err.contains("available"), "{err}");
    assert!(!err.contains("memory allocation"), "{err}");
    // The bench skips a size that does not fit and measures the rest.
    let (code, out, err) =
        quadbatch(&["bench", "--drones", "100000000000,64", "--integrator", "euler", "--min-time", "0.01", "--json"]);
    assert_eq!(code, 0, "{err}");
    assert!(err.contains("skipping: bench cpu N = 100000000000: needs"), "{err}");
    assert_eq!(out.lines().count(), 1, "{out}");
    std::fs::remove_dir_all(&dir).ok();
}

#[test]
fn statistics_over_failed_drones_are_absent_not_zero() {
    let dir = temp("mass");
    let path = dir.join("tiny_mass.toml");
    std::fs::write(&path, "drones = 8\n[vehicle]\nmass = 1e-30\n[sim]\nduration = 0.5\n").unwrap();
    let (code, out, err) = quadbatch(&["run", path.to_str().unwrap(), "--json"]);
    assert_eq!(code, 0, "{err}");
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["diverged"].as_u64().unwrap() + v["crashed"].as_u64().unwrap(), 8, "{v}");
    assert_eq!(v["failed"], 8);
    assert_eq!(v["ran_to_end"], 0);
    for key in ["rms_position_error_m", "rms_position_error_percentiles_m", "settle_time_percentiles_s"] {
        assert!(v[key].is_null(), "{key}: {v}");
    }
    let (code, out, err) = quadbatch(&["run", path.to_str().unwrap()]);
    assert_eq!(code, 0, "{err}");
    assert!(out.contains("failed     8 of 8"), "{out}");
    let rms = out.lines().find(|l| l.starts_with("RMS position error")).expect("RMS row");
    assert!(rms.contains('—') && !rms.contains("0.0000"), "{out}");
    // A healthy run has numbers and counts no failures.
    let (code, out, _) = quadbatch(&["run", "--drones", "8", "--duration", "1", "--json"]);
    assert_eq!(code, 0);
    let v: serde_json::Value = serde_json::from_str(out.trim()).unwrap();
    assert_eq!(v["failed"], 0);
    assert!(v["rms_position_error_m"].as_f64().unwrap() > 0.0, "{v}");
    std::fs::remove_dir_all(&dir).ok();
}
