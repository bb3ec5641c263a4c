//! Sweeps are deterministic: the same CSV at any thread count and batch size, common
//! random numbers, sharding and merging, and stopping between batches.

use crate::common::sweep::*;
use quadbatch::sweep::{self, merge, output, Metric, RunOptions, Shard};
use std::sync::atomic::{AtomicBool, Ordering};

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
