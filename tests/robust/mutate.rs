//! Structure-aware mutations of every example scenario and sweep spec (and the built-in
//! spec): each file is parsed into a `toml::Value` tree, keys are dropped, added,
//! retyped and set to extreme values, and the text is parsed again. Each case is a typed
//! error or a valid file; the valid ones, clamped to a few drones and steps, run. None
//! may panic, and a run's summary holds no NaN.

use super::{no_panic, seed, Rng};
use quadbatch::scenario::{run_scenario, Scenario};
use quadbatch::sweep::{self, RunOptions, SweepSpec};
use quadbatch::Error;
use std::path::Path;
use std::sync::atomic::AtomicBool;
use toml::Value;

/// The example files: (name, is a sweep spec, text).
fn documents() -> Vec<(String, bool, String)> {
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples");
    let mut docs: Vec<(String, bool, String)> = std::fs::read_dir(&dir)
        .expect("examples/")
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "toml"))
        .map(|p| {
            let name = p.file_name().unwrap().to_string_lossy().into_owned();
            (name.clone(), name.starts_with("sweep"), std::fs::read_to_string(&p).expect("read example"))
        })
        .collect();
    docs.sort();
    docs.push(("<built-in sweep>".into(), true, sweep::BUILTIN_SPEC.to_string()));
    assert!(docs.iter().filter(|d| d.1).count() >= 5 && docs.iter().filter(|d| !d.1).count() >= 3, "examples");
    docs
}

/// Every path in the tree: keys of tables, indices of arrays.
#[derive(Clone, Debug)]
enum Step {
    Key(String),
    Index(usize),
}

