//! Sweeps lose nothing: a `quadbatch sweep` killed with SIGKILL mid-sweep leaves its
//! completed batches in `checkpoint.json`, `--resume` finishes it with the bytes of an
//! uninterrupted run, a kill at any moment never leaves a truncated or inconsistent
//! output set, and another spec's folder is refused unless `--force`.

use quadbatch::sweep::{merge, output, SweepSpec};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Small enough for CI, with many batches: 30 gain sets × 8 drones in batches of 16.
const SPEC: &str = r#"
seed = 5
[sim]
dt = 0.002
duration = 12.0
[sweep]
method = "grid"
repetitions = 8
[sweep.gains.kp_pos_xy]
min = 2.0
max = 12.0
steps = 6
[sweep.gains.kd_pos_xy]
min = 1.0
max = 6.0
steps = 5
[task]
kind = "hover"
start = [0.0, 0.0, 1.0]
[randomize]
mass = 0.1
position = [0.3, 0.3, 0.1]
[disturbance]
gust_std = [0.01, 0.01, 0.005]
gust_tau = 0.5
"#;

fn temp(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("quadbatch-resume-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

fn sweep(args: &[&str]) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_quadbatch"));
    c.arg("sweep").args(args).stdout(Stdio::null()).stderr(Stdio::piped());
    c
}

fn run_ok(args: &[&str]) {
    let out = sweep(args).output().expect("run quadbatch");
    assert!(out.status.success(), "{args:?}: {}", String::from_utf8_lossy(&out.stderr));
}

/// Starts a sweep and SIGKILLs it once `ready(dir)` holds (or after `at_most`); returns
/// whether it was still running when killed.
fn kill_when(args: &[&str], dir: &Path, at_most: Duration, ready: impl Fn(&Path) -> bool) -> bool {
    let mut child = sweep(args).stderr(Stdio::null()).spawn().expect("spawn quadbatch");
    let t0 = Instant::now();
    while !ready(dir) && t0.elapsed() < at_most {
        if child.try_wait().expect("wait").is_some() {
            return false;
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    let running = child.try_wait().expect("wait").is_none();
    child.kill().expect("SIGKILL");
    child.wait().expect("reap");
    running
}

/// The files that must match an uninterrupted run's byte for byte.
fn result_bytes(dir: &Path) -> Vec<(String, Vec<u8>)> {
    let summary = merge::read_summary(dir).expect("a complete summary.json");
    summary
        .files
        .iter()
        .filter(|f| *f != output::SUMMARY_FILE)
        .map(|f| (f.clone(), std::fs::read(dir.join(f)).expect("listed file")))
        .collect()
}

/// A folder holds a complete, consistent set (a summary whose CSV has its rows), or no
/// summary and a readable checkpoint.
fn consistent(dir: &Path, spec: &SweepSpec) -> Result<&'static str, String> {
    if dir.join(output::SUMMARY_FILE).exists() {
        let s = merge::read_summary(dir).map_err(|e| format!("summary: {e}"))?;
        let rows = output::read_csv(&dir.join(output::CSV_FILE), spec).map_err(|e| format!("csv: {e}"))?;
        if rows.len() as u64 != s.run.gain_sets_done {
            return Err(format!("{} rows, summary says {}", rows.len(), s.run.gain_sets_done));
        }
        Ok("complete")
    } else {
        quadbatch::sweep::checkpoint::Checkpoint::read(dir)
            .map_err(|e| format!("checkpoint: {e}"))?
            .ok_or("neither a summary nor a checkpoint")?;
        Ok("checkpoint")
    }
}

#[test]
fn a_killed_sweep_resumes_to_the_bytes_of_an_uninterrupted_one() {
    let root = temp("kill");
    let spec_path = root.join("spec.toml");
    std::fs::write(&spec_path, SPEC).unwrap();
    let spec_arg = spec_path.to_str().unwrap();
    let spec = SweepSpec::from_toml(SPEC, &spec_path).unwrap();
    let (whole, cut) = (root.join("whole"), root.join("cut"));
    let t0 = Instant::now();
    run_ok(&[spec_arg, "--out", whole.to_str().unwrap(), "--max-batch", "16", "--threads", "1"]);
    let whole_s = t0.elapsed().as_secs_f64();

    // SIGKILL once a few batches are checkpointed.
    let args = [spec_arg, "--out", cut.to_str().unwrap(), "--max-batch", "16", "--threads", "1"];
    let some_done = |d: &Path| {
        quadbatch::sweep::checkpoint::Checkpoint::read(d).ok().flatten().is_some_and(|c| c.run.gain_sets_done >= 6)
    };
    assert!(kill_when(&args, &cut, Duration::from_secs(60), some_done), "the sweep ended before it was killed");
    assert!(!cut.join(output::SUMMARY_FILE).exists(), "a killed first run has no summary");
    let c = quadbatch::sweep::checkpoint::Checkpoint::read(&cut).unwrap().expect("the completed batches are on disk");
    let done = c.run.gain_sets_done;
    assert!((6..30).contains(&done), "{done} gain sets checkpointed");

    run_ok(&["--resume", cut.to_str().unwrap()]);
    assert_eq!(result_bytes(&cut), result_bytes(&whole), "resumed after {done} gain sets");
    let s = merge::read_summary(&cut).unwrap();
    assert!(!s.run.partial && s.run.gain_sets_done == 30 && s.run.batches == 15, "{:?}", s.run);
    assert!(s.run.notes.iter().any(|n| n.contains(&format!("resumed after {done} of 30"))), "{:?}", s.run.notes);
    assert!(!cut.join(quadbatch::sweep::checkpoint::CHECKPOINT_FILE).exists(), "a finished sweep keeps no checkpoint");
    // Nothing left to resume now.
    let out = sweep(&["--resume", cut.to_str().unwrap()]).output().unwrap();
    assert_eq!(out.status.code(), Some(2));

    // Killed at other moments while rewriting a complete folder of the same sweep: the
    // folder always holds a complete set or a checkpoint, never a truncated file.
    for (k, frac) in [0.05, 0.5, 0.97].into_iter().enumerate() {
        let wait = Duration::from_secs_f64(whole_s * frac);
        kill_when(&args, &cut, wait, |_| false);
        let state = consistent(&cut, &spec).unwrap_or_else(|e| panic!("kill {k} after {wait:?}: {e}"));
        println!("kill {k} after {wait:?}: {state}");
        if state == "checkpoint" {
            run_ok(&["--resume", cut.to_str().unwrap()]);
            assert_eq!(result_bytes(&cut), result_bytes(&whole));
        }
    }
    println!("kill and resume: uninterrupted run {whole_s:.2} s, test {:.2} s", t0.elapsed().as_secs_f64());
    std::fs::remove_dir_all(&root).ok();
}

#[test]
fn another_specs_folder_is_refused_unless_forced() {
    let root = temp("refuse");
    let out = root.join("out");
    let small = |k: f64| {
        format!("[sim]\nduration = 0.2\n[sweep]\nrepetitions = 2\n[sweep.gains.kp_pos_z]\nvalues = [{k}, 8.0]\n")
    };
    let (a, b) = (root.join("a.toml"), root.join("b.toml"));
    std::fs::write(&a, small(4.0)).unwrap();
    std::fs::write(&b, small(5.0)).unwrap();
    run_ok(&[a.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    // The same spec again is fine.
    run_ok(&[a.to_str().unwrap(), "--out", out.to_str().unwrap()]);
    let res = sweep(&[b.to_str().unwrap(), "--out", out.to_str().unwrap()]).output().unwrap();
    let err = String::from_utf8_lossy(&res.stderr);
    assert_eq!(res.status.code(), Some(2), "{err}");
    assert!(err.contains(out.to_str().unwrap()) && err.contains("another sweep") && err.contains("a.toml"), "{err}");
    assert!(err.contains("--force"), "{err}");
    // Untouched by the refusal.
    assert!(merge::read_summary(&out).unwrap().spec_file.ends_with("a.toml"));
    run_ok(&[b.to_str().unwrap(), "--out", out.to_str().unwrap(), "--force"]);
    assert!(merge::read_summary(&out).unwrap().spec_file.ends_with("b.toml"));
    std::fs::remove_dir_all(&root).ok();
}
