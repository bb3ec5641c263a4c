//! `merge`: combines the output folders of the shards `0/n … (n−1)/n` of one sweep into
//! the folder one unsharded run writes (the same `gain_sets.csv` bytes, ranking and heat
//! maps; `summary.json` adds up the shards' run information).

use super::output::{read_csv, write, ShardEntry, SummaryFile, CSV_FILE, SUMMARY_FILE};
use super::run::{RunInfo, Shard, SweepOutcome};
use crate::error::{Error, Result};
use std::path::{Path, PathBuf};

fn config_error(path: &Path, message: String) -> Error {
    Error::Config { path: path.to_path_buf(), message }
}

/// Reads one shard's `summary.json`.
pub fn read_summary(dir: &Path) -> Result<SummaryFile> {
    let path = dir.join(SUMMARY_FILE);
    let text = crate::config_file::read_text(&path)?;
    serde_json::from_str(&text).map_err(|e| config_error(&path, format!("not a sweep summary: {e}")))
}

/// Merges the shard folders `dirs` into `out` and returns the merged summary.
pub fn merge(dirs: &[PathBuf], out: &Path) -> Result<SummaryFile> {
    let Some(first_dir) = dirs.first() else {
        return Err(Error::invalid("merge", "no folders", "the output folders of every shard of one sweep"));
    };
    let summaries = dirs.iter().map(|d| read_summary(d)).collect::<Result<Vec<_>>>()?;
    let first = &summaries[0];
    let count = first.run.shard.count;
    let mut seen: Vec<Option<&Path>> = vec![None; count as usize];
    for (dir, s) in dirs.iter().zip(&summaries) {
        let path = dir.join(SUMMARY_FILE);
        if !s.merged_from.is_empty() {
            return Err(config_error(&path, "is already a merged result; merge the shards' own folders".into()));
        }
        if s.spec != first.spec || s.seed != first.seed {
            return Err(config_error(
                &path,
                format!("was run with another spec or seed than {}", first_dir.join(SUMMARY_FILE).display()),
            ));
        }
        if s.quadbatch_version != first.quadbatch_version {
            return Err(config_error(
                &path,
                format!("written by quadbatch {}, the first shard by {}", s.quadbatch_version, first.quadbatch_version),
            ));
        }
        if s.run.shard.count != count || s.run.gain_sets_total != first.run.gain_sets_total {
            return Err(config_error(
                &path,
                format!(
                    "is shard {} of a sweep cut into {} shards; the first folder's is one of {count}",
                    s.run.shard, s.run.shard.count
                ),
            ));
        }
        let slot = &mut seen[s.run.shard.index as usize];
        if let Some(other) = slot {
            return Err(config_error(&path, format!("shard {} is also in {}", s.run.shard, other.display())));
        }
        *slot = Some(dir);
    }
    let missing: Vec<String> =
        seen.iter().enumerate().filter(|(_, d)| d.is_none()).map(|(i, _)| format!("{i}/{count}")).collect();
    if !missing.is_empty() {
        return Err(Error::invalid(
            "merge",
            format!("{} folders", dirs.len()),
            format!("every shard; missing {}", missing.join(", ")),
        ));
    }

    let spec = &first.spec;
    let mut rows = Vec::new();
    for (dir, s) in dirs.iter().zip(&summaries) {
        let csv = dir.join(CSV_FILE);
        let [lo, hi] = s.run.gain_set_range;
        let expected = s.run.shard.range(s.run.gain_sets_total);
        if (lo, hi) != expected {
            return Err(config_error(
                &dir.join(SUMMARY_FILE),
                format!("gain_set_range [{lo}, {hi}) is not shard {}'s", s.run.shard),
            ));
        }
        let part = read_csv(&csv, spec)?;
        if let Some(r) = part.iter().find(|r| r.index < lo || r.index >= hi) {
            return Err(config_error(&csv, format!("gain set {} is outside this shard's range [{lo}, {hi})", r.index)));
        }
        if part.len() as u64 != s.run.gain_sets_done {
            return Err(config_error(
                &csv,
                format!("{} rows, but summary.json says {} gain sets were done", part.len(), s.run.gain_sets_done),
            ));
        }
        rows.extend(part);
    }
    rows.sort_by_key(|r| r.index);
    if let Some(w) = rows.windows(2).find(|w| w[0].index == w[1].index) {
        return Err(Error::invalid("merge", w[0].index, "each gain set in one shard only"));
    }

    let runs: Vec<&RunInfo> = summaries.iter().map(|s| &s.run).collect();
    let sum = |f: fn(&RunInfo) -> u64| runs.iter().map(|r| f(r)).sum::<u64>();
    let mut backends: Vec<&str> = runs.iter().map(|r| r.backend.as_str()).collect();
    backends.sort();
    backends.dedup();
    let mut reductions: Vec<&str> =
        runs.iter().flat_map(|r| r.reduction.split('+')).filter(|r| !r.is_empty()).collect();
    // "device" before "host", as a run writes them.
    reductions.sort();
    reductions.dedup();
    let wall: f64 = runs.iter().map(|r| r.wall_s).sum();
    let drone_steps = sum(|r| r.drone_steps);
    let info = RunInfo {
        backend: backends.join("+"),
        backend_note: format!("merged from {count} shards; first: {}", first.run.backend_note),
        reduction: reductions.join("+"),
        threads: runs.iter().map(|r| r.threads).max().unwrap_or(1),
        shard: Shard::default(),
        gain_sets_total: first.run.gain_sets_total,
        gain_set_range: [0, first.run.gain_sets_total],
        gain_sets_done: rows.len() as u64,
        partial: runs.iter().any(|r| r.partial) || rows.len() as u64 != first.run.gain_sets_total,
        repetitions: first.run.repetitions,
        steps: first.run.steps,
        drones: sum(|r| r.drones),
        drone_steps,
        batches: sum(|r| r.batches),
        max_batch: runs.iter().map(|r| r.max_batch).max().unwrap_or(0),
        wall_s: wall,
        stepping_s: runs.iter().map(|r| r.stepping_s).sum(),
        drone_steps_per_s: drone_steps as f64 / wall.max(1e-9),
        notes: runs.iter().flat_map(|r| r.notes.iter().cloned()).collect(),
        stopped_by: runs.iter().find_map(|r| r.stopped_by.clone()),
    };
    let mut order: Vec<usize> = (0..dirs.len()).collect();
    order.sort_by_key(|&k| summaries[k].run.shard.index);
    let merged_from = order
        .into_iter()
        .map(|k| ShardEntry { dir: dirs[k].display().to_string(), run: summaries[k].run.clone() })
        .collect();
    write(out, spec, &first.spec_file, &SweepOutcome { rows, info }, merged_from)
}