fn paths(v: &Value, prefix: &mut Vec<Step>, out: &mut Vec<Vec<Step>>) {
    match v {
        Value::Table(t) => {
            for (k, child) in t {
                prefix.push(Step::Key(k.clone()));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        Value::Array(a) => {
            for (i, child) in a.iter().enumerate() {
                prefix.push(Step::Index(i));
                out.push(prefix.clone());
                paths(child, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

fn get_mut<'a>(v: &'a mut Value, path: &[Step]) -> Option<&'a mut Value> {
    let mut cur = v;
    for s in path {
        cur = match (s, cur) {
            (Step::Key(k), Value::Table(t)) => t.get_mut(k)?,
            (Step::Index(i), Value::Array(a)) => a.get_mut(*i)?,
            _ => return None,
        };
    }
    Some(cur)
}

/// Every key name in the documents (to add known keys in the wrong places).
fn key_names(docs: &[(String, bool, String)]) -> Vec<String> {
    let mut names: Vec<String> = Vec::new();
    for (_, _, text) in docs {
        let v: Value = toml::from_str(text).expect("examples parse");
        let mut all = Vec::new();
        paths(&v, &mut Vec::new(), &mut all);
        for p in all {
            if let Some(Step::Key(k)) = p.last() {
                names.push(k.clone());
            }
        }
    }
    names.extend(["drones", "duration", "repetitions", "laps", "steps", "samples", "bogus"].map(String::from));
    names.sort();
    names.dedup();
    names
}

/// A value of some type, often extreme.
fn extreme(rng: &mut Rng, like: Option<&Value>) -> Value {
    let floats = [
        0.0,
        -0.0,
        1e300,
        -1e300,
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e-45,
        f64::MIN_POSITIVE / 4.0,
        1e-30,
        1e30,
        -1.0,
        3.4e38,
        1e9,
    ];
    let ints = [0, -1, 1, 2, i64::MAX, i64::MIN, 1 << 32, 100_000_000_000, 4_294_967_295, 65_536];
    match rng.below(9) {
        0 | 1 => Value::Float(*rng.pick(&floats)),
        2 | 3 => Value::Integer(*rng.pick(&ints)),
        4 => Value::Array(Vec::new()),
        5 => {
            // An array of a wrong length (or of the right length, with extremes).
            let n = match like {
                Some(Value::Array(a)) if rng.chance(0.5) => a.len(),
                _ => rng.below(14),
            };
            Value::Array((0..n).map(|_| Value::Float(*rng.pick(&floats))).collect())
        }
        6 => Value::String(rng.pick(&["", "x", "gpu", "rk4", "lqr", "planar", "figure8", "nan", "lhs"]).to_string()),
        7 => Value::Boolean(rng.chance(0.5)),
        _ => {
            let mut t = toml::Table::new();
            t.insert("x".into(), Value::Float(*rng.pick(&floats)));
            Value::Table(t)
        }
    }
}

/// Applies one mutation to `doc`.
fn mutate(rng: &mut Rng, doc: &mut Value, keys: &[String]) {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    if all.is_empty() {
        return;
    }
    let path = rng.pick(&all).clone();
    let (parent_path, last) = path.split_at(path.len() - 1);
    match rng.below(10) {
        // Drop the key (or array element).
        0 | 1 => {
            if let Some(parent) = get_mut(doc, parent_path) {
                match (parent, &last[0]) {
                    (Value::Table(t), Step::Key(k)) => {
                        t.remove(k);
                    }
                    (Value::Array(a), Step::Index(i)) => {
                        a.remove(*i);
                    }
                    _ => {}
                }
            }
        }
        // Add a key (known elsewhere, or unknown) next to it.
        2 => {
            let key = rng.pick(keys).clone();
            let value = extreme(rng, None);
            if let Some(Value::Table(t)) = get_mut(doc, parent_path) {
                t.insert(key, value);
            }
        }
        // Duplicate an array element (wrong length).
        3 => {
            if let (Some(Value::Array(a)), Step::Index(i)) = (get_mut(doc, parent_path), &last[0]) {
                let copy = a[*i].clone();
                a.push(copy);
            }
        }
        // Retype or set to an extreme value.
        _ => {
            if let Some(v) = get_mut(doc, &path) {
                let like = v.clone();
                *v = if rng.chance(0.3) {
                    match &like {
                        Value::Integer(i) => Value::Float(*i as f64),
                        Value::Float(f) => Value::Integer(*f as i64),
                        Value::Array(_) => Value::Float(1.0),
                        Value::String(_) => Value::Integer(1),
                        _ => extreme(rng, Some(&like)),
                    }
                } else {
                    extreme(rng, Some(&like))
                };
            }
        }
    }
}

/// A valid scenario clamped to a tiny run: at most 3 drones and 20 steps.
fn clamp_scenario(s: &mut Scenario) {
    s.drones = s.drones.min(3);
    s.backend = quadbatch::BackendKind::Cpu;
    if s.steps().map_or(true, |k| k > 20) {
        s.sim.duration = Some(s.sim.dt * 20.0);
    }
}

/// A valid sweep spec clamped to a tiny run, or `None` if it has too many gain sets to
/// fly here.
fn clamp_spec(s: &mut SweepSpec) -> Option<()> {
    s.sweep.samples = s.sweep.samples.map(|n| n.min(3));
    for g in s.sweep.gains.values_mut() {
        if let Some(v) = &mut g.values {
            v.truncate(2);
        }
        g.steps = g.steps.map(|n| n.min(2));
    }
    if s.gain_set_count().ok()? > 8 {
        return None;
    }
    s.backend = quadbatch::BackendKind::Cpu;
    s.sweep.repetitions = s.sweep.repetitions.min(2);
    if s.steps() > 20 {
        s.sim.duration = s.sim.dt * 20.0;
    }
    Some(())
}

fn check_summary(s: &quadbatch::scenario::RunSummary) -> Result<(), String> {
    let ran = s.drones - s.diverged - s.crashed;
    let p = [&s.rms_position_error_percentiles_m, &s.final_position_error_percentiles_m, &s.settle_time_percentiles_s];
    let values: Vec<f64> =
        p.iter().flat_map(|p| [p.p50, p.p90, p.p99, p.max]).chain([s.rms_position_error_m]).collect();
    // Over no drone a statistic has no data: NaN (`null` in JSON, `—` in tables), never a
    // number that reads as a result. Over at least one drone every statistic is finite.
    if ran == 0 && values.iter().any(|x| !x.is_nan()) {
        return Err(format!("a statistic with a value over 0 drones that ran to the end: {s:?}"));
    }
    if ran > 0 && values.iter().any(|x| !x.is_finite()) {
        return Err(format!("a non-finite statistic over {ran} drones that ran to the end: {s:?}"));
    }
    Ok(())
}

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    errors: usize,
    valid: usize,
    ran: usize,
}

#[test]
fn mutated_example_files_give_typed_errors_or_valid_runs() {
    let seed = seed(0x5eed_0001);
    let docs = documents();
    let keys = key_names(&docs);
    // A file with a trajectory costs a minimum-snap solve per parse: it gets fewer cases.
    const TRAJECTORY_CASES: usize = 40;
    let with_traj = docs.iter().filter(|d| d.2.contains("[trajectory]")).count();
    let per_doc = (10_000 - TRAJECTORY_CASES * with_traj).div_ceil(docs.len() - with_traj);
    let mut rng = Rng::new(seed);
    let mut tally = Tally::default();
    let stop = AtomicBool::new(false);
    let t0 = std::time::Instant::now();
    for (name, is_sweep, text) in &docs {
        let original: Value = toml::from_str(text).expect("example parses");
        let cases = if text.contains("[trajectory]") { TRAJECTORY_CASES } else { per_doc };
        for case in 0..cases {
            let mut doc = original.clone();
            for _ in 0..1 + rng.below(3) {
                mutate(&mut rng, &mut doc, &keys);
            }
            let Ok(mutated) = toml::to_string(&doc) else { continue };
            tally.cases += 1;
            let path = Path::new(name.as_str());
            // One case in 4 that validates is flown (clamped small).
            let fly = rng.chance(0.25);
            let describe = || format!("{name}:\n{mutated}");
            let t_case = std::time::Instant::now();
            let outcome: Result<Result<bool, Error>, String> = no_panic("mutated files", seed, case, describe, || {
                if *is_sweep {
                    let mut spec = match SweepSpec::from_toml(&mutated, path) {
                        Ok(s) => s,
                        Err(e) => return Ok(Err(e)),
                    };
                    if !fly || clamp_spec(&mut spec).is_none() || spec.validate(path).is_err() {
                        return Ok(Ok(false));
                    }
                    let opts = RunOptions { max_batch: 64, ..RunOptions::default() };
                    match sweep::run(&spec, &opts, &stop, |_| {}) {
                        Ok(out) => {
                            for r in &out.rows {
                                let ran = r.stats.survived();
                                for m in &r.stats.metrics {
                                    // Over the drones that ran: a number; over none: NaN (no data).
                                    if ran > 0 && !m.mean.is_finite() {
                                        return Err(format!("gain set {}: {m:?} over {ran} drones", r.index));
                                    }
                                }
                            }
                            Ok(Ok(true))
                        }
                        Err(e) => Ok(Err(e)),
                    }
                } else {
                    let mut s = match Scenario::from_toml(&mutated, path) {
                        Ok(s) => s,
                        Err(e) => return Ok(Err(e)),
                    };
                    if !fly {
                        return Ok(Ok(false));
                    }
                    clamp_scenario(&mut s);
                    if let Err(e) = s.validate(path) {
                        return Ok(Err(e));
                    }
                    match run_scenario(&s, path.to_path_buf(), 10, |_, _| {}) {
                        Ok(summary) => check_summary(&summary).map(|_| Ok(true)),
                        Err(e) => Ok(Err(e)),
                    }
                }
            });
            let took = t_case.elapsed().as_secs_f64();
            if took > 1.0 {
                println!("slow case ({took:.2} s) of {name}:\n{mutated}");
            }
            match outcome {
                Err(leak) => {
                    panic!("mutated files: case {case}: {leak}; QUADBATCH_ROBUST_SEED={seed}\n{name}:\n{mutated}")
                }
                Ok(Err(e)) => {
                    tally.errors += 1;
                    assert!(!e.to_string().is_empty(), "an empty error message for\n{mutated}");
                }
                Ok(Ok(ran)) => {
                    tally.valid += 1;
                    tally.ran += ran as usize;
                }
            }
        }
    }
    println!("mutated files: {tally:?} in {:.2} s (seed {seed})", t0.elapsed().as_secs_f64());
    assert!(tally.cases >= 10_000, "{tally:?}");
    // Both outcomes are exercised: a mutator that only ever breaks (or never breaks)
    // the files tests little.
    assert!(tally.errors > tally.cases / 10 && tally.valid > tally.cases / 20, "{tally:?}");
    assert!(tally.ran > 100, "{tally:?}");
}

#[test]
fn huge_drone_counts_are_a_memory_error_not_an_abort() {
    use quadbatch::memory::{check_against, check_host};
    let f = quadbatch::quadrotor::footprint(true, false);
    // What the scenario front checks before building: 10^11 drones need terabytes.
    let e = check_against("drones = 100000000000", 100_000_000_000, &f, Some(24 << 30)).unwrap_err();
    assert!(matches!(e, Error::OutOfMemory { need_bytes, .. } if need_bytes == 100_000_000_000 * f.per_drone()));
    let text = e.to_string();
    assert!(text.contains("drones = 100000000000") && text.contains("TiB") && text.contains("24.0 GiB"), "{text}");
    if quadbatch::memory::available_bytes().is_some() {
        assert!(check_host("x", 100_000_000_000, &f).is_err());
        assert!(check_host("x", 1000, &f).is_ok());
    }
    // The per-drone sizes follow the types: the state is its 27 components (14 for the
    // planar drone), the 6 metrics and the status word; LQR adds two 4 × 12 gains; shared
    // constants count nothing per drone.
    assert_eq!(f.state, 4 * (27 + 6 + 1));
    assert!(f.per_drone() > f.state);
    let lqr = quadbatch::quadrotor::footprint(true, true);
    assert_eq!((lqr.state, lqr.constants - f.constants), (f.state, 2 * 4 * 48));
    assert_eq!(quadbatch::quadrotor::footprint(false, true).per_drone(), f.state);
    let planar = quadbatch::planar::footprint(true);
    assert_eq!(planar.state, 4 * (14 + 6 + 1));
    assert!(planar.constants > 0 && quadbatch::planar::footprint(false).constants == 0);
    // Scenarios and sweeps count their constants per drone.
    use quadbatch::scenario::VehicleKind;
    assert_eq!(VehicleKind::Quadrotor.footprint(true), lqr);
    assert_eq!(VehicleKind::Planar.footprint(false), planar);
}
